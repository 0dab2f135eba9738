//! A finished run as the report reads it: its CSV files, config and solved test.

use std::path::{Path, PathBuf};

use std::sync::atomic::AtomicBool;

use super::error::ReportError;
use crate::agent::best::{self, BestEval};
use crate::agent::csv::{self, CsvError, EvalRow, MetricsRow, TimingRow};
use crate::agent::evaluate::{self, SolvedFile, Summary};
use crate::agent::verify::Verified;
use crate::agent::{Algo, RunConfig, TrainedActor};

type Result<T> = std::result::Result<T, ReportError>;

/// Episodes in a rolling-100 window.
pub const FULL_WINDOW: u64 = 100;

#[derive(Debug, Clone)]
pub struct RunData {
    pub dir: PathBuf,
    pub algo: Algo,
    /// Its group in the report: `TD3`, or `TD3 tau=0.01` for a grid point.
    pub group: String,
    pub seed: u64,
    pub hardcore: bool,
    pub config: RunConfig,
    /// Its settings as its config.toml records them (`RunConfig::recorded`).
    pub recorded_config: String,
    /// metrics.csv's rows.
    pub episodes: Vec<MetricsRow>,
    /// eval.csv's rows (none without the file: a run that never evaluated).
    pub evals: Vec<EvalRow>,
    pub wall_seconds: f64,
    pub updates: u64,
    /// The solved test of the final actor.
    pub solved: Option<Summary>,
    /// The best periodic evaluation, when the run kept its actor (`--eval-every`).
    pub best: Option<BestEval>,
    /// The solved test of that actor.
    pub solved_best: Option<Summary>,
}

/// Which of a run's actors a solved test plays.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Tested {
    /// The actor at the end of training (the checkpoint's).
    Final,
    /// The actor of the best periodic evaluation (`best-actor.safetensors`).
    Best,
}

impl Tested {
    /// Where its solved test is cached.
    fn cache(self) -> &'static str {
        match self {
            Tested::Final => SolvedFile::FINAL_FILE,
            Tested::Best => SolvedFile::BEST_FILE,
        }
    }

    pub fn label(self) -> &'static str {
        match self {
            Tested::Final => "final actor",
            Tested::Best => "best-evaluation actor",
        }
    }
}

impl RunData {
    /// The finished run in `dir`, from what verifying it read (its config and CSV rows)
    /// and the files verification does not hold (the wall clock, the solved tests).
    pub fn load(dir: &Path, algo: Algo, seed: u64, verified: &Verified) -> Result<RunData> {
        let config = verified.config.clone();
        let unreadable = |e: CsvError| ReportError::Unreadable {
            path: e.path().to_path_buf(),
            what: e.what(),
        };
        let episodes = verified.metrics.clone();
        let evals = verified.evals.clone();
        let wall_seconds = csv::read::<TimingRow>(dir)
            .map_err(unreadable)?
            .last()
            .map_or(0.0, |t| t.wall_seconds);
        let state = crate::agent::checkpoint::locate(dir)
            .map(|c| crate::agent::checkpoint::read_state(&c))
            .transpose()?;
        let cached = |tested: Tested| -> Result<Option<Summary>> {
            let path = dir.join(tested.cache());
            if !path.is_file() {
                return Ok(None);
            }
            let file = SolvedFile::read(&path).map_err(|e| match e {
                evaluate::SolvedFileError::Io { path, source } => ReportError::Io {
                    doing: "reading",
                    path,
                    source,
                },
                evaluate::SolvedFileError::Invalid { path, what } => {
                    ReportError::Unreadable { path, what }
                }
            })?;
            // A test of another actor than the run's (its file swapped since) is no test
            // of this one: played again. A copy published without the actor keeps its test.
            if let Some(actor) = actor_path(dir, tested).filter(|a| a.is_file()) {
                if file
                    .names_another_actor(&actor)
                    .map_err(ReportError::io("reading", &actor))?
                {
                    return Ok(None);
                }
            }
            Ok(Some(file.summary))
        };
        let best = best::of_run(dir)?;
        // A published run keeps no checkpoint; its updates follow from its env steps (the
        // rule a checkpoint is verified against).
        let updates = match state {
            Some(s) => s.updates,
            None => config
                .agent
                .updates_after(episodes.last().map_or(0, |e| e.env_steps)),
        };
        Ok(RunData {
            dir: dir.to_path_buf(),
            algo,
            group: algo.name().to_uppercase(),
            seed,
            hardcore: config.hardcore,
            config,
            recorded_config: RunConfig::recorded(&verified.config_text).to_string(),
            episodes,
            evals,
            wall_seconds,
            updates,
            solved: cached(Tested::Final)?,
            solved_best: if best.is_some() {
                cached(Tested::Best)?
            } else {
                None
            },
            best,
        })
    }

