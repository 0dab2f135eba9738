//! Run configuration: presets shipped as TOML, every field overridable, validated with
//! errors that name the field.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::env::constants::ACT_DIM;
use crate::learn::noise::NoiseConfig;
use crate::learn::noisy_actor::ExploreConfig;
use crate::learn::sac::SacConfig;
use crate::learn::study::{LearnerConfig, SacLearnerConfig};
use crate::learn::{TargetNoise, UpdateConfig};
use crate::nn::AdamConfig;

pub const THESIS_TOML: &str = include_str!("presets/thesis.toml");
pub const CORRECTED_TOML: &str = include_str!("presets/corrected.toml");
pub const TUNED_TOML: &str = include_str!("presets/tuned.toml");
pub const PAPER_TOML: &str = include_str!("presets/paper.toml");

/// An algorithm's name; what each is and does is its row in `agent::algorithms`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Hash, PartialOrd, Ord)]
#[serde(rename_all = "lowercase")]
pub enum Algo {
    Td3,
    Ddpg,
    Sac,
}

impl Algo {
    pub const ALL: [Algo; 3] = [Algo::Td3, Algo::Ddpg, Algo::Sac];

    pub fn name(self) -> &'static str {
        match self {
            Algo::Td3 => "td3",
            Algo::Ddpg => "ddpg",
            Algo::Sac => "sac",
        }
    }
}

