//! How a run continues: from its checkpoint, checked against its metrics and counters so
//! that a resumed run gives the same bits as one never interrupted.

use std::fs;
use std::path::Path;

use super::start::Init;
use super::*;

impl Trainer {
    /// Continues the run in `dir` from its checkpoint, up to `episodes` in total (the
    /// configured number when None). Rows the CSV files hold past the checkpoint (written
    /// before a kill) are dropped: they will be written again, identically. The checkpoint,
    /// its state and the metrics must agree, and the run must be of `algo` when one is
    /// asked for, or nothing is touched.
    pub fn resume(
        dir: &Path,
        episodes: Option<u64>,
        algo: Option<Algo>,
    ) -> Result<Trainer, TrainError> {
        if !dir.is_dir() {
            return Err(TrainError::NoCheckpoint(dir.to_path_buf()));
        }
        // A published copy is a record: nothing, not even a lock file, is written in it.
        if super::super::verify::is_published(dir) {
            return Err(TrainError::PublishedResume(dir.to_path_buf()));
        }
        let lock = FolderLock::acquire(dir)?;
        remove_stale_temporaries(dir)?;
        // The folder is what it says before anything in it is trusted or rewritten: the
        // checks every engine and the report make (rows past the checkpoint, written before
        // a kill, are allowed: they are dropped below and played again).
        // Settings this walker refuses are never trained on (verify reads them, and does not
        // check what they would imply).
        let mut config = RunConfig::read_valid(dir)?;
        super::super::verify::run_folder(dir, None, super::super::verify::Depth::Files)?;
        if let Some(asked) = algo.filter(|&a| a != config.algo) {
            return Err(TrainError::NotThisAlgo {
                dir: dir.to_path_buf(),
                found: config.algo,
                asked,
            });
        }
        let Some(ckpt) = checkpoint::locate(dir) else {
            // A planned run, or one killed before its first checkpoint: it starts (again)
            // from episode 0 as configured, which gives the same bits as if it never stopped.
            // More episodes than a checkpoint interval and no checkpoint: it was deleted,
            // and starting over would throw the episodes away. With checkpoint_every = 0
            // the only checkpoint is the one written when the run ends or is interrupted,
            // so any episode in metrics.csv means it existed.
            let rows = episodes_written(dir);
            let every = config.checkpoint_every;
            // Exactly `every` rows: killed between that episode's row and its first
            // checkpoint (an evaluation and a large replay buffer lie between), which starts
            // again from episode 0 to the same bits.
            if every > 0 && rows > every {
                return Err(TrainError::Inconsistent {
                    dir: dir.to_path_buf(),
                    what: format!(
                        "metrics.csv holds {rows} episodes but there is no checkpoint (one is written every {every})"
                    ),
                });
            }
            if every == 0 && rows > 0 {
                return Err(TrainError::Inconsistent {
                    dir: dir.to_path_buf(),
                    what: format!(
                        "metrics.csv holds {rows} episodes but there is no checkpoint (with checkpoint_every = 0 one is written only when the run ends or is interrupted: a run killed outright cannot tell a deleted checkpoint from none; --force starts it over)"
                    ),
                });
            }
            if let Some(total) = episodes {
                config.episodes = total;
            }
            let recorded = config.init_from.clone();
            return Trainer::start(
                dir,
                lock,
                config,
                recorded.as_ref().map(Init::Recorded),
                true,
            );
        };
        let state = checkpoint::read_state(&ckpt).map_err(TrainError::Load)?;
        if state.algo != config.algo {
            return Err(TrainError::AlgoMismatch {
                checkpoint: ckpt,
                found: state.algo,
                expected: config.algo,
            });
        }
        if let Some(total) = episodes {
            if total < state.episode {
                return Err(TrainError::FewerEpisodes {
                    dir: dir.to_path_buf(),
                    done: state.episode,
                    asked: total,
                });
            }
            config.episodes = total;
        }
        let (learner, replay) =
            checkpoint::load(&ckpt, &state, &config.agent).map_err(TrainError::Load)?;
        check_counters(dir, &state, &replay)?;
        let state_path = ckpt.join("state.json");
        let restore = |s: &crate::rng::Pcg64State| {
            Pcg64::restore(s).map_err(|source| TrainError::RngState {
                path: state_path.clone(),
                source,
            })
        };
        let mut env = BipedalWalker::new(config.hardcore)?;
        env.set_fresh_world_each_reset(true);
        if state.episode > 0 {
            env.restore_rng_state(&state.rng.env)
                .map_err(|source| TrainError::RngState {
                    path: state_path.clone(),
                    source,
                })?;
        }
        let mut trainer = Trainer {
            exploration_rng: restore(&state.rng.exploration)?,
            replay_rng: restore(&state.rng.replay)?,
            update_rng: restore(&state.rng.update)?,
            batch: Batch::zeros(config.agent.batch_size, OBS_DIM, ACT_DIM),
            episode: state.episode,
            env_steps: state.env_steps,
            returns: state.returns.clone(),
            stopped: state.stopped,
            wall_before: 0.0,
            best_eval_mean: None,
            dir: dir.to_path_buf(),
            env,
            learner,
            replay,
            config,
            _lock: lock,
        };
        (trainer.wall_before, trainer.best_eval_mean) = trainer.truncate_csvs()?;
        // The best actor as the checkpoint knew it (a later one will be found again).
        let kept = ckpt.join(best::BEST_ACTOR_FILE);
        let current = best::path(dir);
        if kept.is_file() {
            let bytes = fs::read(&kept).map_err(io(&kept))?;
            write_atomic(&current, &bytes)?;
        } else if current.exists() {
            fs::remove_file(&current).map_err(io(&current))?;
        }
        trainer.write_config()?;
        // A cached solved test belongs to the actor it tested: gone once training goes on.
        for name in [
            evaluate::SolvedFile::FINAL_FILE,
            evaluate::SolvedFile::BEST_FILE,
        ] {
            let solved = dir.join(name);
            if !trainer.is_complete() && solved.exists() {
                fs::remove_file(&solved).map_err(io(&solved))?;
            }
        }
        Ok(trainer)
    }

