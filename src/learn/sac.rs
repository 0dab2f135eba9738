//! The SAC update (Haarnoja et al. 2018, "SAC: algorithms and applications") on the same
//! pieces as TD3's: twin critics with a soft-updated target (TD3's critic network), Adam,
//! Polyak averaging; the actor is the squashed Gaussian of `squashed_gaussian`. Each step of
//! the update is one visible block:
//!
//! - soft target: `y = r + gamma (1 - d) (min_h Q'_h(s', a') - alpha log pi(a'|s'))`, with
//!   `a' ~ pi(.|s')` sampled with the noise `eps_next`;
//! - critics: the sum over both heads of the MSE to `y`;
//! - actor: `mean(alpha log pi(a|s) - min_h Q_h(s, a))`, `a ~ pi(.|s)` with the noise `eps`;
//! - temperature (learned in log space): `mean(-alpha (log pi(a|s) + target_entropy))`, with
//!   the actor step's log-probabilities held fixed (CleanRL's loss, on the same sample as
//!   Stable-Baselines3 uses);
//! - the critics' target moves by `tau`.
//!
//! As an [`Algorithm`] ([`SacAgent`]) it explores by sampling its own policy, acts with the
//! squashed mean, and saves four "networks": `actor` (CleanRL's `Actor`), `critic` and
//! `critic_target` (CleanRL's `qf1`/`qf2` and their targets, one file each pair), and
//! `log_alpha`; its optimizers are `actor`, `critic` and `alpha`.

use ndarray::{Array1, Array2, ArrayView2};
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use super::algorithm::{
    positive, unknown_network, Algorithm, DeterministicActor, OptimizerSlot, OptimizerView, Refused,
};
use super::batch::Batch;
use super::networks::{CriticNet, Network, TwinCritic, ACT, OBS};
use super::squashed_gaussian::SquashedGaussianActor;
use super::update::{backup, critic_step, min_over_heads, UpdateStats};
use crate::env::constants::{ACT_DIM, OBS_DIM};
use crate::nn::serialize::{Loaded, SerializeError, TensorData};
use crate::nn::state_dict::{load_state_dict, state_dict, Match};
use crate::nn::{Adam, AdamConfig, Mode, Params, Real};
use crate::rng::Pcg64;

/// SAC's own settings (SB3's `ent_coef` and `target_entropy`, CleanRL's `autotune`): its
/// entropy temperature. SAC explores by sampling its policy and updates its actor at every
/// update, so TD3's and DDPG's fields are not its.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SacSettings {
    /// The temperature's Adam learning rate (CleanRL's `q_lr`: the critics').
    pub alpha_lr: f64,
    /// The entropy it steers towards (the paper's: minus the action dimensions, -4).
    pub target_entropy: f64,
    /// Its start (1: `log_alpha = 0`).
    pub initial_alpha: f64,
    /// Whether it is learned; otherwise it stays at `initial_alpha`.
    pub autotune: bool,
}

