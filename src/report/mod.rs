//! The comparison's outputs: solved tests, `summary.json`, `report.md`, learning curves and
//! a GIF of each algorithm's gait, all computed from the runs' own files.

pub mod curves;
pub mod data;
pub mod dissertation;
mod error;
pub mod render;
pub mod results_table;
pub mod selection;
pub mod statistics;
mod summary;

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};

pub use data::{RunData, Tested};
pub use error::ReportError;
pub use summary::{AlgoSummary, Machine, Summary};

use crate::agent::verify::{self, Depth, VerifyError};
use crate::agent::Algo;
use crate::experiment::{run_dir, ComparePlan, RunSpec};

/// Everything after training: solved tests (cached per run in `solved.json`), summary.json,
/// report.md, curves.png/svg and `walk-ALGO.gif`, each written whole or not at all. Stops
/// with [`ReportError::Interrupted`] between episodes once `stop` is set; what it finished
/// is kept (each run's solved test in its `solved.json`), and writing it again continues
/// from there.
pub fn write_all(
    dir: &Path,
    plan: &ComparePlan,
    log: &(dyn Fn(&str) + Sync),
    stop: &AtomicBool,
) -> Result<(), ReportError> {
    // Every run verified against the plan first: a folder that is not what it says is
    // never reported, and a solved test of another test or actor is run again.
    let mut checked = std::collections::HashMap::new();
    for run in plan.runs() {
        let folder = run_dir(dir, &run);
        let expected = plan.expected(&run)?;
        let verified = verify::run_folder(&folder, Some(&expected), Depth::Files)?;
        if !verified.state.is_complete() {
            return Err(VerifyError {
                file: folder.clone(),
                what: format!(
                    "not finished ({:?}); the report needs every run done",
                    verified.state
                ),
            }
            .into());
        }
        for stale in &verified.stale {
            std::fs::remove_file(stale).map_err(ReportError::io("removing the stale", stale))?;
        }
        checked.insert(run.name(), verified);
    }
    // Each run's data as its verification read it.
    let load = |run: &RunSpec| -> Result<RunData, ReportError> {
        let mut data = RunData::load(
            &run_dir(dir, run),
            run.algo,
            run.seed,
            &checked[&run.name()],
        )?;
        data.group = run.group();
        Ok(data)
    };
    let mut runs = Vec::new();
    for run in plan.measured_runs() {
        runs.push(load(&run)?);
    }
    let mut pretraining = Vec::new();
    if plan.pretrain_episodes > 0 {
        for run in plan.measured_runs() {
            // Grouped with the run it pretrains.
            let mut data = load(&run.pretraining())?;
            data.group = run.group();
            pretraining.push(data);
        }
    }
    // Solved tests, in parallel over runs (each is deterministic on its own).
    let missing: Vec<(usize, Tested)> = (0..runs.len())
        .flat_map(|i| runs[i].missing_tests().into_iter().map(move |t| (i, t)))
        .collect();
    let results = crate::parallel::map(&missing, |&(i, tested)| {
        let run = &runs[i];
        log(&format!(
            "solved test: {} seed {}, {}, {} episodes",
            run.algo,
            run.seed,
            tested.label(),
            plan.test_episodes
        ));
        data::solved_test(run, tested, plan.test_seed, plan.test_episodes, stop)
    });
    for (&(i, tested), result) in missing.iter().zip(results) {
        let solved = result.map_err(|e| ReportError::SolvedTest {
            tested: tested.label(),
            dir: runs[i].dir.clone(),
            source: Box::new(e),
        })?;
        runs[i].set_test(tested, solved.ok_or(ReportError::Interrupted)?);
    }
    let summary = Summary::build(plan, &runs, &pretraining);
    write(
        &dir.join("summary.json"),
        &(serde_json::to_string_pretty(&summary).expect("a summary serialises") + "\n"),
    )?;
    let curve_files = curves::write(dir, &summary, &runs, &pretraining)?;
    let gifs = gifs(dir, plan, &runs);
    for (algo, seed, path) in &gifs {
        if stop.load(Ordering::SeqCst) {
            return Err(ReportError::Interrupted);
        }
        let best = runs
            .iter()
            .find(|r| r.algo == *algo && r.seed == *seed)
            .expect("a gif's run is one of the runs");
        log(&format!("rendering {} (seed {seed})", path.display()));
        render::gif_of_run(&best.dir, best.algo, best.hardcore, plan.test_seed, path).map_err(
            |e| ReportError::Render {
                path: path.clone(),
                source: Box::new(e),
            },
        )?;
    }
    let markdown = summary.markdown(&runs, &curve_files, &gifs);
    write(&dir.join(REPORT_FILE), &markdown)
}

/// The report's name in a comparison's folder.
pub const REPORT_FILE: &str = "report.md";

/// The walk each algorithm's report shows: its run with the best solved test (the last
/// seed of a tie, as `max_by` picks), drawn into `walk-ALGO.gif`.
pub fn gifs(dir: &Path, plan: &ComparePlan, runs: &[RunData]) -> Vec<(Algo, u64, PathBuf)> {
    plan.algos
        .iter()
        .map(|&algo| {
            let best = runs
                .iter()
                .filter(|r| r.algo == algo)
                .max_by(|a, b| a.solved_mean().total_cmp(&b.solved_mean()))
                .expect("every algorithm has runs");
            (algo, best.seed, dir.join(format!("walk-{algo}.gif")))
        })
        .collect()
}

/// report.md as the runs' files and `summary` give it, curves and gifs where
/// [`write_all`] puts them: what verify compares a published report.md with.
pub fn markdown(dir: &Path, plan: &ComparePlan, summary: &Summary, runs: &[RunData]) -> String {
    summary.markdown(runs, &curves::files(dir), &gifs(dir, plan, runs))
}

fn write(path: &Path, text: &str) -> Result<(), ReportError> {
    crate::files::write_atomic(path, text.as_bytes()).map_err(ReportError::io("writing", path))
}

#[cfg(test)]
mod tests;
