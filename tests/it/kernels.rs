//! Every numeric kernel this CPU has (AVX-512, AVX2, portable) and every thread count
//! computes the same bits: updates of each learner compared parameter by parameter, and
//! whole `walker train` runs forced onto each kernel with WALKER_KERNEL, or given
//! `--threads`, compared file by file.

use crate::common;

use common::cli::{ok, same, small, walker};
use walker::agent::learner::Learner;
use walker::agent::{AgentConfig, Algo, Preset};
use walker::learn::bench::random_batch;
use walker::learn::ddpg::ddpg;
use walker::learn::td3::td3;
use walker::learn::Network;
use walker::nn::gemm::products_split;
use walker::nn::kernel::{with_kernel, Kernel};
use walker::rng::Pcg64;

/// Every parameter and target parameter of both learners after three updates, as bits
/// (with subnormals kept, and flushed).
fn updated_bits(kernel: Kernel) -> Vec<Vec<u32>> {
    [false, true]
        .into_iter()
        .flat_map(|flush| updated_bits_with(kernel, flush))
        .collect()
}

fn updated_bits_with(kernel: Kernel, flush: bool) -> Vec<Vec<u32>> {
    with_kernel(kernel, || {
        let mut rng = Pcg64::for_purpose(5, 5);
        let batch = random_batch(100, &mut rng);
        let preset = |algo| {
            let mut config = AgentConfig::preset(Preset::Thesis, algo);
            config.flush_subnormals = flush;
            config.learner()
        };
        let mut t = td3::<f32>(&preset(Algo::Td3), &mut rng);
        let mut d = ddpg::<f32>(&preset(Algo::Ddpg), &mut rng);
        for _ in 0..3 {
            t.update(&batch, &mut rng);
            d.update(&batch, &mut rng);
        }
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        vec![
            bits(t.actor.params().values()),
            bits(t.critic.params().values()),
            bits(t.actor_target.params().values()),
            bits(t.critic_target.params().values()),
            bits(d.actor.params().values()),
            bits(d.critic.params().values()),
            bits(d.actor_target.params().values()),
            bits(d.critic_target.params().values()),
        ]
    })
}

#[test]
fn one_update_gives_the_same_bits_on_every_kernel() {
    let kernels: Vec<Kernel> = Kernel::supported().collect();
    eprintln!("kernels on this CPU: {kernels:?}");
    let reference = updated_bits(kernels[0]);
    for &kernel in &kernels[1..] {
        assert!(
            updated_bits(kernel) == reference,
            "{kernel} differs from {}",
            kernels[0]
        );
    }
}

/// Parameters of every algorithm's learner after three updates with products split over
/// `threads`, each learner on a thread of its own (a thread can lead one learner pool in
/// its life).
fn threaded_bits(threads: usize) -> Vec<Vec<u8>> {
    Algo::ALL
        .into_iter()
        .flat_map(|algo| {
            std::thread::spawn(move || {
                let mut rng = Pcg64::for_purpose(5, 6);
                let batch = random_batch(100, &mut rng);
                let config = AgentConfig::preset(algo.info().default_preset, algo);
                let mut learner = Learner::new(&config, &mut rng);
                learner.set_threads(threads).unwrap();
                assert_eq!(learner.threads(), threads);
                for _ in 0..3 {
                    learner.update(&batch, &mut rng);
                }
                learner
                    .network_names()
                    .iter()
                    .map(|&network| {
                        learner
                            .state_dict(network)
                            .into_iter()
                            .flat_map(|t| t.bytes)
                            .collect::<Vec<u8>>()
                    })
                    .collect::<Vec<_>>()
            })
            .join()
            .unwrap()
        })
        .collect()
}

#[test]
fn updates_give_the_same_bits_on_any_number_of_threads() {
    let reference = threaded_bits(1);
    for threads in [2, 3] {
        let before = products_split();
        let got = threaded_bits(threads);
        assert!(
            products_split() > before,
            "no product was split on {threads} threads"
        );
        assert!(got == reference, "{threads} threads differ from one");
    }
}

