//! `walker bench`: speed of the environment and of the learners' updates, single-threaded.

use std::time::Instant;

use anyhow::Result;
use clap::{Args, Subcommand};
use serde_json::json;

use super::output::Out;
use crate::agent::{AgentConfig, Algo, Preset};
use crate::env::BipedalWalker;
use crate::policy::{Policy, RandomPolicy};
use crate::rng::Pcg64;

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
    /// Milliseconds per TD3 and DDPG update (batch 100, the study's networks) and sgemm GFLOP/s.
    Learner {
        /// TD3 updates to time (DDPG: half as many), after warm-up.
        #[arg(long, default_value_t = 400)]
        updates: usize,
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

pub fn run(args: &BenchArgs) -> Result<()> {
    let mut out = Out::stdout();
    let (env_steps, updates) = match &args.target {
        Some(Target::Env { steps }) => (Some(*steps), None),
        Some(Target::Learner { updates }) => (None, Some(*updates)),
        None => (Some(60_000), Some(400)),
    };
    let env = env_steps.map(bench_env).transpose()?;
    let preset = |algo| AgentConfig::preset(Preset::Thesis, algo).learner();
    let (td3, ddpg) = (preset(Algo::Td3), preset(Algo::Ddpg));
    let learner = updates.map(|n| crate::learn::bench::bench_learners(n, &td3, &ddpg));
    if args.json {
        let mut record = serde_json::Map::new();
        if let Some(env) = &env {
            record.insert("env_steps_per_s".into(), json!(env.steps_per_s));
            record.insert("env_steps".into(), json!(env.steps));
            record.insert("env_resets".into(), json!(env.resets));
            record.insert("physics".into(), json!(crate::physics::backend_name()));
        }
        if let Some(l) = &learner {
            record.insert("td3_ms_per_update".into(), json!(l.td3_ms_per_update));
            record.insert("ddpg_ms_per_update".into(), json!(l.ddpg_ms_per_update));
            record.insert("sgemm_gflops".into(), json!(l.sgemm_gflops));
            record.insert("walker_sgemm_gflops".into(), json!(l.walker_sgemm_gflops));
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
                crate::physics::backend_name()
            ))?;
        }
        if let Some(l) = &learner {
            out.text(&format!(
                "learner: TD3 {:.2} ms/update, DDPG {:.2} ms/update (batch 100, 1 thread)",
                l.td3_ms_per_update, l.ddpg_ms_per_update
            ))?;
            out.text(&format!(
                "sgemm 100x256x256: ndarray {:.1} GFLOP/s, walker kernel {:.1} GFLOP/s",
                l.sgemm_gflops, l.walker_sgemm_gflops
            ))?;
        }
    }
    out.flush()
}
