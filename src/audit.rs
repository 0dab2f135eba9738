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
use std::sync::atomic::AtomicBool;

#[cfg(doc)]
use crate::agent::csv::MetricsRow;
use crate::agent::verify::{self, Depth, RunState, Verified, VerifyError};
use crate::agent::{best, evaluate, RunConfig, TrainedActor, Trainer};
use crate::experiment::{run_dir, ComparePlan, ExperimentError, RunSpec, PLAN_FILE};
use crate::report::{self, Machine, RunData, Summary, REPORT_FILE};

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

type Replayed = Result<Option<u64>, AuditError>;

/// Episodes replayed, and the actor files compared when the whole run was.
type ReplayedWhole = Result<Option<(u64, usize)>, AuditError>;

fn split(replayed: Option<(u64, usize)>) -> (Option<u64>, usize) {
    match replayed {
        Some((episodes, actors)) => (Some(episodes), actors),
        None => (None, 0),
    }
}

fn replay_and_retest(dir: &Path, verified: &Verified, checks: Checks) -> (ReplayedWhole, Replayed) {
    (
        replay_run(dir, verified, episodes_to_replay(verified, checks)),
        retest_run(dir, verified, checks.retest),
    )
}

/// The episodes a replay retrains: the first `checks.replay`, and on through the run's
/// `checks.replay_learning`-th episode that learned (all its episodes when fewer learned: a
/// run that ended within them, so a short one).
fn episodes_to_replay(verified: &Verified, checks: Checks) -> u64 {
    let Some(nth) = checks.replay_learning.checked_sub(1) else {
        return checks.replay;
    };
    let through = usize::try_from(nth)
        .ok()
        .and_then(|nth| verified.metrics.iter().filter(|r| r.learned()).nth(nth))
        .map_or(verified.state.checkpointed(), |row| row.episode);
    // At least one: a run with nothing trained yet is then replayed as far as it goes (0
    // episodes), as `--replay` replays it, not passed over.
    checks.replay.max(through).max(1)
}

/// How many of a run's first `replayed` episodes learned.
fn learning_within(verified: &Verified, replayed: Option<u64>) -> u64 {
    let replayed = replayed.unwrap_or(0);
    verified
        .metrics
        .iter()
        .filter(|r| r.episode <= replayed && r.learned())
        .count() as u64
}

