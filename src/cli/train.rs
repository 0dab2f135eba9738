//! `walker train`: one run of TD3, DDPG or SAC.

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use anyhow::Result;
use clap::Args;

use super::progress::{interrupt_flag, stop_with_parent, Progress};
use crate::bad_input;
use walker::agent::run::TrainError;
use walker::agent::{AgentConfig, Algo, Outcome, Preset, RunConfig, RunSettings, Trainer};

/// Options shared by `train` and `compare`: what a run is.
#[derive(Debug, Clone, Args)]
pub struct RunOptions {
    /// thesis: the study's settings and bugs; corrected: bootstrapping through the time
    /// limit, a fixed Ornstein-Uhlenbeck noise and subnormals flushed to zero, everything
    /// else the same; tuned: corrected (SAC: paper) with the departures a screening chose (a
    /// fall stored as -10, random actions first, ...: src/agent/presets/tuned.toml names
    /// each); paper:
    /// SAC as its paper and CleanRL run it. ALGO=PRESET gives one algorithm its own
    /// (repeatable: --preset corrected --preset sac=paper). Default: thesis for TD3 and DDPG,
    /// paper for SAC.
    #[arg(long = "preset", value_name = "[ALGO=]PRESET", value_parser = parse_preset_choice, conflicts_with = "resume")]
    pub presets: Vec<PresetChoice>,
    /// A TOML file whose fields override the preset's: bare fields for every algorithm, a
    /// [td3] / [ddpg] / [sac] table's on top for that one; an unknown field is refused.
    #[arg(long, value_name = "FILE", conflicts_with = "resume")]
    pub config: Option<PathBuf>,
    /// Override one config field, e.g. --set tau=0.01 (repeatable; after --config).
    #[arg(long = "set", value_name = "FIELD=VALUE", conflicts_with = "resume")]
    pub set: Vec<String>,
    /// Episodes in total.
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
    pub episodes: Option<u64>,
    /// BipedalWalkerHardcore-v3.
    #[arg(long, conflicts_with = "resume")]
    pub hardcore: bool,
    /// Deterministic evaluation every K episodes (0: only the final solved test of compare).
    #[arg(long, value_name = "K", default_value_t = 0, conflicts_with = "resume")]
    pub eval_every: u64,
    /// Also evaluate after each episode in which the env steps pass a multiple of N
    /// (model selection by env steps: runs whose episodes differ in length are evaluated
    /// alike).
    #[arg(long, value_name = "N", default_value_t = 0, conflicts_with = "resume")]
    pub eval_every_steps: u64,
    /// Episodes per evaluation.
    #[arg(long, value_name = "M", default_value_t = 10, value_parser = clap::value_parser!(u64).range(1..), conflicts_with = "resume")]
    pub eval_episodes: u64,
    /// Write a checkpoint every K episodes (and always at the end).
    #[arg(
        long,
        value_name = "K",
        default_value_t = 10,
        conflicts_with = "resume"
    )]
    pub checkpoint_every: u64,
    /// Also stop after the episode in which the env steps reach N.
    #[arg(long, value_name = "N", default_value_t = 0, conflicts_with = "resume")]
    pub max_env_steps: u64,
    /// No progress output.
    #[arg(long)]
    pub quiet: bool,
}

/// One `--preset`: for every algorithm, or for one (`sac=paper`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PresetChoice {
    pub algo: Option<Algo>,
    pub preset: Preset,
}

fn parse_preset_choice(s: &str) -> Result<PresetChoice, String> {
    let text = |e: walker::agent::config::ConfigError| e.to_string();
    match s.split_once('=') {
        Some((algo, preset)) => Ok(PresetChoice {
            algo: Some(algo.trim().parse().map_err(text)?),
            preset: preset.trim().parse().map_err(text)?,
        }),
        None => Ok(PresetChoice {
            algo: None,
            preset: s.trim().parse().map_err(text)?,
        }),
    }
}

fn parse_algo(s: &str) -> Result<Algo, String> {
    s.parse()
        .map_err(|e: walker::agent::config::ConfigError| e.to_string())
}

