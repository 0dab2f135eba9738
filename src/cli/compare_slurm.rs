//! `walker compare --engine slurm`, `--status`, `--dry-run` and `--wait`: the flags and what
//! they print; the engine itself is `experiment::slurm_engine` over `experiment::slurm`.

use std::path::Path;
use std::sync::atomic::AtomicBool;

use anyhow::{Context, Result};

use super::output::Out;
use super::progress::Progress;
use crate::bad_input;
use walker::experiment::local::TAIL_LINES;
use walker::experiment::slurm::{self, ArrayOptions};
use walker::experiment::slurm_engine::{absolute, SlurmEngine, Submitted};
use walker::experiment::{run_dir, state, ComparePlan, RunState};

/// The walker executable the array runs: this one, by its absolute path (nodes see it on
/// the shared filesystem).
fn executable() -> Result<std::path::PathBuf> {
    let exe = std::env::current_exe().context("locating the walker executable")?;
    Ok(exe.canonicalize().unwrap_or(exe))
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

pub fn dry_run(dir: &Path, plan: &ComparePlan, options: &ArrayOptions) -> Result<()> {
    let script = slurm::script(&absolute(dir), &executable()?, plan.chains().len(), options);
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
    options: ArrayOptions,
    wait: bool,
    fresh: bool,
    progress: &Progress,
    interrupt: &AtomicBool,
) -> Result<bool> {
    let hint = format!(
        "follow it with: walker compare --status {0}; when it is done: walker compare --resume {0}",
        dir.display()
    );
    let engine = SlurmEngine {
        exe: executable()?,
        options,
        conf: None,
        interrupt,
    };
    match engine.submit(dir, plan, fresh)? {
        Submitted::Array { job, tasks, script } => progress.println(&format!(
            "submitted job array {job} ({tasks} tasks) from {}",
            script.display()
        )),
        Submitted::Resubmitted { job, tasks } => progress.println(&format!(
            "resubmitted tasks {tasks:?} (runs failed or missing) as job {job}"
        )),
        Submitted::AllDone => return Ok(true),
        Submitted::InQueue => {}
    }
    if !wait {
        progress.println(&hint);
        return Ok(false);
    }
    let total: u64 = plan.runs().iter().map(|r| plan.episodes_of(r)).sum();
    let bar = progress.total(total, 0);
    let mut last_line = String::new();
    let waited = engine.wait(dir, plan, &mut |w| match &bar {
        Some(bar) => bar.set_position(w.done),
        None => {
            let line = format!(
                "slurm: {} tasks running, {} pending; {} of {} episodes",
                w.running, w.pending, w.done, w.total
            );
            if line != last_line {
                progress.println(&line);
                last_line = line;
            }
        }
    })?;
    if !waited {
        return Err(anyhow::anyhow!(
            "stopped waiting; the array goes on in Slurm (walker compare --status {0}; --resume {0} --wait waits again)",
            dir.display()
        ));
    }
    if let Some(bar) = &bar {
        bar.finish();
    }
    match engine.finished(dir, plan)? {
        Ok(()) => Ok(true),
        Err(status) => Err(anyhow::anyhow!(
            "the array finished without every run done:\n{status}walker compare --resume {} resubmits the failed runs",
            dir.display()
        )),
    }
}

/// `walker compare --status DIR`, for either engine.
pub fn print_status(dir: &Path) -> Result<()> {
    let plan = ComparePlan::read(dir).context("--status")?;
    let mut out = Out::stdout();
    if slurm::is_slurm(dir) {
        let rows = slurm::status(dir, &plan, None)?;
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
