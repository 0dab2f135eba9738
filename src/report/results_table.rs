//! The README's answer: per published comparison (one per preset), each algorithm's
//! solved-test IQM with its interval, seeds solved, the best-evaluation actors' figures, the
//! env steps its runs took and P(TD3 > DDPG); then the dissertation's own figures beside every
//! comparison's. Read from each folder's `summary.json` (which `walker verify` rebuilds from the
//! runs' files), so the README cannot drift from the results: `walker table` prints it, and a
//! test compares it with the README's copy.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::dissertation::{Figure, Measured};
use super::selection::BestOverSeeds;
use super::statistics::Estimate;

#[derive(Debug, thiserror::Error)]
pub enum TableError {
    #[error("{}: {source}", path.display())]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{}: not a comparison's summary.json: {source}", path.display())]
    Parse {
        path: PathBuf,
        source: serde_json::Error,
    },
    #[error("{}: {what}", path.display())]
    Unusable { path: PathBuf, what: String },
}

/// The part of summary.json the table shows (serde skips the rest).
#[derive(Debug, Deserialize)]
struct Digest {
    episodes: u64,
    /// Absent from summaries written before walker recorded it: no bound.
    #[serde(default)]
    max_env_steps: u64,
    seeds: Vec<u64>,
    preset: String,
    hardcore: bool,
    algos: Vec<GroupDigest>,
    against_the_dissertation: Vec<Figure>,
    probability_of_improvement: Option<(String, Estimate)>,
    pretrain_episodes: u64,
}

#[derive(Debug, Deserialize)]
struct GroupDigest {
    group: String,
    seeds: Vec<SeedDigest>,
    test_iqm: Option<Estimate>,
    solved_seeds: usize,
    best: Option<BestOverSeeds>,
}

#[derive(Debug, Deserialize)]
struct SeedDigest {
    env_steps: u64,
}

/// One published comparison: where the README links it, and what its summary.json says.
struct Study {
    link: String,
    digest: Digest,
}

fn read(dir: &Path, link: &str) -> Result<Study, TableError> {
    let path = dir.join("summary.json");
    let bytes = std::fs::read(&path).map_err(|source| TableError::Read {
        path: path.clone(),
        source,
    })?;
    let digest: Digest = serde_json::from_slice(&bytes).map_err(|source| TableError::Parse {
        path: path.clone(),
        source,
    })?;
    if digest.algos.is_empty() {
        return Err(TableError::Unusable {
            path,
            what: "no algorithm in it".into(),
        });
    }
    Ok(Study {
        link: link.to_string(),
        digest,
    })
}

/// `12345` as `12,345`.
fn thousands(n: u64) -> String {
    let digits = n.to_string();
    let mut out = String::new();
    for (i, c) in digits.chars().enumerate() {
        if i > 0 && (digits.len() - i).is_multiple_of(3) {
            out.push(',');
        }
        out.push(c);
    }
    out
}

fn estimate(e: Option<&Estimate>, digits: usize) -> String {
    match e {
        Some(Estimate {
            value,
            ci95: Some((lo, hi)),
            ..
        }) => format!("{value:.digits$} [{lo:.digits$}, {hi:.digits$}]"),
        Some(Estimate { value, .. }) => format!("{value:.digits$} (one seed)"),
        None => "-".into(),
    }
}

fn env_steps(seeds: &[SeedDigest]) -> String {
    let steps: Vec<u64> = seeds.iter().map(|s| s.env_steps).collect();
    let (Some(&min), Some(&max)) = (steps.iter().min(), steps.iter().max()) else {
        return "-".into();
    };
    let mean = steps.iter().sum::<u64>() as f64 / steps.len() as f64;
    format!(
        "{} ({}-{})",
        thousands(mean.round() as u64),
        thousands(min),
        thousands(max)
    )
}

fn study_table(out: &mut String, study: &Study) {
    let d = &study.digest;
    let protocol = if d.pretrain_episodes > 0 {
        format!(
            "{} pretraining episodes, then {} measured",
            d.pretrain_episodes, d.episodes
        )
    } else {
        if d.max_env_steps > 0 {
            format!(
                "{} env steps each from scratch (at most {} episodes)",
                thousands(d.max_env_steps),
                d.episodes
            )
        } else {
            format!("{} episodes each from scratch", d.episodes)
        }
    };
    let course = if d.hardcore { ", hardcore" } else { "" };
    let _ = writeln!(
        out,
        "**`{}` preset**, {} seeds, {protocol}{course} ([report]({}/report.md)):\n",
        d.preset,
        d.seeds.len(),
        study.link
    );
    out.push_str(
        "| | solved test: IQM [95% CI] | seeds solved | best-evaluation actor: IQM [95% CI] | its seeds solved | env steps per run (measured phase): mean (min-max) |\n\
         |---|---|---|---|---|---|\n",
    );
    for g in &d.algos {
        let n = g.seeds.len();
        let (best, best_solved) = match &g.best {
            Some(b) => (
                estimate(b.test_iqm.as_ref(), 1),
                format!("{} / {n}", b.solved_seeds),
            ),
            None => ("- (none kept)".into(), "-".into()),
        };
        let _ = writeln!(
            out,
            "| {} | {} | {} / {n} | {best} | {best_solved} | {} |",
            g.group,
            estimate(g.test_iqm.as_ref(), 1),
            g.solved_seeds,
            env_steps(&g.seeds)
        );
    }
    if let Some((what, p)) = &d.probability_of_improvement {
        let meaning = match what.split_once(" > ") {
            Some((a, b)) => {
                format!("the chance that a {a} seed's solved-test score beats a {b} seed's")
            }
            None => "in the solved test".to_string(),
        };
        let _ = writeln!(
            out,
            "\nP({what}) = {} (95% CI): {meaning}.",
            estimate(Some(p), 2)
        );
    }
    out.push('\n');
}

