//! Training learns: a short, deterministic TD3 run (corrected preset, 64-64 networks,
//! 155,000 env steps, about two minutes) whose periodic deterministic evaluations must
//! clearly beat the untrained actor's on the same evaluation courses. Results are
//! byte-identical on every CPU and kernel, so this is not a flaky test: it fails when the
//! learner stops learning. `scripts/learn_check.sh` is the long version (full-size
//! networks, 200,000 steps, walking).

use crate::common;

use std::fs;
use std::path::Path;

use common::cli::{ok, walker};

const NETWORKS: [&str; 4] = [
    "--set",
    "actor_hidden=[64, 64]",
    "--set",
    "critic_hidden=[64, 64]",
];

fn evals(dir: &Path) -> Vec<(u64, u64, f64)> {
    fs::read_to_string(dir.join("eval.csv"))
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (
                f[0].parse().unwrap(),
                f[1].parse().unwrap(),
                f[2].parse().unwrap(),
            )
        })
        .collect()
}

fn train(dir: &Path, extra: &[&str]) {
    let out = walker()
        .args([
            "train",
            "td3",
            "--preset",
            "corrected",
            "--quiet",
            "--seed",
            "0",
        ])
        .args([
            "--eval-episodes",
            "5",
            "--checkpoint-every",
            "1000",
            "--out",
        ])
        .arg(dir)
        .args(NETWORKS)
        .args(extra)
        .output()
        .unwrap();
    ok(&out);
}

#[test]
fn a_short_td3_run_clearly_beats_its_untrained_actor() {
    if walker::physics::GYM_EXACT {
        println!("skipped on the r253 backend: the learning check runs on the default backend, which made the published results");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    // The untrained actor: the same seed's networks, evaluated before any update (one
    // episode, at most 1600 steps, never fills the buffer past learning_starts).
    let untrained = dir.path().join("untrained");
    train(
        &untrained,
        &[
            "--episodes",
            "1",
            "--eval-every",
            "1",
            "--set",
            "learning_starts=40000",
        ],
    );
    let before = evals(&untrained)[0].2;
    let trained = dir.path().join("trained");
    train(
        &trained,
        &[
            "--episodes",
            "5000",
            "--max-env-steps",
            "155000",
            "--eval-every",
            "10",
        ],
    );
    let rows = evals(&trained);
    let best = rows.iter().copied().fold(
        (0, 0, f64::NEG_INFINITY),
        |b, r| if r.2 > b.2 { r } else { b },
    );
    println!(
        "untrained actor: {before:.1}; best of {} evaluations: {:.1} at episode {} ({} env steps)",
        rows.len(),
        best.2,
        best.0,
        best.1
    );
    // The fall penalty is 100; a policy that only learned not to fall stands until the
    // time limit and pays torque instead. Beating the untrained actor by 75 takes walking.
    assert!(
        best.2 >= before + 75.0,
        "best evaluation {:.1} does not clearly beat the untrained actor's {before:.1}",
        best.2
    );
}
