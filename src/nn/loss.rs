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

#[cfg(test)]
mod tests {
    use ndarray::{array, Array2};

    use super::mse_with_grad;
    use crate::nn::gradcheck::{max_relative_error, numeric, random_matrix};
    use crate::rng::Pcg64;

    #[test]
    fn value_and_gradient_are_f_mse_loss_mean() {
        let pred = array![[1.0, 2.0], [3.0, 5.0]];
        let target = array![[0.0, 2.0], [1.0, 1.0]];
        let mut grad = Array2::zeros((2, 2));
        // (1 + 0 + 4 + 16) / 4, and 2 (p - t) / 4.
        let loss = mse_with_grad(pred.view(), target.view(), grad.view_mut());
        assert_eq!(loss, 5.25);
        assert_eq!(grad, array![[0.5, 0.0], [1.0, 2.0]]);
    }

    #[test]
    fn gradient_matches_finite_differences() {
        let mut rng = Pcg64::new(7, 0);
        let pred = random_matrix(5, 3, &mut rng);
        let target = random_matrix(5, 3, &mut rng);
        let mut grad = Array2::zeros((5, 3));
        mse_with_grad(pred.view(), target.view(), grad.view_mut());
        let mut scratch = Array2::zeros((5, 3));
        let num = numeric(pred.as_slice().unwrap(), None, |p| {
            let p = Array2::from_shape_vec((5, 3), p.to_vec()).unwrap();
            mse_with_grad(p.view(), target.view(), scratch.view_mut())
        });
        let err = max_relative_error(grad.as_slice().unwrap(), &num);
        assert!(err <= 1e-6, "mse gradient: max relative error {err:e}");
    }

    #[test]
    #[should_panic(expected = "mse: prediction (2, 1) vs target (1, 2)")]
    fn shape_mismatch_is_refused() {
        let mut grad = Array2::zeros((2, 1));
        mse_with_grad(
            Array2::<f64>::zeros((2, 1)).view(),
            Array2::zeros((1, 2)).view(),
            grad.view_mut(),
        );
    }
}
