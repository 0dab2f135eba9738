//! Layering: a preset's section, then a TOML file's fields, then `--set` overrides, each
//! field checked by name, the result validated. What a file or `--set` names must be read
//! by the algorithm: a field it does not read is refused, not ignored.

use super::settings::optional_fields;
use super::{
    not_read, AgentConfig, Algo, AlgoSettings, ConfigError, Preset, RunConfig, UnresolvedAgent,
};

impl AgentConfig {
    /// Every field as TOML, those left out of config.toml at their defaults included.
    pub(super) fn table(&self) -> toml::Table {
        let mut table = toml::Table::try_from(self).expect("a config serialises");
        for (key, value) in optional_fields(self) {
            table.entry(key).or_insert(value);
        }
        table
    }

    /// The names of every field of every algorithm, as config files and `--set` spell them:
    /// the shared ones (a preset's, those left out at their defaults included) and each
    /// algorithm's own.
    pub fn field_names() -> Vec<String> {
        let shared = AgentConfig::preset(Preset::Corrected, Algo::ALL[0]).table();
        let mut names: Vec<String> = shared
            .into_iter()
            .map(|(k, _)| k)
            .chain(
                Algo::ALL
                    .into_iter()
                    .flat_map(|a| AlgoSettings::fields(a).iter().map(|f| f.to_string())),
            )
            .collect();
        names.sort();
        names.dedup();
        names
    }

    fn is_field(key: &str) -> bool {
        AgentConfig::field_names().iter().any(|name| name == key)
    }

    /// Whether `key` is a field `algo` may be given: a shared one, or one of its own.
    fn is_field_of(algo: Algo, key: &str) -> bool {
        let own = |a: Algo| AlgoSettings::fields(a).contains(&key);
        own(algo) || (AgentConfig::is_field(key) && !Algo::ALL.into_iter().any(own))
    }

    /// An `algo` agent's settings from one table of every field (its values not checked).
    pub fn from_table(algo: Algo, table: toml::Table) -> Result<AgentConfig, ConfigError> {
        let raw: UnresolvedAgent = toml::Value::Table(table)
            .try_into()
            .map_err(|e| ConfigError(e.to_string()))?;
        raw.resolve(algo)
    }

    /// The first of `given` (what a file or `--set` named) that these settings do not
    /// have, with why: a field the algorithm does not read, or reads only with other
    /// settings.
    pub(super) fn check_given<'a>(
        &self,
        given: impl IntoIterator<Item = &'a String>,
    ) -> Result<(), (usize, ConfigError)> {
        let table = self.table();
        match given
            .into_iter()
            .enumerate()
            .find(|(_, key)| !table.contains_key(key.as_str()))
        {
            Some((i, key)) => Err((i, not_read(self.algo.algo(), key))),
            None => Ok(()),
        }
    }

    /// The preset's section for `algo`; a preset without one is refused (`paper` is SAC's
    /// alone, the study's presets are TD3's and DDPG's).
    pub fn try_preset(preset: Preset, algo: Algo) -> Result<AgentConfig, ConfigError> {
        let table: toml::Table = preset.toml().parse().expect("shipped presets parse");
        let Some(toml::Value::Table(section)) = table.get(algo.name()).cloned() else {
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
        Ok(AgentConfig::from_table(algo, section).expect("shipped presets are complete"))
    }

    /// The preset's section for `algo`, which it is known to have.
    pub fn preset(preset: Preset, algo: Algo) -> AgentConfig {
        AgentConfig::try_preset(preset, algo).expect("a shipped preset of this algorithm")
    }

    /// Applies a TOML file on top: its bare fields (for every algorithm: each must be one
    /// that `algo` reads), then its `[td3]` / `[ddpg]` / `[sac]` table for `algo` (the more
    /// specific one wins); or a run's own config.toml, its `[agent]` table. Every field is
    /// checked, the other algorithms' tables' too, so that a misspelt name is reported
    /// rather than silently ignored.
    pub fn merge_toml(
        &self,
        algo: Algo,
        text: &str,
        source: &str,
    ) -> Result<AgentConfig, ConfigError> {
        let in_source = |e: ConfigError| ConfigError(format!("{source}: {e}"));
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
        let mut given = Vec::new();
        if table.contains_key("agent") {
            // A run's own config.toml: all of it must read as one (its other fields are the
            // run's, not the agent's), and it must be a run of this algorithm. Its settings
            // replace the base's whole, as that run trained with them.
            let run = RunConfig::parse(text, source)?;
            if run.algo != algo {
                return Err(ConfigError(format!(
                    "{source}: the configuration of a {} run, not {algo}",
                    run.algo
                )));
            }
            merged = run.agent.table();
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
                            if !AgentConfig::is_field_of(section, k) {
                                return Err(ConfigError(format!(
                                    "{source}: [{section}]: {}",
                                    not_read(section, k)
                                )));
                            }
                            if section == algo {
                                own.push((k.clone(), v.clone()));
                            }
                        }
                    }
                    None => {
                        known(key, "")?;
                        given.push((key.clone(), value.clone()));
                    }
                }
            }
            given.extend(own);
        }
        for (key, value) in &given {
            merged.insert(key.clone(), value.clone());
        }
        let config = AgentConfig::from_table(algo, merged).map_err(in_source)?;
        config
            .check_given(given.iter().map(|(k, _)| k))
            .map_err(|(_, e)| in_source(e))?;
        config.validate()?;
        Ok(config)
    }

    /// `key=value` overrides from the command line, values in TOML syntax. All are applied
    /// before the settings are read again, so that `exploration = "ou"` and its `ou_*`
    /// fields may come in any order; each must be a field the algorithm reads.
    pub fn with_overrides(&self, overrides: &[String]) -> Result<AgentConfig, ConfigError> {
        self.overridden(overrides, true)
    }

    /// A comparison plan's grid point applied to its settings, as the plan recorded them: a
    /// field the algorithm does not read (a plan from before each algorithm had its own
    /// settings could sweep one) is dropped as the run's own config.toml drops it, and one
    /// whose value would change another algorithm into this one refused. A new plan's points
    /// were checked with [`AgentConfig::with_overrides`].
    pub fn with_recorded_point(&self, point: &[String]) -> Result<AgentConfig, ConfigError> {
        self.overridden(point, false)
    }

    fn overridden(&self, overrides: &[String], strict: bool) -> Result<AgentConfig, ConfigError> {
        if overrides.is_empty() {
            self.validate()?;
            return Ok(self.clone());
        }
        let mut table = self.table();
        let mut given = Vec::new();
        let mut applied = Vec::new();
        for item in overrides {
            let (key, value) = item
                .split_once('=')
                .ok_or_else(|| ConfigError(format!("'{item}': expected FIELD=VALUE")))?;
            let key = key.trim();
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
            given.push(key.to_string());
            applied.push(table.clone());
        }
        let config = match AgentConfig::from_table(self.algo.algo(), table) {
            Ok(config) => config,
            Err(last) => {
                // Name the first override whose value cannot be read, with its own error.
                let first = applied.into_iter().enumerate().find_map(|(i, t)| {
                    AgentConfig::from_table(self.algo.algo(), t)
                        .err()
                        .map(|e| (i, e))
                });
                let (i, e) = first.unwrap_or((overrides.len() - 1, last));
                return Err(ConfigError(format!("'{}': {e}", overrides[i])));
            }
        };
        if strict {
            config
                .check_given(&given)
                .map_err(|(i, e)| ConfigError(format!("'{}': {e}", overrides[i])))?;
        }
        config.validate()?;
        Ok(config)
    }
}
