//! The hand-written networks against PyTorch (tests/data/torch, scripts/torch_fixtures.py):
//! outputs, gradients and two Adam steps of every layer and of the study's four networks,
//! within 1e-5 (relative above 1), and a PyTorch-saved TD3 actor giving PyTorch's actions.

use crate::common;

use common::torch::{close, fixture, matrix, vector, TOL};
use ndarray::{Array2, ArrayView2};
use walker::learn::{ActorNet, CriticNet, DdpgCritic, Network, SequentialActor, TwinCritic};
use walker::nn::layers::{Activation, Pointwise, ReluFn, TanhFn};
use walker::nn::serialize::Loaded;
use walker::nn::state_dict::{load_state_dict, Match};
use walker::nn::{Adam, AdamConfig, BatchNorm1d, Linear, Mode, Params};
use walker::rng::Pcg64;

fn optimizer(file: &Loaded, params: &Params<f32>) -> Adam<f32> {
    let meta = file.metadata();
    let get = |k: &str| {
        meta.get(k)
            .unwrap_or_else(|| panic!("metadata {k}"))
            .clone()
    };
    let config = AdamConfig {
        weight_decay: get("weight_decay").parse().unwrap(),
        decoupled: get("decoupled") == "True",
        ..AdamConfig::new(get("lr").parse().unwrap())
    };
    Adam::new(config, params)
}

/// Biases feeding a train-mode BatchNorm: their gradient is exactly zero (the normalisation
/// removes any shift), so both sides hold round-off, and Adam, which divides by the
/// gradient's own scale, turns round-off into a step of up to lr in either direction.
/// Their steps are checked to stay within lr of PyTorch's instead of matching.
fn zero_gradient(network: &str, tensor: &str) -> bool {
    match network {
        "ddpg_actor" => ["fc1.bias", "fc2.bias"].contains(&tensor),
        "ddpg_critic" => tensor == "fcs1.bias",
        _ => false,
    }
}

fn check_grads_and_steps(what: &str, file: &Loaded, params: &Params<f32>, step: usize) {
    let prefix = if step == 0 {
        "grad".to_string()
    } else {
        format!("step{step}")
    };
    let lr: f32 = file
        .metadata()
        .get("lr")
        .and_then(|v| v.parse().ok())
        .unwrap_or(0.0);
    for spec in params.specs() {
        let slice = if step == 0 {
            params.grad(&spec.name).unwrap()
        } else {
            params.tensor(&spec.name).unwrap()
        };
        let theirs = vector(file, &format!("{prefix}.{}", spec.name));
        let key = format!("{what} {prefix}.{}", spec.name);
        if step > 0 && zero_gradient(what, &spec.name) {
            for (a, b) in slice.iter().zip(&theirs) {
                assert!(
                    (a - b).abs() <= 2.0 * step as f32 * lr + TOL,
                    "{key}: {a} vs {b}"
                );
            }
            continue;
        }
        if step == 0 && zero_gradient(what, &spec.name) {
            assert!(
                slice.iter().chain(&theirs).all(|g| g.abs() < 1e-5),
                "{key}: not ~0"
            );
            continue;
        }
        close(&key, slice.iter().copied(), &theirs);
    }
}

#[test]
fn linear_matches_pytorch_with_adam_l2_and_adamw() {
    for name in ["linear", "linear_l2", "linear_adamw"] {
        let file = fixture(name);
        let mut p = Params::new();
        let mut layer = Linear::new(&mut p, "", 5, 7);
        load_state_dict(&mut p, &mut [], &file, "param.", Match::Subset).unwrap();
        let x = matrix(&file, "in.x");
        let g = matrix(&file, "grad_out.y");
        let mut adam = optimizer(&file, &p);
        for step in 1..=2 {
            let y = layer.forward(p.values(), x.view()).to_owned();
            let (values, grads) = p.split();
            layer.backward(values, Some(grads), x.view(), g.view(), true);
            if step == 1 {
                close(
                    &format!("{name} y"),
                    y.iter().copied(),
                    &vector(&file, "out.y"),
                );
                close(
                    &format!("{name} dx"),
                    layer.grad_input().iter().copied(),
                    &vector(&file, "grad_in.x"),
                );
                check_grads_and_steps(name, &file, &p, 0);
            }
            adam.step(&mut p);
            check_grads_and_steps(name, &file, &p, step);
        }
    }
}

