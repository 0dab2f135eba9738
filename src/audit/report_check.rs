//! A comparison's summary.json and report.md rebuilt from its runs' files and compared with
//! the written ones.

use std::fs;
use std::path::Path;

use crate::agent::verify::VerifyError;
use crate::experiment::{run_dir, ComparePlan, RunSpec};
use crate::report::{self, Machine, RunData, Summary, REPORT_FILE};

use super::{AuditError, RunAudit};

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
pub(super) fn summary(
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
