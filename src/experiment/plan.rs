//! What a comparison is: its algorithms, seeds and phases, each run's folder, and the plan
//! file (`compare.toml`) that lets any engine, or a later `--resume`, find them again.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::ExperimentError;
use crate::agent::config::{ConfigError, UnresolvedAgent};
use crate::agent::verify::Expected;
use crate::agent::{AgentConfig, Algo, RunSettings};

pub const PLAN_FILE: &str = "compare.toml";

/// What the comparison was asked to do, kept in its folder.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, bound(deserialize = "A: Deserialize<'de>"))]
pub struct ComparePlan<A = AgentConfig> {
    pub algos: Vec<Algo>,
    pub seeds: Vec<u64>,
    /// Episodes of each measured run.
    pub episodes: u64,
    /// Episodes of a pretraining run before each measured run, which starts from its final
    /// networks (the study's protocol: 1500, then 500 measured); 0 for none.
    #[serde(default)]
    pub pretrain_episodes: u64,
    pub test_episodes: u64,
    pub test_seed: u64,
    /// A sweep (`--grid FIELD=V1,V2`): every combination of the axes' values is a group of
    /// runs, one a seed; empty for none.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub grid: Vec<GridAxis>,
    /// Per algorithm, the settings its runs were planned with before grid values (preset,
    /// `--config` and `--set` applied): what each run's config.toml is verified against,
    /// and what a run folder that went missing is planned again from. Empty in plans
    /// written before they were recorded.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub settings: BTreeMap<String, RunSettings<A>>,
    /// Runs copied from other comparisons (`--reuse`): run folder name -> where from.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub reused: BTreeMap<String, String>,
}

/// One swept config field and its values, as given (`tau`, `["0.005", "0.01"]`).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GridAxis {
    pub field: String,
    pub values: Vec<String>,
}

/// A point of the grid: a value per swept field (empty without a grid).
pub type Point = Vec<(String, String)>;

/// A value as it may appear in a folder name: `[64, 64]` -> `64x64`, `0.01` -> `0.01`.
fn for_name(value: &str) -> String {
    value
        .chars()
        .filter(|c| !matches!(c, '[' | ']' | ' ' | '"' | '\''))
        .map(|c| match c {
            ',' => 'x',
            c if c.is_ascii_alphanumeric() || matches!(c, '.' | '-' | '_' | '+') => c,
            _ => '_',
        })
        .collect()
}

/// Which part of the study's protocol a run is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// From the seed, for `pretrain_episodes`; its networks start the measured run.
    Pretrain,
    /// The run the report measures.
    Measured,
}

/// One training run of the comparison.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RunSpec {
    pub algo: Algo,
    pub seed: u64,
    pub phase: Phase,
    /// Its grid point's values (applied after the preset, --config and --set).
    pub point: Point,
}

impl RunSpec {
    /// Its folder's name inside the comparison's: `td3-seed0`, `td3-seed0-pretrain`,
    /// `td3-tau=0.01-seed0` in a sweep.
    pub fn name(&self) -> String {
        let mut name = self.algo.to_string();
        for (field, value) in &self.point {
            name.push_str(&format!("-{field}={}", for_name(value)));
        }
        name.push_str(&format!("-seed{}", self.seed));
        if self.phase == Phase::Pretrain {
            name.push_str("-pretrain");
        }
        name
    }

    /// Its group in the report: `TD3`, or `TD3 tau=0.01` in a sweep.
    pub fn group(&self) -> String {
        let mut group = self.algo.name().to_uppercase();
        for (field, value) in &self.point {
            group.push_str(&format!(" {field}={value}"));
        }
        group
    }

    /// How progress and errors name it: `td3 seed 0`, `td3 seed 0 (pretraining)`.
    pub fn label(&self) -> String {
        let mut label = self.algo.to_string();
        for (field, value) in &self.point {
            label.push_str(&format!(" {field}={value}"));
        }
        label.push_str(&format!(" seed {}", self.seed));
        if self.phase == Phase::Pretrain {
            label.push_str(" (pretraining)");
        }
        label
    }

