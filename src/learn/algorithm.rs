//! The seam every algorithm plugs into, as Stable-Baselines3's off-policy base: the trainer
//! owns the loop, the replay buffer, the random steps, evaluation and the run's files; an
//! algorithm acts, explores in its own way, updates from a batch, and names the networks,
//! optimizer states and exploration state it saves. TD3 and DDPG implement it once
//! (`noisy_actor.rs`, a deterministic actor plus noise), SAC on its own (`sac.rs`).
//!
//! Checkpoints, resume, `--init-from` and verify go through the names given here, so an
//! algorithm's files are `NAME.safetensors` for each of its networks and one
//! `optimizer.safetensors` whose tensors are `OPTIMIZER.PARAM.{exp_avg|exp_avg_sq}`.

use crate::env::constants::{ACT_DIM, OBS_DIM};
use crate::nn::serialize::{Loaded, SerializeError, TensorData};
use crate::nn::{AdamState, Params};
use crate::rng::Pcg64;

use super::batch::Batch;
use super::update::UpdateStats;

/// One optimizer of an algorithm, read: the parameters it steps and its Adam state.
pub struct OptimizerView<'a> {
    pub name: &'static str,
    pub params: &'a Params<f32>,
    pub state: &'a AdamState<f32>,
}

/// One optimizer of an algorithm, to restore: its state is replaced whole.
pub struct OptimizerSlot<'a> {
    pub name: &'static str,
    pub params: &'a Params<f32>,
    pub state: &'a mut AdamState<f32>,
}

/// A learning algorithm on BipedalWalker's observations and actions, in f32.
pub trait Algorithm: Send {
    /// The deterministic action (evaluation, the solved test, `walker act`).
    fn act(&mut self, obs: &[f32; OBS_DIM]) -> [f32; ACT_DIM];

    /// The action to take while training, drawing what it needs from `rng` (the run's
    /// exploration stream).
    fn explore(&mut self, obs: &[f32; OBS_DIM], rng: &mut Pcg64) -> [f64; ACT_DIM];

    /// Called before each training episode's first step.
    fn on_episode_start(&mut self) {}

    /// One update from a batch; any noise it needs comes from `rng` (the run's update
    /// stream). The statistics are what metrics.csv records per episode.
    fn update(&mut self, batch: &Batch<f32>, rng: &mut Pcg64) -> UpdateStats;

    /// Updates made so far.
    fn updates(&self) -> u64;

    /// Restores the update count of a checkpoint.
    fn set_updates(&mut self, updates: u64);

    /// Its networks' names, in the order they are built and saved; each is a file
    /// `NAME.safetensors` in a checkpoint. The first is the actor.
    fn network_names(&self) -> &'static [&'static str];

    /// The tensors of the network `name` (one of [`Algorithm::network_names`]).
    fn state_dict(&self, name: &str) -> Vec<TensorData>;

    /// Loads the network `name` from `file`, all or nothing.
    fn load_network(&mut self, name: &str, file: &Loaded) -> Result<(), SerializeError>;

    /// Its optimizers, in the order their step counts are recorded.
    fn optimizers(&self) -> Vec<OptimizerView<'_>>;

    /// The same optimizers, to restore.
    fn optimizers_mut(&mut self) -> Vec<OptimizerSlot<'_>>;

    /// The exploration process's state between episodes (DDPG's Ornstein-Uhlenbeck noise);
    /// zeros where exploration keeps none.
    fn exploration_state(&self) -> [f64; ACT_DIM] {
        [0.0; ACT_DIM]
    }

    fn set_exploration_state(&mut self, _state: [f64; ACT_DIM]) {}
}

/// A trained actor alone, deterministic: what `walker act`, `eval` and `render` run.
pub trait DeterministicActor: Send {
    fn act(&mut self, obs: &[f32; OBS_DIM]) -> [f32; ACT_DIM];
}

/// A setting an algorithm refuses: the field, its value and why (the configuration layer
/// reports it as it reports its own).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("config field '{field}' = {value}: {why}")]
pub struct Refused {
    pub field: &'static str,
    pub value: String,
    pub why: String,
}

impl Refused {
    pub fn new(field: &'static str, value: impl std::fmt::Display, why: impl Into<String>) -> Self {
        Refused {
            field,
            value: value.to_string(),
            why: why.into(),
        }
    }
}

/// Checks that `value` (of `field`) is finite and at least 0.
pub fn non_negative(field: &'static str, value: f64) -> Result<(), Refused> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(Refused::new(field, value, "must be a finite number >= 0"))
    }
}

/// Checks that `value` (of `field`) is finite and above 0.
pub fn positive(field: &'static str, value: f64) -> Result<(), Refused> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(Refused::new(field, value, "must be a finite number > 0"))
    }
}

/// A network's name that is not one of `names`: the caller asked for what the algorithm
/// does not have.
pub fn unknown_network(name: &str, names: &[&str]) -> ! {
    panic!("no network '{name}' here (networks: {names:?})")
}
