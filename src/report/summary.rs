//! The numbers of a comparison, and the report written from them.

use std::path::{Path, PathBuf};

use serde::Serialize;

use super::data::RunData;
use super::dissertation::{self, Figure};
use super::selection::{self, BestOverSeeds, BestResult};
use super::statistics::{self, Estimate};
use crate::agent::evaluate::SOLVED_MEAN;
use crate::agent::Algo;
use crate::experiment::ComparePlan;
use crate::stats::mean_std;

/// Rolling-100 means whose first crossing the report tabulates.
pub const THRESHOLDS: [f64; 6] = [-100.0, 0.0, 100.0, 200.0, 250.0, 300.0];

#[derive(Debug, Clone, Serialize)]
pub struct SeedResult {
    pub seed: u64,
    pub episodes: u64,
    pub env_steps: u64,
    pub best_mean_100: f64,
    pub final_mean_100: f64,
    /// Per threshold: (episode, env steps) of the first rolling-100 mean at or above it.
    pub reached: Vec<Option<(u64, u64)>>,
    pub test_mean: f64,
    pub test_std: f64,
    pub solved: bool,
    pub wall_seconds: f64,
    pub updates: u64,
    pub updates_per_s: f64,
    pub stopped_by_rule: bool,
    /// The actor of its best periodic evaluation, when it kept one (`--eval-every`).
    pub best: Option<BestResult>,
}

#[derive(Debug, Clone, Serialize)]
pub struct Crossing {
    pub threshold: f64,
    pub seeds_reached: usize,
    pub episodes_mean: Option<f64>,
    pub episodes_std: Option<f64>,
    pub env_steps_mean: Option<f64>,
    pub env_steps_std: Option<f64>,
}

/// One group's numbers over its seeds: an algorithm, or an algorithm at a grid point.
#[derive(Debug, Clone, Serialize)]
pub struct AlgoSummary {
    pub algo: Algo,
    /// `TD3`, or `TD3 tau=0.01` at a grid point: how the report names the group.
    pub group: String,
    /// The grid point's values (empty without a grid).
    pub point: Vec<(String, String)>,
    pub seeds: Vec<SeedResult>,
    pub crossings: Vec<Crossing>,
    pub best_mean_100: (f64, f64),
    pub test_mean: (f64, f64),
    /// Interquartile mean of the seeds' solved-test means, with its 95% bootstrap interval.
    pub test_iqm: Option<Estimate>,
    pub solved_seeds: usize,
    pub wall_seconds: (f64, f64),
    pub updates_per_s: (f64, f64),
    /// The best-evaluation actors' solved tests over seeds, when every seed kept one.
    pub best: Option<BestOverSeeds>,
}

