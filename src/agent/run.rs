//! The training loop, as the listings run it: one env step, one stored transition, one
//! update once the buffer holds more than `learning_starts`; per episode a metrics row,
//! periodic deterministic evaluation, checkpoints, and the study's stop rule.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use sha2::{Digest, Sha256};

use super::best::{self, BestEval};
use super::checkpoint::{self, CheckpointError, RngStates, TrainState};
use super::config::{AgentConfig, Algo, ConfigError, InitFrom, RunConfig};
use super::evaluate;
use super::learner::{Learner, Role};
use super::lock::{FolderLock, LockError, LOCK_FILE};
use super::noise::Noise;
use super::replay::{Replay, ReplayError};
use crate::env::constants::{ACT_DIM, OBS_DIM};
use crate::env::{BipedalWalker, EnvError};
use crate::learn::Batch;
use crate::nn::serialize::Loaded;
use crate::policy::Policy;
use crate::rng::{Pcg64, RngStateError};

/// Purposes of the run's generators (`Pcg64::for_purpose(seed, purpose)`).
const NETWORK_STREAM: u64 = 1;
const EXPLORATION_STREAM: u64 = 2;
const REPLAY_STREAM: u64 = 3;
const UPDATE_STREAM: u64 = 4;

pub const METRICS_HEADER: &str =
    "episode,env_steps,return,length,mean_10,mean_100,critic_loss,mean_q,actor_loss";
pub const TIMING_HEADER: &str =
    "episode,wall_seconds,episode_seconds,env_steps_per_s,updates_per_s";
pub const EVAL_HEADER: &str = "episode,env_steps,mean,std,min,max,episodes";

