//! SAC's actor (Haarnoja et al. 2018, "SAC: algorithms and applications"), with CleanRL's
//! module names: an MLP trunk (`fc1`, `fc2`, ReLU) and two heads, the mean (`fc_mean`) and the
//! log standard deviation (`fc_logstd`) of a Gaussian over the pre-squash action `u`; the
//! action is `a = tanh(u)`, sampled by reparameterisation `u = mu + sigma * eps` with the noise
//! `eps` given (drawn from the run's seeded generator by the caller).
//!
//! The log-std head is squashed into [LOG_STD_MIN, LOG_STD_MAX] with a tanh, as CleanRL does
//! (differentiable everywhere, unlike a clamp). The log-probability carries the tanh's change
//! of variables in its numerically stable form, `log(1 - tanh(u)^2) = 2 (log 2 - u -
//! softplus(-2u))`, which stays finite where `1 - a^2` rounds to zero.
//!
//! The backward pass takes dL/da and dL/dlog-pi per row and writes every parameter's
//! gradient, through both heads and the trunk; forward beside backward, as every layer here.
//!
//! Its state dict is CleanRL's `Actor`'s: the four layers and the buffers `action_scale`
//! and `action_bias`, which map tanh's (-1, 1) onto the action box. BipedalWalker's box is
//! [-1, 1], so they are 1 and 0; a file with others is refused rather than rescaled.

use ndarray::{Array2, ArrayView1, ArrayView2, Axis};

use super::networks::Network;
use crate::nn::init::torch_linear_default;
use crate::nn::serialize::{Loaded, SerializeError, TensorData};
use crate::nn::state_dict::{load_state_dict, state_dict, Match};
use crate::nn::{BatchNorm1d, Linear, Params, Real, RowBuf};
use crate::rng::Pcg64;

pub const LOG_STD_MIN: f64 = -5.0;
pub const LOG_STD_MAX: f64 = 2.0;

#[derive(Debug, Clone)]
pub struct SquashedGaussianActor<T> {
    params: Params<T>,
    /// The trunk, each Linear with its ReLU fused.
    fc1: Linear<T>,
    fc2: Linear<T>,
    mean: Linear<T>,
    log_std: Linear<T>,
    /// Per forward: pre-squash actions, actions, log-stds, stds, the log-std head's tanh,
    /// the noise used, and each row's log-probability.
    u: RowBuf<T>,
    action: RowBuf<T>,
    ls: RowBuf<T>,
    std: RowBuf<T>,
    squash: RowBuf<T>,
    eps: RowBuf<T>,
    log_prob: RowBuf<T>,
    /// Backward scratch: dL/dmu, dL/d(log-std head), dL/d(trunk output).
    d_mean: RowBuf<T>,
    d_raw: RowBuf<T>,
    d_trunk: RowBuf<T>,
}

fn softplus<T: Real>(x: T) -> T {
    // max(x, 0) + log(1 + exp(-|x|)): no overflow for large |x|.
    x.max(T::zero()) + (-x.abs()).exp().ln_1p()
}

fn constant<T: Real>(v: f64) -> T {
    T::from_f64(v).expect("a representable constant")
}

impl<T: Real> SquashedGaussianActor<T> {
    /// `obs -> hidden[0] -> hidden[1] -> (mean, log-std)`, each Linear initialised as
    /// PyTorch's `nn.Linear` default (CleanRL's actor keeps it).
    pub fn new(obs: usize, act: usize, hidden: [usize; 2], rng: &mut Pcg64) -> Self {
        let mut params = Params::new();
        let mut fc1 = Linear::new(&mut params, "fc1", obs, hidden[0]);
        let mut fc2 = Linear::new(&mut params, "fc2", hidden[0], hidden[1]);
        fc1.fuse_relu();
        fc2.fuse_relu();
        let mean = Linear::new(&mut params, "fc_mean", hidden[1], act);
        let log_std = Linear::new(&mut params, "fc_logstd", hidden[1], act);
        // In PyTorch's order of construction.
        for layer in [&fc1, &fc2, &mean, &log_std] {
            torch_linear_default(&mut params, layer.weight, layer.bias, rng);
        }
        SquashedGaussianActor {
            params,
            fc1,
            fc2,
            mean,
            log_std,
            u: RowBuf::default(),
            action: RowBuf::default(),
            ls: RowBuf::default(),
            std: RowBuf::default(),
            squash: RowBuf::default(),
            eps: RowBuf::default(),
            log_prob: RowBuf::default(),
            d_mean: RowBuf::default(),
            d_raw: RowBuf::default(),
            d_trunk: RowBuf::default(),
        }
    }