impl AlgoSummary {
    /// How the runs tables name one of its runs: `td3 seed 0`, `td3 tau=0.01 seed 0`.
    pub fn run_label(&self, seed: u64) -> String {
        let mut label = self.algo.to_string();
        for (field, value) in &self.point {
            label.push_str(&format!(" {field}={value}"));
        }
        format!("{label} seed {seed}")
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct Machine {
    pub cpu: String,
    /// The numeric kernel that wrote the report (each run's config.toml names its own).
    pub kernel: String,
    pub cores: usize,
    pub physics: String,
    pub walker: String,
}

#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    pub episodes: u64,
    pub seeds: Vec<u64>,
    pub test_episodes: u64,
    pub test_seed: u64,
    pub preset: String,
    pub hardcore: bool,
    pub machine: Machine,
    pub algos: Vec<AlgoSummary>,
    /// The effective configuration of each group (its first seed's run).
    pub configs: Vec<(String, String)>,
    pub verdict: String,
    /// The dissertation's figures beside this comparison's.
    pub against_the_dissertation: Vec<Figure>,
    /// With two algorithms: the probability that the second's solved-test score beats the
    /// first's (`"TD3 > DDPG"`), with its 95% bootstrap interval.
    pub probability_of_improvement: Option<(String, Estimate)>,
    /// Episodes of each pretraining run under the study's protocol (0: from scratch).
    pub pretrain_episodes: u64,
    /// The pretraining runs, by group and seed (empty from scratch).
    pub pretraining: Vec<PretrainingRun>,
}

/// A pretraining run as the runs table shows it.
#[derive(Debug, Clone, Serialize)]
pub struct PretrainingRun {
    pub group: String,
    pub seed: u64,
    pub episodes: u64,
    pub env_steps: u64,
    pub best_mean_100: f64,
    pub stopped_by_rule: bool,
    pub wall_seconds: f64,
}

/// Each group's own bootstrap stream: its intervals do not depend on what else ran (the
/// k-th grid point of an algorithm: stream + 16 k; without a grid, k = 0).
fn group_stream(algo: Algo, point: usize) -> u64 {
    let algo = match algo {
        Algo::Ddpg => 1,
        Algo::Td3 => 2,
    };
    algo + 16 * point as u64
}

fn pair(values: &[f64]) -> (f64, f64) {
    mean_std(values)
}

fn seed_result(run: &RunData) -> SeedResult {
    let solved = run.solved.expect("solved tests run before the summary");
    let last = run.episodes.last();
    SeedResult {
        seed: run.seed,
        episodes: last.map_or(0, |e| e.episode),
        env_steps: run.env_steps(),
        best_mean_100: run.best_mean_100(),
        final_mean_100: last.map_or(f64::NAN, |e| e.mean_100),
        reached: THRESHOLDS.iter().map(|&t| run.first_reaching(t)).collect(),
        test_mean: solved.mean,
        test_std: solved.std,
        solved: solved.solved,
        wall_seconds: run.wall_seconds,
        updates: run.updates,
        updates_per_s: if run.wall_seconds > 0.0 {
            run.updates as f64 / run.wall_seconds
        } else {
            0.0
        },
        stopped_by_rule: last.is_some_and(|e| e.episode < run.config.episodes),
        best: selection::best_result(run),
    }
}

fn opt(v: Option<f64>) -> Option<f64> {
    v.filter(|x| x.is_finite())
}

impl Summary {
    /// `pretraining`: the first phase's runs under the study's protocol (empty otherwise).
    pub fn build(plan: &ComparePlan, runs: &[RunData], pretraining: &[RunData]) -> Summary {
        let points = plan.points();
        let algos: Vec<AlgoSummary> = plan
            .groups()
            .into_iter()
            .map(|(algo, point, group)| {
                let stream =
                    group_stream(algo, points.iter().position(|p| *p == point).unwrap_or(0));
                let seeds: Vec<SeedResult> = runs
                    .iter()
                    .filter(|r| r.group == group)
                    .map(seed_result)
                    .collect();
                let crossings = THRESHOLDS
                    .iter()
                    .enumerate()
                    .map(|(k, &threshold)| {
                        let hits: Vec<(u64, u64)> =
                            seeds.iter().filter_map(|s| s.reached[k]).collect();
                        let eps: Vec<f64> = hits.iter().map(|h| h.0 as f64).collect();
                        let steps: Vec<f64> = hits.iter().map(|h| h.1 as f64).collect();
                        let (em, es) = pair(&eps);
                        let (sm, ss) = pair(&steps);
                        let any = !hits.is_empty();
                        Crossing {
                            threshold,
                            seeds_reached: hits.len(),
                            episodes_mean: any.then_some(em),
                            episodes_std: any.then_some(es),
                            env_steps_mean: any.then_some(sm),
                            env_steps_std: any.then_some(ss),
                        }
                    })
                    .collect();
                let col =
                    |f: &dyn Fn(&SeedResult) -> f64| pair(&seeds.iter().map(f).collect::<Vec<_>>());
                let tests: Vec<f64> = seeds.iter().map(|s| s.test_mean).collect();
                AlgoSummary {
                    algo,
                    group,
                    point,
                    crossings,
                    best_mean_100: col(&|s| s.best_mean_100),
                    test_mean: col(&|s| s.test_mean),
                    test_iqm: statistics::iqm_estimate(&tests, stream),
                    solved_seeds: seeds.iter().filter(|s| s.solved).count(),
                    wall_seconds: col(&|s| s.wall_seconds),
                    updates_per_s: col(&|s| s.updates_per_s),
                    best: selection::over_seeds(&seeds, stream),
                    seeds,
                }
            })
            .collect();
        let first = runs.first();
        let configs = algos
            .iter()
            .filter_map(|a| {
                runs.iter().find(|r| r.group == a.group).map(|r| {
                    (
                        a.group.clone(),
                        toml::to_string_pretty(&r.config).unwrap_or_default(),
                    )
                })
            })
            .collect();
        let mut summary = Summary {
            episodes: plan.episodes,
            seeds: plan.seeds.clone(),
            test_episodes: plan.test_episodes,
            test_seed: plan.test_seed,
            preset: first.map_or("?".into(), |r| r.config.preset.name().to_string()),
            hardcore: first.is_some_and(|r| r.hardcore),
            machine: Machine {
                cpu: crate::nn::kernel::cpu_name(),
                kernel: crate::nn::kernel::active().name().to_string(),
                cores: std::thread::available_parallelism().map_or(1, |n| n.get()),
                physics: crate::physics::backend_name().to_string(),
                walker: crate::LONG_VERSION.to_string(),
            },
            algos,
            configs,
            verdict: String::new(),
            against_the_dissertation: Vec::new(),
            probability_of_improvement: None,
            pretrain_episodes: plan.pretrain_episodes,
            pretraining: pretraining
                .iter()
                .map(|r| PretrainingRun {
                    group: r.group.clone(),
                    seed: r.seed,
                    episodes: r.episodes.last().map_or(0, |e| e.episode),
                    env_steps: r.env_steps(),
                    best_mean_100: r.best_mean_100(),
                    stopped_by_rule: r
                        .episodes
                        .last()
                        .is_some_and(|e| e.episode < r.config.episodes),
                    wall_seconds: r.wall_seconds,
                })
                .collect(),
        };
        if let [first, second] = summary.algos.as_slice() {
            let scores = |a: &AlgoSummary| a.seeds.iter().map(|s| s.test_mean).collect::<Vec<_>>();
            summary.probability_of_improvement =
                statistics::improvement_estimate(&scores(second), &scores(first), 100)
                    .map(|e| (format!("{} > {}", second.group, first.group), e));
        }
        // A sweep's groups are not the study's runs: its figures are for a comparison of
        // the algorithms as configured.
        if plan.grid.is_empty() {
            summary.against_the_dissertation =
                dissertation::figures(&plan.algos, runs, pretraining);
        }
        summary.verdict = summary.verdict_text();
        summary
    }

