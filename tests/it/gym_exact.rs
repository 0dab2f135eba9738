//! With `--features gym-exact` (Box2D r253), Gymnasium's recorded episodes replay exactly:
//! every observation and reward within 1e-6 and the same termination step, in fresh envs and
//! in sequences of episodes in one env seeded once. The heuristic's returns then equal
//! Gymnasium's seed for seed.
#![cfg(feature = "gym-exact")]

use crate::common;

use walker::env::BipedalWalker;

#[test]
fn backend_is_r253() {
    assert_eq!(walker::physics::backend_name(), "box2d r253 (gym-exact)");
}

#[test]
fn recorded_episodes_replay_within_1e_6() {
    let mut worst_obs = 0.0f64;
    let mut worst_reward = 0.0f64;
    for set in common::episodes().sets {
        let mut env = BipedalWalker::new(set.hardcore).unwrap();
        for (k, ep) in set.episodes.iter().enumerate() {
            let (obs, _) = env.reset(ep.seed).unwrap();
            let tag = format!("{} episode {k}", set.name);
            for (i, (a, b)) in obs.iter().zip(&ep.reset_obs).enumerate() {
                assert!(
                    (a - b).abs() as f64 <= 1e-6,
                    "{tag} reset obs[{i}] {a} vs {b}"
                );
            }
            for (t, action) in ep.actions.iter().enumerate() {
                let s = env.step(action).unwrap();
                for (i, (a, b)) in s.obs.iter().zip(&ep.obs[t]).enumerate() {
                    let err = (*a as f64 - *b as f64).abs();
                    worst_obs = worst_obs.max(err);
                    assert!(err <= 1e-6, "{tag} step {t} obs[{i}] {a} vs {b}");
                }
                let err = (s.reward - ep.rewards[t]).abs();
                worst_reward = worst_reward.max(err);
                assert!(
                    err <= 1e-6,
                    "{tag} step {t} reward {} vs {}",
                    s.reward,
                    ep.rewards[t]
                );
                let last = t + 1 == ep.steps;
                assert_eq!(
                    s.terminated,
                    last && ep.terminated,
                    "{tag} step {t} terminated"
                );
                assert_eq!(
                    s.truncated,
                    last && ep.truncated,
                    "{tag} step {t} truncated"
                );
            }
        }
    }
    println!(
        "gym-exact: max observation error {worst_obs:.3e}, max reward error {worst_reward:.3e}"
    );
}

#[test]
fn heuristic_returns_equal_gymnasiums_seed_for_seed() {
    let fixtures = common::heuristic_returns();
    for (rows, hardcore) in [(&fixtures.normal, false), (&fixtures.hardcore, true)] {
        for row in rows.iter() {
            let (total, steps) = common::heuristic_return(row.seed, hardcore);
            assert_eq!(
                steps, row.steps,
                "seed {} hardcore {hardcore}: steps",
                row.seed
            );
            assert!(
                (total - row.ret).abs() < 1e-6,
                "seed {} hardcore {hardcore}: return {total} vs {}",
                row.seed,
                row.ret
            );
        }
    }
}

#[test]
fn rollout_with_recorded_actions_reproduces_gymnasium_through_the_cli() {
    use assert_cmd::Command;
    let dir = tempfile::tempdir().unwrap();
    for set in common::episodes().sets {
        let path = dir.path().join(format!("{}.actions", set.name));
        let text: Vec<String> = set
            .episodes
            .iter()
            .map(|ep| {
                ep.actions
                    .iter()
                    .map(|a| format!("{} {} {} {}\n", a[0], a[1], a[2], a[3]))
                    .collect::<String>()
            })
            .collect();
        std::fs::write(&path, text.join("\n")).unwrap();
        let mut cmd = Command::cargo_bin("walker").unwrap();
        cmd.args([
            "rollout",
            "--json",
            "--seed",
            &set.seed.to_string(),
            "--actions",
        ])
        .arg(&path);
        if set.hardcore {
            cmd.arg("--hardcore");
        }
        let out = cmd.output().unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let lines: Vec<serde_json::Value> = String::from_utf8_lossy(&out.stdout)
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect();
        let mut i = 0;
        for (k, ep) in set.episodes.iter().enumerate() {
            let reset = &lines[i];
            for (a, b) in reset["obs"].as_array().unwrap().iter().zip(&ep.reset_obs) {
                assert!(
                    (a.as_f64().unwrap() - *b as f64).abs() <= 1e-6,
                    "{} episode {k} reset",
                    set.name
                );
            }
            for (t, obs) in ep.obs.iter().enumerate() {
                let line = &lines[i + 1 + t];
                for (a, b) in line["obs"].as_array().unwrap().iter().zip(obs) {
                    assert!(
                        (a.as_f64().unwrap() - *b as f64).abs() <= 1e-6,
                        "{} episode {k} step {t}",
                        set.name
                    );
                }
                assert!((line["reward"].as_f64().unwrap() - ep.rewards[t]).abs() <= 1e-6);
            }
            let summary = &lines[i + 1 + ep.steps];
            assert_eq!(
                summary["steps"].as_u64().unwrap() as usize,
                ep.steps,
                "{} episode {k}",
                set.name
            );
            i += ep.steps + 2;
        }
        assert_eq!(i, lines.len());
    }
}
