//! A comparison as an experiment: its plan (algorithms x seeds, with an optional
//! pretraining phase), the run folders, and the engines that train them. Every engine runs
//! each training run as its own `walker train --resume RUN` process, so a run trained here
//! and one trained on a cluster node are the same thing by construction, one run's crash
//! cannot take the others down, and no two threads ever step Box2D worlds at once (Box2D
//! keeps unsynchronised global counters). What a run has done is read from its folder
//! ([`state`]); the report reads the same folders.

pub mod local;
pub mod plan;
pub mod state;

use std::path::PathBuf;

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
    #[error("cannot start `walker train` for {run}")]
    Spawn {
        run: String,
        #[source]
        source: std::io::Error,
    },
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
            ExperimentError::Io { .. }
            | ExperimentError::Spawn { .. }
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
