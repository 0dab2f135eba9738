//! Where a run stands, read from its folder alone: what every engine and `--status` use,
//! so that a run started anywhere (this machine, a Slurm node) is judged the same way.

use std::path::Path;

use crate::agent::checkpoint;
use crate::agent::csv::{self, MetricsRow};
use crate::agent::verify::{self, Depth, VerifyError};
use crate::agent::RunConfig;

use super::plan::{run_dir, ComparePlan, RunSpec};

pub use crate::agent::verify::RunState;

/// Run `run` of the comparison in `dir`, verified against the plan (config.toml, metrics,
/// checkpoint, best actor, solved tests: [`verify::run_folder`]). What the engines decide
/// on and `--status` shows for a run no process is writing; a folder that fails is never
/// counted, whatever it claims. No config.toml at all: missing, to be planned again.
pub fn check(dir: &Path, plan: &ComparePlan, run: &RunSpec) -> Result<RunState, VerifyError> {
    let folder = run_dir(dir, run);
    if !RunConfig::path(&folder).exists() {
        return Ok(RunState::Missing);
    }
    let expected = plan.expected(run).map_err(|e| VerifyError {
        file: dir.join(super::PLAN_FILE),
        what: e.to_string(),
    })?;
    Ok(verify::run_folder(&folder, Some(&expected), Depth::Files)?.state)
}

/// Quick, unverified: the run in `dir`, for a plan of `episodes` episodes (a resume may ask for more than the
/// run's own config.toml says). Unreadable files count as missing: the engine that runs it
/// next reports why.
pub fn of_run(dir: &Path, episodes: u64) -> RunState {
    let Ok(config) = RunConfig::read(dir) else {
        return RunState::Missing;
    };
    let Some(state) = checkpoint::locate(dir).and_then(|c| checkpoint::read_state(&c).ok()) else {
        return RunState::Planned;
    };
    if config.finished(episodes, state.episode, state.env_steps, state.stopped) {
        RunState::Complete {
            episode: state.episode,
        }
    } else {
        RunState::Partial {
            episode: state.episode,
        }
    }
}

/// Whether any run of `plan` in `dir` is not complete (quick, unverified): what an engine
/// stopped by an interrupt says it left.
pub fn any_left(dir: &Path, plan: &ComparePlan) -> bool {
    plan.runs()
        .iter()
        .any(|r| !of_run(&run_dir(dir, r), plan.episodes_of(r)).is_complete())
}

/// Episodes the run's metrics.csv holds now: the live count while it trains (rows past
/// the checkpoint included).
pub fn episodes_written(dir: &Path) -> u64 {
    crate::agent::run::episodes_written(dir)
}

/// The last episode metrics.csv holds: (episode, return, rolling-100 mean).
pub fn last_episode(dir: &Path) -> Option<(u64, f64, f64)> {
    let lines = csv::read_lines::<MetricsRow>(dir).ok()?;
    let last = lines.into_iter().rev().find_map(|l| l.row.ok())?;
    Some((last.episode, last.ret, last.mean_100))
}
