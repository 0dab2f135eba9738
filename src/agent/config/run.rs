//! One run's configuration (its config.toml), the settings a comparison plans its runs
//! with, and the record of where a run's networks started.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::settings::is_zero;
use super::{AgentConfig, Algo, ConfigError, Preset, UnresolvedAgent};

/// One training run: what `walker train` was asked to do. `A` is its agent's settings,
/// resolved (`AgentConfig`) or as a file holds them before its algorithm is read.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunConfig<A = AgentConfig> {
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
    pub agent: A,
    /// Where the four networks started when not from the seed (`walker train --init-from`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub init_from: Option<InitFrom>,
}

/// What a comparison plans each of an algorithm's runs with, and `walker verify` checks
/// each run's config.toml against: everything but the seed, the episode count and the
/// records of where and how it ran.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunSettings<A = AgentConfig> {
    pub preset: Preset,
    pub hardcore: bool,
    pub eval_every: u64,
    #[serde(default, skip_serializing_if = "is_zero")]
    pub eval_every_steps: u64,
    pub eval_episodes: u64,
    pub checkpoint_every: u64,
    pub max_env_steps: u64,
    pub agent: A,
}

impl RunSettings<UnresolvedAgent> {
    /// The settings of `algo`'s runs, its agent's read as that algorithm's.
    pub fn resolve(self, algo: Algo) -> Result<RunSettings, ConfigError> {
        Ok(RunSettings {
            preset: self.preset,
            hardcore: self.hardcore,
            eval_every: self.eval_every,
            eval_every_steps: self.eval_every_steps,
            eval_episodes: self.eval_episodes,
            checkpoint_every: self.checkpoint_every,
            max_env_steps: self.max_env_steps,
            agent: self.agent.resolve(algo)?,
        })
    }
}

impl RunConfig<UnresolvedAgent> {
    /// The configuration, its agent's settings read as its algorithm's.
    fn resolve(self) -> Result<RunConfig, ConfigError> {
        Ok(RunConfig {
            algo: self.algo,
            preset: self.preset,
            episodes: self.episodes,
            seed: self.seed,
            hardcore: self.hardcore,
            eval_every: self.eval_every,
            eval_every_steps: self.eval_every_steps,
            eval_episodes: self.eval_episodes,
            checkpoint_every: self.checkpoint_every,
            max_env_steps: self.max_env_steps,
            physics: self.physics,
            kernel: self.kernel,
            cpu: self.cpu,
            agent: self.agent.resolve(self.algo)?,
            init_from: self.init_from,
        })
    }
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

/// The first line of every config.toml.
const HEADER: &str = "# The effective configuration of this run (walker train).\n";

impl RunConfig {
    pub fn to_toml(&self) -> String {
        let mut text = String::from(HEADER);
        text.push_str(&toml::to_string_pretty(self).expect("a config serialises"));
        text
    }

    /// The settings of a config.toml's `text` as the run recorded them, its header line
    /// left out: what reports show, so that a run keeps the words it was configured in
    /// (files before each algorithm had its own settings list every algorithm's fields).
    pub fn recorded(text: &str) -> &str {
        text.strip_prefix(HEADER).unwrap_or(text)
    }

    /// The file a run folder keeps its configuration in, from the run's start.
    pub const FILE: &'static str = "config.toml";

    /// Where the run in `dir` keeps its configuration.
    pub fn path(dir: &Path) -> PathBuf {
        dir.join(Self::FILE)
    }

    /// A configuration from TOML, its values checked against today's rules; `source`
    /// names it in errors.
    pub fn from_toml(text: &str, source: &str) -> Result<RunConfig, ConfigError> {
        let config = Self::parse(text, source)?;
        config
            .agent
            .validate()
            .map_err(|e| ConfigError(format!("{source}: {e}")))?;
        Ok(config)
    }

    /// A configuration from TOML as written, its values not checked (`AgentConfig::validate`
    /// does that): every field there and none unknown.
    pub fn parse(text: &str, source: &str) -> Result<RunConfig, ConfigError> {
        let in_source = |e: &dyn std::fmt::Display| ConfigError(format!("{source}: {e}"));
        let raw: RunConfig<UnresolvedAgent> = toml::from_str(text).map_err(|e| in_source(&e))?;
        raw.resolve().map_err(|e| in_source(&e))
    }

    /// The configuration of the run in `dir` as written: reading is apart from validating,
    /// so that a run configured before a rule was added can still be verified, reported
    /// and used as a source; what trains again asks for [`RunConfig::read_valid`].
    pub fn read(dir: &Path) -> Result<RunConfig, ReadError> {
        Ok(Self::read_with_text(dir)?.0)
    }

    /// [`RunConfig::read`], with the file's text.
    pub fn read_with_text(dir: &Path) -> Result<(RunConfig, String), ReadError> {
        let path = Self::path(dir);
        let text = std::fs::read_to_string(&path).map_err(|source| ReadError::Io {
            path: path.clone(),
            source,
        })?;
        let config = Self::parse(&text, &path.display().to_string())?;
        Ok((config, text))
    }

    /// The configuration of the run in `dir`, which must meet today's rules: a run that
    /// trains on.
    pub fn read_valid(dir: &Path) -> Result<RunConfig, ReadError> {
        let config = Self::read(dir)?;
        config
            .agent
            .validate()
            .map_err(|e| ConfigError(format!("{}: {e}", Self::path(dir).display())))?;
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

/// Why a run folder's config.toml could not be used.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    #[error("{}: cannot read the run's configuration", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error(transparent)]
    Invalid(#[from] ConfigError),
}
