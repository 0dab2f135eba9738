//! The files a run leaves beside its CSVs: networks that load and are finite, the
//! checkpoint in depth, the solved tests, and the networks a run started from.

use super::*;

pub(super) fn read(path: &Path) -> Result<Vec<u8>, VerifyError> {
    fs::read(path).map_err(|e| bad(path, format!("cannot read it: {e}")))
}

/// An actor file of `algo` that loads, every weight finite.
pub(super) fn actor_file(path: &Path, algo: Algo) -> Result<(), VerifyError> {
    TrainedActor::from_file(algo, path).map_err(|e| bad_from(path, e))?;
    finite_file(path)
}

pub(super) fn finite_file(path: &Path) -> Result<(), VerifyError> {
    let loaded = Loaded::read(path).map_err(|e| bad_from(path, e))?;
    if let Some(tensor) = loaded.first_non_finite() {
        return Err(bad(
            path,
            format!("tensor '{tensor}' holds a value that is not finite"),
        ));
    }
    Ok(())
}

/// Every file of the checkpoint loads as the run's configuration builds it, finite, and
/// the replay buffer holds what the counters say.
pub(super) fn full_checkpoint(
    ckpt: &Path,
    agent: &AgentConfig,
    state: &TrainState,
) -> Result<(), VerifyError> {
    let (_learner, replay) = checkpoint::load(ckpt, state, agent).map_err(|e| bad_from(ckpt, e))?;
    let capacity = state.replay_capacity as u64;
    if replay.len() as u64 != state.env_steps.min(capacity) {
        return Err(bad(
            ckpt.join("replay.safetensors"),
            format!(
                "{} transitions for {} env steps (capacity {capacity})",
                replay.len(),
                state.env_steps
            ),
        ));
    }
    for &network in state.algo.info().networks {
        finite_file(&ckpt.join(learner::file_name(network)))?;
    }
    finite_file(&ckpt.join("optimizer.safetensors"))?;
    finite_file(&ckpt.join("replay.safetensors"))
}

/// A solved test's file (`solved.json`, `solved-best.json`), as written.
pub fn read_solved(path: &Path) -> Result<SolvedFile, VerifyError> {
    SolvedFile::read(path).map_err(|e| match e {
        evaluate::SolvedFileError::Io { source, .. } => {
            bad(path, format!("cannot read it: {source}"))
        }
        evaluate::SolvedFileError::Invalid { what, .. } => bad(path, what),
    })
}

/// `solved.json` and `solved-best.json`: their summary recomputed from their returns; those
/// of another test than `test`, of a run not finished, or of a best actor the run no
/// longer has, are stale.
pub(super) fn solved_tests(
    dir: &Path,
    test: Option<(u64, u64)>,
    progress: RunState,
    has_best: bool,
) -> Result<Vec<PathBuf>, VerifyError> {
    let mut stale = Vec::new();
    let actors = [TrainedActor::final_path(dir), Some(best::path(dir))];
    for ((name, wanted), actor) in [
        (evaluate::SolvedFile::FINAL_FILE, true),
        (evaluate::SolvedFile::BEST_FILE, has_best),
    ]
    .into_iter()
    .zip(actors)
    {
        let path = dir.join(name);
        if !path.is_file() {
            continue;
        }
        let file = read_solved(&path)?;
        let recomputed = evaluate::summarize(&file.returns);
        if recomputed != file.summary {
            return Err(bad(
                &path,
                "its summary (mean, std, min, max, episodes, solved) is not that of its returns",
            ));
        }
        let other_test = test.is_some_and(|(seed, episodes)| {
            file.seed != seed || file.returns.len() as u64 != episodes
        });
        if other_test || !progress.is_complete() || !wanted {
            stale.push(path);
            continue;
        }
        // A test names the actor file that played it: one swapped in since is refused.
        if let Some(actor) = actor.filter(|a| a.is_file()) {
            if file
                .names_another_actor(&actor)
                .map_err(|e| bad_from(&actor, e))?
            {
                return Err(bad(
                    &path,
                    format!(
                        "its actor_sha256 is not that of {}: the test of another actor",
                        actor.display()
                    ),
                ));
            }
        }
    }
    Ok(stale)
}

/// The networks a run started from: when their source is still there, its files must be
/// the ones whose SHA-256 config.toml records.
pub(super) fn init_sources(
    dir: &Path,
    config: &RunConfig,
    progress: RunState,
    unchecked: &mut Vec<String>,
) -> Result<(), VerifyError> {
    let Some(init) = &config.init_from else {
        return Ok(());
    };
    if init.sha256.is_empty() {
        return Ok(()); // planned; recorded when the run starts
    }
    // A comparison records its sources relative to the run's folder; an absolute path
    // stays what it is under join.
    let source = dir.join(&init.checkpoint);
    let Some(ckpt) = checkpoint::locate(&source) else {
        unchecked.push(format!(
            "{}: its initial networks' source {} is not here to hash",
            dir.display(),
            init.checkpoint
        ));
        return Ok(());
    };
    for &network in config.algo.info().networks {
        let path = ckpt.join(learner::file_name(network));
        let digest = crate::files::sha256_hex(&read(&path)?);
        if init.sha256.get(network) != Some(&digest) {
            let what = format!(
                "its initial {network} was {}, whose SHA-256 is no longer the one recorded",
                path.display()
            );
            // A run that still has to start from it cannot; one that has its own checkpoint
            // no longer needs it (its source trained on, or was trained again).
            if progress == RunState::Planned {
                return Err(bad(RunConfig::path(dir), what));
            }
            unchecked.push(format!("{}: {what}", dir.display()));
            return Ok(());
        }
    }
    Ok(())
}