impl RunOptions {
    /// The preset `algo` runs with: its own `--preset ALGO=NAME`, else a bare `--preset
    /// NAME`, else its default (the last of each kind counts).
    pub fn preset_for(&self, algo: Algo) -> Preset {
        let own = self.presets.iter().rev().find(|c| c.algo == Some(algo));
        let bare = self.presets.iter().rev().find(|c| c.algo.is_none());
        own.or(bare)
            .map_or(algo.info().default_preset, |c| c.preset)
    }

    /// Refuses a `--preset ALGO=NAME` for an algorithm that is not among `algos`.
    pub fn check_presets(&self, algos: &[Algo]) -> Result<()> {
        for choice in &self.presets {
            if let Some(algo) = choice.algo.filter(|a| !algos.contains(a)) {
                return Err(bad_input!(
                    "--preset {algo}={}: {algo} is not trained here",
                    choice.preset.name()
                ));
            }
        }
        Ok(())
    }

    /// The effective configuration of one algorithm's run.
    pub fn run_config(&self, algo: Algo, seed: u64, episodes: u64) -> Result<RunConfig> {
        let preset = self.preset_for(algo);
        let mut agent =
            AgentConfig::try_preset(preset, algo).map_err(|e| bad_input!("--preset: {e}"))?;
        if let Some(path) = &self.config {
            let text = std::fs::read_to_string(path)
                .map_err(|e| bad_input!("--config {}: cannot read it: {e}", path.display()))?;
            agent = agent
                .merge_toml(algo, &text, &format!("--config {}", path.display()))
                .map_err(|e| bad_input!("{e}"))?;
        }
        let agent = agent
            .with_overrides(&self.set)
            .map_err(|e| bad_input!("--set {e}"))?;
        let settings = RunSettings {
            preset,
            hardcore: self.hardcore,
            eval_every: self.eval_every,
            eval_every_steps: self.eval_every_steps,
            eval_episodes: self.eval_episodes,
            checkpoint_every: self.checkpoint_every,
            max_env_steps: self.max_env_steps,
            agent,
        };
        Ok(settings.run_config(algo, seed, episodes))
    }
}

#[derive(Debug, Args)]
#[command(
    about = "Train TD3, DDPG or SAC on BipedalWalker-v3",
    after_help = "Example: walker train td3 --episodes 500 --seed 0 --out runs/td3"
)]
pub struct TrainArgs {
    /// td3, ddpg or sac (may be left out with --resume).
    #[arg(value_parser = parse_algo, required_unless_present = "resume")]
    algo: Option<Algo>,
    #[command(flatten)]
    run: RunOptions,
    /// Seed of the networks, the noise, the replay sampling and the course.
    #[arg(long, default_value_t = 0, conflicts_with = "resume")]
    seed: u64,
    /// The run's folder (default runs/ALGO-PRESET-seedS); never overwritten unless --force.
    #[arg(long, value_name = "DIR", conflicts_with = "resume")]
    out: Option<PathBuf>,
    /// Continue the run in DIR from its checkpoint up to --episodes in total.
    #[arg(long, value_name = "DIR")]
    resume: Option<PathBuf>,
    /// Start over in an existing --out folder.
    #[arg(long, conflicts_with = "resume")]
    force: bool,
    /// Start the networks (and their targets) from another run's final checkpoint;
    /// the replay buffer, the noise and the optimizers start afresh, as the study's
    /// `pretrained=True` does. Recorded in config.toml with each file's SHA-256.
    #[arg(long, value_name = "RUN_DIR", conflicts_with = "resume")]
    init_from: Option<PathBuf>,
    /// Threads each update's matrix products are split over, for a run that has the
    /// machine to itself. Metrics and checkpoints are the same bits for any count, so a
    /// run may be resumed with another.
    #[arg(long, value_name = "N", default_value_t = 1, value_parser = clap::value_parser!(u16).range(1..=256))]
    threads: u16,
}