impl fmt::Display for Algo {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Algo {
    type Err = ConfigError;
    fn from_str(s: &str) -> Result<Algo, ConfigError> {
        let lower = s.to_ascii_lowercase();
        Algo::ALL
            .into_iter()
            .find(|a| a.name() == lower)
            .ok_or_else(|| {
                let known: Vec<&str> = Algo::ALL.into_iter().map(Algo::name).collect();
                ConfigError(format!(
                    "unknown algorithm '{lower}' (known: {})",
                    known.join(", ")
                ))
            })
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Preset {
    Thesis,
    Corrected,
    /// Beyond the study: corrected, with the departures a screening chose.
    Tuned,
    /// SAC as its paper (and CleanRL) runs it.
    Paper,
}

impl Preset {
    pub fn name(self) -> &'static str {
        match self {
            Preset::Thesis => "thesis",
            Preset::Corrected => "corrected",
            Preset::Tuned => "tuned",
            Preset::Paper => "paper",
        }
    }

    fn toml(self) -> &'static str {
        match self {
            Preset::Thesis => THESIS_TOML,
            Preset::Corrected => CORRECTED_TOML,
            Preset::Tuned => TUNED_TOML,
            Preset::Paper => PAPER_TOML,
        }
    }
}

impl FromStr for Preset {
    type Err = ConfigError;
    fn from_str(s: &str) -> Result<Preset, ConfigError> {
        match s {
            "thesis" => Ok(Preset::Thesis),
            "corrected" => Ok(Preset::Corrected),
            "tuned" => Ok(Preset::Tuned),
            "paper" => Ok(Preset::Paper),
            other => Err(ConfigError(format!(
                "unknown preset '{other}' (known: thesis, corrected, tuned, paper)"
            ))),
        }
    }
}

pub use crate::learn::noise::{Exploration, Increments};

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

fn is_zero(v: &u64) -> bool {
    *v == 0
}

/// Fields an older config.toml may lack, and that are written only when set: what their
/// absence means, so that overrides and files can name them.
fn optional_fields(config: &AgentConfig) -> [(&'static str, toml::Value); 3] {
    [
        (
            "random_steps",
            toml::Value::Integer(config.random_steps as i64),
        ),
        ("fall_reward", toml::Value::Float(config.fall_reward)),
        ("stop_test_mean", toml::Value::Float(config.stop_test_mean)),
    ]
}

#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct ConfigError(pub String);

fn bad(field: &str, value: impl fmt::Display, why: &str) -> ConfigError {
    ConfigError(format!("config field '{field}' = {value}: {why}"))
}

impl AgentConfig {
    /// Every field as TOML, those left out of config.toml at their defaults included.
    fn table(&self) -> toml::Table {
        let mut table = toml::Table::try_from(self).expect("a config serialises");
        for (key, value) in optional_fields(self) {
            table.entry(key).or_insert(value);
        }
        table
    }

    /// The names of every field, as config files and `--set` spell them.
    pub fn field_names() -> Vec<String> {
        let mut names: Vec<String> = AgentConfig::preset(Preset::Corrected, Algo::Td3)
            .table()
            .keys()
            .cloned()
            .collect();
        names.extend(TEMPERATURE_FIELDS.iter().map(|f| f.to_string()));
        names.sort();
        names
    }

    /// The names of the fields this configuration sets (SAC's only where given).
    fn is_field(key: &str) -> bool {
        TEMPERATURE_FIELDS.contains(&key)
            || AgentConfig::preset(Preset::Corrected, Algo::Td3)
                .table()
                .contains_key(key)
    }

    /// The preset's section for `algo`; a preset without one is refused (`paper` is SAC's
    /// alone, the study's presets are TD3's and DDPG's).
    pub fn try_preset(preset: Preset, algo: Algo) -> Result<AgentConfig, ConfigError> {
        let table: toml::Table = preset.toml().parse().expect("shipped presets parse");
        let Some(section) = table.get(algo.name()).cloned() else {
            let has: Vec<&str> = Algo::ALL
                .into_iter()
                .filter(|a| table.contains_key(a.name()))
                .map(Algo::name)
                .collect();
            return Err(ConfigError(format!(
                "preset '{}' has no settings for {algo} (it has: {})",
                preset.name(),
                has.join(", ")
            )));
        };
        Ok(section.try_into().expect("shipped presets are complete"))
    }

    /// The preset's section for `algo`, which it is known to have.
    pub fn preset(preset: Preset, algo: Algo) -> AgentConfig {
        AgentConfig::try_preset(preset, algo).expect("a shipped preset of this algorithm")
    }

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

    /// Applies a TOML file on top: its bare fields (for every algorithm), then its `[td3]` /
    /// `[ddpg]` table for `algo` (the more specific one wins); or a run's own config.toml,
    /// its `[agent]` table. Every field is checked, the other algorithm's table's too, so
    /// that a misspelt name is reported rather than silently ignored.
    pub fn merge_toml(
        &self,
        algo: Algo,
        text: &str,
        source: &str,
    ) -> Result<AgentConfig, ConfigError> {
        let table: toml::Table = text
            .parse()
            .map_err(|e| ConfigError(format!("{source}: not valid TOML: {e}")))?;
        let mut merged = self.table();
        let known = |key: &str, place: &str| {
            if AgentConfig::is_field(key) {
                Ok(())
            } else {
                Err(ConfigError(format!(
                    "{source}: unknown config field '{key}'{place}"
                )))
            }
        };
        let mut fields = Vec::new();
        if let Some(agent) = table.get("agent") {
            // A run's own config.toml: all of it must read as one (its other fields are the
            // run's, not the agent's), and it must be a run of this algorithm.
            let run: RunConfig =
                toml::from_str(text).map_err(|e| ConfigError(format!("{source}: {e}")))?;
            if run.algo != algo {
                return Err(ConfigError(format!(
                    "{source}: the configuration of a {} run, not {algo}",
                    run.algo
                )));
            }
            let agent = agent.as_table().expect("a run's config parsed");
            fields.extend(agent.iter().map(|(k, v)| (k.clone(), v.clone())));
        } else {
            let mut own = Vec::new();
            for (key, value) in &table {
                let section = Algo::ALL.into_iter().find(|a| a.name() == key);
                match section {
                    Some(section) => {
                        let toml::Value::Table(t) = value else {
                            return Err(ConfigError(format!(
                                "{source}: [{section}] must be a table"
                            )));
                        };
                        for (k, v) in t {
                            known(k, &format!(" in [{section}]"))?;
                            if section == algo {
                                own.push((k.clone(), v.clone()));
                            }
                        }
                    }
                    None => {
                        known(key, "")?;
                        fields.push((key.clone(), value.clone()));
                    }
                }
            }
            fields.extend(own);
        }
        for (key, value) in fields {
            known(&key, "")?;
            merged.insert(key, value);
        }
        let config: AgentConfig = toml::Value::Table(merged)
            .try_into()
            .map_err(|e| ConfigError(format!("{source}: {e}")))?;
        config.validate()?;
        Ok(config)
    }

    /// `key=value` overrides from the command line, values in TOML syntax.
    pub fn with_overrides(&self, overrides: &[String]) -> Result<AgentConfig, ConfigError> {
        let mut config = self.clone();
        for item in overrides {
            let (key, value) = item
                .split_once('=')
                .ok_or_else(|| ConfigError(format!("'{item}': expected FIELD=VALUE")))?;
            let key = key.trim();
            let mut table = config.table();
            if !AgentConfig::is_field(key) {
                return Err(ConfigError(format!(
                    "'{item}': unknown config field '{key}'"
                )));
            }
            let parsed: toml::Value = format!("v = {}", value.trim())
                .parse::<toml::Table>()
                .ok()
                .and_then(|t| t.get("v").cloned())
                .unwrap_or_else(|| toml::Value::String(value.trim().to_string()));
            table.insert(key.to_string(), parsed);
            config = toml::Value::Table(table)
                .try_into()
                .map_err(|e| ConfigError(format!("'{item}': {e}")))?;
        }
        config.validate()?;
        Ok(config)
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

/// One training run: what `walker train` was asked to do.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunConfig {
    pub algo: Algo,
    pub preset: Preset,
    pub episodes: u64,
    pub seed: u64,
    pub hardcore: bool,
    /// Evaluate every this many episodes (0: never during training).
    pub eval_every: u64,
    /// Evaluate after the episode in which the env steps pass a multiple of this (0: by
    /// episodes only). Left out of config.toml when 0.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub eval_every_steps: u64,
    pub eval_episodes: u64,
    pub checkpoint_every: u64,
    /// Stop after the episode in which the run's env steps reach this (0: no bound).
    #[serde(default)]
    pub max_env_steps: u64,
    pub physics: String,
    /// The numeric kernel and the CPU that created the run (`walker train` on another
    /// machine may resume it: every kernel computes the same bits).
    #[serde(default)]
    pub kernel: String,
    #[serde(default)]
    pub cpu: String,
    pub agent: AgentConfig,
    /// Where the four networks started when not from the seed (`walker train --init-from`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub init_from: Option<InitFrom>,
}

/// What a comparison plans each of an algorithm's runs with, and `walker verify` checks
/// each run's config.toml against: everything but the seed, the episode count and the
/// records of where and how it ran.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunSettings {
    pub preset: Preset,
    pub hardcore: bool,
    pub eval_every: u64,
    #[serde(default, skip_serializing_if = "is_zero")]
    pub eval_every_steps: u64,
    pub eval_episodes: u64,
    pub checkpoint_every: u64,
    pub max_env_steps: u64,
    pub agent: AgentConfig,
}

impl RunSettings {
    /// The configuration of run `seed` of `algo`, `episodes` long, on this machine's
    /// physics and kernel.
    pub fn run_config(&self, algo: Algo, seed: u64, episodes: u64) -> RunConfig {
        RunConfig {
            algo,
            preset: self.preset,
            episodes,
            seed,
            hardcore: self.hardcore,
            eval_every: self.eval_every,
            eval_every_steps: self.eval_every_steps,
            eval_episodes: self.eval_episodes,
            checkpoint_every: self.checkpoint_every,
            max_env_steps: self.max_env_steps,
            physics: crate::physics::backend_name().to_string(),
            kernel: crate::nn::kernel::active().name().to_string(),
            cpu: crate::nn::kernel::cpu_name(),
            agent: self.agent.clone(),
            init_from: None,
        }
    }
}

/// Another run's final checkpoint that a run's four networks were loaded from (the replay
/// buffer, the noise and the optimizers start afresh, as the study's `pretrained=True`
/// does), with each weights file's SHA-256 so that the run can be audited and repeated.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitFrom {
    /// The source: as given to `walker train --init-from`; in a comparison's planned run,
    /// its pretraining run's folder relative to this run's folder (`../td3-seed0-pretrain`).
    pub checkpoint: String,
    /// Network role (`actor`, `actor_target`, ...) -> SHA-256 of its file, hex. Empty in a
    /// planned run whose source has not finished yet: filled in when the run starts.
    #[serde(default)]
    pub sha256: std::collections::BTreeMap<String, String>,
}

impl RunConfig {
    pub fn to_toml(&self) -> String {
        let mut text = String::from("# The effective configuration of this run (walker train).\n");
        text.push_str(&toml::to_string_pretty(self).expect("a config serialises"));
        text
    }

