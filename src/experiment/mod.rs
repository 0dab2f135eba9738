//! A comparison as an experiment: its plan (algorithms x seeds, with an optional
//! pretraining phase), the run folders, and the engines that train them. Every engine runs
//! each training run as its own `walker train --resume RUN` process, so a run trained here
//! and one trained on a cluster node are the same thing by construction, one run's crash
//! cannot take the others down, and no two threads ever step Box2D worlds at once (Box2D
//! keeps unsynchronised global counters). What a run has done is read from its folder
//! ([`state`]); the report reads the same folders.

pub mod local;
pub mod plan;
pub mod slurm;
pub mod state;

use std::fs;
use std::path::{Path, PathBuf};

use crate::agent::run::TrainError;
use crate::agent::{RunConfig, Trainer};

pub use plan::{run_dir, ComparePlan, Phase, RunSpec, PLAN_FILE};
pub use state::RunState;

/// Why an experiment could not be planned, run or read. Messages name the file or run
/// once, and no command-line flag (the CLI adds those).
#[derive(Debug, thiserror::Error)]
pub enum ExperimentError {
    #[error("{}: cannot read it (not a comparison's folder?)", path.display())]
    NoPlan {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{}: {reason}", path.display())]
    BadPlan { path: PathBuf, reason: String },
    #[error("{}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("planning {run}")]
    PlanRun {
        run: String,
        #[source]
        source: Box<TrainError>,
    },
    #[error("cannot start `walker train` for {run}")]
    Spawn {
        run: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{command}: {reason}")]
    Slurm { command: String, reason: String },
    #[error("{run} failed ({status}); the end of its log {}:\n{tail}", log.display())]
    RunFailed {
        run: String,
        status: String,
        log: PathBuf,
        tail: String,
    },
}

impl ExperimentError {
    /// Whether what was given (a folder, its plan) is the problem, rather than a run
    /// failing on its way.
    pub fn is_bad_input(&self) -> bool {
        match self {
            ExperimentError::NoPlan { .. } | ExperimentError::BadPlan { .. } => true,
            ExperimentError::PlanRun { source, .. } => source.is_bad_input(),
            ExperimentError::Io { .. }
            | ExperimentError::Spawn { .. }
            | ExperimentError::Slurm { .. }
            | ExperimentError::RunFailed { .. } => false,
        }
    }
}

/// The last `n` lines of a log file (what a failed run's report shows).
pub fn log_tail(path: &std::path::Path, n: usize) -> String {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let lines: Vec<&str> = text.lines().collect();
    lines[lines.len().saturating_sub(n)..].join("\n")
}

/// Plans the measured run `run` from its pretraining run's configuration (the same
/// settings, `episodes` episodes, networks from the pretraining run's final checkpoint).
pub fn plan_from_pretraining(
    dir: &Path,
    run: &RunSpec,
    episodes: u64,
) -> Result<(), ExperimentError> {
    let source = run_dir(dir, &run.pretraining());
    let path = source.join("config.toml");
    let relative = run.pretraining_source();
    let text = fs::read_to_string(&path).map_err(|e| ExperimentError::Io {
        path: path.clone(),
        source: e,
    })?;
    let mut config = RunConfig::from_toml(&text, &path.display().to_string()).map_err(|e| {
        ExperimentError::BadPlan {
            path: path.clone(),
            reason: e.to_string(),
        }
    })?;
    config.episodes = episodes;
    config.init_from = None;
    Trainer::plan(&run_dir(dir, run), config, Some(&relative)).map_err(|e| {
        ExperimentError::PlanRun {
            run: run.label(),
            source: Box::new(e),
        }
    })
}

/// Plans again every measured run whose folder went missing, from its pretraining run
/// (a run without pretraining cannot be: its flags are not kept).
pub fn replan_missing(dir: &Path, plan: &ComparePlan) -> Result<(), ExperimentError> {
    if plan.pretrain_episodes == 0 {
        return Ok(());
    }
    for run in plan.measured_runs() {
        if state::of_run(&run_dir(dir, &run), plan.episodes) == RunState::Missing
            && state::of_run(&run_dir(dir, &run.pretraining()), plan.pretrain_episodes)
                != RunState::Missing
        {
            plan_from_pretraining(dir, &run, plan.episodes)?;
        }
    }
    Ok(())
}
