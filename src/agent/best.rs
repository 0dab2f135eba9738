//! Model selection: the actor of a run's best periodic evaluation (`--eval-every K`), kept
//! beside the run as RL Baselines3 Zoo's `EvalCallback` keeps `best_model`. The periodic
//! evaluations play courses of their own seed (`RunConfig::eval_seed`), apart from the
//! solved test's, so the test that judges the kept actor is not the one that chose it.
//!
//! One file, `best-actor.safetensors`: the actor's state dict (the study's module names, as
//! the checkpoint's `actor.safetensors`) with the evaluation that chose it in the
//! safetensors metadata (`walker_best_eval`, JSON), written aside and renamed, so that actor and numbers never part.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use super::learner::{Learner, ACTOR};
use crate::nn::serialize::{self, Loaded, SerializeError};

pub const BEST_ACTOR_FILE: &str = "best-actor.safetensors";

/// The periodic evaluation that chose the kept actor.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BestEval {
    /// Training episodes done when it was evaluated.
    pub episode: u64,
    pub env_steps: u64,
    /// Mean and population std of its evaluation returns.
    pub mean: f64,
    pub std: f64,
    pub episodes: u64,
}

pub fn path(run: &Path) -> PathBuf {
    run.join(BEST_ACTOR_FILE)
}

/// Whether an evaluation of mean `mean` replaces the best so far: strictly better (a tie
/// keeps the earlier actor, as `EvalCallback` does); a NaN never does.
pub fn improves(best_so_far: Option<f64>, mean: f64) -> bool {
    !mean.is_nan() && best_so_far.is_none_or(|best| mean > best)
}

/// The metadata key holding the evaluation, as JSON. One key only: safetensors writes its
/// metadata map in hash order, and the file must be the same bytes on every run.
const METADATA_KEY: &str = "walker_best_eval";

/// Writes the learner's actor with `eval` as the run's best.
pub fn save(run: &Path, learner: &Learner, eval: &BestEval) -> Result<(), SerializeError> {
    // serde_json writes an f64 as the shortest text that reads back to the same bits.
    let json = serde_json::to_string(eval).expect("an evaluation serialises");
    let meta = HashMap::from([(METADATA_KEY.to_string(), json)]);
    serialize::save(&path(run), &learner.state_dict(ACTOR), &meta)
}

/// The evaluation recorded in a best-actor file.
pub fn read_eval(file: &Path) -> Result<BestEval, SerializeError> {
    let loaded = Loaded::read(file)?;
    let meta = loaded.metadata();
    let json = meta.get(METADATA_KEY).ok_or_else(|| {
        loaded.invalid(format!(
            "no '{METADATA_KEY}' in its metadata (not a best-evaluation actor?)"
        ))
    })?;
    serde_json::from_str(json)
        .map_err(|e| loaded.invalid(format!("metadata '{METADATA_KEY}': {e}")))
}

/// The run's best evaluation, when it kept one.
pub fn of_run(run: &Path) -> Result<Option<BestEval>, SerializeError> {
    let file = path(run);
    if file.is_file() {
        read_eval(&file).map(Some)
    } else {
        Ok(None)
    }
}

#[cfg(test)]
mod tests {
    use super::improves;

    #[test]
    fn only_a_strictly_better_number_replaces_the_best() {
        assert!(improves(None, -120.0));
        assert!(improves(Some(10.0), 10.5));
        assert!(!improves(Some(10.0), 10.0), "a tie keeps the earlier actor");
        assert!(!improves(Some(10.0), 9.0));
        assert!(!improves(None, f64::NAN) && !improves(Some(1.0), f64::NAN));
    }
}
