//! The agent's settings: every field that decides how one agent learns, what each means,
//! the rules they must meet, and the learner configurations they give.

use serde::{Deserialize, Serialize};

use super::{bad, ConfigError};
use crate::env::constants::ACT_DIM;
use crate::learn::noise::{Exploration, Increments, NoiseConfig};
use crate::learn::noisy_actor::ExploreConfig;
use crate::learn::sac::SacConfig;
use crate::learn::study::{LearnerConfig, SacLearnerConfig};
use crate::learn::{TargetNoise, UpdateConfig};
use crate::nn::AdamConfig;

/// Everything that decides how one agent learns.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AgentConfig {
    pub buffer_size: usize,
    pub batch_size: usize,
    pub learning_starts: usize,
    pub gamma: f64,
    pub tau: f64,
    pub actor_lr: f64,
    pub critic_lr: f64,
    pub critic_weight_decay: f64,
    pub actor_hidden: [usize; 2],
    pub critic_hidden: [usize; 2],
    pub policy_delay: u64,
    pub target_noise: f64,
    pub target_noise_clip: f64,
    pub exploration: Exploration,
    pub exploration_sigma: f64,
    pub ou_theta: f64,
    pub ou_increments: Increments,
    pub ou_reset_each_episode: bool,
    pub clip_actions: bool,
    pub time_limit_is_terminal: bool,
    /// Stop when the mean of the last `stop_window` returns reaches this (0 or less: never).
    pub stop_mean_return: f64,
    pub stop_window: usize,
    /// Set to 0 the subnormal Adam moments, weights and target weights each step leaves
    /// (`nn::optim::flush_subnormal`): much faster on Intel CPUs, other bits than PyTorch's.
    #[serde(default)]
    pub flush_subnormals: bool,
    /// The first this many env steps act uniformly at random and make no update, as
    /// Fujimoto's TD3 (`start_timesteps`) and SB3 (`learning_starts`) begin. 0: the study's
    /// start, the policy with noise from the first step. Left out of config.toml when 0.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub random_steps: u64,
    /// The reward stored for learning when the walker falls; the env gives -100 and every
    /// return, evaluation and solved test keeps it. A fall costs -100 against about +300
    /// for a walk, which teaches standing still (DI-engine clips it to -10, the FORK authors
    /// to -5; the environment's author advised removing it). Left out of config.toml when
    /// it is the env's -100.
    #[serde(
        default = "env_fall_reward",
        skip_serializing_if = "is_env_fall_reward"
    )]
    pub fall_reward: f64,
    /// Stop once the kept (best-evaluation) actor's solved test (the 100 test courses of
    /// seed 1000) reaches this mean: each new best evaluation that reaches it is tested.
    /// inf: never (left out of config.toml); 300 stops a run at its first solved actor.
    #[serde(default = "never", skip_serializing_if = "is_never")]
    pub stop_test_mean: f64,
    /// SAC's temperature: its Adam learning rate (absent: `critic_lr`, as CleanRL's `q_lr`),
    /// the entropy it steers towards (absent: -4, minus the action dimensions), its start
    /// (absent: 1, `log_alpha = 0`) and whether it is learned (absent: yes). Only SAC reads
    /// them, and only a SAC run may set them.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub alpha_lr: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub target_entropy: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub initial_alpha: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub autotune: Option<bool>,
}

/// The fields of an entropy temperature (SAC's), absent from every other run's config.
pub const TEMPERATURE_FIELDS: [&str; 4] =
    ["alpha_lr", "target_entropy", "initial_alpha", "autotune"];

fn never() -> f64 {
    f64::INFINITY
}

fn is_never(v: &f64) -> bool {
    *v == f64::INFINITY
}

/// What BipedalWalker gives for a fall.
pub const ENV_FALL_REWARD: f64 = -100.0;

fn env_fall_reward() -> f64 {
    ENV_FALL_REWARD
}

fn is_env_fall_reward(v: &f64) -> bool {
    v.to_bits() == ENV_FALL_REWARD.to_bits()
}

pub(super) fn is_zero(v: &u64) -> bool {
    *v == 0
}

