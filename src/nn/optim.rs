//! Adam with PyTorch's semantics (`torch.optim.Adam`, single-tensor path), and AdamW.

use serde::{Deserialize, Serialize};

use super::buffer::LineVec;
use super::params::{flush_subnormal, Params};
use super::Real;

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AdamConfig {
    pub lr: f64,
    pub beta1: f64,
    pub beta2: f64,
    pub eps: f64,
    pub weight_decay: f64,
    /// AdamW: decay the weights directly instead of adding `weight_decay * param` to the
    /// gradient (PyTorch's `Adam(weight_decay=...)` is the L2 form, which the study used).
    pub decoupled: bool,
    /// Set subnormal moments and weights to 0 after each step ([`flush_subnormal`]).
    pub flush_subnormals: bool,
}

impl AdamConfig {
    pub fn new(lr: f64) -> AdamConfig {
        AdamConfig {
            lr,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            weight_decay: 0.0,
            decoupled: false,
            flush_subnormals: false,
        }
    }

    pub fn with_flush_subnormals(self, flush_subnormals: bool) -> AdamConfig {
        AdamConfig {
            flush_subnormals,
            ..self
        }
    }

    pub fn with_weight_decay(self, weight_decay: f64) -> AdamConfig {
        AdamConfig {
            weight_decay,
            ..self
        }
    }
}

/// The moments and step count; `exp_avg` and `exp_avg_sq` follow the Params layout (and,
/// like the parameters, start on a cache line, so that the pass's vectors line up).
#[derive(Debug, Clone, PartialEq)]
pub struct AdamState<T> {
    pub step: u64,
    pub exp_avg: LineVec<T>,
    pub exp_avg_sq: LineVec<T>,
}

impl<T: Real> AdamState<T> {
    /// Step `step`, both moments 0, for `params`' layout.
    pub fn zeroed(step: u64, params: &Params<T>) -> AdamState<T> {
        AdamState {
            step,
            exp_avg: LineVec::filled(params.len(), T::zero()),
            exp_avg_sq: LineVec::filled(params.len(), T::zero()),
        }
    }
}

#[derive(Debug, Clone)]
pub struct Adam<T> {
    pub config: AdamConfig,
    pub state: AdamState<T>,
}

impl<T: Real> Adam<T> {
    pub fn new(config: AdamConfig, params: &Params<T>) -> Adam<T> {
        Adam {
            config,
            state: AdamState::zeroed(0, params),
        }
    }

    /// One step over every parameter, from the gradients in `params`.
    ///
    /// # Panics
    /// When `params` is not the layout this optimizer was made for.
    pub fn step(&mut self, params: &mut Params<T>) {
        assert_eq!(
            params.len(),
            self.state.exp_avg.len(),
            "Adam: parameters changed size"
        );
        let c = self.config;
        self.state.step += 1;
        let step = self.state.step as f64;
        let bias_correction1 = 1.0 - c.beta1.powf(step);
        let bias_correction2 = 1.0 - c.beta2.powf(step);
        let step_size = T::of(c.lr / bias_correction1);
        let bias_correction2_sqrt = T::of(bias_correction2.sqrt());
        let eps = T::of(c.eps);
        let weight_decay = T::of(c.weight_decay);
        let decay_factor = T::of(1.0 - c.lr * c.weight_decay);
        let one_minus_beta1 = T::of(1.0 - c.beta1);
        let beta2 = T::of(c.beta2);
        let one_minus_beta2 = T::of(1.0 - c.beta2);
        let l2 = c.weight_decay != 0.0 && !c.decoupled;
        let decoupled = c.weight_decay != 0.0 && c.decoupled;
        // lerp's branch depends on the weight only, so it is decided once, outside the loop.
        let near_start = one_minus_beta1.abs() < T::of(0.5);
        let (values, grads) = params.split_mut();
        let (m, v) = (&mut self.state.exp_avg[..], &mut self.state.exp_avg_sq[..]);
        let k = Rule {
            flush: c.flush_subnormals,
            l2,
            decoupled,
            near_start,
            weight_decay,
            decay_factor,
            one_minus_beta1,
            beta2,
            one_minus_beta2,
            step_size,
            bias_correction2_sqrt,
            eps,
        };
        let kernel = crate::nn::kernel::active();
        crate::nn::threads::elementwise([values, m, v], grads, &|[values, m, v], grads| {
            kernel.dispatch(AdamPass {
                rule: k,
                values,
                grads,
                m,
                v,
            })
        });
    }
}

/// One Adam pass as a `pulp` operation: `with_simd` is always inlined into the function
/// compiled for the detected instruction set (a closure would not be, reliably).
struct AdamPass<'a, T> {
    rule: Rule<T>,
    values: &'a mut [T],
    grads: &'a [T],
    m: &'a mut [T],
    v: &'a mut [T],
}

impl<T: Real> pulp::WithSimd for AdamPass<'_, T> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        self.rule.run(self.values, self.grads, self.m, self.v);
    }
}

/// The element-wise Adam update, branch-free inside its loop so that it vectorizes.
#[derive(Clone, Copy)]
struct Rule<T> {
    flush: bool,
    l2: bool,
    decoupled: bool,
    near_start: bool,
    weight_decay: T,
    decay_factor: T,
    one_minus_beta1: T,
    beta2: T,
    one_minus_beta2: T,
    step_size: T,
    bias_correction2_sqrt: T,
    eps: T,
}

impl<T: Real> Rule<T> {
    #[inline(always)]
    fn run(&self, values: &mut [T], grads: &[T], m: &mut [T], v: &mut [T]) {
        if self.flush {
            self.dispatch::<true>(values, grads, m, v)
        } else {
            self.dispatch::<false>(values, grads, m, v)
        }
    }

