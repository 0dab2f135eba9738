//! Every layer's backward pass against central differences in f64, w.r.t. its parameters
//! and its input; BatchNorm in both modes. Loss: sum(output * R) for a fixed random R.

use ndarray::{Array2, ArrayView2};

use super::*;
use crate::nn::gradcheck::{max_relative_error, numeric, random_matrix};
use crate::nn::params::Params;
use crate::rng::Pcg64;

const TOLERANCE: f64 = 1e-6;

fn weighted_sum(y: ArrayView2<f64>, r: &Array2<f64>) -> f64 {
    y.iter().zip(r.iter()).map(|(a, b)| a * b).sum()
}

fn check(name: &str, analytic: &[f64], numeric: &[(usize, f64)]) {
    let err = max_relative_error(analytic, numeric);
    assert!(err <= TOLERANCE, "{name}: max relative error {err:.3e}");
}

#[test]
fn linear_gradients() {
    for kernel in crate::nn::kernel::Kernel::supported() {
        crate::nn::kernel::with_kernel(kernel, linear_gradients_here);
    }
}

fn linear_gradients_here() {
    let mut rng = Pcg64::for_purpose(1, 1);
    let mut p = Params::<f64>::new();
    let mut layer = Linear::new(&mut p, "fc", 5, 7);
    crate::nn::init::uniform_tensors(&mut p, -1.0, 1.0, &mut rng);
    let x = random_matrix(6, 5, &mut rng);
    let r = random_matrix(6, 7, &mut rng);
    layer.forward(p.values(), x.view());
    let (values, grads) = p.split();
    layer.backward(values, Some(grads), x.view(), r.view(), true);
    let dx: Vec<f64> = layer.grad_input().iter().copied().collect();

    let base = p.clone();
    let num = numeric(base.values(), None, |v| {
        let mut l = layer.clone();
        weighted_sum(l.forward(v, x.view()), &r)
    });
    check("linear params", p.grads(), &num);
    let xs: Vec<f64> = x.iter().copied().collect();
    let num = numeric(&xs, None, |v| {
        let xv = Array2::from_shape_vec((6, 5), v.to_vec()).unwrap();
        let mut l = layer.clone();
        weighted_sum(l.forward(base.values(), xv.view()), &r)
    });
    check("linear input", &dx, &num);
}

/// A Linear with its ReLU fused gives exactly the bits of a Linear then a Relu, forward
/// and backward, on every kernel.
#[test]
fn fused_relu_equals_linear_then_relu() {
    for kernel in crate::nn::kernel::Kernel::supported() {
        crate::nn::kernel::with_kernel(kernel, || {
            let mut rng = Pcg64::for_purpose(1, 2);
            let mut p = Params::<f32>::new();
            let mut plain = Linear::new(&mut p, "fc", 30, 40);
            crate::nn::init::uniform_tensors(&mut p, -1.0, 1.0, &mut rng);
            let mut fused = plain.clone();
            fused.fuse_relu();
            let mut relu = Relu::default();
            let x = random_matrix(12, 30, &mut rng).mapv(|v| v as f32);
            let dy = random_matrix(12, 40, &mut rng).mapv(|v| v as f32);
            let expect = relu.forward(plain.forward(p.values(), x.view())).to_owned();
            assert_eq!(fused.forward(p.values(), x.view()), expect, "{kernel}");
            // A copy that has run forward only: its input gradient is not yet written.
            let mut gappy = fused.clone();
            relu.backward(dy.view());
            let mut q = p.clone();
            let (values, grads) = p.split();
            plain.backward(values, Some(grads), x.view(), relu.grad_input(), true);
            let (values, grads) = q.split();
            fused.backward(values, Some(grads), x.view(), dy.view(), true);
            assert_eq!(plain.grad_input(), fused.grad_input(), "{kernel}");
            let bits = |g: &[f32]| g.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(p.grads()), bits(q.grads()), "{kernel}");
            // dy with gaps between its rows (not one slice) takes the two-pass path: the same.
            let mut wide = Array2::<f32>::zeros((12, 43));
            wide.slice_mut(ndarray::s![.., ..40]).assign(&dy);
            let mut r = p.clone();
            r.grads_mut().fill(f32::NAN);
            let (values, grads) = r.split();
            gappy.backward(
                values,
                Some(grads),
                x.view(),
                wide.slice(ndarray::s![.., ..40]),
                true,
            );
            assert_eq!(plain.grad_input(), gappy.grad_input(), "{kernel}");
            assert_eq!(bits(p.grads()), bits(r.grads()), "{kernel}");
        });
    }
}

