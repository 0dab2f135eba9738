//! The environment against Gymnasium's own output (tests/data/gym, scripts/gym_fixtures.py).
//!
//! Exact on every backend: course, obstacles, clouds, initial push. Close: the reset
//! observation (Box2D 2.4.1 and 2.3 differ slightly even at rest). Statistical: the
//! heuristic's returns, episode lengths and falls, seed for seed, since on 2.4.1 trajectories
//! diverge from Gymnasium's after a few steps (on r253 they must be equal).

use crate::common;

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

/// A paired comparison over the same seeds: the mean of `ours - theirs`, its standard
/// error, and that mean in standard errors.
struct Paired {
    mean: f64,
    se: f64,
    z: f64,
}

fn paired(ours: &[f64], theirs: &[f64]) -> Paired {
    let d: Vec<f64> = ours.iter().zip(theirs).map(|(a, b)| a - b).collect();
    let (mean, sd) = common::mean_std(&d);
    let se = sd / (d.len() as f64).sqrt();
    let z = if se > 0.0 { mean / se } else { 0.0 };
    Paired { mean, se, z }
}

/// McNemar's statistic for paired yes/no outcomes: of the seeds where exactly one side
/// fell, how far the split is from even, in standard errors.
fn mcnemar(ours: &[bool], theirs: &[bool]) -> (usize, usize, f64) {
    let only_ours = ours.iter().zip(theirs).filter(|(a, b)| **a && !**b).count();
    let only_theirs = ours.iter().zip(theirs).filter(|(a, b)| !**a && **b).count();
    let n = (only_ours + only_theirs) as f64;
    let z = if n > 0.0 {
        (only_ours as f64 - only_theirs as f64) / n.sqrt()
    } else {
        0.0
    };
    (only_ours, only_theirs, z)
}

/// The rule every mode is held to, on the same 200 seeds as Gymnasium (a course is the
/// same on both sides, so each seed is a pair):
/// * return, episode length and falls each within 3 standard errors of Gymnasium's, paired
///   per seed (returns and lengths: the standard error of the per-seed differences, which
///   measures how much the same course can come out differently on two physics; falls:
///   McNemar's test on the seeds where only one side fell);
/// * equivalence on the return, the quantity the study reports: the 95% interval of the
///   mean difference within 0.3 of the spread of Gymnasium's own returns over the courses
///   (an effect that small is below Cohen's "small", 0.2-0.5 standard deviations).
///
/// Returns why it fails, or None.
fn fidelity_rule(
    ours: &[common::EpisodeReturn],
    theirs: &[common::EpisodeReturn],
) -> Option<String> {
    let col = |rows: &[common::EpisodeReturn], f: fn(&common::EpisodeReturn) -> f64| {
        rows.iter().map(f).collect::<Vec<f64>>()
    };
    let ret = paired(&col(ours, |r| r.ret), &col(theirs, |r| r.ret));
    let len = paired(
        &col(ours, |r| r.steps as f64),
        &col(theirs, |r| r.steps as f64),
    );
    let fell = |rows: &[common::EpisodeReturn]| rows.iter().map(|r| r.fell).collect::<Vec<_>>();
    let (only_ours, only_theirs, fall_z) = mcnemar(&fell(ours), &fell(theirs));
    let (_, spread) = common::mean_std(&col(theirs, |r| r.ret));
    let margin = 0.3 * spread;
    let mut why = Vec::new();
    if ret.z.abs() > 3.0 {
        why.push(format!(
            "return differs by {:.1} (z = {:.2})",
            ret.mean, ret.z
        ));
    }
    if ret.mean.abs() + 1.96 * ret.se > margin {
        why.push(format!(
            "return difference {:.1} +- {:.1} (95%) reaches past {margin:.1} = 0.3 x Gymnasium's spread",
            ret.mean,
            1.96 * ret.se
        ));
    }
    if len.z.abs() > 3.0 {
        why.push(format!(
            "episode length differs by {:.0} steps (z = {:.2})",
            len.mean, len.z
        ));
    }
    if fall_z.abs() > 3.0 {
        why.push(format!(
            "falls: {only_ours} seeds fell only here, {only_theirs} only in Gymnasium (z = {fall_z:.2})"
        ));
    }
    (!why.is_empty()).then(|| why.join("; "))
}

fn describe(name: &str, ours: &[common::EpisodeReturn], theirs: &[common::EpisodeReturn]) {
    let rets = |rows: &[common::EpisodeReturn]| rows.iter().map(|r| r.ret).collect::<Vec<_>>();
    let falls = |rows: &[common::EpisodeReturn]| rows.iter().filter(|r| r.fell).count();
    let ret = paired(&rets(ours), &rets(theirs));
    let len = paired(
        &ours.iter().map(|r| r.steps as f64).collect::<Vec<_>>(),
        &theirs.iter().map(|r| r.steps as f64).collect::<Vec<_>>(),
    );
    let (mo, so) = common::mean_std(&rets(ours));
    let (mt, st) = common::mean_std(&rets(theirs));
    println!(
        "heuristic {name}, {} seeds: ours {mo:.1} +- {so:.1}, Gymnasium {mt:.1} +- {st:.1}; paired return difference {:.1} (se {:.1}, z {:.2}); length {:.0} (se {:.0}, z {:.2}); falls {} vs {}",
        ours.len(), ret.mean, ret.se, ret.z, len.mean, len.se, len.z, falls(ours), falls(theirs)
    );
}

#[test]
fn heuristic_episodes_match_gymnasium_seed_for_seed_within_sampling_error() {
    let fixtures = common::heuristic_returns();
    for (name, theirs, hardcore) in [
        ("normal", &fixtures.normal, false),
        ("hardcore", &fixtures.hardcore, true),
    ] {
        assert_eq!(theirs.len(), 200, "{name}: the fixture's seeds");
        let ours: Vec<common::EpisodeReturn> = theirs
            .iter()
            .map(|r| common::heuristic_episode(r.seed, hardcore, 1.0))
            .collect();
        describe(name, &ours, theirs);
        if walker::physics::GYM_EXACT {
            // Gymnasium's own physics: every episode is the same episode.
            for (o, t) in ours.iter().zip(theirs.iter()) {
                assert_eq!(
                    (o.ret, o.steps, o.fell),
                    (t.ret, t.steps, t.fell),
                    "{name} seed {}",
                    t.seed
                );
            }
            continue;
        }
        if let Some(why) = fidelity_rule(&ours, theirs) {
            panic!("{name}: {why}");
        }
        // The rule has power: a walker whose motors are 10% weaker fails it, in either mode.
        let weaker: Vec<common::EpisodeReturn> = theirs
            .iter()
            .map(|r| common::heuristic_episode(r.seed, hardcore, 0.9))
            .collect();
        describe(&format!("{name}, motors 10% weaker"), &weaker, theirs);
        let why = fidelity_rule(&weaker, theirs);
        assert!(
            why.is_some(),
            "{name}: a walker with motors 10% weaker passes the rule"
        );
        println!("{name}, motors 10% weaker: rejected: {}", why.unwrap());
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