    /// A short paragraph from the numbers: who got there first, who got further, who passed.
    fn verdict_text(&self) -> String {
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

    pub fn markdown(
        &self,
        runs: &[RunData],
        curves: &[PathBuf],
        gifs: &[(Algo, u64, PathBuf)],
    ) -> String {
        let mut md = String::new();
        let seeds = self.seeds.len();
        let file = |p: &Path| {
            p.file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default()
        };
        // The title names what ran: "DDPG vs TD3", or "TD3" alone.
        let title = self
            .algos
            .iter()
            .map(|a| a.group.clone())
            .collect::<Vec<_>>()
            .join(" vs ");
        md.push_str(&format!(
            "# {title} on BipedalWalker{}-v3\n\n{}, seeds {:?}, preset `{}`, physics {}.\n\n",
            if self.hardcore { "Hardcore" } else { "" },
            if self.pretrain_episodes > 0 {
                format!(
                    "The study's protocol: {} pretraining episodes per run (fewer where its stop rule \
                     ended them), then {} measured episodes from the pretrained networks, with a new \
                     replay buffer, noise and optimizers",
                    self.pretrain_episodes, self.episodes
                )
            } else {
                format!("{} episodes per run", self.episodes)
            },
            self.seeds,
            self.preset,
            self.machine.physics
        ));
        md.push_str(&format!("{}\n\n", self.verdict));
        if let Some(png) = curves.first() {
            md.push_str(&format!("![learning curves]({})\n\n", file(png)));
        }
        md.push_str(if seeds > 1 {
            "## Results per algorithm (mean +- std over seeds)\n\nRolling-100 means count from episode 100 on.\n\n"
        } else {
            "## Results\n\nRolling-100 means count from episode 100 on.\n\n"
        });
        md.push_str("| | ");
        md.push_str(
            &self
                .algos
                .iter()
                .map(|a| a.group.clone())
                .collect::<Vec<_>>()
                .join(" | "),
        );
        md.push_str(" |\n|---|");
        md.push_str(&"---|".repeat(self.algos.len()));
        md.push('\n');
        let pm = |m: f64, s: f64, digits: usize| {
            if seeds > 1 {
                format!("{m:.digits$} +- {s:.digits$}")
            } else {
                format!("{m:.digits$}")
            }
        };
        let fmt_pm =
            |m: Option<f64>, s: Option<f64>, reached: usize, n: usize| match (opt(m), opt(s)) {
                (Some(m), Some(s)) if n > 1 => format!("{m:.0} +- {s:.0} ({reached}/{n})"),
                (Some(m), _) => format!(
                    "{m:.0}{}",
                    if n > 1 {
                        format!(" ({reached}/{n})")
                    } else {
                        String::new()
                    }
                ),
                _ => "not reached".into(),
            };
        for (k, &t) in THRESHOLDS.iter().enumerate() {
            md.push_str(&format!("| episodes to rolling-100 >= {t:.0} |"));
            for a in &self.algos {
                let c = &a.crossings[k];
                md.push_str(&format!(
                    " {} |",
                    fmt_pm(
                        c.episodes_mean,
                        c.episodes_std,
                        c.seeds_reached,
                        a.seeds.len()
                    )
                ));
            }
            md.push('\n');
            md.push_str(&format!("| env steps to rolling-100 >= {t:.0} |"));
            for a in &self.algos {
                let c = &a.crossings[k];
                md.push_str(&format!(
                    " {} |",
                    fmt_pm(
                        c.env_steps_mean,
                        c.env_steps_std,
                        c.seeds_reached,
                        a.seeds.len()
                    )
                ));
            }
            md.push('\n');
        }
        let row = |md: &mut String, label: &str, f: &dyn Fn(&AlgoSummary) -> String| {
            md.push_str(&format!("| {label} |"));
            for a in &self.algos {
                md.push_str(&format!(" {} |", f(a)));
            }
            md.push('\n');
        };
        row(&mut md, "best rolling-100 mean", &|a| {
            pm(a.best_mean_100.0, a.best_mean_100.1, 1)
        });
        let test_label = if seeds > 1 {
            format!(
                "solved test, mean of {} deterministic episodes",
                self.test_episodes
            )
        } else {
            format!(
                "solved test, mean +- std of {} deterministic episodes",
                self.test_episodes
            )
        };
        row(&mut md, &test_label, &|a| {
            if seeds > 1 {
                pm(a.test_mean.0, a.test_mean.1, 1)
            } else {
                format!("{:.1} +- {:.1}", a.seeds[0].test_mean, a.seeds[0].test_std)
            }
        });
        row(
            &mut md,
            "solved test, interquartile mean over seeds",
            &|a| a.test_iqm.map_or("-".into(), |e| e.text(1)),
        );
        row(&mut md, "seeds solved (test mean >= 300)", &|a| {
            format!("{} / {}", a.solved_seeds, a.seeds.len())
        });
        row(&mut md, "wall time", &|a| {
            format!("{:.2} h", a.wall_seconds.0 / 3600.0)
        });
        row(&mut md, "updates/s", &|a| {
            format!("{:.0}", a.updates_per_s.0)
        });
        if let Some((which, e)) = &self.probability_of_improvement {
            md.push_str(&format!(
                "\nProbability of improvement on the solved test, P({}): {}. Intervals: \
                 percentile bootstrap over seeds ({} resamples, seeded: the same runs give the \
                 same intervals), as rliable computes them (Agarwal et al. 2021).\n",
                which,
                e.text(2),
                statistics::RESAMPLES
            ));
        }
        md.push_str("\n## Runs\n\n| run | episodes | env steps | best rolling-100 | solved test (mean +- std) | stop rule | wall | updates/s |\n|---|---|---|---|---|---|---|---|\n");
        for a in &self.algos {
            for s in &a.seeds {
                if let Some(p) = self
                    .pretraining
                    .iter()
                    .find(|p| p.group == a.group && p.seed == s.seed)
                {
                    md.push_str(&format!(
                        "| {} (pretraining) | {} | {} | {:.1} | - | {} | {:.2} h | - |\n",
                        a.run_label(s.seed),
                        p.episodes,
                        p.env_steps,
                        p.best_mean_100,
                        if p.stopped_by_rule { "stopped" } else { "-" },
                        p.wall_seconds / 3600.0
                    ));
                }
                md.push_str(&format!(
                    "| {} | {} | {} | {:.1} | {:.1} +- {:.1}{} | {} | {:.2} h | {:.0} |\n",
                    a.run_label(s.seed),
                    s.episodes,
                    s.env_steps,
                    s.best_mean_100,
                    s.test_mean,
                    s.test_std,
                    if s.solved { " (solved)" } else { "" },
                    if s.stopped_by_rule { "stopped" } else { "-" },
                    s.wall_seconds / 3600.0,
                    s.updates_per_s
                ));
            }
        }
        md.push_str(&selection::markdown(&self.algos, self.test_episodes));
        md.push_str(&dissertation::markdown(&self.against_the_dissertation));
        if !gifs.is_empty() {
            md.push_str(
                "\n## Gaits\n\nEach algorithm's best seed walking the first test course (seed ",
            );
            md.push_str(&format!("{}), deterministic policy:\n\n", self.test_seed));
            for (algo, seed, path) in gifs {
                md.push_str(&format!(
                    "{} (seed {seed}): ![{algo} gait]({})\n\n",
                    algo.name().to_uppercase(),
                    file(path)
                ));
            }
        }
        md.push_str(&format!(
            "\n## Machine\n\nThis report was written on {} ({} cores, {} kernel), {}; {}. Each run's config.toml names the CPU and kernel it was trained on.\n",
            self.machine.cpu,
            self.machine.cores,
            self.machine.kernel,
            self.machine.physics,
            self.machine.walker
        ));
        md.push_str("\n## Configuration\n\n");
        for (group, config) in &self.configs {
            md.push_str(&format!("### {group}\n\n```toml\n{config}```\n\n"));
        }
        let _ = runs;
        md.push_str(&format!("Solved: the mean of deterministic returns over {} episodes reaches {SOLVED_MEAN:.0}.\n", self.test_episodes));
        md
    }
}
