//! The training loop, as the listings run it: one env step, one stored transition, one
//! update once the buffer holds more than `learning_starts`; per episode a metrics row,
//! periodic deterministic evaluation, checkpoints, and the study's stop rule.

use std::fs;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use super::best::{self, BestEval};
use super::checkpoint::{self, CheckpointError, RngStates, TrainState};
use super::config::{AgentConfig, Algo, ConfigError, InitFrom, ReadError, RunConfig};
use super::csv::{self, mean_last, EvalRow, MetricsRow, TimingRow};
use super::evaluate;
use super::learner::Learner;
use super::lock::{FolderLock, LockError, LOCK_FILE};
use super::replay::{Replay, ReplayError};
use crate::env::constants::{ACT_DIM, OBS_DIM};
use crate::env::{Action, BipedalWalker, EnvError, Observation, Step};
use crate::learn::Batch;
use crate::nn::serialize::Loaded;
use crate::policy::Policy;
use crate::rng::{Pcg64, RngStateError};

/// Purposes of the run's generators (`Pcg64::for_purpose(seed, purpose)`).
const NETWORK_STREAM: u64 = 1;
const EXPLORATION_STREAM: u64 = 2;
const REPLAY_STREAM: u64 = 3;
const UPDATE_STREAM: u64 = 4;

