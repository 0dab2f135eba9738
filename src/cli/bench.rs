//! `walker bench`: speed of the environment and of the learners' updates, single-threaded.

use std::time::Instant;

use anyhow::Result;
use clap::{Args, Subcommand};
use serde_json::json;

use super::output::Out;
use walker::agent::algorithms::{AlgorithmInfo, ALGORITHMS};
use walker::agent::bench::{training_steps_per_s, UpdateTiming, UPDATE_BLOCK};
use walker::agent::AgentConfig;
use walker::env::BipedalWalker;
use walker::policy::{Policy, RandomPolicy};
use walker::rng::Pcg64;

#[derive(Debug, Args)]
#[command(
    about = "Measure env steps/s and learner update times (both when no target is named)",
    after_help = "Example: walker bench env --json"
)]
pub struct BenchArgs {
    #[command(subcommand)]
    target: Option<Target>,
    /// Print JSON instead of text.
    #[arg(long, global = true)]
    json: bool,
}

#[derive(Debug, Subcommand)]
enum Target {
    /// Env steps per second with random actions and resets.
    Env {
        /// Steps to time (after 2,000 warm-up steps).
        #[arg(long, default_value_t = 60_000)]
        steps: u64,
    },
    /// Milliseconds per TD3, DDPG (batch 100, the study's networks) and SAC update (batch
    /// 256, the paper's), whole training steps per second (act, env step, store, update) and
    /// sgemm GFLOP/s.
    Learner {
        /// TD3 updates to time (DDPG and SAC: half as many), after warm-up.
        #[arg(long, default_value_t = 400)]
        updates: usize,
        /// Threads each update's products are split over (as `walker train --threads`).
        #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u16).range(1..=256))]
        threads: u16,
    },
    /// GFLOP/s of every product of the study's layers (batch 100), on each kernel the CPU has.
    Products {
        /// Repetitions of each product.
        #[arg(long, default_value_t = 500)]
        iterations: usize,
        /// Threads each product is split over.
        #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u16).range(1..=256))]
        threads: u16,
    },
}

pub struct EnvBench {
    pub steps_per_s: f64,
    pub steps: u64,
    pub resets: u64,
    pub seconds: f64,
}

/// Random actions on the normal course, resetting (without a seed) whenever an episode ends.
pub fn bench_env(steps: u64) -> Result<EnvBench> {
    let mut env = BipedalWalker::new(false)?;
    let mut policy = RandomPolicy::new(Pcg64::for_purpose(0, 1));
    let (mut obs, _) = env.reset(Some(0))?;
    let mut resets = 0u64;
    let mut run = |env: &mut BipedalWalker, n: u64, resets: &mut u64| -> Result<()> {
        for _ in 0..n {
            let s = env.step(&policy.act(&obs))?;
            obs = s.obs;
            if s.done() {
                obs = env.reset(None)?.0;
                *resets += 1;
            }
        }
        Ok(())
    };
    let mut warmup_resets = 0;
    run(&mut env, 2_000, &mut warmup_resets)?;
    let start = Instant::now();
    run(&mut env, steps, &mut resets)?;
    let seconds = start.elapsed().as_secs_f64();
    Ok(EnvBench {
        steps_per_s: steps as f64 / seconds,
        steps,
        resets,
        seconds,
    })
}

/// One algorithm's figures in `walker bench learner`.
struct Timed {
    row: &'static AlgorithmInfo,
    batch: usize,
    update: UpdateTiming,
    steps_per_s: f64,
}

