//! The `walker` command line.

mod act;
mod actor_source;
mod bench;
pub mod compare;
mod compare_slurm;
pub mod error;
mod eval;
mod output;
mod progress;
mod render;
mod rollout;
mod table;
mod train;
mod verify;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

pub use walker::LONG_VERSION;

#[derive(Debug, Parser)]
#[command(
    name = "walker",
    version = LONG_VERSION,
    about = "DDPG and TD3 on BipedalWalker-v3: the MSc study's comparison, reproduced in Rust (and SAC beside them)",
    after_help = "Example: walker rollout --seed 3 --policy heuristic --json"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    Compare(compare::CompareArgs),
    Train(train::TrainArgs),
    Eval(eval::EvalArgs),
    Act(act::ActArgs),
    Render(render::RenderArgs),
    Rollout(rollout::RolloutArgs),
    Bench(bench::BenchArgs),
    Verify(verify::VerifyArgs),
    Table(table::TableArgs),
}

pub fn main() -> ExitCode {
    let cli = Cli::parse();
    // WALKER_KERNEL is checked before any work: a kernel this CPU lacks is bad input.
    let result = match walker::nn::kernel::from_env() {
        Err(e) => Err(anyhow::Error::new(e)),
        Ok(_) => run(cli.command),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            error::report(&error);
            error::exit_code(&error)
        }
    }
}

fn run(command: Command) -> anyhow::Result<()> {
    match command {
        Command::Compare(args) => compare::run(&args),
        Command::Train(args) => train::run(&args),
        Command::Eval(args) => eval::run(&args),
        Command::Act(args) => act::run(&args),
        Command::Render(args) => render::run(&args),
        Command::Rollout(args) => rollout::run(&args),
        Command::Bench(args) => bench::run(&args),
        Command::Verify(args) => verify::run(&args),
        Command::Table(args) => table::run(&args),
    }
}
