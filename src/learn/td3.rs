//! TD3 (Fujimoto et al. 2018), as the study's listing 8.13 runs it and Stable-Baselines3's
//! `TD3` writes it: the actor-critic update top to bottom, each of TD3's three tricks one
//! visible line (twin critics: the `min` over heads; target policy smoothing:
//! `target_noise`; delayed policy updates: `policy_delay`), its settings and its builder.
//! DDPG is this update with the tricks off (`ddpg.rs`), as SB3's DDPG subclasses TD3; the
//! parts every actor-critic shares (the min over heads, the backup, the critic step) are
//! `update.rs`'s, the exploring actor `noisy_actor.rs`'s.

use ndarray::{Array2, ArrayView2, Zip};
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use super::algorithm::{non_negative, Refused};
use super::batch::Batch;
use super::explore::{ExploreSettings, EXPLORE_FIELDS};
use super::networks::{ActorNet, CriticNet, SequentialActor, TwinCritic, ACT, OBS};
use super::update::{backup, critic_step, min_over_heads, UpdateStats};
use crate::nn::{Adam, AdamConfig, Mode, Real};
use crate::rng::Pcg64;

pub type Td3<T> = ActorCritic<T, SequentialActor<T>, TwinCritic<T>>;

/// TD3's own settings (Fujimoto et al. 2018; SB3's `TD3` arguments): the delayed actor, the
/// target policy's smoothing noise, and how its actor explores.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Td3Settings {
    /// Update the actor (and the targets) every this many critic updates.
    pub policy_delay: u64,
    /// The target policy's smoothing noise: its sigma (0: none) and its clip.
    pub target_noise: f64,
    pub target_noise_clip: f64,
    #[serde(flatten)]
    pub explore: ExploreSettings,
}

impl Td3Settings {
    pub const FIELDS: [&'static str; 9] = [
        "policy_delay",
        "target_noise",
        "target_noise_clip",
        EXPLORE_FIELDS[0],
        EXPLORE_FIELDS[1],
        EXPLORE_FIELDS[2],
        EXPLORE_FIELDS[3],
        EXPLORE_FIELDS[4],
        EXPLORE_FIELDS[5],
    ];

    /// Drops from TD3's part of a table what TD3 never reads under these settings and that
    /// changes nothing: the Ornstein-Uhlenbeck fields beside Gaussian noise, which
    /// configurations written before each algorithm had its own settings carry.
    pub fn drop_inert(table: &mut toml::Table) -> Result<(), Refused> {
        ExploreSettings::drop_inert(table);
        Ok(())
    }

    pub fn check(&self) -> Result<(), Refused> {
        if self.policy_delay == 0 {
            return Err(Refused::new("policy_delay", 0, "must be at least 1"));
        }
        non_negative("target_noise", self.target_noise)?;
        non_negative("target_noise_clip", self.target_noise_clip)?;
        self.explore.check()
    }

    /// The target policy's smoothing, None when `target_noise` is 0.
    pub fn target_noise(&self) -> Option<TargetNoise> {
        (self.target_noise > 0.0).then_some(TargetNoise {
            sigma: self.target_noise,
            clip: self.target_noise_clip,
        })
    }
}

/// Network sizes and update hyperparameters of one learner.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LearnerConfig {
    pub actor_hidden: [usize; 2],
    pub critic_hidden: [usize; 2],
    pub update: UpdateConfig,
}

/// Builds TD3's networks (actor first, then critic) from one generator.
pub fn td3<T: Real>(config: &LearnerConfig, rng: &mut Pcg64) -> Td3<T> {
    let actor = SequentialActor::td3(OBS, ACT, config.actor_hidden, rng);
    let critic = TwinCritic::new(OBS, ACT, config.critic_hidden, rng);
    ActorCritic::new(config.update, actor, critic)
}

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