    /// The solved test of `tested`, when it has been run.
    pub fn test(&self, tested: Tested) -> Option<Summary> {
        match tested {
            Tested::Final => self.solved,
            Tested::Best => self.solved_best,
        }
    }

    /// The solved tests still to run: the final actor's, and the best one's where kept.
    pub fn missing_tests(&self) -> Vec<Tested> {
        let mut missing = Vec::new();
        if self.solved.is_none() {
            missing.push(Tested::Final);
        }
        if self.best.is_some() && self.solved_best.is_none() {
            missing.push(Tested::Best);
        }
        missing
    }

    pub fn set_test(&mut self, tested: Tested, summary: Summary) {
        match tested {
            Tested::Final => self.solved = Some(summary),
            Tested::Best => self.solved_best = Some(summary),
        }
    }

    pub fn solved_mean(&self) -> f64 {
        self.solved.map_or(f64::NEG_INFINITY, |s| s.mean)
    }

    pub fn env_steps(&self) -> u64 {
        self.episodes.last().map_or(0, |e| e.env_steps)
    }

    /// The first episode (and env steps) at which the rolling-100 mean reached `threshold`;
    /// a mean counts once 100 episodes exist (earlier ones average fewer).
    pub fn first_reaching(&self, threshold: f64) -> Option<(u64, u64)> {
        self.full_windows()
            .find(|e| e.mean_100 >= threshold)
            .map(|e| (e.episode, e.env_steps))
    }

    /// The best rolling-100 mean over full windows (the best partial one before episode 100).
    pub fn best_mean_100(&self) -> f64 {
        let best = self
            .full_windows()
            .map(|e| e.mean_100)
            .fold(f64::NEG_INFINITY, f64::max);
        if best.is_finite() {
            best
        } else {
            self.episodes
                .iter()
                .map(|e| e.mean_100)
                .fold(f64::NEG_INFINITY, f64::max)
        }
    }

    /// Rows whose rolling-100 mean covers a full window of 100 episodes.
    fn full_windows(&self) -> impl Iterator<Item = &MetricsRow> {
        self.episodes.iter().filter(|e| e.episode >= FULL_WINDOW)
    }
}

/// The actor file a solved test of `tested` plays.
fn actor_file(dir: &Path, tested: Tested) -> Result<PathBuf> {
    actor_path(dir, tested).ok_or_else(|| ReportError::NoActor(dir.to_path_buf()))
}

/// Where the actor of `tested` is kept, when the run keeps one there (the best actor's
/// file need not exist).
fn actor_path(dir: &Path, tested: Tested) -> Option<PathBuf> {
    match tested {
        Tested::Final => TrainedActor::final_path(dir),
        Tested::Best => Some(best::path(dir)),
    }
}

/// The solved test of one of a run's actors, cached in `DIR/solved.json` (the final actor)
/// or `DIR/solved-best.json` (the best evaluation's), written whole or not at all; None when
/// `stop` was set before it finished.
pub fn solved_test(
    run: &RunData,
    tested: Tested,
    seed: u64,
    episodes: u64,
    stop: &AtomicBool,
) -> Result<Option<Summary>> {
    let dir = run.dir.as_path();
    let hardcore = run.hardcore;
    let path = actor_file(dir, tested)?;
    let mut actor = TrainedActor::from_file(run.algo, &path)?;
    let actor_sha256 = crate::files::sha256_of(&path).map_err(ReportError::io("reading", &path))?;
    let Some(returns) = evaluate::returns_until(&mut actor, hardcore, seed, episodes, stop)? else {
        return Ok(None);
    };
    let summary = evaluate::summarize(&returns);
    let file = SolvedFile {
        summary,
        seed,
        returns,
        actor_sha256: Some(actor_sha256),
    };
    let path = dir.join(tested.cache());
    file.write(&path)
        .map_err(ReportError::io("writing", &path))?;
    Ok(Some(summary))
}
