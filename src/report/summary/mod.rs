//! The numbers of a comparison: each group's results over its seeds, built from the runs'
//! files ([`Summary::build`]); the verdict ([`verdict`]) and report.md ([`markdown`]) are
//! written from them.

mod markdown;
mod verdict;

use serde::{Deserialize, Serialize};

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
    /// The env steps done when the first of its actors that passed the solved test was
    /// saved (the best-evaluation actor's, or the run's end for the final actor's).
    pub solved_within: Option<u64>,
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

/// The machine that wrote a report: the one part of summary.json its runs' files cannot
/// give (verify takes it from the summary.json it checks; a field an older walker did not
/// write reads as empty, and verify then names it as missing).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(default)]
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
    /// The runs' env-step bound (0: none).
    pub max_env_steps: u64,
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
    algo.info().stream + 16 * point as u64
}

/// The runs' preset (`corrected`), or each algorithm's where they differ, in the runs'
/// order (`td3=corrected, sac=paper`, as `--preset` spells it).
fn presets(runs: &[RunData]) -> String {
    let mut each: Vec<(Algo, &str)> = Vec::new();
    for r in runs {
        let entry = (r.algo, r.config.preset.name());
        if !each.contains(&entry) {
            each.push(entry);
        }
    }
    match each.as_slice() {
        [] => "?".into(),
        [(_, one), rest @ ..] if rest.iter().all(|(_, p)| p == one) => one.to_string(),
        _ => each
            .iter()
            .map(|(algo, preset)| format!("{algo}={preset}"))
            .collect::<Vec<_>>()
            .join(", "),
    }
}

fn pair(values: &[f64]) -> (f64, f64) {
    mean_std(values)
}

fn seed_result(run: &RunData) -> SeedResult {
    let solved = run.solved.expect("solved tests run before the summary");
    let last = run.episodes.last();
    let best = selection::best_result(run);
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
        stopped_by_rule: stopped_by_rule(run),
        best,
        solved_within: selection::solved_within(solved.solved, run.env_steps(), best),
    }
}

/// Whether the study's stop rule ended the run: fewer episodes than configured, and not
/// because the env-step bound was reached.
fn stopped_by_rule(run: &RunData) -> bool {
    !run.config.bound_reached(run.env_steps())
        && run
            .episodes
            .last()
            .is_some_and(|e| e.episode < run.config.episodes)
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
                    best: selection::over_seeds(seeds.iter().map(|s| s.best), stream),
                    seeds,
                }
            })
            .collect();
        let first = runs.first();
        let configs = algos
            .iter()
            .filter_map(|a| {
                runs.iter()
                    .find(|r| r.group == a.group)
                    .map(|r| (a.group.clone(), r.recorded_config.clone()))
            })
            .collect();
        let mut summary = Summary {
            episodes: plan.episodes,
            seeds: plan.seeds.clone(),
            test_episodes: plan.test_episodes,
            test_seed: plan.test_seed,
            preset: presets(runs),
            max_env_steps: first.map_or(0, |r| r.config.max_env_steps),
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
                    stopped_by_rule: stopped_by_rule(r),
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
}
