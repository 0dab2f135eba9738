//! The presets' defining behaviours inside the training loop, read back from what the loop
//! stored: how a time-limit truncation is flagged, how DDPG's exploration noise runs across
//! episodes, and whether stored actions are clipped.

use std::sync::atomic::AtomicBool;

use super::*;
use crate::agent::config::{Algo, Preset};
use crate::env::constants::{ACT_DIM, OBS_DIM};

/// Episodes end at this many steps, so the time limit is reached within a test.
const TIME_LIMIT: u32 = 40;

fn config(algo: Algo, preset: Preset, episodes: u64) -> RunConfig {
    RunConfig {
        algo,
        preset,
        episodes,
        seed: 3,
        hardcore: false,
        eval_every: 0,
        eval_every_steps: 0,
        eval_episodes: 1,
        checkpoint_every: 0,
        max_env_steps: 0,
        physics: crate::physics::backend_name().to_string(),
        kernel: crate::nn::kernel::active().name().to_string(),
        cpu: crate::nn::kernel::cpu_name(),
        agent: AgentConfig::preset(preset, algo),
        init_from: None,
    }
}

/// A trainer whose env truncates after [`TIME_LIMIT`] steps.
fn trainer(dir: &Path, config: RunConfig) -> Trainer {
    let mut t = Trainer::create(dir, config, false, None).unwrap();
    t.env = BipedalWalker::with_time_limit(false, TIME_LIMIT).unwrap();
    t.env.set_fresh_world_each_reset(true);
    t
}

fn run(t: &mut Trainer) {
    t.run(&AtomicBool::new(false), &mut |_| {}).unwrap();
}

/// Each episode's length, from metrics.csv (reading it from the done flags under test
/// would be circular).
fn episode_lengths(dir: &Path) -> Vec<usize> {
    fs::read_to_string(dir.join("metrics.csv"))
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(3).unwrap().parse().unwrap())
        .collect()
}

#[test]
fn a_truncation_is_terminal_under_thesis_and_bootstrapped_under_corrected() {
    for (preset, flag) in [(Preset::Thesis, 1.0), (Preset::Corrected, 0.0)] {
        let dir = tempfile::tempdir().unwrap();
        let mut t = trainer(dir.path(), config(Algo::Td3, preset, 3));
        run(&mut t);
        let lengths = episode_lengths(dir.path());
        let (_, _, rewards, _, dones) = t.replay.stored();
        assert_eq!(dones.len(), lengths.iter().sum::<usize>());
        let mut truncations = 0;
        let mut start = 0;
        for &len in &lengths {
            let last = start + len - 1;
            assert!(
                dones[start..last].iter().all(|&d| d == 0.0),
                "{preset:?}: a mid-episode transition stops bootstrapping"
            );
            // An episode that ran to the limit without the fall penalty was truncated.
            if len == TIME_LIMIT as usize && rewards[last] > -50.0 {
                truncations += 1;
                assert_eq!(dones[last], flag, "{preset:?}: truncated transition");
            } else {
                assert_eq!(dones[last], 1.0, "{preset:?}: terminal transition");
            }
            start += len;
        }
        assert!(
            truncations >= 2,
            "{preset:?}: only {truncations} truncations to check"
        );
    }
}

/// DDPG with a noise large enough that exploration pushes actions past [-1, 1], and no
/// updates, so the deterministic part of every stored action is the untrained actor's.
fn ddpg_noise_run(preset: Preset) -> (Trainer, tempfile::TempDir, RunConfig) {
    let mut c = config(Algo::Ddpg, preset, 3);
    // Three episodes stay under 1000 steps, so no update; the buffer must be larger than
    // learning_starts, which a configuration that can never learn is refused for.
    c.agent.buffer_size = 1001;
    c.agent.learning_starts = 1000;
    c.agent.explore_mut().unwrap().exploration_sigma = 2.0;
    let dir = tempfile::tempdir().unwrap();
    let mut t = trainer(dir.path(), c.clone());
    run(&mut t);
    (t, dir, c)
}

