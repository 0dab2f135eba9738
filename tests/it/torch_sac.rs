//! SAC against PyTorch on CleanRL's modules (tests/data/torch/sac_*.safetensors, written by
//! scripts/torch_fixtures.py).
//!
//! Two consecutive updates, batch 100, mixed `done` flags, the critics' target set apart
//! from the critics, the sampling noise of both samples given: after each, every parameter
//! of the actor, both critics and their target, `log_alpha`, every Adam moment of all
//! three optimizers, the losses and the temperature must agree with PyTorch's within 1e-5.
//! A wrong soft target (no entropy term, max instead of min), a gradient through the wrong
//! head, a temperature stepped the wrong way or on the wrong sample, or a missing soft
//! update changes numbers compared here. And an actor CleanRL saved runs in `walker act`.

use crate::common;

use common::cli::walker;
use common::torch::{act_on_fixture, close, fixture, fixture_path, matrix, scalar, vector};
use walker::learn::sac::{Sac, SacConfig};
use walker::learn::squashed_gaussian::SquashedGaussianActor;
use walker::learn::{Batch, Network, TwinCritic};
use walker::nn::serialize::{Loaded, TensorData};
use walker::nn::state_dict::{load_state_dict, state_dict, Match};
use walker::nn::AdamConfig;
use walker::rng::Pcg64;

fn meta(file: &Loaded, key: &str) -> f64 {
    file.metadata()
        .get(key)
        .unwrap_or_else(|| panic!("fixture metadata '{key}'"))
        .parse()
        .unwrap()
}

fn f32s(t: &TensorData) -> Vec<f32> {
    t.bytes
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes(b.try_into().unwrap()))
        .collect()
}

fn learner(file: &Loaded) -> Sac<f32> {
    let mut rng = Pcg64::new(0, 0);
    let actor = SquashedGaussianActor::new(24, 4, [32, 24], &mut rng);
    let critic = TwinCritic::soft_q(24, 4, [32, 24], &mut rng);
    let mut sac = Sac::new(
        SacConfig {
            gamma: meta(file, "gamma"),
            tau: meta(file, "tau"),
            target_entropy: meta(file, "target_entropy"),
            autotune: true,
            initial_log_alpha: meta(file, "initial_log_alpha"),
            flush_subnormals: false,
            actor_optimizer: AdamConfig::new(meta(file, "actor_lr")),
            critic_optimizer: AdamConfig::new(meta(file, "critic_lr")),
            alpha_optimizer: AdamConfig::new(meta(file, "alpha_lr")),
        },
        actor,
        critic,
    );
    sac.actor
        .load_state_dict(file, "init.actor.", Match::Subset)
        .unwrap();
    sac.critic
        .load_state_dict(file, "init.critic.", Match::Subset)
        .unwrap();
    sac.critic_target
        .load_state_dict(file, "init.critic_target.", Match::Subset)
        .unwrap();
    load_state_dict(
        &mut sac.log_alpha,
        &mut [],
        file,
        "init.log_alpha.",
        Match::Subset,
    )
    .unwrap();
    assert_ne!(
        sac.critic.params().values(),
        sac.critic_target.params().values(),
        "the target is set apart from the critics"
    );
    sac
}

fn check(sac: &Sac<f32>, file: &Loaded, call: usize) {
    let dicts = [
        ("actor", sac.actor.state_dict()),
        ("critic", sac.critic.state_dict()),
        ("critic_target", sac.critic_target.state_dict()),
        ("log_alpha", state_dict(&sac.log_alpha, &[])),
    ];
    let mut compared = 0;
    for (network, dict) in &dicts {
        for t in dict {
            let key = format!("after{call}.{network}.{}", t.name);
            close(&key, f32s(t), &vector(file, &key));
            compared += 1;
        }
    }
    // actor: 8 parameters and 2 buffers; each critic pair 12; log_alpha 1.
    assert_eq!(compared, 10 + 12 + 12 + 1);
    for (name, params, state) in [
        ("actor", sac.actor.params(), &sac.actor_optimizer.state),
        ("critic", sac.critic.params(), &sac.critic_optimizer.state),
        ("alpha", &sac.log_alpha, &sac.alpha_optimizer.state),
    ] {
        assert_eq!(state.step, call as u64, "{name} optimizer steps");
        for spec in params.specs() {
            for (moment, values) in [
                ("exp_avg", &state.exp_avg),
                ("exp_avg_sq", &state.exp_avg_sq),
            ] {
                let key = format!("adam{call}.{name}.{}.{moment}", spec.name);
                close(&key, spec.logical(values), &vector(file, &key));
            }
        }
    }
}

#[test]
fn two_sac_updates_match_pytorch_on_cleanrls_modules() {
    let file = fixture("sac_update");
    let mut sac = learner(&file);
    for call in 1..=2 {
        let get = |k: &str| matrix(&file, &format!("b{call}.{k}"));
        let batch = Batch {
            obs: get("obs"),
            actions: get("action"),
            rewards: get("reward"),
            next_obs: get("next_obs"),
            dones: get("done"),
        };
        let stats = sac.update_with_noise(&batch, get("eps_next").view(), get("eps").view());
        for (what, ours) in [
            ("critic", stats.critic_loss),
            ("mean_q", stats.mean_q),
            ("actor", stats.actor_loss),
            ("alpha", stats.alpha),
            ("mean_log_prob", stats.mean_log_prob),
        ] {
            let key = format!("loss{call}.{what}");
            close(&key, [ours as f32], &[scalar(&file, &key)]);
        }
        check(&sac, &file, call);
    }
}

#[test]
fn act_runs_an_actor_cleanrl_saved_as_it_is() {
    let (got, expected) = act_on_fixture("sac", "sac_actor");
    close("actions", got, &expected);
    // A TD3 actor's file read as SAC is refused, naming the tensor it lacks.
    let out = walker()
        .args(["act", "--algo", "sac", "--actor"])
        .arg(fixture_path("td3_actor_state"))
        .write_stdin("")
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("fc_mean.weight"), "{err}");
}
