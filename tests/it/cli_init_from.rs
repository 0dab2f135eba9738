//! `walker train --init-from`: a run's networks start as another finished run's, each file
//! recorded with its hash, for TD3 and for SAC (its temperature too); another algorithm's
//! run, or other network shapes, are refused before anything is written.

use crate::common;

use std::fs;
use std::path::Path;

use common::cli::{ok, refused, train, walker};
use serde_json::Value;

/// A run's checkpoint state (state.json).
fn state_of(run: &Path) -> Value {
    serde_json::from_str(&fs::read_to_string(run.join("checkpoint/state.json")).unwrap()).unwrap()
}

/// One episode of `algo` in `run` (seed 7) that never updates (learning starts past it), so
/// that its checkpoint holds the networks it started from; with `--init-from source` when
/// given.
fn one_episode_without_updates(algo: &str, run: &Path, source: Option<&Path>) {
    let mut extra = vec!["--seed", "7", "--set", "learning_starts=4000"];
    if let Some(source) = source {
        extra.extend(["--init-from", source.to_str().unwrap()]);
    }
    ok(&train(algo, run, 1, &extra));
    assert_eq!(state_of(run)["updates"], 0, "{}: it learned", run.display());
}

/// Each of `networks` in `run`'s checkpoint is the source's file, and config.toml records
/// that file's hash.
fn started_as(run: &Path, source: &Path, networks: &[&str]) {
    let config = fs::read_to_string(run.join("config.toml")).unwrap();
    let v: toml::Value = toml::from_str(&config).unwrap();
    for network in networks {
        let name = format!("{network}.safetensors");
        let source_file = source.join("checkpoint").join(&name);
        assert_eq!(
            fs::read(run.join("checkpoint").join(&name)).unwrap(),
            fs::read(&source_file).unwrap(),
            "{network} differs from the source's"
        );
        let sha = v["init_from"]["sha256"][network].as_str().unwrap();
        assert_eq!(
            sha,
            walker::files::sha256_of(&source_file).unwrap(),
            "{network}"
        );
    }
}

/// SAC's `--init-from` through the same table: its four files (the actor, the critics, their
/// target and the temperature) start as the source run's, recorded with their hashes, and a
/// TD3 checkpoint is refused for it.
#[test]
fn init_from_starts_sac_from_another_sac_runs_networks_and_temperature() {
    let dir = tempfile::tempdir().unwrap();
    let source = dir.path().join("pretrained");
    ok(&train("sac", &source, 6, &[]));
    assert!(
        state_of(&source)["updates"].as_u64().unwrap() > 0,
        "the source never learned: the test could not tell its networks from fresh ones"
    );
    let (run, fresh) = (dir.path().join("from"), dir.path().join("fresh"));
    one_episode_without_updates("sac", &run, Some(&source));
    let networks = ["actor", "critic", "critic_target", "log_alpha"];
    started_as(&run, &source, &networks);
    // The same run without --init-from: each of its files differs, so that the equal files
    // above are the source's and not a fresh start's.
    one_episode_without_updates("sac", &fresh, None);
    for network in networks {
        let read = |d: &Path| fs::read(d.join(format!("checkpoint/{network}.safetensors")));
        assert_ne!(read(&fresh).unwrap(), read(&run).unwrap(), "{network}");
    }
    let td3 = dir.path().join("td3");
    ok(&train("td3", &td3, 1, &[]));
    let out = train(
        "sac",
        &dir.path().join("x"),
        1,
        &["--init-from", td3.to_str().unwrap()],
    );
    let err = refused(&out, "td3 run, not sac");
    assert!(err.contains(td3.to_str().unwrap()), "{err}");
}

#[test]
fn init_from_starts_the_four_networks_from_another_runs_checkpoint() {
    let dir = tempfile::tempdir().unwrap();
    let source = dir.path().join("pretrained");
    ok(&train("td3", &source, 2, &[]));
    let run = dir.path().join("from");
    // No updates in the new run (one episode, at most 1600 steps, never fills the buffer
    // past learning_starts), so its checkpoint holds the networks it started from; the
    // replay buffer starts afresh (one episode's transitions, not the source's).
    one_episode_without_updates("td3", &run, Some(&source));
    started_as(
        &run,
        &source,
        &["actor", "actor_target", "critic", "critic_target"],
    );
    let config = fs::read_to_string(run.join("config.toml")).unwrap();
    assert!(
        config.contains("[init_from]") && config.contains("actor_target = \""),
        "{config}"
    );
    // Another algorithm, or other network shapes: refused, naming both, nothing created.
    let out = train(
        "ddpg",
        &dir.path().join("x"),
        1,
        &["--init-from", source.to_str().unwrap()],
    );
    let err = refused(&out, "td3 run, not ddpg");
    assert!(err.contains(source.to_str().unwrap()), "{err}");
    let wide = dir.path().join("wide");
    let out = walker()
        .args([
            "train",
            "td3",
            "--episodes",
            "1",
            "--set",
            "actor_hidden=[64, 64]",
            "--out",
        ])
        .arg(&wide)
        .args(["--init-from", source.to_str().unwrap()])
        .output()
        .unwrap();
    let err = refused(&out, "shape");
    assert!(
        err.contains("[32, 24]") && err.contains("[64, 24]"),
        "{err}"
    );
    assert!(
        !wide.join("config.toml").exists(),
        "a refused run wrote its config"
    );
}