#[test]
fn ddpg_noise_carries_over_under_thesis_and_resets_under_corrected() {
    for preset in [Preset::Thesis, Preset::Corrected] {
        let (mut t, dir, c) = ddpg_noise_run(preset);
        let lengths = episode_lengths(dir.path());
        assert_eq!(lengths.len(), 3);
        // The noise the loop should have drawn, from a replica of its generator, with the
        // Ornstein-Uhlenbeck process reset at episode starts only under `corrected`.
        let mut rng = Pcg64::for_purpose(c.seed, EXPLORATION_STREAM);
        let mut replica = crate::learn::noise::Noise::new(c.agent.noise().unwrap());
        let mut expected = Vec::new();
        for &len in &lengths {
            if c.agent.explore().unwrap().ou_reset_each_episode == Some(true) {
                replica.reset();
            }
            for _ in 0..len {
                expected.push(replica.sample(&mut rng));
            }
        }
        let stored = t.replay.stored();
        let (obs, actions) = (stored.0.to_vec(), stored.1.to_vec());
        let (mut outside, mut checked) = (0, 0);
        for (i, noise) in expected.iter().enumerate() {
            let o: [f32; OBS_DIM] = obs[i * OBS_DIM..(i + 1) * OBS_DIM].try_into().unwrap();
            let det = t.learner.act(&o);
            for k in 0..ACT_DIM {
                let mut a = det[k] as f64 + noise[k];
                if c.agent.explore().unwrap().clip_actions {
                    a = a.clamp(-1.0, 1.0);
                }
                let got = actions[i * ACT_DIM + k];
                assert_eq!(got, a as f32, "{preset:?}: transition {i} action {k}");
                outside += usize::from(got.abs() > 1.0);
                checked += 1;
            }
        }
        if preset == Preset::Thesis {
            assert!(
                outside > checked / 4,
                "thesis stores unclipped actions ({outside} of {checked} outside [-1, 1])"
            );
        } else {
            assert_eq!(outside, 0, "corrected stores clipped actions");
        }
    }
}

#[test]
fn ddpg_thesis_noise_at_an_episode_start_continues_the_last_state() {
    // Directly: the state after episode 1 is where episode 2's process starts, under
    // thesis, and mu under corrected. The replica test above covers the values; this one
    // makes sure the carried-over state is not near mu by accident.
    let (t, _dir, _) = ddpg_noise_run(Preset::Thesis);
    let state = t.learner.exploration_state();
    let drift: f64 = state.iter().map(|x| x.abs()).sum::<f64>() / ACT_DIM as f64;
    assert!(drift > 1.0, "thesis OU state after 3 episodes {state:?}");
}

/// A small run of `algo` on its default preset, evaluated and checkpointed after every
/// episode (the real time limit: a resumed run gets the real env); SAC's random steps and
/// learning start cut to a few episodes' worth, so that its actor changes.
fn evaluated_config(algo: Algo, episodes: u64) -> RunConfig {
    let mut c = config(algo, algo.info().default_preset, episodes);
    c.agent.actor_hidden = [16, 16];
    c.agent.critic_hidden = [16, 16];
    c.agent.batch_size = 16;
    if algo == Algo::Sac {
        c.agent.buffer_size = 5_000;
        c.agent.learning_starts = 100;
        c.agent.random_steps = 100;
    }
    c.eval_every = 1;
    c.eval_episodes = 1;
    c.checkpoint_every = 1;
    c
}

fn eval_means(dir: &Path) -> Vec<(u64, f64)> {
    fs::read_to_string(dir.join("eval.csv"))
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (f[0].parse().unwrap(), f[2].parse().unwrap())
        })
        .collect()
}

