//! The Slurm engine: the comparison's runs as one job array. walker writes the plan
//! (`DIR/slurm/runs.tsv`, one chain of runs a line) and the batch script
//! (`DIR/slurm/array.sbatch`), submits it with `sbatch --parsable`, and from then on only
//! reads the run folders and the queue (`squeue`): Slurm does the queueing, and accounting
//! (`sacct`) is not needed. A shared filesystem is assumed: every node sees `DIR` at the
//! same path, and the `walker` executable too.
//!
//! Each array task runs `walker train --resume RUN` for each run of its line, which resumes
//! from the run's checkpoint when it has one. Before its time limit Slurm sends the batch
//! shell SIGUSR1 (`--signal=B:USR1@120`); the script passes SIGTERM on to `walker train`,
//! which finishes its episode and checkpoints, and the script then requeues the task
//! (`scontrol requeue`). A run requeued any number of times ends with the same bits as one
//! never interrupted.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

use super::state::{self, RunState};
use super::{log_tail, run_dir, ComparePlan, ExperimentError};

pub const RUNS_FILE: &str = "runs.tsv";
pub const SCRIPT_FILE: &str = "array.sbatch";
/// Every submission: job id and the tasks it holds, one a line.
pub const JOBS_FILE: &str = "jobs.tsv";

/// What the array asks of Slurm.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ArrayOptions {
    /// Tasks running at once (`%P` of `--array`); 0 for no limit.
    pub parallel: usize,
    pub cpus_per_task: u32,
    /// `--time`, in Slurm's syntax (e.g. `12:00:00`).
    pub time: String,
    /// Further `#SBATCH` lines, passed through as given (`--partition=gpu`).
    pub sbatch: Vec<String>,
}

pub fn slurm_dir(dir: &Path) -> PathBuf {
    dir.join("slurm")
}

/// `runs.tsv`: a header, then per task its chain of runs as `FOLDER:EPISODES`, comma-separated.
pub fn runs_tsv(plan: &ComparePlan) -> String {
    let mut text = String::from("task\talgo\tseed\truns\n");
    for (task, chain) in plan.chains().iter().enumerate() {
        let runs: Vec<String> = chain
            .iter()
            .map(|r| format!("{}:{}", r.name(), plan.episodes_of(r)))
            .collect();
        let last = chain.last().expect("a chain has a run");
        let _ = writeln!(
            text,
            "{task}\t{}\t{}\t{}",
            last.algo,
            last.seed,
            runs.join(",")
        );
    }
    text
}

/// Single-quoted for bash.
fn quoted(s: &str) -> String {
    format!("'{}'", s.replace('\'', r"'\''"))
}

