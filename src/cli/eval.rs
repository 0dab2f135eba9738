//! `walker eval`: the solved test of a trained actor.

use anyhow::Result;
use clap::Args;

use super::actor_source::ActorSource;
use super::output::Out;
use walker::agent::evaluate;

/// Seed of the solved test's courses unless --seed says otherwise (training uses 0 by default).
pub const DEFAULT_TEST_SEED: u64 = walker::agent::evaluate::TEST_SEED;

#[derive(Debug, Args)]
#[command(
    about = "The solved test: mean and std of deterministic returns (solved when the mean >= 300)",
    after_help = "Example: walker eval --checkpoint runs/td3-thesis-seed0 --episodes 100 --json\n         walker eval --algo td3 --actor scripts/results/compare-thesis/td3-seed0/actor.safetensors"
)]
pub struct EvalArgs {
    #[command(flatten)]
    source: ActorSource,
    #[arg(long, default_value_t = 100, value_parser = clap::value_parser!(u64).range(1..))]
    episodes: u64,
    /// Seed of the test courses (the env is seeded once, then reset() continues).
    #[arg(long, default_value_t = DEFAULT_TEST_SEED)]
    seed: u64,
    /// Test on BipedalWalkerHardcore-v3 (default: the course the run trained on).
    #[arg(long)]
    hardcore: bool,
    /// JSON {"mean","std","min","max","episodes","solved"}.
    #[arg(long)]
    json: bool,
}

pub fn run(args: &EvalArgs) -> Result<()> {
    let (mut actor, config) = args.source.load()?;
    let hardcore = args.hardcore || config.as_ref().is_some_and(|c| c.hardcore);
    let returns = evaluate::returns(&mut actor, hardcore, args.seed, args.episodes)?;
    let summary = evaluate::summarize(&returns);
    let mut out = Out::stdout();
    if args.json {
        out.line(&serde_json::to_value(summary)?)?;
    } else {
        out.text(&format!(
            "{} over {} episodes (seed {}, {}): mean {:.1} +- {:.1}, min {:.1}, max {:.1}: {}",
            actor.algo,
            summary.episodes,
            args.seed,
            if hardcore { "hardcore" } else { "normal" },
            summary.mean,
            summary.std,
            summary.min,
            summary.max,
            if summary.solved {
                "solved (mean >= 300)"
            } else {
                "not solved (mean < 300)"
            }
        ))?;
    }
    out.flush()
}
