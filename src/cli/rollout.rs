//! `walker rollout`: run episodes in one env seeded once, print them as JSON lines or a summary.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::{Args, ValueEnum};
use serde_json::json;

use super::output::Out;
use crate::bad_input;
use walker::env::{Action, BipedalWalker, Heuristic};
use walker::policy::{Policy, RandomPolicy, ZeroPolicy};
use walker::rng::Pcg64;

/// Stream purpose of the random policy's generator (see `Pcg64::for_purpose`).
const RANDOM_POLICY_STREAM: u64 = 0x52_41_4e_44;

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum PolicyKind {
    Heuristic,
    Zero,
    Random,
}

#[derive(Debug, Args)]
#[command(
    about = "Run episodes of BipedalWalker with a fixed policy or recorded actions",
    after_help = "Example: walker rollout --seed 3 --policy heuristic --json"
)]
pub struct RolloutArgs {
    /// Seed of the first reset; later episodes continue the stream (reset() without a seed).
    #[arg(long)]
    seed: u64,
    /// BipedalWalkerHardcore-v3 (stumps, stairs, pits; 2000-step limit).
    #[arg(long)]
    hardcore: bool,
    /// Who chooses the actions.
    #[arg(long, value_enum, default_value = "heuristic")]
    policy: PolicyKind,
    /// Replay actions from a text file: four numbers a line, episodes separated by a blank line.
    #[arg(long, value_name = "FILE", conflicts_with_all = ["policy", "episodes"])]
    actions: Option<PathBuf>,
    /// Episodes to run.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..))]
    episodes: u32,
    /// Stop each episode after at most N steps (0: only reset).
    #[arg(long, value_name = "N")]
    steps: Option<u32>,
    /// JSON lines: a reset line, one line per step, a summary line, for every episode.
    #[arg(long)]
    json: bool,
}

/// Parses an actions file: four finite numbers per line (spaces or commas between them),
/// `#` comments, episodes separated by one or more blank lines.
pub fn parse_actions(text: &str, file: &str) -> Result<Vec<Vec<Action>>> {
    let mut episodes: Vec<Vec<Action>> = vec![Vec::new()];
    for (number, line) in text.lines().enumerate() {
        let line = line.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            if !episodes.last().is_some_and(Vec::is_empty) {
                episodes.push(Vec::new());
            }
            continue;
        }
        let values: Vec<&str> = line
            .split(|c: char| c.is_whitespace() || c == ',')
            .filter(|s| !s.is_empty())
            .collect();
        if values.len() != 4 {
            return Err(bad_input!(
                "{file}:{}: expected 4 numbers, found {}: '{line}'",
                number + 1,
                values.len()
            ));
        }
        let mut action = [0.0; 4];
        for (slot, text) in action.iter_mut().zip(&values) {
            *slot = text
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| {
                    bad_input!("{file}:{}: '{text}' is not a finite number", number + 1)
                })?;
        }
        episodes.last_mut().expect("never empty").push(action);
    }
    if episodes.last().is_some_and(Vec::is_empty) {
        episodes.pop();
    }
    if episodes.is_empty() {
        return Err(bad_input!("{file}: no actions in the file"));
    }
    Ok(episodes)
}

enum Source {
    Policy(Box<dyn Policy>),
    Recorded(Vec<Vec<Action>>),
}

pub fn run(args: &RolloutArgs) -> Result<()> {
    let mut source = match &args.actions {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .map_err(|e| bad_input!("--actions {}: cannot read it: {e}", path.display()))?;
            Source::Recorded(parse_actions(&text, &path.display().to_string())?)
        }
        None => Source::Policy(match args.policy {
            PolicyKind::Heuristic => Box::new(Heuristic::new()),
            PolicyKind::Zero => Box::new(ZeroPolicy),
            PolicyKind::Random => Box::new(RandomPolicy::new(Pcg64::for_purpose(
                args.seed,
                RANDOM_POLICY_STREAM,
            ))),
        }),
    };
    let episodes = match &source {
        Source::Recorded(blocks) => blocks.len(),
        Source::Policy(_) => args.episodes as usize,
    };
    let mut env = BipedalWalker::new(args.hardcore).context("creating the environment")?;
    let mut out = Out::stdout();
    let mut returns = Vec::with_capacity(episodes);
    for episode in 0..episodes {
        let seed = (episode == 0).then_some(args.seed);
        let (mut obs, info) = env.reset(seed)?;
        if args.json {
            let obstacles = env.obstacle_fixtures()?;
            let course = env.course();
            out.line(&json!({
                "episode": episode,
                "seed": seed,
                "hardcore": args.hardcore,
                "initial_force": info.initial_force,
                "terrain_x": course.terrain_x,
                "terrain_y": course.terrain_y,
                "obstacles": obstacles,
                "obs": obs,
            }))?;
        }
        let limit = args.steps.unwrap_or(u32::MAX) as usize;
        let (mut total, mut steps) = (0.0f64, 0usize);
        let mut ending = "stopped";
        if let Source::Policy(policy) = &mut source {
            policy.reset();
        }
        while steps < limit {
            let action = match &mut source {
                Source::Policy(policy) => policy.act(&obs),
                Source::Recorded(blocks) => match blocks[episode].get(steps) {
                    Some(&a) => a,
                    None => break,
                },
            };
            let step = env.step(&action)?;
            total += step.reward;
            steps += 1;
            obs = step.obs;
            if args.json {
                out.line(&json!({
                    "t": steps,
                    "action": action,
                    "obs": step.obs,
                    "reward": step.reward,
                    "terminated": step.terminated,
                    "truncated": step.truncated,
                }))?;
            }
            if step.done() {
                ending = if step.terminated {
                    "terminated"
                } else {
                    "truncated"
                };
                break;
            }
        }
        if args.json {
            out.line(&json!({"episode": episode, "return": total, "steps": steps}))?;
        } else {
            let seed_text = seed.map_or("continued".to_string(), |s| format!("seed {s}"));
            out.text(&format!(
                "episode {episode} ({seed_text}): return {total:.2} in {steps} steps ({ending})"
            ))?;
        }
        returns.push(total);
    }
    if !args.json && returns.len() > 1 {
        let (mean, std) = walker::stats::mean_std(&returns);
        out.text(&format!(
            "{} episodes: mean return {mean:.2} +- {std:.2}",
            returns.len()
        ))?;
    }
    out.flush()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn actions_file_blocks_and_errors() {
        let eps = parse_actions("0 0 0 0\n1,1,1,1\n\n\n# c\n0.5 -0.5 1 -1\n\n", "f").unwrap();
        assert_eq!(eps.len(), 2);
        assert_eq!(eps[0].len(), 2);
        assert_eq!(eps[1][0], [0.5, -0.5, 1.0, -1.0]);
        let err = parse_actions("0 0 0\n", "a.txt").unwrap_err().to_string();
        assert!(err.contains("a.txt:1"), "{err}");
        let err = parse_actions("0 0 nan 0\n", "a.txt")
            .unwrap_err()
            .to_string();
        assert!(err.contains("'nan'"), "{err}");
        assert!(parse_actions("\n\n", "e").is_err());
    }
}
