//! The local engine: a pool of `workers` slots on this machine, each running one chain
//! of runs (a pretraining run, then its measured run) as `walker train --resume RUN`
//! child processes, one after the other. The pool only starts processes and watches
//! their folders; everything a run does is `walker train`'s.

use std::collections::HashMap;
use std::fs::{self, File, OpenOptions};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use super::engine::{Ended, Engine, Event, Outcome};
use super::state::{self, RunState};
use super::{log_tail, run_dir, ComparePlan, ExperimentError, Phase, RunSpec};

/// How often the pool looks at its children and their metrics.
const POLL: Duration = Duration::from_millis(200);
/// The variable naming the engine's pid to each `walker train` it starts, which stops
/// once that process is gone (its parent changed).
pub const PARENT_ENV: &str = "WALKER_STOP_WITH_PARENT";
/// Log lines a failure report shows.
pub const TAIL_LINES: usize = 12;

pub struct LocalEngine<'a> {
    /// The `walker` executable the runs are started with.
    pub exe: PathBuf,
    pub workers: usize,
    /// Set by Ctrl-C or SIGTERM: the children are asked to stop (SIGTERM: each finishes
    /// its episode and checkpoints) and no new run starts.
    pub interrupt: &'a AtomicBool,
}

/// Before an engine starts anything: no run is held by a live process (an orphan of a
/// killed comparison would train beside the new one), and every folder is what the plan
/// says. Returns where each run stands, by name: what the engine goes by when it first
/// comes to a run (nothing but the engine writes in them meanwhile), so that a folder is
/// verified once before its training.
pub fn before_training(
    dir: &Path,
    plan: &ComparePlan,
) -> Result<HashMap<String, RunState>, ExperimentError> {
    let mut states = HashMap::new();
    for run in plan.runs() {
        let folder = run_dir(dir, &run);
        if crate::agent::lock::is_held(&folder) {
            return Err(ExperimentError::Busy {
                dir: folder.clone(),
                what: format!(
                    "still in use by {} (a training of this comparison still runs); wait for it or stop it, then resume",
                    crate::agent::lock::last_holder(&folder)
                        .map_or("another process".to_string(), |pid| format!("process {pid}"))
                ),
            });
        }
        states.insert(run.name(), state::check(dir, plan, &run)?);
    }
    Ok(states)
}

impl Engine for LocalEngine<'_> {
    /// Trains every run of `plan` in `dir` that is not complete. Each run must be planned
    /// (its config.toml written) or checkpointed before.
    fn train(
        &self,
        dir: &Path,
        plan: &ComparePlan,
        events: &mut dyn FnMut(Event<'_>),
    ) -> Result<Outcome, ExperimentError> {
        let mut known = before_training(dir, plan)?;
        let mut slots: Vec<Slot> = Vec::new();
        let result = self.pool(dir, plan, events, &mut slots, &mut known);
        if result.is_err() {
            // Nothing is left running (and holding its run's lock) behind an error.
            for slot in &slots {
                ask_to_stop(&slot.child);
            }
            for slot in &mut slots {
                let _ = slot.child.wait();
            }
        }
        result
    }
}

/// The log of a run's process: `DIR/logs/NAME.log` (outside the run folder, which stays
/// what `walker train` wrote whichever engine ran it).
pub fn log_path(dir: &Path, run: &RunSpec) -> PathBuf {
    dir.join("logs").join(format!("{}.log", run.name()))
}

struct Slot {
    chain: Vec<RunSpec>,
    step: usize,
    child: Child,
    shown: u64,
}