impl SacSettings {
    pub const FIELDS: [&'static str; 4] =
        ["alpha_lr", "target_entropy", "initial_alpha", "autotune"];

    /// Drops what configurations written before each algorithm had its own settings gave
    /// SAC at values it never read: TD3's and DDPG's fields (the delay, the target noise,
    /// the exploration noise and the action clip).
    pub fn drop_inert(table: &mut toml::Table) -> Result<(), Refused> {
        for field in super::td3::Td3Settings::FIELDS {
            table.remove(field);
        }
        Ok(())
    }

    pub fn check(&self) -> Result<(), Refused> {
        positive("alpha_lr", self.alpha_lr)?;
        positive("initial_alpha", self.initial_alpha)?;
        if !self.target_entropy.is_finite() {
            return Err(Refused::new(
                "target_entropy",
                self.target_entropy,
                "must be finite",
            ));
        }
        Ok(())
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SacConfig {
    pub gamma: f64,
    pub tau: f64,
    /// The entropy the temperature steers towards (the paper's default: -dim(A)).
    pub target_entropy: f64,
    /// Learn the temperature; otherwise it stays at `exp(initial_log_alpha)`.
    pub autotune: bool,
    pub initial_log_alpha: f64,
    pub flush_subnormals: bool,
    pub actor_optimizer: AdamConfig,
    pub critic_optimizer: AdamConfig,
    pub alpha_optimizer: AdamConfig,
}

/// What one update measured.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SacStats {
    pub critic_loss: f64,
    pub mean_q: f64,
    pub actor_loss: f64,
    /// The temperature used in this update (before its own step).
    pub alpha: f64,
    /// The mean log-probability of the actor step's sample (minus the entropy estimate).
    pub mean_log_prob: f64,
}

#[derive(Debug, Clone)]
pub struct Sac<T> {
    pub config: SacConfig,
    pub actor: SquashedGaussianActor<T>,
    pub critic: TwinCritic<T>,
    pub critic_target: TwinCritic<T>,
    /// One parameter, `log_alpha`.
    pub log_alpha: Params<T>,
    pub actor_optimizer: Adam<T>,
    pub critic_optimizer: Adam<T>,
    pub alpha_optimizer: Adam<T>,
    pub updates: u64,
    eps_next: Array2<T>,
    eps: Array2<T>,
    target_q: Array2<T>,
    d_q: [Array2<T>; 2],
    d_action: Array2<T>,
    d_log_prob: Array1<T>,
    log_prob: Array1<T>,
    /// The head each row of the actor step learns through (the smaller).
    smaller: Vec<usize>,
}

impl<T: Real> Sac<T> {
    /// The critics' target starts as a copy of the critics.
    pub fn new(config: SacConfig, actor: SquashedGaussianActor<T>, critic: TwinCritic<T>) -> Self {
        let mut log_alpha = Params::new();
        let slot = log_alpha.add_vector("log_alpha", 1);
        log_alpha.values_mut()[slot.offset] = T::of(config.initial_log_alpha);
        Sac {
            actor_optimizer: Adam::new(config.actor_optimizer, actor.params()),
            critic_optimizer: Adam::new(config.critic_optimizer, critic.params()),
            alpha_optimizer: Adam::new(config.alpha_optimizer, &log_alpha),
            config,
            critic_target: critic.clone(),
            actor,
            critic,
            log_alpha,
            updates: 0,
            eps_next: Array2::zeros((0, 0)),
            eps: Array2::zeros((0, 0)),
            target_q: Array2::zeros((0, 1)),
            d_q: [Array2::zeros((0, 1)), Array2::zeros((0, 1))],
            d_action: Array2::zeros((0, 0)),
            d_log_prob: Array1::zeros(0),
            log_prob: Array1::zeros(0),
            smaller: Vec::new(),
        }
    }

    pub fn alpha(&self) -> f64 {
        self.log_alpha.values()[0].as_f64().exp()
    }

    fn size_buffers(&mut self, batch: usize, act: usize) {
        if self.target_q.nrows() != batch || self.eps.ncols() != act {
            self.eps_next = Array2::zeros((batch, act));
            self.eps = Array2::zeros((batch, act));
            self.target_q = Array2::zeros((batch, 1));
            self.d_q = [Array2::zeros((batch, 1)), Array2::zeros((batch, 1))];
            self.d_action = Array2::zeros((batch, act));
            self.d_log_prob = Array1::zeros(batch);
            self.log_prob = Array1::zeros(batch);
            self.smaller = vec![0; batch];
        }
    }

    /// One update; the noise of both samples from `rng`, standard normal, the next
    /// states' first, each row by row.
    pub fn update(&mut self, batch: &Batch<T>, rng: &mut Pcg64) -> SacStats {
        self.size_buffers(batch.len(), batch.actions.ncols());
        for z in self.eps_next.iter_mut().chain(self.eps.iter_mut()) {
            let draw: f64 = StandardNormal.sample(rng);
            *z = T::of(draw);
        }
        self.update_drawn(batch)
    }

    /// The same update with both samples' noise given (PyTorch's draws, in parity tests).
    pub fn update_with_noise(
        &mut self,
        batch: &Batch<T>,
        eps_next: ArrayView2<T>,
        eps: ArrayView2<T>,
    ) -> SacStats {
        self.size_buffers(batch.len(), batch.actions.ncols());
        self.eps_next.assign(&eps_next);
        self.eps.assign(&eps);
        self.update_drawn(batch)
    }

    fn update_drawn(&mut self, batch: &Batch<T>) -> SacStats {
        let c = self.config;
        let n = batch.len();
        let alpha = T::of(self.alpha());
        self.updates += 1;

        // Soft target: y = r + gamma (1 - d) (min_h Q'_h(s', a') - alpha log pi(a'|s')).
        let (next_action, next_log_prob) = self
            .actor
            .sample(batch.next_obs.view(), self.eps_next.view());
        self.critic_target
            .forward(batch.next_obs.view(), next_action, Mode::Train);
        min_over_heads(&self.critic_target, &mut self.target_q);
        for (t, &lp) in self.target_q.iter_mut().zip(next_log_prob.iter()) {
            *t -= alpha * lp;
        }
        backup(&mut self.target_q, batch, c.gamma);

        // Critics: MSE of each head to the target.
        let (critic_loss, mean_q) = critic_step(
            &mut self.critic,
            &mut self.critic_optimizer,
            batch,
            self.target_q.view(),
            &mut self.d_q,
        );

        // Actor: mean(alpha log pi(a|s) - min_h Q_h(s, a)), through the updated critics.
        let actor_loss = self.actor_loss_and_grads(batch.obs.view(), alpha);
        self.actor_optimizer.step(self.actor.params_mut());
        let mean_log_prob = self.log_prob.iter().map(|l| l.as_f64()).sum::<f64>() / n as f64;

        // Temperature: d/dlog_alpha mean(-alpha (log pi + target_entropy)).
        if c.autotune {
            let grad = -alpha.as_f64() * (mean_log_prob + c.target_entropy);
            self.log_alpha.grads_mut()[0] = T::of(grad);
            self.alpha_optimizer.step(&mut self.log_alpha);
        }

        self.critic_target.params_mut().soft_update_from(
            self.critic.params(),
            c.tau,
            c.flush_subnormals,
        );
        SacStats {
            critic_loss,
            mean_q,
            actor_loss,
            alpha: alpha.as_f64(),
            mean_log_prob,
        }
    }

    /// The actor loss for the sample with noise `self.eps`, its gradients written into the
    /// actor's parameters' gradients (the critics' own are not touched). Keeps the sample's
    /// log-probabilities in `self.log_prob`.
    fn actor_loss_and_grads(&mut self, obs: ArrayView2<T>, alpha: T) -> f64 {
        let n = obs.nrows();
        let inv_n = T::one() / T::from_usize(n).expect("a batch size fits");
        let (action, log_prob) = self.actor.sample(obs, self.eps.view());
        self.log_prob.assign(&log_prob);
        self.critic.forward(obs, action, Mode::Train);
        let (q1, q2) = (self.critic.q(0), self.critic.q(1));
        let mut loss = 0.0;
        for r in 0..n {
            // The smaller head carries the gradient (the first on a tie, as torch.min).
            let first = q1[[r, 0]] <= q2[[r, 0]];
            let q = if first { q1[[r, 0]] } else { q2[[r, 0]] };
            loss += (alpha * self.log_prob[r] - q).as_f64();
            self.smaller[r] = if first { 0 } else { 1 };
            // d loss / d min_h Q_h (the critic step's per-head buffer, reused for the min).
            self.d_q[0][[r, 0]] = -inv_n;
            self.d_log_prob[r] = alpha * inv_n;
        }
        let d_action = self
            .critic
            .action_grad_by_head(&self.smaller, self.d_q[0].view());
        self.d_action.assign(&d_action);
        // The actor's buffers still hold this sample (the critics ran beside them).
        self.actor
            .backward(obs, self.d_action.view(), self.d_log_prob.view());
        loss / n as f64
    }
}

/// SAC's saved networks, the actor first.
pub const NETWORKS: [&str; 4] = ["actor", "critic", "critic_target", "log_alpha"];

/// SAC on BipedalWalker, in f32, behind the [`Algorithm`] seam.
pub struct SacAgent {
    pub core: Sac<f32>,
    input: Array2<f32>,
    /// One row of exploration noise.
    eps: Array2<f32>,
}

impl SacAgent {
    pub fn new(core: Sac<f32>) -> SacAgent {
        SacAgent {
            core,
            input: Array2::zeros((1, OBS_DIM)),
            eps: Array2::zeros((1, ACT_DIM)),
        }
    }

    fn load_input(&mut self, obs: &[f32; OBS_DIM]) {
        self.input
            .row_mut(0)
            .as_slice_mut()
            .expect("row-major")
            .copy_from_slice(obs);
    }
}

impl Algorithm for SacAgent {
    fn act(&mut self, obs: &[f32; OBS_DIM]) -> [f32; ACT_DIM] {
        self.load_input(obs);
        let out = self.core.actor.deterministic(self.input.view());
        std::array::from_fn(|k| out[[0, k]])
    }

    /// A sample of the policy: `tanh(mu + sigma eps)`, `eps` standard normal, one draw per
    /// action component from `rng`.
    fn explore(&mut self, obs: &[f32; OBS_DIM], rng: &mut Pcg64) -> [f64; ACT_DIM] {
        self.load_input(obs);
        for e in self.eps.iter_mut() {
            let draw: f64 = StandardNormal.sample(rng);
            *e = draw as f32;
        }
        let (action, _) = self.core.actor.sample(self.input.view(), self.eps.view());
        std::array::from_fn(|k| action[[0, k]] as f64)
    }

    fn update(&mut self, batch: &Batch<f32>, rng: &mut Pcg64) -> UpdateStats {
        let stats = self.core.update(batch, rng);
        UpdateStats {
            critic_loss: stats.critic_loss,
            mean_q: stats.mean_q,
            actor_loss: Some(stats.actor_loss),
        }
    }

    fn updates(&self) -> u64 {
        self.core.updates
    }

    fn set_updates(&mut self, updates: u64) {
        self.core.updates = updates;
    }

    fn network_names(&self) -> &'static [&'static str] {
        &NETWORKS
    }

    fn state_dict(&self, name: &str) -> Vec<TensorData> {
        let c = &self.core;
        match name {
            "actor" => c.actor.state_dict(),
            "critic" => c.critic.state_dict(),
            "critic_target" => c.critic_target.state_dict(),
            "log_alpha" => state_dict(&c.log_alpha, &[]),
            other => unknown_network(other, &NETWORKS),
        }
    }

    fn load_network(&mut self, name: &str, file: &Loaded) -> Result<(), SerializeError> {
        let c = &mut self.core;
        match name {
            "actor" => c.actor.load_state_dict(file, "", Match::Strict),
            "critic" => c.critic.load_state_dict(file, "", Match::Strict),
            "critic_target" => c.critic_target.load_state_dict(file, "", Match::Strict),
            "log_alpha" => {
                let mut params = c.log_alpha.clone();
                load_state_dict(&mut params, &mut [], file, "", Match::Strict)?;
                c.log_alpha = params;
                Ok(())
            }
            other => unknown_network(other, &NETWORKS),
        }
    }

    fn optimizers(&self) -> Vec<OptimizerView<'_>> {
        let c = &self.core;
        vec![
            OptimizerView {
                name: "actor",
                params: c.actor.params(),
                state: &c.actor_optimizer.state,
            },
            OptimizerView {
                name: "critic",
                params: c.critic.params(),
                state: &c.critic_optimizer.state,
            },
            OptimizerView {
                name: "alpha",
                params: &c.log_alpha,
                state: &c.alpha_optimizer.state,
            },
        ]
    }

