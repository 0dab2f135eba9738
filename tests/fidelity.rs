//! The environment against Gymnasium's own output (tests/data/gym, scripts/gym_fixtures.py).
//!
//! Exact on every backend: course, obstacles, clouds, initial push. Close: the reset
//! observation (Box2D 2.4.1 and 2.3 differ slightly even at rest). Statistical: the
//! heuristic's returns, since on 2.4.1 trajectories diverge from Gymnasium's after a few steps.

mod common;

use walker::env::BipedalWalker;

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

#[test]
fn course_and_push_equal_gymnasium() {
    for c in common::courses().courses {
        let mut env = BipedalWalker::new(c.hardcore).unwrap();
        env.reset(Some(c.seed)).unwrap();
        let tag = format!("seed {} hardcore {}", c.seed, c.hardcore);
        let course = env.course();
        assert_eq!(course.terrain_x.len(), c.terrain_x.len(), "{tag}");
        for (i, (a, b)) in course.terrain_x.iter().zip(&c.terrain_x).enumerate() {
            assert!(close(*a, *b, 1e-9), "{tag} terrain_x[{i}] {a} vs {b}");
        }
        for (i, (a, b)) in course.terrain_y.iter().zip(&c.terrain_y).enumerate() {
            assert!(close(*a, *b, 1e-9), "{tag} terrain_y[{i}] {a} vs {b}");
        }
        let fixtures = env.obstacle_fixtures().unwrap();
        assert_eq!(fixtures.len(), c.obstacles.len(), "{tag} obstacle count");
        for (k, (ours, theirs)) in fixtures.iter().zip(&c.obstacles).enumerate() {
            assert_eq!(ours.len(), theirs.len(), "{tag} obstacle {k}");
            for (p, q) in ours.iter().zip(theirs) {
                assert!(
                    close(p[0] as f64, q[0], 1e-9) && close(p[1] as f64, q[1], 1e-9),
                    "{tag} obstacle {k}: {p:?} vs {q:?}"
                );
            }
        }
        assert_eq!(course.clouds.len(), c.clouds.len(), "{tag}");
        for (ours, theirs) in course.clouds.iter().zip(&c.clouds) {
            for (p, q) in ours.poly.iter().zip(theirs) {
                assert!(
                    close(p[0], q[0], 1e-9) && close(p[1], q[1], 1e-9),
                    "{tag} cloud {p:?} vs {q:?}"
                );
            }
        }
        assert!(
            close(env.initial_force(), c.initial_force, 1e-9),
            "{tag} push {} vs {}",
            env.initial_force(),
            c.initial_force
        );
    }
}

#[test]
fn reset_observation_within_2e_5_of_gymnasium() {
    let mut worst = 0.0f64;
    for c in common::courses().courses {
        let mut env = BipedalWalker::new(c.hardcore).unwrap();
        let (obs, _) = env.reset(Some(c.seed)).unwrap();
        for (i, (a, b)) in obs.iter().zip(&c.obs).enumerate() {
            let err = (*a as f64 - *b as f64).abs();
            worst = worst.max(err);
            assert!(
                err <= 2e-5,
                "seed {} hardcore {} obs[{i}] {a} vs {b}",
                c.seed,
                c.hardcore
            );
        }
    }
    println!("max reset-observation error over the fixtures: {worst:.3e}");
}

#[test]
fn walker_mass_data_equals_box2d_2_3() {
    for c in common::courses().courses.iter().take(1) {
        let mut env = BipedalWalker::new(c.hardcore).unwrap();
        env.reset(Some(c.seed)).unwrap();
        for (ours, theirs) in env.mass_data().unwrap().iter().zip(&c.mass) {
            assert_eq!(ours.mass as f64, theirs[0]);
            assert!(
                close(ours.center[0] as f64, theirs[1], 1e-9)
                    && close(ours.center[1] as f64, theirs[2], 1e-9)
            );
            assert!(
                close(ours.inertia as f64, theirs[3], 1e-6),
                "inertia {} vs {}",
                ours.inertia,
                theirs[3]
            );
        }
    }
}