    /// The pretraining run a measured run starts from, under a plan with pretraining.
    pub fn pretraining(&self) -> RunSpec {
        RunSpec {
            phase: Phase::Pretrain,
            ..self.clone()
        }
    }

    /// Where a measured run's networks come from under the protocol: its pretraining run's
    /// folder, relative to its own (the comparison may be moved or reached by another path).
    pub fn pretraining_source(&self) -> PathBuf {
        Path::new("..").join(self.pretraining().name())
    }

    /// Its grid values as `--set` overrides (`tau=0.01`).
    pub fn overrides(&self) -> Vec<String> {
        self.point.iter().map(|(f, v)| format!("{f}={v}")).collect()
    }
}

impl ComparePlan {
    /// Every combination of the grid's values, the first axis varying slowest; one empty
    /// point without a grid.
    pub fn points(&self) -> Vec<Point> {
        let mut points: Vec<Point> = vec![Vec::new()];
        for axis in &self.grid {
            points = points
                .into_iter()
                .flat_map(|p| {
                    axis.values.iter().map(move |v| {
                        let mut next = p.clone();
                        next.push((axis.field.clone(), v.clone()));
                        next
                    })
                })
                .collect();
        }
        points
    }

    /// The runs the report measures: algorithm by algorithm, grid point by point, seeds
    /// in order.
    pub fn measured_runs(&self) -> Vec<RunSpec> {
        let points = self.points();
        let mut runs = Vec::new();
        for &algo in &self.algos {
            for point in &points {
                for &seed in &self.seeds {
                    runs.push(RunSpec {
                        algo,
                        seed,
                        phase: Phase::Measured,
                        point: point.clone(),
                    });
                }
            }
        }
        runs
    }

    /// The report's groups in order: (algorithm, grid point, label).
    pub fn groups(&self) -> Vec<(Algo, Point, String)> {
        let mut groups: Vec<(Algo, Point, String)> = Vec::new();
        for run in self.measured_runs() {
            let label = run.group();
            if !groups.iter().any(|g| g.2 == label) {
                groups.push((run.algo, run.point, label));
            }
        }
        groups
    }

    /// Per measured run, the runs it takes in order: its pretraining (when planned), then
    /// itself. Chains are independent of each other.
    pub fn chains(&self) -> Vec<Vec<RunSpec>> {
        self.measured_runs()
            .into_iter()
            .map(|run| {
                if self.pretrain_episodes > 0 {
                    vec![run.pretraining(), run]
                } else {
                    vec![run]
                }
            })
            .collect()
    }

    /// Every run, pretraining runs first in each chain.
    pub fn runs(&self) -> Vec<RunSpec> {
        self.chains().into_iter().flatten().collect()
    }

    pub fn episodes_of(&self, run: &RunSpec) -> u64 {
        match run.phase {
            Phase::Pretrain => self.pretrain_episodes,
            Phase::Measured => self.episodes,
        }
    }

    /// The first runs of each chain: those configured from the command line (a measured
    /// run after pretraining is configured from its pretraining run).
    pub fn first_runs(&self) -> Vec<RunSpec> {
        self.chains().into_iter().map(|c| c[0].clone()).collect()
    }

    /// What run `run` must be, for its folder's verification: its algorithm, seed and
    /// episodes, its settings with its grid values applied (when the plan recorded them),
    /// where its networks start, and the solved test.
    pub fn expected(&self, run: &RunSpec) -> Result<Expected, ExperimentError> {
        let settings = match self.settings.get(run.algo.name()) {
            Some(s) => {
                let mut s = s.clone();
                s.agent = s.agent.with_recorded_point(&run.overrides()).map_err(|e| {
                    ExperimentError::BadPlan {
                        path: PathBuf::from(PLAN_FILE),
                        reason: format!("{}: {e}", run.label()),
                    }
                })?;
                Some(s)
            }
            None => None,
        };
        let from_pretraining = run.phase == Phase::Measured && self.pretrain_episodes > 0;
        Ok(Expected {
            algo: run.algo,
            seed: run.seed,
            episodes: self.episodes_of(run),
            settings,
            init_from: from_pretraining.then(|| run.pretraining_source().display().to_string()),
            test: (run.phase == Phase::Measured).then_some((self.test_seed, self.test_episodes)),
        })
    }

