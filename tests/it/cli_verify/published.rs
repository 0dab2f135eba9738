//! Published folders: the README's table is what their summaries give, a published Slurm
//! copy never asks this machine's queue, no command writes into a published copy, and a
//! published SAC run replays byte for byte through its first updates.

use std::fs;
use std::path::Path;

use super::{copy_dir, stdout, verify};
use crate::common;
use common::cli::{ok, refused, walker};

/// The README's results table is, character for character, what `walker table` prints from
/// the published folders its opening marker names: a figure in the README that the files do
/// not give fails here.
#[test]
fn the_readmes_results_table_is_what_the_published_summaries_give() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let readme = fs::read_to_string(root.join("README.md")).unwrap();
    let (begin, end) = ("<!-- walker table ", "<!-- end of walker table -->");
    let start = readme
        .find(begin)
        .expect("README.md has no '<!-- walker table DIR... -->' marker");
    let marker = &readme[start + begin.len()..];
    let folders: Vec<&str> = marker[..marker.find("-->").unwrap()]
        .split_whitespace()
        .collect();
    assert!(!folders.is_empty(), "the marker names no folder");
    let body = start + readme[start..].find('\n').unwrap() + 1;
    let stop = readme
        .find(end)
        .expect("README.md's results table has no end marker");
    let out = walker()
        .current_dir(root)
        .arg("table")
        .args(&folders)
        .output()
        .unwrap();
    ok(&out);
    let printed = String::from_utf8(out.stdout).unwrap();
    assert_eq!(
        &readme[body..stop],
        printed,
        "README.md's results table differs from `walker table {}` (bash scripts/readme_table.sh rewrites it)",
        folders.join(" ")
    );
}

#[test]
fn table_refuses_a_folder_without_a_summary() {
    let dir = tempfile::tempdir().unwrap();
    let out = walker().arg("table").arg(dir.path()).output().unwrap();
    refused(&out, "summary.json");
}

/// A published copy of a Slurm comparison keeps its `slurm/` files, whose job ids belong to
/// the cluster that made it: `--status` shows its runs from their folders and never asks this
/// machine's Slurm (here one that cannot even be configured) about them.
#[test]
fn status_of_a_published_slurm_copy_never_asks_the_queue() {
    let published =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/results/compare-thesis-5seeds");
    assert!(
        published.join("slurm/jobs.tsv").is_file(),
        "the published study was made with Slurm"
    );
    let dir = tempfile::tempdir().unwrap();
    let copy = dir.path().join("copy");
    copy_dir(&published, &copy);
    let out = walker()
        .args(["compare", "--status"])
        .arg(&copy)
        .env("SLURM_CONF", dir.path().join("no-such-slurm.conf"))
        .output()
        .unwrap();
    ok(&out);
    let text = stdout(&out);
    assert_eq!(text.matches("done (").count(), 10, "{text}");
    assert!(
        !String::from_utf8_lossy(&out.stderr).contains("squeue"),
        "{out:?}"
    );
    // Going on with it is refused as a published copy before anything Slurm-specific is
    // looked at (its path, here with a space no #SBATCH line takes; the queue).
    let spaced = dir.path().join("a copy");
    copy_dir(&published, &spaced);
    let err = refused(
        &walker()
            .args(["compare", "--quiet", "--resume"])
            .arg(&spaced)
            .env("SLURM_CONF", dir.path().join("no-such-slurm.conf"))
            .output()
            .unwrap(),
        "a published copy of a comparison",
    );
    assert!(!err.contains("squeue") && !err.contains("sinfo"), "{err}");
}

/// Lock files under `dir`, which a command that wrote nothing never leaves.
fn lock_files(dir: &Path) -> Vec<std::path::PathBuf> {
    let mut found = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else if p.file_name().is_some_and(|n| n == ".walker.lock") {
                found.push(p);
            }
        }
    }
    found
}

