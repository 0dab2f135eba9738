//! One actor-critic core for both algorithms, as Stable-Baselines3 writes DDPG as TD3 with
//! the tricks switched off. Each TD3 trick is one visible line below:
//! twin critics (`min` over heads), target policy smoothing (`target_noise`), delayed policy
//! updates (`policy_delay`). DDPG: one head, no smoothing, delay 1.

use ndarray::{Array2, ArrayView2, Zip};
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use super::batch::Batch;
use super::networks::{ActorNet, CriticNet};
use crate::nn::loss::mse_with_grad;
use crate::nn::{Adam, AdamConfig, Mode, Real};
use crate::rng::Pcg64;

/// Target policy smoothing: clipped Gaussian noise on the target actor's action.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TargetNoise {
    pub sigma: f64,
    pub clip: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct UpdateConfig {
    pub gamma: f64,
    pub tau: f64,
    /// Update the actor (and the targets) every `policy_delay` critic updates.
    pub policy_delay: u64,
    pub target_noise: Option<TargetNoise>,
    pub max_action: f64,
    /// Soft updates set subnormal target weights to 0 (as the optimizers do when theirs say).
    pub flush_subnormals: bool,
    pub actor_optimizer: AdamConfig,
    pub critic_optimizer: AdamConfig,
}

/// What one update measured (the actor loss only on updates that trained the actor).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct UpdateStats {
    pub critic_loss: f64,
    pub mean_q: f64,
    pub actor_loss: Option<f64>,
}

/// Networks, targets, optimizers and every scratch buffer of one learner.
#[derive(Debug, Clone)]
pub struct ActorCritic<T, A, C> {
    pub config: UpdateConfig,
    pub actor: A,
    pub actor_target: A,
    pub critic: C,
    pub critic_target: C,
    pub actor_optimizer: Adam<T>,
    pub critic_optimizer: Adam<T>,
    /// Critic updates done so far (the listing's `total_it`).
    pub updates: u64,
    next_action: Array2<T>,
    /// Standard-normal draws of the target smoothing noise, one per next action element.
    target_z: Array2<T>,
    target_q: Array2<T>,
    d_q: [Array2<T>; 2],
    d_actor_q: Array2<T>,
    d_action: Array2<T>,
}

impl<T: Real, A: ActorNet<T>, C: CriticNet<T>> ActorCritic<T, A, C> {
    /// Targets start as copies of their networks (the listing's `deepcopy`, or the same seed).
    pub fn new(config: UpdateConfig, actor: A, critic: C) -> ActorCritic<T, A, C> {
        assert!(config.policy_delay >= 1, "policy_delay must be at least 1");
        let actor_optimizer = Adam::new(config.actor_optimizer, actor.params());
        let critic_optimizer = Adam::new(config.critic_optimizer, critic.params());
        ActorCritic {
            config,
            actor_target: actor.clone(),
            critic_target: critic.clone(),
            actor,
            critic,
            actor_optimizer,
            critic_optimizer,
            updates: 0,
            next_action: Array2::zeros((0, 0)),
            target_z: Array2::zeros((0, 0)),
            target_q: Array2::zeros((0, 1)),
            d_q: [Array2::zeros((0, 1)), Array2::zeros((0, 1))],
            d_actor_q: Array2::zeros((0, 1)),
            d_action: Array2::zeros((0, 0)),
        }
    }

    fn size_buffers(&mut self, batch: usize, act: usize) {
        if self.target_q.nrows() != batch || self.next_action.ncols() != act {
            self.next_action = Array2::zeros((batch, act));
            self.target_z = Array2::zeros((batch, act));
            self.target_q = Array2::zeros((batch, 1));
            self.d_q = [Array2::zeros((batch, 1)), Array2::zeros((batch, 1))];
            self.d_actor_q = Array2::from_elem((batch, 1), T::of(-1.0 / batch as f64));
            self.d_action = Array2::zeros((batch, act));
        }
    }

    /// One critic update, and on every `policy_delay`-th call an actor update and soft
    /// updates of both targets. Noise for target smoothing comes from `rng`, drawn row by
    /// row (the order the batch's next actions are stored in).
    pub fn update(&mut self, batch: &Batch<T>, rng: &mut Pcg64) -> UpdateStats {
        self.size_buffers(batch.len(), batch.actions.ncols());
        if self.config.target_noise.is_some() {
            for z in self.target_z.iter_mut() {
                let draw: f64 = StandardNormal.sample(rng);
                *z = T::of(draw);
            }
        }
        self.update_drawn(batch)
    }

    /// The same update with the target smoothing noise's standard-normal draws given
    /// (`[batch, action]`, ignored without target smoothing): PyTorch's `randn`, in the
    /// parity tests.
    pub fn update_with_noise(&mut self, batch: &Batch<T>, z: ArrayView2<T>) -> UpdateStats {
        self.size_buffers(batch.len(), batch.actions.ncols());
        self.target_z.assign(&z);
        self.update_drawn(batch)
    }

    fn update_drawn(&mut self, batch: &Batch<T>) -> UpdateStats {
        let c = self.config;
        let n = batch.len();
        self.updates += 1;

        // Targets: y = r + gamma * (1 - done) * min_h Q'_h(s', pi'(s') + noise).
        self.next_action.assign(
            &self
                .actor_target
                .forward(batch.next_obs.view(), Mode::Train),
        );
        if let Some(noise) = c.target_noise {
            let (sigma, clip, max) = (T::of(noise.sigma), T::of(noise.clip), T::of(c.max_action));
            Zip::from(&mut self.next_action)
                .and(&self.target_z)
                .for_each(|a, &z| {
                    let eps = (z * sigma).max(-clip).min(clip);
                    *a = (*a + eps).max(-max).min(max);
                });
        }
        self.critic_target
            .forward(batch.next_obs.view(), self.next_action.view(), Mode::Train);
        min_over_heads(&self.critic_target, &mut self.target_q);
        backup(&mut self.target_q, batch, c.gamma);

        // Critic: sum over heads of MSE to the target.
        let (critic_loss, mean_q) = critic_step(
            &mut self.critic,
            &mut self.critic_optimizer,
            batch,
            self.target_q.view(),
            &mut self.d_q,
        );

        // Delayed policy update: ascend Q1(s, pi(s)), then move both targets by tau.
        let mut actor_loss = None;
        if self.updates.is_multiple_of(c.policy_delay) {
            let action = self.actor.forward(batch.obs.view(), Mode::Train);
            let q = self
                .critic
                .forward_q1(batch.obs.view(), action.view(), Mode::Train);
            actor_loss = Some(-q.iter().map(|v| v.as_f64()).sum::<f64>() / n as f64);
            let d_action =
                self.critic
                    .action_grad_q1(batch.obs.view(), action, self.d_actor_q.view());
            self.d_action.assign(&d_action);
            self.actor.backward(batch.obs.view(), self.d_action.view());
            self.actor_optimizer.step(self.actor.params_mut());
            self.critic_target.params_mut().soft_update_from(
                self.critic.params(),
                c.tau,
                c.flush_subnormals,
            );
            self.actor_target.params_mut().soft_update_from(
                self.actor.params(),
                c.tau,
                c.flush_subnormals,
            );
        }
        UpdateStats {
            critic_loss,
            mean_q,
            actor_loss,
        }
    }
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
