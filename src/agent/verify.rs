//! Whether a run folder is what it says. One place decides it, for `walker train --resume`,
//! for both engines of `walker compare` before they count a run as done, for `--status`,
//! for the report, and for `walker verify`: config.toml against what the run was planned
//! as, metrics.csv against itself (each row's env steps and rolling means recomputed) and
//! against the checkpoint's counters, state.json against the stop rule and the env-step
//! bound, eval.csv against the best actor's record, the networks loadable and finite, the
//! solved tests against their own returns and the test that is asked for, and the SHA-256 of
//! the networks a run started from.
//!
//! A folder that fails is bad input: the error names the file and what is wrong with it.
//! Nothing here writes; a caller that finds a stale solved test removes it itself.

use std::fs;
use std::path::{Path, PathBuf};

use super::best::{self, BestEval};
use super::checkpoint::{self, TrainState};
use super::config::{AgentConfig, Algo, ReadError, RunConfig, RunSettings};
use super::csv::{self, mean_last, EvalRow, MetricsRow, Row, TimingRow};
use super::evaluate::{self, SolvedFile};
use super::learner;
use super::TrainedActor;
use crate::nn::serialize::Loaded;

/// What is wrong with a run folder: the file, and why.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}: {what}", file.display())]
pub struct VerifyError {
    pub file: PathBuf,
    pub what: String,
}

fn bad(file: impl Into<PathBuf>, what: impl Into<String>) -> VerifyError {
    VerifyError {
        file: file.into(),
        what: what.into(),
    }
}

/// An error of a reader that already names the file: the file named once.
fn bad_from(file: &Path, error: impl std::fmt::Display) -> VerifyError {
    let text = error.to_string();
    let prefix = format!("{}: ", file.display());
    bad(file, text.strip_prefix(&prefix).unwrap_or(&text))
}

/// What a run was planned as (by a comparison); every field is checked against config.toml.
#[derive(Debug, Clone, PartialEq)]
pub struct Expected {
    pub algo: Algo,
    pub seed: u64,
    /// Episodes the plan asks of it (a run may have stopped earlier by its stop rule or
    /// its env-step bound).
    pub episodes: u64,
    /// Its settings, grid values applied; None for a plan from before they were recorded.
    pub settings: Option<RunSettings>,
    /// Where its networks start, as its config.toml must record it (a measured run after
    /// pretraining); None: from its seed.
    pub init_from: Option<String>,
    /// The solved test the plan asks for: (seed, episodes).
    pub test: Option<(u64, u64)>,
}

/// How deep to look.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Depth {
    /// Files, counters and the actors (what the engines and the report need; quick).
    Files,
    /// Also every network, the optimizer moments and the replay buffer of the checkpoint
    /// loaded and checked finite (`walker verify`).
    Full,
}

/// Where a run stands: the one answer that verification, every engine, `--status` and the
/// report go by. A verified folder is never `Missing`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunState {
    /// No folder, or no configuration in it: to be planned (again).
    Missing,
    /// Configured, no episode checkpointed yet (it starts from episode 0).
    Planned,
    /// Checkpointed at `episode`, more to do.
    Partial { episode: u64 },
    /// All episodes done, the stop rule met, or the env-step bound reached
    /// ([`RunConfig::finished`]).
    Complete { episode: u64 },
}

impl RunState {
    pub fn is_complete(self) -> bool {
        matches!(self, RunState::Complete { .. })
    }

    /// Episodes done and checkpointed: what a restart keeps.
    pub fn checkpointed(self) -> u64 {
        match self {
            RunState::Partial { episode } | RunState::Complete { episode } => episode,
            RunState::Missing | RunState::Planned => 0,
        }
    }
}

/// A run folder that passed.
#[derive(Debug, Clone)]
pub struct Verified {
    pub config: RunConfig,
    /// config.toml's text, as the run wrote it.
    pub config_text: String,
    /// Where the run stands (never `Missing`).
    pub state: RunState,
    /// Whether the folder is a published copy (no checkpoint; the final actor beside the
    /// CSV files, as `scripts/publish_results.sh` leaves it).
    pub published: bool,
    /// Solved-test files that belong to another test than the one asked for (or to an
    /// actor that trained on after them): to be removed and run again.
    pub stale: Vec<PathBuf>,
    /// What the folder's files do not allow to check (e.g. a published run's source
    /// networks), said so rather than passed over.
    pub unchecked: Vec<String>,
    /// metrics.csv's and eval.csv's rows up to the checkpoint, as read and checked: what the
    /// report then uses, read once. A finished run's are all its rows, but for a plan
    /// lowered to a run's checkpoint: the rows a kill left past it, which a resume trims, are
    /// not the run's.
    pub metrics: Vec<MetricsRow>,
    pub evals: Vec<EvalRow>,
}