#[test]
fn training_runs_are_byte_identical_on_any_number_of_threads() {
    let root = tempfile::tempdir().unwrap();
    // The study's network sizes: products big enough to be split.
    let train = |dir: &std::path::Path, threads: &str, episodes: &str, resume: bool| {
        let mut cmd = walker();
        cmd.args([
            "train",
            "--quiet",
            "--threads",
            threads,
            "--episodes",
            episodes,
        ]);
        if resume {
            cmd.arg("--resume").arg(dir);
        } else {
            cmd.args(["td3", "--seed", "2", "--checkpoint-every", "1", "--out"])
                .arg(dir)
                .args(["--set", "buffer_size=5000"]);
        }
        ok(&cmd.output().unwrap());
    };
    let one = root.path().join("one");
    let two = root.path().join("two");
    let resumed = root.path().join("resumed");
    train(&one, "1", "3", false);
    train(&two, "2", "3", false);
    same(&one, &two);
    // Two episodes on three threads, the third on one.
    train(&resumed, "3", "2", false);
    train(&resumed, "1", "3", true);
    same(&one, &resumed);
}

#[test]
fn training_runs_are_byte_identical_on_every_kernel() {
    let root = tempfile::tempdir().unwrap();
    let kernels: Vec<Kernel> = Kernel::supported().collect();
    // Updates begin late in each run, so that the portable kernel, some twenty times slower
    // than AVX-512, costs seconds rather than a minute: TD3 updates 1,213 times over its
    // three episodes (1534, 206 and 73 steps), SAC 773 times in its third (after 78 and 95
    // steps), DDPG 81 times (181 steps in all); each run checkpoints after every episode.
    for (algo, learning_starts, updates) in [
        ("td3", "600", 1213),
        ("ddpg", "100", 81),
        ("sac", "1000", 773),
    ] {
        for &kernel in &kernels {
            let dir = root.path().join(format!("{algo}-{kernel}"));
            let out = walker()
                .env("WALKER_KERNEL", kernel.name())
                .args(["train", algo, "--quiet", "--episodes", "3", "--seed", "4"])
                .args(["--checkpoint-every", "1", "--out"])
                .arg(&dir)
                .args(small(algo))
                .args(["--set", &format!("learning_starts={learning_starts}")])
                .output()
                .unwrap();
            ok(&out);
            let config = std::fs::read_to_string(dir.join("config.toml")).unwrap();
            assert!(
                config.contains(&format!("kernel = \"{kernel}\"")),
                "config.toml names the kernel:\n{config}"
            );
            // Not a comparison of runs that never updated.
            let state: serde_json::Value = serde_json::from_str(
                &std::fs::read_to_string(dir.join("checkpoint/state.json")).unwrap(),
            )
            .unwrap();
            assert_eq!(state["updates"], updates, "{algo} on {kernel}");
            // metrics.csv, eval.csv and every checkpoint file, byte for byte.
            same(&root.path().join(format!("{algo}-{}", kernels[0])), &dir);
        }
    }
}

#[test]
fn an_unknown_or_missing_kernel_is_refused_with_exit_2() {
    let out = walker()
        .env("WALKER_KERNEL", "avx9")
        .args(["rollout", "--seed", "1"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(
        err.trim(),
        "error: WALKER_KERNEL=\"avx9\" is not a kernel; expected avx512, avx2 or portable"
    );
    for kernel in Kernel::ALL.into_iter().filter(|k| !k.is_supported()) {
        let out = walker()
            .env("WALKER_KERNEL", kernel.name())
            .args(["bench", "env", "--steps", "10"])
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "{kernel}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(&format!(
            "WALKER_KERNEL=\"{kernel}\": this CPU cannot run it"
        )));
    }
}
