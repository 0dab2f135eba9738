//! The agent's settings: every field that decides how one agent learns, what each means,
//! and the rules they must meet (the learner configurations they give are the algorithm
//! table's, `agent::algorithms`).

use serde::{Deserialize, Serialize};

use super::{bad, Algo, AlgoSettings, ConfigError};
use crate::learn::algorithm::{non_negative, positive};
use crate::learn::explore::ExploreSettings;
use crate::learn::noise::NoiseConfig;
use crate::nn::AdamConfig;

/// Everything that decides how one agent learns: the settings every algorithm reads (as
/// Stable-Baselines3's off-policy base takes them: the replay buffer, the batch, gamma,
/// tau, the optimizers and networks, the warm-up, the stop rules), and the algorithm's own
/// (`algo`: TD3's, DDPG's or SAC's, each its own type beside its algorithm). In a file they
/// are one table, the algorithm's fields after the networks'. `S` is the algorithm's part
/// as read, before the algorithm is known (a `toml::Table`), or resolved (`AlgoSettings`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AgentConfig<S = AlgoSettings> {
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
    /// The algorithm's own settings.
    #[serde(flatten)]
    pub algo: S,
    pub time_limit_is_terminal: bool,
    /// Stop when the mean of the last `stop_window` returns reaches this (0 or less: never).
    pub stop_mean_return: f64,
    pub stop_window: usize,
    /// Set to 0 the subnormal Adam moments, weights and target weights each step leaves
    /// (`nn::params::flush_subnormal`): much faster on Intel CPUs, other bits than PyTorch's.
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
}

/// An agent's settings as a file holds them, before its algorithm is known: the
/// algorithm's part is the table of every field that is not a shared one.
pub type UnresolvedAgent = AgentConfig<toml::Table>;

impl<S> AgentConfig<S> {
    /// The same shared settings with the algorithm's part made by `f`.
    pub fn try_map_algo<T, E>(
        self,
        f: impl FnOnce(S) -> Result<T, E>,
    ) -> Result<AgentConfig<T>, E> {
        Ok(AgentConfig {
            buffer_size: self.buffer_size,
            batch_size: self.batch_size,
            learning_starts: self.learning_starts,
            gamma: self.gamma,
            tau: self.tau,
            actor_lr: self.actor_lr,
            critic_lr: self.critic_lr,
            critic_weight_decay: self.critic_weight_decay,
            actor_hidden: self.actor_hidden,
            critic_hidden: self.critic_hidden,
            algo: f(self.algo)?,
            time_limit_is_terminal: self.time_limit_is_terminal,
            stop_mean_return: self.stop_mean_return,
            stop_window: self.stop_window,
            flush_subnormals: self.flush_subnormals,
            random_steps: self.random_steps,
            fall_reward: self.fall_reward,
            stop_test_mean: self.stop_test_mean,
        })
    }
}

impl UnresolvedAgent {
    /// The settings of an `algo` agent: its own part read by `AlgoSettings::from_table`
    /// (what older files carry of other algorithms' fields at values that change nothing
    /// dropped), its values not yet checked.
    pub fn resolve(self, algo: Algo) -> Result<AgentConfig, ConfigError> {
        self.try_map_algo(|own| AlgoSettings::from_table(algo, own))
    }
}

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
    /// Its algorithm.
    pub fn algo(&self) -> Algo {
        self.algo.algo()
    }

    /// How TD3's or DDPG's actor explores (None: SAC samples its policy).
    pub fn explore(&self) -> Option<&ExploreSettings> {
        self.algo.explore()
    }

    pub fn explore_mut(&mut self) -> Option<&mut ExploreSettings> {
        self.algo.explore_mut()
    }

    /// The exploration noise of TD3's or DDPG's actor (None: SAC samples its policy).
    pub fn noise(&self) -> Option<NoiseConfig> {
        self.explore().map(ExploreSettings::noise)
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
        self.algo.check()
    }

    /// An Adam of learning rate `lr` with this configuration's flushing of subnormals.
    pub(in crate::agent) fn adam(&self, lr: f64) -> AdamConfig {
        AdamConfig::new(lr).with_flush_subnormals(self.flush_subnormals)
    }
}