/// Whether the actor a solved test names is kept in the run's folder (a published copy may
/// leave it out).
fn actor_kept(dir: &Path, best_actor: bool) -> bool {
    if best_actor {
        best::path(dir).is_file()
    } else {
        TrainedActor::final_is_kept(dir)
    }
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

fn replay_note(dir: &Path, config: &RunConfig) -> String {
    match &config.init_from {
        Some(init) => format!(
            "{}: not replayed: it starts from the networks of {}, which this folder does not keep",
            dir.display(),
            init.checkpoint
        ),
        None => format!(
            "{}: not replayed: trained on {}, and this walker runs {}",
            dir.display(),
            config.physics,
            crate::physics::backend_name()
        ),
    }
}

/// Retrains the first `episodes` episodes of the run in `dir` from its config.toml (in a
/// temporary folder) and compares metrics.csv and eval.csv with the run's, byte for byte;
/// a finished run replayed whole also has its final and best actors' files compared.
/// None when it cannot be replayed here: another physics backend, or initial networks
/// the folder does not keep.
fn replay_run(dir: &Path, verified: &Verified, episodes: u64) -> ReplayedWhole {
    let done = verified.state.checkpointed();
    if episodes == 0 {
        return Ok(None);
    }
    let episodes = episodes.min(done);
    if episodes == 0 {
        return Ok(Some((0, 0))); // planned: nothing trained to compare with
    }
    let whole = episodes == done && verified.state.is_complete();
    let mut config = verified.config.clone();
    if config.physics != crate::physics::backend_name() {
        return Ok(None);
    }
    let source = match &config.init_from {
        Some(init) => {
            let mut source = dir.join(&init.checkpoint);
            if crate::agent::checkpoint::locate(&source).is_none() {
                return Ok(None);
            }
            // `train --init-from` records the source's checkpoint folder; its run is above.
            if source.join("state.json").is_file() {
                if let Some(run) = source.parent() {
                    source = run.to_path_buf();
                }
            }
            Some(source)
        }
        None => None,
    };
    config.episodes = episodes;
    config.init_from = None;
    // Removed when dropped, also when the replay fails.
    let scratch_dir = tempfile::Builder::new()
        .prefix("walker-replay-")
        .tempdir()
        .map_err(|source| AuditError::Io {
            path: std::env::temp_dir(),
            source,
        })?;
    let scratch = scratch_dir.path();
    let replay = |e| AuditError::Replay {
        dir: dir.to_path_buf(),
        source: Box::new(e),
    };
    let result = (|| {
        let mut trainer =
            Trainer::create(scratch, config.clone(), false, source.as_deref()).map_err(replay)?;
        trainer
            .run(&AtomicBool::new(false), &mut |_| {})
            .map_err(replay)?;
        drop(trainer);
        use crate::agent::csv::{EvalRow, MetricsRow, Row};
        for name in [MetricsRow::FILE, EvalRow::FILE] {
            let (ours, theirs) = (scratch.join(name), dir.join(name));
            let read = |p: &Path| {
                fs::read_to_string(p).map_err(|source| AuditError::Io {
                    path: p.to_path_buf(),
                    source,
                })
            };
            let ours = read(&ours)?;
            let theirs = if theirs.is_file() {
                read(&theirs)?
            } else {
                String::new()
            };
            let n = ours.lines().count();
            let theirs_head: Vec<&str> = theirs.lines().take(n).collect();
            if let Some(k) = ours
                .lines()
                .zip(theirs_head.iter().copied().chain(std::iter::repeat("")))
                .position(|(a, b)| a != b)
            {
                return Err(VerifyError {
                    file: dir.join(name),
                    what: format!(
                        "line {}: retrained from config.toml it reads '{}', the file '{}'",
                        k + 1,
                        ours.lines().nth(k).unwrap_or(""),
                        theirs_head.get(k).copied().unwrap_or("")
                    ),
                }
                .into());
            }
        }
        let mut actors = 0;
        if whole {
            // The retrained run's actors against the run's: the strongest claim, that these
            // networks are what this config.toml trains.
            let pairs = [
                (
                    TrainedActor::final_path(scratch),
                    TrainedActor::final_path(dir),
                ),
                (Some(best::path(scratch)), Some(best::path(dir))),
            ];
            for (ours, theirs) in pairs {
                let (Some(ours), Some(theirs)) = (ours, theirs) else {
                    continue;
                };
                if !theirs.is_file() && !ours.is_file() {
                    continue;
                }
                let hash = |p: &Path| {
                    if p.is_file() {
                        crate::files::sha256_of(p).map_err(|source| AuditError::Io {
                            path: p.to_path_buf(),
                            source,
                        })
                    } else {
                        Ok("none".to_string())
                    }
                };
                let (a, b) = (hash(&ours)?, hash(&theirs)?);
                if a != b {
                    return Err(VerifyError {
                        file: theirs.clone(),
                        what: format!(
                            "retrained whole from config.toml, the run's actor has SHA-256 {a}, this file {b}"
                        ),
                    }
                    .into());
                }
                actors += 1;
            }
        }
        Ok(Some((episodes, actors)))
    })();
    result
}

/// Plays the first `episodes` episodes of each of the run's solved tests (`solved.json`
/// with its final actor, `solved-best.json` with its best-evaluation actor) again, on the
/// test's own courses, and compares the returns with the file's bit for bit: a return
/// edited by hand, or an actor swapped after its test, fails. Returns the episodes
/// compared per test (the fewest; 0 when the run has no solved test), None when the
/// physics differs or the folder does not keep the actor a test names.
fn retest_run(dir: &Path, verified: &Verified, episodes: u64) -> Result<Option<u64>, AuditError> {
    let config = &verified.config;
    if episodes == 0 || config.physics != crate::physics::backend_name() {
        return Ok(None);
    }
    let mut tested: Option<u64> = None;
    for (name, best_actor) in [
        (evaluate::SolvedFile::FINAL_FILE, false),
        (evaluate::SolvedFile::BEST_FILE, true),
    ] {
        let path = dir.join(name);
        if !path.is_file() {
            continue;
        }
        let file = verify::read_solved(&path)?;
        if !actor_kept(dir, best_actor) {
            return Ok(None); // nothing to play it with; the notes say so
        }
        let n = episodes.min(file.returns.len() as u64);
        let loaded = if best_actor {
            let actor = best::path(dir);
            TrainedActor::from_file(config.algo, &actor).map_err(|e| VerifyError {
                file: actor,
                what: e.to_string(),
            })
        } else {
            TrainedActor::final_of_run(dir, config.algo).map_err(|e| VerifyError {
                file: dir.to_path_buf(),
                what: format!("its final actor: {e}"),
            })
        };
        let mut actor = loaded?;
        let returns =
            evaluate::returns(&mut actor, config.hardcore, file.seed, n).map_err(|source| {
                AuditError::Retest {
                    dir: dir.to_path_buf(),
                    source,
                }
            })?;
        if let Some(k) =
            (0..n as usize).find(|&k| returns[k].to_bits() != file.returns[k].to_bits())
        {
            let whose = if best_actor {
                "the best-evaluation actor"
            } else {
                "the final actor"
            };
            return Err(VerifyError {
                file: path,
                what: format!(
                    "episode {} of the test (seed {}): {whose} returns {}, the file says {}",
                    k + 1,
                    file.seed,
                    returns[k],
                    file.returns[k]
                ),
            }
            .into());
        }
        tested = Some(tested.map_or(n, |t| t.min(n)));
    }
    Ok(Some(tested.unwrap_or(0)))
}

/// What a comparison's report was checked for.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReportCheck {
    /// Figures (numbers and flags) of summary.json, each equal to what the runs' files give;
    /// its text (labels, verdict, settings) was compared too.
    pub figures: usize,
    pub report: ReportText,
}

