//! The in-process engine: every run trained in this process, one at a time, chain by chain
//! (a pretraining run, then its measured run), as `walker train --resume RUN` would train
//! it. For a program that runs a study through the library and wants no child processes;
//! the local engine's processes are what a comparison on the command line uses, for
//! parallel runs and a crash that takes down one run only.

use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};

use super::engine::{Ended, Engine, Event, Outcome};
use super::state::{self, RunState};
use super::{run_dir, ComparePlan, ExperimentError, Phase};
use crate::agent::run::Outcome as RunOutcome;
use crate::agent::Trainer;

/// Trains a study's runs here, one after another; `interrupt` stops it between episodes
/// (the run under way checkpoints).
pub struct InProcess<'a> {
    pub interrupt: &'a AtomicBool,
}

impl Engine for InProcess<'_> {
    /// Trains every run of `plan` in `dir` that is not complete.
    fn train(
        &self,
        dir: &Path,
        plan: &ComparePlan,
        events: &mut dyn FnMut(Event<'_>),
    ) -> Result<Outcome, ExperimentError> {
        let mut known = super::local::before_training(dir, plan)?;
        let mut failures = Vec::new();
        for chain in plan.chains() {
            for (step, run) in chain.iter().enumerate() {
                if self.interrupt.load(Ordering::SeqCst) {
                    break;
                }
                let folder = run_dir(dir, run);
                let episodes = plan.episodes_of(run);
                let mut now = match known.remove(&run.name()) {
                    Some(checked) => checked,
                    None => state::check(dir, plan, run)?,
                };
                if now.is_complete() {
                    continue;
                }
                if now == RunState::Missing && run.phase == Phase::Measured && step > 0 {
                    super::plan_from_pretraining(dir, run, episodes)?;
                    now = RunState::Planned;
                }
                events(Event::Started {
                    run,
                    done: now.checkpointed(),
                    of: episodes,
                });
                let trained =
                    Trainer::resume(&folder, Some(episodes), Some(run.algo)).and_then(|mut t| {
                        t.run(self.interrupt, &mut |r| {
                            events(Event::Progress {
                                run,
                                done: r.episode,
                            })
                        })
                    });
                match trained {
                    Ok(RunOutcome::Interrupted) => {
                        events(Event::Ended {
                            run,
                            how: Ended::Interrupted,
                        });
                        break;
                    }
                    // Done only as its verified folder says.
                    Ok(_) => match state::check(dir, plan, run) {
                        Ok(s) if s.is_complete() => events(Event::Ended {
                            run,
                            how: Ended::Complete,
                        }),
                        other => {
                            events(Event::Ended {
                                run,
                                how: Ended::Failed,
                            });
                            failures.push(match other {
                                Err(e) => e.into(),
                                Ok(s) => {
                                    ExperimentError::Invalid(crate::agent::verify::VerifyError {
                                        file: folder.clone(),
                                        what: format!("trained, yet not complete ({s:?})"),
                                    })
                                }
                            });
                            break;
                        }
                    },
                    Err(e) => {
                        events(Event::Ended {
                            run,
                            how: Ended::Failed,
                        });
                        // The chain stops here; the others go on.
                        failures.push(ExperimentError::Train {
                            run: run.label(),
                            source: Box::new(e),
                        });
                        break;
                    }
                }
            }
        }
        let interrupted = self.interrupt.load(Ordering::SeqCst) && state::any_left(dir, plan);
        Ok(Outcome {
            interrupted,
            failures,
        })
    }
}
