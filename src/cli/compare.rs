//! `walker compare`: the study's experiment, every algorithm for every seed, then the report.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::{Context, Result};
use clap::Args;

use super::progress::{interrupt_flag, Progress, RunProgress};
use super::train::{classify, RunOptions};
use crate::bad_input;
use walker::agent::Algo;
use walker::experiment::engine::{Ended, Event};
use walker::experiment::local::LocalEngine;
use walker::experiment::plan::GridAxis;
use walker::experiment::{run_dir, state, ComparePlan, ExperimentError};
use walker::report;
use walker::study::{Study, StudyError};

#[derive(Debug, Args)]
#[command(
    about = "Train every algorithm for every seed (each run its own process), then write report.md, curves, GIFs and summary.json",
    after_help = "Example: walker compare ddpg td3 --episodes 500\n         walker compare td3 sac --preset corrected --preset sac=paper --episodes 500"
)]
pub struct CompareArgs {
    /// Algorithms to compare (td3, ddpg, sac).
    #[arg(value_parser = |s: &str| s.parse::<Algo>().map_err(|e| e.to_string()), required_unless_present_any = ["resume", "status"], conflicts_with = "resume")]
    algos: Vec<Algo>,
    #[command(flatten)]
    run: RunOptions,
    /// Seeds: a list (0,1,2) or a count (5 means seeds 0 to 4; 0 and 1 both mean seed 0).
    #[arg(long, default_value = "0", value_parser = parse_seeds, conflicts_with = "resume")]
    seeds: Seeds,
    /// Runs trained at once (default: the number of cores).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
    jobs: Option<u64>,
    /// The comparison's folder (default runs/compare-PRESET, each preset once); never overwritten unless --force.
    #[arg(long, value_name = "DIR", conflicts_with = "resume")]
    out: Option<PathBuf>,
    /// Continue an interrupted comparison; finished runs are not redone.
    #[arg(long, value_name = "DIR")]
    resume: Option<PathBuf>,
    /// Start over in an existing --out folder.
    #[arg(long, conflicts_with = "resume")]
    force: bool,
    /// Sweep a config field: --grid tau=0.005,0.01 (repeatable: every combination of the
    /// values, each for every seed, is a run of its own, named from its values; a list value
    /// keeps its brackets: --grid "actor_hidden=[64, 64],[256, 256]").
    #[arg(long, value_name = "FIELD=V1,V2", value_parser = parse_grid, conflicts_with = "resume")]
    grid: Vec<GridAxis>,
    /// Take over the runs this other comparison's folder (or a published copy of one)
    /// already trained, where they are the very runs planned here (same algorithm, seed,
    /// settings and test; checked, and refused otherwise); the rest train here (repeatable).
    #[arg(long, value_name = "DIR", conflicts_with = "resume")]
    reuse: Vec<PathBuf>,
    /// Before each measured run, a pretraining run of this many episodes whose final
    /// networks it starts from (the study's protocol: --pretrain-episodes 1500 --episodes
    /// 500); the replay buffer, the noise and the optimizers start afresh.
    #[arg(long, value_name = "N", default_value_t = 0, conflicts_with = "resume")]
    pretrain_episodes: u64,
    /// Where the runs train: local (this machine, --jobs at once) or slurm (one job array,
    /// submitted with sbatch; a shared filesystem is assumed).
    #[arg(long, value_enum, default_value_t = EngineName::Local, conflicts_with = "resume")]
    engine: EngineName,
    /// With --engine slurm: one more #SBATCH line for the array, e.g. --sbatch=--partition=gpu
    /// (repeatable).
    #[arg(long, value_name = "ARG", allow_hyphen_values = true, value_parser = parse_sbatch, conflicts_with = "resume")]
    sbatch: Vec<String>,
    /// With --engine slurm: each task's time limit (Slurm's syntax); walker is warned two
    /// minutes before it, checkpoints, and the task is requeued [default: 24:00:00].
    #[arg(long, value_name = "TIME", value_parser = parse_time, conflicts_with = "resume")]
    time: Option<String>,
    /// With --engine slurm: CPUs per array task [default: 1].
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..), conflicts_with = "resume")]
    cpus_per_task: Option<u32>,
    /// With --engine slurm: array tasks running at once (default: all).
    #[arg(long, value_name = "P", value_parser = clap::value_parser!(u64).range(1..), conflicts_with = "resume")]
    parallel: Option<u64>,
    /// With --engine slurm: print the batch script and the runs it trains; submit and write nothing.
    #[arg(long, conflicts_with = "resume")]
    dry_run: bool,
    /// With --engine slurm (or --resume of a Slurm comparison): wait for the array to finish,
    /// then write the report.
    #[arg(long)]
    pub wait: bool,
    /// Show where each run of the comparison in DIR stands, and exit.
    #[arg(long, value_name = "DIR", conflicts_with_all = ["resume", "wait", "algos", "out", "force", "grid", "episodes", "engine", "dry_run"])]
    status: Option<PathBuf>,
    /// Deterministic episodes of the final solved test of each run.
    #[arg(long = "test-episodes", alias = "solved-episodes", default_value_t = walker::agent::evaluate::TEST_EPISODES, value_parser = clap::value_parser!(u64).range(1..), conflicts_with = "resume")]
    test_episodes: u64,
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Seeds(pub Vec<u64>);

