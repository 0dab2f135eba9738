//! What a comparison is: its algorithms, seeds and phases, each run's folder, and the plan
//! file (`compare.toml`) that lets any engine, or a later `--resume`, find them again.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::ExperimentError;
use crate::agent::Algo;

pub const PLAN_FILE: &str = "compare.toml";

/// What the comparison was asked to do, kept in its folder.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ComparePlan {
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
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RunSpec {
    pub algo: Algo,
    pub seed: u64,
    pub phase: Phase,
}

impl RunSpec {
    /// Its folder's name inside the comparison's: `td3-seed0`, `td3-seed0-pretrain`.
    pub fn name(&self) -> String {
        match self.phase {
            Phase::Measured => format!("{}-seed{}", self.algo, self.seed),
            Phase::Pretrain => format!("{}-seed{}-pretrain", self.algo, self.seed),
        }
    }

    /// How progress and errors name it: `td3 seed 0`, `td3 seed 0 (pretraining)`.
    pub fn label(&self) -> String {
        match self.phase {
            Phase::Measured => format!("{} seed {}", self.algo, self.seed),
            Phase::Pretrain => format!("{} seed {} (pretraining)", self.algo, self.seed),
        }
    }

    /// The pretraining run a measured run starts from, under a plan with pretraining.
    pub fn pretraining(&self) -> RunSpec {
        RunSpec {
            phase: Phase::Pretrain,
            ..*self
        }
    }
}

impl ComparePlan {
    /// The runs the report measures, algorithm by algorithm, seeds in order.
    pub fn measured_runs(&self) -> Vec<RunSpec> {
        self.algos
            .iter()
            .flat_map(|&algo| {
                self.seeds.iter().map(move |&seed| RunSpec {
                    algo,
                    seed,
                    phase: Phase::Measured,
                })
            })
            .collect()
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
        self.chains().into_iter().map(|c| c[0]).collect()
    }

    pub fn read(dir: &Path) -> Result<ComparePlan, ExperimentError> {
        let path = dir.join(PLAN_FILE);
        let text = std::fs::read_to_string(&path).map_err(|source| ExperimentError::NoPlan {
            path: path.clone(),
            source,
        })?;
        toml::from_str(&text).map_err(|e| ExperimentError::BadPlan {
            path,
            reason: e.to_string(),
        })
    }

    pub fn write(&self, dir: &Path) -> Result<(), ExperimentError> {
        let path = dir.join(PLAN_FILE);
        let text = toml::to_string_pretty(self).expect("a plan serialises");
        crate::files::write_atomic(&path, text.as_bytes())
            .map_err(|source| ExperimentError::Io { path, source })
    }
}

pub fn run_dir(dir: &Path, run: &RunSpec) -> PathBuf {
    dir.join(run.name())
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
        }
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
