//! The verdict: a short paragraph read off the numbers, for report.md and summary.json.

use super::{AlgoSummary, Summary, THRESHOLDS};

impl Summary {
    /// A short paragraph from the numbers: who got there first, who got further, who passed.
    pub(super) fn verdict_text(&self) -> String {
        if self.algos.len() < 2 {
            return String::from("Only one algorithm was run; nothing to compare.");
        }
        let name = |a: &AlgoSummary| a.group.clone();
        let mut parts = Vec::new();
        let by_best = {
            let mut v: Vec<&AlgoSummary> = self.algos.iter().collect();
            v.sort_by(|a, b| b.best_mean_100.0.total_cmp(&a.best_mean_100.0));
            v
        };
        parts.push(format!(
            "{} reached the higher rolling-100 mean ({:.1} against {:.1} for {}).",
            name(by_best[0]),
            by_best[0].best_mean_100.0,
            by_best[1].best_mean_100.0,
            name(by_best[1])
        ));
        // Speed: the highest threshold both crossed in every seed, compared in env steps.
        let seeds = self.seeds.len();
        let common = (0..THRESHOLDS.len()).rev().find(|&k| {
            self.algos
                .iter()
                .all(|a| a.crossings[k].seeds_reached == seeds)
        });
        match common {
            Some(k) => {
                let mut v: Vec<&AlgoSummary> = self.algos.iter().collect();
                v.sort_by(|a, b| {
                    a.crossings[k]
                        .env_steps_mean
                        .unwrap_or(f64::MAX)
                        .total_cmp(&b.crossings[k].env_steps_mean.unwrap_or(f64::MAX))
                });
                parts.push(format!(
                    "Both reached a rolling-100 mean of {:.0} in every seed; {} got there first ({:.0} env steps, episode {:.0}, against {:.0} steps, episode {:.0}).",
                    THRESHOLDS[k],
                    name(v[0]),
                    v[0].crossings[k].env_steps_mean.unwrap_or(0.0),
                    v[0].crossings[k].episodes_mean.unwrap_or(0.0),
                    v[1].crossings[k].env_steps_mean.unwrap_or(0.0),
                    v[1].crossings[k].episodes_mean.unwrap_or(0.0),
                ));
            }
            None => {
                // Say how far each got instead.
                let reach: Vec<String> = self
                    .algos
                    .iter()
                    .map(|a| match (0..THRESHOLDS.len()).rev().find(|&k| a.crossings[k].seeds_reached == seeds) {
                        Some(k) => format!(
                            "{} reached a rolling-100 mean of {:.0} in every seed (episode {:.0}, {:.0} env steps)",
                            name(a),
                            THRESHOLDS[k],
                            a.crossings[k].episodes_mean.unwrap_or(0.0),
                            a.crossings[k].env_steps_mean.unwrap_or(0.0)
                        ),
                        None => format!("{} never reached a rolling-100 mean of {:.0}", name(a), THRESHOLDS[0]),
                    })
                    .collect();
                parts.push(format!("{}.", reach.join("; ")));
            }
        }
        let test: Vec<String> = self
            .algos
            .iter()
            .map(|a| {
                // One seed: the spread is that of its test episodes; several: over seeds.
                let (mean, spread) = match a.seeds.as_slice() {
                    [one] => (one.test_mean, one.test_std),
                    _ => a.test_mean,
                };
                format!(
                    "{} {:.1} +- {:.1} ({} of {} seeds solved)",
                    name(a),
                    mean,
                    spread,
                    a.solved_seeds,
                    a.seeds.len()
                )
            })
            .collect();
        parts.push(format!(
            "Final solved test over {} deterministic episodes: {}.",
            self.test_episodes,
            test.join("; ")
        ));
        if seeds > 1 {
            let mut v: Vec<&AlgoSummary> = self.algos.iter().collect();
            v.sort_by(|a, b| a.test_mean.1.total_cmp(&b.test_mean.1));
            parts.push(format!(
                "Across seeds {} was the more consistent (spread of the test mean {:.1} against {:.1}).",
                name(v[0]),
                v[0].test_mean.1,
                v[1].test_mean.1
            ));
        } else {
            parts.push(
                "With one seed, reliability across seeds is not measured; run --seeds 5 for that."
                    .into(),
            );
        }
        parts.join(" ")
    }
}
