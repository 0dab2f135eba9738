//! One learner of any algorithm behind one interface: act, explore, update, and its state
//! by name, on the threads it was given.

use super::config::{AgentConfig, Algo};
use crate::env::constants::{ACT_DIM, OBS_DIM};
use crate::learn::{Algorithm, Batch, UpdateStats};
use crate::nn::serialize::{Loaded, SerializeError, TensorData};
use crate::nn::AdamState;
use crate::rng::Pcg64;

/// The actor's network name in every algorithm (its file `actor.safetensors`).
pub const ACTOR: &str = "actor";

/// A network's file in a checkpoint folder.
pub fn file_name(network: &str) -> String {
    format!("{network}.safetensors")
}

pub struct Learner {
    pub algo: Algo,
    core: Box<dyn Algorithm>,
    /// Threads the updates' products are split over (None: this thread alone).
    pool: Option<rayon_core::ThreadPool>,
}

impl Learner {
    /// Networks initialised from `rng` in the algorithm's order (actor first), targets as
    /// copies.
    pub fn new(config: &AgentConfig, rng: &mut Pcg64) -> Learner {
        Learner {
            algo: config.algo(),
            core: config.build(rng),
            pool: None,
        }
    }

    /// Splits each update's products over `threads` threads (1: none), this thread being
    /// the first; the learner should then update on this thread. Every output element is
    /// still summed in the same order by one thread: the same bits for any count, so a run
    /// may be resumed with another. A thread can be given threads once
    /// ([`crate::nn::threads::pool_on_this_thread`]).
    pub fn set_threads(&mut self, threads: usize) -> Result<(), rayon_core::ThreadPoolBuildError> {
        if let Some(pool) = crate::nn::threads::pool_for(threads)? {
            self.pool = Some(pool);
        }
        Ok(())
    }

    pub fn threads(&self) -> usize {
        self.pool.as_ref().map_or(1, |p| p.current_num_threads())
    }

    /// The deterministic action for one observation.
    pub fn act(&mut self, obs: &[f32; OBS_DIM]) -> [f32; ACT_DIM] {
        self.core.act(obs)
    }

    /// The exploring action while training, its noise or sample from `rng`.
    pub fn explore(&mut self, obs: &[f32; OBS_DIM], rng: &mut Pcg64) -> [f64; ACT_DIM] {
        self.core.explore(obs, rng)
    }

    pub fn on_episode_start(&mut self) {
        self.core.on_episode_start();
    }

    pub fn update(&mut self, batch: &Batch<f32>, rng: &mut Pcg64) -> UpdateStats {
        let core = &mut self.core;
        match &self.pool {
            None => core.update(batch, rng),
            Some(_) => crate::nn::threads::with_helpers_awake(|| core.update(batch, rng)),
        }
    }

    pub fn updates(&self) -> u64 {
        self.core.updates()
    }

    /// Its networks' names, the actor first.
    pub fn network_names(&self) -> &'static [&'static str] {
        self.core.network_names()
    }

    pub fn state_dict(&self, network: &str) -> Vec<TensorData> {
        self.core.state_dict(network)
    }

    pub fn load_network(&mut self, network: &str, file: &Loaded) -> Result<(), SerializeError> {
        self.core.load_network(network, file)
    }

    /// Every optimizer's step count, in the algorithm's order (TD3, DDPG: actor, critic).
    pub fn optimizer_steps(&self) -> Vec<u64> {
        self.core
            .optimizers()
            .iter()
            .map(|o| o.state.step)
            .collect()
    }

    /// Adam moments of every optimizer as tensors named
    /// `{optimizer}.{param}.{exp_avg|exp_avg_sq}` (their step counts:
    /// [`Learner::optimizer_steps`]).
    pub fn optimizer_moments(&self) -> Vec<TensorData> {
        let mut out = Vec::new();
        for o in self.core.optimizers() {
            for spec in o.params.specs() {
                let name = |moment: &str| format!("{}.{}.{moment}", o.name, spec.name);
                out.push(TensorData::new(
                    name("exp_avg"),
                    &spec.shape,
                    &spec.logical(&o.state.exp_avg),
                ));
                out.push(TensorData::new(
                    name("exp_avg_sq"),
                    &spec.shape,
                    &spec.logical(&o.state.exp_avg_sq),
                ));
            }
        }
        out
    }

    /// Reads every optimizer's moments, with `steps` their step counts; nothing changes
    /// unless all are valid.
    pub fn load_optimizer_state(
        &mut self,
        file: &Loaded,
        steps: &[u64],
        updates: u64,
    ) -> Result<(), SerializeError> {
        let mut slots = self.core.optimizers_mut();
        if steps.len() != slots.len() {
            return Err(file.invalid(format!(
                "{} optimizer step counts for {} optimizers",
                steps.len(),
                slots.len()
            )));
        }
        let mut staged: Vec<AdamState<f32>> = Vec::with_capacity(slots.len());
        for (slot, &step) in slots.iter().zip(steps) {
            let params = slot.params;
            let mut state = AdamState::zeroed(step, params);
            for spec in params.specs() {
                let name = format!("{}.{}", slot.name, spec.name);
                let m = file.tensor::<f32>(&format!("{name}.exp_avg"), &spec.shape)?;
                let v = file.tensor::<f32>(&format!("{name}.exp_avg_sq"), &spec.shape)?;
                if v.iter().any(|x| x.is_nan() || *x < 0.0 || !x.is_finite())
                    || m.iter().any(|x| !x.is_finite())
                {
                    return Err(
                        file.invalid(format!("tensor '{name}' holds invalid optimizer moments"))
                    );
                }
                spec.store(&mut state.exp_avg, &m);
                spec.store(&mut state.exp_avg_sq, &v);
            }
            staged.push(state);
        }
        for (slot, state) in slots.iter_mut().zip(staged) {
            *slot.state = state;
        }
        drop(slots);
        self.core.set_updates(updates);
        Ok(())
    }

    /// The exploration process's state between episodes (zeros where it keeps none).
    pub fn exploration_state(&self) -> [f64; ACT_DIM] {
        self.core.exploration_state()
    }

    pub fn set_exploration_state(&mut self, state: [f64; ACT_DIM]) {
        self.core.set_exploration_state(state);
    }
}
