//! Whole learner updates against PyTorch (tests/data/torch/{td3,ddpg}_update.safetensors,
//! written by scripts/torch_fixtures.py from the listings' `train`/`learn` methods).
//!
//! Two consecutive calls each, batch 100, mixed `done` flags, targets set apart from their
//! networks: after every call, every parameter of all four networks, every Adam moment,
//! every batch-norm statistic and the losses must agree with PyTorch's. TD3's first call
//! trains the critics alone, its second also the actor and both targets, so a wrong target
//! (max instead of min, no noise clip, an inverted `done`, the wrong network), a missing or
//! misplaced policy delay, or a wrong soft update changes numbers the test compares.

use crate::common;

use common::torch::{close, fixture, matrix, scalar, vector, within, TOL};
use walker::learn::{
    ActorCritic, ActorNet, Batch, CriticNet, DdpgCritic, SequentialActor, TargetNoise, TwinCritic,
    UpdateConfig,
};
use walker::nn::kernel::{with_kernel, Kernel};
use walker::nn::serialize::{Loaded, TensorData};
use walker::nn::state_dict::Match;
use walker::nn::{AdamConfig, Params};
use walker::rng::Pcg64;

const ROLES: [&str; 4] = ["actor", "actor_target", "critic", "critic_target"];

fn meta(file: &Loaded, key: &str) -> String {
    file.metadata()
        .get(key)
        .unwrap_or_else(|| panic!("fixture metadata '{key}'"))
        .clone()
}

fn meta_f64(file: &Loaded, key: &str) -> f64 {
    meta(file, key).parse().unwrap()
}

fn hidden(file: &Loaded) -> [usize; 2] {
    let h: Vec<usize> = meta(file, "hidden")
        .split(',')
        .map(|v| v.parse().unwrap())
        .collect();
    [h[0], h[1]]
}

fn update_config(file: &Loaded) -> UpdateConfig {
    let sigma = meta_f64(file, "policy_noise");
    UpdateConfig {
        gamma: meta_f64(file, "gamma"),
        tau: meta_f64(file, "tau"),
        policy_delay: meta(file, "policy_delay").parse().unwrap(),
        target_noise: (sigma > 0.0).then(|| TargetNoise {
            sigma,
            clip: meta_f64(file, "noise_clip"),
        }),
        max_action: 1.0,
        flush_subnormals: false,
        actor_optimizer: AdamConfig::new(meta_f64(file, "actor_lr")),
        critic_optimizer: AdamConfig::new(meta_f64(file, "critic_lr"))
            .with_weight_decay(meta_f64(file, "critic_weight_decay")),
    }
}

fn batch(file: &Loaded, call: usize) -> Batch<f32> {
    let get = |k: &str| matrix(file, &format!("b{call}.{k}"));
    Batch {
        obs: get("obs"),
        actions: get("action"),
        rewards: get("reward"),
        next_obs: get("next_obs"),
        dones: get("done"),
    }
}

/// The four networks start from PyTorch's initial state dicts (targets included: they are
/// set apart from their networks in the fixture).
fn load_initial<A: ActorNet<f32>, C: CriticNet<f32>>(
    l: &mut ActorCritic<f32, A, C>,
    file: &Loaded,
) {
    l.actor
        .load_state_dict(file, "init.actor.", Match::Subset)
        .unwrap();
    l.actor_target
        .load_state_dict(file, "init.actor_target.", Match::Subset)
        .unwrap();
    l.critic
        .load_state_dict(file, "init.critic.", Match::Subset)
        .unwrap();
    l.critic_target
        .load_state_dict(file, "init.critic_target.", Match::Subset)
        .unwrap();
    // Targets and networks differ, so a target read from the wrong one would show.
    assert_ne!(l.actor.params().values(), l.actor_target.params().values());
    assert_ne!(
        l.critic.params().values(),
        l.critic_target.params().values()
    );
}

fn f32s(t: &TensorData) -> Vec<f32> {
    t.bytes
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes(b.try_into().unwrap()))
        .collect()
}

/// Tensors whose gradient is exactly zero in exact arithmetic: biases feeding a train-mode
/// batch-norm (the normalisation removes any shift). Both sides hold round-off there, and
/// Adam, which divides by the gradient's own scale, turns it into a step of up to lr in
/// either direction; the soft update carries that into the target. Such a tensor is held
/// within `2 lr` a call of PyTorch's, and the running mean it feeds within a tenth of that
/// (batch-norm momentum 0.1), instead of 1e-5. Nothing else is exempt.
fn zero_gradient_bias(what: &str, role: &str, tensor: &str) -> bool {
    let actor = role.starts_with("actor") && ["fc1.bias", "fc2.bias"].contains(&tensor);
    let critic = role.starts_with("critic") && tensor == "fcs1.bias";
    // Only DDPG's networks have batch-norm; TD3's are held to 1e-5 everywhere.
    what == "ddpg" && (actor || critic)
}

fn fed_by_zero_gradient_bias(what: &str, role: &str, tensor: &str) -> bool {
    let actor =
        role.starts_with("actor") && ["bn1.running_mean", "bn2.running_mean"].contains(&tensor);
    let critic = role.starts_with("critic") && tensor == "bn1.running_mean";
    what == "ddpg" && (actor || critic)
}