#[test]
fn the_best_evaluation_keeps_its_actor_and_a_resume_keeps_the_same_one() {
    for algo in [Algo::Td3, Algo::Sac] {
        the_best_evaluation_keeps_its_actor(algo);
    }
}

/// The kept actor is the first best evaluation's, and a resume keeps the same one.
fn the_best_evaluation_keeps_its_actor(algo: Algo) {
    let episodes = 8;
    let whole = tempfile::tempdir().unwrap();
    let mut t =
        Trainer::create(whole.path(), evaluated_config(algo, episodes), false, None).unwrap();
    run(&mut t);
    drop(t);
    let means = eval_means(whole.path());
    assert_eq!(means.len(), episodes as usize);
    // The first of the highest means (a tie keeps the earlier actor).
    let (best_episode, best_mean) = means
        .iter()
        .copied()
        .fold(None, |acc: Option<(u64, f64)>, (e, m)| match acc {
            Some((_, b)) if m <= b => acc,
            _ => Some((e, m)),
        })
        .unwrap();
    let kept = best::read_eval(&best::path(whole.path())).unwrap();
    assert_eq!((kept.episode, kept.mean), (best_episode, best_mean));
    assert!(
        means.iter().any(|&(_, m)| m != best_mean),
        "{algo}: every evaluation scored the same: the test cannot tell which actor was kept"
    );

    // The kept actor is the actor after that episode: a run of exactly that many episodes
    // ends with it.
    let short = tempfile::tempdir().unwrap();
    let mut t = Trainer::create(
        short.path(),
        evaluated_config(algo, best_episode),
        false,
        None,
    )
    .unwrap();
    run(&mut t);
    let copy = tempfile::tempdir().unwrap();
    best::save(copy.path(), &t.learner, &kept).unwrap();
    drop(t);
    let read = |d: &Path| fs::read(best::path(d)).unwrap();
    assert!(
        read(copy.path()) == read(whole.path()),
        "{algo}: the kept actor is not episode {best_episode}'s"
    );

    // Interrupted halfway and resumed: the same best actor, the same evaluations.
    let resumed = tempfile::tempdir().unwrap();
    let mut t = Trainer::create(
        resumed.path(),
        evaluated_config(algo, episodes / 2),
        false,
        None,
    )
    .unwrap();
    run(&mut t);
    drop(t);
    let mut t = Trainer::resume(resumed.path(), Some(episodes), None).unwrap();
    run(&mut t);
    drop(t);
    assert!(
        read(resumed.path()) == read(whole.path()),
        "{algo}: a resume changed the kept actor"
    );
    assert_eq!(eval_means(resumed.path()), means, "{algo}");
}

#[test]
fn without_evaluations_no_best_actor_is_kept() {
    let dir = tempfile::tempdir().unwrap();
    let mut c = evaluated_config(Algo::Td3, 2);
    c.eval_every = 0;
    let mut t = Trainer::create(dir.path(), c, false, None).unwrap();
    run(&mut t);
    assert!(!best::path(dir.path()).exists());
    assert_eq!(best::of_run(dir.path()).unwrap(), None);
}