fn check_activation<F: Pointwise>(name: &str) {
    let file = fixture(name);
    let x = matrix(&file, "in.x");
    let g = matrix(&file, "grad_out.y");
    let mut layer = Activation::<f32, F>::default();
    close(
        &format!("{name} y"),
        layer.forward(x.view()).iter().copied(),
        &vector(&file, "out.y"),
    );
    layer.backward(g.view());
    close(
        &format!("{name} dx"),
        layer.grad_input().iter().copied(),
        &vector(&file, "grad_in.x"),
    );
}

#[test]
fn relu_and_tanh_match_pytorch() {
    check_activation::<ReluFn>("relu");
    check_activation::<TanhFn>("tanh");
}

#[test]
fn batch_norm_matches_pytorch_in_train_and_eval_mode() {
    for (name, mode) in [
        ("batchnorm_train", Mode::Train),
        ("batchnorm_eval", Mode::Eval),
    ] {
        let file = fixture(name);
        let mut p = Params::new();
        let mut bn = BatchNorm1d::new(&mut p, "", 6);
        load_state_dict(&mut p, &mut [&mut bn], &file, "param.", Match::Subset).unwrap();
        let x = matrix(&file, "in.x");
        let g = matrix(&file, "grad_out.y");
        let mut adam = optimizer(&file, &p);
        for step in 1..=2 {
            let y = bn.forward(p.values(), x.view(), mode).to_owned();
            if step == 1 {
                close(
                    &format!("{name} y"),
                    y.iter().copied(),
                    &vector(&file, "out.y"),
                );
                close(
                    &format!("{name} running_mean"),
                    bn.running_mean.iter().copied(),
                    &vector(&file, "after.running_mean"),
                );
                close(
                    &format!("{name} running_var"),
                    bn.running_var.iter().copied(),
                    &vector(&file, "after.running_var"),
                );
            }
            let (values, grads) = p.split();
            bn.backward(values, Some(grads), g.view(), true);
            if step == 1 {
                close(
                    &format!("{name} dx"),
                    bn.grad_input().iter().copied(),
                    &vector(&file, "grad_in.x"),
                );
                check_grads_and_steps(name, &file, &p, 0);
            }
            adam.step(&mut p);
            check_grads_and_steps(name, &file, &p, step);
        }
    }
}

/// Every batch-norm's running mean, variance and batch count after the first train-mode
/// forward, as PyTorch left them.
fn check_batch_norm_statistics(name: &str, file: &Loaded, bns: Vec<&BatchNorm1d<f32>>) {
    for bn in bns {
        for (stat, ours) in [
            ("running_mean", &bn.running_mean),
            ("running_var", &bn.running_var),
        ] {
            let key = format!("after.{}.{stat}", bn.name);
            close(
                &format!("{name} {key}"),
                ours.iter().copied(),
                &vector(file, &key),
            );
        }
        let key = format!("after.{}.num_batches_tracked", bn.name);
        assert_eq!(
            file.optional_i64(&key).unwrap(),
            Some(bn.num_batches_tracked as i64),
            "{name} {key}"
        );
    }
}

fn check_actor<A: ActorNet<f32>>(name: &str, mut actor: A) {
    let file = fixture(name);
    actor
        .load_state_dict(&file, "param.", Match::Subset)
        .unwrap();
    let obs = matrix(&file, "in.obs");
    let g = matrix(&file, "grad_out.action");
    let mut adam = optimizer(&file, actor.params());
    for step in 1..=2 {
        let y = actor.forward(obs.view(), Mode::Train).to_owned();
        actor.backward(obs.view(), g.view());
        if step == 1 {
            close(
                &format!("{name} action"),
                y.iter().copied(),
                &vector(&file, "out.action"),
            );
            check_grads_and_steps(name, &file, actor.params(), 0);
            check_batch_norm_statistics(name, &file, actor.batch_norms());
        }
        adam.step(actor.params_mut());
        check_grads_and_steps(name, &file, actor.params(), step);
    }
}

