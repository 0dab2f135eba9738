//! `walker compare --reuse DIR`: a comparison takes over runs another comparison (or a
//! published copy of one) already trained, when they are the very runs its own plan asks
//! for. A study too long to train at once is then run in parts, one algorithm at a time, and
//! reported together: every run is deterministic, so a run trained in another folder, on
//! another engine or machine, is the same bits as one trained here.

use std::fs;
use std::path::Path;

use super::plan::{run_dir, ComparePlan};
use super::ExperimentError;
use crate::agent::lock::LOCK_FILE;
use crate::agent::verify::{self, Depth, RunState, VerifyError};
use crate::agent::RunConfig;

/// Copies into the comparison in `dir` (already planned) each run that a folder of
/// `sources` holds under the same name, finished or checkpointed, after verifying it
/// against this plan: its algorithm, seed, settings, episodes and solved test. A run there
/// that is not the one planned here is refused, not skipped; one only planned there is
/// left to train here. Records each copy's source in the plan and returns the run names.
///
/// All or nothing, also when killed: every run is first copied aside (`.NAME.reuse`), then
/// the plan recording their sources is written, then the copies are renamed into place. A
/// kill before the plan is written leaves only asides, which the next start removes; one
/// after it leaves asides the plan names, which the next start renames into place
/// ([`super::clear_temporaries`]). A copied run never counts without its record.
pub fn reuse_runs(
    dir: &Path,
    plan: &mut ComparePlan,
    sources: &[&Path],
) -> Result<Vec<String>, ExperimentError> {
    let mut reused = Vec::new();
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| ExperimentError::Io { path, source }
    };
    for run in plan.runs() {
        for source in sources {
            let from = run_dir(source, &run);
            if !RunConfig::path(&from).is_file() {
                continue;
            }
            // A measured run is taken only with its pretraining run finished as planned
            // here (else the pretraining would train on, and no longer be its source).
            if run.phase == super::Phase::Measured && plan.pretrain_episodes > 0 {
                let before = run.pretraining();
                let pre = run_dir(source, &before);
                let finished = RunConfig::path(&pre).is_file()
                    && verify::run_folder(&pre, Some(&plan.expected(&before)?), Depth::Files)
                        .is_ok_and(|v| v.state.is_complete());
                if !finished {
                    continue;
                }
            }
            if crate::agent::lock::is_held(&from) {
                return Err(VerifyError {
                    file: from,
                    what: "still in use by a training; it is copied once finished or stopped"
                        .into(),
                }
                .into());
            }
            let expected = plan.expected(&run)?;
            let verified =
                verify::run_folder(&from, Some(&expected), Depth::Files).map_err(|e| {
                    VerifyError {
                        file: e.file,
                        what: format!(
                            "{} (not the run this comparison plans as {})",
                            e.what,
                            run.label()
                        ),
                    }
                })?;
            let here = crate::physics::backend_name();
            if verified.config.physics != here {
                return Err(VerifyError {
                    file: RunConfig::path(&from),
                    what: format!(
                        "trained on {}, and this comparison runs {here}: not the same runs",
                        verified.config.physics
                    ),
                }
                .into());
            }
            match verified.state {
                RunState::Missing | RunState::Planned => continue,
                RunState::Partial { .. } if verified.published => {
                    return Err(VerifyError {
                        file: from,
                        what:
                            "an unfinished published run cannot be continued (it has no checkpoint)"
                                .into(),
                    }
                    .into())
                }
                RunState::Partial { .. } | RunState::Complete { .. } => {}
            }
            let aside = aside(dir, &run.name());
            if aside.exists() {
                fs::remove_dir_all(&aside).map_err(io(&aside))?;
            }
            copy_run(&from, &aside).map_err(io(&aside))?;
            for stale in &verified.stale {
                if let Some(name) = stale.file_name() {
                    fs::remove_file(aside.join(name)).map_err(io(stale))?;
                }
            }
            plan.reused.insert(run.name(), source.display().to_string());
            reused.push(run.name());
            break;
        }
    }
    if reused.is_empty() {
        return Ok(reused);
    }
    plan.write(dir)?;
    for name in &reused {
        move_into_place(dir, name).map_err(io(&dir.join(name)))?;
    }
    Ok(reused)
}

/// Where a run is copied before it counts.
fn aside(dir: &Path, name: &str) -> std::path::PathBuf {
    dir.join(format!(".{name}.reuse"))
}

/// The run's name when `entry` is a reuse's copy aside.
pub(super) fn aside_of(entry: &str) -> Option<&str> {
    entry.strip_prefix('.')?.strip_suffix(".reuse")
}

/// Replaces the planned folder of run `name` by its copy aside.
pub(super) fn move_into_place(dir: &Path, name: &str) -> std::io::Result<()> {
    let to = dir.join(name);
    if to.exists() {
        fs::remove_dir_all(&to)?;
    }
    fs::rename(aside(dir, name), &to)
}

/// A run folder's files and its checkpoint, without its lock or a killed writer's
/// temporaries.
fn copy_run(from: &Path, to: &Path) -> std::io::Result<()> {
    fs::create_dir_all(to)?;
    for entry in fs::read_dir(from)? {
        let entry = entry?;
        let name = entry.file_name();
        let text = name.to_string_lossy();
        if text == LOCK_FILE || crate::files::is_temporary(&text) {
            continue;
        }
        let kind = entry.file_type()?;
        if kind.is_dir() {
            copy_run(&entry.path(), &to.join(&name))?;
        } else if kind.is_file() {
            fs::copy(entry.path(), to.join(&name))?;
        }
    }
    Ok(())
}