/// A Slurm time limit: `MM`, `HH:MM:SS`, `D-HH:MM`, ... (Slurm checks the rest).
fn parse_time(s: &str) -> Result<String, String> {
    let ok = !s.is_empty()
        && s.bytes()
            .all(|b| b.is_ascii_digit() || b == b':' || b == b'-')
        && s.bytes().next().is_some_and(|b| b.is_ascii_digit());
    if ok {
        Ok(s.to_string())
    } else {
        Err("not a Slurm time (MM, HH:MM:SS or D-HH:MM:SS)".into())
    }
}

/// One sbatch option for an #SBATCH line: starts with '-', one line.
fn parse_sbatch(s: &str) -> Result<String, String> {
    if !s.starts_with('-') {
        return Err("not an sbatch option (e.g. --sbatch=--partition=gpu)".into());
    }
    // What the engine relies on is its own to set.
    let name = s
        .trim_start_matches('-')
        .split(['=', ' '])
        .next()
        .unwrap_or("");
    let owned = [
        ("array", "--parallel sets the throttle"),
        ("a", "--parallel sets the throttle"),
        ("output", "logs go to DIR/slurm/logs"),
        ("o", "logs go to DIR/slurm/logs"),
        ("error", "logs go to DIR/slurm/logs"),
        ("e", "logs go to DIR/slurm/logs"),
        ("open-mode", "logs are appended across requeues"),
        (
            "signal",
            "the time-limit warning is SIGUSR1 two minutes before",
        ),
        ("requeue", "tasks are requeueable"),
        ("no-requeue", "tasks are requeueable"),
        ("time", "use --time"),
        ("t", "use --time"),
        ("cpus-per-task", "use --cpus-per-task"),
        ("c", "use --cpus-per-task"),
    ];
    if let Some((_, why)) = owned.iter().find(|(o, _)| *o == name) {
        return Err(format!("walker sets that option itself ({why})"));
    }
    if s.contains(['\n', '\r']) {
        return Err("an sbatch option cannot span lines".into());
    }
    Ok(s.to_string())
}

/// `FIELD=V1,V2,...`, commas inside brackets kept with their value.
fn parse_grid(s: &str) -> Result<GridAxis, String> {
    let (field, values) = s
        .split_once('=')
        .ok_or_else(|| "not FIELD=V1,V2,...".to_string())?;
    let field = field.trim();
    if field.is_empty() {
        return Err("no field named".into());
    }
    let mut out = Vec::new();
    let (mut depth, mut current) = (0i32, String::new());
    for c in values.chars() {
        match c {
            '[' => depth += 1,
            ']' => depth -= 1,
            _ => {}
        }
        if c == ',' && depth == 0 {
            out.push(std::mem::take(&mut current));
        } else {
            current.push(c);
        }
    }
    out.push(current);
    let out: Vec<String> = out.into_iter().map(|v| v.trim().to_string()).collect();
    if out.iter().any(String::is_empty) {
        return Err("an empty value".into());
    }
    let mut unique = out.clone();
    unique.sort();
    unique.dedup();
    if unique.len() != out.len() {
        return Err("a value is repeated".into());
    }
    Ok(GridAxis {
        field: field.to_string(),
        values: out,
    })
}