    pub fn read(dir: &Path) -> Result<ComparePlan, ExperimentError> {
        let path = dir.join(PLAN_FILE);
        let text = std::fs::read_to_string(&path).map_err(|source| ExperimentError::NoPlan {
            path: path.clone(),
            source,
        })?;
        let raw: ComparePlan<UnresolvedAgent> =
            toml::from_str(&text).map_err(|e| ExperimentError::BadPlan {
                path: path.clone(),
                reason: e.to_string(),
            })?;
        let plan = raw.resolve().map_err(|e| ExperimentError::BadPlan {
            path: path.clone(),
            reason: e.to_string(),
        })?;
        let bad = |reason: &str| ExperimentError::BadPlan {
            path: path.clone(),
            reason: reason.to_string(),
        };
        if plan.algos.is_empty() {
            return Err(bad("'algos' is empty"));
        }
        if plan.seeds.is_empty() {
            return Err(bad("'seeds' is empty"));
        }
        // A repeated seed or algorithm would be one folder reported twice.
        for (k, seed) in plan.seeds.iter().enumerate() {
            if plan.seeds[..k].contains(seed) {
                return Err(bad(&format!("seed {seed} is listed twice in 'seeds'")));
            }
        }
        for (k, algo) in plan.algos.iter().enumerate() {
            if plan.algos[..k].contains(algo) {
                return Err(bad(&format!("{algo} is listed twice in 'algos'")));
            }
        }
        if let Some(name) = plan.settings.keys().find(|k| k.parse::<Algo>().is_err()) {
            return Err(bad(&format!("[settings.{name}]: not an algorithm")));
        }
        // Settings for some algorithms and not others: one was removed by hand, and its
        // runs would go unchecked.
        if !plan.settings.is_empty() {
            if let Some(algo) = plan
                .algos
                .iter()
                .find(|a| !plan.settings.contains_key(a.name()))
            {
                return Err(bad(&format!(
                    "no [settings.{algo}], though the other algorithms have theirs"
                )));
            }
        }
        for (k, axis) in plan.grid.iter().enumerate() {
            if plan.grid[..k].iter().any(|a| a.field == axis.field) {
                return Err(bad(&format!(
                    "the field '{}' is swept twice in [[grid]]",
                    axis.field
                )));
            }
            for (j, v) in axis.values.iter().enumerate() {
                if axis.values[..j].contains(v) {
                    return Err(bad(&format!(
                        "the value {v} of '{}' is listed twice in [[grid]]",
                        axis.field
                    )));
                }
            }
        }
        if plan.episodes == 0 || plan.test_episodes == 0 {
            return Err(bad("'episodes' and 'test_episodes' must be at least 1"));
        }
        if plan
            .grid
            .iter()
            .any(|a| a.field.is_empty() || a.values.is_empty())
        {
            return Err(bad("a [[grid]] axis without a field or values"));
        }
        // Run folders are named from the fields: one that is no config field's name (a '/'
        // or '..' in it would point a run at another folder) is refused.
        let fields = crate::agent::AgentConfig::field_names();
        if let Some(axis) = plan.grid.iter().find(|a| !fields.contains(&a.field)) {
            return Err(bad(&format!(
                "the [[grid]] field '{}' is not a config field",
                axis.field
            )));
        }
        Ok(plan)
    }

    pub fn write(&self, dir: &Path) -> Result<(), ExperimentError> {
        let path = dir.join(PLAN_FILE);
        let text = toml::to_string_pretty(self).expect("a plan serialises");
        crate::files::write_atomic(&path, text.as_bytes())
            .map_err(|source| ExperimentError::Io { path, source })
    }
}

impl ComparePlan<UnresolvedAgent> {
    /// The plan, each algorithm's settings read as that algorithm's.
    fn resolve(self) -> Result<ComparePlan, ConfigError> {
        let settings = self
            .settings
            .into_iter()
            .map(|(name, s)| {
                let algo = name
                    .parse::<Algo>()
                    .map_err(|_| ConfigError(format!("[settings.{name}]: not an algorithm")))?;
                Ok((name.clone(), s.resolve(algo)?))
            })
            .collect::<Result<_, ConfigError>>()?;
        Ok(ComparePlan {
            algos: self.algos,
            seeds: self.seeds,
            episodes: self.episodes,
            pretrain_episodes: self.pretrain_episodes,
            test_episodes: self.test_episodes,
            test_seed: self.test_seed,
            grid: self.grid,
            settings,
            reused: self.reused,
        })
    }
}