    pub fn from_toml(text: &str, source: &str) -> Result<RunConfig, ConfigError> {
        let config: RunConfig =
            toml::from_str(text).map_err(|e| ConfigError(format!("{source}: {e}")))?;
        config
            .agent
            .validate()
            .map_err(|e| ConfigError(format!("{source}: {e}")))?;
        Ok(config)
    }

    /// Its settings, as a comparison's plan records them.
    pub fn settings(&self) -> RunSettings {
        RunSettings {
            preset: self.preset,
            hardcore: self.hardcore,
            eval_every: self.eval_every,
            eval_every_steps: self.eval_every_steps,
            eval_episodes: self.eval_episodes,
            checkpoint_every: self.checkpoint_every,
            max_env_steps: self.max_env_steps,
            agent: self.agent.clone(),
        }
    }

    /// Whether the run evaluates after its `episode`-th episode, which took its env steps
    /// from `steps_before` to `steps_after`: every `eval_every` episodes, and after each
    /// episode in which the env steps pass a multiple of `eval_every_steps`.
    pub fn evaluates_after(&self, episode: u64, steps_before: u64, steps_after: u64) -> bool {
        let by_episode = self.eval_every > 0 && episode.is_multiple_of(self.eval_every);
        let by_steps = self.eval_every_steps > 0
            && steps_after / self.eval_every_steps > steps_before / self.eval_every_steps;
        by_episode || by_steps
    }