#[test]
fn relu_and_tanh_input_gradients() {
    let mut rng = Pcg64::for_purpose(1, 2);
    let x = random_matrix(4, 9, &mut rng);
    let r = random_matrix(4, 9, &mut rng);
    let xs: Vec<f64> = x.iter().copied().collect();
    let as_matrix = |v: &[f64]| Array2::from_shape_vec((4, 9), v.to_vec()).unwrap();

    let mut relu = Relu::<f64>::default();
    relu.forward(x.view());
    relu.backward(r.view());
    let dx: Vec<f64> = relu.grad_input().iter().copied().collect();
    let num = numeric(&xs, None, |v| {
        weighted_sum(Relu::default().forward(as_matrix(v).view()), &r)
    });
    check("relu", &dx, &num);

    let mut tanh = Tanh::<f64>::default();
    tanh.forward(x.view());
    tanh.backward(r.view());
    let dx: Vec<f64> = tanh.grad_input().iter().copied().collect();
    let num = numeric(&xs, None, |v| {
        weighted_sum(Tanh::default().forward(as_matrix(v).view()), &r)
    });
    check("tanh", &dx, &num);
}

#[test]
fn batch_norm_gradients_in_train_and_eval_mode() {
    for mode in [Mode::Train, Mode::Eval] {
        let mut rng = Pcg64::for_purpose(1, 3);
        let mut p = Params::<f64>::new();
        let mut bn = BatchNorm1d::new(&mut p, "bn", 6);
        crate::nn::init::uniform_tensors(&mut p, 0.5, 1.5, &mut rng);
        bn.running_mean = ndarray::Array1::from_shape_fn(6, |i| 0.1 * i as f64);
        bn.running_var = ndarray::Array1::from_shape_fn(6, |i| 0.5 + 0.2 * i as f64);
        let x = random_matrix(8, 6, &mut rng);
        let r = random_matrix(8, 6, &mut rng);
        let fresh = bn.clone();
        bn.forward(p.values(), x.view(), mode);
        let (values, grads) = p.split();
        bn.backward(values, Some(grads), r.view(), true);
        let dx: Vec<f64> = bn.grad_input().iter().copied().collect();

        let base = p.clone();
        let num = numeric(base.values(), None, |v| {
            let mut l = fresh.clone();
            weighted_sum(l.forward(v, x.view(), mode), &r)
        });
        check(&format!("batchnorm {mode:?} params"), p.grads(), &num);
        let xs: Vec<f64> = x.iter().copied().collect();
        let num = numeric(&xs, None, |v| {
            let xv = Array2::from_shape_vec((8, 6), v.to_vec()).unwrap();
            let mut l = fresh.clone();
            weighted_sum(l.forward(base.values(), xv.view(), mode), &r)
        });
        check(&format!("batchnorm {mode:?} input"), &dx, &num);
    }
}

#[test]
fn batch_norm_running_statistics_follow_pytorch() {
    let mut p = Params::<f64>::new();
    let mut bn = BatchNorm1d::new(&mut p, "bn", 1);
    let x = Array2::from_shape_vec((4, 1), vec![1.0, 2.0, 3.0, 6.0]).unwrap();
    bn.forward(p.values(), x.view(), Mode::Train);
    // mean 3, unbiased variance 14/3.
    assert!((bn.running_mean[0] - 0.3).abs() < 1e-12);
    assert!((bn.running_var[0] - (0.9 + 0.1 * 14.0 / 3.0)).abs() < 1e-12);
    assert_eq!(bn.num_batches_tracked, 1);
    let before = bn.running_mean.clone();
    bn.forward(p.values(), x.view(), Mode::Eval);
    assert_eq!(bn.running_mean, before, "eval leaves the statistics alone");
}

#[test]
#[should_panic(expected = "more than one row")]
fn batch_norm_train_mode_refuses_a_single_row() {
    let mut p = Params::<f64>::new();
    let mut bn = BatchNorm1d::new(&mut p, "bn", 3);
    bn.forward(p.values(), Array2::zeros((1, 3)).view(), Mode::Train);
}

/// Some rows' backward gives each row the function's gradient at its own output, whether the
/// rows are slices (the vectorized loop) or strided views (element by element).
#[test]
fn the_backward_of_some_rows_is_the_same_on_slices_and_strided_views() {
    use crate::nn::layers::activation::{grad_of_rows, ReluFn, TanhFn};
    let mut rng = Pcg64::for_purpose(1, 7);
    let out = random_matrix(6, 5, &mut rng);
    let rows = [4, 1, 3];
    let dy = random_matrix(3, 5, &mut rng);
    fn both<F: Pointwise>(out: &Array2<f64>, rows: &[usize], dy: &Array2<f64>) {
        let mut dx = Array2::<f64>::zeros((3, 5));
        grad_of_rows::<f64, F>(out.view(), rows, dy.view(), dx.view_mut());
        for (i, &r) in rows.iter().enumerate() {
            for j in 0..5 {
                assert_eq!(dx[[i, j]], F::grad(out[[r, j]], dy[[i, j]]));
            }
        }
        // The same values seen column-major, each row a strided view.
        let out_t = out.t().as_standard_layout().into_owned();
        let dy_t = dy.t().as_standard_layout().into_owned();
        let mut dx_t = Array2::<f64>::zeros((5, 3));
        grad_of_rows::<f64, F>(out_t.t(), rows, dy_t.t(), dx_t.view_mut().reversed_axes());
        assert_eq!(dx_t.t(), dx);
    }
    both::<ReluFn>(&out, &rows, &dy);
    both::<TanhFn>(&out, &rows, &dy);
}
