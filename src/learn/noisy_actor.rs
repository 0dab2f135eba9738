//! TD3 and DDPG as algorithms (their update in `td3.rs`, their settings in `td3.rs` and
//! `ddpg.rs`): a deterministic actor that explores with added noise (Gaussian or
//! Ornstein-Uhlenbeck, set in `explore.rs`), and four networks saved with the study's names.

use ndarray::Array2;

use super::algorithm::{
    unknown_network, Algorithm, DeterministicActor, OptimizerSlot, OptimizerView,
};
use super::batch::Batch;
use super::explore::ExploreConfig;
use super::networks::{ActorNet, CriticNet, Network, SequentialActor};
use super::noise::Noise;
use super::td3::ActorCritic;
use super::update::UpdateStats;
use crate::env::constants::{ACT_DIM, OBS_DIM};
use crate::nn::serialize::{Loaded, SerializeError, TensorData};
use crate::nn::state_dict::Match;
use crate::rng::Pcg64;

/// The four networks, in the order a checkpoint holds them.
pub const NETWORKS: [&str; 4] = ["actor", "actor_target", "critic", "critic_target"];

pub struct NoisyActorCritic<C> {
    pub core: ActorCritic<f32, SequentialActor<f32>, C>,
    explore: ExploreConfig,
    noise: Noise,
    input: Array2<f32>,
}

impl<C: CriticNet<f32>> NoisyActorCritic<C> {
    pub fn new(core: ActorCritic<f32, SequentialActor<f32>, C>, explore: ExploreConfig) -> Self {
        NoisyActorCritic {
            core,
            explore,
            noise: Noise::new(explore.noise),
            input: Array2::zeros((1, OBS_DIM)),
        }
    }
}

impl<C: CriticNet<f32>> Algorithm for NoisyActorCritic<C> {
    fn act(&mut self, obs: &[f32; OBS_DIM]) -> [f32; ACT_DIM] {
        let mut action = [0.0; ACT_DIM];
        self.core.actor.act_one(&mut self.input, obs, &mut action);
        action
    }

    fn explore(&mut self, obs: &[f32; OBS_DIM], rng: &mut Pcg64) -> [f64; ACT_DIM] {
        let deterministic = self.act(obs);
        let noise = self.noise.sample(rng);
        std::array::from_fn(|k| {
            let a = deterministic[k] as f64 + noise[k];
            if self.explore.clip_actions {
                a.clamp(-1.0, 1.0)
            } else {
                a
            }
        })
    }

    fn on_episode_start(&mut self) {
        if self.explore.reset_noise_each_episode {
            self.noise.reset();
        }
    }

    fn update(&mut self, batch: &Batch<f32>, rng: &mut Pcg64) -> UpdateStats {
        self.core.update(batch, rng)
    }

    fn updates(&self) -> u64 {
        self.core.updates
    }

    fn set_updates(&mut self, updates: u64) {
        self.core.updates = updates;
    }

    fn network_names(&self) -> &'static [&'static str] {
        &NETWORKS
    }

    fn state_dict(&self, name: &str) -> Vec<TensorData> {
        let c = &self.core;
        match name {
            "actor" => c.actor.state_dict(),
            "actor_target" => c.actor_target.state_dict(),
            "critic" => c.critic.state_dict(),
            "critic_target" => c.critic_target.state_dict(),
            other => unknown_network(other, &NETWORKS),
        }
    }

    fn load_network(&mut self, name: &str, file: &Loaded) -> Result<(), SerializeError> {
        let c = &mut self.core;
        match name {
            "actor" => c.actor.load_state_dict(file, "", Match::Strict),
            "actor_target" => c.actor_target.load_state_dict(file, "", Match::Strict),
            "critic" => c.critic.load_state_dict(file, "", Match::Strict),
            "critic_target" => c.critic_target.load_state_dict(file, "", Match::Strict),
            other => unknown_network(other, &NETWORKS),
        }
    }

    fn optimizers(&self) -> Vec<OptimizerView<'_>> {
        let c = &self.core;
        vec![
            OptimizerView {
                name: "actor",
                params: c.actor.params(),
                state: &c.actor_optimizer.state,
            },
            OptimizerView {
                name: "critic",
                params: c.critic.params(),
                state: &c.critic_optimizer.state,
            },
        ]
    }

    fn optimizers_mut(&mut self) -> Vec<OptimizerSlot<'_>> {
        let c = &mut self.core;
        vec![
            OptimizerSlot {
                name: "actor",
                params: c.actor.params(),
                state: &mut c.actor_optimizer.state,
            },
            OptimizerSlot {
                name: "critic",
                params: c.critic.params(),
                state: &mut c.critic_optimizer.state,
            },
        ]
    }

    fn exploration_state(&self) -> [f64; ACT_DIM] {
        self.noise.state
    }

    fn set_exploration_state(&mut self, state: [f64; ACT_DIM]) {
        self.noise.state = state;
    }
}

/// A TD3 or DDPG actor alone, deterministic (batch-norm in eval mode).
pub struct ActorAlone {
    net: SequentialActor<f32>,
    input: Array2<f32>,
}

impl ActorAlone {
    pub fn new(net: SequentialActor<f32>) -> ActorAlone {
        ActorAlone {
            net,
            input: Array2::zeros((1, OBS_DIM)),
        }
    }
}

impl DeterministicActor for ActorAlone {
    fn act(&mut self, obs: &[f32; OBS_DIM]) -> [f32; ACT_DIM] {
        let mut action = [0.0; ACT_DIM];
        self.net.act_one(&mut self.input, obs, &mut action);
        action
    }
}
