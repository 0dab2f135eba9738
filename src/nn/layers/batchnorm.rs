//! `nn.BatchNorm1d` over the feature axis of a `[batch, features]` input.
//!
//! Train mode normalises with the batch's mean and biased variance and updates the running
//! statistics with momentum and the unbiased variance, as PyTorch does; eval mode uses the
//! running statistics. Running statistics are buffers, not parameters.

use ndarray::{Array1, ArrayView2, Axis, Zip};

use super::Mode;
use crate::nn::buffer::RowBuf;
use crate::nn::params::{Params, Slot1};
use crate::nn::Real;

#[derive(Debug, Clone)]
pub struct BatchNorm1d<T> {
    /// The module name (`bn1`): buffers are saved as `{name}.running_mean` and so on.
    pub name: String,
    pub weight: Slot1,
    pub bias: Slot1,
    pub running_mean: Array1<T>,
    pub running_var: Array1<T>,
    pub num_batches_tracked: u64,
    pub momentum: f64,
    pub eps: f64,
    mean: Array1<T>,
    inv_std: Array1<T>,
    sum_dy: Array1<T>,
    sum_dy_xhat: Array1<T>,
    scale: Array1<T>,
    shift: Array1<T>,
    xhat: RowBuf<T>,
    out: RowBuf<T>,
    grad_in: RowBuf<T>,
    last_mode: Mode,
}

impl<T: Real> BatchNorm1d<T> {
    /// Registers `{name}.weight` (ones) and `{name}.bias` (zeros); momentum 0.1, eps 1e-5.
    pub fn new(params: &mut Params<T>, name: &str, features: usize) -> BatchNorm1d<T> {
        let weight = params.add_vector(&crate::nn::params::qualified(name, "weight"), features);
        let bias = params.add_vector(&crate::nn::params::qualified(name, "bias"), features);
        params.values_mut()[weight.offset..weight.offset + features].fill(T::one());
        BatchNorm1d {
            name: name.to_string(),
            weight,
            bias,
            running_mean: Array1::zeros(features),
            running_var: Array1::ones(features),
            num_batches_tracked: 0,
            momentum: 0.1,
            eps: 1e-5,
            mean: Array1::zeros(features),
            inv_std: Array1::zeros(features),
            sum_dy: Array1::zeros(features),
            sum_dy_xhat: Array1::zeros(features),
            scale: Array1::zeros(features),
            shift: Array1::zeros(features),
            xhat: RowBuf::default(),
            out: RowBuf::default(),
            grad_in: RowBuf::default(),
            last_mode: Mode::Eval,
        }
    }

    pub fn features(&self) -> usize {
        self.weight.len
    }