#[test]
fn a_published_copy_is_written_by_no_command() {
    let published =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/results/compare-thesis-protocol-td3");
    let dir = tempfile::tempdir().unwrap();
    let copy = dir.path().join("copy");
    copy_dir(&published, &copy);
    let before = common::cli::snapshot(&copy);
    let run = copy.join("td3-seed0");
    let attempts: Vec<(Vec<&str>, &Path, &str)> = vec![
        (vec!["compare", "--quiet", "--resume"], &copy, "--resume"),
        (
            vec!["compare", "--quiet", "--episodes", "600", "--resume"],
            &copy,
            "--resume",
        ),
        (
            vec![
                "compare",
                "td3",
                "--quiet",
                "--episodes",
                "3",
                "--force",
                "--out",
            ],
            &copy,
            "--force",
        ),
        (
            vec![
                "train",
                "td3",
                "--quiet",
                "--episodes",
                "2",
                "--force",
                "--out",
            ],
            &run,
            "--force",
        ),
        (
            vec!["train", "--quiet", "--episodes", "9999", "--resume"],
            &run,
            "--resume",
        ),
    ];
    for (args, target, flag) in attempts {
        let out = walker().args(&args).arg(target).output().unwrap();
        let e = refused(&out, "a published copy");
        assert!(e.contains(flag), "{args:?}: {e}");
        assert!(
            common::cli::snapshot(&copy) == before,
            "{args:?} changed the copy"
        );
        assert_eq!(
            lock_files(&copy),
            Vec::<std::path::PathBuf>::new(),
            "{args:?}"
        );
    }
    ok(&verify(&copy, &[]));
}

/// SAC learns only after 10,000 random steps, past the three episodes `--replay 3` retrains:
/// `--replay-learning 2` replays a published SAC run on through its second episode that
/// learned (its 19th episode crosses step 10,000, its 20th ends at 11,046: 1,046 updates)
/// byte for byte, so that a change to the products or to the update that moves one bit of
/// SAC's training fails here and in CI (`--replay-learning 1` on every published folder),
/// not only in a new study. (About 12 s: 1,046 updates of batch 256.)
#[test]
fn a_published_sac_run_replays_byte_for_byte_through_its_first_updates() {
    let run = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scripts/results/compare-td3-sac-3seeds/sac-seed0");
    let metrics = fs::read_to_string(run.join("metrics.csv")).unwrap();
    let learning: Vec<&str> = metrics
        .lines()
        .skip(1)
        .take(20)
        .filter(|row| !row.split(',').nth(6).unwrap_or("").is_empty())
        .collect();
    assert_eq!(
        learning.len(),
        2,
        "episodes 19 and 20 have updates: {learning:?}"
    );
    let out = verify(&run, &["--replay", "3", "--replay-learning", "2"]);
    ok(&out);
    assert!(
        stdout(&out).contains("first 20 episodes (2 of them learning) replayed byte for byte"),
        "{}",
        stdout(&out)
    );
}

/// The study's own runs, committed: the first episodes of TD3's and DDPG's seed 0 in
/// `compare-thesis-5seeds` retrained byte for byte against their published metrics.csv,
/// each of them learning (TD3's 2nd and 3rd episodes, 633 steps; DDPG's 1st, 138 steps of
/// updates), so that a change to TD3's or DDPG's update that moves one bit fails here too,
/// beside CI's `walker verify` of every published folder.
#[test]
fn the_studys_published_td3_and_ddpg_runs_replay_byte_for_byte() {
    let study = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/results/compare-thesis-5seeds");
    for (run, episodes) in [("td3-seed0", "3"), ("ddpg-seed0", "1")] {
        let dir = study.join(run);
        let metrics = fs::read_to_string(dir.join("metrics.csv")).unwrap();
        let last: usize = episodes.parse().unwrap();
        let learned = metrics
            .lines()
            .skip(1)
            .take(last)
            .filter(|row| !row.split(',').nth(6).unwrap_or("").is_empty())
            .count();
        assert!(
            learned > 0,
            "{run}: no update in its first {episodes} episodes"
        );
        let out = verify(&dir, &["--replay", episodes]);
        ok(&out);
        let want = format!("first {episodes} episodes replayed byte for byte");
        assert!(stdout(&out).contains(&want), "{run}: {}", stdout(&out));
    }
}
