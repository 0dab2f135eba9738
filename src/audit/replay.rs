//! Replays and retests: a run's first episodes retrained from its config.toml and compared
//! byte for byte with its files, and its solved tests played again with the actors they name.

use std::fs;
use std::path::Path;
use std::sync::atomic::AtomicBool;

use crate::agent::verify::{self, Verified, VerifyError};
use crate::agent::{best, evaluate, RunConfig, TrainedActor, Trainer};

use super::{AuditError, Checks};

type Replayed = Result<Option<u64>, AuditError>;

/// Episodes replayed, and the actor files compared when the whole run was.
type ReplayedWhole = Result<Option<(u64, usize)>, AuditError>;

pub(super) fn split(replayed: Option<(u64, usize)>) -> (Option<u64>, usize) {
    match replayed {
        Some((episodes, actors)) => (Some(episodes), actors),
        None => (None, 0),
    }
}

pub(super) fn replay_and_retest(
    dir: &Path,
    verified: &Verified,
    checks: Checks,
) -> (ReplayedWhole, Replayed) {
    (
        replay_run(dir, verified, episodes_to_replay(verified, checks)),
        retest_run(dir, verified, checks.retest),
    )
}

/// The episodes a replay retrains: the first `checks.replay`, and on through the run's
/// `checks.replay_learning`-th episode that learned (all its episodes when fewer learned: a
/// run that ended within them, so a short one).
fn episodes_to_replay(verified: &Verified, checks: Checks) -> u64 {
    let Some(nth) = checks.replay_learning.checked_sub(1) else {
        return checks.replay;
    };
    let through = usize::try_from(nth)
        .ok()
        .and_then(|nth| verified.metrics.iter().filter(|r| r.learned()).nth(nth))
        .map_or(verified.state.checkpointed(), |row| row.episode);
    // At least one: a run with nothing trained yet is then replayed as far as it goes (0
    // episodes), as `--replay` replays it, not passed over.
    checks.replay.max(through).max(1)
}

/// How many of a run's first `replayed` episodes learned.
pub(super) fn learning_within(verified: &Verified, replayed: Option<u64>) -> u64 {
    let replayed = replayed.unwrap_or(0);
    verified
        .metrics
        .iter()
        .filter(|r| r.episode <= replayed && r.learned())
        .count() as u64
}

/// Whether the actor a solved test names is kept in the run's folder (a published copy may
/// leave it out).
pub(super) fn actor_kept(dir: &Path, best_actor: bool) -> bool {
    if best_actor {
        best::path(dir).is_file()
    } else {
        TrainedActor::final_is_kept(dir)
    }
}

pub(super) fn replay_note(dir: &Path, config: &RunConfig) -> String {
    match &config.init_from {
        Some(init) => format!(
            "{}: not replayed: it starts from the networks of {}, which this folder does not keep",
            dir.display(),
            init.checkpoint
        ),
        None => format!(
            "{}: not replayed: trained on {}, and this walker runs {}",
            dir.display(),
            config.physics,
            crate::physics::backend_name()
        ),
    }
}

