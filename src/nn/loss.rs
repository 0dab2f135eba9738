//! Mean squared error, `F.mse_loss` with reduction "mean".

use ndarray::{ArrayView2, ArrayViewMut2, Zip};

use super::Real;

/// Returns the loss and writes dL/dpred = 2 (pred - target) / n into `grad`.
pub fn mse_with_grad<T: Real>(
    pred: ArrayView2<T>,
    target: ArrayView2<T>,
    grad: ArrayViewMut2<T>,
) -> T {
    assert_eq!(
        pred.dim(),
        target.dim(),
        "mse: prediction {:?} vs target {:?}",
        pred.dim(),
        target.dim()
    );
    let n = T::from_usize(pred.len()).expect("size fits the float type");
    let scale = T::of(2.0) / n;
    let mut sum = T::zero();
    Zip::from(grad)
        .and(&pred)
        .and(&target)
        .for_each(|g, &p, &t| {
            let d = p - t;
            sum += d * d;
            *g = scale * d;
        });
    sum / n
}

/// The loss alone.
pub fn mse<T: Real>(pred: ArrayView2<T>, target: ArrayView2<T>) -> T {
    assert_eq!(
        pred.dim(),
        target.dim(),
        "mse: prediction {:?} vs target {:?}",
        pred.dim(),
        target.dim()
    );
    let n = T::from_usize(pred.len()).expect("size fits the float type");
    let mut sum = T::zero();
    Zip::from(&pred)
        .and(&target)
        .for_each(|&p, &t| sum += (p - t) * (p - t));
    sum / n
}
