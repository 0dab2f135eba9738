//! `walker verify`: whether a run, a comparison, or a published copy of one under
//! `scripts/results/` is what it says. Every run folder goes through the one verification
//! of [`agent::verify`](crate::agent::verify), against the comparison's plan where there is
//! one; a comparison's `summary.json` is rebuilt from its runs' files and compared figure by
//! figure; a replay retrains a run's first episodes from its config.toml and compares
//! them byte for byte with its metrics.csv; and a retest plays a solved test's first
//! episodes again with the actor it names and compares the returns to the bit, so that a
//! reader who doubts a table can check it with one command.

use std::fs;
use std::path::{Path, PathBuf};

#[cfg(doc)]
use crate::agent::csv::MetricsRow;
use crate::agent::verify::{self, Depth, RunState, Verified, VerifyError};
use crate::agent::RunConfig;
use crate::experiment::{run_dir, ComparePlan, ExperimentError, RunSpec, PLAN_FILE};
use crate::report::REPORT_FILE;

mod replay;
mod report_check;

use replay::{learning_within, replay_and_retest, replay_note, split};
use report_check::summary;
pub use report_check::{ReportCheck, ReportText};

/// Why a folder could not be verified, or what is wrong with it.
#[derive(Debug, thiserror::Error)]
pub enum AuditError {
    #[error(transparent)]
    Invalid(#[from] VerifyError),
    #[error(transparent)]
    Experiment(#[from] ExperimentError),
    #[error("{}: neither a run (no config.toml) nor a comparison (no {PLAN_FILE})", .0.display())]
    NotAFolder(PathBuf),
    #[error("replaying {}", dir.display())]
    Replay {
        dir: PathBuf,
        #[source]
        source: Box<crate::agent::TrainError>,
    },
    #[error("retesting {}", dir.display())]
    Retest {
        dir: PathBuf,
        #[source]
        source: crate::env::EnvError,
    },
    #[error("{}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

impl AuditError {
    /// Whether the folder is the problem (it is not what it says), rather than the check
    /// failing on its way.
    pub fn is_bad_input(&self) -> bool {
        match self {
            AuditError::Invalid(_) | AuditError::NotAFolder(_) => true,
            AuditError::Experiment(e) => e.is_bad_input(),
            AuditError::Replay { source, .. } => source.is_bad_input(),
            AuditError::Io { .. } | AuditError::Retest { .. } => false,
        }
    }
}

/// One run that passed.
#[derive(Debug, Clone)]
pub struct RunAudit {
    /// How the output names it: its label in a comparison, or its folder.
    pub name: String,
    pub verified: Verified,
    /// Episodes retrained and found identical, when replayed.
    pub replayed: Option<u64>,
    /// How many of them learned (updated the networks, [`MetricsRow::learned`]).
    pub replayed_learning: u64,
    /// Actor files (final, best) of a run replayed whole that the retrained run's are
    /// byte for byte.
    pub replayed_actors: usize,
    /// Episodes of its solved tests played again and found identical, when retested.
    pub retested: Option<u64>,
}

/// What verification does beyond reading the files (both 0: only read them).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Checks {
    /// Retrain each run's first N episodes and compare its CSVs byte for byte
    /// ([`REPLAY_ALL`]: every episode, and then its actors' files too).
    pub replay: u64,
    /// And on through each run's first N episodes that learned ([`MetricsRow::learned`]):
    /// a run's first episodes may only gather random steps (SAC's 10,000 fill 15 to 27 of
    /// them), and a replay that ends there checks no update.
    pub replay_learning: u64,
    /// Play each solved test's first N episodes again with the actor it names and compare
    /// the returns bit for bit.
    pub retest: u64,
}

impl Checks {
    /// Whether a replay was asked for.
    pub fn replays(&self) -> bool {
        self.replay > 0 || self.replay_learning > 0
    }
}

/// `Checks::replay` for a whole run: every episode retrained, and the final and best actors
/// compared with the run's files byte for byte.
pub const REPLAY_ALL: u64 = u64::MAX;

/// A folder that passed, and what its files did not allow to check.
#[derive(Debug, Clone)]
pub struct Audit {
    pub runs: Vec<RunAudit>,
    /// summary.json and report.md compared with what the runs' files give (None: no
    /// summary.json, or runs not all finished).
    pub report: Option<ReportCheck>,
    pub unchecked: Vec<String>,
}

/// Verifies the run or comparison in `dir`, and replays and retests its runs as `checks`
/// asks.
pub fn folder(dir: &Path, checks: Checks) -> Result<Audit, AuditError> {
    if dir.join(PLAN_FILE).is_file() {
        return comparison(dir, checks);
    }
    if RunConfig::path(dir).is_file() {
        let verified = verify::run_folder(dir, None, Depth::Full)?;
        let (replayed, retested) = replay_and_retest(dir, &verified, checks);
        let (replayed, retested) = (replayed?, retested?);
        let mut unchecked = verified.unchecked.clone();
        let (replayed, replayed_actors) = split(replayed);
        unchecked.extend(notes(dir, &verified.config, checks, replayed, retested));
        return Ok(Audit {
            runs: vec![RunAudit {
                name: dir.display().to_string(),
                replayed_learning: learning_within(&verified, replayed),
                verified,
                replayed,
                replayed_actors,
                retested,
            }],
            report: None,
            unchecked,
        });
    }
    Err(AuditError::NotAFolder(dir.to_path_buf()))
}

/// What was asked and could not be done here, for the closing notes.
fn notes(
    dir: &Path,
    config: &RunConfig,
    checks: Checks,
    replayed: Option<u64>,
    retested: Option<u64>,
) -> Vec<String> {
    let mut out = Vec::new();
    if checks.replays() && replayed.is_none() {
        out.push(replay_note(dir, config));
    }
    if checks.retest > 0 && retested.is_none() {
        out.push(if config.physics != crate::physics::backend_name() {
            format!(
                "{}: not retested: trained on {}, and this walker runs {}",
                dir.display(),
                config.physics,
                crate::physics::backend_name()
            )
        } else {
            format!(
                "{}: not retested: the folder does not keep the actor its solved test names",
                dir.display()
            )
        });
    }
    out
}

fn comparison(dir: &Path, checks: Checks) -> Result<Audit, AuditError> {
    let plan = ComparePlan::read(dir)?;
    // Every run folder is one the plan names: a run added by hand would be verified by
    // nobody and could be read for another.
    let planned: Vec<String> = plan.runs().iter().map(RunSpec::name).collect();
    let entries = fs::read_dir(dir).map_err(|source| AuditError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut extra: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| RunConfig::path(p).is_file())
        .filter(|p| {
            p.file_name()
                .is_none_or(|n| !planned.iter().any(|name| n == name.as_str()))
        })
        .collect();
    extra.sort();
    if let Some(folder) = extra.first() {
        return Err(VerifyError {
            file: folder.clone(),
            what: format!("a run's folder that {PLAN_FILE} does not plan"),
        }
        .into());
    }
    let mut checked = Vec::new();
    for run in plan.runs() {
        let folder = run_dir(dir, &run);
        if !RunConfig::path(&folder).is_file() {
            return Err(VerifyError {
                file: folder,
                what: format!("missing: {} is planned in {PLAN_FILE}", run.label()),
            }
            .into());
        }
        let expected = plan.expected(&run)?;
        let verified = verify::run_folder(&folder, Some(&expected), Depth::Full)?;
        if !verified.stale.is_empty() {
            return Err(VerifyError {
                file: verified.stale[0].clone(),
                what: format!(
                    "a solved test other than the plan's ({} episodes, seed {}), or of a run not finished; the report runs it again",
                    plan.test_episodes, plan.test_seed
                ),
            }
            .into());
        }
        checked.push((run, folder, verified));
    }
    // One physics for every run: returns of two backends are not one comparison.
    if let Some((first, _, v0)) = checked.first() {
        if let Some((run, folder, v)) = checked
            .iter()
            .find(|(_, _, v)| v.config.physics != v0.config.physics)
        {
            return Err(VerifyError {
                file: RunConfig::path(folder),
                what: format!(
                    "{} trained on {}, but {} on {}: a comparison's runs share one physics",
                    run.label(),
                    v.config.physics,
                    first.label(),
                    v0.config.physics
                ),
            }
            .into());
        }
    }
    // One run's data under two seeds: without a replay, nothing else ties a folder's
    // episodes to its seed, but two seeds never train the same bytes (their courses differ
    // from the first step). Runs of one seed may: grid points a short run never tells apart.
    let mut seen: Vec<(String, &RunSpec)> = Vec::new();
    for (run, folder, v) in &checked {
        if v.state == RunState::Planned {
            continue;
        }
        let metrics = crate::agent::csv::path::<crate::agent::csv::MetricsRow>(folder);
        let digest = crate::files::sha256_of(&metrics).map_err(|source| AuditError::Io {
            path: metrics.clone(),
            source,
        })?;
        if let Some((_, other)) = seen
            .iter()
            .find(|(d, other)| *d == digest && other.seed != run.seed)
        {
            return Err(VerifyError {
                file: metrics,
                what: format!(
                    "the same bytes as {}'s: one run's episodes under two runs' names",
                    other.label()
                ),
            }
            .into());
        }
        seen.push((digest, run));
    }
    // A plan from before compare.toml kept the settings: the runs of each group must at
    // least agree with each other, and the notes say what could not be checked.
    let mut unchecked = Vec::new();
    if plan.settings.is_empty() {
        for (k, (run, folder, v)) in checked.iter().enumerate() {
            let same_group = checked[..k].iter().find(|(r, _, _)| {
                r.algo == run.algo && r.point == run.point && r.phase == run.phase
            });
            if let Some((other, _, w)) = same_group {
                if w.config.settings() != v.config.settings() {
                    return Err(VerifyError {
                        file: RunConfig::path(folder),
                        what: format!(
                            "settings other than {}'s, in one group of a plan that keeps none",
                            other.label()
                        ),
                    }
                    .into());
                }
            }
        }
        unchecked.push(format!(
            "{}: keeps no [settings] (an older walker): each group's runs were checked against each other, not against a plan",
            dir.join(PLAN_FILE).display()
        ));
    }
    // Replays retrain, so they take the time: one run per core, each on one thread as it
    // trained; a failure is reported for the first run in the plan's order that failed.
    let replays = crate::parallel::map(&checked, |(_, folder, verified)| {
        replay_and_retest(folder, verified, checks)
    });
    let mut runs = Vec::new();
    for ((run, folder, verified), (replayed, retested)) in checked.into_iter().zip(replays) {
        let (replayed, retested) = (replayed?, retested?);
        let (replayed, replayed_actors) = split(replayed);
        unchecked.extend(notes(&folder, &verified.config, checks, replayed, retested));
        unchecked.extend(verified.unchecked.iter().cloned());
        runs.push(RunAudit {
            name: run.label(),
            replayed_learning: learning_within(&verified, replayed),
            verified,
            replayed,
            replayed_actors,
            retested,
        });
    }
    let complete = runs.iter().all(|r| r.verified.state.is_complete());
    let report = if complete {
        summary(dir, &plan, &runs)?
    } else {
        None
    };
    // A finished comparison's report: a report.md with no summary.json to check it against
    // is refused, and so is a published copy without its report.
    let published = crate::experiment::is_published(dir, &plan);
    if complete && report.is_none() {
        let (summary_path, report_path) = (dir.join("summary.json"), dir.join(REPORT_FILE));
        if report_path.is_file() || published {
            return Err(VerifyError {
                file: summary_path,
                what: if report_path.is_file() {
                    format!("missing, so {REPORT_FILE} cannot be checked")
                } else {
                    "missing from a published copy".into()
                },
            }
            .into());
        }
        unchecked.push(format!(
            "{}: not written yet (`walker compare --resume` writes the report)",
            summary_path.display()
        ));
    }
    if report.is_none() && dir.join("summary.json").is_file() {
        unchecked.push(format!(
            "{}: not compared (the runs are not all finished)",
            dir.join("summary.json").display()
        ));
    }
    match report.as_ref().map(|r| &r.report) {
        Some(ReportText::NotWritten) if published => {
            return Err(VerifyError {
                file: dir.join(REPORT_FILE),
                what: "missing from a published copy".into(),
            }
            .into())
        }
        Some(ReportText::NotWritten) => unchecked.push(format!(
            "{}: not written yet (`walker compare --resume` finishes the report)",
            dir.join(REPORT_FILE).display()
        )),
        Some(ReportText::Older { missing, texts }) => {
            let some = |list: &[String]| {
                format!("{}{}", list[0], if list.len() > 1 { ", ..." } else { "" })
            };
            unchecked.push(format!(
                "{}: not compared: summary.json lacks {} field{} this walker writes ({}), so an \
                 older walker wrote them both; every figure summary.json has was compared{}",
                dir.join(REPORT_FILE).display(),
                missing.len(),
                if missing.len() == 1 { "" } else { "s" },
                some(missing),
                if texts.is_empty() {
                    ", and every text".to_string()
                } else {
                    format!(
                        ", and its texts, {} of them written otherwise ({})",
                        texts.len(),
                        some(texts)
                    )
                }
            ))
        }
        _ => {}
    }
    Ok(Audit {
        runs,
        report,
        unchecked,
    })
}
