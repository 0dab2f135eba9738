//! `walker rollout` through the binary.

use crate::common;

use common::cli::{refused, walker};
use serde_json::Value;

fn json_lines(out: &[u8]) -> Vec<Value> {
    String::from_utf8_lossy(out)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

#[test]
fn heuristic_json_has_reset_steps_and_summary_with_gymnasiums_course() {
    let out = walker()
        .args(["rollout", "--seed", "3", "--policy", "heuristic", "--json"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let lines = json_lines(&out.stdout);
    let first = &lines[0];
    for key in [
        "seed",
        "hardcore",
        "initial_force",
        "terrain_x",
        "terrain_y",
        "obstacles",
        "obs",
    ] {
        assert!(first.get(key).is_some(), "missing {key}");
    }
    assert_eq!(first["seed"], 3);
    assert_eq!(first["terrain_x"].as_array().unwrap().len(), 200);
    assert_eq!(first["obs"].as_array().unwrap().len(), 24);
    let course = common::courses()
        .courses
        .into_iter()
        .find(|c| c.seed == 3 && !c.hardcore)
        .unwrap();
    assert_eq!(
        first["initial_force"].as_f64().unwrap(),
        course.initial_force
    );
    for (a, b) in first["terrain_y"]
        .as_array()
        .unwrap()
        .iter()
        .zip(&course.terrain_y)
    {
        assert_eq!(a.as_f64().unwrap(), *b);
    }
    let last = lines.last().unwrap();
    let steps = last["steps"].as_u64().unwrap() as usize;
    assert_eq!(lines.len(), steps + 2);
    let total: f64 = lines[1..=steps]
        .iter()
        .map(|l| l["reward"].as_f64().unwrap())
        .sum();
    assert!((total - last["return"].as_f64().unwrap()).abs() < 1e-9);
    let step = &lines[1];
    assert_eq!(step["t"], 1);
    assert_eq!(step["action"].as_array().unwrap().len(), 4);
    let end = &lines[steps];
    assert!(end["terminated"].as_bool().unwrap() || end["truncated"].as_bool().unwrap());
}

#[test]
fn steps_zero_prints_only_reset_and_summary_for_each_episode() {
    let out = walker()
        .args([
            "rollout",
            "--seed",
            "1",
            "--hardcore",
            "--policy",
            "random",
            "--episodes",
            "3",
            "--steps",
            "0",
            "--json",
        ])
        .output()
        .unwrap();
    assert!(out.status.success());
    let lines = json_lines(&out.stdout);
    assert_eq!(lines.len(), 6);
    assert_eq!(lines[0]["seed"], 1);
    assert!(
        lines[2]["seed"].is_null(),
        "later episodes continue the stream"
    );
    assert_eq!(lines[1]["steps"], 0);
    assert_ne!(lines[0]["terrain_y"], lines[2]["terrain_y"]);
}

#[test]
fn actions_file_replays_blocks_as_episodes() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("a.txt");
    std::fs::write(&path, "0 0 0 0\n0.5 0.5 0.5 0.5\n\n1 -1 1 -1\n").unwrap();
    let out = walker()
        .args(["rollout", "--seed", "2", "--json", "--actions"])
        .arg(&path)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let lines = json_lines(&out.stdout);
    assert_eq!(lines.len(), 2 + 2 + 1 + 2);
    assert_eq!(lines[2]["action"], serde_json::json!([0.5, 0.5, 0.5, 0.5]));
    assert_eq!(lines[3]["steps"], 2);
    assert_eq!(lines[6]["steps"], 1);
}

#[test]
fn human_summary_and_bad_input() {
    let out = walker()
        .args([
            "rollout", "--seed", "0", "--policy", "zero", "--steps", "10",
        ])
        .output()
        .unwrap();
    assert!(out.status.success());
    assert!(String::from_utf8_lossy(&out.stdout).contains("episode 0 (seed 0)"));

    walker().args(["rollout", "--seed", "x"]).assert().code(2);
    walker()
        .args(["rollout", "--seed", "1", "--policy", "dance"])
        .assert()
        .code(2);
    walker()
        .args(["rollout", "--seed", "1", "--episodes", "0"])
        .assert()
        .code(2);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.txt");
    std::fs::write(&path, "0 0 0 0\n1 2\n").unwrap();
    let out = walker()
        .args(["rollout", "--seed", "1", "--actions"])
        .arg(&path)
        .output()
        .unwrap();
    refused(&out, "bad.txt:2");
    let out = walker()
        .args(["rollout", "--seed", "1", "--actions", "/nonexistent/a.txt"])
        .output()
        .unwrap();
    refused(&out, "--actions /nonexistent/a.txt");
}
