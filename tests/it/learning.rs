//! Training learns: a short, deterministic TD3 run (tuned preset, 64-64 networks, 90,000
//! env steps, under a minute) whose periodic deterministic evaluations must beat the
//! untrained actor's on the same evaluation courses by 200, which takes walking. Results
//! are byte-identical on every CPU and kernel, so this is not a flaky test: it fails when
//! the learner stops learning. `scripts/learn_check.sh` is the long version (full-size
//! networks, 200,000 steps, walking).
//!
//! The tuned preset is the cheap place to see learning: its stored fall reward of -10 and
//! its 10,000 random steps first make TD3 walk within 70,000 steps even at 64-64 (measured:
//! 178 at 68,524 steps, 192 at 88,553, from an untrained -120), where the corrected preset
//! at 64-64 needs 150,000 steps to beat its untrained actor by 100 at all (-14 at 149,719).
//! The update is the same TD3 update either way.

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
            "train", "td3", "--preset", "tuned", "--quiet", "--seed", "0",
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
    // episode, at most 1600 steps, all of them among the 10,000 random steps).
    let untrained = dir.path().join("untrained");
    train(&untrained, &["--episodes", "1", "--eval-every", "1"]);
    let before = evals(&untrained)[0].2;
    let trained = dir.path().join("trained");
    train(
        &trained,
        &[
            "--episodes",
            "5000",
            "--max-env-steps",
            "90000",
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
    // The untrained actor falls (-100 and the torque it paid); a policy that only learned
    // not to fall stands until the time limit, near 0. Beating the untrained actor by 200
    // takes walking a good part of the course (300 is all of it).
    assert!(
        best.2 >= before + 200.0,
        "best evaluation {:.1} does not beat the untrained actor's {before:.1} by 200",
        best.2
    );
}