/// A run's library error, with the flags that name what the user gave where the
/// library's message alone would not say which flag to change (exit codes: `error.rs`).
pub fn classify(e: TrainError) -> anyhow::Error {
    match &e {
        TrainError::NotEmpty(dir) => bad_input!(
            "--out {0}: the folder exists and is not empty (use --resume {0} to continue it, or --force to start over)",
            dir.display()
        ),
        TrainError::NotARun(dir) => bad_input!(
            "--force: {} is not a run's folder (no config.toml of a run); nothing was deleted",
            dir.display()
        ),
        TrainError::PublishedResume(dir) => bad_input!(
            "--resume {}: a published copy of a run (no checkpoint), which walker never writes over: it cannot train further",
            dir.display()
        ),
        TrainError::Published(dir) => bad_input!(
            "--force: {} is a published copy of a run (no checkpoint), which walker never writes over; nothing was deleted",
            dir.display()
        ),
        TrainError::FewerEpisodes { dir, done, asked } => bad_input!(
            "--episodes {asked}: the run in {} already has {done} episodes",
            dir.display()
        ),
        TrainError::Replay(_) => anyhow::Error::new(e).context("config field 'buffer_size'"),
        _ => anyhow::Error::new(e),
    }
}

/// Runs one trainer to its end with progress output; returns how it ended.
pub fn drive(
    trainer: &mut Trainer,
    label: &str,
    progress: &Progress,
    interrupt: &AtomicBool,
) -> Result<Outcome> {
    let bar = progress.run(label, trainer.config.episodes, trainer.episode());
    let outcome = trainer
        .run(interrupt, &mut |r| bar.episode(r))
        .map_err(classify)?;
    bar.finish(match outcome {
        Outcome::Finished => "finished",
        Outcome::Stopped => "stopped: the study's stop rule was met",
        Outcome::Interrupted => "interrupted; checkpoint saved",
    });
    Ok(outcome)
}

pub fn default_out(algo: Algo, preset: Preset, seed: u64) -> PathBuf {
    Path::new("runs").join(format!("{}-{}-seed{seed}", algo, preset.name()))
}

pub fn run(args: &TrainArgs) -> Result<()> {
    let progress = Progress::new(args.run.quiet);
    let interrupt = interrupt_flag();
    stop_with_parent(&interrupt);
    // A published copy of a finished run (taken over by `compare --reuse`) has no
    // checkpoint to continue from, and nothing left to do. Only such a copy is verified
    // here: any other run is verified once, as it resumes.
    if let Some(dir) = args
        .resume
        .as_ref()
        .filter(|d| walker::agent::verify::is_published(d))
    {
        if let Ok(v) =
            walker::agent::verify::run_folder(dir, None, walker::agent::verify::Depth::Files)
        {
            let more = args.run.episodes.is_some_and(|n| n > v.config.episodes);
            if v.published && v.state.is_complete() && !more {
                progress.println(&format!(
                    "{}: finished (a published copy); nothing to do",
                    dir.display()
                ));
                return Ok(());
            }
        }
    }
    let mut trainer = match &args.resume {
        Some(dir) => Trainer::resume(dir, args.run.episodes, args.algo).map_err(classify)?,
        None => {
            let algo = args.algo.expect("clap requires it without --resume");
            let episodes = args
                .run
                .episodes
                .ok_or_else(|| bad_input!("--episodes is required for a new run"))?;
            let config = args.run.run_config(algo, args.seed, episodes)?;
            let out = args
                .out
                .clone()
                .unwrap_or_else(|| default_out(algo, args.run.preset_for(algo), args.seed));
            Trainer::create(&out, config, args.force, args.init_from.as_deref())
                .map_err(classify)?
        }
    };
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    if args.threads as usize > cores && !args.run.quiet {
        eprintln!(
            "warning: --threads {} on {cores} cores: the threads will take turns, which is slower",
            args.threads
        );
    }
    trainer
        .set_threads(args.threads as usize)
        .map_err(classify)?;
    let label = format!("{} seed {}", trainer.config.algo, trainer.config.seed);
    let outcome = drive(&mut trainer, &label, &progress, &interrupt)?;
    if !args.run.quiet {
        eprintln!(
            "{}: {} episodes in {}",
            label,
            trainer.episode(),
            trainer.dir().display()
        );
    }
    if outcome == Outcome::Interrupted {
        return Err(anyhow::anyhow!(
            "interrupted after episode {}; continue with: walker train --resume {}",
            trainer.episode(),
            trainer.dir().display()
        ));
    }
    Ok(())
}
