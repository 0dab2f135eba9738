//! `walker train`, `eval` and `act` through the binary: reproducibility, resume (also after
//! a kill), and refusal of bad input without touching what is on disk.

use crate::common;

use std::fs;
use std::path::PathBuf;
use std::process::Stdio;
use std::time::{Duration, Instant};

use common::cli::{checkpointed_episode, ok, refused, same, snapshot, train, walker, SMALL};
use serde_json::Value;

#[test]
fn same_command_twice_gives_byte_identical_metrics_and_checkpoints() {
    let dir = tempfile::tempdir().unwrap();
    for (algo, networks) in [
        ("td3", ["actor", "actor_target", "critic", "critic_target"]),
        ("ddpg", ["actor", "actor_target", "critic", "critic_target"]),
        ("sac", ["actor", "critic", "critic_target", "log_alpha"]),
    ] {
        let (a, b) = (
            dir.path().join(format!("{algo}-a")),
            dir.path().join(format!("{algo}-b")),
        );
        ok(&train(
            algo,
            &a,
            3,
            &["--eval-every", "2", "--eval-episodes", "2"],
        ));
        ok(&train(
            algo,
            &b,
            3,
            &["--eval-every", "2", "--eval-episodes", "2"],
        ));
        same(&a, &b);
        let metrics = fs::read_to_string(a.join("metrics.csv")).unwrap();
        let lines: Vec<&str> = metrics.lines().collect();
        assert_eq!(lines.len(), 4, "{metrics}");
        assert!(lines[0].starts_with("episode,env_steps,return,length,mean_10,mean_100"));
        for name in networks.into_iter().chain(["optimizer", "replay"]) {
            assert!(a
                .join("checkpoint")
                .join(format!("{name}.safetensors"))
                .is_file());
        }
        let config = fs::read_to_string(a.join("config.toml")).unwrap();
        assert!(
            config.contains("actor_hidden = [\n    32,")
                || config.contains("actor_hidden = [32, 32]"),
            "{config}"
        );
        assert!(
            fs::read_to_string(a.join("timing.csv"))
                .unwrap()
                .lines()
                .count()
                == 4
        );
        assert!(
            fs::read_to_string(a.join("eval.csv"))
                .unwrap()
                .lines()
                .count()
                == 2
        );
    }
}

#[test]
fn resumed_runs_equal_uninterrupted_ones() {
    let dir = tempfile::tempdir().unwrap();
    for algo in ["td3", "ddpg", "sac"] {
        let straight = dir.path().join(format!("{algo}-straight"));
        let split = dir.path().join(format!("{algo}-split"));
        ok(&train(algo, &straight, 4, &[]));
        ok(&train(algo, &split, 2, &[]));
        let out = walker()
            .args(["train", "--quiet", "--episodes", "4", "--resume"])
            .arg(&split)
            .output()
            .unwrap();
        ok(&out);
        same(&straight, &split);
    }
}

#[test]
fn a_run_killed_mid_episode_resumes_to_the_same_result() {
    // The killed run is asked for far more episodes than it will get, so the kill always
    // lands mid-run; it is then resumed to the straight run's length.
    const EPISODES: u64 = 30;
    let dir = tempfile::tempdir().unwrap();
    let straight = dir.path().join("straight");
    ok(&train("td3", &straight, EPISODES as u32, &[]));
    let killed = dir.path().join("killed");
    let bin = assert_cmd::cargo::cargo_bin("walker");
    let mut child = std::process::Command::new(bin)
        .args([
            "train",
            "td3",
            "--quiet",
            "--checkpoint-every",
            "1",
            "--episodes",
            "100000",
            "--out",
        ])
        .arg(&killed)
        .args(SMALL)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let start = Instant::now();
    while checkpointed_episode(&killed) < 2 && start.elapsed() < Duration::from_secs(120) {
        std::thread::sleep(Duration::from_millis(5));
    }
    child.kill().unwrap();
    let status = child.wait().unwrap();
    let at_kill = checkpointed_episode(&killed);
    // SIGKILL, not a finished run: no exit code, and episodes were still to come.
    assert_eq!(
        status.code(),
        None,
        "the run ended before the kill: {status:?}"
    );
    assert!(
        (2..EPISODES).contains(&at_kill),
        "killed with {at_kill} episodes checkpointed (the straight run has {EPISODES})"
    );
    let out = walker()
        .args([
            "train",
            "--quiet",
            "--episodes",
            &EPISODES.to_string(),
            "--resume",
        ])
        .arg(&killed)
        .output()
        .unwrap();
    ok(&out);
    same(&straight, &killed);
}

