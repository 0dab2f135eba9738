//! Timing of the study's updates on random data (`walker bench learner`).

use std::time::Instant;

use ndarray::Array2;
use rand::Rng;
use rand_distr::StandardNormal;

use super::batch::Batch;
use super::networks::{ACT, OBS};
use super::study::{ddpg, td3, LearnerConfig};
use crate::nn::gemm::gemm;
use crate::rng::Pcg64;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LearnerBench {
    pub td3_ms_per_update: f64,
    pub ddpg_ms_per_update: f64,
    /// ndarray's `general_mat_mul` (matrixmultiply) on 100x256 times 256x256, f32.
    pub sgemm_gflops: f64,
    /// This crate's allocation-free kernel on the same product.
    pub walker_sgemm_gflops: f64,
}

/// A batch of plausible random transitions.
pub fn random_batch(batch: usize, rng: &mut Pcg64) -> Batch<f32> {
    let mut b = Batch::zeros(batch, OBS, ACT);
    for v in b.obs.iter_mut().chain(b.next_obs.iter_mut()) {
        *v = rng.sample::<f32, _>(StandardNormal);
    }
    for v in b.actions.iter_mut() {
        *v = rng.random_range(-1.0..1.0);
    }
    for v in b.rewards.iter_mut() {
        *v = rng.random_range(-1.0..1.0);
    }
    for v in b.dones.iter_mut() {
        *v = if rng.random_range(0.0..1.0) < 0.02 {
            1.0
        } else {
            0.0
        };
    }
    b
}

fn gflops(iterations: usize, mut run: impl FnMut()) -> f64 {
    for _ in 0..20 {
        run();
    }
    let start = Instant::now();
    for _ in 0..iterations {
        run();
    }
    2.0 * 100.0 * 256.0 * 256.0 * iterations as f64 / start.elapsed().as_secs_f64() / 1e9
}

/// Times `updates` TD3 updates and `updates / 2` DDPG updates (after warm-up),
/// single-threaded, of learners configured by `td3_config` and `ddpg_config` (the study's
/// presets, in `walker bench`).
pub fn bench_learners(
    updates: usize,
    td3_config: &LearnerConfig,
    ddpg_config: &LearnerConfig,
) -> LearnerBench {
    let mut rng = Pcg64::for_purpose(0, 0xBE4C);
    let batch = random_batch(100, &mut rng);

    let a = Array2::<f32>::from_shape_fn((100, 256), |(i, j)| ((i * 7 + j) % 13) as f32 * 0.1);
    let b = Array2::<f32>::from_shape_fn((256, 256), |(i, j)| ((i + 3 * j) % 11) as f32 * 0.1);
    let mut c = Array2::<f32>::zeros((100, 256));
    let sgemm_gflops = gflops(2000, || {
        ndarray::linalg::general_mat_mul(1.0, &a, &b, 0.0, &mut c)
    });
    let walker_sgemm_gflops = gflops(2000, || gemm(1.0, a.view(), b.view(), 0.0, c.view_mut()));

    let mut learner = td3::<f32>(td3_config, &mut rng);
    for _ in 0..20 {
        learner.update(&batch, &mut rng);
    }
    let start = Instant::now();
    for _ in 0..updates {
        learner.update(&batch, &mut rng);
    }
    let td3_ms_per_update = start.elapsed().as_secs_f64() * 1e3 / updates as f64;

    let mut learner = ddpg::<f32>(ddpg_config, &mut rng);
    for _ in 0..10 {
        learner.update(&batch, &mut rng);
    }
    let n = (updates / 2).max(1);
    let start = Instant::now();
    for _ in 0..n {
        learner.update(&batch, &mut rng);
    }
    let ddpg_ms_per_update = start.elapsed().as_secs_f64() * 1e3 / n as f64;
    LearnerBench {
        td3_ms_per_update,
        ddpg_ms_per_update,
        sgemm_gflops,
        walker_sgemm_gflops,
    }
}