pub fn run_dir(dir: &Path, run: &RunSpec) -> PathBuf {
    dir.join(run.name())
}

/// Whether the comparison in `dir` is a published copy (`scripts/publish_results.sh`): every
/// run of its plan is one. A comparison that took some runs over with `--reuse` and trains
/// the others is not.
pub fn is_published(dir: &Path, plan: &ComparePlan) -> bool {
    let runs = plan.runs();
    !runs.is_empty()
        && runs
            .iter()
            .all(|run| crate::agent::verify::is_published(&run_dir(dir, run)))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plan(pretrain: u64) -> ComparePlan {
        ComparePlan {
            algos: vec![Algo::Ddpg, Algo::Td3],
            seeds: vec![0, 3],
            episodes: 500,
            pretrain_episodes: pretrain,
            test_episodes: 100,
            test_seed: 1000,
            grid: Vec::new(),
            settings: BTreeMap::new(),
            reused: BTreeMap::new(),
        }
    }

    #[test]
    fn a_grid_makes_a_group_per_combination_named_from_its_values() {
        let mut p = plan(0);
        p.algos = vec![Algo::Td3];
        p.seeds = vec![0];
        p.grid = vec![
            GridAxis {
                field: "tau".into(),
                values: vec!["0.005".into(), "0.01".into()],
            },
            GridAxis {
                field: "actor_hidden".into(),
                values: vec!["[64, 64]".into(), "[256, 256]".into()],
            },
        ];
        let names: Vec<String> = p.measured_runs().iter().map(RunSpec::name).collect();
        assert_eq!(
            names,
            [
                "td3-tau=0.005-actor_hidden=64x64-seed0",
                "td3-tau=0.005-actor_hidden=256x256-seed0",
                "td3-tau=0.01-actor_hidden=64x64-seed0",
                "td3-tau=0.01-actor_hidden=256x256-seed0",
            ]
        );
        let groups = p.groups();
        assert_eq!(groups.len(), 4);
        assert_eq!(groups[1].2, "TD3 tau=0.005 actor_hidden=[256, 256]");
        assert_eq!(
            p.measured_runs()[2].overrides(),
            ["tau=0.01", "actor_hidden=[64, 64]"]
        );
        let dir = tempfile::tempdir().unwrap();
        p.write(dir.path()).unwrap();
        assert_eq!(ComparePlan::read(dir.path()).unwrap(), p);
    }

    #[test]
    fn chains_put_each_pretraining_before_its_measured_run() {
        let names = |p: &ComparePlan| -> Vec<Vec<String>> {
            p.chains()
                .iter()
                .map(|c| c.iter().map(RunSpec::name).collect())
                .collect()
        };
        assert_eq!(
            names(&plan(0)),
            [["ddpg-seed0"], ["ddpg-seed3"], ["td3-seed0"], ["td3-seed3"]]
        );
        let with = plan(1500);
        assert_eq!(names(&with)[3], ["td3-seed3-pretrain", "td3-seed3"]);
        assert_eq!(with.groups().len(), 2);
        assert_eq!(with.runs().len(), 8);
        assert_eq!(with.episodes_of(&with.first_runs()[0]), 1500);
        assert_eq!(with.episodes_of(&with.measured_runs()[0]), 500);
    }

    #[test]
    fn an_old_plan_without_pretraining_still_reads() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(
            dir.path().join(PLAN_FILE),
            "algos = [\"td3\"]\nseeds = [0]\nepisodes = 5\ntest_episodes = 2\ntest_seed = 1000\n",
        )
        .unwrap();
        let p = ComparePlan::read(dir.path()).unwrap();
        assert_eq!(p.pretrain_episodes, 0);
        p.write(dir.path()).unwrap();
        assert_eq!(ComparePlan::read(dir.path()).unwrap(), p);
    }
}