#[test]
fn a_swap_cut_short_recovers_from_checkpoint_old() {
    // A kill between moving the checkpoint aside and moving the new one into place leaves
    // `checkpoint.old` and a partial `checkpoint.tmp`: resume continues from the old one,
    // and the run ends as if nothing had happened.
    let dir = tempfile::tempdir().unwrap();
    let straight = dir.path().join("straight");
    let cut = dir.path().join("cut");
    ok(&train("td3", &straight, 4, &[]));
    ok(&train("td3", &cut, 2, &[]));
    fs::rename(cut.join("checkpoint"), cut.join("checkpoint.old")).unwrap();
    fs::create_dir(cut.join("checkpoint.tmp")).unwrap();
    fs::write(cut.join("checkpoint.tmp/actor.safetensors"), b"half a file").unwrap();
    let out = walker()
        .args(["train", "--quiet", "--episodes", "4", "--resume"])
        .arg(&cut)
        .output()
        .unwrap();
    ok(&out);
    same(&straight, &cut);
    for leftover in ["checkpoint.old", "checkpoint.tmp"] {
        assert!(!cut.join(leftover).exists(), "{leftover} left behind");
    }
}

#[test]
fn eval_and_act_work_on_a_run() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("td3");
    ok(&train("td3", &run, 2, &[]));
    let out = walker()
        .args(["eval", "--episodes", "3", "--json", "--checkpoint"])
        .arg(&run)
        .output()
        .unwrap();
    ok(&out);
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    for key in ["mean", "std", "min", "max", "episodes", "solved"] {
        assert!(v.get(key).is_some(), "missing {key}: {v}");
    }
    assert_eq!(v["episodes"], 3);
    assert_eq!(v["solved"], false);
    let text = walker()
        .args(["eval", "--episodes", "2", "--checkpoint"])
        .arg(run.join("checkpoint"))
        .output()
        .unwrap();
    ok(&text);
    assert!(String::from_utf8_lossy(&text.stdout).contains("not solved"));

    let obs = "[0,0,0,0,0,0,1,0,1,0,0,1,0,1,1,1,1,1,1,1,1,1,1,1]\n[0.1,0,0,0,0.2,0,1,0,0,0,0,1,0,1,0.5,1,1,1,1,1,1,1,1,1]\n";
    let out = walker()
        .args(["act", "--checkpoint"])
        .arg(&run)
        .write_stdin(obs)
        .output()
        .unwrap();
    ok(&out);
    let lines: Vec<Value> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 2);
    assert!(lines.iter().all(|a| a.as_array().unwrap().len() == 4));
    let out = walker()
        .args(["act", "--checkpoint"])
        .arg(&run)
        .write_stdin("[1,2,3]\n")
        .output()
        .unwrap();
    refused(&out, "line 1");
}

#[test]
fn act_runs_a_pytorch_saved_actor_as_it_is() {
    let data = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/torch");
    let (got, expected) = crate::common::torch::act_on_fixture("td3", "td3_actor");
    assert_eq!(got.len(), expected.len());
    for (a, b) in got.iter().zip(&expected) {
        assert!((a - b).abs() < 1e-5, "{a} vs {b}");
    }
    // The DDPG actor's file (with batch-norm buffers) read as TD3: refused, naming it.
    let out = walker()
        .args(["act", "--algo", "td3", "--actor"])
        .arg(data.join("ddpg_actor_state.safetensors"))
        .write_stdin("")
        .output()
        .unwrap();
    let err = refused(&out, "ddpg_actor_state.safetensors");
    assert!(err.contains("mu.weight"), "{err}");
}

