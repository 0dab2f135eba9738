//! Run configuration: presets shipped as TOML, every field an algorithm reads overridable,
//! validated with errors that name the field. The algorithms' and presets' names are here;
//! the agent's shared settings in `settings`, each algorithm's own in `algo_settings`, how
//! presets, files and `--set` layer them in `layering`, and a run's config.toml in `run`.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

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

mod algo_settings;
mod layering;
mod run;
mod settings;

pub use algo_settings::{not_read, AlgoSettings};
pub use run::{InitFrom, ReadError, RunConfig, RunSettings};
pub use settings::{AgentConfig, UnresolvedAgent, ENV_FALL_REWARD};

#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct ConfigError(pub String);

impl From<crate::learn::algorithm::Refused> for ConfigError {
    fn from(refused: crate::learn::algorithm::Refused) -> ConfigError {
        ConfigError(refused.to_string())
    }
}

fn bad(field: &str, value: impl fmt::Display, why: &str) -> ConfigError {
    ConfigError(format!("config field '{field}' = {value}: {why}"))
}
#[cfg(test)]
#[path = "config_tests.rs"]
mod tests;