    #[inline(always)]
    fn dispatch<const FLUSH: bool>(&self, values: &mut [T], grads: &[T], m: &mut [T], v: &mut [T]) {
        match (self.l2, self.decoupled, self.near_start) {
            (true, _, true) => self.pass::<true, false, true, FLUSH>(values, grads, m, v),
            (true, _, false) => self.pass::<true, false, false, FLUSH>(values, grads, m, v),
            (false, true, true) => self.pass::<false, true, true, FLUSH>(values, grads, m, v),
            (false, true, false) => self.pass::<false, true, false, FLUSH>(values, grads, m, v),
            (false, false, true) => self.pass::<false, false, true, FLUSH>(values, grads, m, v),
            (false, false, false) => self.pass::<false, false, false, FLUSH>(values, grads, m, v),
        }
    }

    #[inline(always)]
    fn pass<const L2: bool, const DECOUPLED: bool, const NEAR_START: bool, const FLUSH: bool>(
        &self,
        values: &mut [T],
        grads: &[T],
        m: &mut [T],
        v: &mut [T],
    ) {
        let k = *self;
        for (((p, &g), m), v) in values
            .iter_mut()
            .zip(grads)
            .zip(m.iter_mut())
            .zip(v.iter_mut())
        {
            // Each new value in a local, stored once: stored and then flushed in place, the
            // flush compiled to a masked store, microcoded on AMD (5x the pass's time).
            let mut weight = *p;
            if DECOUPLED {
                weight *= k.decay_factor;
            }
            let g = if L2 { g + k.weight_decay * weight } else { g };
            // torch.lerp(m, g, 1 - beta1) as its CPU kernel computes it.
            let m_new = if NEAR_START {
                *m + k.one_minus_beta1 * (g - *m)
            } else {
                g - (g - *m) * (T::one() - k.one_minus_beta1)
            };
            let v_new = *v * k.beta2 + k.one_minus_beta2 * g * g;
            let denom = v_new.sqrt() / k.bias_correction2_sqrt + k.eps;
            weight -= k.step_size * (m_new / denom);
            let keep = |x: T| if FLUSH { flush_subnormal(x) } else { x };
            *m = keep(m_new);
            *v = keep(v_new);
            *p = keep(weight);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_step_moves_each_weight_by_about_lr() {
        let mut p = Params::<f64>::new();
        p.add_vector("w", 3);
        p.values_mut().copy_from_slice(&[1.0, -2.0, 0.5]);
        p.grads_mut().copy_from_slice(&[0.3, -4.0, 1e-3]);
        let mut adam = Adam::new(AdamConfig::new(0.01), &p);
        adam.step(&mut p);
        // With bias correction the first update is lr * g / (|g| + eps'): about lr * sign(g).
        let moved: Vec<f64> = p
            .values()
            .iter()
            .zip([1.0, -2.0, 0.5])
            .map(|(a, b)| a - b)
            .collect();
        for (d, g) in moved.iter().zip([0.3, -4.0, 1e-3f64]) {
            assert!(
                (d + 0.01 * g.signum()).abs() < 1e-6,
                "moved {d} for grad {g}"
            );
        }
        assert_eq!(adam.state.step, 1);
    }

    /// The first moment of a weight whose gradient stops (a unit that no longer fires)
    /// decays by beta1 each step into subnormal floats; with the flush it reaches 0
    /// instead, and the other weight's numbers do not change.
    #[test]
    fn subnormals_are_kept_unless_flushed() {
        let run = |flush: bool| {
            let mut p = Params::<f32>::new();
            p.add_vector("w", 2);
            p.values_mut().copy_from_slice(&[0.5, 0.5]);
            let mut adam = Adam::new(AdamConfig::new(0.01).with_flush_subnormals(flush), &p);
            for step in 0..200 {
                let first = if step == 0 { 1e-30 } else { 0.0 };
                p.grads_mut().copy_from_slice(&[first, 0.25]);
                adam.step(&mut p);
            }
            (p, adam)
        };
        let subnormal = |x: f32| x != 0.0 && x.abs() < f32::MIN_POSITIVE;
        let (kept, kept_adam) = run(false);
        let (flushed, flushed_adam) = run(true);
        assert!(
            subnormal(kept_adam.state.exp_avg[0]),
            "{:e}",
            kept_adam.state.exp_avg[0]
        );
        assert_eq!(flushed_adam.state.exp_avg[0], 0.0);
        for x in flushed
            .values()
            .iter()
            .chain(&flushed_adam.state.exp_avg)
            .chain(&flushed_adam.state.exp_avg_sq)
        {
            assert!(!subnormal(*x), "{x:e} left subnormal");
        }
        assert_eq!(kept.values()[1], flushed.values()[1]);
        assert_eq!(kept_adam.state.exp_avg[1], flushed_adam.state.exp_avg[1]);
    }

    #[test]
    fn l2_adds_to_the_gradient_and_adamw_decays_the_weight() {
        let mut p = Params::<f64>::new();
        p.add_vector("w", 1);
        p.values_mut()[0] = 2.0;
        let mut adam = Adam::new(AdamConfig::new(0.1).with_weight_decay(0.5), &p);
        adam.step(&mut p);
        // Zero gradient, but L2 gives g = 1: the first step is -lr.
        assert!((p.values()[0] - 1.9).abs() < 1e-6);
        let mut q = Params::<f64>::new();
        q.add_vector("w", 1);
        q.values_mut()[0] = 2.0;
        let mut adamw = Adam::new(
            AdamConfig {
                decoupled: true,
                ..AdamConfig::new(0.1).with_weight_decay(0.5)
            },
            &q,
        );
        adamw.step(&mut q);
        assert!((q.values()[0] - 2.0 * (1.0 - 0.05)).abs() < 1e-12);
    }
}