    /// Actions per row.
    pub fn actions(&self) -> usize {
        self.mean.outputs()
    }

    /// The heads' outputs for `obs`: the mean, and the log-std squashed into its range
    /// (kept in `ls`, its head's tanh in `squash`).
    fn heads(&mut self, obs: ArrayView2<T>) {
        let values = self.params.values();
        let h1 = self.fc1.forward(values, obs);
        let hidden = self.fc2.forward(values, h1);
        self.mean.forward(values, hidden);
        let raw = self.log_std.forward(values, hidden);
        let (rows, cols) = raw.dim();
        let mut squash = self.squash.prepare(rows, cols);
        let mut ls = self.ls.prepare(rows, cols);
        let half_range = constant::<T>(0.5 * (LOG_STD_MAX - LOG_STD_MIN));
        let low = constant::<T>(LOG_STD_MIN);
        for ((s, l), &r) in squash.iter_mut().zip(ls.iter_mut()).zip(raw.iter()) {
            *s = r.tanh();
            *l = low + half_range * (*s + T::one());
        }
    }

    /// A reparameterised sample for each row of `obs` with the noise `eps` (same shape as
    /// the actions): the actions `tanh(mu + sigma eps)` and their log-probabilities.
    pub fn sample(
        &mut self,
        obs: ArrayView2<T>,
        eps: ArrayView2<T>,
    ) -> (ArrayView2<'_, T>, ArrayView1<'_, T>) {
        self.heads(obs);
        let (rows, cols) = eps.dim();
        assert_eq!(self.ls.view().dim(), (rows, cols), "noise shape");
        let mu = self.mean.output();
        let ls = self.ls.view();
        let mut std = self.std.prepare(rows, cols);
        let mut u = self.u.prepare(rows, cols);
        let mut a = self.action.prepare(rows, cols);
        let mut e = self.eps.prepare(rows, cols);
        let mut log_prob = self.log_prob.prepare(rows, 1);
        let half_log_two_pi = constant::<T>(0.5 * (2.0 * std::f64::consts::PI).ln());
        let (two, ln_two, half) = (
            constant::<T>(2.0),
            constant::<T>(2f64.ln()),
            constant::<T>(0.5),
        );
        for r in 0..rows {
            let mut total = T::zero();
            for c in 0..cols {
                let s = ls[[r, c]].exp();
                let x = eps[[r, c]];
                let pre = mu[[r, c]] + s * x;
                std[[r, c]] = s;
                e[[r, c]] = x;
                u[[r, c]] = pre;
                a[[r, c]] = pre.tanh();
                // log N(u; mu, s) - log(1 - tanh(u)^2), the latter as 2 (log 2 - u - softplus(-2u)).
                let gaussian = -half * x * x - ls[[r, c]] - half_log_two_pi;
                total += gaussian - two * (ln_two - pre - softplus(-two * pre));
            }
            log_prob[[r, 0]] = total;
        }
        (
            self.action.view(),
            self.log_prob.view().index_axis_move(Axis(1), 0),
        )
    }

