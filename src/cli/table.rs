//! `walker table DIR...`: the README's results table, from published comparisons' summary.json.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;

use super::output::Out;
use walker::report::results_table;

#[derive(Debug, Args)]
#[command(
    about = "Print the results table (solved-test IQM and interval, seeds solved, best actors, env steps, P(TD3 > DDPG), the dissertation's figures) of published comparisons, from their summary.json",
    after_help = "Example: walker table scripts/results/compare-thesis-5seeds scripts/results/compare-corrected-5seeds"
)]
pub struct TableArgs {
    /// Comparison folders (with summary.json), a table each in this order; links in the
    /// table are these paths as given.
    #[arg(value_name = "DIR", required = true)]
    dirs: Vec<PathBuf>,
}

pub fn run(args: &TableArgs) -> Result<()> {
    let folders: Vec<(PathBuf, String)> = args
        .dirs
        .iter()
        .map(|d| {
            let link = d.to_string_lossy().trim_end_matches('/').to_string();
            (d.clone(), link)
        })
        .collect();
    let text = results_table::markdown(&folders)?;
    let mut out = Out::stdout();
    out.print(&text)?;
    out.flush()
}
