//! Final against best: a run evaluated every K episodes keeps the actor of its best
//! evaluation (`best-actor.safetensors`), and the report puts that actor's solved test beside
//! the final actor's, each labelled. The evaluations play their own courses, so the solved
//! test that judges the best actor did not choose it.

use serde::{Deserialize, Serialize};

use super::data::RunData;
use super::statistics::{self, Estimate};
use super::summary::{AlgoSummary, SeedResult};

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

pub fn over_seeds(seeds: &[SeedResult], stream: u64) -> Option<BestOverSeeds> {
    let best: Vec<BestResult> = seeds.iter().map(|s| s.best).collect::<Option<_>>()?;
    let tests: Vec<f64> = best.iter().map(|b| b.test_mean).collect();
    Some(BestOverSeeds {
        // A stream apart from the final actors' intervals.
        test_iqm: statistics::iqm_estimate(&tests, stream ^ 0xBE57),
        solved_seeds: best.iter().filter(|b| b.solved).count(),
    })
}

/// The report's section, empty when no run kept a best actor.
pub fn markdown(algos: &[AlgoSummary], test_episodes: u64) -> String {
    if !algos
        .iter()
        .any(|a| a.seeds.iter().any(|s| s.best.is_some()))
    {
        return String::new();
    }
    let mut md = format!(
        "\n## Final and best actors\n\nEach run evaluated its actor at regular intervals on courses of \
         its own seed and kept the actor of its best evaluation (as RL Baselines3 Zoo's \
         EvalCallback keeps best_model). Both actors then played the same solved test \
         ({test_episodes} deterministic episodes, courses apart from the evaluations').\n\n\
         | run | final actor: solved test | best-evaluation actor: episode (eval mean) | best-evaluation actor: solved test | solved within |\n\
         |---|---|---|---|---|\n"
    );
    let solved = |yes: bool| if yes { " (solved)" } else { "" };
    for a in algos {
        for s in &a.seeds {
            let final_test = format!(
                "{:.1} +- {:.1}{}",
                s.test_mean,
                s.test_std,
                solved(s.solved)
            );
            let (chosen, best_test) = match &s.best {
                Some(b) => (
                    format!(
                        "{} ({:.1} +- {:.1} over {})",
                        b.episode, b.eval_mean, b.eval_std, b.eval_episodes
                    ),
                    format!(
                        "{:.1} +- {:.1}{}",
                        b.test_mean,
                        b.test_std,
                        solved(b.solved)
                    ),
                ),
                None => ("no evaluation kept".into(), "-".into()),
            };
            let within = s
                .solved_within
                .map_or("-".into(), |n| format!("{n} env steps"));
            md.push_str(&format!(
                "| {} | {final_test} | {chosen} | {best_test} | {within} |\n",
                a.run_label(s.seed)
            ));
        }
    }
    let over: Vec<String> = algos
        .iter()
        .filter_map(|a| {
            let best = a.best.as_ref()?;
            let iqm = |e: Option<Estimate>| e.map_or("-".into(), |e| e.text(1));
            let mut within: Vec<u64> = a.seeds.iter().filter_map(|s| s.solved_within).collect();
            within.sort_unstable();
            let by_either = match within.as_slice() {
                [] => String::new(),
                [one] => format!(", 1 / {} solved by either actor, within {one} env steps", a.seeds.len()),
                w => format!(
                    ", {} / {} solved by either actor, within {}-{} env steps",
                    w.len(),
                    a.seeds.len(),
                    w[0],
                    w[w.len() - 1]
                ),
            };
            Some(format!(
                "{}: final actor IQM {} ({} / {} solved), best-evaluation actor IQM {} ({} / {} solved){by_either}",
                a.group,
                iqm(a.test_iqm),
                a.solved_seeds,
                a.seeds.len(),
                iqm(best.test_iqm),
                best.solved_seeds,
                a.seeds.len()
            ))
        })
        .collect();
    if !over.is_empty() {
        md.push_str(&format!("\nOver seeds: {}.\n", over.join("; ")));
    }
    md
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