/// Fields an older config.toml may lack, and that are written only when set: what their
/// absence means, so that overrides and files can name them.
pub(super) fn optional_fields(config: &AgentConfig) -> [(&'static str, toml::Value); 3] {
    [
        (
            "random_steps",
            toml::Value::Integer(config.random_steps as i64),
        ),
        ("fall_reward", toml::Value::Float(config.fall_reward)),
        ("stop_test_mean", toml::Value::Float(config.stop_test_mean)),
    ]
}

impl AgentConfig {
    /// The temperature fields this configuration sets, by name.
    pub fn temperature_fields_set(&self) -> Vec<&'static str> {
        let set = [
            self.alpha_lr.is_some(),
            self.target_entropy.is_some(),
            self.initial_alpha.is_some(),
            self.autotune.is_some(),
        ];
        TEMPERATURE_FIELDS
            .into_iter()
            .zip(set)
            .filter_map(|(name, is_set)| is_set.then_some(name))
            .collect()
    }

    /// Whether the env step numbered `step` (from 0) is followed by an update, the buffer
    /// then holding `stored` transitions: once it holds more than `learning_starts` and the
    /// random steps are over.
    pub fn updates_at(&self, step: u64, stored: usize) -> bool {
        stored > self.learning_starts && step >= self.random_steps
    }

    /// The updates a run of these settings has made after `env_steps`: one per env step once
    /// the replay buffer holds more than `learning_starts` transitions and the random steps
    /// are over (none when the buffer never can). Checkpoints must agree, and a published
    /// run, which keeps none, is counted so.
    pub fn updates_after(&self, env_steps: u64) -> u64 {
        if self.buffer_size as u64 > self.learning_starts as u64 {
            env_steps.saturating_sub((self.learning_starts as u64).max(self.random_steps))
        } else {
            0
        }
    }

    /// The reward stored for learning in place of the env's `reward`.
    pub fn stored_reward(&self, reward: f64, terminated: bool) -> f64 {
        if terminated && reward == ENV_FALL_REWARD {
            self.fall_reward
        } else {
            reward
        }
    }

    pub fn validate(&self) -> Result<(), ConfigError> {
        let unit = |name: &str, v: f64, low_open: bool| {
            let ok = v.is_finite() && v <= 1.0 && if low_open { v > 0.0 } else { v >= 0.0 };
            if ok {
                Ok(())
            } else {
                Err(bad(
                    name,
                    v,
                    if low_open {
                        "must lie in (0, 1]"
                    } else {
                        "must lie in [0, 1]"
                    },
                ))
            }
        };
        let non_negative = |name: &str, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(bad(name, v, "must be a finite number >= 0"))
            }
        };
        let positive = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(bad(name, v, "must be a finite number > 0"))
            }
        };
        if self.batch_size == 0 {
            return Err(bad("batch_size", 0, "must be at least 1"));
        }
        if self.batch_size < 2 {
            return Err(bad(
                "batch_size",
                self.batch_size,
                "must be at least 2 (batch-norm needs two rows)",
            ));
        }
        if self.buffer_size < self.batch_size {
            return Err(bad(
                "buffer_size",
                self.buffer_size,
                "must hold at least one batch",
            ));
        }
        if self.learning_starts < self.batch_size {
            return Err(bad(
                "learning_starts",
                self.learning_starts,
                "must be at least batch_size",
            ));
        }
        // Updates start once the buffer holds more than learning_starts transitions, and it
        // never holds more than buffer_size: such a run would train without ever learning.
        if self.buffer_size <= self.learning_starts {
            return Err(ConfigError(format!(
                "config fields 'buffer_size' = {} and 'learning_starts' = {}: updates start once the replay buffer holds more than learning_starts transitions, so buffer_size must be larger or the run never learns",
                self.buffer_size, self.learning_starts
            )));
        }
        unit("gamma", self.gamma, false)?;
        unit("tau", self.tau, true)?;
        positive("actor_lr", self.actor_lr)?;
        positive("critic_lr", self.critic_lr)?;
        non_negative("critic_weight_decay", self.critic_weight_decay)?;
        for (name, h) in [
            ("actor_hidden", self.actor_hidden),
            ("critic_hidden", self.critic_hidden),
        ] {
            if h.iter().any(|&w| w == 0 || w > 8192) {
                return Err(bad(name, format!("{h:?}"), "widths must lie in 1..=8192"));
            }
        }
        if self.policy_delay == 0 {
            return Err(bad("policy_delay", 0, "must be at least 1"));
        }
        non_negative("target_noise", self.target_noise)?;
        non_negative("target_noise_clip", self.target_noise_clip)?;
        non_negative("exploration_sigma", self.exploration_sigma)?;
        non_negative("ou_theta", self.ou_theta)?;
        if self.stop_window == 0 {
            return Err(bad("stop_window", 0, "must be at least 1"));
        }
        if self.stop_test_mean.is_nan() || self.stop_test_mean == f64::NEG_INFINITY {
            return Err(bad(
                "stop_test_mean",
                self.stop_test_mean,
                "must be a number (inf: never)",
            ));
        }
        if let Some(lr) = self.alpha_lr {
            positive("alpha_lr", lr)?;
        }
        if let Some(alpha) = self.initial_alpha {
            positive("initial_alpha", alpha)?;
        }
        if let Some(h) = self.target_entropy {
            if !h.is_finite() {
                return Err(bad("target_entropy", h, "must be finite"));
            }
        }
        if !self.fall_reward.is_finite() {
            return Err(bad("fall_reward", self.fall_reward, "must be finite"));
        }
        if !self.stop_mean_return.is_finite() {
            return Err(bad(
                "stop_mean_return",
                self.stop_mean_return,
                "must be finite",
            ));
        }
        Ok(())
    }

    /// The exploration noise of a deterministic actor (TD3's, DDPG's).
    pub fn noise(&self) -> NoiseConfig {
        NoiseConfig {
            kind: self.exploration,
            sigma: self.exploration_sigma,
            theta: self.ou_theta,
            increments: self.ou_increments,
        }
    }

    /// How a deterministic actor explores.
    pub fn explore(&self) -> ExploreConfig {
        ExploreConfig {
            noise: self.noise(),
            reset_noise_each_episode: self.ou_reset_each_episode,
            clip_actions: self.clip_actions,
        }
    }

    /// SAC's part of the configuration (its temperature's defaults where absent).
    pub fn sac(&self) -> SacLearnerConfig {
        let adam = |lr: f64| AdamConfig::new(lr).with_flush_subnormals(self.flush_subnormals);
        SacLearnerConfig {
            actor_hidden: self.actor_hidden,
            critic_hidden: self.critic_hidden,
            update: SacConfig {
                gamma: self.gamma,
                tau: self.tau,
                target_entropy: self.target_entropy.unwrap_or(-(ACT_DIM as f64)),
                autotune: self.autotune.unwrap_or(true),
                initial_log_alpha: self.initial_alpha.unwrap_or(1.0).ln(),
                flush_subnormals: self.flush_subnormals,
                actor_optimizer: adam(self.actor_lr),
                critic_optimizer: adam(self.critic_lr).with_weight_decay(self.critic_weight_decay),
                alpha_optimizer: adam(self.alpha_lr.unwrap_or(self.critic_lr)),
            },
        }
    }

    /// The learning core's part of the configuration.
    pub fn learner(&self) -> LearnerConfig {
        let target_noise = (self.target_noise > 0.0).then_some(TargetNoise {
            sigma: self.target_noise,
            clip: self.target_noise_clip,
        });
        LearnerConfig {
            actor_hidden: self.actor_hidden,
            critic_hidden: self.critic_hidden,
            update: UpdateConfig {
                gamma: self.gamma,
                tau: self.tau,
                policy_delay: self.policy_delay,
                target_noise,
                max_action: 1.0,
                flush_subnormals: self.flush_subnormals,
                actor_optimizer: AdamConfig::new(self.actor_lr)
                    .with_flush_subnormals(self.flush_subnormals),
                critic_optimizer: AdamConfig::new(self.critic_lr)
                    .with_weight_decay(self.critic_weight_decay)
                    .with_flush_subnormals(self.flush_subnormals),
            },
        }
    }
}
