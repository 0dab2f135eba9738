//! `walker bench`: speed of the environment and of the learners' updates, single-threaded.

use std::time::Instant;

use anyhow::Result;
use clap::{Args, Subcommand};
use serde_json::json;

use super::output::Out;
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
    let env_steps = match &args.target {
        Some(Target::Env { steps }) => *steps,
        None => 60_000,
    };
    let env = bench_env(env_steps)?;
    if args.json {
        out.line(&json!({
            "env_steps_per_s": env.steps_per_s,
            "env_steps": env.steps,
            "env_resets": env.resets,
            "env_seconds": env.seconds,
            "physics": crate::physics::backend_name(),
        }))?;
    } else {
        out.text(&format!(
            "env: {:.0} steps/s ({} steps, {} resets, {:.2} s, {})",
            env.steps_per_s,
            env.steps,
            env.resets,
            env.seconds,
            crate::physics::backend_name()
        ))?;
    }
    out.flush()
}
