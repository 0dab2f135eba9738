//! `walker compare --engine slurm` against a real Slurm: munged, slurmctld and slurmd on
//! this host, started by `scripts/slurm/start` when they are not running, and then stopped
//! by `scripts/slurm/stop` once the last Slurm test of this binary is done (daemons that
//! were running before are left running). Skipped, with the reason printed, only where
//! `sbatch` is not installed.

use crate::common;

use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Mutex;
use std::time::{Duration, Instant};

use common::cli::{checkpointed_episode, ok, same, walker, SMALL};

/// The local cluster while the tests use it: how many hold a [`Cluster`], its SLURM_CONF,
/// and whether this binary started the daemons (then it stops them too).
struct Shared {
    users: usize,
    conf: Option<String>,
    started_here: bool,
}

static SHARED: Mutex<Shared> = Mutex::new(Shared {
    users: 0,
    conf: None,
    started_here: false,
});

/// A test's hold on the local cluster; the last one dropped (a failed test's too, while
/// it unwinds) stops the daemons if this binary started them. The test harness ends the
/// process without running destructors of statics, so the count is what knows the end.
struct Cluster {
    conf: String,
}

impl Cluster {
    fn conf(&self) -> &str {
        &self.conf
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        let mut shared = SHARED.lock().unwrap_or_else(|e| e.into_inner());
        shared.users -= 1;
        if shared.users == 0 && shared.started_here {
            let script = scripts_slurm("stop");
            let stopped = Command::new("bash")
                .arg(&script)
                .status()
                .is_ok_and(|s| s.success());
            if !stopped {
                eprintln!(
                    "{} failed: the Slurm daemons may still run",
                    script.display()
                );
            }
            // A test that starts later starts them again.
            shared.started_here = false;
            shared.conf = None;
        }
    }
}

fn scripts_slurm(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scripts/slurm")
        .join(name)
}

/// Whether the daemons whose PIDs `scripts/slurm/start` records are all running, the test
/// `start` itself makes: then it starts nothing, and they are not this binary's to stop.
fn already_running() -> bool {
    let dir = std::env::var_os("WALKER_SLURM_DIR")
        .map_or_else(|| PathBuf::from("/tmp/walker-slurm"), PathBuf::from);
    ["munged", "slurmctld", "slurmd"].iter().all(|daemon| {
        fs::read_to_string(dir.join(format!("{daemon}.pid")))
            .ok()
            .and_then(|t| t.trim().parse::<u32>().ok())
            .is_some_and(|pid| Path::new(&format!("/proc/{pid}")).exists())
    })
}

