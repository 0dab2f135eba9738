//! A study as a library call: a comparison's plan as a value that checks itself, the folder
//! it lives in (made, started over, or opened again to go on), trained by an engine, and
//! reported. `walker compare` is flags and progress bars over this; a Rust program runs a
//! study the same way (`tests/it/study.rs`).
//!
//! A module of its own, above [`crate::experiment`] (plans, run folders,
//! engines) and [`crate::report`] (which reads plans), so that neither imports
//! the other back.

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use crate::agent::config::ConfigError;
use crate::agent::lock::{FolderLock, LockError, LOCK_FILE};
use crate::agent::replay::{Replay, ReplayError};
use crate::agent::Algo;
use crate::experiment::engine::{Event, Outcome};
use crate::experiment::{
    self, is_published, run_dir, slurm, state, ComparePlan, ExperimentError, Phase, RunSpec,
    RunState, PLAN_FILE,
};
use crate::report::{self, ReportError};

/// Why a study could not be planned, made, opened or trained. Each names its folder, run or
/// grid point and no command-line flag: the CLI says which flag it came from.
#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    /// An algorithm's settings ask for a replay buffer this machine cannot hold.
    #[error("{algo}: config field 'buffer_size': {source}")]
    Buffer {
        algo: Algo,
        #[source]
        source: ReplayError,
    },
    /// The grid sweeps one field in two axes.
    #[error("the grid sweeps {0} twice")]
    GridFieldTwice(String),
    /// A grid point's values do not apply to an algorithm's settings.
    #[error("{0}")]
    GridValue(#[source] ConfigError),
    /// A grid point gives an algorithm settings that break a rule.
    #[error("{algo}: {source}")]
    GridInvalid {
        algo: Algo,
        #[source]
        source: ConfigError,
    },
    /// A grid point whose buffer this machine cannot hold.
    #[error("{point}: config field 'buffer_size': {source}")]
    GridBuffer {
        point: String,
        #[source]
        source: ReplayError,
    },
    /// Two grid points that are one configuration (or one folder name).
    #[error("{first} and {second} are the same point for {algo} (the same configuration or folder name)")]
    SamePoint {
        first: String,
        second: String,
        algo: Algo,
    },
    /// A folder to reuse runs from that is not a comparison's.
    #[error("{}: not a comparison's folder (it has no compare.toml)", .0.display())]
    NotASource(PathBuf),
    /// A published copy of a comparison: no command but `walker verify` writes in it.
    #[error("{}: a published copy of a comparison (its runs keep no checkpoints), which walker never changes", .0.display())]
    Published(PathBuf),
    /// A run published alone, which cannot train further.
    #[error("{}: a published copy, without the checkpoint a run goes on from; only a comparison that kept its checkpoints can train further", .0.display())]
    PublishedRun(PathBuf),
    #[error("{}: cannot be a comparison's folder", dir.display())]
    Folder {
        dir: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A new study's folder holds something, and starting over was not asked for.
    #[error("{}: the folder exists and is not empty", .0.display())]
    NotEmpty(PathBuf),
    /// Starting over is asked for in a folder that is not a comparison's.
    #[error("{}: not a comparison's folder (no {PLAN_FILE}); nothing was deleted", .0.display())]
    NotAStudy(PathBuf),
    /// Starting over while the folder's Slurm tasks are queued or running.
    #[error("{}: {queued} of its Slurm tasks are still queued or running", dir.display())]
    Queued { dir: PathBuf, queued: usize },
    /// More episodes are asked of a study than a run of it has, never fewer.
    #[error("the run {} already has {done} episodes", run.display())]
    FewerEpisodes { run: PathBuf, done: u64, asked: u64 },
    #[error("{}", path.display())]
    Clearing {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The plan of a study to go on with could not be read.
    #[error(transparent)]
    Plan(ExperimentError),
    #[error(transparent)]
    Lock(#[from] LockError),
    /// Runs to reuse that were refused: nothing of the new study is left.
    #[error("reusing runs")]
    Reuse(#[source] ExperimentError),
    #[error(transparent)]
    Experiment(#[from] ExperimentError),
}

impl StudyError {
    /// Whether what was given (a plan, a folder) is the problem, rather than the machine.
    pub fn is_bad_input(&self) -> bool {
        match self {
            StudyError::Clearing { .. } => false,
            StudyError::Lock(e) => e.is_bad_input(),
            StudyError::Plan(e) | StudyError::Reuse(e) | StudyError::Experiment(e) => {
                e.is_bad_input()
            }
            _ => true,
        }
    }
}

pub use experiment::engine::Engine;
pub use experiment::in_process::InProcess;

/// A study in its folder, which it holds (one comparison at a time in a folder; each run
/// also locks its own while it trains).
pub struct Study {
    dir: PathBuf,
    plan: ComparePlan,
    _lock: FolderLock,
}

impl Study {
    /// Whether `plan` can be a study, before anything is written: every algorithm's buffer
    /// fits this machine, no grid field is swept twice, and every grid point's values make
    /// valid settings for every algorithm, each point a configuration (and folder) of its
    /// own.
    pub fn check(plan: &ComparePlan) -> Result<(), StudyError> {
        for &algo in &plan.algos {
            if let Some(settings) = plan.settings.get(algo.name()) {
                Replay::check_size(settings.agent.buffer_size)
                    .map_err(|source| StudyError::Buffer { algo, source })?;
            }
        }
        for (k, axis) in plan.grid.iter().enumerate() {
            if plan.grid[..k].iter().any(|a| a.field == axis.field) {
                return Err(StudyError::GridFieldTwice(axis.field.clone()));
            }
        }
        let mut seen: Vec<(Algo, String, String, Vec<String>)> = Vec::new();
        for (algo, point, _) in plan.groups() {
            let run = RunSpec {
                algo,
                seed: 0,
                phase: Phase::Measured,
                point,
            };
            let Some(settings) = plan.settings.get(algo.name()) else {
                continue;
            };
            let agent = settings
                .agent
                .with_overrides(&run.overrides())
                .map_err(StudyError::GridValue)?;
            agent
                .validate()
                .map_err(|source| StudyError::GridInvalid { algo, source })?;
            // A buffer that cannot be allocated fails every point up front.
            Replay::check_size(agent.buffer_size).map_err(|source| StudyError::GridBuffer {
                point: run.overrides().join(" "),
                source,
            })?;
            let config = toml::to_string(&agent).unwrap_or_default();
            if let Some(other) = seen
                .iter()
                .find(|s| s.0 == algo && (s.1 == config || s.2 == run.name()))
            {
                return Err(StudyError::SamePoint {
                    first: other.3.join(" "),
                    second: run.overrides().join(" "),
                    algo,
                });
            }
            seen.push((algo, config, run.name(), run.overrides()));
        }
        Ok(())
    }

    /// A new study of `plan` in `dir`: the folder made (or, with `force`, emptied of an
    /// earlier comparison), the plan and every run's config.toml written, then the runs that
    /// `reuse`'s folders already trained under this plan taken over, all or nothing (their
    /// names returned). Refused before anything is written where it cannot be.
    pub fn create(
        dir: &Path,
        plan: ComparePlan,
        force: bool,
        reuse: &[&Path],
    ) -> Result<(Study, Vec<String>), StudyError> {
        Self::check(&plan)?;
        Self::check_sources(reuse)?;
        if force {
            if let Ok(existing) = ComparePlan::read(dir) {
                if is_published(dir, &existing) {
                    return Err(StudyError::Published(dir.to_path_buf()));
                }
            }
        }
        let existed = dir.exists();
        // Refused before the folder's lock file is written.
        refuse_unless_startable(dir, force)?;
        let lock = Self::claim(dir)?;
        if force && slurm::is_slurm(dir) {
            // Tasks still queued would train into the new comparison's folders.
            let queued = slurm::queue(dir, &plan, None)?;
            if !queued.is_empty() {
                return Err(StudyError::Queued {
                    dir: dir.to_path_buf(),
                    queued: queued.len(),
                });
            }
        }
        clear_for_a_new_study(dir)?;
        plan.write(dir)?;
        experiment::replan_missing(dir, &plan)?;
        let mut study = Study {
            dir: dir.to_path_buf(),
            plan,
            _lock: lock,
        };
        if reuse.is_empty() {
            return Ok((study, Vec::new()));
        }
        let mut reused_plan = study.plan.clone();
        match experiment::reuse::reuse_runs(dir, &mut reused_plan, reuse) {
            Ok(reused) => {
                reused_plan.write(dir)?;
                study.plan = reused_plan;
                Ok((study, reused))
            }
            Err(e) => {
                // All or nothing: a refused reuse leaves no half-made comparison (a plan,
                // empty run folders, runs copied without their record).
                remove_new_study(dir, existed);
                Err(StudyError::Reuse(e))
            }
        }
    }

    /// The study in `dir`, to go on with: `episodes` (when given) becomes the plan's, more
    /// than a run has, never fewer; runs whose folders went missing are planned again. A
    /// published copy is refused: it is a record.
    pub fn resume(dir: &Path, episodes: Option<u64>) -> Result<Study, StudyError> {
        let mut plan = Self::resumable(dir)?;
        if let Some(episodes) = episodes.filter(|&e| e != plan.episodes) {
            // A run published alone (the rest kept their checkpoints) cannot go on.
            if let Some(run) = plan
                .runs()
                .into_iter()
                .find(|r| crate::agent::verify::is_published(&run_dir(dir, r)))
            {
                return Err(StudyError::PublishedRun(run_dir(dir, &run)));
            }
            plan.episodes = episodes;
        }
        let lock = Self::claim(dir)?;
        // More episodes may be asked for, never fewer than a run already has.
        for run in plan.measured_runs() {
            let folder = run_dir(dir, &run);
            let done = state::of_run(&folder, plan.episodes).checkpointed();
            if done > plan.episodes {
                return Err(StudyError::FewerEpisodes {
                    run: folder,
                    done,
                    asked: plan.episodes,
                });
            }
        }
        plan.write(dir)?;
        experiment::replan_missing(dir, &plan)?;
        Ok(Study {
            dir: dir.to_path_buf(),
            plan,
            _lock: lock,
        })
    }

    /// Each folder to reuse runs from is a comparison's: a mistyped source would otherwise
    /// be skipped silently and everything trained.
    pub fn check_sources(reuse: &[&Path]) -> Result<(), StudyError> {
        match reuse.iter().find(|s| !s.join(PLAN_FILE).is_file()) {
            Some(source) => Err(StudyError::NotASource(source.to_path_buf())),
            None => Ok(()),
        }
    }

    /// The plan of the study in `dir`, if it is one to go on with (not a published copy):
    /// asked before anything else looks at the folder (a published copy of a Slurm
    /// comparison is never sent to the queue).
    pub fn resumable(dir: &Path) -> Result<ComparePlan, StudyError> {
        let plan = ComparePlan::read(dir).map_err(StudyError::Plan)?;
        if is_published(dir, &plan) {
            return Err(StudyError::Published(dir.to_path_buf()));
        }
        Ok(plan)
    }

    /// The folder made (if it is not there), locked, and cleared of what a killed writer
    /// left half-written.
    fn claim(dir: &Path) -> Result<FolderLock, StudyError> {
        std::fs::create_dir_all(dir).map_err(|source| StudyError::Folder {
            dir: dir.to_path_buf(),
            source,
        })?;
        let lock = FolderLock::acquire(dir)?;
        experiment::clear_temporaries(dir)?;
        Ok(lock)
    }

    pub fn dir(&self) -> &Path {
        &self.dir
    }

    pub fn plan(&self) -> &ComparePlan {
        &self.plan
    }

    /// Where each run stands, from its folder (quick, unverified: what progress shows).
    pub fn status(&self) -> Vec<(RunSpec, RunState)> {
        self.plan
            .runs()
            .into_iter()
            .map(|r| {
                let now = state::of_run(&run_dir(&self.dir, &r), self.plan.episodes_of(&r));
                (r, now)
            })
            .collect()
    }

    /// Episodes done of all runs together, and of how many: a run the stop rule or its
    /// env-step bound ended counts as all its episodes.
    pub fn episodes_done(&self) -> (u64, u64) {
        let mut done = 0;
        let mut total = 0;
        for (run, now) in self.status() {
            let of = self.plan.episodes_of(&run);
            total += of;
            done += if now.is_complete() {
                of
            } else {
                now.checkpointed()
            };
        }
        (done, total)
    }

    /// Trains what is left of every run with `engine`.
    pub fn train(
        &self,
        engine: &dyn Engine,
        events: &mut dyn FnMut(Event<'_>),
    ) -> Result<Outcome, StudyError> {
        Ok(engine.train(&self.dir, &self.plan, events)?)
    }

    /// The solved tests, report.md, curves, GIFs and summary.json, from the runs' folders
    /// (each verified first); `stop` ends it between episodes.
    pub fn report(
        &self,
        log: &(dyn Fn(&str) + Sync),
        stop: &AtomicBool,
    ) -> Result<(), ReportError> {
        report::write_all(&self.dir, &self.plan, log, stop)
    }
}

/// The entries of `dir` but its lock file (none when it is not there).
fn entries(dir: &Path) -> std::io::Result<Vec<PathBuf>> {
    match std::fs::read_dir(dir) {
        Ok(entries) => Ok(entries
            .filter_map(|e| e.ok())
            .filter(|e| e.file_name() != LOCK_FILE)
            .map(|e| e.path())
            .collect()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(Vec::new()),
        Err(e) => Err(e),
    }
}

/// A new study's folder must be empty, or started over with `force`, and then only if it
/// is a comparison's: nothing is deleted from a folder that is not one.
fn refuse_unless_startable(dir: &Path, force: bool) -> Result<(), StudyError> {
    let held = entries(dir).map_err(|source| StudyError::Clearing {
        path: dir.to_path_buf(),
        source,
    })?;
    if !held.is_empty() && !force {
        return Err(StudyError::NotEmpty(dir.to_path_buf()));
    }
    if !held.is_empty() && !dir.join(PLAN_FILE).is_file() {
        return Err(StudyError::NotAStudy(dir.to_path_buf()));
    }
    Ok(())
}

/// Empties a new study's folder ([`refuse_unless_startable`] allowed it): everything in it
/// removed, but only once every run folder's lock is held (not while a `train --resume`
/// writes there), and nothing at all when one is held.
fn clear_for_a_new_study(dir: &Path) -> Result<(), StudyError> {
    let clearing = |path: &Path| {
        let path = path.to_path_buf();
        move |source| StudyError::Clearing { path, source }
    };
    let others = entries(dir).map_err(clearing(dir))?;
    let run_locks = others
        .iter()
        .filter(|p| p.join(LOCK_FILE).is_file())
        .map(|p| FolderLock::acquire(p))
        .collect::<Result<Vec<_>, _>>()?;
    for p in &others {
        let removed = if p.is_dir() {
            std::fs::remove_dir_all(p)
        } else {
            std::fs::remove_file(p)
        };
        removed.map_err(clearing(p))?;
    }
    drop(run_locks);
    Ok(())
}

/// Undoes a new study that could not be made: its folder removed when this call created
/// it, else emptied (it was empty, or emptied by `force`, before). Best effort: the error
/// that led here is the one reported.
fn remove_new_study(dir: &Path, existed: bool) {
    if !existed {
        let _ = std::fs::remove_dir_all(dir);
        return;
    }
    if let Ok(entries) = std::fs::read_dir(dir) {
        for entry in entries.flatten() {
            let path = entry.path();
            let _ = if path.is_dir() && !path.is_symlink() {
                std::fs::remove_dir_all(&path)
            } else {
                std::fs::remove_file(&path)
            };
        }
    }
}
