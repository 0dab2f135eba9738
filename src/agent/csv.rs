//! A run folder's three CSV files, each row type beside its header, its writer and its
//! reader: `metrics.csv` (one row per episode), `eval.csv` (one per periodic evaluation) and
//! `timing.csv` (the wall clock per episode). The trainer writes them through [`append`];
//! resume, verify, `--status` and the report read them through [`read_lines`] or [`read`],
//! so a column is named, written and parsed in this file only.
//!
//! Readers ask for the writer's header exactly: every walker that published a folder wrote
//! the same three headers, so a different one is a file walker did not write.

use std::fmt::Write as _;
use std::fs;
use std::io::{self, Write as _};
use std::path::{Path, PathBuf};

use crate::files::write_atomic;

/// A row of one of the run folder's CSV files.
pub trait Row: Sized {
    /// The file's name in the run folder.
    const FILE: &'static str;
    /// Its first line, the columns' names.
    const HEADER: &'static str;
    /// The row as the file holds it, without the newline.
    fn line(&self) -> String;
    /// The row of a line's fields (as many as the header has), or why they are not one.
    fn from_fields(fields: &[&str]) -> Result<Self, String>;
}

/// One episode of training (`metrics.csv`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MetricsRow {
    /// 1, 2, ...
    pub episode: u64,
    /// Env steps after this episode, all episodes together.
    pub env_steps: u64,
    /// The episode's undiscounted return (the env's rewards, not the stored ones).
    pub ret: f64,
    pub length: u64,
    /// Means of the last 10 and 100 returns (of all, when fewer).
    pub mean_10: f64,
    pub mean_100: f64,
    /// Means over the episode's updates; none before the first update (or actor update).
    pub critic_loss: Option<f64>,
    pub mean_q: Option<f64>,
    pub actor_loss: Option<f64>,
}

impl MetricsRow {
    /// Whether the networks learned in this episode (its updates' losses are recorded): what
    /// tells a run's first, random episodes (the warm-up before `learning_starts`) from the
    /// rest.
    pub fn learned(&self) -> bool {
        self.critic_loss.is_some()
    }
}

/// One periodic evaluation of the deterministic actor (`eval.csv`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EvalRow {
    /// The episode of training after which it ran, and the env steps then.
    pub episode: u64,
    pub env_steps: u64,
    pub mean: f64,
    pub std: f64,
    pub min: f64,
    pub max: f64,
    /// Evaluation episodes played.
    pub episodes: u64,
}

/// One episode's wall clock (`timing.csv`): not deterministic, so never compared.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimingRow {
    pub episode: u64,
    /// Seconds of training so far, resumed sessions together.
    pub wall_seconds: f64,
    pub episode_seconds: f64,
    pub env_steps_per_s: f64,
    pub updates_per_s: f64,
}

/// The mean of the last `n` values (of all, when fewer): metrics.csv's `mean_10` and
/// `mean_100`, and the stop rule.
pub fn mean_last(values: &[f64], n: usize) -> f64 {
    let tail = &values[values.len().saturating_sub(n)..];
    if tail.is_empty() {
        0.0
    } else {
        tail.iter().sum::<f64>() / tail.len() as f64
    }
}

fn count(field: &str) -> Result<u64, String> {
    field
        .parse()
        .map_err(|_| format!("'{field}' is not a count"))
}

fn number(field: &str, what: &str) -> Result<f64, String> {
    field
        .parse()
        .map_err(|_| format!("'{field}' is not {what}"))
}

/// An empty field is "none" (no update yet in that episode).
fn optional(field: &str, what: &str) -> Result<Option<f64>, String> {
    if field.is_empty() {
        Ok(None)
    } else {
        number(field, what).map(Some)
    }
}

fn fmt_optional(v: Option<f64>) -> String {
    v.map(|v| format!("{v}")).unwrap_or_default()
}

impl Row for MetricsRow {
    const FILE: &'static str = "metrics.csv";
    const HEADER: &'static str =
        "episode,env_steps,return,length,mean_10,mean_100,critic_loss,mean_q,actor_loss";

    fn line(&self) -> String {
        format!(
            "{},{},{},{},{},{},{},{},{}",
            self.episode,
            self.env_steps,
            self.ret,
            self.length,
            self.mean_10,
            self.mean_100,
            fmt_optional(self.critic_loss),
            fmt_optional(self.mean_q),
            fmt_optional(self.actor_loss),
        )
    }

