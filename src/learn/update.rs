//! The parts every actor-critic update here shares (TD3's and DDPG's in `td3.rs`, SAC's in
//! `sac.rs`): the min over a critic's heads, the Bellman backup, and the critic's step (each
//! head regressed on the target by MSE, one Adam step).

use ndarray::{Array2, ArrayView2, Zip};

use super::batch::Batch;
use super::networks::CriticNet;
use crate::nn::loss::mse_with_grad;
use crate::nn::{Adam, Mode, Real};

/// What one update measured (the actor loss only on updates that trained the actor).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct UpdateStats {
    pub critic_loss: f64,
    pub mean_q: f64,
    pub actor_loss: Option<f64>,
}

/// `out = min_h Q_h` over the critic's heads after its forward (the first head alone for
/// one).
pub(crate) fn min_over_heads<T: Real, C: CriticNet<T>>(critic: &C, out: &mut Array2<T>) {
    out.assign(&critic.q(0));
    for h in 1..critic.heads() {
        Zip::from(&mut *out)
            .and(&critic.q(h))
            .for_each(|t, &q| *t = t.min(q));
    }
}

/// The Bellman backup in place: `y = r + gamma (1 - done) * y`, `y` holding the next
/// states' value.
pub(crate) fn backup<T: Real>(target: &mut Array2<T>, batch: &Batch<T>, gamma: f64) {
    let gamma = T::of(gamma);
    Zip::from(target)
        .and(&batch.rewards)
        .and(&batch.dones)
        .for_each(|t, &r, &d| *t = r + (T::one() - d) * gamma * *t);
}

/// The critic half every actor-critic shares: each head regressed on `target_q` by MSE (the
/// heads' losses summed), dL/dQ in `d_q`, one optimizer step. The summed loss and the first
/// head's mean Q, before the step.
pub(crate) fn critic_step<T: Real, C: CriticNet<T>>(
    critic: &mut C,
    optimizer: &mut Adam<T>,
    batch: &Batch<T>,
    target_q: ArrayView2<T>,
    d_q: &mut [Array2<T>; 2],
) -> (f64, f64) {
    let heads = critic.heads();
    critic.forward(batch.obs.view(), batch.actions.view(), Mode::Train);
    let mut critic_loss = 0.0;
    for (h, d) in d_q.iter_mut().enumerate().take(heads) {
        critic_loss += mse_with_grad(critic.q(h), target_q, d.view_mut()).as_f64();
    }
    let mean_q = critic.q(0).iter().map(|q| q.as_f64()).sum::<f64>() / batch.len() as f64;
    let views: [ArrayView2<T>; 2] = [d_q[0].view(), d_q[1].view()];
    critic.backward(batch.obs.view(), batch.actions.view(), &views[..heads]);
    optimizer.step(critic.params_mut());
    (critic_loss, mean_q)
}