    fn optimizers_mut(&mut self) -> Vec<OptimizerSlot<'_>> {
        let c = &mut self.core;
        vec![
            OptimizerSlot {
                name: "actor",
                params: c.actor.params(),
                state: &mut c.actor_optimizer.state,
            },
            OptimizerSlot {
                name: "critic",
                params: c.critic.params(),
                state: &mut c.critic_optimizer.state,
            },
            OptimizerSlot {
                name: "alpha",
                params: &c.log_alpha,
                state: &mut c.alpha_optimizer.state,
            },
        ]
    }
}

/// A SAC actor alone: the squashed mean, `tanh(mu(s))`.
pub struct SacActorAlone {
    net: SquashedGaussianActor<f32>,
    input: Array2<f32>,
}

impl SacActorAlone {
    pub fn new(net: SquashedGaussianActor<f32>) -> SacActorAlone {
        SacActorAlone {
            net,
            input: Array2::zeros((1, OBS_DIM)),
        }
    }
}

impl DeterministicActor for SacActorAlone {
    fn act(&mut self, obs: &[f32; OBS_DIM]) -> [f32; ACT_DIM] {
        self.input
            .row_mut(0)
            .as_slice_mut()
            .expect("row-major")
            .copy_from_slice(obs);
        let out = self.net.deterministic(self.input.view());
        std::array::from_fn(|k| out[[0, k]])
    }
}

