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
    let updates = updates.max(1);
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
