//! `walker compare --engine slurm`, `--status`, `--dry-run` and `--wait`: the flags and what
//! they print; the engine itself is `experiment::slurm`.

use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use anyhow::{Context, Result};

use super::compare::{array_options, CompareArgs};
use super::output::Out;
use super::progress::Progress;
use crate::bad_input;
use walker::experiment::local::TAIL_LINES;
use walker::experiment::slurm::{self, Status};
use walker::experiment::{run_dir, state, ComparePlan, RunState};

/// How often --wait looks at the queue and the run folders.
const WAIT_POLL: Duration = Duration::from_secs(2);

/// The walker executable the array runs: this one, by its absolute path (nodes see it on
/// the shared filesystem).
fn executable() -> Result<std::path::PathBuf> {
    let exe = std::env::current_exe().context("locating the walker executable")?;
    Ok(exe.canonicalize().unwrap_or(exe))
}

/// The comparison's folder as the nodes will see it: absolute.
fn absolute(dir: &Path) -> std::path::PathBuf {
    std::path::absolute(dir).unwrap_or_else(|_| dir.to_path_buf())
}

/// Slurm must be installed to submit (not to print a script), and the comparison's path
/// must survive an #SBATCH line (no whitespace).
pub fn check_usable(dir: &Path, submitting: bool) -> Result<()> {
    let path = absolute(dir);
    if path
        .to_string_lossy()
        .chars()
        .any(|c| c.is_whitespace() || c == '%')
    {
        return Err(bad_input!(
            "--out {}: the Slurm engine needs a folder path without spaces or '%' (#SBATCH lines split on spaces, and Slurm expands %)",
            path.display()
        ));
    }
    if submitting {
        let found = std::process::Command::new("sbatch")
            .arg("--version")
            .output()
            .is_ok_and(|o| o.status.success());
        if !found {
            return Err(bad_input!(
                "--engine slurm: sbatch does not run here (is Slurm installed, and SLURM_CONF set?); --dry-run prints the script without it"
            ));
        }
    }
    Ok(())
}

pub fn dry_run(dir: &Path, plan: &ComparePlan, args: &CompareArgs) -> Result<()> {
    let options = array_options(args, plan);
    let script = slurm::script(
        &absolute(dir),
        &executable()?,
        plan.chains().len(),
        &options,
    );
    let mut out = Out::stdout();
    out.text(&format!(
        "# {} (not written: --dry-run)\n{script}",
        slurm::slurm_dir(dir).join(slurm::SCRIPT_FILE).display()
    ))?;
    out.text(&format!(
        "# {} (not written: --dry-run)\n{}",
        slurm::slurm_dir(dir).join(slurm::RUNS_FILE).display(),
        slurm::runs_tsv(plan)
    ))?;
    out.flush()
}

/// A new array is written and submitted; a resumed one has its failed or missing tasks
/// resubmitted. With --wait, waits for the queue to empty. Returns whether every run is
/// complete (the report comes next).
pub fn submit_or_wait(
    dir: &Path,
    plan: &ComparePlan,
    args: &CompareArgs,
    fresh: bool,
    progress: &Progress,
    interrupt: &AtomicBool,
) -> Result<bool> {
    let hint = format!(
        "follow it with: walker compare --status {0}; when it is done: walker compare --resume {0}",
        dir.display()
    );
    if fresh {
        let options = array_options(args, plan);
        slurm::write_array(&absolute(dir), plan, &executable()?, &options)?;
        let job = slurm::submit(dir, None)?;
        progress.println(&format!(
            "submitted job array {job} ({} tasks) from {}",
            plan.chains().len(),
            slurm::slurm_dir(dir).join(slurm::SCRIPT_FILE).display()
        ));
    } else {
        // The plan's episodes may have changed (--resume --episodes).
        slurm::write_runs(dir, plan)?;
        let rows = slurm::status(dir, plan)?;
        refuse_invalid(&rows)?;
        let tasks = slurm::to_resubmit(&rows);
        if !tasks.is_empty() {
            let job = slurm::submit(dir, Some(&tasks))?;
            progress.println(&format!(
                "resubmitted tasks {tasks:?} (runs failed or missing) as job {job}"
            ));
        } else if rows
            .iter()
            .all(|(_, _, s)| matches!(s, Status::Done { .. }))
        {
            return Ok(true);
        }
    }
    if !args.wait {
        progress.println(&hint);
        return Ok(false);
    }
    wait(dir, plan, progress, interrupt)?;
    let rows = slurm::status(dir, plan)?;
    refuse_invalid(&rows)?;
    if rows
        .iter()
        .all(|(_, _, s)| matches!(s, Status::Done { .. }))
    {
        return Ok(true);
    }
    Err(anyhow::anyhow!(
        "the array finished without every run done:\n{}walker compare --resume {} resubmits the failed runs",
        slurm::status_text(dir, &rows, TAIL_LINES),
        dir.display()
    ))
}