    /// Whether the env-step bound (`max_env_steps`, 0: none) ends the run after `env_steps`.
    pub fn bound_reached(&self, env_steps: u64) -> bool {
        self.max_env_steps > 0 && env_steps >= self.max_env_steps
    }

    /// The one rule for a finished run: after `episode` episodes and `env_steps` env steps,
    /// `stopped` by its stop rule, a run asked for `episodes` episodes (its own, or a plan's)
    /// has nothing left to do when it has them all, stopped, or reached its env-step bound.
    pub fn finished(&self, episodes: u64, episode: u64, env_steps: u64, stopped: bool) -> bool {
        episode >= episodes || stopped || self.bound_reached(env_steps)
    }

    /// Seed of the evaluation environment: a different stream from the training env's.
    pub fn eval_seed(&self) -> u64 {
        self.seed.wrapping_add(1_000_003)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn updates_start_once_the_buffer_holds_more_than_learning_starts() {
        let mut agent = AgentConfig::preset(Preset::Thesis, Algo::Td3);
        agent.learning_starts = 100;
        assert_eq!(agent.updates_after(0), 0);
        assert_eq!(agent.updates_after(100), 0);
        assert_eq!(agent.updates_after(101), 1);
        assert_eq!(agent.updates_after(91_640), 91_540);
        // A buffer that can never hold more than learning_starts never updates.
        agent.buffer_size = 100;
        assert_eq!(agent.updates_after(91_640), 0);
    }

    #[test]
    fn random_steps_delay_the_first_update() {
        let mut agent = AgentConfig::preset(Preset::Corrected, Algo::Td3);
        agent.random_steps = 10_000;
        assert_eq!(agent.updates_after(10_000), 0);
        assert_eq!(agent.updates_after(10_001), 1);
        assert!(!agent.updates_at(9_999, 10_000) && agent.updates_at(10_000, 10_001));
        // learning_starts still counts when it is the later of the two.
        agent.random_steps = 50;
        assert_eq!(agent.updates_after(150), 50);
        assert!(!agent.updates_at(60, 61) && agent.updates_at(100, 101));
    }

    #[test]
    fn only_a_fall_is_stored_with_fall_reward() {
        let mut agent = AgentConfig::preset(Preset::Corrected, Algo::Td3);
        assert_eq!(
            agent.stored_reward(-100.0, true),
            -100.0,
            "the env's by default"
        );
        agent.fall_reward = -10.0;
        assert_eq!(agent.stored_reward(-100.0, true), -10.0);
        assert_eq!(
            agent.stored_reward(-0.5, true),
            -0.5,
            "the end of the course"
        );
        assert_eq!(agent.stored_reward(-100.0, false), -100.0);
        let e = agent
            .with_overrides(&["fall_reward=nan".into()])
            .unwrap_err()
            .to_string();
        assert!(e.contains("'fall_reward'"), "{e}");
    }

    #[test]
    fn evaluations_follow_episodes_and_env_steps() {
        let mut run = RunSettings {
            preset: Preset::Corrected,
            hardcore: false,
            eval_every: 0,
            eval_every_steps: 10_000,
            eval_episodes: 20,
            checkpoint_every: 10,
            max_env_steps: 0,
            agent: AgentConfig::preset(Preset::Corrected, Algo::Td3),
        }
        .run_config(Algo::Td3, 0, 100);
        assert!(!run.evaluates_after(3, 8_000, 9_999));
        assert!(run.evaluates_after(4, 9_999, 10_000));
        assert!(
            run.evaluates_after(9, 19_000, 31_000),
            "two multiples passed: one evaluation"
        );
        assert!(!run.evaluates_after(10, 30_000, 30_500));
        run.eval_every = 5;
        assert!(run.evaluates_after(10, 30_000, 30_500));
        run.eval_every_steps = 0;
        assert!(!run.evaluates_after(9, 19_000, 31_000));
    }

    #[test]
    fn a_run_is_finished_by_its_episodes_its_stop_rule_or_its_env_step_bound() {
        let mut run = RunSettings {
            preset: Preset::Corrected,
            hardcore: false,
            eval_every: 0,
            eval_every_steps: 0,
            eval_episodes: 5,
            checkpoint_every: 10,
            max_env_steps: 0,
            agent: AgentConfig::preset(Preset::Corrected, Algo::Td3),
        }
        .run_config(Algo::Td3, 0, 500);
        assert!(
            !run.finished(500, 499, 10_000_000, false),
            "no bound: episodes only"
        );
        assert!(run.finished(500, 500, 1, false));
        assert!(run.finished(500, 3, 1, true), "stopped by its rule");
        assert!(!run.finished(600, 500, 1, false), "a plan asking for more");
        run.max_env_steps = 200_000;
        assert!(!run.bound_reached(199_999) && run.bound_reached(200_000));
        assert!(!run.finished(500, 10, 199_999, false));
        assert!(run.finished(500, 10, 200_731, false), "past the bound");
    }

    #[test]
    fn fields_at_their_defaults_stay_out_of_config_toml_and_can_be_set() {
        let agent = AgentConfig::preset(Preset::Corrected, Algo::Td3);
        let text = toml::to_string(&agent).unwrap();
        for field in ["random_steps", "fall_reward", "stop_test_mean"] {
            assert!(
                !text.contains(field),
                "{field} written at its default: {text}"
            );
        }
        assert_eq!(agent.stop_test_mean, f64::INFINITY, "never, by default");
        let set = agent
            .with_overrides(&[
                "random_steps=10000".into(),
                "fall_reward=-10".into(),
                "stop_test_mean=300".into(),
            ])
            .unwrap();
        assert_eq!((set.random_steps, set.fall_reward), (10_000, -10.0));
        assert_eq!(set.stop_test_mean, 300.0);
        assert!(agent
            .with_overrides(&["stop_test_mean=nan".into()])
            .is_err());
        let text = toml::to_string(&set).unwrap();
        assert!(text.contains("random_steps = 10000") && text.contains("fall_reward = -10.0"));
        let read: AgentConfig = toml::from_str(&text).unwrap();
        assert_eq!(read, set);
        let merged = agent
            .merge_toml(
                Algo::Td3,
                "[td3]
random_steps = 500
",
                "my.toml",
            )
            .unwrap();
        assert_eq!(merged.random_steps, 500);
    }

    #[test]
    fn presets_carry_the_study_settings() {
        let td3 = AgentConfig::preset(Preset::Thesis, Algo::Td3);
        assert_eq!(td3.buffer_size, 50_000);
        assert_eq!(td3.policy_delay, 2);
        assert!(td3.time_limit_is_terminal);
        let ddpg = AgentConfig::preset(Preset::Thesis, Algo::Ddpg);
        assert_eq!(ddpg.buffer_size, 1_000_000);
        assert_eq!(ddpg.ou_increments, Increments::Uniform);
        assert!(!ddpg.clip_actions);
        let fixed = AgentConfig::preset(Preset::Corrected, Algo::Ddpg);
        assert_eq!(fixed.ou_increments, Increments::Normal);
        assert!(fixed.ou_reset_each_episode && !fixed.time_limit_is_terminal);
        // Corrected differs from thesis only where the bugs were.
        let mut expect = ddpg.clone();
        expect.ou_increments = Increments::Normal;
        expect.ou_reset_each_episode = true;
        expect.clip_actions = true;
        expect.time_limit_is_terminal = false;
        assert_eq!(fixed, expect);
        let mut t = td3.clone();
        t.time_limit_is_terminal = false;
        assert_eq!(AgentConfig::preset(Preset::Corrected, Algo::Td3), t);
        // Both flush subnormals (Intel's microcode assists made the thesis preset's DDPG take
        // hours); `flush_subnormals = false` keeps PyTorch's arithmetic.
        assert!(
            td3.flush_subnormals && ddpg.flush_subnormals,
            "the thesis preset flushes subnormals too"
        );
    }

    #[test]
    fn tuned_is_corrected_with_the_departures_it_names() {
        for algo in [Algo::Td3, Algo::Ddpg] {
            let mut expect = AgentConfig::preset(Preset::Corrected, algo);
            expect.fall_reward = -10.0;
            expect.random_steps = 10_000;
            expect.stop_mean_return = 0.0;
            if algo == Algo::Td3 {
                expect.buffer_size = 200_000;
            }
            assert_eq!(AgentConfig::preset(Preset::Tuned, algo), expect, "{algo}");
        }
        for field in [
            "fall_reward = -10",
            "random_steps = 10000",
            "stop_mean_return = 0",
            "buffer_size = 200000",
        ] {
            assert!(
                TUNED_TOML.contains(&format!("#   {field}")),
                "{field} not explained"
            );
        }
        assert_eq!("tuned".parse::<Preset>().unwrap(), Preset::Tuned);
    }

    #[test]
    fn overrides_and_files_name_what_is_wrong() {
        let base = AgentConfig::preset(Preset::Thesis, Algo::Td3);
        let c = base
            .with_overrides(&["tau=0.01".into(), "actor_hidden=[64, 64]".into()])
            .unwrap();
        assert_eq!(c.tau, 0.01);
        assert_eq!(c.actor_hidden, [64, 64]);
        let e = base
            .with_overrides(&["taux=1".into()])
            .unwrap_err()
            .to_string();
        assert!(e.contains("unknown config field 'taux'"), "{e}");
        let e = base
            .with_overrides(&["tau=2".into()])
            .unwrap_err()
            .to_string();
        assert!(e.contains("'tau' = 2"), "{e}");
        let e = base
            .with_overrides(&["gamma=\"x\"".into()])
            .unwrap_err()
            .to_string();
        assert!(e.contains("gamma"), "{e}");
        let e = base
            .merge_toml(Algo::Td3, "[td3]\nbatch_size = 0\n", "my.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("batch_size"), "{e}");
        let e = base
            .merge_toml(Algo::Td3, "[td3]\nfoo = 1\n", "my.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("my.toml") && e.contains("'foo'"), "{e}");
        // A buffer that never holds more than learning_starts transitions never learns.
        for set in [
            "buffer_size=100",
            "learning_starts=50000",
            "learning_starts=60000",
        ] {
            let e = base.with_overrides(&[set.into()]).unwrap_err().to_string();
            assert!(
                e.contains("'buffer_size' = ") && e.contains("'learning_starts' = "),
                "{e}"
            );
        }
        let e = base
            .merge_toml(Algo::Td3, "[td3]\nbuffer_size = 100\n", "my.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("'buffer_size' = 100"), "{e}");
        let c = base
            .merge_toml(Algo::Td3, "gamma = 0.9\n", "flat.toml")
            .unwrap();
        assert_eq!(c.gamma, 0.9);
        // Bare fields apply to every algorithm, the algorithm's own table on top of them.
        let mixed = "gamma = 0.9\ntau = 0.5\n[td3]\ntau = 0.01\n";
        let c = base.merge_toml(Algo::Td3, mixed, "mixed.toml").unwrap();
        assert_eq!((c.gamma, c.tau), (0.9, 0.01));
        let ddpg = AgentConfig::preset(Preset::Thesis, Algo::Ddpg);
        let c = ddpg.merge_toml(Algo::Ddpg, mixed, "mixed.toml").unwrap();
        assert_eq!((c.gamma, c.tau), (0.9, 0.5));
        // A misspelt field is named wherever it is, the other algorithm's table included.
        for (text, place) in [
            ("gamam = 0.9\n[td3]\ntau = 0.01\n", "'gamam'"),
            ("[td3]\ngamam = 0.9\n", "'gamam' in [td3]"),
            ("[ddpg]\ngamam = 0.9\n", "'gamam' in [ddpg]"),
        ] {
            let e = base
                .merge_toml(Algo::Td3, text, "my.toml")
                .unwrap_err()
                .to_string();
            assert!(e.contains("my.toml") && e.contains(place), "{e}");
        }
        let e = base
            .merge_toml(Algo::Td3, "td3 = 1\n", "my.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("[td3] must be a table"), "{e}");
    }

    #[test]
    fn run_config_round_trips_through_toml() {
        let run = RunConfig {
            algo: Algo::Ddpg,
            preset: Preset::Thesis,
            episodes: 5,
            seed: 3,
            hardcore: false,
            eval_every: 0,
            eval_every_steps: 0,
            eval_episodes: 10,
            checkpoint_every: 1,
            max_env_steps: 0,
            physics: "x".into(),
            kernel: "portable".into(),
            cpu: "test".into(),
            agent: AgentConfig::preset(Preset::Thesis, Algo::Ddpg),
            init_from: None,
        };
        let text = run.to_toml();
        assert_eq!(RunConfig::from_toml(&text, "c").unwrap(), run);
    }
}
