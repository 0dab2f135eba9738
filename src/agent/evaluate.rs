//! Deterministic evaluation: the policy without noise on its own, separately seeded env.

use std::sync::atomic::{AtomicBool, Ordering};

use serde::Serialize;

use crate::env::{BipedalWalker, EnvError};
use crate::policy::Policy;
use crate::stats::{mean_std, population_std};

/// Returns of `episodes` episodes in one env seeded once with `seed` (then `reset()`).
pub fn returns(
    policy: &mut dyn Policy,
    hardcore: bool,
    seed: u64,
    episodes: u64,
) -> Result<Vec<f64>, EnvError> {
    let never = AtomicBool::new(false);
    Ok(returns_until(policy, hardcore, seed, episodes, &never)?.expect("never interrupted"))
}

/// [`returns`], or None as soon as `stop` is set (checked between episodes).
pub fn returns_until(
    policy: &mut dyn Policy,
    hardcore: bool,
    seed: u64,
    episodes: u64,
    stop: &AtomicBool,
) -> Result<Option<Vec<f64>>, EnvError> {
    let mut env = BipedalWalker::new(hardcore)?;
    env.set_fresh_world_each_reset(true);
    let mut out = Vec::with_capacity(episodes as usize);
    for k in 0..episodes {
        if stop.load(Ordering::SeqCst) {
            return Ok(None);
        }
        let (mut obs, _) = env.reset(if k == 0 { Some(seed) } else { None })?;
        policy.reset();
        let mut total = 0.0;
        loop {
            let step = env.step(&policy.act(&obs))?;
            total += step.reward;
            obs = step.obs;
            if step.done() {
                break;
            }
        }
        out.push(total);
    }
    Ok(Some(out))
}

/// The solved test's summary: solved when the mean over the episodes reaches 300.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
pub struct Summary {
    pub mean: f64,
    pub std: f64,
    pub min: f64,
    pub max: f64,
    pub episodes: u64,
    pub solved: bool,
}

/// `solved.json` (and `solved-best.json`): a solved test's summary, its seed and every
/// episode's return, so that the summary can be recomputed and the test told apart, and the
/// SHA-256 of the actor file that played it, so that it cannot be passed off as another
/// actor's (absent in files written before it was recorded).
#[derive(Debug, Clone, Serialize, serde::Deserialize)]
pub struct SolvedFile {
    #[serde(flatten)]
    pub summary: Summary,
    pub seed: u64,
    pub returns: Vec<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub actor_sha256: Option<String>,
}

/// Why a solved test's file could not be read.
#[derive(Debug, thiserror::Error)]
pub enum SolvedFileError {
    #[error("{}: cannot read it: {source}", path.display())]
    Io {
        path: std::path::PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{}: {what}", path.display())]
    Invalid {
        path: std::path::PathBuf,
        what: String,
    },
}

pub const SOLVED_MEAN: f64 = 300.0;

/// The solved test's courses and length unless a comparison says otherwise: `walker eval`'s
/// and `walker compare`'s defaults, and the test a run's `stop_test_mean` plays.
pub const TEST_SEED: u64 = 1000;
pub const TEST_EPISODES: u64 = 100;

impl SolvedFile {
    /// Whether it names an actor other than the file `actor` (one it does not name at all
    /// passes: an older file).
    pub fn names_another_actor(&self, actor: &std::path::Path) -> std::io::Result<bool> {
        match &self.actor_sha256 {
            Some(recorded) => Ok(*recorded != crate::files::sha256_of(actor)?),
            None => Ok(false),
        }
    }

    /// The final actor's solved test in a run folder, and the kept actor's.
    pub const FINAL_FILE: &'static str = "solved.json";
    pub const BEST_FILE: &'static str = "solved-best.json";

    /// The solved test in `path`, as written (what it claims is for its readers to check).
    pub fn read(path: &std::path::Path) -> Result<SolvedFile, SolvedFileError> {
        let bytes = std::fs::read(path).map_err(|source| SolvedFileError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        serde_json::from_slice(&bytes).map_err(|e| SolvedFileError::Invalid {
            path: path.to_path_buf(),
            what: e.to_string(),
        })
    }

    /// Writes it aside and renames it into `path`.
    pub fn write(&self, path: &std::path::Path) -> std::io::Result<()> {
        let text = serde_json::to_string_pretty(self).expect("a solved test serialises") + "\n";
        crate::files::write_atomic(path, text.as_bytes())
    }
}

pub fn summarize(returns: &[f64]) -> Summary {
    let (mean, _) = mean_std(returns);
    Summary {
        mean,
        std: population_std(returns),
        min: returns.iter().copied().fold(f64::INFINITY, f64::min),
        max: returns.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        episodes: returns.len() as u64,
        solved: !returns.is_empty() && mean >= SOLVED_MEAN,
    }
}
