//! One learner of either algorithm behind one interface: act, update, and its state.

use ndarray::Array2;

use super::config::{AgentConfig, Algo};
use crate::env::constants::{ACT_DIM, OBS_DIM};
use crate::learn::study::{ddpg, td3, Ddpg, Td3};
use crate::learn::{ActorNet, Batch, Network, UpdateStats};
use crate::nn::serialize::{Loaded, SerializeError, TensorData};
use crate::nn::state_dict::Match;
use crate::nn::AdamState;
use crate::rng::Pcg64;

pub enum Core {
    Td3(Box<Td3<f32>>),
    Ddpg(Box<Ddpg<f32>>),
}

/// Runs `$body` with `$l` bound to whichever actor-critic the learner holds.
macro_rules! with_core {
    ($core:expr, $l:ident => $body:expr) => {
        match $core {
            Core::Td3($l) => $body,
            Core::Ddpg($l) => $body,
        }
    };
}

pub struct Learner {
    pub algo: Algo,
    pub core: Core,
    act_input: Array2<f32>,
    /// Threads the updates' products are split over (None: this thread alone).
    pool: Option<rayon_core::ThreadPool>,
}

/// The four networks of a learner.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    Actor,
    ActorTarget,
    Critic,
    CriticTarget,
}

impl Role {
    pub const ALL: [Role; 4] = [
        Role::Actor,
        Role::ActorTarget,
        Role::Critic,
        Role::CriticTarget,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Role::Actor => "actor",
            Role::ActorTarget => "actor_target",
            Role::Critic => "critic",
            Role::CriticTarget => "critic_target",
        }
    }

    /// Its file in a checkpoint folder.
    pub fn file_name(self) -> String {
        format!("{}.safetensors", self.name())
    }
}

impl Learner {
    /// Networks initialised from `rng` (actor first, then critic), targets as copies.
    pub fn new(algo: Algo, config: &AgentConfig, rng: &mut Pcg64) -> Learner {
        let learner = config.learner();
        let core = match algo {
            Algo::Td3 => Core::Td3(Box::new(td3(&learner, rng))),
            Algo::Ddpg => Core::Ddpg(Box::new(ddpg(&learner, rng))),
        };
        Learner {
            algo,
            core,
            act_input: Array2::zeros((1, OBS_DIM)),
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

    /// The deterministic action for one observation (actor in eval mode, as `act` does).
    pub fn act(&mut self, obs: &[f32; OBS_DIM]) -> [f32; ACT_DIM] {
        let input = &mut self.act_input;
        let mut action = [0.0; ACT_DIM];
        with_core!(&mut self.core, l => l.actor.act_one(input, obs, &mut action));
        action
    }

    pub fn update(&mut self, batch: &Batch<f32>, rng: &mut Pcg64) -> UpdateStats {
        let core = &mut self.core;
        match &self.pool {
            None => with_core!(core, l => l.update(batch, rng)),
            Some(_) => crate::nn::threads::with_helpers_awake(
                || with_core!(core, l => l.update(batch, rng)),
            ),
        }
    }

    pub fn updates(&self) -> u64 {
        with_core!(&self.core, l => l.updates)
    }

    pub fn state_dict(&self, role: Role) -> Vec<TensorData> {
        with_core!(&self.core, l => match role {
            Role::Actor => l.actor.state_dict(),
            Role::ActorTarget => l.actor_target.state_dict(),
            Role::Critic => l.critic.state_dict(),
            Role::CriticTarget => l.critic_target.state_dict(),
        })
    }

    pub fn load_network(&mut self, role: Role, file: &Loaded) -> Result<(), SerializeError> {
        with_core!(&mut self.core, l => match role {
            Role::Actor => l.actor.load_state_dict(file, "", Match::Strict),
            Role::ActorTarget => l.actor_target.load_state_dict(file, "", Match::Strict),
            Role::Critic => l.critic.load_state_dict(file, "", Match::Strict),
            Role::CriticTarget => l.critic_target.load_state_dict(file, "", Match::Strict),
        })
    }

    /// Both optimizers' step counts, [actor, critic].
    pub fn optimizer_steps(&self) -> [u64; 2] {
        with_core!(&self.core, l => [l.actor_optimizer.state.step, l.critic_optimizer.state.step])
    }

    /// Adam moments of both optimizers as tensors named
    /// `{actor|critic}.{param}.{exp_avg|exp_avg_sq}` (their step counts:
    /// [`Learner::optimizer_steps`]).
    pub fn optimizer_moments(&self) -> Vec<TensorData> {
        with_core!(&self.core, l => {
            let mut out = Vec::new();
            for (role, params, state) in [
                ("actor", l.actor.params(), &l.actor_optimizer.state),
                ("critic", l.critic.params(), &l.critic_optimizer.state),
            ] {
                for spec in params.specs() {
                    out.push(TensorData::new(format!("{role}.{}.exp_avg", spec.name), &spec.shape, &spec.logical(&state.exp_avg)));
                    out.push(TensorData::new(format!("{role}.{}.exp_avg_sq", spec.name), &spec.shape, &spec.logical(&state.exp_avg_sq)));
                }
            }
            out
        })
    }

    /// Reads both optimizers' moments; nothing changes unless all are valid.
    pub fn load_optimizer_state(
        &mut self,
        file: &Loaded,
        steps: [u64; 2],
        updates: u64,
    ) -> Result<(), SerializeError> {
        with_core!(&mut self.core, l => {
            let mut staged: Vec<AdamState<f32>> = Vec::new();
            for (role, params, step) in [("actor", l.actor.params(), steps[0]), ("critic", l.critic.params(), steps[1])] {
                let mut state = AdamState { step, exp_avg: vec![0.0; params.len()], exp_avg_sq: vec![0.0; params.len()] };
                for spec in params.specs() {
                    let m = file.tensor::<f32>(&format!("{role}.{}.exp_avg", spec.name), &spec.shape)?;
                    let v = file.tensor::<f32>(&format!("{role}.{}.exp_avg_sq", spec.name), &spec.shape)?;
                    if v.iter().any(|x| x.is_nan() || *x < 0.0 || !x.is_finite()) || m.iter().any(|x| !x.is_finite()) {
                        return Err(file.invalid(format!("tensor '{role}.{}' holds invalid optimizer moments", spec.name)));
                    }
                    spec.store(&mut state.exp_avg, &m);
                    spec.store(&mut state.exp_avg_sq, &v);
                }
                staged.push(state);
            }
            let critic = staged.pop().expect("two states");
            let actor = staged.pop().expect("two states");
            l.actor_optimizer.state = actor;
            l.critic_optimizer.state = critic;
            l.updates = updates;
            Ok(())
        })
    }
}
