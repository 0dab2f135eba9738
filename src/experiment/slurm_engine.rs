//! The Slurm engine's steps for a study, on top of [`super::slurm`]'s files and commands:
//! submit a new array, or resubmit what a resumed one left (its failed or missing tasks);
//! wait until none of its tasks is queued, with progress read from the run folders; and
//! say whether every run is done. The command line only prints what each step returns.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use super::engine::{Engine, Event, Outcome};
use super::local::TAIL_LINES;
use super::slurm::{self, ArrayOptions, Queued, Status};
use super::{run_dir, state, ComparePlan, ExperimentError};

/// How often a wait looks at the queue and the run folders.
const WAIT_POLL: Duration = Duration::from_secs(2);

/// What a submission did.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Submitted {
    /// A new array: its job, its task count, and its batch script.
    Array {
        job: String,
        tasks: usize,
        script: PathBuf,
    },
    /// A resumed array's failed or missing runs, as tasks of a new job.
    Resubmitted { job: String, tasks: Vec<usize> },
    /// Nothing to submit: every run is done.
    AllDone,
    /// Nothing to submit: what is not done is still queued or running.
    InQueue,
}

/// A study's runs on a Slurm cluster, one array task per chain (a shared filesystem is
/// assumed: the nodes run `exe` in the study's folder). As an [`Engine`] it submits (or
/// resubmits what is left), waits for the queue to empty and says which runs failed; the
/// command line also submits without waiting.
pub struct SlurmEngine<'a> {
    /// The `walker` executable the tasks run, by a path the nodes see.
    pub exe: PathBuf,
    /// The array's options (new arrays only; a resumed one keeps its script's).
    pub options: ArrayOptions,
    /// The cluster's configuration (None: the environment's `SLURM_CONF`, or the default).
    pub conf: Option<PathBuf>,
    /// Stops a wait (the array goes on in Slurm).
    pub interrupt: &'a AtomicBool,
}

/// Where a wait stands: the comparison's tasks in the queue, and its episodes written.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Waiting {
    pub running: usize,
    pub pending: usize,
    pub done: u64,
    pub total: u64,
}

/// The comparison's folder as the nodes will see it: absolute.
pub fn absolute(dir: &Path) -> PathBuf {
    std::path::absolute(dir).unwrap_or_else(|_| dir.to_path_buf())
}

impl SlurmEngine<'_> {
    /// Submits the study in `dir`: a new array when `fresh`, else the runs a resumed one
    /// left. A run folder that is not what the plan says stops it: never resubmitted.
    pub fn submit(
        &self,
        dir: &Path,
        plan: &ComparePlan,
        fresh: bool,
    ) -> Result<Submitted, ExperimentError> {
        if fresh {
            slurm::write_array(&absolute(dir), plan, &self.exe, &self.options)?;
            let job = slurm::submit(dir, None, self.conf.as_deref())?;
            return Ok(Submitted::Array {
                job,
                tasks: plan.chains().len(),
                script: slurm::slurm_dir(dir).join(slurm::SCRIPT_FILE),
            });
        }
        // The plan's episodes may have changed (a resume asking for more).
        slurm::write_runs(dir, plan)?;
        let rows = slurm::status(dir, plan, self.conf.as_deref())?;
        refuse_invalid(dir, &rows)?;
        let tasks = slurm::to_resubmit(&rows);
        if !tasks.is_empty() {
            let job = slurm::submit(dir, Some(&tasks), self.conf.as_deref())?;
            return Ok(Submitted::Resubmitted { job, tasks });
        }
        Ok(if all_done(&rows) {
            Submitted::AllDone
        } else {
            Submitted::InQueue
        })
    }

    /// Waits until none of the study's tasks is queued, telling `progress` where it stands
    /// at every look; false when `interrupt` stopped the wait (the array goes on).
    pub fn wait(
        &self,
        dir: &Path,
        plan: &ComparePlan,
        progress: &mut dyn FnMut(Waiting),
    ) -> Result<bool, ExperimentError> {
        let runs = plan.runs();
        let total: u64 = runs.iter().map(|r| plan.episodes_of(r)).sum();
        loop {
            if self.interrupt.load(Ordering::SeqCst) {
                return Ok(false);
            }
            let queued = slurm::queue(dir, plan, self.conf.as_deref())?;
            let done = runs
                .iter()
                .map(|r| {
                    let folder = run_dir(dir, r);
                    let of = plan.episodes_of(r);
                    if state::of_run(&folder, of).is_complete() {
                        of
                    } else {
                        state::episodes_written(&folder).min(of)
                    }
                })
                .sum();
            let running = queued.iter().filter(|q| q.1 == Queued::Running).count();
            progress(Waiting {
                running,
                pending: queued.len() - running,
                done,
                total,
            });
            if queued.is_empty() {
                return Ok(true);
            }
            std::thread::sleep(WAIT_POLL);
        }
    }

    /// After a wait: Ok when every run is done; else the runs' status as `--status` shows
    /// it, for the error that says which failed.
    pub fn finished(
        &self,
        dir: &Path,
        plan: &ComparePlan,
    ) -> Result<Result<(), String>, ExperimentError> {
        let rows = slurm::status(dir, plan, self.conf.as_deref())?;
        refuse_invalid(dir, &rows)?;
        Ok(if all_done(&rows) {
            Ok(())
        } else {
            Err(slurm::status_text(dir, &rows, TAIL_LINES))
        })
    }
}

fn all_done(rows: &[(super::RunSpec, usize, Status)]) -> bool {
    rows.iter()
        .all(|(_, _, s)| matches!(s, Status::Done { .. }))
}

/// A run folder that is not what the plan says stops the study: it is bad input, neither
/// reported nor resubmitted.
fn refuse_invalid(
    dir: &Path,
    rows: &[(super::RunSpec, usize, Status)],
) -> Result<(), ExperimentError> {
    for (run, _, status) in rows {
        if let Status::Invalid { what } = status {
            return Err(ExperimentError::InvalidRun {
                dir: run_dir(dir, run),
                what: what.clone(),
            });
        }
    }
    Ok(())
}

impl Engine for SlurmEngine<'_> {
    /// Submits a new array, or what a resumed one left, and waits until none of its tasks
    /// is queued; runs not done then are the outcome's failure.
    fn train(
        &self,
        dir: &Path,
        plan: &ComparePlan,
        events: &mut dyn FnMut(Event<'_>),
    ) -> Result<Outcome, ExperimentError> {
        let done = Outcome {
            interrupted: false,
            failures: Vec::new(),
        };
        if self.submit(dir, plan, !slurm::is_slurm(dir))? == Submitted::AllDone {
            return Ok(done);
        }
        let runs = plan.runs();
        let mut shown = vec![None; runs.len()];
        let waited = self.wait(dir, plan, &mut |_| {
            for (run, shown) in runs.iter().zip(shown.iter_mut()) {
                let written = state::episodes_written(&run_dir(dir, run));
                if *shown != Some(written) {
                    *shown = Some(written);
                    events(Event::Progress { run, done: written });
                }
            }
        })?;
        if !waited {
            return Ok(Outcome {
                interrupted: true,
                failures: Vec::new(),
            });
        }
        Ok(match self.finished(dir, plan)? {
            Ok(()) => done,
            Err(status) => Outcome {
                interrupted: false,
                failures: vec![ExperimentError::ArrayUnfinished { status }],
            },
        })
    }
}