/// A run folder that is not what the plan says stops the comparison: it is bad input,
/// neither reported nor resubmitted.
fn refuse_invalid(rows: &[(walker::experiment::RunSpec, usize, Status)]) -> Result<()> {
    for (_, _, status) in rows {
        if let Status::Invalid { what } = status {
            return Err(bad_input!("{what}"));
        }
    }
    Ok(())
}

/// Until none of the comparison's tasks is queued; progress from the run folders.
fn wait(dir: &Path, plan: &ComparePlan, progress: &Progress, interrupt: &AtomicBool) -> Result<()> {
    let runs = plan.runs();
    let total: u64 = runs.iter().map(|r| plan.episodes_of(r)).sum();
    let written = || -> u64 {
        runs.iter()
            .map(|r| {
                let folder = run_dir(dir, r);
                let of = plan.episodes_of(r);
                if state::of_run(&folder, of).is_complete() {
                    of
                } else {
                    state::episodes_written(&folder).min(of)
                }
            })
            .sum()
    };
    let bar = progress.total(total, written());
    let mut last_line = String::new();
    loop {
        if interrupt.load(Ordering::SeqCst) {
            return Err(anyhow::anyhow!(
                "stopped waiting; the array goes on in Slurm (walker compare --status {0}; --resume {0} --wait waits again)",
                dir.display()
            ));
        }
        let queued = slurm::queue(dir, plan)?;
        let done = written();
        match &bar {
            Some(bar) => bar.set_position(done),
            None => {
                let running = queued
                    .iter()
                    .filter(|q| q.1 == slurm::Queued::Running)
                    .count();
                let line = format!(
                    "slurm: {running} tasks running, {} pending; {done} of {total} episodes",
                    queued.len() - running
                );
                if line != last_line {
                    progress.println(&line);
                    last_line = line;
                }
            }
        }
        if queued.is_empty() {
            break;
        }
        std::thread::sleep(WAIT_POLL);
    }
    if let Some(bar) = &bar {
        bar.finish();
    }
    Ok(())
}

/// `walker compare --status DIR`, for either engine.
pub fn print_status(dir: &Path) -> Result<()> {
    let plan = ComparePlan::read(dir).context("--status")?;
    let mut out = Out::stdout();
    if slurm::is_slurm(dir) {
        let rows = slurm::status(dir, &plan)?;
        out.print(&slurm::status_text(dir, &rows, TAIL_LINES))?;
        let jobs = slurm::jobs(dir);
        out.text(&format!(
            "slurm: job{} {}",
            if jobs.len() == 1 { "" } else { "s" },
            jobs.join(", ")
        ))?;
        return out.flush();
    }
    for run in plan.runs() {
        let folder = run_dir(dir, &run);
        let of = plan.episodes_of(&run);
        // A run being written is read as it goes; any other is verified.
        let what = if walker::agent::lock::is_held(&folder) {
            format!(
                "running (episode {} of {of})",
                state::episodes_written(&folder)
            )
        } else {
            match state::check(dir, &plan, &run) {
                Ok(RunState::Complete { episode }) => format!("done ({episode} episodes)"),
                Ok(RunState::Partial { episode }) => {
                    format!("interrupted (checkpointed at episode {episode} of {of})")
                }
                Ok(RunState::Planned) => "planned (not started)".into(),
                Ok(RunState::Missing) => "missing (planned again by --resume)".into(),
                Err(e) => format!("invalid: {e}"),
            }
        };
        out.text(&format!("{:<28} {what}", run.label()))?;
    }
    out.flush()
}