    fn from_fields(f: &[&str]) -> Result<Self, String> {
        let ret = number(f[2], "a return")?;
        if !ret.is_finite() {
            return Err(format!("return '{}' is not finite", f[2]));
        }
        Ok(MetricsRow {
            episode: count(f[0])?,
            env_steps: count(f[1])?,
            ret,
            length: count(f[3])?,
            mean_10: number(f[4], "a mean")?,
            mean_100: number(f[5], "a mean")?,
            critic_loss: optional(f[6], "a loss")?,
            mean_q: optional(f[7], "a mean Q")?,
            actor_loss: optional(f[8], "a loss")?,
        })
    }
}

impl Row for EvalRow {
    const FILE: &'static str = "eval.csv";
    const HEADER: &'static str = "episode,env_steps,mean,std,min,max,episodes";

    fn line(&self) -> String {
        format!(
            "{},{},{},{},{},{},{}",
            self.episode, self.env_steps, self.mean, self.std, self.min, self.max, self.episodes
        )
    }

    fn from_fields(f: &[&str]) -> Result<Self, String> {
        Ok(EvalRow {
            episode: count(f[0])?,
            env_steps: count(f[1])?,
            mean: number(f[2], "a mean")?,
            std: number(f[3], "a standard deviation")?,
            min: number(f[4], "a return")?,
            max: number(f[5], "a return")?,
            episodes: count(f[6])?,
        })
    }
}

impl Row for TimingRow {
    const FILE: &'static str = "timing.csv";
    const HEADER: &'static str =
        "episode,wall_seconds,episode_seconds,env_steps_per_s,updates_per_s";

    /// Milliseconds and tenths: enough for a clock that differs between runs anyway.
    fn line(&self) -> String {
        format!(
            "{},{:.3},{:.3},{:.1},{:.1}",
            self.episode,
            self.wall_seconds,
            self.episode_seconds,
            self.env_steps_per_s,
            self.updates_per_s
        )
    }

    fn from_fields(f: &[&str]) -> Result<Self, String> {
        Ok(TimingRow {
            episode: count(f[0])?,
            wall_seconds: number(f[1], "seconds")?,
            episode_seconds: number(f[2], "seconds")?,
            env_steps_per_s: number(f[3], "a rate")?,
            updates_per_s: number(f[4], "a rate")?,
        })
    }
}

/// Why a CSV file of a run folder could not be read. The row-level reasons are in
/// [`Line::row`], for each caller to judge (a live run's last row may be half-written).
#[derive(Debug, thiserror::Error)]
pub enum CsvError {
    #[error("{}: cannot read it: {source}", path.display())]
    Io { path: PathBuf, source: io::Error },
    #[error("{}: the header is not '{expected}'", path.display())]
    Header {
        path: PathBuf,
        expected: &'static str,
    },
    #[error("{}: line {line}: {why}", path.display())]
    Row {
        path: PathBuf,
        line: usize,
        why: String,
    },
}

impl CsvError {
    /// The file it is about.
    pub fn path(&self) -> &Path {
        match self {
            CsvError::Io { path, .. }
            | CsvError::Header { path, .. }
            | CsvError::Row { path, .. } => path,
        }
    }

    /// What is wrong, without the file's name (for errors that name it themselves).
    pub fn what(&self) -> String {
        match self {
            CsvError::Io { source, .. } => format!("cannot read it: {source}"),
            CsvError::Header { expected, .. } => format!("the header is not '{expected}'"),
            CsvError::Row { line, why, .. } => format!("line {line}: {why}"),
        }
    }
}

/// One line after the header, as read.
#[derive(Debug, Clone)]
pub struct Line<R> {
    /// Its line number in the file (the header is line 1).
    pub number: usize,
    /// The line as the file holds it, without the newline.
    pub text: String,
    /// Its row, or why it is not one.
    pub row: Result<R, String>,
}

/// Where file `R` of the run in `dir` is.
pub fn path<R: Row>(dir: &Path) -> PathBuf {
    dir.join(R::FILE)
}

fn parse<R: Row>(text: &str) -> Result<R, String> {
    let fields: Vec<&str> = text.split(',').collect();
    let width = R::HEADER.split(',').count();
    if fields.len() != width {
        return Err(format!("{} fields, the header has {width}", fields.len()));
    }
    R::from_fields(&fields)
}

/// Every line of file `R` after its header, each parsed; the header must be the writer's.
pub fn read_lines<R: Row>(dir: &Path) -> Result<Vec<Line<R>>, CsvError> {
    let path = path::<R>(dir);
    let text = fs::read_to_string(&path).map_err(|source| CsvError::Io {
        path: path.clone(),
        source,
    })?;
    let mut lines = text.lines();
    if lines.next() != Some(R::HEADER) {
        return Err(CsvError::Header {
            path,
            expected: R::HEADER,
        });
    }
    Ok(lines
        .enumerate()
        .map(|(i, text)| Line {
            number: i + 2,
            text: text.to_string(),
            row: parse(text),
        })
        .collect())
}