impl LocalEngine<'_> {
    fn pool(
        &self,
        dir: &Path,
        plan: &ComparePlan,
        events: &mut dyn FnMut(Event<'_>),
        slots: &mut Vec<Slot>,
        known: &mut HashMap<String, RunState>,
    ) -> Result<Outcome, ExperimentError> {
        let logs = dir.join("logs");
        fs::create_dir_all(&logs).map_err(|source| ExperimentError::Io {
            path: logs.clone(),
            source,
        })?;
        let mut queue: Vec<Vec<RunSpec>> = plan.chains();
        queue.reverse(); // popped from the end: chains start in plan order
        let mut failures = Vec::new();
        let mut forwarded = false;
        loop {
            let stopping = self.interrupt.load(Ordering::SeqCst);
            while !stopping && slots.len() < self.workers {
                let Some(chain) = queue.pop() else { break };
                if let Some(slot) = self.start_chain(dir, plan, chain, 0, events, known)? {
                    slots.push(slot);
                }
            }
            if stopping && !forwarded {
                for slot in slots.iter() {
                    ask_to_stop(&slot.child);
                }
                forwarded = true;
            }
            let mut k = 0;
            while k < slots.len() {
                let slot = &mut slots[k];
                let run = slot.chain[slot.step].clone();
                let run_folder = run_dir(dir, &run);
                let done = state::episodes_written(&run_folder);
                if done != slot.shown {
                    slot.shown = done;
                    events(Event::Progress { run: &run, done });
                }
                let Some(status) =
                    slot.child
                        .try_wait()
                        .map_err(|source| ExperimentError::Spawn {
                            run: run.label(),
                            source,
                        })?
                else {
                    k += 1;
                    continue;
                };
                let slot = slots.swap_remove(k);
                // Done only as its verified folder says, not as its exit code or state.json do.
                let verified = state::check(dir, plan, &run);
                let complete = verified.as_ref().is_ok_and(|s| s.is_complete());
                if let (true, Err(e)) = (status.success(), verified) {
                    events(Event::Ended {
                        run: &run,
                        how: Ended::Failed,
                    });
                    failures.push(e.into());
                } else if status.success() && complete {
                    events(Event::Ended {
                        run: &run,
                        how: Ended::Complete,
                    });
                    let next = slot.step + 1;
                    if !self.interrupt.load(Ordering::SeqCst) && next < slot.chain.len() {
                        if let Some(s) =
                            self.start_chain(dir, plan, slot.chain, next, events, known)?
                        {
                            slots.push(s);
                        }
                    }
                } else if self.interrupt.load(Ordering::SeqCst) {
                    events(Event::Ended {
                        run: &run,
                        how: Ended::Interrupted,
                    });
                } else {
                    events(Event::Ended {
                        run: &run,
                        how: Ended::Failed,
                    });
                    let log = log_path(dir, &run);
                    failures.push(ExperimentError::RunFailed {
                        run: run.label(),
                        status: match status.code() {
                            Some(code) => format!("exit code {code}"),
                            None => "killed by a signal".into(),
                        },
                        tail: log_tail(&log, TAIL_LINES),
                        log,
                    });
                }
            }
            if slots.is_empty() && (queue.is_empty() || self.interrupt.load(Ordering::SeqCst)) {
                break;
            }
            std::thread::sleep(POLL);
        }
        let interrupted = self.interrupt.load(Ordering::SeqCst) && state::any_left(dir, plan);
        Ok(Outcome {
            interrupted,
            failures,
        })
    }

    /// Starts the first run of `chain` from `step` on that is not complete; None when all
    /// are.
    fn start_chain(
        &self,
        dir: &Path,
        plan: &ComparePlan,
        chain: Vec<RunSpec>,
        mut step: usize,
        events: &mut dyn FnMut(Event<'_>),
        known: &mut HashMap<String, RunState>,
    ) -> Result<Option<Slot>, ExperimentError> {
        while step < chain.len() {
            let run = chain[step].clone();
            let folder = run_dir(dir, &run);
            let episodes = plan.episodes_of(&run);
            let mut now = match known.remove(&run.name()) {
                Some(checked) => checked,
                None => state::check(dir, plan, &run)?,
            };
            if now.is_complete() {
                step += 1;
                continue;
            }
            if now == RunState::Missing && run.phase == Phase::Measured && step > 0 {
                // A measured run after pretraining is configured as its pretraining run
                // was: planned again if its folder went missing.
                super::plan_from_pretraining(dir, &run, episodes)?;
                now = RunState::Planned;
            }
            events(Event::Started {
                run: &run,
                done: now.checkpointed(),
                of: episodes,
            });
            let child = self.spawn(dir, &run, &folder, episodes)?;
            return Ok(Some(Slot {
                chain,
                step,
                child,
                shown: now.checkpointed(),
            }));
        }
        Ok(None)
    }

    fn spawn(
        &self,
        dir: &Path,
        run: &RunSpec,
        folder: &Path,
        episodes: u64,
    ) -> Result<Child, ExperimentError> {
        let log = log_path(dir, run);
        let open = |path: &Path| -> Result<File, ExperimentError> {
            OpenOptions::new()
                .create(true)
                .append(true)
                .open(path)
                .map_err(|source| ExperimentError::Io {
                    path: path.to_path_buf(),
                    source,
                })
        };
        let out = open(&log)?;
        let err = out.try_clone().map_err(|source| ExperimentError::Io {
            path: log.clone(),
            source,
        })?;
        // Its own process group: a Ctrl-C at the terminal reaches the pool alone, which
        // passes on one SIGTERM (a second signal would make walker quit without saving).
        Command::new(&self.exe)
            .process_group(0)
            .arg("train")
            .arg("--quiet")
            .arg("--episodes")
            .arg(episodes.to_string())
            .arg("--resume")
            .arg(folder)
            // It stops with this process, should this one be killed outright.
            .env(PARENT_ENV, std::process::id().to_string())
            .stdin(Stdio::null())
            .stdout(out)
            .stderr(err)
            .spawn()
            .map_err(|source| ExperimentError::Spawn {
                run: run.label(),
                source,
            })
    }
}

/// Asks a child to finish its episode and checkpoint (SIGTERM, through `kill`: this crate
/// has no unsafe code outside the physics wrapper). A child already gone is no error.
fn ask_to_stop(child: &Child) {
    let _ = Command::new("kill")
        .arg("-TERM")
        .arg(child.id().to_string())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status();
}
