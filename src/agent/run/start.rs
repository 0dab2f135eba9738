//! How a run begins: a new one (from its seed, or from another run's final networks), a
//! planned one (its config.toml written for an engine to start), and the folder it claims.

use std::fs;
use std::path::{Path, PathBuf};

use super::*;

/// Where a new run's networks come from besides its seed.
pub(super) enum Init<'a> {
    /// The final checkpoint of the run in this folder (hashes recorded now).
    Source(&'a Path),
    /// The files a planned run recorded (hashes checked; recorded now when it planned
    /// none, its source not having finished then).
    Recorded(&'a InitFrom),
}

/// Creates and locks a run folder; whether it was empty (a lock file and temporaries left
/// by a kill do not count). Refused when not empty unless `force`.
fn claim(dir: &Path, force: bool) -> Result<(FolderLock, bool), TrainError> {
    let folder = |source| TrainError::Folder {
        path: dir.to_path_buf(),
        source,
    };
    // A published copy is a record: nothing, not even a lock file, is written in it.
    if super::super::verify::is_published(dir) {
        return Err(TrainError::Published(dir.to_path_buf()));
    }
    fs::create_dir_all(dir).map_err(folder)?;
    let lock = FolderLock::acquire(dir)?;
    let mut contents = fs::read_dir(dir).map_err(folder)?;
    let empty = !contents.any(|e| {
        e.map_or(true, |e| {
            let name = e.file_name();
            name != LOCK_FILE && !crate::files::is_temporary(&name.to_string_lossy())
        })
    });
    if !empty && !force {
        return Err(TrainError::NotEmpty(dir.to_path_buf()));
    }
    // Starting over clears a run's outputs; a folder that is not a run (the user's own
    // config.toml, a CSV of theirs) is not one to write over.
    if !empty && !is_run(dir) {
        return Err(TrainError::NotARun(dir.to_path_buf()));
    }
    remove_stale_temporaries(dir)?;
    Ok((lock, empty))
}

/// Whether `dir` holds a run: a config.toml that reads as a run's configuration (its
/// values not checked: a run configured before a rule was added is still a run), as
/// every run folder has from its start, planned ones included.
fn is_run(dir: &Path) -> bool {
    RunConfig::read(dir).is_ok()
}

/// The folders `create_dir_all(dir)` would create, `dir` first.
fn missing_folders(dir: &Path) -> Vec<PathBuf> {
    dir.ancestors()
        .take_while(|p| !p.as_os_str().is_empty() && fs::symlink_metadata(p).is_err())
        .map(Path::to_path_buf)
        .collect()
}

/// After a refused start: removes the lock file it created (unless the refusal was the
/// lock's own: then it never held it) and the folders it created (`created`, from
/// [`missing_folders`]) where they are left empty, so that a refused command leaves no
/// trace. Best effort: the refusal is what gets reported.
fn undo_claim(dir: &Path, created: &[PathBuf], lock_was_there: bool, error: &TrainError) {
    if lock_was_there || matches!(error, TrainError::Lock(_)) {
        return;
    }
    let _ = fs::remove_file(dir.join(LOCK_FILE));
    for p in created {
        // remove_dir removes empty folders only: one holding anything else stays.
        if fs::remove_dir(p).is_err() {
            break;
        }
    }
}

fn write_csv_headers(dir: &Path) -> Result<(), TrainError> {
    csv::start::<MetricsRow>(dir).map_err(io(&csv::path::<MetricsRow>(dir)))?;
    csv::start::<TimingRow>(dir).map_err(io(&csv::path::<TimingRow>(dir)))?;
    csv::start::<EvalRow>(dir).map_err(io(&csv::path::<EvalRow>(dir)))
}

impl Trainer {
    /// A new run in `dir`, which must not exist yet, or be empty, unless `force`; its
    /// networks from the seed, or from the final checkpoint of the run in `init_from`.
    /// Nothing in `dir` is removed before the new run is known to be possible (its
    /// configuration valid, its replay buffer allocated, its initial networks loaded).
    pub fn create(
        dir: &Path,
        config: RunConfig,
        force: bool,
        init_from: Option<&Path>,
    ) -> Result<Trainer, TrainError> {
        config.agent.validate()?;
        let created = missing_folders(dir);
        let lock_was_there = fs::symlink_metadata(dir.join(LOCK_FILE)).is_ok();
        let started = claim(dir, force).and_then(|(lock, empty)| {
            Trainer::start(dir, lock, config, init_from.map(Init::Source), !empty)
        });
        if let Err(e) = &started {
            // The lock, moved into the start, is released by now.
            undo_claim(dir, &created, lock_was_there, e);
        }
        started
    }

    /// Writes a run's configuration into `dir` (new or empty) without training: a planned
    /// run, which `walker train --resume DIR` starts (as each engine of `walker compare`
    /// does). With `init_from`, the run will start from that run's final checkpoint, which
    /// need not exist yet (a pretraining run planned beside it); its files' SHA-256 are
    /// recorded when the run starts.
    pub fn plan(
        dir: &Path,
        mut config: RunConfig,
        init_from: Option<&Path>,
    ) -> Result<(), TrainError> {
        config.agent.validate()?;
        let (_lock, empty) = claim(dir, false)?;
        if !empty {
            return Err(TrainError::NotEmpty(dir.to_path_buf()));
        }
        config.init_from = init_from.map(|source| InitFrom {
            checkpoint: source.display().to_string(),
            sha256: Default::default(),
        });
        write_atomic(&RunConfig::path(dir), config.to_toml().as_bytes())?;
        write_csv_headers(dir)
    }

    /// The run from episode 0: `dir` is locked, and holds old outputs to clear when
    /// `clear` (a forced start over, or a planned run that never checkpointed).
    pub(super) fn start(
        dir: &Path,
        lock: FolderLock,
        mut config: RunConfig,
        init: Option<Init<'_>>,
        clear: bool,
    ) -> Result<Trainer, TrainError> {
        let seed = config.seed;
        let replay = Replay::new(config.agent.buffer_size)?;
        let mut env = BipedalWalker::new(config.hardcore)?;
        env.set_fresh_world_each_reset(true);
        let mut learner =
            Learner::new(&config.agent, &mut Pcg64::for_purpose(seed, NETWORK_STREAM));
        match init {
            None => {}
            Some(Init::Source(source)) => {
                // A run starts from another's *final* networks, which no process is still
                // writing.
                require_finished(source)?;
                if super::super::lock::is_held(source) {
                    return Err(TrainError::Lock(LockError::Held {
                        dir: source.to_path_buf(),
                        holder: super::super::lock::last_holder(source),
                    }));
                }
                let mut found = load_initial_networks(source, config.algo, &mut learner)?;
                // Recorded absolute: a resume reads it from the run's folder, not from the
                // folder the command was given in.
                let ckpt = Path::new(&found.checkpoint);
                found.checkpoint = fs::canonicalize(ckpt)
                    .map_err(io(ckpt))?
                    .display()
                    .to_string();
                config.init_from = Some(found);
            }
            Some(Init::Recorded(recorded)) => {
                // A comparison plans its runs with sources relative to their folders.
                let source = dir.join(&recorded.checkpoint);
                if recorded.sha256.is_empty() {
                    // Planned before its source finished: it must have by now.
                    require_finished(&source)?;
                }
                let found = load_initial_networks(&source, config.algo, &mut learner)?;
                if recorded.sha256.is_empty() {
                    // The files are those of now; the path stays as planned.
                    config.init_from = Some(InitFrom {
                        checkpoint: recorded.checkpoint.clone(),
                        sha256: found.sha256,
                    });
                } else if found.sha256 != recorded.sha256 {
                    return Err(TrainError::Inconsistent {
                        dir: dir.to_path_buf(),
                        what: format!(
                            "its initial networks in {} are not the files it was planned with (their SHA-256 differ from config.toml's)",
                            source.display()
                        ),
                    });
                }
            }
        }
        if clear {
            for name in RUN_OUTPUTS {
                let p = dir.join(name);
                if p.is_dir() {
                    fs::remove_dir_all(&p).map_err(io(&p))?;
                } else if p.exists() {
                    fs::remove_file(&p).map_err(io(&p))?;
                }
            }
        }
        let trainer = Trainer {
            replay,
            exploration_rng: Pcg64::for_purpose(seed, EXPLORATION_STREAM),
            replay_rng: Pcg64::for_purpose(seed, REPLAY_STREAM),
            update_rng: Pcg64::for_purpose(seed, UPDATE_STREAM),
            batch: Batch::zeros(config.agent.batch_size, OBS_DIM, ACT_DIM),
            episode: 0,
            env_steps: 0,
            returns: Vec::new(),
            stopped: false,
            wall_before: 0.0,
            best_eval_mean: None,
            dir: dir.to_path_buf(),
            env,
            learner,
            config,
            _lock: lock,
        };
        trainer.write_config()?;
        write_csv_headers(dir)?;
        Ok(trainer)
    }
}

/// A planned run's source must have finished: its latest checkpoint is its final one.
fn require_finished(source: &Path) -> Result<(), TrainError> {
    let unfinished = |what: String| TrainError::Inconsistent {
        dir: source.to_path_buf(),
        what,
    };
    let ckpt =
        checkpoint::locate(source).ok_or_else(|| TrainError::NoCheckpoint(source.to_path_buf()))?;
    let state = checkpoint::read_state(&ckpt).map_err(TrainError::Load)?;
    // A source configured before a rule was added is still a source: its values are not
    // what the new run trains with.
    let config = RunConfig::read(source)?;
    let done = config.finished(
        config.episodes,
        state.episode,
        state.env_steps,
        state.stopped,
    );
    if !done {
        return Err(unfinished(format!(
            "a run starts from its final networks, and it has not finished ({} of {} episodes)",
            state.episode, config.episodes
        )));
    }
    Ok(())
}

/// Loads the four networks of the final checkpoint of the run in `source` into `learner`,
/// refusing another algorithm or other network shapes; returns what was loaded, with each
/// file's SHA-256.
fn load_initial_networks(
    source: &Path,
    algo: Algo,
    learner: &mut Learner,
) -> Result<InitFrom, TrainError> {
    let ckpt =
        checkpoint::locate(source).ok_or_else(|| TrainError::NoCheckpoint(source.to_path_buf()))?;
    let state = checkpoint::read_state(&ckpt).map_err(TrainError::Load)?;
    if state.algo != algo {
        return Err(TrainError::NotThisAlgo {
            dir: source.to_path_buf(),
            found: state.algo,
            asked: algo,
        });
    }
    let mut sha256 = std::collections::BTreeMap::new();
    for &network in learner.network_names() {
        let path = ckpt.join(super::super::learner::file_name(network));
        let bytes = fs::read(&path).map_err(|source| {
            TrainError::Load(CheckpointError::Io {
                path: path.clone(),
                source,
            })
        })?;
        let digest = crate::files::sha256_hex(&bytes);
        let file = Loaded::from_bytes(path.display().to_string(), bytes)
            .map_err(|e| TrainError::Load(e.into()))?;
        learner
            .load_network(network, &file)
            .map_err(|e| TrainError::Load(e.into()))?;
        sha256.insert(network.to_string(), digest);
    }
    Ok(InitFrom {
        checkpoint: ckpt.display().to_string(),
        sha256,
    })
}