fn check_critic<C: CriticNet<f32>>(name: &str, mut critic: C, heads: &[&str]) {
    let file = fixture(name);
    critic
        .load_state_dict(&file, "param.", Match::Subset)
        .unwrap();
    let obs = matrix(&file, "in.obs");
    let act = matrix(&file, "in.action");
    let gs: Vec<Array2<f32>> = heads
        .iter()
        .map(|h| matrix(&file, &format!("grad_out.{h}")))
        .collect();
    let mut adam = optimizer(&file, critic.params());

    // dQ1/daction first, from the untouched weights.
    let mut probe = critic.clone();
    probe.forward_q1(obs.view(), act.view(), Mode::Train);
    let key = if heads.len() == 2 {
        "grad_in_q1.action"
    } else {
        "grad_in.action"
    };
    close(
        &format!("{name} {key}"),
        probe
            .action_grad_q1(obs.view(), act.view(), gs[0].view())
            .iter()
            .copied(),
        &vector(&file, key),
    );

    for step in 1..=2 {
        critic.forward(obs.view(), act.view(), Mode::Train);
        if step == 1 {
            check_batch_norm_statistics(name, &file, critic.batch_norms());
            for (h, head) in heads.iter().enumerate() {
                close(
                    &format!("{name} {head}"),
                    critic.q(h).iter().copied(),
                    &vector(&file, &format!("out.{head}")),
                );
            }
        }
        let views: Vec<ArrayView2<f32>> = gs.iter().map(|g| g.view()).collect();
        critic.backward(obs.view(), act.view(), &views);
        if step == 1 {
            check_grads_and_steps(name, &file, critic.params(), 0);
        }
        adam.step(critic.params_mut());
        check_grads_and_steps(name, &file, critic.params(), step);
    }
}

#[test]
fn study_networks_match_pytorch() {
    let mut rng = Pcg64::for_purpose(0, 0);
    check_actor(
        "td3_actor",
        SequentialActor::<f32>::td3(24, 4, [32, 24], &mut rng),
    );
    check_actor(
        "ddpg_actor",
        SequentialActor::<f32>::ddpg(24, 4, [60, 30], &mut rng),
    );
    check_critic(
        "td3_critic",
        TwinCritic::<f32>::new(24, 4, [32, 24], &mut rng),
        &["q1", "q2"],
    );
    check_critic(
        "ddpg_critic",
        DdpgCritic::<f32>::new(24, 4, [60, 30], &mut rng),
        &["q"],
    );
}

#[test]
fn pytorch_saved_actors_give_pytorchs_actions() {
    let mut rng = Pcg64::for_purpose(0, 1);
    for (state, io, mode) in [
        ("td3_actor_state", "td3_actor_io", Mode::Eval),
        ("ddpg_actor_state", "ddpg_actor_io", Mode::Eval),
    ] {
        let file = fixture(state);
        let io = fixture(io);
        let obs = matrix(&io, "obs");
        let expected = vector(&io, "action");
        let actions = if state.starts_with("td3") {
            let mut actor = SequentialActor::<f32>::td3(24, 4, [256, 256], &mut rng);
            actor.load_state_dict(&file, "", Match::Strict).unwrap();
            actor.forward(obs.view(), mode).to_owned()
        } else {
            let mut actor = SequentialActor::<f32>::ddpg(24, 4, [600, 300], &mut rng);
            actor.load_state_dict(&file, "", Match::Strict).unwrap();
            assert!(actor.batch_norms()[0].num_batches_tracked > 0);
            actor.forward(obs.view(), mode).to_owned()
        };
        close(state, actions.iter().copied(), &expected);
    }
}

#[test]
fn loading_the_wrong_network_names_the_tensor_and_changes_nothing() {
    let mut rng = Pcg64::for_purpose(0, 2);
    let file = fixture("td3_actor_state");
    let mut ddpg = SequentialActor::<f32>::ddpg(24, 4, [600, 300], &mut rng);
    let before = ddpg.params().clone();
    let err = ddpg
        .load_state_dict(&file, "", Match::Strict)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("td3_actor_state.safetensors") && err.contains("fc1.weight"),
        "{err}"
    );
    assert_eq!(ddpg.params(), &before);
    let mut small = SequentialActor::<f32>::td3(24, 4, [64, 64], &mut rng);
    let err = small
        .load_state_dict(&file, "", Match::Strict)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("'fc1.weight' has shape [256, 24], expected [64, 24]"),
        "{err}"
    );
    let ddpg_file = fixture("ddpg_actor_state");
    let mut td3 = SequentialActor::<f32>::td3(24, 4, [600, 300], &mut rng);
    let err = td3
        .load_state_dict(&ddpg_file, "", Match::Strict)
        .unwrap_err()
        .to_string();
    assert!(err.contains("'mu.weight' is missing"), "{err}");
}
