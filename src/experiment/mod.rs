//! A comparison as an experiment: its plan (algorithms x seeds, with an optional
//! pretraining phase), the run folders, and the engines that train them. The local and
//! Slurm engines run each training run as its own `walker train --resume RUN` process, so a
//! run trained here and one trained on a cluster node are the same thing by construction,
//! one run's crash cannot take the others down, and no two threads ever step Box2D worlds
//! at once (Box2D keeps unsynchronised global counters); the in-process engine trains the
//! same runs one at a time in its own thread, for a program that wants no processes. What a
//! run has done is read from its folder ([`state`]); the report reads the same folders.

pub mod engine;
pub mod in_process;
pub mod local;
pub mod plan;
pub mod reuse;
pub mod slurm;
pub mod slurm_engine;
pub mod state;

use std::fs;
use std::path::{Path, PathBuf};

use crate::agent::config::ReadError;
use crate::agent::run::TrainError;
use crate::agent::{RunConfig, Trainer};

pub use plan::{is_published, run_dir, ComparePlan, Phase, RunSpec, PLAN_FILE};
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
    /// A run trained in this process ([`in_process`]) that failed.
    #[error("training {run}")]
    Train {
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
    #[error(transparent)]
    Invalid(#[from] crate::agent::verify::VerifyError),
    #[error("{}: {what}", dir.display())]
    Busy { dir: PathBuf, what: String },
    /// A Slurm array that ended with runs not done: their status, as `--status` shows it.
    #[error("the array finished without every run done:\n{status}")]
    ArrayUnfinished { status: String },
    /// A run folder of a Slurm study that is not what the plan says (`what` names its file).
    #[error("{what}")]
    InvalidRun { dir: PathBuf, what: String },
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
            ExperimentError::NoPlan { .. }
            | ExperimentError::BadPlan { .. }
            | ExperimentError::Invalid(_)
            | ExperimentError::Busy { .. }
            | ExperimentError::InvalidRun { .. } => true,
            ExperimentError::PlanRun { source, .. } | ExperimentError::Train { source, .. } => {
                source.is_bad_input()
            }
            ExperimentError::Io { .. }
            | ExperimentError::Spawn { .. }
            | ExperimentError::Slurm { .. }
            | ExperimentError::ArrayUnfinished { .. }
            | ExperimentError::RunFailed { .. } => false,
        }
    }
}

/// Removes what a killed comparison left half-written in its folder: files written aside
/// (`.report.md.tmp-PID`, ...) and runs `--reuse` copied aside before its plan recorded
/// them; those the plan records are moved into place. Called with the comparison's lock
/// held, so no writer of this comparison is using them.
pub fn clear_temporaries(dir: &Path) -> Result<(), ExperimentError> {
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| ExperimentError::Io { path, source }
    };
    // A reuse killed after its plan recorded the copies: they count, and are moved in.
    let recorded = ComparePlan::read(dir).map(|p| p.reused).unwrap_or_default();
    for entry in fs::read_dir(dir).map_err(io(dir))? {
        let entry = entry.map_err(io(dir))?;
        let name = entry.file_name().to_string_lossy().into_owned();
        let path = entry.path();
        if crate::files::is_temporary(&name) {
            fs::remove_file(&path).map_err(io(&path))?;
        } else if let Some(run) = reuse::aside_of(&name).filter(|_| path.is_dir()) {
            if recorded.contains_key(run) {
                reuse::move_into_place(dir, run).map_err(io(&path))?;
            } else {
                fs::remove_dir_all(&path).map_err(io(&path))?;
            }
        }
    }
    Ok(())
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
    let relative = run.pretraining_source();
    let mut config = RunConfig::read(&source).map_err(|e| match e {
        ReadError::Io { path, source } => ExperimentError::Io { path, source },
        ReadError::Invalid(e) => {
            let path = RunConfig::path(&source);
            let prefix = format!("{}: ", path.display());
            ExperimentError::BadPlan {
                reason: e.0.strip_prefix(&prefix).unwrap_or(&e.0).to_string(),
                path,
            }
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

/// Plans again every run whose folder went missing (deleted, or never planned because the
/// comparison was killed while planning): the first run of a chain from the settings the
/// plan recorded, a measured run after pretraining from its pretraining run's config.
pub fn replan_missing(dir: &Path, plan: &ComparePlan) -> Result<(), ExperimentError> {
    for chain in plan.chains() {
        for (step, run) in chain.iter().enumerate() {
            if state::of_run(&run_dir(dir, run), plan.episodes_of(run)) != RunState::Missing {
                continue;
            }
            // There but unreadable: not planned over; the engine that runs it says why.
            if RunConfig::path(&run_dir(dir, run)).exists() {
                continue;
            }
            if step > 0 {
                if state::of_run(&run_dir(dir, &chain[0]), plan.episodes_of(&chain[0]))
                    != RunState::Missing
                {
                    plan_from_pretraining(dir, run, plan.episodes)?;
                }
                continue;
            }
            let Some(settings) = plan.settings.get(run.algo.name()) else {
                return Err(ExperimentError::BadPlan {
                    path: dir.join(PLAN_FILE),
                    reason: format!(
                        "the folder of {} is missing, and this plan (from an older walker) keeps no settings to plan it again from",
                        run.label()
                    ),
                });
            };
            let mut config = settings.run_config(run.algo, run.seed, plan.episodes_of(run));
            config.agent = config
                .agent
                .with_recorded_point(&run.overrides())
                .map_err(|e| ExperimentError::BadPlan {
                    path: dir.join(PLAN_FILE),
                    reason: format!("{}: {e}", run.label()),
                })?;
            Trainer::plan(&run_dir(dir, run), config, None).map_err(|e| {
                ExperimentError::PlanRun {
                    run: run.label(),
                    source: Box::new(e),
                }
            })?;
        }
    }
    Ok(())
}
