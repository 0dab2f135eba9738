//! Running the `walker` binary and checking how it refuses bad input.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::Output;

use assert_cmd::Command;
use serde_json::Value;

pub fn walker() -> Command {
    Command::cargo_bin("walker").unwrap()
}

/// Bad input exits with 2 and a message naming what was wrong; returns that message.
pub fn refused(out: &Output, needle: &str) -> String {
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains(needle), "stderr lacks {needle:?}: {err}");
    err
}

/// Small networks and buffer: runs of a few episodes take seconds.
pub const SMALL: [&str; 6] = [
    "--set",
    "actor_hidden=[32, 32]",
    "--set",
    "critic_hidden=[32, 32]",
    "--set",
    "buffer_size=5000",
];

/// What SAC's `paper` preset needs beside [`SMALL`] to update within a few short episodes
/// (it acts at random and waits for 10,000 transitions first).
pub const SAC_SMALL: [&str; 6] = [
    "--set",
    "learning_starts=200",
    "--set",
    "random_steps=200",
    "--set",
    "batch_size=64",
];

/// The small settings of `algo`'s runs.
pub fn small(algo: &str) -> Vec<&'static str> {
    let mut args = SMALL.to_vec();
    if algo == "sac" {
        args.extend(SAC_SMALL);
    }
    args
}

pub fn train(algo: &str, out: &Path, episodes: u32, extra: &[&str]) -> std::process::Output {
    let mut cmd = walker();
    cmd.args([
        "train",
        algo,
        "--quiet",
        "--episodes",
        &episodes.to_string(),
        "--out",
    ])
    .arg(out)
    .args(small(algo))
    .args(extra);
    if !extra.contains(&"--checkpoint-every") {
        cmd.args(["--checkpoint-every", "1"]);
    }
    cmd.output().unwrap()
}

pub fn ok(out: &std::process::Output) {
    assert!(
        out.status.success(),
        "status {:?}\nstderr: {}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
}

pub fn files(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut out = Vec::new();
    for name in ["metrics.csv", "eval.csv"] {
        out.push((PathBuf::from(name), fs::read(dir.join(name)).unwrap()));
    }
    let mut ckpt: Vec<_> = fs::read_dir(dir.join("checkpoint"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    ckpt.sort();
    for p in ckpt {
        out.push((PathBuf::from(p.file_name().unwrap()), fs::read(&p).unwrap()));
    }
    out
}

pub fn same(a: &Path, b: &Path) {
    let (fa, fb) = (files(a), files(b));
    assert_eq!(fa.len(), fb.len());
    for ((na, da), (nb, db)) in fa.iter().zip(&fb) {
        assert_eq!(na, nb);
        assert!(
            da == db,
            "{} differs between {} and {}",
            na.display(),
            a.display(),
            b.display()
        );
    }
}

/// The episode of the run's checkpoint (0 when there is none yet).
pub fn checkpointed_episode(dir: &Path) -> u64 {
    fs::read_to_string(dir.join("checkpoint/state.json"))
        .ok()
        .and_then(|t| serde_json::from_str::<Value>(&t).ok())
        .and_then(|v| v["episode"].as_u64())
        .unwrap_or(0)
}

/// Every file under `dir` with its bytes, sorted by path (the lock file left out).
pub fn snapshot(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut all = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            // Who holds the folder's lock changes with every command; nothing else may.
            if p.file_name().is_some_and(|n| n == ".walker.lock") {
                continue;
            }
            if p.is_dir() {
                stack.push(p);
            } else {
                all.push((p.clone(), fs::read(&p).unwrap()));
            }
        }
    }
    all.sort();
    all
}

/// `walker train --quiet --resume DIR` (to the run's configured episodes).
pub fn resume(run: &Path) -> Output {
    walker()
        .args(["train", "--quiet", "--resume"])
        .arg(run)
        .output()
        .unwrap()
}

/// Waits (up to a minute) until the run in `run` has checkpointed `episode` episodes, then
/// sends `signal` (`-INT`, `-TERM`, ...) to `child` alone.
pub fn signal_once_checkpointed(
    child: &std::process::Child,
    run: &Path,
    episode: u64,
    signal: &str,
) {
    let start = std::time::Instant::now();
    while checkpointed_episode(run) < episode
        && start.elapsed() < std::time::Duration::from_secs(60)
    {
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    let status = std::process::Command::new("kill")
        .args([signal, &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success(), "kill {signal} {}", child.id());
}
