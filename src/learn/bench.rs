//! What `walker bench` times below the algorithms: random batches for their updates, the
//! sgemm of their widest layers, and each product of the study's layers on every kernel.

use std::time::Instant;

use ndarray::Array2;
use rand::Rng;
use rand_distr::StandardNormal;

use super::batch::Batch;
use super::networks::{ACT, OBS};
use crate::nn::gemm::{gemm, gemm_bias, multiply_add_peak, PEAK_SECONDS};
use crate::nn::kernel::{with_kernel, Kernel};
use crate::nn::layers::Linear;
use crate::nn::params::Params;
use crate::rng::Pcg64;

/// The matrix product the study's networks spend most of an update in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SgemmBench {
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

/// GFLOP/s of a 100x256 by 256x256 product in f32, ndarray's and this crate's, the latter
/// split over `threads` threads.
pub fn sgemm(threads: usize) -> Result<SgemmBench, rayon_core::ThreadPoolBuildError> {
    let _pool = crate::nn::threads::pool_for(threads)?;
    let a = Array2::<f32>::from_shape_fn((100, 256), |(i, j)| ((i * 7 + j) % 13) as f32 * 0.1);
    let b = Array2::<f32>::from_shape_fn((256, 256), |(i, j)| ((i + 3 * j) % 11) as f32 * 0.1);
    let mut c = Array2::<f32>::zeros((100, 256));
    let sgemm_gflops = gflops(2000, || {
        ndarray::linalg::general_mat_mul(1.0, &a, &b, 0.0, &mut c)
    });
    let walker_sgemm_gflops = gflops(2000, || gemm(1.0, a.view(), b.view(), 0.0, c.view_mut()));
    Ok(SgemmBench {
        sgemm_gflops,
        walker_sgemm_gflops,
    })
}

/// One of the products a study update makes, timed on one kernel.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ProductTiming {
    pub kernel: &'static str,
    /// `forward` (x W^T + b), `weight_grad` (dy^T x) or `input_grad` (dy W).
    pub product: &'static str,
    pub m: usize,
    pub k: usize,
    pub n: usize,
    pub gflops: f64,
    /// One thread's multiply-add peak with this kernel, in GFLOP/s (measured once per kernel,
    /// before the products and the helper threads start): what no product on one thread can
    /// pass. (With `--threads`, a product large enough to be split can.)
    pub peak_gflops: f64,
}

/// The study's layer shapes `(inputs, outputs)` at batch 100: TD3's actor and critics,
/// DDPG's actor and critic.
const LAYERS: [(usize, usize); 6] = [
    (24, 256),
    (28, 256),
    (256, 256),
    (24, 600),
    (600, 300),
    (256, 4),
];

/// GFLOP/s of each product of each study layer on each kernel this CPU supports.
pub fn bench_products(
    iterations: usize,
    threads: usize,
) -> Result<Vec<ProductTiming>, rayon_core::ThreadPoolBuildError> {
    let _pool = crate::nn::threads::pool_for(threads)?;
    // Before the helpers spin (on a 2-vCPU host they may share a core with this thread).
    let peaks: Vec<(Kernel, f64)> = Kernel::supported()
        .map(|kernel| {
            let peak = multiply_add_peak(kernel, PEAK_SECONDS);
            (kernel, 2.0 * peak / 1e9)
        })
        .collect();
    Ok(crate::nn::threads::with_helpers_awake(|| {
        products_here(iterations, &peaks)
    }))
}

fn products_here(iterations: usize, peaks: &[(Kernel, f64)]) -> Vec<ProductTiming> {
    let batch = 100;
    let mut out = Vec::new();
    for &(kernel, peak_gflops) in peaks {
        // The portable kernel's fused multiply-adds are in software on x86: far slower.
        let iterations = match kernel {
            Kernel::Portable if cfg!(target_arch = "x86_64") => (iterations / 50).max(2),
            _ => iterations,
        };
        with_kernel(kernel, || {
            for (inputs, outputs) in LAYERS {
                let x = Array2::<f32>::from_shape_fn((batch, inputs), |(i, j)| {
                    ((i * 7 + j) % 13) as f32 * 0.1
                });
                // W and its gradient where a Linear layer keeps them (`W^T` row-major
                // unless the layer is narrow), seen `[out, in]`.
                let mut params = Params::<f32>::new();
                let layer = Linear::new(&mut params, "fc", inputs, outputs);
                layer
                    .weight
                    .view_mut(params.values_mut())
                    .indexed_iter_mut()
                    .for_each(|((i, j), w)| *w = ((i + 3 * j) % 11) as f32 * 0.1);
                let (values, grads) = params.split();
                let w = layer.weight.view(values);
                let dy = Array2::<f32>::from_shape_fn((batch, outputs), |(i, j)| {
                    ((i + j) % 5) as f32 * 0.1
                });
                let bias = ndarray::Array1::<f32>::zeros(outputs);
                let mut y = Array2::<f32>::zeros((batch, outputs));
                let mut dx = Array2::<f32>::zeros((batch, inputs));
                let flop = 2.0 * (batch * inputs * outputs) as f64;
                let mut time = |product, (m, k, n), run: &mut dyn FnMut()| {
                    for _ in 0..10 {
                        run();
                    }
                    let start = Instant::now();
                    for _ in 0..iterations {
                        run();
                    }
                    let seconds = start.elapsed().as_secs_f64();
                    out.push(ProductTiming {
                        kernel: kernel.name(),
                        product,
                        m,
                        k,
                        n,
                        gflops: flop * iterations as f64 / seconds / 1e9,
                        peak_gflops,
                    });
                };
                time("forward", (batch, inputs, outputs), &mut || {
                    gemm_bias(x.view(), w.t(), bias.view(), y.view_mut())
                });
                time("weight_grad", (outputs, batch, inputs), &mut || {
                    gemm(1.0, dy.t(), x.view(), 0.0, layer.weight.view_mut(grads))
                });
                time("input_grad", (batch, outputs, inputs), &mut || {
                    gemm(1.0, dy.view(), w, 0.0, dx.view_mut())
                });
            }
        });
    }
    out
}
