//! Final against best: a run evaluated every K episodes keeps the actor of its best
//! evaluation (`best-actor.safetensors`), and the report puts that actor's solved test beside
//! the final actor's, each labelled. The evaluations play their own courses, so the solved
//! test that judges the best actor did not choose it. Here the numbers; report.md's section
//! is written with the rest of it (`summary/markdown.rs`).

use serde::{Deserialize, Serialize};

use super::data::RunData;
use super::statistics::{self, Estimate};

/// A run's best-evaluation actor and its solved test.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct BestResult {
    /// Training episodes and env steps done when it was evaluated.
    pub episode: u64,
    pub env_steps: u64,
    /// Its periodic evaluation (mean and std over `eval_episodes`).
    pub eval_mean: f64,
    pub eval_std: f64,
    pub eval_episodes: u64,
    /// Its solved test, on the same courses as the final actor's.
    pub test_mean: f64,
    pub test_std: f64,
    pub solved: bool,
}

/// The best actor of `run`, when it kept one and its solved test ran.
pub fn best_result(run: &RunData) -> Option<BestResult> {
    let (best, test) = (run.best?, run.solved_best?);
    Some(BestResult {
        episode: best.episode,
        env_steps: best.env_steps,
        eval_mean: best.mean,
        eval_std: best.std,
        eval_episodes: best.episodes,
        test_mean: test.mean,
        test_std: test.std,
        solved: test.solved,
    })
}

/// The env steps at which the first actor of a run that passed the solved test was saved:
/// the best-evaluation actor's when it passed, else the final actor's (the run's end).
pub fn solved_within(final_solved: bool, env_steps: u64, best: Option<BestResult>) -> Option<u64> {
    let best = best.filter(|b| b.solved).map(|b| b.env_steps);
    let last = final_solved.then_some(env_steps);
    best.into_iter().chain(last).min()
}

/// Over an algorithm's seeds: the best actors' solved tests, when every seed kept one.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BestOverSeeds {
    pub test_iqm: Option<Estimate>,
    pub solved_seeds: usize,
}

/// `best` holds each seed's best actor, `None` for a seed that kept none.
pub fn over_seeds(
    best: impl IntoIterator<Item = Option<BestResult>>,
    stream: u64,
) -> Option<BestOverSeeds> {
    let best: Vec<BestResult> = best.into_iter().collect::<Option<_>>()?;
    let tests: Vec<f64> = best.iter().map(|b| b.test_mean).collect();
    Some(BestOverSeeds {
        // A stream apart from the final actors' intervals.
        test_iqm: statistics::iqm_estimate(&tests, stream ^ 0xBE57),
        solved_seeds: best.iter().filter(|b| b.solved).count(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn best(env_steps: u64, solved: bool) -> BestResult {
        BestResult {
            episode: 1,
            env_steps,
            eval_mean: 300.0,
            eval_std: 0.0,
            eval_episodes: 20,
            test_mean: 300.0,
            test_std: 0.0,
            solved,
        }
    }

    #[test]
    fn solved_within_is_where_the_first_passing_actor_was_saved() {
        assert_eq!(solved_within(false, 150_000, None), None);
        assert_eq!(solved_within(true, 150_000, None), Some(150_000));
        assert_eq!(
            solved_within(true, 150_000, Some(best(80_000, true))),
            Some(80_000)
        );
        assert_eq!(
            solved_within(true, 150_000, Some(best(80_000, false))),
            Some(150_000)
        );
        assert_eq!(
            solved_within(false, 150_000, Some(best(80_000, true))),
            Some(80_000)
        );
        assert_eq!(
            solved_within(false, 150_000, Some(best(80_000, false))),
            None
        );
    }
}
