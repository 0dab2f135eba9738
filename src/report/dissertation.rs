//! "Against the dissertation": each figure the study reports (SPEC section 3) beside what a
//! comparison measured, with the protocol behind each; a figure the comparison's protocol
//! cannot measure says so instead of being left out.

use serde::{Deserialize, Serialize};

use super::data::RunData;
use crate::agent::algorithms::{AfterPretraining, StudyClaims};
use crate::agent::Algo;
use crate::stats::mean_std;

/// The study's pretraining phase (episodes) before the 500 it reports on.
const PRETRAIN_EPISODES: u64 = 1500;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Figure {
    /// `ddpg`, `td3`, or `all` for the study as a whole.
    pub algo: String,
    /// What the dissertation says, in its words' sense.
    pub dissertation: String,
    /// How the comparison's number is taken.
    pub protocol: String,
    /// The number, or why there is none.
    pub measured: Measured,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Measured {
    /// Mean over the seeds that have it (and their spread), `seeds` of `runs`.
    Value {
        mean: f64,
        std: f64,
        seeds: usize,
        runs: usize,
        text: String,
    },
    NotMeasured {
        why: String,
    },
}

fn value(values: &[f64], runs: usize, unit: &str) -> Measured {
    if values.is_empty() {
        return Measured::NotMeasured {
            why: format!("none of the {runs} runs got there"),
        };
    }
    let (mean, std) = mean_std(values);
    let text = if values.len() > 1 {
        format!(
            "{mean:.1}{unit} +- {std:.1} ({} of {runs} seeds)",
            values.len()
        )
    } else {
        format!("{mean:.1}{unit} ({} of {runs} seeds)", values.len())
    };
    Measured::Value {
        mean,
        std: if values.len() > 1 { std } else { 0.0 },
        seeds: values.len(),
        runs,
        text,
    }
}

/// The rolling-100 mean at `episode` (the mean of episodes `episode - 99 ..= episode`).
fn mean_100_at(run: &RunData, episode: u64) -> Option<f64> {
    run.episodes
        .iter()
        .find(|e| e.episode == episode)
        .map(|e| e.mean_100)
}

/// Whether a run's networks came from another run's final checkpoint (`walker train
/// --init-from`), as the study's second phase did.
fn pretrained(run: &RunData) -> bool {
    run.config.init_from.is_some()
}

fn early_score(algo: Algo, episode: u64, runs: &[&RunData]) -> Figure {
    let protocol = format!(
        "rolling-100 mean at episode {episode} (episodes {}-{episode}), training from scratch",
        episode.saturating_sub(99).max(1)
    );
    let measured = if runs.iter().any(|r| pretrained(r)) {
        Measured::NotMeasured {
            why: "these runs started from pretrained networks; the figure is for a first run"
                .into(),
        }
    } else {
        let values: Vec<f64> = runs
            .iter()
            .filter_map(|r| mean_100_at(r, episode))
            .collect();
        if values.is_empty() {
            Measured::NotMeasured {
                why: format!("no run has {episode} episodes"),
            }
        } else {
            value(&values, runs.len(), "")
        }
    };
    Figure {
        algo: algo.name().into(),
        dissertation: format!("a score of about -100 after {episode} episodes"),
        protocol,
        measured,
    }
}

fn after_pretraining(algo: Algo, claim: AfterPretraining, runs: &[&RunData]) -> Figure {
    let (dissertation, protocol) = match claim {
        AfterPretraining::BestMean100 => (
            format!("about 250 within 500 episodes after {PRETRAIN_EPISODES} of pretraining"),
            "best rolling-100 mean within the first 500 episodes of a run started from a \
             pretrained run's networks (walker train --init-from)",
        ),
        AfterPretraining::FirstScoreOf300 => (
            format!("300 within 400 episodes after {PRETRAIN_EPISODES} of pretraining"),
            "first episode whose score (the mean of the last 10 returns, fewer before episode \
             10: what the study's listing prints and stops on) reaches 300, within 400 \
             episodes of a run started from a pretrained run's networks (walker train \
             --init-from)",
        ),
    };
    let measured = if !runs.iter().all(|r| pretrained(r)) {
        Measured::NotMeasured {
            why: "these runs trained from scratch: there is no pretraining phase to measure after"
                .into(),
        }
    } else {
        match claim {
            AfterPretraining::BestMean100 => {
                let best: Vec<f64> = runs
                    .iter()
                    .filter_map(|r| {
                        r.episodes
                            .iter()
                            .filter(|e| e.episode >= 100 && e.episode <= 500)
                            .map(|e| e.mean_100)
                            .reduce(f64::max)
                    })
                    .collect();
                value(&best, runs.len(), "")
            }
            AfterPretraining::FirstScoreOf300 => {
                let first: Vec<f64> = runs
                    .iter()
                    .filter_map(|r| {
                        r.episodes
                            .iter()
                            .find(|e| e.mean_10 >= 300.0 && e.episode <= 400)
                    })
                    .map(|e| e.episode as f64)
                    .collect();
                match value(&first, runs.len(), "") {
                    Measured::Value {
                        mean,
                        std,
                        seeds,
                        runs,
                        ..
                    } => Measured::Value {
                        mean,
                        std,
                        seeds,
                        runs,
                        text: format!(
                            "reached at episode {mean:.0}{} ({seeds} of {runs} seeds)",
                            if seeds > 1 {
                                format!(" +- {std:.0}")
                            } else {
                                String::new()
                            }
                        ),
                    },
                    none => none,
                }
            }
        }
    };
    Figure {
        algo: algo.name().into(),
        dissertation,
        protocol: protocol.into(),
        measured,
    }
}

fn training_time(runs: &[RunData]) -> Figure {
    // The CPUs the runs were created on (config.toml), not the one writing the report.
    let mut cpus: Vec<&str> = runs
        .iter()
        .map(|r| r.config.cpu.as_str())
        .filter(|c| !c.is_empty())
        .collect();
    cpus.sort_unstable();
    cpus.dedup();
    let cpu = if cpus.is_empty() {
        "an unrecorded CPU".to_string()
    } else {
        cpus.join(", ")
    };
    let hours: f64 = runs.iter().map(|r| r.wall_seconds).sum::<f64>() / 3600.0;
    let episodes: u64 = runs
        .iter()
        .map(|r| r.episodes.last().map_or(0, |e| e.episode))
        .sum();
    Figure {
        algo: "all".into(),
        dissertation: "just over 10 hours of training in all on an Intel i5-6300HQ laptop \
                       CPU (DDPG: 400 episodes in 7 hours)"
            .into(),
        protocol: format!(
            "wall time of every run of this comparison added up ({episodes} episodes, {} runs), \
             on {cpu}",
            runs.len()
        ),
        measured: Measured::Value {
            mean: hours,
            std: 0.0,
            seeds: runs.len(),
            runs: runs.len(),
            text: format!("{hours:.2} h"),
        },
    }
}

/// Every figure of the dissertation that concerns the algorithms in `runs` (those it
/// studied: an algorithm's row says what the study claims of it).
/// `pretraining`: the runs of the protocol's first phase (`compare --pretrain-episodes`),
/// empty for a comparison from scratch. They trained from scratch: the early scores are
/// theirs, and their time counts in the total.
pub fn figures(algos: &[Algo], runs: &[RunData], pretraining: &[RunData]) -> Vec<Figure> {
    let mut out = Vec::new();
    for &algo in algos {
        let Some(StudyClaims {
            early_score_episode,
            after_pretraining: claim,
        }) = algo.info().study
        else {
            continue;
        };
        let of: Vec<&RunData> = runs.iter().filter(|r| r.algo == algo).collect();
        let first: Vec<&RunData> = pretraining.iter().filter(|r| r.algo == algo).collect();
        out.push(early_score(
            algo,
            early_score_episode,
            if first.is_empty() { &of } else { &first },
        ));
        out.push(after_pretraining(algo, claim, &of));
    }
    let all: Vec<RunData> = pretraining.iter().chain(runs).cloned().collect();
    out.push(training_time(&all));
    out
}

pub fn markdown(figures: &[Figure]) -> String {
    if figures.is_empty() {
        return String::from(
            "\n## Against the dissertation\n\nNot compared: this comparison is a sweep (--grid), and \
             the study's figures are for its algorithms as it configured them.\n",
        );
    }
    let mut md = String::from(
        "\n## Against the dissertation\n\nEach figure the study reports, beside what this \
         comparison measured and how.\n\n| | the dissertation | this comparison | how it is measured here |\n|---|---|---|---|\n",
    );
    for f in figures {
        let measured = match &f.measured {
            Measured::Value { text, .. } => text.clone(),
            Measured::NotMeasured { why } => format!("not measured: {why}"),
        };
        md.push_str(&format!(
            "| {} | {} | {} | {} |\n",
            f.algo.to_uppercase(),
            f.dissertation,
            measured,
            f.protocol
        ));
    }
    md
}