/// Network sizes and update hyperparameters of a SAC learner.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SacLearnerConfig {
    pub actor_hidden: [usize; 2],
    pub critic_hidden: [usize; 2],
    pub update: SacConfig,
}

/// Builds SAC's networks as CleanRL does: the actor, then `qf1` and `qf2` (PyTorch's default
/// initialisation), the critics' target a copy.
pub fn sac<T: Real>(config: &SacLearnerConfig, rng: &mut Pcg64) -> Sac<T> {
    let actor = SquashedGaussianActor::new(OBS, ACT, config.actor_hidden, rng);
    let critic = TwinCritic::soft_q(OBS, ACT, config.critic_hidden, rng);
    Sac::new(config.update, actor, critic)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::squashed_gaussian::noise;
    use crate::nn::gradcheck::{max_relative_error, numeric};

    fn sac() -> Sac<f64> {
        let mut rng = Pcg64::new(11, 0);
        let actor = SquashedGaussianActor::new(5, 3, [8, 8], &mut rng);
        let critic = TwinCritic::new(5, 3, [8, 8], &mut rng);
        let adam = AdamConfig::new(3e-4);
        Sac::new(
            SacConfig {
                gamma: 0.99,
                tau: 0.005,
                target_entropy: -3.0,
                autotune: true,
                initial_log_alpha: -0.7,
                flush_subnormals: false,
                actor_optimizer: adam,
                critic_optimizer: adam,
                alpha_optimizer: adam,
            },
            actor,
            critic,
        )
    }

    #[test]
    fn the_actor_loss_gradient_through_the_smaller_critic_matches_finite_differences() {
        let mut s = sac();
        let mut rng = Pcg64::new(12, 0);
        let obs = noise(9, 5, &mut rng);
        s.size_buffers(9, 3);
        s.eps.assign(&noise(9, 3, &mut rng));
        let alpha = 0.37;
        let loss = s.actor_loss_and_grads(obs.view(), alpha);
        // The loss itself: alpha log pi minus the smaller of the two heads.
        let (q1, q2) = (s.critic.q(0).to_owned(), s.critic.q(1).to_owned());
        let expected = (0..9)
            .map(|r| alpha * s.log_prob[r] - q1[[r, 0]].min(q2[[r, 0]]))
            .sum::<f64>()
            / 9.0;
        assert!((loss - expected).abs() < 1e-12, "{loss} vs {expected}");
        let analytic = s.actor.params().grads().to_vec();
        let start = s.actor.params().values().to_vec();
        let mut probe = s.clone();
        let numeric = numeric(&start, None, |x| {
            probe.actor.params_mut().values_mut().copy_from_slice(x);
            probe.actor_loss_and_grads(obs.view(), alpha)
        });
        let err = max_relative_error(&analytic, &numeric);
        assert!(err < 1e-6, "actor loss: max relative error {err}");
        // Both heads were the smaller for some rows: the min's gradient was exercised.
        let (q1, q2) = (s.critic.q(0).to_owned(), s.critic.q(1).to_owned());
        let firsts = (0..9).filter(|&r| q1[[r, 0]] <= q2[[r, 0]]).count();
        assert!(0 < firsts && firsts < 9, "{firsts} of 9 rows took Q1");
    }

    #[test]
    fn every_rows_action_gradient_goes_through_its_own_head() {
        let mut s = sac();
        let mut rng = Pcg64::new(13, 0);
        let (obs, action) = (noise(6, 5, &mut rng), noise(6, 3, &mut rng));
        let w = noise(6, 1, &mut rng);
        let heads = [0, 1, 1, 0, 1, 0];
        s.critic.forward(obs.view(), action.view(), Mode::Train);
        let analytic = s.critic.action_grad_by_head(&heads, w.view()).to_owned();
        let flat = action.iter().copied().collect::<Vec<_>>();
        let mut probe = s.critic.clone();
        let numeric = numeric(&flat, None, |a| {
            let a = Array2::from_shape_vec((6, 3), a.to_vec()).unwrap();
            probe.forward(obs.view(), a.view(), Mode::Train);
            (0..6).map(|r| w[[r, 0]] * probe.q(heads[r])[[r, 0]]).sum()
        });
        let analytic: Vec<f64> = analytic.iter().copied().collect();
        assert!(max_relative_error(&analytic, &numeric) < 1e-6);
    }

    #[test]
    fn the_temperature_rises_when_the_policy_is_too_certain_and_updates_are_reproducible() {
        let mut rng = Pcg64::new(14, 0);
        let batch = Batch {
            obs: noise(16, 5, &mut rng),
            actions: noise(16, 3, &mut rng).mapv(f64::tanh),
            rewards: noise(16, 1, &mut rng),
            next_obs: noise(16, 5, &mut rng),
            dones: Array2::from_shape_fn((16, 1), |(r, _)| if r % 5 == 0 { 1.0 } else { 0.0 }),
        };
        let (mut a, mut b) = (sac(), sac());
        // A target entropy far above what the initial policy has: alpha must grow.
        a.config.target_entropy = 50.0;
        b.config.target_entropy = 50.0;
        let before = a.log_alpha.values()[0];
        let stats = a.update(&batch, &mut Pcg64::new(15, 0));
        let step = a.log_alpha.values()[0] - before;
        assert!(stats.mean_log_prob + 50.0 > 0.0);
        // Adam's first step moves by about lr, against the gradient's sign.
        assert!((step - 3e-4).abs() < 1e-6, "log alpha moved by {step}");
        assert!(stats.critic_loss.is_finite() && stats.actor_loss.is_finite());
        // The soft target, recomputed by hand from the networks before the update.
        let mut c = sac();
        let mut r2 = Pcg64::new(16, 0);
        let (eps_next, eps) = (noise(16, 3, &mut r2), noise(16, 3, &mut r2));
        let mut copy = c.clone();
        let alpha = copy.alpha();
        let (a_next, lp_next) = copy.actor.sample(batch.next_obs.view(), eps_next.view());
        let (a_next, lp_next) = (a_next.to_owned(), lp_next.to_owned());
        copy.critic_target
            .forward(batch.next_obs.view(), a_next.view(), Mode::Train);
        let (t1, t2) = (
            copy.critic_target.q(0).to_owned(),
            copy.critic_target.q(1).to_owned(),
        );
        c.update_with_noise(&batch, eps_next.view(), eps.view());
        for r in 0..16 {
            let soft = t1[[r, 0]].min(t2[[r, 0]]) - alpha * lp_next[r];
            let y = batch.rewards[[r, 0]] + 0.99 * (1.0 - batch.dones[[r, 0]]) * soft;
            assert!(
                (c.target_q[[r, 0]] - y).abs() < 1e-12,
                "row {r}: {} vs {y}",
                c.target_q[[r, 0]]
            );
        }
        // Same seed, same noise: the same bits.
        b.update(&batch, &mut Pcg64::new(15, 0));
        assert_eq!(a.actor.params().values(), b.actor.params().values());
        assert_eq!(
            a.critic_target.params().values(),
            b.critic_target.params().values()
        );
    }
}