    /// # Panics
    /// In train mode with a batch of one row, which PyTorch refuses too.
    pub fn forward(&mut self, values: &[T], x: ArrayView2<T>, mode: Mode) -> ArrayView2<'_, T> {
        let (rows, features) = x.dim();
        assert_eq!(
            features,
            self.features(),
            "BatchNorm1d: input has {features} features, expected {}",
            self.features()
        );
        let eps = T::of(self.eps);
        match mode {
            Mode::Train => {
                assert!(
                    rows > 1,
                    "BatchNorm1d in train mode needs more than one row per batch"
                );
                let n = T::from_usize(rows).expect("batch size fits the float type");
                self.mean.fill(T::zero());
                for row in x.axis_iter(Axis(0)) {
                    Zip::from(&mut self.mean)
                        .and(&row)
                        .for_each(|m, &v| *m += v);
                }
                self.mean.mapv_inplace(|m| m / n);
                // Biased variance for normalising, two-pass for accuracy.
                self.inv_std.fill(T::zero());
                for row in x.axis_iter(Axis(0)) {
                    Zip::from(&mut self.inv_std)
                        .and(&row)
                        .and(&self.mean)
                        .for_each(|s, &v, &m| {
                            let d = v - m;
                            *s += d * d;
                        });
                }
                let momentum = T::of(self.momentum);
                let keep = T::of(1.0 - self.momentum);
                let unbias = n / (n - T::one());
                Zip::from(&mut self.inv_std)
                    .and(&mut self.running_mean)
                    .and(&mut self.running_var)
                    .and(&self.mean)
                    .for_each(|s, rm, rv, &m| {
                        let var = *s / n;
                        *rm = momentum * m + keep * *rm;
                        *rv = momentum * (var * unbias) + keep * *rv;
                        *s = T::one() / (var + eps).sqrt();
                    });
                self.num_batches_tracked += 1;
            }
            Mode::Eval => {
                Zip::from(&mut self.inv_std)
                    .and(&mut self.mean)
                    .and(&self.running_var)
                    .and(&self.running_mean)
                    .for_each(|s, m, &rv, &rm| {
                        *s = T::one() / (rv + eps).sqrt();
                        *m = rm;
                    });
            }
        }
        self.last_mode = mode;
        // PyTorch's CPU kernel: out = x * scale + shift, scale = gamma * inv_std.
        let gamma = self.weight.view(values);
        let beta = self.bias.view(values);
        Zip::from(&mut self.scale)
            .and(&mut self.shift)
            .and(&gamma)
            .and(&beta)
            .and(&self.mean)
            .and(&self.inv_std)
            .for_each(|a, c, &g, &b, &m, &s| {
                *a = g * s;
                *c = b - m * *a;
            });
        let mut xhat = self.xhat.prepare(rows, features);
        for (x_row, mut h_row) in x.axis_iter(Axis(0)).zip(xhat.axis_iter_mut(Axis(0))) {
            Zip::from(&mut h_row)
                .and(&x_row)
                .and(&self.mean)
                .and(&self.inv_std)
                .for_each(|h, &v, &m, &s| *h = (v - m) * s);
        }
        let mut out = self.out.prepare(rows, features);
        for (x_row, mut o_row) in x.axis_iter(Axis(0)).zip(out.axis_iter_mut(Axis(0))) {
            Zip::from(&mut o_row)
                .and(&x_row)
                .and(&self.scale)
                .and(&self.shift)
                .for_each(|o, &v, &a, &c| *o = v * a + c);
        }
        self.out.view()
    }

    pub fn output(&self) -> ArrayView2<'_, T> {
        self.out.view()
    }

    pub fn grad_input(&self) -> ArrayView2<'_, T> {
        self.grad_in.view()
    }

    /// Backward through the last forward (in the mode it ran in).
    pub fn backward(
        &mut self,
        values: &[T],
        grads: Option<&mut [T]>,
        dy: ArrayView2<T>,
        want_dx: bool,
    ) {
        let (rows, features) = dy.dim();
        let xhat = self.xhat.view();
        self.sum_dy.fill(T::zero());
        self.sum_dy_xhat.fill(T::zero());
        for (g_row, h_row) in dy.axis_iter(Axis(0)).zip(xhat.axis_iter(Axis(0))) {
            Zip::from(&mut self.sum_dy)
                .and(&mut self.sum_dy_xhat)
                .and(&g_row)
                .and(&h_row)
                .for_each(|sd, sdh, &g, &h| {
                    *sd += g;
                    *sdh += g * h;
                });
        }
        if let Some(grads) = grads {
            self.weight.view_mut(grads).assign(&self.sum_dy_xhat);
            self.bias.view_mut(grads).assign(&self.sum_dy);
        }
        if !want_dx {
            return;
        }
        let gamma = self.weight.view(values);
        let mut dx = self.grad_in.prepare(rows, features);
        match self.last_mode {
            Mode::Train => {
                let n = T::from_usize(rows).expect("batch size fits the float type");
                // dx = gamma * inv_std * (dy - mean(dy) - xhat * mean(dy * xhat))
                Zip::from(&mut self.scale)
                    .and(&mut self.sum_dy)
                    .and(&mut self.sum_dy_xhat)
                    .and(&gamma)
                    .and(&self.inv_std)
                    .for_each(|a, sd, sdh, &g, &s| {
                        *a = g * s;
                        *sd /= n;
                        *sdh /= n;
                    });
                for ((mut d_row, g_row), h_row) in dx
                    .axis_iter_mut(Axis(0))
                    .zip(dy.axis_iter(Axis(0)))
                    .zip(xhat.axis_iter(Axis(0)))
                {
                    Zip::from(&mut d_row)
                        .and(&g_row)
                        .and(&h_row)
                        .and(&self.scale)
                        .and(&self.sum_dy)
                        .and(&self.sum_dy_xhat)
                        .for_each(|d, &g, &h, &a, &md, &mdh| *d = a * (g - md - h * mdh));
                }
            }
            Mode::Eval => {
                for (mut d_row, g_row) in dx.axis_iter_mut(Axis(0)).zip(dy.axis_iter(Axis(0))) {
                    Zip::from(&mut d_row)
                        .and(&g_row)
                        .and(&gamma)
                        .and(&self.inv_std)
                        .for_each(|d, &g, &ga, &s| *d = g * ga * s);
                }
            }
        }
    }
}
