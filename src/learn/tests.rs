//! The study's networks against central differences in f64: parameter gradients of actors
//! and critics (batch-norm in train mode), and dQ/daction, on small and full-size networks;
//! a second backward overwrites the gradients instead of adding to them.

use ndarray::{Array2, ArrayView2};

use super::networks::*;
use crate::nn::gradcheck::{max_relative_error, numeric, random_matrix, sample_indices};
use crate::nn::kernel::{with_kernel, Kernel};
use crate::nn::Mode;
use crate::rng::Pcg64;

const TOLERANCE: f64 = 1e-6;

fn weighted_sum(y: ArrayView2<f64>, r: &Array2<f64>) -> f64 {
    y.iter().zip(r.iter()).map(|(a, b)| a * b).sum()
}

fn check(name: &str, analytic: &[f64], numeric: &[(usize, f64)]) {
    let err = max_relative_error(analytic, numeric);
    eprintln!(
        "{name}: max relative error {err:.2e} over {} coordinates",
        numeric.len()
    );
    assert!(err <= TOLERANCE, "{name}: max relative error {err:.3e}");
}

/// Runs `check` on every kernel this CPU has; the full-size networks (`true`) on all but
/// the portable one, whose software fused multiply-adds in f64 would take minutes there
/// (the small networks cover that path).
fn on_every_kernel(check: impl Fn(bool)) {
    for kernel in Kernel::supported() {
        with_kernel(kernel, || check(kernel != Kernel::Portable));
    }
}

fn check_actor<A: ActorNet<f64>>(name: &str, mut actor: A, batch: usize, sample: Option<usize>) {
    let mut rng = Pcg64::for_purpose(5, 1);
    let obs = random_matrix(batch, OBS, &mut rng);
    let r = random_matrix(batch, ACT, &mut rng);
    let fresh = actor.clone();
    actor.forward(obs.view(), Mode::Train);
    actor.backward(obs.view(), r.view());
    let analytic = actor.params().grads().to_vec();
    actor.backward(obs.view(), r.view());
    assert_eq!(
        actor.params().grads(),
        &analytic[..],
        "{name}: gradients accumulated"
    );
    let indices = sample.map(|n| sample_indices(fresh.params().specs(), n, &mut rng));
    let num = numeric(fresh.params().values(), indices.as_deref(), |v| {
        let mut a = fresh.clone();
        a.params_mut().values_mut().copy_from_slice(v);
        weighted_sum(a.forward(obs.view(), Mode::Train), &r)
    });
    if std::env::var("GRADCHECK_DEBUG").is_ok() {
        for &(i, n) in &num {
            // A gap between tensors (each starts a cache line) belongs to none.
            let spec = fresh
                .params()
                .specs()
                .iter()
                .find(|s| s.range().contains(&i))
                .map_or("(gap)", |s| s.name.as_str());
            eprintln!("{spec} {i} analytic {:.6e} numeric {:.6e}", analytic[i], n);
        }
    }
    check(&format!("{name} parameters"), &analytic, &num);
}

fn check_critic<C: CriticNet<f64>>(name: &str, mut critic: C, batch: usize, sample: Option<usize>) {
    let mut rng = Pcg64::for_purpose(5, 2);
    let obs = random_matrix(batch, OBS, &mut rng);
    let act = random_matrix(batch, ACT, &mut rng);
    let heads = critic.heads();
    let rs: Vec<Array2<f64>> = (0..heads)
        .map(|_| random_matrix(batch, 1, &mut rng))
        .collect();
    let fresh = critic.clone();
    critic.forward(obs.view(), act.view(), Mode::Train);
    let views: Vec<ArrayView2<f64>> = rs.iter().map(|r| r.view()).collect();
    critic.backward(obs.view(), act.view(), &views);
    let analytic = critic.params().grads().to_vec();
    critic.backward(obs.view(), act.view(), &views);
    assert_eq!(
        critic.params().grads(),
        &analytic[..],
        "{name}: gradients accumulated"
    );
    let indices = sample.map(|n| sample_indices(fresh.params().specs(), n, &mut rng));
    let loss = |c: &mut C, o: ArrayView2<f64>, a: ArrayView2<f64>| {
        c.forward(o, a, Mode::Train);
        (0..heads)
            .map(|h| weighted_sum(c.q(h), &rs[h]))
            .sum::<f64>()
    };
    let num = numeric(fresh.params().values(), indices.as_deref(), |v| {
        let mut c = fresh.clone();
        c.params_mut().values_mut().copy_from_slice(v);
        loss(&mut c, obs.view(), act.view())
    });
    check(&format!("{name} parameters"), &analytic, &num);

    // dQ1/daction, without parameter gradients.
    let mut c = fresh.clone();
    c.forward_q1(obs.view(), act.view(), Mode::Train);
    let da: Vec<f64> = c
        .action_grad_q1(obs.view(), act.view(), rs[0].view())
        .iter()
        .copied()
        .collect();
    let acts: Vec<f64> = act.iter().copied().collect();
    let num = numeric(&acts, None, |v| {
        let a = Array2::from_shape_vec((batch, ACT), v.to_vec()).unwrap();
        let mut c = fresh.clone();
        weighted_sum(c.forward_q1(obs.view(), a.view(), Mode::Train), &rs[0])
    });
    check(&format!("{name} dQ1/daction"), &da, &num);
}