    /// The deterministic action `tanh(mu)` for evaluation.
    pub fn deterministic(&mut self, obs: ArrayView2<T>) -> ArrayView2<'_, T> {
        self.heads(obs);
        let mu = self.mean.output();
        let mut a = self.action.prepare(mu.nrows(), mu.ncols());
        for (a, &m) in a.iter_mut().zip(mu.iter()) {
            *a = m.tanh();
        }
        self.action.view()
    }

    /// Parameter gradients (overwritten) of the last [`Self::sample`] from `obs`, given
    /// dL/da (`d_action`, per action) and dL/dlog-pi (`d_log_prob`, per row).
    pub fn backward(
        &mut self,
        obs: ArrayView2<T>,
        d_action: ArrayView2<T>,
        d_log_prob: ArrayView1<T>,
    ) {
        let (rows, cols) = d_action.dim();
        let two = constant::<T>(2.0);
        let half_range = constant::<T>(0.5 * (LOG_STD_MAX - LOG_STD_MIN));
        {
            let (a, std, e, squash) = (
                self.action.view(),
                self.std.view(),
                self.eps.view(),
                self.squash.view(),
            );
            let mut d_mean = self.d_mean.prepare(rows, cols);
            let mut d_raw = self.d_raw.prepare(rows, cols);
            for r in 0..rows {
                let dl = d_log_prob[r];
                for c in 0..cols {
                    let y = a[[r, c]];
                    // d a/du = 1 - a^2; d log-pi/du = 2a (the tanh correction's derivative).
                    let du = d_action[[r, c]] * (T::one() - y * y) + dl * two * y;
                    d_mean[[r, c]] = du;
                    // u = mu + exp(ls) eps; log-pi holds -ls directly.
                    let d_ls = du * std[[r, c]] * e[[r, c]] - dl;
                    let t = squash[[r, c]];
                    d_raw[[r, c]] = d_ls * half_range * (T::one() - t * t);
                }
            }
        }
        let (values, grads) = self.params.split();
        let hidden = self.fc2.output();
        self.mean
            .backward(values, Some(&mut *grads), hidden, self.d_mean.view(), false);
        self.log_std
            .backward(values, Some(&mut *grads), hidden, self.d_raw.view(), false);
        // The trunk's gradient, the heads' input gradients summed: the second adds its sums
        // to the first's as it stores them, the bits of the two computed apart and added.
        let (h_rows, h_cols) = hidden.dim();
        let d_trunk = self.d_trunk.prepare(h_rows, h_cols);
        self.mean
            .input_grad_into(values, self.d_mean.view(), T::zero(), d_trunk);
        let d_trunk = self.d_trunk.view_mut();
        self.log_std
            .input_grad_into(values, self.d_raw.view(), T::one(), d_trunk);
        self.fc2.backward(
            values,
            Some(&mut *grads),
            self.fc1.output(),
            self.d_trunk.view(),
            true,
        );
        self.fc1
            .backward(values, Some(grads), obs, self.fc2.grad_input(), false);
    }
}

/// CleanRL's buffers and the value each must hold for BipedalWalker's [-1, 1] box.
const ACTION_BUFFERS: [(&str, f64); 2] = [("action_scale", 1.0), ("action_bias", 0.0)];

impl<T: Real> Network<T> for SquashedGaussianActor<T> {
    fn params(&self) -> &Params<T> {
        &self.params
    }

    fn params_mut(&mut self) -> &mut Params<T> {
        &mut self.params
    }

    fn batch_norms(&self) -> Vec<&BatchNorm1d<T>> {
        Vec::new()
    }

    fn batch_norms_mut(&mut self) -> Vec<&mut BatchNorm1d<T>> {
        Vec::new()
    }

    fn state_dict(&self) -> Vec<TensorData> {
        let mut out = state_dict(&self.params, &[]);
        let act = self.actions();
        for (name, value) in ACTION_BUFFERS {
            out.push(TensorData::new(
                name,
                &[act],
                &vec![constant::<T>(value); act],
            ));
        }
        out
    }

    /// The buffers may be absent; where present they must be 1 and 0.
    fn load_state_dict(
        &mut self,
        file: &Loaded,
        prefix: &str,
        matching: Match,
    ) -> Result<(), SerializeError> {
        let act = self.actions();
        let mut buffers = Vec::new();
        for (name, value) in ACTION_BUFFERS {
            let full = format!("{prefix}{name}");
            buffers.push(full.clone());
            if !file.contains(&full) {
                continue;
            }
            let data = file.tensor::<T>(&full, &[act])?;
            if data.iter().any(|v| v.as_f64() != value) {
                return Err(file.invalid(format!(
                    "tensor '{full}' is not {value} everywhere: an actor for another action box than BipedalWalker's [-1, 1]"
                )));
            }
        }
        // A missing tensor is named first (a file of another network lacks ours).
        let mut params = self.params.clone();
        load_state_dict(&mut params, &mut [], file, prefix, Match::Subset)?;
        if matching == Match::Strict {
            let own: Vec<String> = self
                .params
                .specs()
                .iter()
                .map(|s| format!("{prefix}{}", s.name))
                .collect();
            if let Some(extra) = file
                .names()
                .into_iter()
                .find(|n| n.starts_with(prefix) && !own.contains(n) && !buffers.contains(n))
            {
                return Err(
                    file.invalid(format!("tensor '{extra}' does not belong to this network"))
                );
            }
        }
        self.params = params;
        Ok(())
    }
}