/// How report.md compared with the text the runs' files give.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ReportText {
    /// The same text, of this many lines.
    Same(usize),
    /// No report.md yet (a report interrupted after summary.json).
    NotWritten,
    /// summary.json lacks these fields (`missing`) that this walker writes: an older walker
    /// wrote it and its report.md, whose text cannot be rebuilt. Every figure both have was
    /// compared; `texts` are those that an older walker wrote otherwise (labels, prose).
    Older {
        missing: Vec<String>,
        texts: Vec<String>,
    },
}

/// Fields that walker added to summary.json after its first published comparisons: a
/// summary.json that lacks only these is an older walker's; one that lacks any other field
/// is refused.
const ADDED_LATER: [&str; 11] = [
    "against_the_dissertation",
    "best",
    "group",
    "kernel",
    "max_env_steps",
    "point",
    "pretrain_episodes",
    "pretraining",
    "probability_of_improvement",
    "solved_within",
    "test_iqm",
];

/// summary.json and report.md against what the runs' files give, whole: every figure to
/// the bit, every label, verdict and setting, no field extra, and report.md's text. Only the
/// machine that wrote them is taken from summary.json itself. A summary.json that lacks
/// fields this walker writes is an older walker's: said, and its report.md not compared.
fn summary(
    dir: &Path,
    plan: &ComparePlan,
    audited: &[RunAudit],
) -> Result<Option<ReportCheck>, AuditError> {
    let path = dir.join("summary.json");
    if !path.is_file() {
        return Ok(None);
    }
    // Bytes, not text: a summary.json that is not UTF-8 is bad input, its reason named.
    let bytes = fs::read(&path).map_err(|source| AuditError::Io {
        path: path.clone(),
        source,
    })?;
    let written: serde_json::Value = serde_json::from_slice(&bytes).map_err(|e| VerifyError {
        file: path.clone(),
        what: e.to_string(),
    })?;
    // Each run's data as its verification above read it.
    let load =
        |run: &RunSpec| -> Result<RunData, AuditError> {
            let verified = &audited
                .iter()
                .find(|a| a.name == run.label())
                .expect("every run of the plan was verified")
                .verified;
            let mut data = RunData::load(&run_dir(dir, run), run.algo, run.seed, verified)
                .map_err(|e| VerifyError {
                    file: run_dir(dir, run),
                    what: crate::one_line(&e),
                })?;
            data.group = run.group();
            Ok(data)
        };
    let runs = plan
        .measured_runs()
        .iter()
        .map(load)
        .collect::<Result<Vec<_>, _>>()?;
    let pretraining = if plan.pretrain_episodes > 0 {
        plan.measured_runs()
            .iter()
            .map(|r| load(&r.pretraining()))
            .collect::<Result<Vec<_>, _>>()?
    } else {
        Vec::new()
    };
    if runs.iter().any(|r| r.solved.is_none()) {
        return Err(VerifyError {
            file: path,
            what: "a run has no solved test (solved.json), so its figures cannot be checked".into(),
        }
        .into());
    }
    let mut rebuilt = Summary::build(plan, &runs, &pretraining);
    let machine = written.get("machine").cloned().ok_or_else(|| VerifyError {
        file: path.clone(),
        what: "no machine: not a comparison's summary".into(),
    })?;
    rebuilt.machine = serde_json::from_value::<Machine>(machine).map_err(|e| VerifyError {
        file: path.clone(),
        what: format!("machine: {e}"),
    })?;
    let mut walk = Walk::default();
    let rebuilt_value = serde_json::to_value(&rebuilt).expect("a summary serialises");
    compare(&written, &rebuilt_value, "", &mut walk).map_err(|what| VerifyError {
        file: path.clone(),
        what,
    })?;
    // Every group's solved-test figures at least: an emptied file says nothing.
    if walk.compared < 10 * plan.algos.len() {
        return Err(VerifyError {
            file: path,
            what: format!(
                "only {} figures to compare; not a comparison's summary",
                walk.compared
            ),
        }
        .into());
    }
    // Only fields added since can be missing, and only from an older walker's summary.
    let added_later = |path: &str| {
        let name = path.rsplit('.').next().unwrap_or(path);
        let name = name.split('[').next().unwrap_or(name);
        ADDED_LATER.contains(&name)
    };
    if let Some(gone) = walk.missing.iter().find(|p| !added_later(p)) {
        return Err(VerifyError {
            file: path,
            what: format!("{gone} is missing (the runs' files give it)"),
        }
        .into());
    }
    // This walker's summary: every text is the one the runs' files give.
    if walk.missing.is_empty() {
        if let Some(what) = walk.texts.first() {
            return Err(VerifyError {
                file: path,
                what: what.clone(),
            }
            .into());
        }
    }
    let report_path = dir.join(REPORT_FILE);
    let report = if !walk.missing.is_empty() {
        ReportText::Older {
            missing: walk.missing,
            texts: walk.texts,
        }
    } else if report_path.is_file() {
        let bytes = fs::read(&report_path).map_err(|source| AuditError::Io {
            path: report_path.clone(),
            source,
        })?;
        let text = String::from_utf8(bytes).map_err(|e| VerifyError {
            file: report_path.clone(),
            what: format!("not UTF-8: {e}"),
        })?;
        let expected = report::markdown(dir, plan, &rebuilt, &runs);
        if let Some(what) = first_difference(&text, &expected) {
            return Err(VerifyError {
                file: report_path,
                what,
            }
            .into());
        }
        ReportText::Same(text.lines().count())
    } else {
        ReportText::NotWritten
    };
    Ok(Some(ReportCheck {
        figures: walk.compared,
        report,
    }))
}

