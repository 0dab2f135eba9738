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
    /// Beyond the study: corrected (SAC: paper), with the departures a screening chose.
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
        AgentConfig::field_names().iter().any(|name| name == key)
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
#[path = "config_tests.rs"]
mod tests;