/// Why a run could not start, continue or finish. Messages name the folder or file once
/// and no command-line flag; the CLI adds those.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error("{}: the folder exists and is not empty", .0.display())]
    NotEmpty(PathBuf),
    #[error("{}: not a run's folder (no config.toml of a run); nothing in it was removed", .0.display())]
    NotARun(PathBuf),
    #[error("{}: a published copy of a run (no checkpoint), which is never written over", .0.display())]
    Published(PathBuf),
    /// A published copy asked to train on: it keeps no checkpoint to go on from.
    #[error("{}: a published copy of a run (no checkpoint), which is never written over: it cannot train further", .0.display())]
    PublishedResume(PathBuf),
    #[error(transparent)]
    Lock(#[from] LockError),
    #[error("{}: no checkpoint in this folder", .0.display())]
    NoCheckpoint(PathBuf),
    #[error(transparent)]
    ReadConfig(#[from] ReadError),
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
    Invalid(#[from] super::verify::VerifyError),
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
            TrainError::Lock(e) => e.is_bad_input(),
            TrainError::Save(_)
            | TrainError::SaveBest(_)
            | TrainError::Io { .. }
            | TrainError::Threads { .. }
            | TrainError::Env(_) => false,
            TrainError::Config(_)
            | TrainError::NotEmpty(_)
            | TrainError::NotARun(_)
            | TrainError::Published(_)
            | TrainError::PublishedResume(_)
            | TrainError::NoCheckpoint(_)
            | TrainError::ReadConfig(_)
            | TrainError::AlgoMismatch { .. }
            | TrainError::NotThisAlgo { .. }
            | TrainError::Folder { .. }
            | TrainError::FewerEpisodes { .. }
            | TrainError::Inconsistent { .. }
            | TrainError::Invalid(_)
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
    evaluate::SolvedFile::FINAL_FILE,
    evaluate::SolvedFile::BEST_FILE,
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

/// One env step's transition into the replay buffer as `agent` stores it: the reward that
/// learning sees (`stored_reward`), and bootstrapping stopped at a termination, and at a
/// time limit where the preset calls it terminal (the thesis's old Gym API). The trainer's
/// and the step benchmark's one way of storing.
pub(crate) fn store(
    agent: &AgentConfig,
    replay: &mut Replay,
    obs: &Observation,
    action: &Action,
    step: &Step,
) {
    let stop_bootstrap = step.terminated || (agent.time_limit_is_terminal && step.truncated);
    let reward = agent.stored_reward(step.reward, step.terminated);
    replay.push(
        obs,
        &action.map(|a| a as f32),
        reward as f32,
        &step.obs,
        stop_bootstrap,
    );
}

/// Episodes a run's metrics.csv holds (0 without one): rows past the checkpoint included.
pub fn episodes_written(dir: &Path) -> u64 {
    csv::lines_written::<MetricsRow>(dir)
}

impl Trainer {
    fn write_config(&self) -> Result<(), TrainError> {
        write_atomic(
            &RunConfig::path(&self.dir),
            self.config.to_toml().as_bytes(),
        )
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
        let c = &self.config;
        c.finished(c.episodes, self.episode, self.env_steps, self.stopped)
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
            noise_state: self.learner.exploration_state(),
            replay_capacity: self.replay.capacity(),
            replay_cursor: self.replay.cursor(),
            // Filled in as the checkpoint writes the networks.
            networks_sha256: Default::default(),
        }
    }

    pub fn save_checkpoint(&self) -> Result<(), TrainError> {
        checkpoint::save(&self.dir, &self.state(), &self.learner, &self.replay)
            .map_err(TrainError::Save)
    }

    fn append<R: csv::Row>(&self, row: &R) -> Result<(), TrainError> {
        csv::append(&self.dir, row).map_err(io(&csv::path::<R>(&self.dir)))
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
        while !self.is_complete() {
            let episode_start = Instant::now();
            let updates_before = self.learner.updates();
            let seed = (self.episode == 0).then_some(self.config.seed);
            let (mut obs, _) = self.env.reset(seed)?;
            self.learner.on_episode_start();
            let (mut ret, mut length) = (0.0f64, 0u64);
            let (mut critic_loss, mut mean_q, mut actor_loss) = (0.0f64, 0.0f64, 0.0f64);
            let (mut n_updates, mut n_actor) = (0u64, 0u64);
            loop {
                let action = if self.env_steps < agent.random_steps {
                    // Uniform on the action box; nothing drawn for exploration, the policy
                    // not asked.
                    let mut action = [0.0f64; ACT_DIM];
                    for a in action.iter_mut() {
                        *a = self.exploration_rng.uniform(-1.0, 1.0);
                    }
                    action
                } else {
                    self.learner.explore(&obs, &mut self.exploration_rng)
                };
                let step = self.env.step(&action)?;
                store(&agent, &mut self.replay, &obs, &action, &step);
                if agent.updates_at(self.env_steps, self.replay.len()) {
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
            self.append(&MetricsRow {
                episode: self.episode,
                env_steps: self.env_steps,
                ret,
                length,
                mean_10,
                mean_100,
                critic_loss: per(critic_loss, n_updates),
                mean_q: per(mean_q, n_updates),
                actor_loss: per(actor_loss, n_actor),
            })?;
            let seconds = episode_start.elapsed().as_secs_f64();
            let wall = self.wall_before + start.elapsed().as_secs_f64();
            let updates = self.learner.updates() - updates_before;
            let (steps_per_s, updates_per_s) = (length as f64 / seconds, updates as f64 / seconds);
            self.append(&TimingRow {
                episode: self.episode,
                wall_seconds: wall,
                episode_seconds: seconds,
                env_steps_per_s: steps_per_s,
                updates_per_s,
            })?;

            let mut eval = None;
            if self
                .config
                .evaluates_after(self.episode, self.env_steps - length, self.env_steps)
            {
                let summary = self.evaluate()?;
                self.append(&EvalRow {
                    episode: self.episode,
                    env_steps: self.env_steps,
                    mean: summary.mean,
                    std: summary.std,
                    min: summary.min,
                    max: summary.max,
                    episodes: summary.episodes,
                })?;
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
                    if self.test_kept_actor(summary.mean)? {
                        self.stopped = true;
                    }
                }
                eval = Some(summary);
            }
            if stop && mean_last(&self.returns, agent.stop_window) >= agent.stop_mean_return {
                self.stopped = true;
            }
            let last = self.is_complete();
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

    /// After a new best evaluation of mean `eval_mean`: the solved test of the kept actor
    /// when the evaluation reached `stop_test_mean`, written as the run's solved-best.json
    /// (any earlier one was another actor's and is removed). Whether the test reached it too,
    /// which ends the run.
    fn test_kept_actor(&mut self, eval_mean: f64) -> Result<bool, TrainError> {
        let path = self.dir.join(evaluate::SolvedFile::BEST_FILE);
        if path.exists() {
            fs::remove_file(&path).map_err(io(&path))?;
        }
        let threshold = self.config.agent.stop_test_mean;
        if eval_mean < threshold {
            return Ok(false);
        }
        let returns = evaluate::returns(
            &mut LearnerPolicy(&mut self.learner),
            self.config.hardcore,
            evaluate::TEST_SEED,
            evaluate::TEST_EPISODES,
        )?;
        let kept = best::path(&self.dir);
        let test = evaluate::SolvedFile {
            summary: evaluate::summarize(&returns),
            seed: evaluate::TEST_SEED,
            returns,
            actor_sha256: Some(crate::files::sha256_of(&kept).map_err(io(&kept))?),
        };
        test.write(&path).map_err(io(&path))?;
        Ok(test.summary.mean >= threshold)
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

/// The learner's actor without noise.
struct LearnerPolicy<'a>(&'a mut Learner);

impl Policy for LearnerPolicy<'_> {
    fn act(&mut self, obs: &crate::env::Observation) -> crate::env::Action {
        self.0.act(obs).map(|a| a as f64)
    }
}

mod resume;
mod start;

#[cfg(test)]
#[path = "run_tests.rs"]
mod tests;
