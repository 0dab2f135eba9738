//! Layering: a preset's section, then a TOML file's fields, then `--set` overrides, each
//! field checked by name, the result validated.

use super::settings::optional_fields;
use super::{AgentConfig, Algo, ConfigError, Preset, RunConfig, TEMPERATURE_FIELDS};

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
}
