//! The update step learns: the critic fits a known target, the actor climbs Q, and the
//! targets trail their networks by tau. Learners come from the study's presets, shrunk.

use walker::agent::{AgentConfig, Algo, Preset};
use walker::learn::bench::random_batch;
use walker::learn::ddpg::ddpg;
use walker::learn::td3::{td3, LearnerConfig, Td3};
use walker::learn::{ActorNet, CriticNet, Network};
use walker::nn::{AdamConfig, Mode};
use walker::rng::Pcg64;

fn preset(algo: Algo) -> LearnerConfig {
    AgentConfig::preset(Preset::Thesis, algo).learner()
}

fn small(mut c: LearnerConfig) -> LearnerConfig {
    c.actor_hidden = [32, 32];
    c.critic_hidden = [32, 32];
    c
}

#[test]
fn critic_regresses_a_known_target() {
    for name in ["td3", "ddpg"] {
        let mut rng = Pcg64::for_purpose(8, 1);
        let mut batch = random_batch(64, &mut rng);
        // Terminal transitions: the target is the reward alone, a fixed function.
        batch.dones.fill(1.0);
        for (i, r) in batch.rewards.iter_mut().enumerate() {
            *r = (i % 7) as f32 / 7.0 - 0.5;
        }
        let mut losses = Vec::new();
        if name == "td3" {
            let mut l = td3::<f32>(&small(preset(Algo::Td3)), &mut rng);
            for _ in 0..600 {
                losses.push(l.update(&batch, &mut rng).critic_loss);
            }
        } else {
            let mut c = small(preset(Algo::Ddpg));
            c.update.critic_optimizer.weight_decay = 0.0;
            let mut l = ddpg::<f32>(&c, &mut rng);
            for _ in 0..600 {
                losses.push(l.update(&batch, &mut rng).critic_loss);
            }
        }
        let (first, last) = (losses[0], *losses.last().unwrap());
        assert!(last < first / 20.0, "{name}: critic loss {first} -> {last}");
    }
}

#[test]
fn actor_moves_toward_higher_q() {
    let mut rng = Pcg64::for_purpose(8, 2);
    let batch = random_batch(100, &mut rng);
    let mut c = small(preset(Algo::Td3));
    c.update.policy_delay = 1;
    // A frozen critic: only the actor learns, so Q(s, pi(s)) must rise.
    c.update.critic_optimizer = AdamConfig::new(1e-30);
    let mut l = td3::<f32>(&c, &mut rng);
    let q_of_policy = |l: &mut Td3<f32>| {
        let a = l.actor.forward(batch.obs.view(), Mode::Eval).to_owned();
        l.critic
            .forward_q1(batch.obs.view(), a.view(), Mode::Eval)
            .mean()
            .unwrap()
    };
    let before = q_of_policy(&mut l);
    let mut last_loss = 0.0;
    for _ in 0..100 {
        last_loss = l.update(&batch, &mut rng).actor_loss.unwrap();
    }
    let after = q_of_policy(&mut l);
    assert!(after > before + 1e-3, "Q(s, pi(s)) {before} -> {after}");
    assert!(
        (last_loss + after as f64).abs() < 0.05,
        "actor loss is -mean Q ({last_loss} vs {after})"
    );
}

#[test]
fn targets_trail_their_networks_by_tau() {
    let mut rng = Pcg64::for_purpose(8, 3);
    let batch = random_batch(16, &mut rng);
    let mut c = small(preset(Algo::Ddpg));
    c.update.tau = 0.25;
    let mut l = ddpg::<f32>(&c, &mut rng);
    assert_eq!(
        l.actor_target.params().values(),
        l.actor.params().values(),
        "targets start as copies"
    );
    let old_target = l.critic_target.params().values().to_vec();
    let old_actor_target = l.actor_target.params().values().to_vec();
    l.update(&batch, &mut rng);
    for (t, (o, n)) in l
        .critic_target
        .params()
        .values()
        .iter()
        .zip(old_target.iter().zip(l.critic.params().values()))
    {
        assert_eq!(*t, 0.25 * n + 0.75f64 as f32 * o);
    }
    for (t, (o, n)) in l
        .actor_target
        .params()
        .values()
        .iter()
        .zip(old_actor_target.iter().zip(l.actor.params().values()))
    {
        assert_eq!(*t, 0.25 * n + 0.75f64 as f32 * o);
    }
    // TD3 moves its targets only on delayed (actor) updates.
    let mut t = td3::<f32>(&small(preset(Algo::Td3)), &mut rng);
    let before = t.critic_target.params().values().to_vec();
    t.update(&batch, &mut rng);
    assert_eq!(
        t.critic_target.params().values(),
        &before[..],
        "first update: no policy or target step"
    );
    t.update(&batch, &mut rng);
    assert_ne!(t.critic_target.params().values(), &before[..]);
}