mod artifacts;
mod counters;
mod evaluations;
mod plan;

pub use artifacts::read_solved;
use artifacts::{actor_file, full_checkpoint, init_sources, read, solved_tests};
pub use counters::{checkpoint_state, read_metrics};
use counters::{stop_and_bound, stop_rule_met, stopped_by_test, timing};
use evaluations::evaluations;
use plan::against_plan;

/// The run in `dir`, verified as far as its files allow; `expected` when a comparison
/// planned it.
pub fn run_folder(
    dir: &Path,
    expected: Option<&Expected>,
    depth: Depth,
) -> Result<Verified, VerifyError> {
    let config_path = RunConfig::path(dir);
    let (config, config_text) = RunConfig::read_with_text(dir).map_err(|e| match e {
        ReadError::Io { source, .. } => bad(&config_path, format!("cannot read it: {source}")),
        ReadError::Invalid(e) => bad_from(&config_path, e),
    })?;
    if let Some(expected) = expected {
        against_plan(&config_path, &config, expected)?;
    }
    let mut unchecked = Vec::new();
    // Read apart from validated: a run configured before a rule was added is still what
    // its files say, but it cannot train again here (a replay or a resume refuses it), and
    // what needs valid settings (the optimizer steps they imply, the networks they build)
    // is not checked.
    let valid = match config.agent.validate() {
        Ok(()) => true,
        Err(e) => {
            unchecked.push(format!(
                "{}: {e} (a rule of this walker, newer than the run or broken by hand): its counters and networks are not checked against it, and it cannot be replayed or resumed here",
                config_path.display()
            ));
            false
        }
    };
    let ckpt = checkpoint::locate(dir);
    let published = is_published(dir);
    let state = match &ckpt {
        Some(c) => Some(checkpoint::read_state(c).map_err(|e| bad_from(&c.join("state.json"), e))?),
        None => None,
    };
    if let (Some(c), Some(state), true) = (&ckpt, &state, valid) {
        checkpoint_state(c, &config, state)?;
    }
    let checkpointed = state.as_ref().map(|s| s.episode);
    // Rows past the checkpoint (none yet: past episode 0) may be half-written by a kill;
    // they are played again. A published copy's are all read strictly.
    let rows = read_metrics(
        dir,
        if published {
            None
        } else {
            Some(checkpointed.unwrap_or(0))
        },
    )?;
    let metrics = csv::path::<MetricsRow>(dir);
    let returns: Vec<f64> = rows.iter().map(|r| r.ret).collect();
    let planned_episodes = expected.map_or(config.episodes, |e| e.episodes);

    // What the run has done: the checkpoint's episodes, or a published run's rows.
    let done = match (&state, published) {
        (Some(state), _) => {
            let n = state.episode as usize;
            if rows.len() < n || returns[..n] != state.returns[..] {
                return Err(bad(
                    &metrics,
                    format!(
                        "{} episodes whose returns do not match the checkpoint's {} (state.json)",
                        rows.len(),
                        state.episode
                    ),
                ));
            }
            if n > 0 && rows[n - 1].env_steps != state.env_steps {
                return Err(bad(
                    &metrics,
                    format!(
                        "episode {n} ends at {} env steps, the checkpoint at {}",
                        rows[n - 1].env_steps,
                        state.env_steps
                    ),
                ));
            }
            Some((state.episode, state.env_steps, state.stopped))
        }
        (None, true) => {
            let stopped =
                stop_rule_met(&config.agent, &returns) || stopped_by_test(dir, &config, &rows)?;
            Some((
                rows.len() as u64,
                rows.last().map_or(0, |r| r.env_steps),
                stopped,
            ))
        }
        (None, false) => {
            // Planned, or killed before its first checkpoint: the rows it wrote are
            // played again from episode 0. More than a checkpoint interval's worth (or any,
            // with none but the last) means a checkpoint was deleted.
            let every = config.checkpoint_every;
            let n = rows.len() as u64;
            // Exactly `every` rows: killed between that row and the first checkpoint.
            if n > 0 && (every == 0 || n > every) {
                return Err(bad(
                    &metrics,
                    format!(
                        "{n} episodes but no checkpoint (checkpoint_every = {every}): it was removed, and the run cannot continue (--force starts it over)"
                    ),
                ));
            }
            None
        }
    };
    let progress = match done {
        None => RunState::Planned,
        Some((episode, env_steps, stopped)) => {
            stop_and_bound(dir, &config, &rows[..episode as usize], stopped)?;
            if episode > planned_episodes {
                return Err(bad(
                    &metrics,
                    format!("{episode} episodes, more than the {planned_episodes} planned"),
                ));
            }
            let complete = config.finished(planned_episodes, episode, env_steps, stopped);
            // Finished by its own config.toml (a plan lowered to a run's checkpoint leaves
            // rows past it that a resume trims), nothing may follow the checkpoint.
            if complete && config.finished(config.episodes, episode, env_steps, stopped) {
                // Nothing is written past a finished run's checkpoint: every row is read
                // strictly, and none may follow its last episode.
                let all = read_metrics(dir, None)?;
                if !published && all.len() as u64 != episode {
                    return Err(bad(
                        &metrics,
                        format!(
                            "{} episodes; the finished run's checkpoint has {episode}",
                            all.len()
                        ),
                    ));
                }
                RunState::Complete { episode }
            } else if complete {
                RunState::Complete { episode }
            } else if episode == 0 {
                RunState::Planned
            } else {
                RunState::Partial { episode }
            }
        }
    };
    let episodes_done = progress.checkpointed();
    let by_config = done.is_some_and(|(episode, env_steps, stopped)| {
        config.finished(config.episodes, episode, env_steps, stopped)
    });
    if progress.is_complete() && by_config {
        timing(dir, episodes_done)?;
    }
    let (best, evals) = evaluations(
        dir,
        &config,
        &rows[..episodes_done as usize],
        progress,
        &mut unchecked,
    )?;
    if let (Some(ckpt), Some(best)) = (&ckpt, &best) {
        // The checkpoint's copy is what a resume restores: it must load, and be the run's
        // own once the run is done.
        let kept = ckpt.join(best::BEST_ACTOR_FILE);
        if kept.is_file() {
            let at = best::read_eval(&kept).map_err(|e| bad_from(&kept, e))?;
            actor_file(&kept, config.algo)?;
            if progress.is_complete() && (at != *best || read(&kept)? != read(&best::path(dir))?) {
                return Err(bad(
                    &kept,
                    "not the run's best-actor.safetensors, though the run is finished",
                ));
            }
        }
    }
    // The final actor, and in depth every network of the checkpoint.
    if let Some(ckpt) = &ckpt {
        let state = state.as_ref().expect("a checkpoint has its state");
        if episodes_done > 0 {
            actor_file(&ckpt.join("actor.safetensors"), config.algo)?;
        }
        if depth == Depth::Full && valid {
            // Loading checks each network against state.json's SHA-256 as it reads it.
            full_checkpoint(ckpt, &config.agent, state)?;
        } else {
            checkpoint::check_hashes(ckpt, state).map_err(|e| bad_from(ckpt, e))?;
        }
        if state.networks_sha256.is_empty() {
            unchecked.push(format!(
                "{}: a checkpoint from before walker recorded its networks' SHA-256 (their files are not tied to it)",
                dir.display()
            ));
        }
    } else if published {
        let actor = dir.join("actor.safetensors");
        if actor.is_file() {
            actor_file(&actor, config.algo)?;
        } else {
            unchecked.push(format!(
                "{}: published without its final actor",
                dir.display()
            ));
        }
        if depth == Depth::Full {
            unchecked.push(format!(
                "{}: a published run keeps no checkpoint (critics, optimizer, replay buffer)",
                dir.display()
            ));
        }
    }
    let stale = solved_tests(dir, expected.and_then(|e| e.test), progress, best.is_some())?;
    init_sources(dir, &config, progress, &mut unchecked)?;
    let mut metrics = rows;
    metrics.truncate(episodes_done as usize);
    Ok(Verified {
        config,
        config_text,
        state: progress,
        published,
        stale,
        unchecked,
        metrics,
        evals,
    })
}

/// Whether the run folder `dir` is a published copy (`scripts/publish_results.sh`): its CSVs,
/// config, solved tests and actors only. A run walker trains always has its lock file and,
/// once it has episodes, a checkpoint; a published copy has episodes and neither.
pub fn is_published(dir: &Path) -> bool {
    checkpoint::locate(dir).is_none()
        && !dir.join(super::lock::LOCK_FILE).exists()
        && fs::metadata(csv::path::<MetricsRow>(dir))
            .is_ok_and(|m| m.len() > MetricsRow::HEADER.len() as u64 + 1)
}

#[cfg(test)]
#[path = "verify_tests.rs"]
mod tests;