#[test]
fn bad_checkpoints_are_refused_with_the_file_and_tensor_named_and_nothing_changes() {
    let dir = tempfile::tempdir().unwrap();
    let td3 = dir.path().join("td3");
    let ddpg = dir.path().join("ddpg");
    ok(&train("td3", &td3, 1, &[]));
    ok(&train("ddpg", &ddpg, 1, &[]));

    // A checkpoint of the other algorithm.
    let mixed = dir.path().join("mixed");
    fs::create_dir_all(&mixed).unwrap();
    fs::copy(ddpg.join("config.toml"), mixed.join("config.toml")).unwrap();
    fs::create_dir_all(mixed.join("checkpoint")).unwrap();
    for e in fs::read_dir(td3.join("checkpoint")).unwrap() {
        let p = e.unwrap().path();
        fs::copy(&p, mixed.join("checkpoint").join(p.file_name().unwrap())).unwrap();
    }
    let before = snapshot(&mixed);
    let out = walker()
        .args(["train", "--quiet", "--episodes", "3", "--resume"])
        .arg(&mixed)
        .output()
        .unwrap();
    refused(&out, "td3 checkpoint in a ddpg run");
    assert_eq!(snapshot(&mixed), before, "nothing on disk changed");

    // The same algorithm with other network sizes.
    let wide = dir.path().join("wide");
    fs::create_dir_all(wide.join("checkpoint")).unwrap();
    let config = fs::read_to_string(td3.join("config.toml"))
        .unwrap()
        .replace("32", "48");
    fs::write(wide.join("config.toml"), config).unwrap();
    // The run's own CSV files: the folder reads as the run it was, only its networks differ.
    for name in ["metrics.csv", "timing.csv", "eval.csv"] {
        fs::copy(td3.join(name), wide.join(name)).unwrap();
    }
    for e in fs::read_dir(td3.join("checkpoint")).unwrap() {
        let p = e.unwrap().path();
        fs::copy(&p, wide.join("checkpoint").join(p.file_name().unwrap())).unwrap();
    }
    let before = snapshot(&wide);
    let out = walker()
        .args(["train", "--quiet", "--episodes", "3", "--resume"])
        .arg(&wide)
        .output()
        .unwrap();
    let err = refused(&out, "actor.safetensors");
    assert!(
        err.contains("fc1.weight") && err.contains("[32, 24]"),
        "{err}"
    );
    assert_eq!(snapshot(&wide), before);

    // Truncated and corrupted files.
    let actor = td3.join("checkpoint/actor.safetensors");
    let bytes = fs::read(&actor).unwrap();
    fs::write(&actor, &bytes[..bytes.len() / 2]).unwrap();
    let before = snapshot(&td3);
    for args in [
        vec!["eval", "--episodes", "1", "--checkpoint"],
        vec!["act", "--checkpoint"],
    ] {
        let out = walker()
            .args(&args)
            .arg(&td3)
            .write_stdin("")
            .output()
            .unwrap();
        refused(&out, "actor.safetensors");
    }
    let out = walker()
        .args(["train", "--quiet", "--episodes", "2", "--resume"])
        .arg(&td3)
        .output()
        .unwrap();
    refused(&out, "actor.safetensors");
    assert_eq!(snapshot(&td3), before);
    fs::write(&actor, &bytes).unwrap();
    let state = td3.join("checkpoint/state.json");
    fs::write(&state, "{ not json").unwrap();
    let out = walker()
        .args(["eval", "--episodes", "1", "--checkpoint"])
        .arg(&td3)
        .output()
        .unwrap();
    refused(&out, "state.json");
}