/// More seeds than a study could train; the bound keeps a mistyped count from allocating
/// the seed list (18446744073709551615 seeds overflow its capacity, 1e9 take 8 GB).
const MAX_SEEDS: u64 = 10_000;

fn parse_seeds(s: &str) -> Result<Seeds, String> {
    let too_many = || format!("at most {MAX_SEEDS} seeds");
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
            return Err("a seed is repeated".into());
        }
        if seeds.len() as u64 > MAX_SEEDS {
            return Err(too_many());
        }
        Ok(Seeds(seeds))
    } else {
        let n: u64 = s
            .trim()
            .parse()
            .map_err(|_| "neither a seed list (0,1,2) nor a count".to_string())?;
        if n > MAX_SEEDS {
            return Err(too_many());
        }
        // A count of zero would run nothing; `--seeds 0` reads as the one seed 0.
        Ok(Seeds((0..n.max(1)).collect()))
    }
}

/// Where the runs of a comparison train.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum EngineName {
    Local,
    Slurm,
}

pub fn run(args: &CompareArgs) -> Result<()> {
    if let Some(dir) = &args.status {
        return super::compare_slurm::print_status(dir);
    }
    let slurm_flags = [
        ("--dry-run", args.dry_run),
        ("--sbatch", !args.sbatch.is_empty()),
        ("--parallel", args.parallel.is_some()),
        ("--time", args.time.is_some()),
        ("--cpus-per-task", args.cpus_per_task.is_some()),
    ];
    if args.engine == EngineName::Local {
        if let Some((flag, _)) = slurm_flags.iter().find(|(_, given)| *given) {
            return Err(bad_input!("{flag} is for --engine slurm"));
        }
        if args.wait && args.resume.is_none() {
            return Err(bad_input!(
                "--wait is for --engine slurm (a local comparison always waits)"
            ));
        }
    } else if args.jobs.is_some() {
        return Err(bad_input!(
            "--jobs is for --engine local (with slurm, --parallel sets the tasks running at once)"
        ));
    }
    let progress = Progress::new(args.run.quiet);
    let interrupt = interrupt_flag();
    let (study, slurm, fresh) = match &args.resume {
        Some(dir) => {
            Study::resumable(dir).map_err(|e| flagged(e, "--resume", args))?;
            let slurm = walker::experiment::slurm::is_slurm(dir);
            if !slurm && args.wait {
                return Err(bad_input!(
                    "--wait: {} is a local comparison (it trains here and always waits)",
                    dir.display()
                ));
            }
            if slurm && args.jobs.is_some() {
                return Err(bad_input!(
                    "--jobs: {} is a Slurm comparison (its array's throttle was set when it was submitted)",
                    dir.display()
                ));
            }
            if slurm {
                super::compare_slurm::check_usable(dir, false)?;
            }
            let study =
                Study::resume(dir, args.run.episodes).map_err(|e| flagged(e, "--resume", args))?;
            (study, slurm, false)
        }
        None => {
            let (dir, plan) = new_plan(args)?;
            Study::check(&plan).map_err(|e| flagged(e, "--force", args))?;
            let sources: Vec<&Path> = args.reuse.iter().map(PathBuf::as_path).collect();
            Study::check_sources(&sources).map_err(|e| flagged(e, "--force", args))?;
            let slurm = args.engine == EngineName::Slurm;
            if slurm {
                super::compare_slurm::check_usable(&dir, !args.dry_run)?;
                if args.dry_run {
                    // Nothing is written: the script as it would be, for a comparison in `dir`.
                    return super::compare_slurm::dry_run(&dir, &plan, &array_options(args, &plan));
                }
            }
            let (study, reused) = Study::create(&dir, plan, args.force, &sources)
                .map_err(|e| flagged(e, "--force", args))?;
            if !args.reuse.is_empty() {
                progress.println(&format!(
                    "reused {} finished or checkpointed runs{}",
                    reused.len(),
                    if reused.is_empty() {
                        String::new()
                    } else {
                        format!(": {}", reused.join(", "))
                    }
                ));
            }
            (study, slurm, true)
        }
    };
    let dir = study.dir();
    if slurm {
        let finished = super::compare_slurm::submit_or_wait(
            dir,
            study.plan(),
            array_options(args, study.plan()),
            args.wait,
            fresh,
            &progress,
            &interrupt,
        )?;
        if !finished {
            return Ok(());
        }
    } else {
        train_all(&study, args, &progress, &interrupt)?;
    }
    progress.println("training done; solved tests, report, curves and GIFs next");
    let log = |line: &str| progress.println(line);
    match study.report(&log, &interrupt) {
        Err(report::ReportError::Interrupted) => {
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

/// A new comparison's plan from the flags, and its folder (`--out`, or named by the
/// presets). Every run's configuration is valid before anything on disk is touched.
fn new_plan(args: &CompareArgs) -> Result<(PathBuf, ComparePlan)> {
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
    args.run.check_presets(&algos)?;
    let mut settings = std::collections::BTreeMap::new();
    for &algo in &algos {
        let config = args.run.run_config(algo, 0, episodes)?;
        settings.insert(algo.name().to_string(), config.settings());
    }
    let dir = args.out.clone().unwrap_or_else(|| {
        // Named by the presets, each once in the algorithms' order.
        let mut names: Vec<&str> = Vec::new();
        for &algo in &algos {
            let name = args.run.preset_for(algo).name();
            if !names.contains(&name) {
                names.push(name);
            }
        }
        PathBuf::from(format!("runs/compare-{}", names.join("-")))
    });
    let plan = ComparePlan {
        algos,
        seeds: args.seeds.0.clone(),
        episodes,
        pretrain_episodes: args.pretrain_episodes,
        test_episodes: args.test_episodes,
        test_seed: super::eval::DEFAULT_TEST_SEED,
        grid: args.grid.clone(),
        settings,
        reused: Default::default(),
    };
    Ok((dir, plan))
}

/// The study's refusals in the command's words: the flag each came from (`published` is
/// the flag that asked to write in a published copy: `--force` for a new comparison,
/// `--resume` for one going on).
fn flagged(e: StudyError, published: &str, args: &CompareArgs) -> anyhow::Error {
    match e {
        StudyError::Buffer { source, .. } => bad_input!("config field 'buffer_size': {source}"),
        StudyError::GridFieldTwice(field) => {
            bad_input!("--grid {field}: the field is swept twice")
        }
        StudyError::GridValue(e) => bad_input!("--grid {e}"),
        StudyError::GridInvalid { algo, source } => bad_input!("--grid {algo}: {source}"),
        StudyError::GridBuffer { point, source } => {
            bad_input!("--grid {point}: config field 'buffer_size': {source}")
        }
        StudyError::SamePoint {
            first,
            second,
            algo,
        } => bad_input!(
            "--grid: {first} and {second} are the same point for {algo} (the same configuration or folder name)"
        ),
        StudyError::NotASource(source) => bad_input!(
            "--reuse {}: not a comparison's folder (it has no compare.toml)",
            source.display()
        ),
        StudyError::Published(dir) => bad_input!(
            "{published} {}: a published copy of a comparison (its runs keep no checkpoints), which walker never changes; `walker verify` checks it, and `walker compare --reuse {} --out NEW` builds on it",
            dir.display(),
            dir.display()
        ),
        StudyError::PublishedRun(run) => bad_input!(
            "--episodes {}: {} is a published copy, without the checkpoint a run goes on from; only a comparison that kept its checkpoints can train further",
            args.run.episodes.unwrap_or_default(),
            run.display()
        ),
        StudyError::Folder { dir, source } => {
            bad_input!("{}: cannot be a comparison's folder: {source}", dir.display())
        }
        StudyError::NotEmpty(dir) => bad_input!(
            "--out {}: the folder exists and is not empty (--resume {0} continues it, --force starts over)",
            dir.display()
        ),
        StudyError::NotAStudy(dir) => bad_input!(
            "--force: {} is not a comparison's folder (no {}); nothing was deleted",
            dir.display(),
            walker::experiment::PLAN_FILE
        ),
        StudyError::Queued { dir, queued } => bad_input!(
            "--force {}: {queued} of its Slurm tasks are still queued or running (scancel them first)",
            dir.display()
        ),
        StudyError::FewerEpisodes { run, done, asked } => bad_input!(
            "--episodes {asked}: the run {} already has {done} episodes",
            run.display()
        ),
        StudyError::Clearing { path, source } => {
            anyhow::Error::new(source).context(format!("clearing {}", path.display()))
        }
        StudyError::Lock(e) => anyhow::Error::new(e),
        StudyError::Reuse(e) => anyhow::Error::new(e).context("--reuse"),
        StudyError::Plan(e) => anyhow::Error::new(e).context("--resume"),
        // A new comparison's runs are planned from the flags: their refusals name them.
        StudyError::Experiment(ExperimentError::PlanRun { source, .. })
            if published == "--force" =>
        {
            classify(*source)
        }
        StudyError::Experiment(e) => anyhow::Error::new(e),
    }
}

/// The array's options from the flags.
pub fn array_options(
    args: &CompareArgs,
    plan: &ComparePlan,
) -> walker::experiment::slurm::ArrayOptions {
    walker::experiment::slurm::ArrayOptions {
        parallel: args.parallel.map_or(plan.chains().len(), |p| p as usize),
        cpus_per_task: args.cpus_per_task.unwrap_or(1),
        time: args.time.clone().unwrap_or_else(|| "24:00:00".into()),
        sbatch: args.sbatch.clone(),
    }
}

/// Trains what is left of every run, each in its own `walker train` process.
fn train_all(
    study: &Study,
    args: &CompareArgs,
    progress: &Progress,
    interrupt: &AtomicBool,
) -> Result<()> {
    let dir = study.dir();
    let (done, total) = study.episodes_done();
    let total_bar = progress.total(total, done);
    let workers = args
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get() as u64))
        .max(1) as usize;
    let engine = LocalEngine {
        exe: std::env::current_exe().context("locating the walker executable")?,
        workers,
        interrupt,
    };
    let mut bars: HashMap<String, (RunProgress, u64, u64)> = HashMap::new();
    let outcome = study.train(&engine, &mut |event| match event {
        Event::Started { run, done, of } => {
            bars.insert(run.name(), (progress.run(&run.label(), of, done), done, of));
        }
        Event::Progress { run, done } => {
            if let Some((bar, shown, of)) = bars.get_mut(&run.name()) {
                let msg = state::last_episode(&run_dir(dir, run))
                    .map(|(_, ret, mean_100)| format!("last {ret:>7.1}, mean100 {mean_100:>7.1}"))
                    .unwrap_or_default();
                bar.advance(done, *of, &msg);
                if let Some(total) = &total_bar {
                    total.inc(done.saturating_sub(*shown));
                }
                *shown = done;
            }
        }
        Event::Ended { run, how } => {
            if let Some((bar, shown, of)) = bars.remove(&run.name()) {
                if let (Some(total), Ended::Complete) = (&total_bar, how) {
                    // The stop rule may end a run early: its remaining episodes count done.
                    total.inc(of.saturating_sub(shown));
                }
                bar.finish(match how {
                    Ended::Complete => "finished",
                    Ended::Interrupted => "interrupted; checkpoint saved",
                    Ended::Failed => "failed",
                });
            }
        }
    })?;
    if let Some(bar) = &total_bar {
        bar.finish();
    }
    let failed = outcome.failures.len();
    if let Some(first) = outcome.failures.into_iter().next() {
        let more = if failed > 1 {
            format!(
                " ({} more runs failed; see their logs in {})",
                failed - 1,
                dir.join("logs").display()
            )
        } else {
            String::new()
        };
        return Err(anyhow::Error::new(first).context(format!(
            "a run failed{more}; the others are kept, and walker compare --resume {} retries what is left",
            dir.display()
        )));
    }
    if outcome.interrupted || interrupt.load(Ordering::SeqCst) {
        return Err(anyhow::anyhow!(
            "interrupted; checkpoints saved; continue with: walker compare --resume {}",
            dir.display()
        ));
    }
    Ok(())
}