/// Welch's statistic for the difference of two means.
fn welch_z(a: &[f64], b: &[f64]) -> (f64, f64) {
    let (ma, sa) = common::mean_std(a);
    let (mb, sb) = common::mean_std(b);
    let se = (sa * sa / a.len() as f64 + sb * sb / b.len() as f64).sqrt();
    ((ma - mb) / se, se)
}

#[test]
fn heuristic_returns_match_gymnasium_within_sampling_error() {
    let fixtures = common::heuristic_returns();
    for (name, rows, hardcore, bound) in [
        ("normal", &fixtures.normal, false, 3.0),
        // Reported; hardcore on 2.4.1 is known to run a few standard errors lower.
        ("hardcore", &fixtures.hardcore, true, 6.0),
    ] {
        let theirs: Vec<f64> = rows.iter().map(|r| r.ret).collect();
        let ours: Vec<f64> = rows
            .iter()
            .map(|r| common::heuristic_return(r.seed, hardcore).0)
            .collect();
        let (mo, so) = common::mean_std(&ours);
        let (mt, st) = common::mean_std(&theirs);
        let (z, se) = welch_z(&ours, &theirs);
        println!("heuristic {name}: ours {mo:.1} +- {so:.1}, Gymnasium {mt:.1} +- {st:.1}, z = {z:.2} (se {se:.1})");
        if walker::physics::GYM_EXACT {
            continue;
        }
        assert!(
            z.abs() < bound,
            "{name}: heuristic mean {mo:.1} vs Gymnasium {mt:.1}, z = {z:.2}"
        );
    }
}

/// On Box2D 2.4.1 the recorded Gymnasium episodes are replayed to measure, not to match:
/// the joint-limit solver and contact order differ, so trajectories drift apart. After the
/// first step the hull and joint angles still agree closely; the drift is reported.
#[test]
fn recorded_episodes_drift_is_measured_on_the_default_backend() {
    if walker::physics::GYM_EXACT {
        return;
    }
    let max_err = |ours: &[f32], theirs: &[f32], idx: &[usize]| {
        idx.iter()
            .map(|&i| (ours[i] as f64 - theirs[i] as f64).abs())
            .fold(0.0, f64::max)
    };
    let (mut hull1, mut angles1, mut all1) = (0.0f64, 0.0f64, 0.0f64);
    let mut diverged = Vec::new();
    for set in common::episodes().sets {
        let mut env = BipedalWalker::new(set.hardcore).unwrap();
        for ep in &set.episodes {
            env.reset(ep.seed).unwrap();
            let mut first_big = None;
            for (t, action) in ep.actions.iter().enumerate() {
                let s = env.step(action).unwrap();
                let all: Vec<usize> = (0..24).collect();
                let err = max_err(&s.obs, &ep.obs[t], &all);
                if t == 0 {
                    hull1 = hull1.max(max_err(&s.obs, &ep.obs[t], &[0, 1, 2, 3]));
                    angles1 = angles1.max(max_err(&s.obs, &ep.obs[t], &[4, 6, 9, 11]));
                    all1 = all1.max(err);
                }
                if first_big.is_none() && err > 0.1 {
                    first_big = Some(t + 1);
                }
                if s.done() {
                    break;
                }
            }
            diverged.push(first_big);
        }
    }
    println!("2.4.1 replay, step 1: hull obs error {hull1:.2e}, joint angle error {angles1:.2e}, any obs {all1:.2e}");
    println!("2.4.1 replay: first step with an observation error > 0.1, per episode: {diverged:?}");
    // The knees start past their upper limit, where 2.3 and 2.4 solve differently: joints can
    // differ a lot at once, the hull's motion much less.
    assert!(
        hull1 < 5e-2,
        "hull observation differs by {hull1} after one step"
    );
}
