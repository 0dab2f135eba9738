//! `walker compare`: the study's experiment, every algorithm for every seed, then the report.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;

use anyhow::{Context, Result};
use clap::Args;
use serde::{Deserialize, Serialize};

use super::progress::{interrupt_flag, Progress};
use super::train::{classify, drive, RunOptions};
use crate::agent::lock::{FolderLock, LOCK_FILE};
use crate::agent::{Algo, Outcome, Trainer};
use crate::bad_input;
use crate::report;

#[derive(Debug, Args)]
#[command(
    about = "Train every algorithm for every seed, then write report.md, curves, GIFs and summary.json",
    after_help = "Example: walker compare ddpg td3 --episodes 500"
)]
pub struct CompareArgs {
    /// Algorithms to compare (td3, ddpg).
    #[arg(value_parser = |s: &str| s.parse::<Algo>().map_err(|e| e.to_string()), required_unless_present = "resume")]
    algos: Vec<Algo>,
    #[command(flatten)]
    run: RunOptions,
    /// Seeds: a list (0,1,2) or a count (5 means seeds 0 to 4; 0 and 1 both mean seed 0).
    #[arg(long, default_value = "0", value_parser = parse_seeds, conflicts_with = "resume")]
    seeds: Seeds,
    /// Runs trained at once (default: the number of cores).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
    jobs: Option<u64>,
    /// The comparison's folder (default runs/compare-PRESET); never overwritten unless --force.
    #[arg(long, value_name = "DIR", conflicts_with = "resume")]
    out: Option<PathBuf>,
    /// Continue an interrupted comparison; finished runs are not redone.
    #[arg(long, value_name = "DIR")]
    resume: Option<PathBuf>,
    /// Start over in an existing --out folder.
    #[arg(long, conflicts_with = "resume")]
    force: bool,
    /// Deterministic episodes of the final solved test of each run.
    #[arg(long = "test-episodes", alias = "solved-episodes", default_value_t = 100, value_parser = clap::value_parser!(u64).range(1..), conflicts_with = "resume")]
    test_episodes: u64,
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Seeds(pub Vec<u64>);

fn parse_seeds(s: &str) -> Result<Seeds, String> {
    if s.contains(',') {
        let seeds = s
            .split(',')
            .map(|p| {
                p.trim()
                    .parse::<u64>()
                    .map_err(|_| format!("'{p}' is not a seed (a non-negative integer)"))
            })
            .collect::<Result<Vec<_>, _>>()?;
        let mut unique = seeds.clone();
        unique.sort_unstable();
        unique.dedup();
        if unique.len() != seeds.len() {
            return Err(format!("'{s}' repeats a seed"));
        }
        Ok(Seeds(seeds))
    } else {
        let n: u64 = s
            .trim()
            .parse()
            .map_err(|_| format!("'{s}' is neither a seed list (0,1,2) nor a count"))?;
        // A count of zero would run nothing; `--seeds 0` reads as the one seed 0.
        Ok(Seeds((0..n.max(1)).collect()))
    }
}

/// What the comparison was asked to do, kept in its folder for --resume.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ComparePlan {
    pub algos: Vec<Algo>,
    pub seeds: Vec<u64>,
    pub episodes: u64,
    pub test_episodes: u64,
    pub test_seed: u64,
}

pub fn run_dir(dir: &Path, algo: Algo, seed: u64) -> PathBuf {
    dir.join(format!("{algo}-seed{seed}"))
}

fn read_plan(dir: &Path) -> Result<ComparePlan> {
    let path = dir.join("compare.toml");
    let text = std::fs::read_to_string(&path)
        .map_err(|e| bad_input!("{}: {e} (not a comparison's folder?)", path.display()))?;
    toml::from_str(&text).map_err(|e| bad_input!("{}: {e}", path.display()))
}

