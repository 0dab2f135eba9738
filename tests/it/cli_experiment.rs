//! `walker compare` as an experiment: the study's pretraining protocol, runs as their own
//! processes (an interrupt reaches them, a failed run is reported with its log and does not
//! stop the others), and resume across phases.

use crate::common;

use std::fs;
use std::path::Path;
use std::process::{Command, Stdio};

use common::cli::{checkpointed_episode, ok, same, walker, SMALL};

/// A run's config.toml with the comparison's folder written as `CMP`: the record of where
/// a measured run's networks came from names its own comparison.
fn config_of(run: &Path, cmp: &Path) -> String {
    fs::read_to_string(run.join("config.toml"))
        .unwrap()
        .replace(&cmp.display().to_string(), "CMP")
}

fn protocol(out: &Path) -> Command {
    let mut cmd = Command::new(assert_cmd::cargo::cargo_bin("walker"));
    cmd.args([
        "compare",
        "td3",
        "--pretrain-episodes",
        "40",
        "--episodes",
        "3",
        "--test-episodes",
        "1",
        "--checkpoint-every",
        "1",
        "--quiet",
        "--out",
    ])
    .arg(out)
    .args(SMALL);
    cmd
}

#[test]
fn the_pretraining_protocol_interrupted_and_resumed_equals_one_run_through() {
    let dir = tempfile::tempdir().unwrap();
    let whole = dir.path().join("whole");
    ok(&protocol(&whole).output().unwrap());
    let (pre, measured) = (whole.join("td3-seed0-pretrain"), whole.join("td3-seed0"));
    assert_eq!(checkpointed_episode(&pre), 40);
    assert_eq!(checkpointed_episode(&measured), 3);
    // The measured run started from the pretraining run's final networks, recorded with
    // their hashes; the report draws both phases and measures the second.
    let config = config_of(&measured, &whole);
    assert!(
        config.contains("checkpoint = \"../td3-seed0-pretrain\""),
        "{config}"
    );
    assert!(config.contains("actor_target = \""), "{config}");
    let report = fs::read_to_string(whole.join("report.md")).unwrap();
    assert!(report.contains("after 1500 of pretraining"), "{report}");
    let svg = fs::read_to_string(whole.join("curves.svg")).unwrap();
    assert!(
        svg.contains("TD3 (pretraining)"),
        "the curves lack the pretraining phase"
    );
    let plan = fs::read_to_string(whole.join("compare.toml")).unwrap();
    assert!(plan.contains("pretrain_episodes = 40"), "{plan}");
    // A measured run's folder gone: planned again from its pretraining run, the same bits.
    let kept = common::cli::files(&measured);
    fs::remove_dir_all(&measured).unwrap();
    ok(&walker()
        .args(["compare", "--quiet", "--resume"])
        .arg(&whole)
        .output()
        .unwrap());
    assert!(
        common::cli::files(&measured) == kept,
        "a re-planned run differs"
    );

    // Interrupted in the pretraining phase (the signal to compare alone: it passes it on
    // to the run's process), then resumed: the same bits in both phases.
    let cut = dir.path().join("cut");
    let child = protocol(&cut)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let pre_cut = cut.join("td3-seed0-pretrain");
    common::cli::signal_once_checkpointed(&child, &pre_cut, 1, "-INT");
    let result = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&result.stderr);
    assert_eq!(result.status.code(), Some(1), "{err}");
    assert!(err.contains("walker compare --resume"), "{err}");
    let stopped_at = checkpointed_episode(&pre_cut);
    assert!(
        stopped_at < 40,
        "the interrupt came too late to test anything"
    );
    ok(&walker()
        .args(["compare", "--quiet", "--resume"])
        .arg(&cut)
        .output()
        .unwrap());
    same(&pre, &pre_cut);
    same(&measured, &cut.join("td3-seed0"));
    assert_eq!(
        config_of(&measured, &whole),
        config_of(&cut.join("td3-seed0"), &cut)
    );
}

#[test]
fn a_failed_run_is_reported_with_its_log_and_the_others_finish() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("cmp");
    ok(&walker()
        .args([
            "compare",
            "ddpg",
            "td3",
            "--episodes",
            "1",
            "--test-episodes",
            "1",
        ])
        .args(["--checkpoint-every", "1", "--quiet", "--out"])
        .arg(&out)
        .args(SMALL)
        .output()
        .unwrap());
    // A truncated replay buffer: the folder's files read as what they say (an edited
    // metrics.csv is refused before anything starts: tests/it/cli_verify/edits.rs), but
    // `walker train --resume` cannot load the checkpoint, and the run fails.
    let replay = out.join("ddpg-seed0/checkpoint/replay.safetensors");
    let bytes = fs::read(&replay).unwrap();
    fs::write(&replay, &bytes[..bytes.len() / 2]).unwrap();
    let resumed = walker()
        .args([
            "compare",
            "--quiet",
            "--episodes",
            "2",
            "--jobs",
            "1",
            "--resume",
        ])
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&resumed.stderr);
    assert_eq!(resumed.status.code(), Some(1), "{err}");
    assert!(err.contains("ddpg seed 0 failed (exit code 2)"), "{err}");
    assert!(err.contains("logs/ddpg-seed0.log"), "{err}");
    assert!(
        err.contains("replay.safetensors"),
        "the log's last lines say why: {err}"
    );
    assert!(err.contains("walker compare --resume"), "{err}");
    assert_eq!(checkpointed_episode(&out.join("td3-seed0")), 2);
    assert_eq!(checkpointed_episode(&out.join("ddpg-seed0")), 1);
}