#[test]
fn a_planned_run_starts_like_a_new_one_and_only_from_a_finished_source() {
    let root = tempfile::tempdir().unwrap();
    let (source, planned, direct) = (
        root.path().join("source"),
        root.path().join("planned"),
        root.path().join("direct"),
    );
    let mut c = evaluated_config(Algo::Td3, 2);
    c.eval_every = 0;
    // Planned beside an unfinished source: refused when it starts, nothing trained.
    let mut t = Trainer::create(&source, c.clone(), false, None).unwrap();
    t.config.episodes = 1;
    run(&mut t);
    drop(t);
    Trainer::plan(&planned, c.clone(), Some(Path::new("../source"))).unwrap();
    let err = Trainer::resume(&planned, None, None)
        .err()
        .expect("refused");
    assert!(err.to_string().contains("has not finished"), "{err}");
    // Finished: the planned run equals one created directly from the source.
    let mut t = Trainer::resume(&source, Some(2), None).unwrap();
    run(&mut t);
    drop(t);
    let mut t = Trainer::resume(&planned, None, None).unwrap();
    run(&mut t);
    drop(t);
    let mut t = Trainer::create(&direct, c, false, Some(&source)).unwrap();
    run(&mut t);
    drop(t);
    let read = |d: &Path, f: &str| fs::read(d.join(f)).unwrap();
    for f in [
        "metrics.csv",
        "checkpoint/actor.safetensors",
        "checkpoint/critic.safetensors",
    ] {
        assert!(read(&planned, f) == read(&direct, f), "{f} differs");
    }
    let config = fs::read_to_string(planned.join("config.toml")).unwrap();
    assert!(config.contains("checkpoint = \"../source\""), "{config}");
    assert!(
        config.contains("actor_target = \""),
        "hashes recorded at the start: {config}"
    );
}

#[test]
fn a_run_whose_checkpoint_was_deleted_is_refused_not_restarted() {
    // checkpoint_every 0 still writes the run's last checkpoint: any episode in
    // metrics.csv means there was one.
    for every in [1, 0] {
        let dir = tempfile::tempdir().unwrap();
        let mut c = evaluated_config(Algo::Td3, 3);
        c.eval_every = 0;
        c.checkpoint_every = every;
        let mut t = Trainer::create(dir.path(), c, false, None).unwrap();
        run(&mut t);
        drop(t);
        fs::remove_dir_all(dir.path().join("checkpoint")).unwrap();
        let before = fs::read(dir.path().join("metrics.csv")).unwrap();
        let err = Trainer::resume(dir.path(), None, None)
            .err()
            .expect("refused");
        assert!(
            err.to_string().contains("no checkpoint"),
            "every {every}: {err}"
        );
        assert_eq!(fs::read(dir.path().join("metrics.csv")).unwrap(), before);
    }
    // Fewer episodes than the interval and no checkpoint: a run killed before its first
    // one, which starts again from episode 0.
    let dir = tempfile::tempdir().unwrap();
    let mut c = evaluated_config(Algo::Td3, 3);
    c.eval_every = 0;
    c.checkpoint_every = 10;
    let mut t = Trainer::create(dir.path(), c, false, None).unwrap();
    run(&mut t);
    drop(t);
    fs::remove_dir_all(dir.path().join("checkpoint")).unwrap();
    let t = Trainer::resume(dir.path(), None, None).unwrap();
    assert_eq!(t.episode(), 0);
}

/// A small TD3 run of the corrected preset that learns within its episodes.
fn small_config(episodes: u64) -> RunConfig {
    let mut c = config(Algo::Td3, Preset::Corrected, episodes);
    c.agent.actor_hidden = [16, 16];
    c.agent.critic_hidden = [16, 16];
    c.agent.batch_size = 16;
    c.agent.learning_starts = 16;
    c
}

#[test]
fn random_steps_act_uniformly_and_make_no_update_then_the_policy_learns() {
    let dir = tempfile::tempdir().unwrap();
    let mut c = small_config(4);
    c.agent.random_steps = 70;
    let mut t = trainer(dir.path(), c.clone());
    run(&mut t);
    let steps = episode_lengths(dir.path()).iter().sum::<usize>() as u64;
    assert!(steps > 100, "{steps} steps: too few past the random ones");
    // The first 70 actions are the exploration stream's uniform draws, nothing else drawn.
    let mut rng = Pcg64::for_purpose(c.seed, EXPLORATION_STREAM);
    let actions = t.replay.stored().1.to_vec();
    for (i, got) in actions[..70 * ACT_DIM].iter().enumerate() {
        assert_eq!(*got, rng.uniform(-1.0, 1.0) as f32, "random action {i}");
    }
    // Then the policy with Gaussian noise: no longer the uniform stream.
    let next: Vec<f32> = (0..ACT_DIM)
        .map(|_| rng.uniform(-1.0, 1.0) as f32)
        .collect();
    assert_ne!(&actions[70 * ACT_DIM..71 * ACT_DIM], next.as_slice());
    // One update per step from step 70 on (learning_starts alone would start at 16).
    assert_eq!(t.learner.updates(), steps - 70);
    assert_eq!(c.agent.updates_after(steps), steps - 70);
}