#[test]
fn usage_errors_name_the_flag_and_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("r");
    ok(&train("td3", &run, 1, &[]));
    let before = snapshot(&run);
    let out = train("td3", &run, 1, &[]);
    refused(&out, "--out");
    assert_eq!(
        snapshot(&run),
        before,
        "an existing run is never overwritten"
    );
    let out = train("td3", &dir.path().join("x"), 1, &["--set", "tau=7"]);
    refused(&out, "'tau' = 7");
    let out = train("td3", &dir.path().join("y"), 1, &["--set", "nonsense=1"]);
    refused(&out, "'nonsense'");
    walker()
        .args(["train", "ppo", "--episodes", "1"])
        .assert()
        .code(2);
    let out = walker()
        .args(["train", "td3", "--episodes", "1", "--preset", "paper"])
        .output()
        .unwrap();
    refused(&out, "preset 'paper' has no settings for td3 (it has: sac)");
    // A field of another algorithm would be ignored: refused instead, naming whose it is,
    // from `--set` and from a file alike.
    let out = train(
        "td3",
        &dir.path().join("z"),
        1,
        &["--set", "alpha_lr=0.001"],
    );
    refused(
        &out,
        "--set 'alpha_lr=0.001': config field 'alpha_lr' is SAC's, which TD3 does not read",
    );
    let file = dir.path().join("ddpg.toml");
    std::fs::write(&file, "[ddpg]\npolicy_delay = 2\n").unwrap();
    let out = train(
        "ddpg",
        &dir.path().join("z"),
        1,
        &["--config", file.to_str().unwrap()],
    );
    refused(
        &out,
        "ddpg.toml: [ddpg]: config field 'policy_delay' is TD3's, which DDPG does not read",
    );
    assert!(
        !dir.path().join("z").exists(),
        "a refused run writes nothing"
    );
    walker()
        .args(["train", "td3", "--episodes", "1", "--preset", "lazy"])
        .assert()
        .code(2);
    walker()
        .args(["train", "td3", "--episodes", "0"])
        .assert()
        .code(2);
    let bad_config = dir.path().join("bad.toml");
    fs::write(&bad_config, "[td3]\nbatch = 5\n").unwrap();
    let out = walker()
        .args(["train", "td3", "--episodes", "1", "--config"])
        .arg(&bad_config)
        .output()
        .unwrap();
    refused(&out, "'batch'");
    let out = walker()
        .args(["eval", "--checkpoint", "/nonexistent/run"])
        .output()
        .unwrap();
    refused(&out, "/nonexistent/run");
}

#[test]
fn max_env_steps_bounds_a_run() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("bounded");
    ok(&train("td3", &run, 50, &["--max-env-steps", "300"]));
    let metrics = fs::read_to_string(run.join("metrics.csv")).unwrap();
    let rows: Vec<Vec<u64>> = metrics
        .lines()
        .skip(1)
        .map(|l| l.split(',').take(2).map(|v| v.parse().unwrap()).collect())
        .collect();
    let last = rows.last().unwrap();
    assert!(last[1] >= 300, "{metrics}");
    assert!(rows.len() < 50);
    assert!(
        rows[rows.len() - 2][1] < 300,
        "stops after the episode that reaches the bound"
    );
    assert_eq!(checkpointed_episode(&run), last[0]);
}

#[test]
fn the_tuned_preset_and_evaluations_by_env_steps_through_the_binary() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("tuned");
    ok(&train(
        "td3",
        &run,
        50,
        &[
            "--preset",
            "tuned",
            "--set",
            "random_steps=200",
            "--max-env-steps",
            "600",
            "--eval-every-steps",
            "250",
            "--eval-episodes",
            "1",
        ],
    ));
    let config = fs::read_to_string(run.join("config.toml")).unwrap();
    for line in [
        "preset = \"tuned\"",
        "eval_every_steps = 250",
        "random_steps = 200",
        "fall_reward = -10.0",
        "stop_mean_return = 0.0",
    ] {
        assert!(config.contains(line), "{line} not in {config}");
    }
    // An evaluation after each episode that passed 250 and 500 env steps, at its steps.
    let eval = fs::read_to_string(run.join("eval.csv")).unwrap();
    let steps: Vec<u64> = eval
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(1).unwrap().parse().unwrap())
        .collect();
    assert_eq!(steps.len(), 2, "{eval}");
    assert!(
        steps[0] >= 250 && steps[0] < 500 && steps[1] >= 500,
        "{eval}"
    );
    let state: Value =
        serde_json::from_str(&fs::read_to_string(run.join("checkpoint/state.json")).unwrap())
            .unwrap();
    let env_steps = state["env_steps"].as_u64().unwrap();
    assert_eq!(state["updates"].as_u64().unwrap(), env_steps - 200);
    let v = walker()
        .args(["verify", "--replay", "50"])
        .arg(&run)
        .output()
        .unwrap();
    ok(&v);
}