pub fn run(args: &BenchArgs) -> Result<()> {
    let mut out = Out::stdout();
    if let Some(Target::Products {
        iterations,
        threads,
    }) = &args.target
    {
        let threads = *threads as usize;
        let before = Steal::read();
        let timings = on_own_thread(|| walker::learn::bench::bench_products(*iterations, threads))?;
        warn_if_stolen(before);
        for t in timings {
            if args.json {
                out.line(&serde_json::to_value(&t)?)?;
            } else {
                out.text(&format!(
                    "{:8} {:12} {:4}x{:4}x{:4} {:6.1} GFLOP/s ({:.0}% of one thread's peak, {:.1})",
                    t.kernel,
                    t.product,
                    t.m,
                    t.k,
                    t.n,
                    t.gflops,
                    100.0 * t.gflops / t.peak_gflops,
                    t.peak_gflops
                ))?;
            }
        }
        return out.flush();
    }
    let (env_steps, updates) = match &args.target {
        Some(Target::Env { steps }) => (Some(*steps), None),
        Some(Target::Learner { updates, .. }) => (None, Some(*updates)),
        Some(Target::Products { .. }) => unreachable!("answered above"),
        None => (Some(60_000), Some(400)),
    };
    let threads = match &args.target {
        Some(Target::Learner { threads, .. }) => *threads as usize,
        _ => 1,
    };
    let steal_before = Steal::read();
    let env = env_steps.map(bench_env).transpose()?;
    let sgemm = updates
        .map(|_| on_own_thread(|| walker::learn::bench::sgemm(threads)))
        .transpose()?;
    // Every algorithm of the table on its default preset: the first row's (TD3's) updates as
    // many times as asked, as `--updates` says, the others' half as many; then as many whole
    // steps, after a warm-up that fills the buffer past a batch.
    let timed: Vec<Timed> = match updates {
        Some(n) => ALGORITHMS
            .iter()
            .enumerate()
            .map(|(i, row)| {
                let config = AgentConfig::preset(row.default_preset, row.algo);
                let share = if i == 0 { 1 } else { 2 };
                let count = (n / share).max(1);
                let update = on_own_thread(|| {
                    walker::agent::bench::update_ms(&config, 20 / share, count, threads)
                })?;
                let steps_per_s =
                    on_own_thread(|| training_steps_per_s(&config, 1_000, count, threads))?;
                Ok(Timed {
                    row,
                    batch: config.batch_size,
                    update,
                    steps_per_s,
                })
            })
            .collect::<Result<_>>()?,
        None => Vec::new(),
    };
    let steal = Steal::read().and_then(|after| after.since(steal_before.as_ref()?));
    let kernel = walker::nn::kernel::active();
    let cpu = walker::nn::kernel::cpu_name();
    if args.json {
        let mut record = serde_json::Map::new();
        record.insert("kernel".into(), json!(kernel.name()));
        record.insert("cpu".into(), json!(cpu));
        record.insert("threads".into(), json!(threads));
        record.insert("steal_fraction".into(), json!(steal));
        if let Some(env) = &env {
            record.insert("env_steps_per_s".into(), json!(env.steps_per_s));
            record.insert("env_steps".into(), json!(env.steps));
            record.insert("env_resets".into(), json!(env.resets));
            record.insert("physics".into(), json!(walker::physics::backend_name()));
        }
        for t in &timed {
            let algo = t.row.algo;
            record.insert(format!("{algo}_ms_per_update"), json!(t.update.mean_ms));
            record.insert(
                format!("{algo}_best_ms_per_update"),
                json!(t.update.best_block_ms),
            );
            record.insert(format!("{algo}_batch"), json!(t.batch));
            record.insert(
                format!("{algo}_mflop_per_update"),
                json!(2.0 * t.update.multiply_adds / 1e6),
            );
            record.insert(format!("{algo}_best_gflops"), json!(t.update.best_gflops()));
            record.insert(format!("{algo}_peak_gflops"), json!(t.update.peak_gflops()));
            record.insert(
                format!("{algo}_fraction_of_peak"),
                json!(t.update.fraction_of_peak()),
            );
            record.insert(format!("{algo}_updates_per_s"), json!(t.steps_per_s));
        }
        if let Some(g) = &sgemm {
            record.insert("sgemm_gflops".into(), json!(g.sgemm_gflops));
            record.insert("walker_sgemm_gflops".into(), json!(g.walker_sgemm_gflops));
        }
        out.line(&serde_json::Value::Object(record))?;
    } else {
        if let Some(env) = &env {
            out.text(&format!(
                "env: {:.0} steps/s ({} steps, {} resets, {:.2} s, {})",
                env.steps_per_s,
                env.steps,
                env.resets,
                env.seconds,
                walker::physics::backend_name()
            ))?;
        }
        if !timed.is_empty() {
            let each: Vec<String> = timed
                .iter()
                .map(|t| {
                    format!(
                        "{} {:.2} ms/update (best block of {UPDATE_BLOCK}: {:.2}; batch {}, {})",
                        t.row.label,
                        t.update.mean_ms,
                        t.update.best_block_ms,
                        t.batch,
                        t.row.default_preset.name()
                    )
                })
                .collect();
            out.text(&format!(
                "learner: {}, {threads} thread{}",
                each.join(", "),
                if threads == 1 { "" } else { "s" }
            ))?;
        }
        if !timed.is_empty() {
            let each: Vec<String> = timed
                .iter()
                .map(|t| {
                    format!(
                        "{} {:.0} MFLOP, {:.1} GFLOP/s ({:.0}% of {:.1})",
                        t.row.label,
                        2.0 * t.update.multiply_adds / 1e6,
                        t.update.best_gflops(),
                        100.0 * t.update.fraction_of_peak(),
                        t.update.peak_gflops(),
                    )
                })
                .collect();
            out.text(&format!(
                "an update's products in its best block, against the threads' multiply-add peak \
                 measured beside it: {}",
                each.join(", ")
            ))?;
        }
        if let Some(g) = &sgemm {
            out.text(&format!(
                "sgemm 100x256x256: ndarray {:.1} GFLOP/s, walker kernel {:.1} GFLOP/s",
                g.sgemm_gflops, g.walker_sgemm_gflops
            ))?;
        }
        if !timed.is_empty() {
            let each: Vec<String> = timed
                .iter()
                .map(|t| format!("{} {:.0}/s", t.row.label, t.steps_per_s))
                .collect();
            out.text(&format!(
                "training steps (act, env step, store, update): {}",
                each.join(", ")
            ))?;
        }
        out.text(&format!("cpu: {cpu}, kernel {kernel}"))?;
    }
    warn_about(steal);
    out.flush()
}