/// The local cluster, started if it is not running; None without Slurm.
fn cluster() -> Option<Cluster> {
    let found = Command::new("sh")
        .args(["-c", "command -v sbatch"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !found {
        eprintln!(
            "skipping the Slurm tests: sbatch is not installed (bash scripts/setup installs Slurm)"
        );
        return None;
    }
    let mut shared = SHARED.lock().unwrap_or_else(|e| e.into_inner());
    if shared.conf.is_none() {
        let ours = !already_running();
        let script = scripts_slurm("start");
        let out = Command::new("bash").arg(&script).output().unwrap();
        shared.started_here = ours;
        if !out.status.success() {
            // Whatever it got running before it failed is this binary's to stop.
            if ours {
                let _ = Command::new("bash").arg(scripts_slurm("stop")).status();
                shared.started_here = false;
            }
            panic!(
                "{} failed: {}",
                script.display(),
                String::from_utf8_lossy(&out.stderr)
            );
        }
        let text = String::from_utf8_lossy(&out.stdout);
        let conf = text
            .lines()
            .find_map(|l| l.strip_prefix("export SLURM_CONF="))
            .expect("start prints the SLURM_CONF line")
            .to_string();
        shared.conf = Some(conf);
    }
    shared.users += 1;
    let conf = shared.conf.clone().expect("set above");
    Some(Cluster { conf })
}

fn slurm_cmd(conf: &str, program: &str) -> Command {
    let mut cmd = Command::new(program);
    cmd.env("SLURM_CONF", conf);
    cmd
}

fn compare(conf: &str) -> assert_cmd::Command {
    let mut cmd = walker();
    cmd.env("SLURM_CONF", conf);
    cmd
}

fn study(out: &Path, seeds: &str, episodes: &str) -> Vec<String> {
    let mut args: Vec<String> = [
        "compare",
        "td3",
        "--episodes",
        episodes,
        "--seeds",
        seeds,
        "--test-episodes",
        "1",
        "--checkpoint-every",
        "1",
        "--quiet",
        "--out",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    args.push(out.display().to_string());
    args.extend(SMALL.iter().map(|s| s.to_string()));
    args
}

fn job_of(out: &Path) -> String {
    let jobs = fs::read_to_string(out.join("slurm/jobs.tsv")).unwrap();
    jobs.lines()
        .last()
        .unwrap()
        .split('\t')
        .next()
        .unwrap()
        .to_string()
}

/// `squeue`'s state and reason of one array task ("" once it has left the queue).
fn task_state(conf: &str, task: &str) -> String {
    let out = slurm_cmd(conf, "squeue")
        .args(["-h", "-j", task, "-o", "%T %r"])
        .output()
        .unwrap();
    String::from_utf8_lossy(&out.stdout).trim().to_string()
}

/// Waits for `ready`, failing after `limit`. The limits only bound a test that hangs: a
/// task's episodes run on a loaded 2-core host at a fraction of their idle speed (a clean
/// clone's CI beside a build once took over 120 s for 5 episodes after a requeue), so they
/// are set well past what an idle host needs.
fn until(what: &str, limit: Duration, mut ready: impl FnMut() -> bool) {
    let start = Instant::now();
    while !ready() {
        assert!(start.elapsed() < limit, "waited {limit:?} for {what}");
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// A requeued task waits two minutes before it is eligible again; the tests do not.
fn release_when_requeued(conf: &str, task: &str) {
    until("the requeued task", Duration::from_secs(180), || {
        task_state(conf, task).starts_with("PENDING")
    });
    let status = slurm_cmd(conf, "scontrol")
        .args(["update", &format!("JobId={task}"), "StartTime=now"])
        .status()
        .unwrap();
    assert!(status.success());
}

fn run_files(dir: &Path, run: &str) -> PathBuf {
    dir.join(run)
}

#[test]
fn an_array_trains_the_same_run_folders_as_the_local_engine() {
    let Some(cluster) = cluster() else { return };
    let conf = cluster.conf();
    let dir = tempfile::tempdir().unwrap();
    let (local, array) = (dir.path().join("local"), dir.path().join("array"));
    ok(&walker().args(study(&local, "3", "3")).output().unwrap());
    let out = compare(conf)
        .args(study(&array, "3", "3"))
        .args(["--engine", "slurm", "--wait"])
        .output()
        .unwrap();
    ok(&out);
    for seed in 0..3 {
        let run = format!("td3-seed{seed}");
        same(&run_files(&local, &run), &run_files(&array, &run));
        assert_eq!(
            fs::read_to_string(local.join(&run).join("config.toml")).unwrap(),
            fs::read_to_string(array.join(&run).join("config.toml")).unwrap()
        );
    }
    assert!(array.join("report.md").is_file());
    let script = fs::read_to_string(array.join("slurm/array.sbatch")).unwrap();
    assert!(script.contains("#SBATCH --array=0-2%3"), "{script}");
    let runs = fs::read_to_string(array.join("slurm/runs.tsv")).unwrap();
    assert_eq!(runs.lines().count(), 4, "{runs}");
    let status = compare(conf)
        .args(["compare", "--status"])
        .arg(&array)
        .output()
        .unwrap();
    ok(&status);
    let text = String::from_utf8_lossy(&status.stdout);
    assert_eq!(text.matches("done (3 episodes)").count(), 3, "{text}");
}

#[test]
fn a_task_warned_before_its_limit_or_requeued_ends_with_the_same_bits() {
    let Some(cluster) = cluster() else { return };
    let conf = cluster.conf();
    let dir = tempfile::tempdir().unwrap();
    let (local, array) = (dir.path().join("local"), dir.path().join("array"));
    let episodes = "120";
    ok(&walker()
        .args(study(&local, "1", episodes))
        .output()
        .unwrap());
    ok(&compare(conf)
        .args(study(&array, "1", episodes))
        .args(["--engine", "slurm"])
        .output()
        .unwrap());
    let task = format!("{}_0", job_of(&array));
    let run = array.join("td3-seed0");
    // The warning Slurm sends before a time limit (--signal=B:USR1@120), sent now.
    until("a few episodes", Duration::from_secs(300), || {
        checkpointed_episode(&run) >= 5
    });
    let status = slurm_cmd(conf, "scancel")
        .args(["--batch", "--signal=USR1", &task])
        .status()
        .unwrap();
    assert!(status.success());
    release_when_requeued(conf, &task);
    // Then a requeue from outside, as an admin or a preemption would.
    let first = checkpointed_episode(&run);
    until(
        "more episodes after the first requeue",
        Duration::from_secs(300),
        || checkpointed_episode(&run) >= first + 5,
    );
    let status = slurm_cmd(conf, "scontrol")
        .args(["requeue", &task])
        .status()
        .unwrap();
    assert!(status.success());
    release_when_requeued(conf, &task);
    ok(&compare(conf)
        .args(["compare", "--quiet", "--wait", "--resume"])
        .arg(&array)
        .output()
        .unwrap());
    assert!(
        checkpointed_episode(&run) == 120,
        "the run did not finish after its requeues"
    );
    same(&local.join("td3-seed0"), &run);
    let log = fs::read_to_string(slurm_log(&array)).unwrap();
    assert!(log.contains("requeueing"), "{log}");
    assert!(log.matches("td3-seed0, 120 episodes").count() >= 3, "{log}");
}

fn slurm_log(array: &Path) -> PathBuf {
    let logs = array.join("slurm/logs");
    fs::read_dir(&logs)
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.to_string_lossy().ends_with("_0.out"))
        .unwrap()
}

#[test]
fn a_failed_run_is_shown_with_its_log_and_resume_resubmits_only_it() {
    let Some(cluster) = cluster() else { return };
    let conf = cluster.conf();
    let dir = tempfile::tempdir().unwrap();
    let array = dir.path().join("array");
    ok(&compare(conf)
        .args(study(&array, "2", "2"))
        .args(["--engine", "slurm", "--wait"])
        .output()
        .unwrap());
    // Seed 1's replay buffer truncated: its folder reads as what it says (an edited
    // metrics.csv is refused before anything is submitted), but its `walker train --resume`
    // cannot load the checkpoint, and the run fails.
    let replay = array.join("td3-seed1/checkpoint/replay.safetensors");
    let kept = fs::read(&replay).unwrap();
    fs::write(&replay, &kept[..kept.len() / 2]).unwrap();
    let more = compare(conf)
        .args([
            "compare",
            "--quiet",
            "--wait",
            "--episodes",
            "3",
            "--resume",
        ])
        .arg(&array)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&more.stderr);
    assert_eq!(more.status.code(), Some(1), "{err}");
    assert!(
        err.contains("td3 seed 1") && err.contains("failed"),
        "{err}"
    );
    assert!(
        err.contains("replay.safetensors"),
        "the log's last lines say why: {err}"
    );
    assert_eq!(checkpointed_episode(&array.join("td3-seed0")), 3);
    let status = compare(conf)
        .args(["compare", "--status"])
        .arg(&array)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&status.stdout);
    assert!(text.contains("done (3 episodes)"), "{text}");
    assert!(
        text.contains("failed (checkpointed at episode 2)"),
        "{text}"
    );
    // Fixed, and resumed: only the failed run's task is submitted again.
    fs::write(&replay, kept).unwrap();
    ok(&compare(conf)
        .args(["compare", "--quiet", "--wait", "--resume"])
        .arg(&array)
        .output()
        .unwrap());
    assert_eq!(checkpointed_episode(&array.join("td3-seed1")), 3);
    let jobs = fs::read_to_string(array.join("slurm/jobs.tsv")).unwrap();
    assert!(jobs.trim_end().ends_with("\t1"), "{jobs}");
    assert!(array.join("report.md").is_file());
}

/// A study through the library on Slurm: `SlurmEngine` as the study's engine submits the
/// array, waits for it and reports each run's episodes; the runs are the in-process
/// engine's bits.
#[test]
fn a_study_through_the_library_trains_on_slurm_as_in_process() {
    use std::sync::atomic::AtomicBool;
    use walker::experiment::slurm::ArrayOptions;
    use walker::experiment::slurm_engine::SlurmEngine;
    use walker::study::{InProcess, Study};

    let Some(cluster) = cluster() else { return };
    let dir = tempfile::tempdir().unwrap();
    let (here, there) = (dir.path().join("here"), dir.path().join("slurm"));
    let stop = AtomicBool::new(false);
    let (study, _) = Study::create(&here, crate::study::plan(vec![0, 1], 2), false, &[]).unwrap();
    study
        .train(&InProcess { interrupt: &stop }, &mut |_| {})
        .unwrap();
    drop(study);
    let (study, _) = Study::create(&there, crate::study::plan(vec![0, 1], 2), false, &[]).unwrap();
    let engine = SlurmEngine {
        exe: PathBuf::from(env!("CARGO_BIN_EXE_walker")),
        options: ArrayOptions {
            parallel: 2,
            cpus_per_task: 1,
            time: "10:00".into(),
            sbatch: Vec::new(),
        },
        conf: Some(PathBuf::from(cluster.conf())),
        interrupt: &stop,
    };
    let mut shown = 0;
    let outcome = study
        .train(&engine, &mut |e| {
            if let walker::experiment::engine::Event::Progress { done, .. } = e {
                shown = shown.max(done);
            }
        })
        .unwrap();
    assert!(
        outcome.failures.is_empty() && !outcome.interrupted,
        "{outcome:?}"
    );
    assert_eq!(study.episodes_done(), (4, 4));
    assert_eq!(shown, 2, "the wait reported each run's episodes");
    study.report(&|_| {}, &stop).unwrap();
    for seed in 0..2 {
        let run = format!("td3-seed{seed}");
        same(&run_files(&here, &run), &run_files(&there, &run));
    }
}