/// Why a run could not start, continue or finish. Messages name the folder or file once
/// and no command-line flag; the CLI adds those.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error("{}: the folder exists and is not empty", .0.display())]
    NotEmpty(PathBuf),
    #[error(transparent)]
    Lock(#[from] LockError),
    #[error("{}: no checkpoint in this folder", .0.display())]
    NoCheckpoint(PathBuf),
    #[error("{}: cannot read the run's configuration", path.display())]
    ReadConfig {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{}: a {found} checkpoint in a {expected} run", checkpoint.display())]
    AlgoMismatch {
        checkpoint: PathBuf,
        found: Algo,
        expected: Algo,
    },
    #[error("{}: this is a {found} run, not {asked}", dir.display())]
    NotThisAlgo {
        dir: PathBuf,
        found: Algo,
        asked: Algo,
    },
    #[error("{}: cannot be a run's folder", path.display())]
    Folder {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("the run in {} already has {done} episodes, more than {asked}", dir.display())]
    FewerEpisodes { dir: PathBuf, done: u64, asked: u64 },
    #[error("{}: {what}; the run's files disagree and cannot be resumed", dir.display())]
    Inconsistent { dir: PathBuf, what: String },
    #[error(transparent)]
    Load(CheckpointError),
    #[error("writing the checkpoint")]
    Save(#[source] CheckpointError),
    #[error("keeping the best evaluation's actor")]
    SaveBest(#[source] crate::nn::serialize::SerializeError),
    #[error(transparent)]
    Replay(#[from] ReplayError),
    #[error("{}: a saved generator state", path.display())]
    RngState {
        path: PathBuf,
        #[source]
        source: RngStateError,
    },
    #[error("{}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error(transparent)]
    Env(#[from] EnvError),
    #[error("cannot start {threads} learner threads")]
    Threads {
        threads: usize,
        #[source]
        source: rayon_core::ThreadPoolBuildError,
    },
}

impl TrainError {
    /// Whether what was given (a configuration, a folder, its files) is the problem, as
    /// opposed to the run failing on its way (a full disk, the physics).
    pub fn is_bad_input(&self) -> bool {
        match self {
            TrainError::Lock(LockError::Io { .. })
            | TrainError::Save(_)
            | TrainError::SaveBest(_)
            | TrainError::Io { .. }
            | TrainError::Threads { .. }
            | TrainError::Env(_) => false,
            TrainError::Config(_)
            | TrainError::NotEmpty(_)
            | TrainError::Lock(LockError::Held { .. })
            | TrainError::NoCheckpoint(_)
            | TrainError::ReadConfig { .. }
            | TrainError::AlgoMismatch { .. }
            | TrainError::NotThisAlgo { .. }
            | TrainError::Folder { .. }
            | TrainError::FewerEpisodes { .. }
            | TrainError::Inconsistent { .. }
            | TrainError::Load(_)
            | TrainError::Replay(_)
            | TrainError::RngState { .. } => true,
        }
    }
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> TrainError + '_ {
    move |source| TrainError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Files a run writes besides its CSVs and config, removed when it starts over.
const RUN_OUTPUTS: [&str; 6] = [
    "checkpoint",
    "checkpoint.tmp",
    "checkpoint.old",
    "solved.json",
    "solved-best.json",
    best::BEST_ACTOR_FILE,
];

/// What one finished episode reports to whoever watches.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EpisodeReport {
    pub episode: u64,
    pub episodes: u64,
    pub env_steps: u64,
    pub ret: f64,
    pub length: u64,
    pub mean_10: f64,
    pub mean_100: f64,
    pub env_steps_per_s: f64,
    pub updates_per_s: f64,
    pub wall_seconds: f64,
    pub eval: Option<evaluate::Summary>,
}

/// How a call to [`Trainer::run`] ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// All requested episodes are done.
    Finished,
    /// The study's stop rule fired.
    Stopped,
    /// Interrupted; the checkpoint after the last whole episode was written.
    Interrupted,
}

pub struct Trainer {
    pub config: RunConfig,
    dir: PathBuf,
    env: BipedalWalker,
    learner: Learner,
    replay: Replay,
    noise: Noise,
    exploration_rng: Pcg64,
    replay_rng: Pcg64,
    update_rng: Pcg64,
    batch: Batch<f32>,
    episode: u64,
    env_steps: u64,
    returns: Vec<f64>,
    stopped: bool,
    wall_before: f64,
    /// The best periodic evaluation's mean so far (its actor is in `best-actor.safetensors`).
    best_eval_mean: Option<f64>,
    /// Held for the trainer's life: one writer per run folder.
    _lock: FolderLock,
}

/// Where a new run's networks come from besides its seed.
enum Init<'a> {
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
    remove_stale_temporaries(dir)?;
    Ok((lock, empty))
}

fn write_csv_headers(dir: &Path) -> Result<(), TrainError> {
    for (name, header) in [
        ("metrics.csv", METRICS_HEADER),
        ("timing.csv", TIMING_HEADER),
        ("eval.csv", EVAL_HEADER),
    ] {
        write_atomic(&dir.join(name), format!("{header}\n").as_bytes())?;
    }
    Ok(())
}

fn mean_last(values: &[f64], n: usize) -> f64 {
    let tail = &values[values.len().saturating_sub(n)..];
    if tail.is_empty() {
        0.0
    } else {
        tail.iter().sum::<f64>() / tail.len() as f64
    }
}

fn fmt_opt(v: Option<f64>) -> String {
    v.map(|v| format!("{v}")).unwrap_or_default()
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
        let (lock, empty) = claim(dir, force)?;
        Trainer::start(dir, lock, config, init_from.map(Init::Source), !empty)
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
        write_atomic(&dir.join("config.toml"), config.to_toml().as_bytes())?;
        write_csv_headers(dir)
    }

    /// The run from episode 0: `dir` is locked, and holds old outputs to clear when
    /// `clear` (a forced start over, or a planned run that never checkpointed).
    fn start(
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
        let mut learner = Learner::new(
            config.algo,
            &config.agent,
            &mut Pcg64::for_purpose(seed, NETWORK_STREAM),
        );
        match init {
            None => {}
            Some(Init::Source(source)) => {
                config.init_from = Some(load_initial_networks(source, config.algo, &mut learner)?);
            }
            Some(Init::Recorded(recorded)) => {
                let source = Path::new(&recorded.checkpoint);
                let found = load_initial_networks(source, config.algo, &mut learner)?;
                if recorded.sha256.is_empty() {
                    // Planned before its source existed: the files are those of now.
                    config.init_from = Some(found);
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
            noise: Noise::new(&config.agent),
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

    fn write_config(&self) -> Result<(), TrainError> {
        write_atomic(
            &self.dir.join("config.toml"),
            self.config.to_toml().as_bytes(),
        )
    }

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
        let lock = FolderLock::acquire(dir)?;
        remove_stale_temporaries(dir)?;
        let config_path = dir.join("config.toml");
        let text = fs::read_to_string(&config_path).map_err(|source| TrainError::ReadConfig {
            path: config_path.clone(),
            source,
        })?;
        let mut config = RunConfig::from_toml(&text, &config_path.display().to_string())?;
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
        check_counters(dir, &state, &config.agent, &replay, &learner)?;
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
        let mut noise = Noise::new(&config.agent);
        noise.state = state.noise_state;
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
            noise,
            config,
            _lock: lock,
        };
        (trainer.wall_before, trainer.best_eval_mean) = trainer.truncate_csvs()?;
        trainer.write_config()?;
        // A cached solved test belongs to the actor it tested: gone once training goes on.
        for name in ["solved.json", "solved-best.json"] {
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
        let mut wall = 0.0;
        let mut best_eval_mean = None;
        let mut kept_files = Vec::new();
        for (name, header) in [
            ("metrics.csv", METRICS_HEADER),
            ("timing.csv", TIMING_HEADER),
            ("eval.csv", EVAL_HEADER),
        ] {
            let p = self.dir.join(name);
            let text = fs::read_to_string(&p).unwrap_or_default();
            let width = header.split(',').count();
            let mut kept = format!("{header}\n");
            let mut rows = 0u64;
            for line in text.lines().skip(1) {
                let fields: Vec<&str> = line.split(',').collect();
                let Some(episode) = fields.first().and_then(|f| f.parse::<u64>().ok()) else {
                    continue;
                };
                if fields.len() != width || episode > self.episode {
                    continue;
                }
                if name == "metrics.csv" {
                    rows += 1;
                    let ret = fields[2].parse::<f64>().ok();
                    let steps = fields[1].parse::<u64>().ok();
                    let want = self.returns.get(episode as usize - 1).copied();
                    if episode != rows || ret.is_none() || ret != want {
                        return Err(inconsistent(format!(
                            "metrics.csv row {rows} (episode {episode}) does not match the checkpoint's returns"
                        )));
                    }
                    if episode == self.episode && steps != Some(self.env_steps) {
                        return Err(inconsistent(format!(
                            "metrics.csv gives episode {episode} {} env steps, the checkpoint {}",
                            fields[1], self.env_steps
                        )));
                    }
                }
                if name == "timing.csv" {
                    wall = fields[1].parse().unwrap_or(wall);
                }
                if name == "eval.csv" {
                    if let Ok(mean) = fields[2].parse::<f64>() {
                        if best::improves(best_eval_mean, mean) {
                            best_eval_mean = Some(mean);
                        }
                    }
                }
                kept.push_str(line);
                kept.push('\n');
            }
            if name == "metrics.csv" && rows != self.episode {
                return Err(inconsistent(format!(
                    "metrics.csv has {rows} episodes up to the checkpoint's, which has {}",
                    self.episode
                )));
            }
            kept_files.push((p, kept));
        }
        for (p, kept) in kept_files {
            write_atomic(&p, kept.as_bytes())?;
        }
        Ok((wall, best_eval_mean))
    }

    /// Splits each update's products over `threads` threads; the run's files come out the
    /// same bits for any count (a resumed run may use another).
    pub fn set_threads(&mut self, threads: usize) -> Result<(), TrainError> {
        self.learner
            .set_threads(threads)
            .map_err(|source| TrainError::Threads { threads, source })
    }

    pub fn episode(&self) -> u64 {
        self.episode
    }

    pub fn stopped(&self) -> bool {
        self.stopped
    }

    /// Whether [`Trainer::run`] has nothing left to do: all episodes done, the stop rule
    /// met, or the env-step bound reached.
    pub fn is_complete(&self) -> bool {
        let bound = self.config.max_env_steps;
        self.episode >= self.config.episodes
            || self.stopped
            || (bound > 0 && self.env_steps >= bound)
    }

    pub fn dir(&self) -> &Path {
        &self.dir
    }

    pub fn agent(&self) -> &AgentConfig {
        &self.config.agent
    }

    fn state(&self) -> TrainState {
        let optimizer_steps = self.learner.optimizer_steps();
        TrainState {
            format: checkpoint::FORMAT,
            algo: self.config.algo,
            episode: self.episode,
            env_steps: self.env_steps,
            updates: self.learner.updates(),
            optimizer_steps,
            returns: self.returns.clone(),
            stopped: self.stopped,
            rng: RngStates {
                env: self
                    .env
                    .rng_state()
                    .unwrap_or_else(|| Pcg64::new(0, 0).save()),
                exploration: self.exploration_rng.save(),
                replay: self.replay_rng.save(),
                update: self.update_rng.save(),
            },
            noise_state: self.noise.state,
            replay_capacity: self.replay.capacity(),
            replay_cursor: self.replay.cursor(),
        }
    }

    pub fn save_checkpoint(&self) -> Result<(), TrainError> {
        checkpoint::save(&self.dir, &self.state(), &self.learner, &self.replay)
            .map_err(TrainError::Save)
    }

    fn append(&self, name: &str, row: &str) -> Result<(), TrainError> {
        let p = self.dir.join(name);
        let mut f = fs::OpenOptions::new()
            .append(true)
            .create(true)
            .open(&p)
            .map_err(io(&p))?;
        f.write_all(row.as_bytes()).map_err(io(&p))?;
        f.write_all(b"\n").map_err(io(&p))
    }

    /// The current actor, deterministic, as a policy.
    pub fn policy(&mut self) -> impl Policy + '_ {
        LearnerPolicy(&mut self.learner)
    }

    /// Runs episodes until the configured total, the stop rule, or `interrupt` (checked
    /// between steps; the episode under way is finished first).
    pub fn run(
        &mut self,
        interrupt: &AtomicBool,
        report: &mut dyn FnMut(&EpisodeReport),
    ) -> Result<Outcome, TrainError> {
        let start = Instant::now();
        let agent = self.config.agent.clone();
        let stop = agent.stop_mean_return > 0.0;
        let bound = self.config.max_env_steps;
        let within_bound = |steps: u64| bound == 0 || steps < bound;
        while self.episode < self.config.episodes && !self.stopped && within_bound(self.env_steps) {
            let episode_start = Instant::now();
            let updates_before = self.learner.updates();
            let seed = (self.episode == 0).then_some(self.config.seed);
            let (mut obs, _) = self.env.reset(seed)?;
            if agent.ou_reset_each_episode {
                self.noise.reset();
            }
            let (mut ret, mut length) = (0.0f64, 0u64);
            let (mut critic_loss, mut mean_q, mut actor_loss) = (0.0f64, 0.0f64, 0.0f64);
            let (mut n_updates, mut n_actor) = (0u64, 0u64);
            loop {
                let deterministic = self.learner.act(&obs);
                let noise = self.noise.sample(&mut self.exploration_rng);
                let mut action = [0.0f64; ACT_DIM];
                for (k, a) in action.iter_mut().enumerate() {
                    *a = deterministic[k] as f64 + noise[k];
                    if agent.clip_actions {
                        *a = a.clamp(-1.0, 1.0);
                    }
                }
                let step = self.env.step(&action)?;
                let stop_bootstrap =
                    step.terminated || (agent.time_limit_is_terminal && step.truncated);
                let stored = action.map(|a| a as f32);
                self.replay
                    .push(&obs, &stored, step.reward as f32, &step.obs, stop_bootstrap);
                if self.replay.len() > agent.learning_starts {
                    self.replay
                        .sample_into(&mut self.batch, &mut self.replay_rng);
                    let stats = self.learner.update(&self.batch, &mut self.update_rng);
                    critic_loss += stats.critic_loss;
                    mean_q += stats.mean_q;
                    n_updates += 1;
                    if let Some(a) = stats.actor_loss {
                        actor_loss += a;
                        n_actor += 1;
                    }
                }
                ret += step.reward;
                length += 1;
                self.env_steps += 1;
                obs = step.obs;
                if step.done() {
                    break;
                }
            }
            self.episode += 1;
            self.returns.push(ret);
            let mean_10 = mean_last(&self.returns, 10);
            let mean_100 = mean_last(&self.returns, 100);
            let per = |sum: f64, n: u64| (n > 0).then(|| sum / n as f64);
            self.append(
                "metrics.csv",
                &format!(
                    "{},{},{},{},{},{},{},{},{}",
                    self.episode,
                    self.env_steps,
                    ret,
                    length,
                    mean_10,
                    mean_100,
                    fmt_opt(per(critic_loss, n_updates)),
                    fmt_opt(per(mean_q, n_updates)),
                    fmt_opt(per(actor_loss, n_actor)),
                ),
            )?;
            let seconds = episode_start.elapsed().as_secs_f64();
            let wall = self.wall_before + start.elapsed().as_secs_f64();
            let updates = self.learner.updates() - updates_before;
            let (steps_per_s, updates_per_s) = (length as f64 / seconds, updates as f64 / seconds);
            self.append(
                "timing.csv",
                &format!(
                    "{},{wall:.3},{seconds:.3},{steps_per_s:.1},{updates_per_s:.1}",
                    self.episode
                ),
            )?;

            let mut eval = None;
            if self.config.eval_every > 0 && self.episode.is_multiple_of(self.config.eval_every) {
                let summary = self.evaluate()?;
                self.append(
                    "eval.csv",
                    &format!(
                        "{},{},{},{},{},{},{}",
                        self.episode,
                        self.env_steps,
                        summary.mean,
                        summary.std,
                        summary.min,
                        summary.max,
                        summary.episodes
                    ),
                )?;
                if best::improves(self.best_eval_mean, summary.mean) {
                    let chosen = BestEval {
                        episode: self.episode,
                        env_steps: self.env_steps,
                        mean: summary.mean,
                        std: summary.std,
                        episodes: summary.episodes,
                    };
                    best::save(&self.dir, &self.learner, &chosen).map_err(TrainError::SaveBest)?;
                    self.best_eval_mean = Some(summary.mean);
                }
                eval = Some(summary);
            }
            if stop && mean_last(&self.returns, agent.stop_window) >= agent.stop_mean_return {
                self.stopped = true;
            }
            let last = self.episode == self.config.episodes
                || self.stopped
                || !within_bound(self.env_steps);
            let interrupted = interrupt.load(Ordering::SeqCst);
            let every = self.config.checkpoint_every;
            if last || interrupted || (every > 0 && self.episode.is_multiple_of(every)) {
                self.save_checkpoint()?;
            }
            report(&EpisodeReport {
                episode: self.episode,
                episodes: self.config.episodes,
                env_steps: self.env_steps,
                ret,
                length,
                mean_10,
                mean_100,
                env_steps_per_s: steps_per_s,
                updates_per_s,
                wall_seconds: wall,
                eval,
            });
            if interrupted && !last {
                return Ok(Outcome::Interrupted);
            }
        }
        Ok(if self.stopped {
            Outcome::Stopped
        } else {
            Outcome::Finished
        })
    }

    /// `eval_episodes` deterministic episodes on the evaluation env (its own seed).
    pub fn evaluate(&mut self) -> Result<evaluate::Summary, TrainError> {
        let (hardcore, seed, episodes) = (
            self.config.hardcore,
            self.config.eval_seed(),
            self.config.eval_episodes,
        );
        let returns = evaluate::returns(
            &mut LearnerPolicy(&mut self.learner),
            hardcore,
            seed,
            episodes,
        )?;
        Ok(evaluate::summarize(&returns))
    }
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
    for role in Role::ALL {
        let path = ckpt.join(role.file_name());
        let bytes = fs::read(&path).map_err(|source| {
            TrainError::Load(CheckpointError::Io {
                path: path.clone(),
                source,
            })
        })?;
        let digest: String = Sha256::digest(&bytes)
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect();
        let file = Loaded::from_bytes(path.display().to_string(), bytes)
            .map_err(|e| TrainError::Load(e.into()))?;
        learner
            .load_network(role, &file)
            .map_err(|e| TrainError::Load(e.into()))?;
        sha256.insert(role.name().to_string(), digest);
    }
    Ok(InitFrom {
        checkpoint: ckpt.display().to_string(),
        sha256,
    })
}

/// Files a killed writer left half-written beside their targets (`files::write_atomic`'s
/// `.NAME.tmp-PID`). Only called with the folder's lock held, so no writer is using them.
fn remove_stale_temporaries(dir: &Path) -> Result<(), TrainError> {
    for entry in fs::read_dir(dir).map_err(io(dir))? {
        let entry = entry.map_err(io(dir))?;
        if crate::files::is_temporary(&entry.file_name().to_string_lossy()) {
            let p = entry.path();
            fs::remove_file(&p).map_err(io(&p))?;
        }
    }
    Ok(())
}

fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), TrainError> {
    crate::files::write_atomic(path, bytes).map_err(io(path))
}

/// The checkpoint's counters against each other and its contents: the episode count and
/// returns, the replay buffer's fill, the updates the loop makes (one per step once the
/// buffer holds more than `learning_starts`) and both optimizers' step counts. A
/// hand-edited state.json fails here.
fn check_counters(
    dir: &Path,
    state: &TrainState,
    agent: &AgentConfig,
    replay: &Replay,
    learner: &Learner,
) -> Result<(), TrainError> {
    let capacity = state.replay_capacity as u64;
    let updates = if capacity > agent.learning_starts as u64 {
        state.env_steps.saturating_sub(agent.learning_starts as u64)
    } else {
        0
    };
    let steps = learner.optimizer_steps();
    let checks = [
        (
            state.returns.len() as u64,
            state.episode,
            "returns recorded",
            "episodes",
        ),
        (
            replay.len() as u64,
            state.env_steps.min(capacity),
            "stored transitions",
            "env steps (within the buffer's capacity)",
        ),
        (
            state.updates,
            updates,
            "updates",
            "updates its env steps imply",
        ),
        (steps[1], state.updates, "critic optimizer steps", "updates"),
        (
            steps[0],
            state.updates / agent.policy_delay,
            "actor optimizer steps",
            "delayed updates",
        ),
        (
            capacity,
            agent.buffer_size as u64,
            "replay capacity",
            "configured buffer_size",
        ),
    ];
    for (found, expected, what, against) in checks {
        if found != expected {
            return Err(TrainError::Inconsistent {
                dir: dir.to_path_buf(),
                what: format!("the checkpoint has {found} {what} for {expected} {against}"),
            });
        }
    }
    Ok(())
}

/// The learner's actor without noise.
struct LearnerPolicy<'a>(&'a mut Learner);

impl Policy for LearnerPolicy<'_> {
    fn act(&mut self, obs: &crate::env::Observation) -> crate::env::Action {
        self.0.act(obs).map(|a| a as f64)
    }
}

#[cfg(test)]
#[path = "run_tests.rs"]
mod tests;
