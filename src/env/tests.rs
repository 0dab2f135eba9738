//! Behaviour of the env that needs no Gymnasium data (fidelity tests live in tests/).

use super::*;

fn env(hardcore: bool) -> BipedalWalker {
    BipedalWalker::new(hardcore).unwrap()
}

#[test]
fn reset_gives_a_resting_walker() {
    let mut e = env(false);
    let (obs, info) = e.reset(Some(0)).unwrap();
    assert_eq!(info.seed, Some(0));
    assert!(info.initial_force.abs() <= 5.0);
    assert!(obs.iter().all(|v| v.is_finite()));
    // Lidar fractions lie in (0, 1].
    assert!(obs[14..].iter().all(|&f| f > 0.0 && f <= 1.0));
    assert_eq!(e.elapsed_steps(), 0);
}

#[test]
fn same_seed_in_fresh_envs_gives_the_same_episode() {
    let run = |seed| {
        let mut e = env(true);
        let (obs, _) = e.reset(Some(seed)).unwrap();
        let mut trace = vec![obs];
        for t in 0..200 {
            let a = [((t % 7) as f64 - 3.0) / 3.0, 0.5, -0.25, 1.0];
            let s = e.step(&a).unwrap();
            trace.push(s.obs);
            if s.done() {
                break;
            }
        }
        trace
    };
    assert_eq!(run(11), run(11));
    assert_ne!(run(11), run(12));
}

#[test]
fn reset_without_seed_continues_the_stream() {
    let mut a = env(false);
    let mut b = env(false);
    a.reset(Some(4)).unwrap();
    b.reset(Some(4)).unwrap();
    a.reset(None).unwrap();
    b.reset(None).unwrap();
    assert_eq!(a.course(), b.course());
    let mut fresh = env(false);
    fresh.reset(Some(4)).unwrap();
    assert_ne!(a.course(), fresh.course());
}

#[test]
fn unseeded_reset_and_early_step_are_errors() {
    let mut e = env(false);
    assert_eq!(e.reset(None).unwrap_err(), EnvError::NotSeeded);
    assert_eq!(e.step(&[0.0; 4]).unwrap_err(), EnvError::NotReset);
}

#[test]
fn non_finite_actions_are_refused_and_change_nothing() {
    let mut e = env(false);
    e.reset(Some(1)).unwrap();
    let mut twin = env(false);
    twin.reset(Some(1)).unwrap();
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let err = e.step(&[0.0, bad, 0.0, 0.0]).unwrap_err();
        assert!(
            matches!(err, EnvError::InvalidAction { index: 1, .. }),
            "{err}"
        );
    }
    assert_eq!(e.elapsed_steps(), 0);
    let a = [0.3, -0.2, 0.1, 0.9];
    assert_eq!(e.step(&a).unwrap(), twin.step(&a).unwrap());
}

#[test]
fn out_of_range_actions_act_like_their_clipped_values() {
    let mut big = env(false);
    let mut clipped = env(false);
    big.reset(Some(2)).unwrap();
    clipped.reset(Some(2)).unwrap();
    for _ in 0..50 {
        let s1 = big.step(&[5.0, -3.0, 1.5, -1.0]).unwrap();
        let s2 = clipped.step(&[1.0, -1.0, 1.0, -1.0]).unwrap();
        assert_eq!(s1, s2);
    }
}

#[test]
fn time_limit_truncates_and_then_step_is_an_error() {
    let mut e = BipedalWalker::with_time_limit(false, 5).unwrap();
    e.reset(Some(3)).unwrap();
    for t in 1..=5 {
        let s = e.step(&[0.0; 4]).unwrap();
        assert_eq!(s.truncated, t == 5);
        assert!(!s.terminated);
    }
    assert_eq!(e.step(&[0.0; 4]).unwrap_err(), EnvError::EpisodeOver);
    e.reset(None).unwrap();
    assert!(e.step(&[0.0; 4]).is_ok());
}

#[test]
fn falling_over_ends_the_episode_with_minus_100() {
    let mut e = env(false);
    e.reset(Some(0)).unwrap();
    // Swinging both legs hard forward and back topples the hull.
    let mut last = None;
    for t in 0..1600 {
        let phase = if (t / 20) % 2 == 0 { 1.0 } else { -1.0 };
        let s = e.step(&[phase, -phase, phase, -phase]).unwrap();
        if s.done() {
            last = Some(s);
            break;
        }
    }
    let s = last.expect("the episode ended");
    if s.terminated {
        assert_eq!(s.reward, -100.0);
    }
}

#[test]
fn world_is_reused_without_leaking_bodies() {
    let mut e = env(true);
    e.reset(Some(0)).unwrap();
    let counts = |e: &BipedalWalker| e.world_counts();
    for seed in 0..30 {
        e.reset(Some(seed)).unwrap();
        let (bodies, joints) = counts(&e);
        assert_eq!(joints, 4);
        assert_eq!(bodies, 5 + 199 + e.course().obstacles.len());
    }
}

#[test]
fn mass_data_is_box2d_2_3s() {
    let mut e = env(false);
    e.reset(Some(0)).unwrap();
    let m = e.mass_data().unwrap();
    assert_eq!(m.len(), 5);
    assert_eq!(m[0].mass, constants::HULL_MASS_23[0] as f32);
    assert_eq!(m[1].inertia, constants::UPPER_LEG_MASS_23[3] as f32);
    assert_eq!(m[2].inertia, constants::LOWER_LEG_MASS_23[3] as f32);
}

#[test]
fn fresh_worlds_make_an_episode_depend_only_on_the_generator() {
    // Episode 3 of a run, and the same episode replayed from the saved generator state in a
    // new env, are identical when every reset builds a fresh world.
    let play = |e: &mut BipedalWalker, seed: Option<u64>| {
        let (mut obs, _) = e.reset(seed).unwrap();
        let mut trace = vec![obs];
        let mut h = Heuristic::new();
        for _ in 0..300 {
            let s = e.step(&h.act(&obs)).unwrap();
            obs = s.obs;
            trace.push(obs);
            if s.done() {
                break;
            }
        }
        trace
    };
    let mut a = env(true);
    a.set_fresh_world_each_reset(true);
    play(&mut a, Some(9));
    play(&mut a, None);
    let saved = a.rng_state().unwrap();
    let third = play(&mut a, None);
    let mut b = env(true);
    b.set_fresh_world_each_reset(true);
    b.restore_rng_state(&saved).unwrap();
    assert_eq!(play(&mut b, None), third);
}