fn measured(figure: Option<&Figure>) -> String {
    match figure.map(|f| &f.measured) {
        Some(Measured::Value { text, .. }) => text.clone(),
        Some(Measured::NotMeasured { why }) => format!("not measured: {why}"),
        None => "-".into(),
    }
}

/// The dissertation's figures, a row each, with every study's measurement beside them.
fn dissertation_table(out: &mut String, studies: &[Study]) {
    let mut rows: Vec<(String, String)> = Vec::new();
    for s in studies {
        for f in &s.digest.against_the_dissertation {
            let key = (f.algo.clone(), f.dissertation.clone());
            if !rows.contains(&key) {
                rows.push(key);
            }
        }
    }
    if rows.is_empty() {
        return;
    }
    out.push_str("Against the dissertation's own figures (each report says how every figure is measured):\n\n| | the dissertation |");
    for s in studies {
        let _ = write!(
            out,
            " [`{}` preset]({}/report.md) |",
            s.digest.preset, s.link
        );
    }
    out.push_str("\n|---|---|");
    for _ in studies {
        out.push_str("---|");
    }
    out.push('\n');
    for (algo, text) in &rows {
        let who = match algo.as_str() {
            "all" => "the study".to_string(),
            a => a.to_uppercase(),
        };
        let _ = write!(out, "| {who} | {text} |");
        for s in studies {
            let f = s
                .digest
                .against_the_dissertation
                .iter()
                .find(|f| &f.algo == algo && &f.dissertation == text);
            let _ = write!(out, " {} |", measured(f));
        }
        out.push('\n');
    }
}

/// The README's results table for these published comparisons (`dir`, as the README links
/// it), in this order.
pub fn markdown(folders: &[(PathBuf, String)]) -> Result<String, TableError> {
    let studies = folders
        .iter()
        .map(|(dir, link)| read(dir, link))
        .collect::<Result<Vec<_>, _>>()?;
    let mut out = String::new();
    for s in &studies {
        study_table(&mut out, s);
    }
    dissertation_table(&mut out, &studies);
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thousands_groups_digits_from_the_right() {
        assert_eq!(thousands(0), "0");
        assert_eq!(thousands(999), "999");
        assert_eq!(thousands(1000), "1,000");
        assert_eq!(thousands(329775), "329,775");
        assert_eq!(thousands(1234567), "1,234,567");
    }

    #[test]
    fn a_published_summary_gives_its_groups_figures() {
        let dir =
            Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/results/compare-corrected-5seeds");
        let text = markdown(&[(dir, "x".into())]).unwrap();
        // The folder's report.md gives these, from the same summary; env steps are the mean
        // and range of the five DDPG runs' 91,640, 249,231, 61,258, 71,891 and 186,838.
        assert!(text.contains("| DDPG | -97.7 [-122.4, -82.3] | 0 / 5 | -97.3 [-103.6, -68.2] | 0 / 5 | 132,172 (61,258-249,231) |"), "{text}");
        assert!(text.contains("| TD3 | 246.2 [161.7, 296.8] | 1 / 5 | 282.3 [252.4, 297.0] | 1 / 5 | 301,465 (201,127-343,447) |"), "{text}");
        assert!(text.contains("P(TD3 > DDPG) = 1.00 [1.00, 1.00]"), "{text}");
        assert!(text.contains("| DDPG | a score of about -100 after 200 episodes | -114.8 +- 6.5 (5 of 5 seeds) |"), "{text}");
        assert!(
            text.contains("not measured: these runs trained from scratch"),
            "{text}"
        );
    }

    #[test]
    fn a_study_bounded_in_env_steps_is_headed_by_them() {
        let dir =
            Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/results/compare-tuned-5seeds");
        let text = markdown(&[(dir, "x".into())]).unwrap();
        assert!(
            text.contains("5 seeds, 200,000 env steps each from scratch (at most 5000 episodes)"),
            "{text}"
        );
        // A summary from before the bound was recorded reads as unbounded.
        let dir =
            Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/results/compare-corrected-5seeds");
        let text = markdown(&[(dir, "x".into())]).unwrap();
        assert!(text.contains("500 episodes each from scratch"), "{text}");
    }

    #[test]
    fn a_folder_without_a_summary_is_named() {
        let err = markdown(&[(PathBuf::from("/nonexistent/walker"), "x".into())]).unwrap_err();
        assert!(
            err.to_string().contains("/nonexistent/walker/summary.json"),
            "{err}"
        );
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("summary.json"), "{\"episodes\": 1}").unwrap();
        let err = markdown(&[(dir.path().into(), "x".into())]).unwrap_err();
        assert!(matches!(err, TableError::Parse { .. }), "{err}");
    }
}
