//! A finished run as the report reads it: its CSV files, config and solved test.

use std::fs;
use std::path::{Path, PathBuf};

use anyhow::{anyhow, Context, Result};

use crate::agent::evaluate::{self, Summary};
use crate::agent::{Algo, RunConfig, TrainedActor};

/// Episodes in a rolling-100 window.
pub const FULL_WINDOW: u64 = 100;

#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeRow {
    pub episode: u64,
    pub env_steps: u64,
    pub ret: f64,
    pub length: u64,
    pub mean_10: f64,
    pub mean_100: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct EvalRow {
    pub episode: u64,
    pub env_steps: u64,
    pub mean: f64,
    pub std: f64,
}

#[derive(Debug, Clone)]
pub struct RunData {
    pub dir: PathBuf,
    pub algo: Algo,
    pub seed: u64,
    pub hardcore: bool,
    pub config: RunConfig,
    pub episodes: Vec<EpisodeRow>,
    pub evals: Vec<EvalRow>,
    pub wall_seconds: f64,
    pub updates: u64,
    pub solved: Option<Summary>,
}

fn rows(path: &Path) -> Result<Vec<Vec<String>>> {
    let text = fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    Ok(text
        .lines()
        .skip(1)
        .filter(|l| !l.trim().is_empty())
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect())
}

fn num<T: std::str::FromStr>(path: &Path, row: &[String], i: usize) -> Result<T> {
    row.get(i).and_then(|v| v.parse().ok()).ok_or_else(|| {
        anyhow!(
            "{}: bad value in column {} of row {:?}",
            path.display(),
            i + 1,
            row
        )
    })
}

impl RunData {
    pub fn load(dir: &Path, algo: Algo, seed: u64) -> Result<RunData> {
        let config_path = dir.join("config.toml");
        let text = fs::read_to_string(&config_path)
            .with_context(|| format!("reading {}", config_path.display()))?;
        let config = RunConfig::from_toml(&text, &config_path.display().to_string())?;
        let metrics = dir.join("metrics.csv");
        let episodes = rows(&metrics)?
            .iter()
            .map(|r| {
                Ok(EpisodeRow {
                    episode: num(&metrics, r, 0)?,
                    env_steps: num(&metrics, r, 1)?,
                    ret: num(&metrics, r, 2)?,
                    length: num(&metrics, r, 3)?,
                    mean_10: num(&metrics, r, 4)?,
                    mean_100: num(&metrics, r, 5)?,
                })
            })
            .collect::<Result<Vec<_>>>()?;
        let eval_path = dir.join("eval.csv");
        let evals = if eval_path.is_file() {
            rows(&eval_path)?
                .iter()
                .map(|r| {
                    Ok(EvalRow {
                        episode: num(&eval_path, r, 0)?,
                        env_steps: num(&eval_path, r, 1)?,
                        mean: num(&eval_path, r, 2)?,
                        std: num(&eval_path, r, 3)?,
                    })
                })
                .collect::<Result<Vec<_>>>()?
        } else {
            Vec::new()
        };
        let timing = dir.join("timing.csv");
        let wall_seconds = rows(&timing)?
            .last()
            .map(|r| num(&timing, r, 1))
            .transpose()?
            .unwrap_or(0.0);
        let state = crate::agent::checkpoint::locate(dir)
            .map(|c| crate::agent::checkpoint::read_state(&c))
            .transpose()?;
        let solved_path = dir.join("solved.json");
        let solved = if solved_path.is_file() {
            let text = fs::read_to_string(&solved_path)?;
            let v: serde_json::Value = serde_json::from_str(&text)
                .with_context(|| format!("reading {}", solved_path.display()))?;
            Some(Summary {
                mean: v["mean"].as_f64().unwrap_or(f64::NAN),
                std: v["std"].as_f64().unwrap_or(f64::NAN),
                min: v["min"].as_f64().unwrap_or(f64::NAN),
                max: v["max"].as_f64().unwrap_or(f64::NAN),
                episodes: v["episodes"].as_u64().unwrap_or(0),
                solved: v["solved"].as_bool().unwrap_or(false),
            })
        } else {
            None
        };
        Ok(RunData {
            dir: dir.to_path_buf(),
            algo,
            seed,
            hardcore: config.hardcore,
            config,
            episodes,
            evals,
            wall_seconds,
            updates: state.map_or(0, |s| s.updates),
            solved,
        })
    }

    pub fn solved_mean(&self) -> f64 {
        self.solved.map_or(f64::NEG_INFINITY, |s| s.mean)
    }

    pub fn env_steps(&self) -> u64 {
        self.episodes.last().map_or(0, |e| e.env_steps)
    }

    /// The first episode (and env steps) at which the rolling-100 mean reached `threshold`;
    /// a mean counts once 100 episodes exist (earlier ones average fewer).
    pub fn first_reaching(&self, threshold: f64) -> Option<(u64, u64)> {
        self.full_windows()
            .find(|e| e.mean_100 >= threshold)
            .map(|e| (e.episode, e.env_steps))
    }

    /// The best rolling-100 mean over full windows (the best partial one before episode 100).
    pub fn best_mean_100(&self) -> f64 {
        let best = self
            .full_windows()
            .map(|e| e.mean_100)
            .fold(f64::NEG_INFINITY, f64::max);
        if best.is_finite() {
            best
        } else {
            self.episodes
                .iter()
                .map(|e| e.mean_100)
                .fold(f64::NEG_INFINITY, f64::max)
        }
    }

    /// Rows whose rolling-100 mean covers a full window of 100 episodes.
    fn full_windows(&self) -> impl Iterator<Item = &EpisodeRow> {
        self.episodes.iter().filter(|e| e.episode >= FULL_WINDOW)
    }
}

/// The solved test of a run's final actor, cached in `DIR/solved.json`.
pub fn solved_test(dir: &Path, hardcore: bool, seed: u64, episodes: u64) -> Result<Summary> {
    let (mut actor, _) =
        TrainedActor::from_checkpoint(dir).map_err(|e| anyhow!("{}: {e}", dir.display()))?;
    let returns = evaluate::returns(&mut actor, hardcore, seed, episodes)?;
    let summary = evaluate::summarize(&returns);
    let mut value = serde_json::to_value(summary)?;
    value["seed"] = serde_json::json!(seed);
    value["returns"] = serde_json::json!(returns);
    fs::write(
        dir.join("solved.json"),
        serde_json::to_string_pretty(&value)? + "\n",
    )?;
    Ok(summary)
}