/// Retrains the first `episodes` episodes of the run in `dir` from its config.toml (in a
/// temporary folder) and compares metrics.csv and eval.csv with the run's, byte for byte;
/// a finished run replayed whole also has its final and best actors' files compared.
/// None when it cannot be replayed here: another physics backend, or initial networks
/// the folder does not keep.
fn replay_run(dir: &Path, verified: &Verified, episodes: u64) -> ReplayedWhole {
    let done = verified.state.checkpointed();
    if episodes == 0 {
        return Ok(None);
    }
    let episodes = episodes.min(done);
    if episodes == 0 {
        return Ok(Some((0, 0))); // planned: nothing trained to compare with
    }
    let whole = episodes == done && verified.state.is_complete();
    let mut config = verified.config.clone();
    if config.physics != crate::physics::backend_name() {
        return Ok(None);
    }
    let source = match &config.init_from {
        Some(init) => {
            let mut source = dir.join(&init.checkpoint);
            if crate::agent::checkpoint::locate(&source).is_none() {
                return Ok(None);
            }
            // `train --init-from` records the source's checkpoint folder; its run is above.
            if source.join("state.json").is_file() {
                if let Some(run) = source.parent() {
                    source = run.to_path_buf();
                }
            }
            Some(source)
        }
        None => None,
    };
    config.episodes = episodes;
    config.init_from = None;
    // Removed when dropped, also when the replay fails.
    let scratch_dir = tempfile::Builder::new()
        .prefix("walker-replay-")
        .tempdir()
        .map_err(|source| AuditError::Io {
            path: std::env::temp_dir(),
            source,
        })?;
    let scratch = scratch_dir.path();
    let replay = |e| AuditError::Replay {
        dir: dir.to_path_buf(),
        source: Box::new(e),
    };
    let result = (|| {
        let mut trainer =
            Trainer::create(scratch, config.clone(), false, source.as_deref()).map_err(replay)?;
        trainer
            .run(&AtomicBool::new(false), &mut |_| {})
            .map_err(replay)?;
        drop(trainer);
        use crate::agent::csv::{EvalRow, MetricsRow, Row};
        for name in [MetricsRow::FILE, EvalRow::FILE] {
            let (ours, theirs) = (scratch.join(name), dir.join(name));
            let read = |p: &Path| {
                fs::read_to_string(p).map_err(|source| AuditError::Io {
                    path: p.to_path_buf(),
                    source,
                })
            };
            let ours = read(&ours)?;
            let theirs = if theirs.is_file() {
                read(&theirs)?
            } else {
                String::new()
            };
            let n = ours.lines().count();
            let theirs_head: Vec<&str> = theirs.lines().take(n).collect();
            if let Some(k) = ours
                .lines()
                .zip(theirs_head.iter().copied().chain(std::iter::repeat("")))
                .position(|(a, b)| a != b)
            {
                return Err(VerifyError {
                    file: dir.join(name),
                    what: format!(
                        "line {}: retrained from config.toml it reads '{}', the file '{}'",
                        k + 1,
                        ours.lines().nth(k).unwrap_or(""),
                        theirs_head.get(k).copied().unwrap_or("")
                    ),
                }
                .into());
            }
        }
        let mut actors = 0;
        if whole {
            // The retrained run's actors against the run's: the strongest claim, that these
            // networks are what this config.toml trains.
            let pairs = [
                (
                    TrainedActor::final_path(scratch),
                    TrainedActor::final_path(dir),
                ),
                (Some(best::path(scratch)), Some(best::path(dir))),
            ];
            for (ours, theirs) in pairs {
                let (Some(ours), Some(theirs)) = (ours, theirs) else {
                    continue;
                };
                if !theirs.is_file() && !ours.is_file() {
                    continue;
                }
                let hash = |p: &Path| {
                    if p.is_file() {
                        crate::files::sha256_of(p).map_err(|source| AuditError::Io {
                            path: p.to_path_buf(),
                            source,
                        })
                    } else {
                        Ok("none".to_string())
                    }
                };
                let (a, b) = (hash(&ours)?, hash(&theirs)?);
                if a != b {
                    return Err(VerifyError {
                        file: theirs.clone(),
                        what: format!(
                            "retrained whole from config.toml, the run's actor has SHA-256 {a}, this file {b}"
                        ),
                    }
                    .into());
                }
                actors += 1;
            }
        }
        Ok(Some((episodes, actors)))
    })();
    result
}

/// Plays the first `episodes` episodes of each of the run's solved tests (`solved.json`
/// with its final actor, `solved-best.json` with its best-evaluation actor) again, on the
/// test's own courses, and compares the returns with the file's bit for bit: a return
/// edited by hand, or an actor swapped after its test, fails. Returns the episodes
/// compared per test (the fewest; 0 when the run has no solved test), None when the
/// physics differs or the folder does not keep the actor a test names.
fn retest_run(dir: &Path, verified: &Verified, episodes: u64) -> Result<Option<u64>, AuditError> {
    let config = &verified.config;
    if episodes == 0 || config.physics != crate::physics::backend_name() {
        return Ok(None);
    }
    let mut tested: Option<u64> = None;
    for (name, best_actor) in [
        (evaluate::SolvedFile::FINAL_FILE, false),
        (evaluate::SolvedFile::BEST_FILE, true),
    ] {
        let path = dir.join(name);
        if !path.is_file() {
            continue;
        }
        let file = verify::read_solved(&path)?;
        if !actor_kept(dir, best_actor) {
            return Ok(None); // nothing to play it with; the notes say so
        }
        let n = episodes.min(file.returns.len() as u64);
        let loaded = if best_actor {
            let actor = best::path(dir);
            TrainedActor::from_file(config.algo, &actor).map_err(|e| VerifyError {
                file: actor,
                what: e.to_string(),
            })
        } else {
            TrainedActor::final_of_run(dir, config.algo).map_err(|e| VerifyError {
                file: dir.to_path_buf(),
                what: format!("its final actor: {e}"),
            })
        };
        let mut actor = loaded?;
        let returns =
            evaluate::returns(&mut actor, config.hardcore, file.seed, n).map_err(|source| {
                AuditError::Retest {
                    dir: dir.to_path_buf(),
                    source,
                }
            })?;
        if let Some(k) =
            (0..n as usize).find(|&k| returns[k].to_bits() != file.returns[k].to_bits())
        {
            let whose = if best_actor {
                "the best-evaluation actor"
            } else {
                "the final actor"
            };
            return Err(VerifyError {
                file: path,
                what: format!(
                    "episode {} of the test (seed {}): {whose} returns {}, the file says {}",
                    k + 1,
                    file.seed,
                    returns[k],
                    file.returns[k]
                ),
            }
            .into());
        }
        tested = Some(tested.map_or(n, |t| t.min(n)));
    }
    Ok(Some(tested.unwrap_or(0)))
}