fn check_networks<A: ActorNet<f32>, C: CriticNet<f32>>(
    what: &str,
    l: &ActorCritic<f32, A, C>,
    file: &Loaded,
    call: usize,
    max_lr: f32,
) {
    let dicts = [
        l.actor.state_dict(),
        l.actor_target.state_dict(),
        l.critic.state_dict(),
        l.critic_target.state_dict(),
    ];
    for (role, dict) in ROLES.iter().zip(&dicts) {
        for t in dict {
            let key = format!("after{call}.{role}.{}", t.name);
            if t.name.ends_with("num_batches_tracked") {
                let ours = i64::from_le_bytes(t.bytes[..8].try_into().unwrap());
                assert_eq!(file.optional_i64(&key).unwrap(), Some(ours), "{what} {key}");
                continue;
            }
            let theirs = vector(file, &key);
            let label = format!("{what} {key}");
            if zero_gradient_bias(what, role, &t.name) {
                within(&label, f32s(t), &theirs, 2.0 * call as f32 * max_lr + TOL);
            } else if fed_by_zero_gradient_bias(what, role, &t.name) {
                within(&label, f32s(t), &theirs, 0.2 * call as f32 * max_lr + TOL);
            } else {
                close(&label, f32s(t), &theirs);
            }
        }
    }
}

/// Adam's moments, relative to each tensor's largest entry: `exp_avg_sq` holds squared
/// gradients, often far below 1e-5, where an absolute tolerance would check nothing.
fn check_moments(
    what: &str,
    role: &str,
    params: &Params<f32>,
    m: &[f32],
    v: &[f32],
    file: &Loaded,
    call: usize,
) {
    for spec in params.specs() {
        if zero_gradient_bias(what, role, &spec.name) {
            continue;
        }
        for (moment, ours) in [("exp_avg", m), ("exp_avg_sq", v)] {
            let key = format!("adam{call}.{role}.{}.{moment}", spec.name);
            let theirs = vector(file, &key);
            let scale = theirs.iter().fold(0.0f32, |a, b| a.max(b.abs()));
            assert!(scale > 0.0, "{what} {key}: all zero");
            for (i, (a, b)) in spec.logical(ours).iter().zip(&theirs).enumerate() {
                assert!(
                    (a - b).abs() <= 1e-4 * scale,
                    "{what} {key}[{i}]: ours {a} vs PyTorch {b} (largest {scale})"
                );
            }
        }
    }
}

fn check_losses(what: &str, stats: walker::learn::UpdateStats, file: &Loaded, call: usize) {
    let rel = |a: f64, b: f32, k: &str| {
        assert!(
            (a as f32 - b).abs() <= TOL * b.abs().max(1.0),
            "{what} call {call} {k}: ours {a} vs PyTorch {b}"
        )
    };
    rel(
        stats.critic_loss,
        scalar(file, &format!("loss{call}.critic")),
        "critic loss",
    );
    rel(
        stats.mean_q,
        scalar(file, &format!("loss{call}.mean_q")),
        "mean Q",
    );
    let key = format!("loss{call}.actor");
    match (stats.actor_loss, file.contains(&key)) {
        (Some(a), true) => rel(a, scalar(file, &key), "actor loss"),
        (None, false) => {}
        (ours, theirs) => panic!("{what} call {call}: actor updated {ours:?}, in PyTorch {theirs}"),
    }
}

fn run<A: ActorNet<f32>, C: CriticNet<f32>>(
    what: &str,
    mut l: ActorCritic<f32, A, C>,
    file: &Loaded,
) {
    load_initial(&mut l, file);
    let max_lr = l
        .config
        .actor_optimizer
        .lr
        .max(l.config.critic_optimizer.lr) as f32;
    for call in 1..=2 {
        let b = batch(file, call);
        let done = b.dones.iter().filter(|d| **d == 1.0).count();
        assert!(done > 0 && done < b.len(), "mixed done flags");
        let z = matrix(file, &format!("b{call}.z"));
        let stats = l.update_with_noise(&b, z.view());
        check_losses(what, stats, file, call);
        check_networks(what, &l, file, call, max_lr);
        let (ma, va) = (
            &l.actor_optimizer.state.exp_avg,
            &l.actor_optimizer.state.exp_avg_sq,
        );
        if file.contains(&format!(
            "adam{call}.actor.{}.exp_avg",
            l.actor.params().specs()[0].name
        )) {
            check_moments(what, "actor", l.actor.params(), ma, va, file, call);
        } else {
            assert_eq!(
                l.actor_optimizer.state.step, 0,
                "{what} call {call}: the actor stepped"
            );
        }
        let (mc, vc) = (
            &l.critic_optimizer.state.exp_avg,
            &l.critic_optimizer.state.exp_avg_sq,
        );
        check_moments(what, "critic", l.critic.params(), mc, vc, file, call);
    }
}

/// Runs `check` once on every kernel this CPU has: results must not depend on the path.
fn on_every_kernel(check: impl Fn()) {
    for kernel in Kernel::supported() {
        eprintln!("kernel {kernel}");
        with_kernel(kernel, &check);
    }
}

#[test]
fn td3_update_matches_pytorch_over_two_calls() {
    on_every_kernel(td3_update);
}

#[test]
fn ddpg_update_matches_pytorch_over_two_calls() {
    on_every_kernel(ddpg_update);
}

fn td3_update() {
    let file = fixture("td3_update");
    let h = hidden(&file);
    let mut rng = Pcg64::for_purpose(0, 0);
    let actor = SequentialActor::<f32>::td3(24, 4, h, &mut rng);
    let critic = TwinCritic::<f32>::new(24, 4, h, &mut rng);
    run(
        "td3",
        ActorCritic::new(update_config(&file), actor, critic),
        &file,
    );
}

fn ddpg_update() {
    let file = fixture("ddpg_update");
    let h = hidden(&file);
    let mut rng = Pcg64::for_purpose(0, 0);
    let actor = SequentialActor::<f32>::ddpg(24, 4, h, &mut rng);
    let critic = DdpgCritic::<f32>::new(24, 4, h, &mut rng);
    run(
        "ddpg",
        ActorCritic::new(update_config(&file), actor, critic),
        &file,
    );
}