/// What [`compare`] counted on its way.
#[derive(Default)]
struct Walk {
    /// Figures compared.
    compared: usize,
    /// Fields the rebuilt summary has and the written one lacks, by path.
    missing: Vec<String>,
    /// Texts that differ, each said.
    texts: Vec<String>,
}

/// The first line where `written` is not `expected`, said with both (None: the same text).
fn first_difference(written: &str, expected: &str) -> Option<String> {
    if written == expected {
        return None;
    }
    let (mut a, mut b) = (written.lines(), expected.lines());
    for line in 1.. {
        match (a.next(), b.next()) {
            (Some(x), Some(y)) if x == y => continue,
            (Some(x), Some(y)) => {
                return Some(format!(
                    "line {line} is {x:?}, but the runs' files give {y:?}"
                ))
            }
            (Some(x), None) => {
                return Some(format!(
                    "line {line} is {x:?}, past the end of what the runs' files give"
                ))
            }
            (None, Some(y)) => {
                return Some(format!(
                    "ends at line {line}, where the runs' files give {y:?}"
                ))
            }
            (None, None) => break,
        }
    }
    Some("differs from what the runs' files give in its line endings".into())
}

/// Walks both values; Err names the first figure that differs, or a field the written one
/// has and the rebuilt one does not; texts that differ and fields missing are collected in
/// `walk`, judged by the caller.
fn compare(
    written: &serde_json::Value,
    rebuilt: &serde_json::Value,
    at: &str,
    walk: &mut Walk,
) -> Result<(), String> {
    use serde_json::Value;
    match (written, rebuilt) {
        (Value::Object(a), Value::Object(b)) => {
            let name = |k: &str| format!("{at}.{k}").trim_start_matches('.').to_string();
            for (k, va) in a {
                match b.get(k) {
                    Some(vb) => compare(va, vb, &format!("{at}.{k}"), walk)?,
                    // A field the runs' files do not give (renamed or invented).
                    None => {
                        return Err(format!(
                            "{} is {va}, a field the runs' files do not give",
                            name(k)
                        ))
                    }
                }
            }
            walk.missing
                .extend(b.keys().filter(|k| !a.contains_key(*k)).map(|k| name(k)));
            Ok(())
        }
        (Value::Array(a), Value::Array(b)) => {
            if a.len() != b.len() {
                return Err(format!(
                    "{} has {} entries, the runs' files give {}",
                    at.trim_start_matches('.'),
                    a.len(),
                    b.len()
                ));
            }
            for (k, (va, vb)) in a.iter().zip(b).enumerate() {
                compare(va, vb, &format!("{at}[{k}]"), walk)?;
            }
            Ok(())
        }
        // Texts are the runs' too, but an older walker wrote some differently: kept, and
        // judged once the walk knows whether this is an older walker's summary.
        (Value::String(x), Value::String(y)) => {
            let at = at.trim_start_matches('.');
            match first_difference(x, y) {
                None => {}
                // A settings text: its first line that differs.
                Some(line) if x.contains('\n') || y.contains('\n') => {
                    walk.texts.push(format!("{at}: {line}"))
                }
                Some(_) => walk
                    .texts
                    .push(format!("{at} is {x:?}, but the runs' files give {y:?}")),
            }
            Ok(())
        }
        (a, b) => {
            walk.compared += 1;
            let same = match (a.as_f64(), b.as_f64()) {
                (Some(x), Some(y)) => x.to_bits() == y.to_bits(),
                _ => a == b,
            };
            if same {
                Ok(())
            } else {
                Err(format!(
                    "{} is {a}, but the runs' files give {b}",
                    at.trim_start_matches('.')
                ))
            }
        }
    }
}
