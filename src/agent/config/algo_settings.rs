//! Each algorithm's own settings beside the shared ones: which fields are whose, how a
//! table's are read (older files' fields of other algorithms dropped where they change
//! nothing), and the rules of each. The settings types live beside their algorithms
//! (`learn::td3`, `learn::ddpg`, `learn::sac`); this is where configuration meets
//! them, below the algorithm table (`agent::algorithms`), which builds learners from them.

use serde::Serialize;

use super::{Algo, ConfigError};
use crate::learn::ddpg::DdpgSettings;
use crate::learn::explore::ExploreSettings;
use crate::learn::sac::SacSettings;
use crate::learn::td3::Td3Settings;

/// An algorithm's own settings, beside the shared ones in `AgentConfig`; in a file, its
/// fields in the same table as theirs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(untagged)]
pub enum AlgoSettings {
    Td3(Td3Settings),
    Ddpg(DdpgSettings),
    Sac(SacSettings),
}

impl AlgoSettings {
    pub fn algo(&self) -> Algo {
        match self {
            AlgoSettings::Td3(_) => Algo::Td3,
            AlgoSettings::Ddpg(_) => Algo::Ddpg,
            AlgoSettings::Sac(_) => Algo::Sac,
        }
    }

    /// `algo`'s own fields, as config files and `--set` spell them.
    pub fn fields(algo: Algo) -> &'static [&'static str] {
        match algo {
            Algo::Td3 => &Td3Settings::FIELDS,
            Algo::Ddpg => &DdpgSettings::FIELDS,
            Algo::Sac => &SacSettings::FIELDS,
        }
    }

    /// `algo`'s settings from the fields of a table that are not shared ones: what files
    /// written before each algorithm had its own settings carry of other algorithms' fields
    /// at values that change nothing dropped, such a field at a value that would be refused,
    /// and every other field one of its own.
    pub fn from_table(algo: Algo, mut own: toml::Table) -> Result<AlgoSettings, ConfigError> {
        match algo {
            Algo::Td3 => Td3Settings::drop_inert(&mut own),
            Algo::Ddpg => DdpgSettings::drop_inert(&mut own),
            Algo::Sac => SacSettings::drop_inert(&mut own),
        }?;
        if let Some(key) = own
            .keys()
            .find(|k| !Self::fields(algo).contains(&k.as_str()))
        {
            return Err(not_read(algo, key));
        }
        Ok(match algo {
            Algo::Td3 => AlgoSettings::Td3(own_settings(own)?),
            Algo::Ddpg => AlgoSettings::Ddpg(own_settings(own)?),
            Algo::Sac => AlgoSettings::Sac(own_settings(own)?),
        })
    }

    /// Its rules (the shared settings' are `AgentConfig::validate`'s).
    pub fn check(&self) -> Result<(), ConfigError> {
        Ok(match self {
            AlgoSettings::Td3(own) => own.check(),
            AlgoSettings::Ddpg(own) => own.check(),
            AlgoSettings::Sac(own) => own.check(),
        }?)
    }

    /// How TD3's or DDPG's actor explores (None: SAC samples its policy).
    pub fn explore(&self) -> Option<&ExploreSettings> {
        match self {
            AlgoSettings::Td3(own) => Some(&own.explore),
            AlgoSettings::Ddpg(own) => Some(&own.explore),
            AlgoSettings::Sac(_) => None,
        }
    }

    pub fn explore_mut(&mut self) -> Option<&mut ExploreSettings> {
        match self {
            AlgoSettings::Td3(own) => Some(&mut own.explore),
            AlgoSettings::Ddpg(own) => Some(&mut own.explore),
            AlgoSettings::Sac(_) => None,
        }
    }
}

fn own_settings<S: serde::de::DeserializeOwned>(own: toml::Table) -> Result<S, ConfigError> {
    toml::Value::Table(own)
        .try_into()
        .map_err(|e| ConfigError(e.to_string()))
}

/// Why `algo` refuses the field `key`: another algorithm's, one it reads only with other
/// settings of its own (the Ornstein-Uhlenbeck fields beside Gaussian noise), or no field
/// at all.
pub fn not_read(algo: Algo, key: &str) -> ConfigError {
    let label = |a: Algo| a.name().to_uppercase();
    let owners: Vec<Algo> = Algo::ALL
        .into_iter()
        .filter(|&a| AlgoSettings::fields(a).contains(&key))
        .collect();
    ConfigError(if owners.contains(&algo) {
        format!(
            "config field '{key}' is not read by {} with these settings (the Ornstein-Uhlenbeck fields need exploration = \"ou\")",
            label(algo)
        )
    } else if let Some(&first) = owners.first() {
        let names: Vec<String> = owners.iter().map(|&a| label(a)).collect();
        format!(
            "config field '{key}' is {}'s, which {} does not read (in a comparison, a config file's [{first}] table gives it to {} alone)",
            names.join("'s and "),
            label(algo),
            label(first),
        )
    } else {
        format!("unknown config field '{key}'")
    })
}
