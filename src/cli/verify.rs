//! `walker verify DIR`: is a run, a comparison, or a published comparison what it says.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;

use super::output::Out;
use walker::agent::verify::RunState;
use walker::audit::{self, ReportText};

#[derive(Debug, Args)]
#[command(
    about = "Check that a run, a comparison or a published folder is what it says: configs against the plan, metrics against the checkpoints, actors loadable and finite, solved tests, summary.json and report.md rebuilt and compared whole",
    after_help = "Example: walker verify scripts/results/compare-thesis --replay 3\n         walker verify scripts/results/compare-td3-sac-3seeds --replay 3 --replay-learning 1\n         walker verify runs/compare-corrected"
)]
pub struct VerifyArgs {
    /// A run folder (with config.toml) or a comparison's folder (with compare.toml).
    #[arg(value_name = "DIR")]
    dir: PathBuf,
    /// Also retrain each run's first N episodes from its config.toml and compare them
    /// byte for byte with its metrics.csv and eval.csv; `all`: every episode, and then the
    /// final and best actors' files too (as long as the training took).
    #[arg(long, value_name = "N|all", default_value = "0", value_parser = parse_replay)]
    replay: u64,
    /// Retrain (as --replay does) on through each run's first N episodes that learned, those
    /// whose metrics.csv row has losses: a run's first episodes may only gather random
    /// steps (SAC's 10,000 fill 15 to 27 of them), and a replay that ends there checks no
    /// update. A run that ended before N learned is replayed whole. With --replay, whichever
    /// reaches further.
    #[arg(long, value_name = "N", default_value_t = 0)]
    replay_learning: u64,
    /// Also play each solved test's first N episodes again with the actor it names and
    /// compare the returns bit for bit with solved.json and solved-best.json.
    #[arg(long, value_name = "N", default_value_t = 0)]
    retest: u64,
}

fn parse_replay(s: &str) -> Result<u64, String> {
    if s == "all" {
        return Ok(audit::REPLAY_ALL);
    }
    s.parse()
        .map_err(|_| format!("'{s}': a number of episodes, or all"))
}

pub fn run(args: &VerifyArgs) -> Result<()> {
    let checks = audit::Checks {
        replay: args.replay,
        replay_learning: args.replay_learning,
        retest: args.retest,
    };
    let found = audit::folder(&args.dir, checks)?;
    let mut out = Out::stdout();
    for run in &found.runs {
        let v = &run.verified;
        let mut line = format!(
            "ok  {:<28} {}",
            run.name,
            match v.state {
                RunState::Missing | RunState::Planned => "planned".to_string(),
                RunState::Partial { episode } => format!("checkpointed at episode {episode}"),
                RunState::Complete { episode } => format!("finished, {episode} episodes"),
            }
        );
        if v.published {
            line.push_str(" (published copy)");
        }
        if let Some(n) = run.replayed {
            let learning = if args.replay_learning > 0 {
                format!(" ({} of them learning)", run.replayed_learning)
            } else {
                String::new()
            };
            // A finished run replayed to its last episode has its actors compared too.
            if matches!(v.state, RunState::Complete { episode } if episode == n) {
                line.push_str(&format!(
                    "; all {n} episodes{learning} replayed byte for byte, and {} actor file{} the same bits",
                    run.replayed_actors,
                    if run.replayed_actors == 1 { "" } else { "s" }
                ));
            } else {
                line.push_str(&format!(
                    "; first {n} episodes{learning} replayed byte for byte"
                ));
            }
        }
        if let Some(n) = run.retested.filter(|&n| n > 0) {
            line.push_str(&format!(
                "; solved tests' first {n} episodes played again, the same returns"
            ));
        }
        out.text(&line)?;
    }
    if let Some(report) = &found.report {
        let what = match report.report {
            ReportText::Older { .. } => {
                "equal to what the runs' files give (an older walker's summary: below)"
            }
            _ => "and every label and setting, equal to what the runs' files give",
        };
        out.text(&format!(
            "ok  summary.json: {} figures, {what}",
            report.figures
        ))?;
        if let ReportText::Same(lines) = report.report {
            out.text(&format!(
                "ok  report.md: its {lines} lines the text the runs' files give"
            ))?;
        }
    }
    for note in &found.unchecked {
        out.text(&format!("--  {note}"))?;
    }
    // What was asked and not done here is said in the last line too, not only beside a run.
    let mut missed = Vec::new();
    for (asked, done, what) in [
        (
            checks.replays(),
            found.runs.iter().filter(|r| r.replayed.is_some()).count(),
            "replayed",
        ),
        (
            args.retest > 0,
            found.runs.iter().filter(|r| r.retested.is_some()).count(),
            "retested",
        ),
    ] {
        let not = found.runs.len() - done;
        if asked && not > 0 {
            missed.push(format!("{not} not {what}"));
        }
    }
    match found.report.as_ref().map(|r| &r.report) {
        Some(ReportText::Older { .. }) => {
            missed.push("report.md not compared (an older walker's)".into())
        }
        Some(ReportText::NotWritten) => missed.push("report.md not written yet".into()),
        _ => {}
    }
    out.text(&format!(
        "{}: verified ({} run{}{})",
        args.dir.display(),
        found.runs.len(),
        if found.runs.len() == 1 { "" } else { "s" },
        missed.iter().map(|m| format!("; {m}")).collect::<String>()
    ))?;
    out.flush()
}
