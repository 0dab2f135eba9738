//! Timing for `walker bench learner`, of any algorithm of the table: its update alone on
//! random data, and whole training steps (explore, step the env, store through the
//! trainer's own `store`, sample and update, as the trainer's loop does them once learning
//! has started, without its files).

use std::time::Instant;

use super::config::AgentConfig;
use super::learner::Learner;
use super::replay::{Replay, ReplayError};
use crate::env::constants::{ACT_DIM, OBS_DIM};
use crate::env::{BipedalWalker, EnvError};
use crate::learn::bench::random_batch;
use crate::learn::Batch;
use crate::nn::gemm::{multiply_add_peak, PEAK_SECONDS};
use crate::rng::Pcg64;

#[derive(Debug, thiserror::Error)]
pub enum StepBenchError {
    #[error(transparent)]
    Replay(#[from] ReplayError),
    #[error(transparent)]
    Env(#[from] EnvError),
    #[error("cannot start the learner's threads")]
    Threads(#[from] rayon_core::ThreadPoolBuildError),
}

/// How long one update took, in milliseconds: over all the timed updates, and in the
/// fastest block of [`UPDATE_BLOCK`] of them (a shared host's slow minutes make the mean
/// wander; the best block is what the code does when the core is its own, as `timeit`
/// takes the best of its repeats).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UpdateTiming {
    pub mean_ms: f64,
    pub best_block_ms: f64,
    /// The multiply-adds of an update's matrix products (m k n each), the mean over the timed
    /// updates: TD3's actor learns every other update; SAC's and DDPG's updates make the same
    /// products each time (SAC's actor step splits the batch between the critics' heads, but
    /// every row goes through one).
    pub multiply_adds: f64,
    /// One thread's multiply-add peak with the active kernel (a second), the better of two
    /// measurements just before and just after the updates: a shared host's clock moves, so
    /// the peak is the one of the minute the updates ran in.
    pub peak_multiply_adds_per_s: f64,
    /// The threads the updates ran on.
    pub threads: usize,
}

impl UpdateTiming {
    /// The update's products in GFLOP/s (two per multiply-add) in the fastest block.
    pub fn best_gflops(&self) -> f64 {
        2.0 * self.multiply_adds / (self.best_block_ms * 1e6)
    }

    /// The threads' multiply-add peak in GFLOP/s: one thread's times the threads.
    pub fn peak_gflops(&self) -> f64 {
        2.0 * self.peak_multiply_adds_per_s * self.threads as f64 / 1e9
    }

    /// The fastest block's products as a share of [`UpdateTiming::peak_gflops`], what the
    /// threads' multiply-add units could do in that time (its inverse: how much faster any
    /// code could make them on this CPU).
    pub fn fraction_of_peak(&self) -> f64 {
        self.best_gflops() / self.peak_gflops()
    }
}

/// Updates per timed block of [`update_ms`] (`scripts/bench_torch.py` times alike).
pub const UPDATE_BLOCK: usize = 10;

/// Milliseconds per update of a learner of `config` on a random batch of its batch size,
/// over `updates` updates after `warmup`, on `threads` threads, timed in blocks of
/// [`UPDATE_BLOCK`] (the last may be shorter, and is then not a candidate for the best).
pub fn update_ms(
    config: &AgentConfig,
    warmup: usize,
    updates: usize,
    threads: usize,
) -> Result<UpdateTiming, rayon_core::ThreadPoolBuildError> {
    let mut rng = Pcg64::for_purpose(0, 0xBE4C);
    let batch = random_batch(config.batch_size, &mut rng);
    let mut learner = Learner::new(config, &mut rng);
    learner.set_threads(threads)?;
    for _ in 0..warmup {
        learner.update(&batch, &mut rng);
    }
    let kernel = crate::nn::kernel::active();
    let peak_before = multiply_add_peak(kernel, PEAK_SECONDS);
    let updates = updates.max(1);
    let products_before = crate::nn::gemm::multiply_adds();
    let mut total = 0.0;
    let mut best_block_ms = f64::INFINITY;
    let mut done = 0;
    while done < updates {
        let block = UPDATE_BLOCK.min(updates - done);
        let start = Instant::now();
        for _ in 0..block {
            learner.update(&batch, &mut rng);
        }
        let ms = start.elapsed().as_secs_f64() * 1e3;
        total += ms;
        // A short last block counts only when it is the only one (fewer updates than a block):
        // the best of fewer updates would be biased low.
        if block == UPDATE_BLOCK || done == 0 {
            best_block_ms = best_block_ms.min(ms / block as f64);
        }
        done += block;
    }
    Ok(UpdateTiming {
        mean_ms: total / updates as f64,
        best_block_ms,
        multiply_adds: (crate::nn::gemm::multiply_adds() - products_before) as f64 / updates as f64,
        peak_multiply_adds_per_s: peak_before.max(multiply_add_peak(kernel, PEAK_SECONDS)),
        threads,
    })
}

/// Training steps per second with an update at every step (TD3's and DDPG's rhythm once
/// learning has started), after `warmup` steps that fill the replay buffer.
pub fn training_steps_per_s(
    config: &AgentConfig,
    warmup: usize,
    steps: usize,
    threads: usize,
) -> Result<f64, StepBenchError> {
    let mut rng = Pcg64::for_purpose(0, 0xBE4D);
    let mut learner = Learner::new(config, &mut rng);
    learner.set_threads(threads)?;
    let mut replay = Replay::new(config.buffer_size.min(warmup + steps))?;
    let mut batch = Batch::zeros(config.batch_size, OBS_DIM, ACT_DIM);
    let mut env = BipedalWalker::new(false)?;
    let (mut obs, _) = env.reset(Some(0))?;
    let warmup = warmup.max(config.batch_size);
    let mut start = Instant::now();
    for step in 0..warmup + steps {
        if step == warmup {
            start = Instant::now();
        }
        let action = learner.explore(&obs, &mut rng);
        let s = env.step(&action)?;
        super::run::store(config, &mut replay, &obs, &action, &s);
        if step >= warmup {
            replay.sample_into(&mut batch, &mut rng);
            learner.update(&batch, &mut rng);
        }
        obs = if s.done() {
            learner.on_episode_start();
            env.reset(None)?.0
        } else {
            s.obs
        };
    }
    Ok(steps as f64 / start.elapsed().as_secs_f64())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::agent::{Algo, Preset};

    /// SAC's update on the `paper` preset makes the products listed here row by row (obs 24,
    /// action 4, 256-256, batch 256), those CleanRL's update needs: a product run twice, or
    /// a gradient computed that no step reads, changes the count. (PyTorch's own run of
    /// CleanRL's update makes more: `scripts/bench_torch.py` counts them.)
    #[test]
    fn a_sac_update_makes_the_products_listed_row_by_row() {
        let config = AgentConfig::preset(Preset::Paper, Algo::Sac);
        assert_eq!(config.batch_size, 256);
        let actor_forward = 24 * 256 + 256 * 256 + 2 * 256 * 4;
        let head_forward = 28 * 256 + 256 * 256 + 256;
        let critic_forward = 2 * head_forward;
        // Weight gradients, then the input gradients of the output and the hidden layer
        // (the first layer's input gradient is not wanted).
        let head_backward = head_forward + 256 + 256 * 256;
        // Through one head a row, down to the first layer's 4 action inputs.
        let action_gradient = 256 + 256 * 256 + 4 * 256;
        let actor_backward = actor_forward + 2 * 4 * 256 + 256 * 256;
        let per_row = actor_forward          // the next states' sample
            + critic_forward                 // the targets' critics
            + critic_forward                 // the critics' step
            + 2 * head_backward
            + actor_forward                  // the actor step's sample
            + critic_forward                 // through the updated critics
            + action_gradient
            + actor_backward;
        let timing = update_ms(&config, 1, 2, 1).unwrap();
        assert_eq!(timing.multiply_adds, (256 * per_row) as f64);
        assert!(timing.peak_multiply_adds_per_s > 0.0 && timing.threads == 1);
        let fraction = timing.fraction_of_peak();
        assert!(fraction > 0.0 && fraction.is_finite(), "{fraction}");
    }

    #[test]
    fn the_rates_are_two_flops_a_multiply_add_against_every_threads_peak() {
        let one = UpdateTiming {
            mean_ms: 2.0,
            best_block_ms: 1.0,
            multiply_adds: 1e6,
            peak_multiply_adds_per_s: 1e9,
            threads: 1,
        };
        assert_eq!(one.best_gflops(), 2.0);
        assert_eq!(one.peak_gflops(), 2.0);
        assert_eq!(one.fraction_of_peak(), 1.0);
        let two = UpdateTiming { threads: 2, ..one };
        assert_eq!(two.peak_gflops(), 4.0);
        assert_eq!(two.fraction_of_peak(), 0.5);
    }
}