    /// Drops CSV rows past the checkpoint; returns the wall seconds the run had used and
    /// the best evaluation mean up to the checkpoint (a best actor kept after it is from
    /// episodes that will be played again, identically, and written again).
    /// metrics.csv must then hold exactly the checkpoint's episodes, with its returns and
    /// env steps: a truncated or edited file is refused before anything is rewritten.
    fn truncate_csvs(&self) -> Result<(f64, Option<f64>), TrainError> {
        let inconsistent = |what: String| TrainError::Inconsistent {
            dir: self.dir.clone(),
            what,
        };
        // The rows up to the checkpoint, as the files hold them. A last line that does not
        // parse is one a kill (or a full disk) left half-written, past the checkpoint, and
        // dropped; so is any row past the checkpoint. One that does not parse before them,
        // of an episode up to the checkpoint's, is refused.
        fn up_to<R: csv::Row>(
            dir: &Path,
            episode: u64,
            number: impl Fn(&R) -> u64,
        ) -> Result<Vec<(R, String)>, TrainError> {
            let lines = match csv::read_lines::<R>(dir) {
                Err(csv::CsvError::Io { source, .. })
                    if source.kind() == std::io::ErrorKind::NotFound =>
                {
                    Vec::new()
                }
                other => other.map_err(|e| TrainError::Inconsistent {
                    dir: dir.to_path_buf(),
                    what: format!("{}: {}", R::FILE, e.what()),
                })?,
            };
            let mut kept = Vec::new();
            let last = lines.len();
            for (k, line) in lines.into_iter().enumerate() {
                match line.row {
                    Ok(row) if number(&row) <= episode => kept.push((row, line.text)),
                    Ok(_) => {}
                    Err(why) => {
                        let before = k + 1 < last
                            && line
                                .text
                                .split(',')
                                .next()
                                .and_then(|f| f.parse::<u64>().ok())
                                .is_some_and(|e| e <= episode);
                        if before {
                            return Err(TrainError::Inconsistent {
                                dir: dir.to_path_buf(),
                                what: format!("{} line {}: {why}", R::FILE, line.number),
                            });
                        }
                    }
                }
            }
            Ok(kept)
        }
        let metrics = up_to::<MetricsRow>(&self.dir, self.episode, |r| r.episode)?;
        for (k, (row, _)) in metrics.iter().enumerate() {
            let rows = k as u64 + 1;
            let want = self.returns.get(row.episode as usize - 1).copied();
            if row.episode != rows || Some(row.ret) != want {
                return Err(inconsistent(format!(
                    "metrics.csv row {rows} (episode {}) does not match the checkpoint's returns",
                    row.episode
                )));
            }
            if row.episode == self.episode && row.env_steps != self.env_steps {
                return Err(inconsistent(format!(
                    "metrics.csv gives episode {} {} env steps, the checkpoint {}",
                    row.episode, row.env_steps, self.env_steps
                )));
            }
        }
        if metrics.len() as u64 != self.episode {
            return Err(inconsistent(format!(
                "metrics.csv has {} episodes up to the checkpoint's, which has {}",
                metrics.len(),
                self.episode
            )));
        }
        let timing = up_to::<TimingRow>(&self.dir, self.episode, |r| r.episode)?;
        let wall = timing.last().map_or(0.0, |(r, _)| r.wall_seconds);
        let evals = up_to::<EvalRow>(&self.dir, self.episode, |r| r.episode)?;
        let mut best_eval_mean = None;
        for (row, _) in &evals {
            if best::improves(best_eval_mean, row.mean) {
                best_eval_mean = Some(row.mean);
            }
        }
        fn keep<R: csv::Row>(dir: &Path, rows: &[(R, String)]) -> Result<(), TrainError> {
            csv::rewrite::<R>(dir, rows.iter().map(|(_, text)| text.as_str()))
                .map_err(io(&csv::path::<R>(dir)))
        }
        keep(&self.dir, &metrics)?;
        keep(&self.dir, &timing)?;
        keep(&self.dir, &evals)?;
        Ok((wall, best_eval_mean))
    }
}

/// The loaded replay buffer holds what the counters say: one transition per env step, up
/// to its capacity. (The counters against each other, and against the configuration, are
/// checked with the rest of the folder by `verify::run_folder` before anything is loaded.)
fn check_counters(dir: &Path, state: &TrainState, replay: &Replay) -> Result<(), TrainError> {
    let capacity = state.replay_capacity as u64;
    let (found, expected) = (replay.len() as u64, state.env_steps.min(capacity));
    if found != expected {
        return Err(TrainError::Inconsistent {
            dir: dir.to_path_buf(),
            what: format!(
                "the checkpoint has {found} stored transitions for {expected} env steps (within the buffer's capacity)"
            ),
        });
    }
    Ok(())
}