#[test]
fn a_fall_is_stored_with_fall_reward_and_returned_as_the_env_gave_it() {
    let dir = tempfile::tempdir().unwrap();
    let mut c = small_config(6);
    c.agent.fall_reward = -10.0;
    // Random actions on the real time limit: the walker falls within a few dozen steps.
    c.agent.random_steps = 100_000;
    let mut t = Trainer::create(dir.path(), c, false, None).unwrap();
    run(&mut t);
    let lengths = episode_lengths(dir.path());
    let returns: Vec<f64> = fs::read_to_string(dir.path().join("metrics.csv"))
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(2).unwrap().parse().unwrap())
        .collect();
    let (_, _, rewards, _, dones) = t.replay.stored();
    let (mut falls, mut start) = (0, 0);
    for (&len, &ret) in lengths.iter().zip(&returns) {
        let last = start + len - 1;
        let episode = &rewards[start..=last];
        assert!(
            episode.iter().all(|&r| r != -100.0),
            "a fall stored as -100"
        );
        let fell = episode[len - 1] == -10.0 && dones[last] == 1.0;
        falls += usize::from(fell);
        // The return keeps the env's -100 for a fall.
        let stored: f64 = episode.iter().map(|&r| r as f64).sum();
        let expected = if fell { stored - 90.0 } else { stored };
        assert!(
            (ret - expected).abs() < 1e-3,
            "return {ret}, stored {stored}"
        );
        start += len;
    }
    assert!(falls >= 2, "only {falls} falls to check");
}

#[test]
fn stop_test_mean_ends_the_run_once_a_kept_actor_passes_its_test() {
    // A mean every actor reaches: the first evaluation keeps an actor, its test reaches the
    // mean, and the run stops there, its folder valid.
    let dir = tempfile::tempdir().unwrap();
    let mut c = small_config(20);
    c.eval_every = 2;
    c.agent.stop_test_mean = -1e9;
    let mut t = Trainer::create(dir.path(), c.clone(), false, None).unwrap();
    let outcome = t.run(&AtomicBool::new(false), &mut |_| {}).unwrap();
    assert_eq!((outcome, t.episode()), (Outcome::Stopped, 2));
    drop(t);
    let test = crate::agent::verify::read_solved(&dir.path().join("solved-best.json")).unwrap();
    assert_eq!((test.seed, test.returns.len()), (1000, 100));
    let depth = crate::agent::verify::Depth::Full;
    let v = crate::agent::verify::run_folder(dir.path(), None, depth).unwrap();
    assert!(v.state.is_complete());
    // Without the test that ended it, the stop is not explained.
    fs::rename(
        dir.path().join("solved-best.json"),
        dir.path().join("aside.json"),
    )
    .unwrap();
    let e = crate::agent::verify::run_folder(dir.path(), None, depth)
        .unwrap_err()
        .to_string();
    assert!(e.contains("stop rule ended the run"), "{e}");
    // A mean no evaluation reaches: nothing tested, the run goes to its end.
    let dir = tempfile::tempdir().unwrap();
    c.episodes = 4;
    c.agent.stop_test_mean = 1e9;
    let mut t = Trainer::create(dir.path(), c, false, None).unwrap();
    let outcome = t.run(&AtomicBool::new(false), &mut |_| {}).unwrap();
    assert_eq!((outcome, t.episode()), (Outcome::Finished, 4));
    assert!(!dir.path().join("solved-best.json").exists());
}