/// The log-probability CleanRL computes (`Normal.log_prob(u) - log(1 - a^2 + 1e-6)`), for
/// checking the stable form against where both are accurate.
pub fn log_prob_cleanrl(mu: f64, log_std: f64, eps: f64) -> f64 {
    let u = mu + log_std.exp() * eps;
    let a = u.tanh();
    -0.5 * eps * eps - log_std - 0.5 * (2.0 * std::f64::consts::PI).ln() - (1.0 - a * a + 1e-6).ln()
}

/// Standard-normal noise of `shape` from `rng`, for the tests and the SAC update.
pub fn noise(rows: usize, cols: usize, rng: &mut Pcg64) -> Array2<f64> {
    use rand_distr::{Distribution, StandardNormal};
    Array2::from_shape_fn((rows, cols), |_| StandardNormal.sample(rng))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nn::gradcheck::{max_relative_error, numeric};

    fn actor() -> SquashedGaussianActor<f64> {
        SquashedGaussianActor::new(5, 3, [8, 6], &mut Pcg64::new(7, 0))
    }

    #[test]
    fn the_stable_log_prob_matches_cleanrls_form_and_stays_finite_where_it_does_not() {
        let mut a = actor();
        let mut rng = Pcg64::new(1, 0);
        let obs = noise(4, 5, &mut rng);
        let eps = noise(4, 3, &mut rng);
        let (_, lp) = a.sample(obs.view(), eps.view());
        let lp = lp.to_vec();
        let (mu, ls) = (a.mean.output().to_owned(), a.ls.view().to_owned());
        for r in 0..4 {
            let expected: f64 = (0..3)
                .map(|c| log_prob_cleanrl(mu[[r, c]], ls[[r, c]], eps[[r, c]]))
                .sum();
            // CleanRL's 1e-6 moves it by at most ~1e-6 / (1 - a^2) per dimension.
            assert!(
                (lp[r] - expected).abs() < 1e-4,
                "row {r}: {} vs {expected}",
                lp[r]
            );
        }
        // Far in the tail tanh(u) rounds to 1: CleanRL's form is capped by its 1e-6, the
        // stable form follows the exact value 2 (log 2 - |u|) + ... without a floor.
        let exact = |u: f64| 2.0 * (2f64.ln() - u - softplus(-2.0 * u));
        assert!(exact(30.0).is_finite() && exact(30.0) < -50.0);
        assert!(((1.0 - 0.3f64.tanh().powi(2)).ln() - exact(0.3)).abs() < 1e-15);
    }

    #[test]
    fn the_deterministic_action_is_the_squashed_mean_and_log_std_stays_in_range() {
        let mut a = actor();
        let mut rng = Pcg64::new(2, 0);
        let obs = noise(6, 5, &mut rng) * 50.0;
        let det = a.deterministic(obs.view()).to_owned();
        let mu = a.mean.output().to_owned();
        assert_eq!(det, mu.mapv(f64::tanh));
        assert!(a
            .ls
            .view()
            .iter()
            .all(|&l| (LOG_STD_MIN..=LOG_STD_MAX).contains(&l)));
        // Zero noise: the sample is the deterministic action.
        let zero = Array2::zeros((6, 3));
        let (sampled, _) = a.sample(obs.view(), zero.view());
        assert_eq!(sampled.to_owned(), det);
    }

    #[test]
    fn the_state_dict_is_cleanrls_and_another_action_box_is_refused() {
        use crate::nn::serialize::to_bytes;
        use std::collections::HashMap;
        let a = actor();
        let dict = a.state_dict();
        let names: Vec<&str> = dict.iter().map(|t| t.name.as_str()).collect();
        for name in [
            "fc1.weight",
            "fc_mean.bias",
            "fc_logstd.weight",
            "action_scale",
            "action_bias",
        ] {
            assert!(names.contains(&name), "{name} missing from {names:?}");
        }
        let file = |dict: &[TensorData]| {
            Loaded::from_bytes(
                "actor.safetensors".into(),
                to_bytes(dict, &HashMap::new()).unwrap(),
            )
            .unwrap()
        };
        let mut b = SquashedGaussianActor::<f64>::new(5, 3, [8, 6], &mut Pcg64::new(8, 0));
        assert_ne!(a.params.values(), b.params.values());
        b.load_state_dict(&file(&dict), "", Match::Strict).unwrap();
        assert_eq!(a.params.values(), b.params.values());
        let mut scaled = dict.clone();
        scaled.retain(|t| t.name != "action_scale");
        scaled.push(TensorData::new("action_scale", &[3], &[2.0f64, 2.0, 2.0]));
        let e = b
            .load_state_dict(&file(&scaled), "", Match::Strict)
            .unwrap_err()
            .to_string();
        assert!(e.contains("action_scale") && e.contains("[-1, 1]"), "{e}");
        let mut extra = dict;
        extra.push(TensorData::new("fc3.bias", &[3], &[0.0f64; 3]));
        let e = b
            .load_state_dict(&file(&extra), "", Match::Strict)
            .unwrap_err()
            .to_string();
        assert!(e.contains("fc3.bias"), "{e}");
    }

    /// The trunk's gradient, each head's input gradient added as it is stored, has the bits
    /// of the two computed apart and added, on every kernel, at the `paper` sizes in f32 (so
    /// that the products take training's paths).
    #[test]
    fn the_trunks_gradient_is_both_heads_input_gradients_added() {
        use crate::nn::gemm::gemm;
        use crate::nn::kernel::{with_kernel, Kernel};
        let mut rng = Pcg64::new(4, 0);
        let f32s = |rows, cols, rng: &mut Pcg64| noise(rows, cols, rng).mapv(|x| x as f32);
        let (obs, eps) = (f32s(256, 24, &mut rng), f32s(256, 4, &mut rng));
        let d_action = f32s(256, 4, &mut rng);
        let d_log_prob = f32s(256, 1, &mut rng).column(0).to_owned();
        for kernel in Kernel::supported() {
            with_kernel(kernel, || {
                let mut a =
                    SquashedGaussianActor::<f32>::new(24, 4, [256, 256], &mut Pcg64::new(9, 0));
                a.sample(obs.view(), eps.view());
                a.backward(obs.view(), d_action.view(), d_log_prob.view());
                let values = a.params.values();
                let mut mean = Array2::<f32>::zeros((256, 256));
                let mut log_std = Array2::<f32>::zeros((256, 256));
                let w = a.mean.weight.view(values);
                gemm(1.0, a.d_mean.view(), w, 0.0, mean.view_mut());
                let w = a.log_std.weight.view(values);
                gemm(1.0, a.d_raw.view(), w, 0.0, log_std.view_mut());
                let added = &mean + &log_std;
                let bits = |m: ArrayView2<f32>| m.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(a.d_trunk.view()), bits(added.view()), "{kernel}");
            });
        }
    }

    /// L = sum(w_a * a) + sum(w_l * log-pi): both paths of the backward, every parameter,
    /// against central differences.
    #[test]
    fn backward_matches_finite_differences_through_both_heads_and_the_trunk() {
        let mut a = actor();
        let mut rng = Pcg64::new(3, 0);
        let obs = noise(7, 5, &mut rng);
        let eps = noise(7, 3, &mut rng);
        let w_a = noise(7, 3, &mut rng);
        let w_l = noise(7, 1, &mut rng).column(0).to_owned();
        for (name, wa, wl) in [
            ("action path", 1.0, 0.0),
            ("log-prob path", 0.0, 1.0),
            ("both", 1.0, 1.0),
        ] {
            let (d_a, d_l) = (&w_a * wa, &w_l * wl);
            a.sample(obs.view(), eps.view());
            a.backward(obs.view(), d_a.view(), d_l.view());
            let analytic = a.params.grads().to_vec();
            let start = a.params.values().to_vec();
            let mut probe = a.clone();
            let numeric = numeric(&start, None, |x| {
                probe.params.values_mut().copy_from_slice(x);
                let (act, lp) = probe.sample(obs.view(), eps.view());
                (&act * &d_a).sum() + (&lp * &d_l).sum()
            });
            let err = max_relative_error(&analytic, &numeric);
            assert!(err < 1e-6, "{name}: max relative error {err}");
        }
    }
}