/// Every row of file `R`, which must all be rows (a finished run's file).
pub fn read<R: Row>(dir: &Path) -> Result<Vec<R>, CsvError> {
    read_lines::<R>(dir)?
        .into_iter()
        .map(|l| {
            l.row.map_err(|why| CsvError::Row {
                path: path::<R>(dir),
                line: l.number,
                why,
            })
        })
        .collect()
}

/// Lines file `R` holds after its header (0 without the file), without parsing them: a live
/// run's count, rows past its checkpoint included.
pub fn lines_written<R: Row>(dir: &Path) -> u64 {
    fs::read_to_string(path::<R>(dir))
        .map(|t| t.lines().skip(1).filter(|l| !l.trim().is_empty()).count() as u64)
        .unwrap_or(0)
}

/// Starts file `R` with its header alone.
pub fn start<R: Row>(dir: &Path) -> io::Result<()> {
    rewrite::<R>(dir, std::iter::empty::<&str>())
}

/// Writes file `R` anew (aside, then renamed): its header, then `lines` as they are.
pub fn rewrite<'a, R: Row>(dir: &Path, lines: impl IntoIterator<Item = &'a str>) -> io::Result<()> {
    let mut text = format!("{}\n", R::HEADER);
    for line in lines {
        let _ = writeln!(text, "{line}");
    }
    write_atomic(&path::<R>(dir), text.as_bytes())
}

/// Appends `row` to its file in `dir`.
pub fn append<R: Row>(dir: &Path, row: &R) -> io::Result<()> {
    let mut f = fs::OpenOptions::new()
        .append(true)
        .create(true)
        .open(path::<R>(dir))?;
    let mut line = row.line();
    line.push('\n');
    f.write_all(line.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_row_reads_back_as_written() {
        let dir = tempfile::tempdir().unwrap();
        let m = MetricsRow {
            episode: 1,
            env_steps: 81,
            ret: -107.19655422837835,
            length: 81,
            mean_10: -107.19655422837835,
            mean_100: 0.1 + 0.2,
            critic_loss: None,
            mean_q: Some(-7.5e-12),
            actor_loss: None,
        };
        let e = EvalRow {
            episode: 20,
            env_steps: 10617,
            mean: -112.1,
            std: 0.125,
            min: -112.39,
            max: -111.88,
            episodes: 20,
        };
        let t = TimingRow {
            episode: 1,
            wall_seconds: 0.25,
            episode_seconds: 0.125,
            env_steps_per_s: 648.0,
            updates_per_s: 0.0,
        };
        start::<MetricsRow>(dir.path()).unwrap();
        append(dir.path(), &m).unwrap();
        start::<EvalRow>(dir.path()).unwrap();
        append(dir.path(), &e).unwrap();
        start::<TimingRow>(dir.path()).unwrap();
        append(dir.path(), &t).unwrap();
        assert_eq!(read::<MetricsRow>(dir.path()).unwrap(), vec![m]);
        assert_eq!(read::<EvalRow>(dir.path()).unwrap(), vec![e]);
        assert_eq!(read::<TimingRow>(dir.path()).unwrap(), vec![t]);
        assert_eq!(
            fs::read_to_string(dir.path().join("metrics.csv")).unwrap(),
            format!("{}\n1,81,-107.19655422837835,81,-107.19655422837835,0.30000000000000004,,-0.0000000000075,\n", MetricsRow::HEADER)
        );
        assert_eq!(lines_written::<MetricsRow>(dir.path()), 1);
    }

    #[test]
    fn a_bad_line_is_named_and_a_foreign_header_refused() {
        let dir = tempfile::tempdir().unwrap();
        fs::write(
            dir.path().join("eval.csv"),
            format!("{}\n1,2,3,4,5,6,7\n1,2,x,4,5,6,7\n1,2\n", EvalRow::HEADER),
        )
        .unwrap();
        let lines = read_lines::<EvalRow>(dir.path()).unwrap();
        assert!(lines[0].row.is_ok());
        assert_eq!(lines[1].row.as_ref().unwrap_err(), "'x' is not a mean");
        assert_eq!(
            lines[2].row.as_ref().unwrap_err(),
            "2 fields, the header has 7"
        );
        let err = read::<EvalRow>(dir.path()).unwrap_err();
        assert_eq!(err.what(), "line 3: 'x' is not a mean");
        fs::write(dir.path().join("eval.csv"), "episode,mean\n").unwrap();
        assert!(matches!(
            read_lines::<EvalRow>(dir.path()),
            Err(CsvError::Header { .. })
        ));
        assert!(matches!(
            read_lines::<TimingRow>(dir.path()),
            Err(CsvError::Io { .. })
        ));
    }
}
