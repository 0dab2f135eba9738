//! Long-running use of the environment: memory stays flat, no seed panics.

use walker::env::BipedalWalker;
use walker::policy::{Policy, RandomPolicy};
use walker::rng::Pcg64;

/// Resident set size in KiB, from /proc/self/statm (Linux).
fn rss_kib() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/self/statm").ok()?;
    let pages: u64 = text.split_whitespace().nth(1)?.parse().ok()?;
    Some(pages * 4)
}

#[test]
fn ten_thousand_resets_do_not_grow_memory() {
    let mut env = BipedalWalker::new(true).unwrap();
    let mut policy = RandomPolicy::new(Pcg64::for_purpose(7, 7));
    let mut run = |env: &mut BipedalWalker, resets: u64| {
        for k in 0..resets {
            let (mut obs, _) = env.reset(Some(k)).unwrap();
            for _ in 0..5 {
                let s = env.step(&policy.act(&obs)).unwrap();
                obs = s.obs;
                if s.done() {
                    break;
                }
            }
        }
    };
    run(&mut env, 500);
    let Some(before) = rss_kib() else {
        eprintln!("no /proc/self/statm here; memory check skipped");
        return;
    };
    run(&mut env, 10_000);
    let after = rss_kib().unwrap();
    let (bodies, joints) = env.world_counts();
    assert_eq!(joints, 4);
    assert_eq!(bodies, 5 + 199 + env.course().obstacles.len());
    println!("RSS after 500 resets {before} KiB, after 10,500: {after} KiB");
    assert!(
        after < before + 4 * 1024,
        "memory grew from {before} KiB to {after} KiB"
    );
}

#[test]
fn no_seed_panics_normal_or_hardcore() {
    for hardcore in [false, true] {
        let mut env = BipedalWalker::new(hardcore).unwrap();
        for seed in 0..400u64 {
            let mut policy = RandomPolicy::new(Pcg64::for_purpose(seed, 3));
            let (mut obs, _) = env.reset(Some(seed)).unwrap();
            assert!(obs.iter().all(|v| v.is_finite()), "seed {seed}");
            for _ in 0..120 {
                let s = env.step(&policy.act(&obs)).unwrap();
                assert!(
                    s.obs.iter().all(|v| v.is_finite()) && s.reward.is_finite(),
                    "seed {seed}"
                );
                obs = s.obs;
                if s.done() {
                    break;
                }
            }
        }
        // Seeds far from zero take the two-word SeedSequence path.
        for seed in [u32::MAX as u64, 1 << 40, u64::MAX] {
            env.reset(Some(seed)).unwrap();
        }
    }
}