/// Warns when the hypervisor took more than [`STEAL_WARNING`] of the CPU since `before`.
fn warn_if_stolen(before: Option<Steal>) {
    warn_about(Steal::read().and_then(|after| after.since(before.as_ref()?)));
}

fn warn_about(steal: Option<f64>) {
    if let Some(fraction) = steal.filter(|f| *f > STEAL_WARNING) {
        eprintln!(
            "warning: the hypervisor took {:.0}% of the CPU during this benchmark (steal in \
             /proc/stat); its figures are not comparable, run it again when the host is quiet",
            fraction * 100.0
        );
    }
}

/// Runs one benchmark on a thread of its own: a thread can lead one learner pool in its
/// life (`nn::threads::pool_on_this_thread`), and each benchmark builds its own.
fn on_own_thread<R: Send>(f: impl FnOnce() -> R + Send) -> R {
    std::thread::scope(|s| s.spawn(f).join().expect("a benchmark thread panicked"))
}

/// Above this share of stolen CPU time a benchmark says its figures do not count.
const STEAL_WARNING: f64 = 0.02;

/// The `cpu` line of /proc/stat: time stolen by the hypervisor and time in all.
struct Steal {
    stolen: u64,
    total: u64,
}

impl Steal {
    fn read() -> Option<Steal> {
        let stat = std::fs::read_to_string("/proc/stat").ok()?;
        let line = stat.lines().find(|l| l.starts_with("cpu "))?;
        let fields: Vec<u64> = line
            .split_whitespace()
            .skip(1)
            .map(|f| f.parse().ok())
            .collect::<Option<_>>()?;
        Some(Steal {
            stolen: *fields.get(7)?,
            // user nice system idle iowait irq softirq steal; guest time is inside user.
            total: fields.iter().take(8).sum(),
        })
    }

    /// The share of CPU time stolen since `before`.
    fn since(&self, before: &Steal) -> Option<f64> {
        let total = self.total.checked_sub(before.total)?;
        (total > 0).then(|| self.stolen.saturating_sub(before.stolen) as f64 / total as f64)
    }
}