#[test]
fn a_grid_trains_every_combination_in_folders_named_from_its_values() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("sweep");
    ok(&walker()
        .args([
            "compare",
            "td3",
            "--episodes",
            "1",
            "--seeds",
            "2",
            "--test-episodes",
            "1",
        ])
        .args([
            "--grid",
            "tau=0.005,0.02",
            "--grid",
            "critic_hidden=[16, 16],[32, 32]",
        ])
        .args(["--quiet", "--out"])
        .arg(&out)
        .args([
            "--set",
            "actor_hidden=[32, 32]",
            "--set",
            "buffer_size=5000",
        ])
        .output()
        .unwrap());
    for tau in ["0.005", "0.02"] {
        for (hidden, name) in [("[16, 16]", "16x16"), ("[32, 32]", "32x32")] {
            for seed in 0..2 {
                let run = out.join(format!("td3-tau={tau}-critic_hidden={name}-seed{seed}"));
                let config = fs::read_to_string(run.join("config.toml")).unwrap();
                assert!(config.contains(&format!("tau = {tau}")), "{config}");
                let widths = hidden.trim_matches(['[', ']']).replace(", ", ",\n    ");
                assert!(config.contains(&widths), "{hidden} in {config}");
                assert_eq!(checkpointed_episode(&run), 1);
            }
        }
    }
    let report = fs::read_to_string(out.join("report.md")).unwrap();
    assert!(
        report.starts_with("# TD3 tau=0.005 critic_hidden=[16, 16] vs "),
        "{report}"
    );
    assert!(
        report.contains("| td3 tau=0.02 critic_hidden=[32, 32] seed 1 |"),
        "{report}"
    );
    assert!(
        report.contains("Not compared: this comparison is a sweep"),
        "{report}"
    );
    let plan = fs::read_to_string(out.join("compare.toml")).unwrap();
    assert!(plan.contains("[[grid]]"), "{plan}");

    // Refused before anything is written: an unknown field, a bad value, a field twice.
    for grid in [
        &["--grid", "tua=0.1,0.2"][..],
        &["--grid", "tau=0.1,fast"],
        &["--grid", "tau=0.1", "--grid", "tau=0.2"],
        &["--grid", "tau=0.1,0.1"],
        &["--grid", "tau=0.01,1e-2"],
        &["--grid", "actor_hidden=[8, 8],[8,8]"],
    ] {
        let bad = dir.path().join("bad");
        let refusal = walker()
            .args(["compare", "td3", "--episodes", "1", "--quiet", "--out"])
            .arg(&bad)
            .args(grid)
            .output()
            .unwrap();
        common::cli::refused(&refusal, "--grid");
        assert!(!bad.exists(), "{grid:?} left a folder behind");
    }
}

#[test]
fn a_dry_run_prints_the_array_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("array");
    let printed = walker()
        .args([
            "compare",
            "ddpg",
            "td3",
            "--episodes",
            "500",
            "--seeds",
            "5",
        ])
        .args([
            "--pretrain-episodes",
            "1500",
            "--engine",
            "slurm",
            "--dry-run",
        ])
        .args([
            "--parallel",
            "4",
            "--time",
            "6:00:00",
            "--sbatch=--partition=cpu",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    ok(&printed);
    let text = String::from_utf8_lossy(&printed.stdout);
    for line in [
        "#SBATCH --array=0-9%4",
        "#SBATCH --time=6:00:00",
        "#SBATCH --partition=cpu",
        "#SBATCH --signal=B:USR1@120",
        "#SBATCH --requeue",
        "train --quiet --episodes \"$episodes\" --resume \"$DIR/$run\"",
        "9\ttd3\t4\ttd3-seed4-pretrain:1500,td3-seed4:500",
    ] {
        assert!(text.contains(line), "{line} missing from:\n{text}");
    }
    assert!(!out.exists(), "--dry-run wrote {}", out.display());
    // The engine's own options are not the user's to override.
    let refused = walker()
        .args([
            "compare",
            "td3",
            "--episodes",
            "1",
            "--engine",
            "slurm",
            "--dry-run",
        ])
        .args(["--sbatch=--array=0-3", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    common::cli::refused(&refused, "--sbatch");
}