/// Small networks are checked at well-conditioned weights (uniform in +-0.5): the study's
/// tiny output-layer init makes dQ/daction so small that round-off dominates the numerics.
fn spread<N>(
    mut net: N,
    params: impl Fn(&mut N) -> &mut crate::nn::Params<f64>,
    rng: &mut Pcg64,
) -> N {
    crate::nn::init::uniform_tensors(params(&mut net), -0.5, 0.5, rng);
    net
}

#[test]
fn td3_networks_small_and_full_size() {
    on_every_kernel(td3_networks);
}

fn td3_networks(full_size: bool) {
    let mut rng = Pcg64::for_purpose(6, 0);
    let actor = spread(
        SequentialActor::<f64>::td3(OBS, ACT, [7, 5], &mut rng),
        |n| n.params_mut(),
        &mut rng,
    );
    let critic = spread(
        TwinCritic::<f64>::new(OBS, ACT, [7, 5], &mut rng),
        |n| n.params_mut(),
        &mut rng,
    );
    check_actor("td3 actor small", actor, 6, None);
    check_critic("td3 critic small", critic, 6, None);
    if !full_size {
        return;
    }
    check_actor(
        "td3 actor",
        SequentialActor::<f64>::td3(OBS, ACT, [256, 256], &mut rng),
        8,
        Some(300),
    );
    check_critic(
        "td3 critic",
        TwinCritic::<f64>::new(OBS, ACT, [256, 256], &mut rng),
        8,
        Some(300),
    );
}

#[test]
fn ddpg_networks_small_and_full_size() {
    on_every_kernel(ddpg_networks);
}

fn ddpg_networks(full_size: bool) {
    let mut rng = Pcg64::for_purpose(6, 1);
    let actor = spread(
        SequentialActor::<f64>::ddpg(OBS, ACT, [7, 5], &mut rng),
        |n| n.params_mut(),
        &mut rng,
    );
    let critic = spread(
        DdpgCritic::<f64>::new(OBS, ACT, [7, 5], &mut rng),
        |n| n.params_mut(),
        &mut rng,
    );
    check_actor("ddpg actor small", actor, 6, None);
    check_critic("ddpg critic small", critic, 6, None);
    if !full_size {
        return;
    }
    check_actor(
        "ddpg actor",
        SequentialActor::<f64>::ddpg(OBS, ACT, [600, 300], &mut rng),
        8,
        Some(300),
    );
    check_critic(
        "ddpg critic",
        DdpgCritic::<f64>::new(OBS, ACT, [600, 300], &mut rng),
        8,
        Some(300),
    );
}

#[test]
fn study_parameter_names_and_shapes() {
    let mut rng = Pcg64::for_purpose(6, 2);
    let names = |p: &crate::nn::Params<f32>| {
        p.specs()
            .iter()
            .map(|s| (s.name.clone(), s.shape.clone()))
            .collect::<Vec<_>>()
    };
    let a = SequentialActor::<f32>::td3(OBS, ACT, [256, 256], &mut rng);
    assert_eq!(
        names(a.params()),
        vec![
            ("fc1.weight".into(), vec![256, 24]),
            ("fc1.bias".into(), vec![256]),
            ("fc2.weight".into(), vec![256, 256]),
            ("fc2.bias".into(), vec![256]),
            ("mu.weight".into(), vec![4, 256]),
            ("mu.bias".into(), vec![4]),
        ]
    );
    let c = DdpgCritic::<f32>::new(OBS, ACT, [600, 300], &mut rng);
    let n: Vec<String> = names(c.params()).into_iter().map(|(n, _)| n).collect();
    assert_eq!(
        n,
        [
            "fcs1.weight",
            "fcs1.bias",
            "fcs2.weight",
            "fcs2.bias",
            "fca1.weight",
            "fca1.bias",
            "fc1.weight",
            "fc1.bias",
            "bn1.weight",
            "bn1.bias"
        ]
    );
    assert!(c
        .params()
        .tensor("fc1.weight")
        .unwrap()
        .iter()
        .all(|w| w.abs() <= 3e-3));
    let d = SequentialActor::<f32>::ddpg(OBS, ACT, [600, 300], &mut rng);
    assert!(d
        .params()
        .tensor("fc2.weight")
        .unwrap()
        .iter()
        .all(|w| w.abs() <= 1.5e-3));
    let bound = 1.0 / 24f32.sqrt();
    assert!(d
        .params()
        .tensor("fc1.weight")
        .unwrap()
        .iter()
        .all(|w| w.abs() <= bound));
    let t = TwinCritic::<f32>::new(OBS, ACT, [256, 256], &mut rng);
    assert!(t
        .params()
        .tensor("l4.bias")
        .unwrap()
        .iter()
        .all(|&b| b == 0.01));
}