pub fn run(args: &CompareArgs) -> Result<()> {
    let progress = Progress::new(args.run.quiet);
    let interrupt = interrupt_flag();
    let (dir, plan, fresh) = match &args.resume {
        Some(dir) => {
            let mut plan = read_plan(dir)?;
            if let Some(episodes) = args.run.episodes {
                plan.episodes = episodes;
            }
            (dir.clone(), plan, false)
        }
        None => {
            let episodes = args
                .run
                .episodes
                .ok_or_else(|| bad_input!("--episodes is required"))?;
            // Each algorithm once, in the order given.
            let mut algos: Vec<Algo> = Vec::new();
            for &a in &args.algos {
                if !algos.contains(&a) {
                    algos.push(a);
                }
            }
            // Every run's configuration is valid before anything on disk is touched.
            for &algo in &algos {
                let config = args.run.run_config(algo, 0, episodes)?;
                crate::agent::replay::Replay::check_size(config.agent.buffer_size)
                    .map_err(|e| bad_input!("config field 'buffer_size': {e}"))?;
            }
            let dir = args.out.clone().unwrap_or_else(|| {
                PathBuf::from(format!("runs/compare-{}", args.run.preset.name()))
            });
            let plan = ComparePlan {
                algos,
                seeds: args.seeds.0.clone(),
                episodes,
                test_episodes: args.test_episodes,
                test_seed: super::eval::DEFAULT_TEST_SEED,
            };
            (dir, plan, true)
        }
    };
    std::fs::create_dir_all(&dir)
        .map_err(|e| bad_input!("{}: cannot be a comparison's folder: {e}", dir.display()))?;
    // One comparison at a time in a folder (each run also locks its own).
    let _lock = FolderLock::acquire(&dir)?;
    if fresh {
        let others: Vec<PathBuf> = std::fs::read_dir(&dir)
            .with_context(|| format!("reading {}", dir.display()))?
            .filter_map(|e| e.ok())
            .filter(|e| e.file_name() != LOCK_FILE)
            .map(|e| e.path())
            .collect();
        if !others.is_empty() && !args.force {
            return Err(bad_input!(
                "--out {}: the folder exists and is not empty (--resume {0} continues it, --force starts over)",
                dir.display()
            ));
        }
        // A run folder is deleted only with its lock held: not while a `train --resume`
        // writes there. All locks first, so that nothing is deleted if one is held.
        let run_locks = others
            .iter()
            .filter(|p| p.join(LOCK_FILE).is_file())
            .map(|p| FolderLock::acquire(p))
            .collect::<Result<Vec<_>, _>>()?;
        for p in &others {
            let removed = if p.is_dir() {
                std::fs::remove_dir_all(p)
            } else {
                std::fs::remove_file(p)
            };
            removed.with_context(|| format!("clearing {}", p.display()))?;
        }
        drop(run_locks);
    }
    // The plan as it now stands: written before a new comparison's runs, and for a resume
    // (where --episodes changes it) only once every run has accepted it.
    let plan_path = dir.join("compare.toml");
    let write_plan = || {
        crate::files::write_atomic(&plan_path, toml::to_string_pretty(&plan)?.as_bytes())
            .with_context(|| format!("writing {}", plan_path.display()))
    };
    if fresh {
        write_plan()?;
    }

    // One job per (algorithm, seed): a new run, a run to resume, or one already finished.
    let mut jobs = Vec::new();
    for &algo in &plan.algos {
        for &seed in &plan.seeds {
            let run = run_dir(&dir, algo, seed);
            let trainer = if crate::agent::checkpoint::locate(&run).is_some() {
                let trainer =
                    Trainer::resume(&run, Some(plan.episodes), Some(algo)).map_err(classify)?;
                (!trainer.is_complete()).then_some(trainer)
            } else if fresh {
                let config = args.run.run_config(algo, seed, plan.episodes)?;
                Some(Trainer::create(&run, config, true, None).map_err(classify)?)
            } else {
                // Planned but never checkpointed: start it as it was configured.
                let path = run.join("config.toml");
                let text = std::fs::read_to_string(&path).map_err(|e| {
                    bad_input!("{}: {e} (a planned run without its config)", path.display())
                })?;
                let mut config =
                    crate::agent::RunConfig::from_toml(&text, &path.display().to_string())
                        .map_err(|e| bad_input!("{e}"))?;
                config.episodes = plan.episodes;
                Some(Trainer::create(&run, config, true, None).map_err(classify)?)
            };
            jobs.push((algo, seed, trainer));
        }
    }
    if !fresh {
        write_plan()?;
    }
    let total: u64 = jobs.iter().map(|_| plan.episodes).sum();
    let done: u64 = jobs
        .iter()
        .map(|(_, _, t)| t.as_ref().map_or(plan.episodes, |t| t.episode()))
        .sum();
    let total_bar = progress.total(total, done);
    let workers = args
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get() as u64))
        .max(1) as usize;
    let queue = Mutex::new(
        jobs.into_iter()
            .filter_map(|(a, s, t)| t.map(|t| (a, s, t)))
            .collect::<Vec<_>>(),
    );
    let failures = Mutex::new(Vec::<anyhow::Error>::new());
    let interrupted = AtomicBool::new(false);
    std::thread::scope(|scope| {
        for _ in 0..workers {
            scope.spawn(|| loop {
                let next = queue.lock().expect("queue lock").pop();
                let Some((algo, seed, mut trainer)) = next else {
                    break;
                };
                let label = format!("{algo} seed {seed}");
                let before = trainer.episode();
                match drive(&mut trainer, &label, &progress, &interrupt) {
                    Ok(Outcome::Interrupted) => interrupted.store(true, Ordering::SeqCst),
                    Ok(_) => {}
                    Err(e) => failures
                        .lock()
                        .expect("failure lock")
                        .push(e.context(format!("run {label}"))),
                }
                if let Some(bar) = &total_bar {
                    bar.inc(trainer.episode() - before);
                }
                if interrupt.load(Ordering::SeqCst) {
                    break;
                }
            });
        }
    });
    if let Some(bar) = &total_bar {
        bar.finish();
    }
    if let Some(e) = failures
        .into_inner()
        .expect("failure lock")
        .into_iter()
        .next()
    {
        return Err(e);
    }
    if interrupted.load(Ordering::SeqCst) || interrupt.load(Ordering::SeqCst) {
        return Err(anyhow::anyhow!(
            "interrupted; checkpoints saved; continue with: walker compare --resume {}",
            dir.display()
        ));
    }
    progress.println("training done; solved tests, report, curves and GIFs next");
    let log = |line: &str| progress.println(line);
    match report::write_all(&dir, &plan, &log, &interrupt) {
        Err(e) if e.downcast_ref::<report::Interrupted>().is_some() => {
            return Err(anyhow::anyhow!(
                "interrupted while writing the report; continue with: walker compare --resume {}",
                dir.display()
            ));
        }
        other => other?,
    }
    if !args.run.quiet {
        eprintln!("report: {}", dir.join("report.md").display());
    }
    Ok(())
}