/// The batch script for the array over `tasks` tasks.
pub fn script(dir: &Path, exe: &Path, tasks: usize, options: &ArrayOptions) -> String {
    let slurm = slurm_dir(dir);
    let throttle = if options.parallel > 0 {
        format!("%{}", options.parallel)
    } else {
        String::new()
    };
    let mut s = String::from("#!/bin/bash\n");
    let _ = writeln!(s, "#SBATCH --job-name=walker-compare");
    let _ = writeln!(s, "#SBATCH --array=0-{}{throttle}", tasks.saturating_sub(1));
    let _ = writeln!(s, "#SBATCH --cpus-per-task={}", options.cpus_per_task);
    let _ = writeln!(s, "#SBATCH --time={}", options.time);
    let _ = writeln!(s, "#SBATCH --output={}/logs/%A_%a.out", slurm.display());
    let _ = writeln!(s, "#SBATCH --open-mode=append");
    // Warned two minutes before the limit, and put back in the queue after it.
    let _ = writeln!(s, "#SBATCH --signal=B:USR1@120");
    let _ = writeln!(s, "#SBATCH --requeue");
    for arg in &options.sbatch {
        let _ = writeln!(s, "#SBATCH {arg}");
    }
    let _ = write!(
        s,
        r#"
# Written by walker compare --engine slurm. Task k trains the runs of line k of runs.tsv in
# order, each with `walker train --resume`, which continues from its checkpoint when there
# is one (a requeued task starts again here). SIGUSR1 is Slurm's warning before the time
# limit: walker is asked to stop (it finishes its episode and checkpoints) and the task is
# requeued. SIGTERM (scancel, preemption, a requeue from outside) reaches walker from Slurm
# itself, which checkpoints the same way; Slurm decides what happens to the task.
set -uo pipefail
WALKER={walker}
DIR={dir}
chain=$(awk -F'\t' -v k="$SLURM_ARRAY_TASK_ID" 'NR > 1 && $1 == k {{print $4}}' "$DIR/slurm/{runs}")
if [ -z "$chain" ]; then
  echo "walker: no line for task $SLURM_ARRAY_TASK_ID in $DIR/slurm/{runs}" >&2
  exit 2
fi
warned=0
terminated=0
child=
trap 'warned=1; [ -n "$child" ] && kill -TERM "$child" 2>/dev/null' USR1
trap 'terminated=1' TERM
for step in ${{chain//,/ }}; do
  [ "$warned" -eq 1 ] || [ "$terminated" -eq 1 ] && break
  run="${{step%:*}}"
  episodes="${{step##*:}}"
  echo "walker: task $SLURM_ARRAY_TASK_ID (job $SLURM_JOB_ID): $run, $episodes episodes"
  "$WALKER" train --quiet --episodes "$episodes" --resume "$DIR/$run" &
  child=$!
  # A warning that came between two runs.
  [ "$warned" -eq 1 ] && kill -TERM "$child" 2>/dev/null
  # A trapped signal ends `wait` early: wait again until walker has checkpointed and exited.
  wait "$child"
  code=$?
  while kill -0 "$child" 2>/dev/null; do
    wait "$child"
    code=$?
  done
  child=
  [ "$warned" -eq 1 ] || [ "$terminated" -eq 1 ] && break
  if [ "$code" -ne 0 ]; then
    echo "walker: $run failed with exit code $code" >&2
    exit "$code"
  fi
done
if [ "$warned" -eq 1 ]; then
  echo "walker: warned before the time limit; checkpoint saved; requeueing ${{SLURM_ARRAY_JOB_ID}}_${{SLURM_ARRAY_TASK_ID}}"
  scontrol requeue "${{SLURM_ARRAY_JOB_ID}}_${{SLURM_ARRAY_TASK_ID}}"
  exit 0
fi
if [ "$terminated" -eq 1 ]; then
  echo "walker: terminated; checkpoint saved"
  exit 143
fi
"#,
        walker = quoted(&exe.display().to_string()),
        dir = quoted(&dir.display().to_string()),
        runs = RUNS_FILE,
    );
    s
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> ExperimentError + '_ {
    move |source| ExperimentError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Writes runs.tsv and array.sbatch into `DIR/slurm/` (and its logs folder).
pub fn write_array(
    dir: &Path,
    plan: &ComparePlan,
    exe: &Path,
    options: &ArrayOptions,
) -> Result<PathBuf, ExperimentError> {
    let slurm = slurm_dir(dir);
    let logs = slurm.join("logs");
    std::fs::create_dir_all(&logs).map_err(io(&logs))?;
    write_runs(dir, plan)?;
    let path = slurm.join(SCRIPT_FILE);
    let text = script(dir, exe, plan.chains().len(), options);
    crate::files::write_atomic(&path, text.as_bytes()).map_err(io(&path))?;
    Ok(path)
}

/// Writes runs.tsv for `plan` (again, on a resume that changed its episodes).
pub fn write_runs(dir: &Path, plan: &ComparePlan) -> Result<(), ExperimentError> {
    let runs = slurm_dir(dir).join(RUNS_FILE);
    crate::files::write_atomic(&runs, runs_tsv(plan).as_bytes()).map_err(io(&runs))
}

/// What a Slurm command said when it failed.
fn failed(what: &str, out: &std::process::Output) -> ExperimentError {
    ExperimentError::Slurm {
        command: what.to_string(),
        reason: format!(
            "{}{}",
            String::from_utf8_lossy(&out.stderr).trim(),
            match out.status.code() {
                Some(code) => format!(" (exit code {code})"),
                None => " (killed by a signal)".into(),
            }
        ),
    }
}

fn run_command(cmd: &mut Command, what: &str) -> Result<String, ExperimentError> {
    let out = cmd.output().map_err(|source| ExperimentError::Slurm {
        command: what.to_string(),
        reason: format!("cannot run it: {source} (is Slurm installed here?)"),
    })?;
    if !out.status.success() {
        return Err(failed(what, &out));
    }
    Ok(String::from_utf8_lossy(&out.stdout).into_owned())
}

/// A Slurm command, asking the cluster whose configuration is `conf` (None: the one the
/// environment's `SLURM_CONF` names, or the default).
fn slurm_command(program: &str, conf: Option<&Path>) -> Command {
    let mut cmd = Command::new(program);
    if let Some(conf) = conf {
        cmd.env("SLURM_CONF", conf);
    }
    cmd
}

/// Submits the array (all its tasks, or only `tasks`) to the cluster of `conf`; records and
/// returns the job id.
pub fn submit(
    dir: &Path,
    tasks: Option<&[usize]>,
    conf: Option<&Path>,
) -> Result<String, ExperimentError> {
    let slurm = slurm_dir(dir);
    let mut cmd = slurm_command("sbatch", conf);
    cmd.arg("--parsable");
    let list = tasks.map(|t| {
        t.iter()
            .map(|k| k.to_string())
            .collect::<Vec<_>>()
            .join(",")
    });
    if let Some(list) = &list {
        // On the command line it overrides the script's #SBATCH --array: keep its throttle.
        let script = std::fs::read_to_string(slurm.join(SCRIPT_FILE)).unwrap_or_default();
        let throttle = script
            .lines()
            .find_map(|l| l.strip_prefix("#SBATCH --array="))
            .and_then(|a| a.split_once('%'))
            .map(|(_, p)| format!("%{p}"))
            .unwrap_or_default();
        cmd.arg(format!("--array={list}{throttle}"));
    }
    cmd.arg(slurm.join(SCRIPT_FILE));
    let out = run_command(&mut cmd, "sbatch --parsable")?;
    // `--parsable` prints `JOBID` or `JOBID;CLUSTER`.
    let job = out
        .trim()
        .split(';')
        .next()
        .filter(|j| !j.is_empty() && j.bytes().all(|b| b.is_ascii_digit()))
        .ok_or_else(|| ExperimentError::Slurm {
            command: "sbatch --parsable".into(),
            reason: format!("printed '{}', not a job id", out.trim()),
        })?
        .to_string();
    let jobs = slurm.join(JOBS_FILE);
    let mut text = std::fs::read_to_string(&jobs).unwrap_or_else(|_| "job\ttasks\n".into());
    let all = format!("0-{}", task_count(dir)?.saturating_sub(1));
    let _ = writeln!(text, "{job}\t{}", list.unwrap_or(all));
    crate::files::write_atomic(&jobs, text.as_bytes()).map_err(io(&jobs))?;
    Ok(job)
}

fn task_count(dir: &Path) -> Result<usize, ExperimentError> {
    let path = slurm_dir(dir).join(RUNS_FILE);
    let text = std::fs::read_to_string(&path).map_err(io(&path))?;
    Ok(text
        .lines()
        .skip(1)
        .filter(|l| !l.trim().is_empty())
        .count())
}

/// The job ids submitted for this comparison, oldest first.
pub fn jobs(dir: &Path) -> Vec<String> {
    std::fs::read_to_string(slurm_dir(dir).join(JOBS_FILE))
        .unwrap_or_default()
        .lines()
        .skip(1)
        .filter_map(|l| l.split('\t').next())
        .filter(|j| !j.is_empty())
        .map(str::to_string)
        .collect()
}

/// Whether the comparison in `dir` was made for Slurm.
pub fn is_slurm(dir: &Path) -> bool {
    slurm_dir(dir).join(SCRIPT_FILE).is_file()
}

/// A task's place in the queue.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Queued {
    Pending,
    Running,
}

/// The comparison's tasks still in the queue (any of its submissions), by task index.
/// None for a published copy: its jobs ran on the cluster that made it, and their ids mean
/// nothing (or another job) to this machine's Slurm, if it has one.
pub fn queue(
    dir: &Path,
    plan: &ComparePlan,
    conf: Option<&Path>,
) -> Result<Vec<(usize, Queued, String)>, ExperimentError> {
    let jobs = jobs(dir);
    if jobs.is_empty() || super::is_published(dir, plan) {
        return Ok(Vec::new());
    }
    // One line per array task (-r), `TASK STATE JOBID_TASK`.
    let out = run_command(
        slurm_command("squeue", conf)
            .arg("-h")
            .arg("-r")
            .arg("-j")
            .arg(jobs.join(","))
            .arg("-o")
            .arg("%K %T %i"),
        "squeue",
    );
    // squeue fails for job ids it no longer knows: then nothing of them is queued.
    let out = match out {
        Ok(out) => out,
        Err(ExperimentError::Slurm { reason, .. }) if reason.contains("Invalid job id") => {
            String::new()
        }
        Err(e) => return Err(e),
    };
    let mut queued = Vec::new();
    for line in out.lines() {
        let f: Vec<&str> = line.split_whitespace().collect();
        let (Some(task), Some(st), Some(id)) = (f.first(), f.get(1), f.get(2)) else {
            continue;
        };
        let Ok(task) = task.parse::<usize>() else {
            continue;
        };
        let how = match *st {
            "RUNNING" | "COMPLETING" | "CONFIGURING" | "STAGE_OUT" | "SIGNALING" => Queued::Running,
            _ => Queued::Pending,
        };
        queued.push((task, how, id.to_string()));
    }
    Ok(queued)
}

/// Where a run stands, for `--status`.
#[derive(Debug, Clone, PartialEq)]
pub enum Status {
    Done {
        episodes: u64,
    },
    Running {
        episode: u64,
        of: u64,
    },
    Pending {
        episode: u64,
    },
    /// Not complete and not in the queue: its task failed, was cancelled, or never ran.
    Failed {
        episode: u64,
        log: Option<PathBuf>,
    },
    /// Its folder is not what the plan says (`verify::run_folder`): never counted as done,
    /// never resubmitted; what is wrong.
    Invalid {
        what: String,
    },
}

/// The latest array log of task `task`.
pub fn task_log(dir: &Path, task: usize) -> Option<PathBuf> {
    let logs = slurm_dir(dir).join("logs");
    let suffix = format!("_{task}.out");
    let mut found: Vec<(std::time::SystemTime, PathBuf)> = std::fs::read_dir(&logs)
        .ok()?
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().ends_with(&suffix))
        .filter_map(|e| Some((e.metadata().ok()?.modified().ok()?, e.path())))
        .collect();
    found.sort();
    found.pop().map(|(_, p)| p)
}

/// Per run of the plan, with its task: where it stands.
pub fn status(
    dir: &Path,
    plan: &ComparePlan,
    conf: Option<&Path>,
) -> Result<Vec<(super::RunSpec, usize, Status)>, ExperimentError> {
    let queued = queue(dir, plan, conf)?;
    let mut out = Vec::new();
    for (task, chain) in plan.chains().iter().enumerate() {
        let in_queue = queued.iter().find(|q| q.0 == task).map(|q| q.1);
        // The chain's first incomplete run is the one its task is on.
        let mut current_seen = false;
        for run in chain {
            let folder = run_dir(dir, run);
            let of = plan.episodes_of(run);
            // A run its task is writing is read as it goes; any other is verified.
            let live = matches!(in_queue, Some(Queued::Running)) && !current_seen;
            let now = if live {
                Ok(state::of_run(&folder, of))
            } else {
                state::check(dir, plan, run)
            };
            let now = match now {
                Ok(now) => now,
                Err(e) => {
                    current_seen = true;
                    out.push((
                        run.clone(),
                        task,
                        Status::Invalid {
                            what: e.to_string(),
                        },
                    ));
                    continue;
                }
            };
            let written = state::episodes_written(&folder).max(now.checkpointed());
            let status = match (now, in_queue) {
                (RunState::Complete { episode }, _) => Status::Done { episodes: episode },
                (_, Some(Queued::Running)) if !current_seen => Status::Running {
                    episode: written,
                    of,
                },
                (_, Some(_)) => Status::Pending { episode: written },
                (_, None) => Status::Failed {
                    episode: now.checkpointed(),
                    log: task_log(dir, task),
                },
            };
            if !matches!(status, Status::Done { .. }) {
                current_seen = true;
            }
            out.push((run.clone(), task, status));
        }
    }
    Ok(out)
}

/// The status table `walker compare --status` prints.
pub fn status_text(
    dir: &Path,
    rows: &[(super::RunSpec, usize, Status)],
    tail_lines: usize,
) -> String {
    let mut text = String::new();
    for (run, task, status) in rows {
        let what = match status {
            Status::Done { episodes } => format!("done ({episodes} episodes)"),
            Status::Running { episode, of } => format!("running (episode {episode} of {of})"),
            Status::Pending { episode } if *episode > 0 => {
                format!("pending (checkpointed at episode {episode})")
            }
            Status::Pending { .. } => "pending".into(),
            Status::Invalid { what } => format!("invalid: {what}"),
            Status::Failed { episode, log } => {
                let mut s = if *episode > 0 {
                    format!("failed (checkpointed at episode {episode})")
                } else {
                    "failed (no checkpoint)".to_string()
                };
                if let Some(log) = log {
                    let _ = write!(
                        s,
                        "; the end of {}:\n{}",
                        log.display(),
                        indent(&log_tail(log, tail_lines))
                    );
                } else {
                    s.push_str("; its task has no log (never ran?)");
                }
                s
            }
        };
        let _ = writeln!(text, "{:<28} task {task:<3} {what}", run.label());
    }
    let _ = dir;
    text
}

fn indent(text: &str) -> String {
    text.lines()
        .map(|l| format!("    {l}"))
        .collect::<Vec<_>>()
        .join("\n")
}

/// The tasks with a run that is neither done nor queued: what `--resume` resubmits.
pub fn to_resubmit(rows: &[(super::RunSpec, usize, Status)]) -> Vec<usize> {
    let mut tasks: Vec<usize> = rows
        .iter()
        .filter(|(_, _, s)| matches!(s, Status::Failed { .. }))
        .map(|(_, t, _)| *t)
        .collect();
    tasks.sort_unstable();
    tasks.dedup();
    tasks
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::agent::Algo;

    fn plan() -> ComparePlan {
        ComparePlan {
            algos: vec![Algo::Td3],
            seeds: vec![0, 1],
            episodes: 500,
            pretrain_episodes: 1500,
            test_episodes: 100,
            test_seed: 1000,
            grid: Vec::new(),
            settings: Default::default(),
            reused: Default::default(),
        }
    }

    #[test]
    fn runs_tsv_has_a_chain_a_line() {
        assert_eq!(
            runs_tsv(&plan()),
            "task\talgo\tseed\truns\n\
             0\ttd3\t0\ttd3-seed0-pretrain:1500,td3-seed0:500\n\
             1\ttd3\t1\ttd3-seed1-pretrain:1500,td3-seed1:500\n"
        );
    }

    #[test]
    fn the_script_asks_for_a_warning_requeues_and_passes_arguments_through() {
        let options = ArrayOptions {
            parallel: 3,
            cpus_per_task: 1,
            time: "2:00:00".into(),
            sbatch: vec!["--partition=gpu".into()],
        };
        let s = script(
            Path::new("/shared/cmp it's"),
            Path::new("/opt/walker"),
            10,
            &options,
        );
        for line in [
            "#SBATCH --array=0-9%3",
            "#SBATCH --cpus-per-task=1",
            "#SBATCH --time=2:00:00",
            "#SBATCH --output=/shared/cmp it's/slurm/logs/%A_%a.out",
            "#SBATCH --signal=B:USR1@120",
            "#SBATCH --requeue",
            "#SBATCH --partition=gpu",
            "WALKER='/opt/walker'",
            r"DIR='/shared/cmp it'\''s'",
            "scontrol requeue",
            "trap 'terminated=1' TERM",
        ] {
            assert!(s.contains(line), "{line} missing from:\n{s}");
        }
    }
}
