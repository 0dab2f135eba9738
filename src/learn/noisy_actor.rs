//! TD3 and DDPG as algorithms: a deterministic actor that explores with added noise
//! (Gaussian or Ornstein-Uhlenbeck), the actor-critic update of `update.rs`, and four
//! networks saved with the study's names.

use ndarray::Array2;
use serde::{Deserialize, Serialize};

use super::algorithm::{
    non_negative, unknown_network, Algorithm, DeterministicActor, OptimizerSlot, OptimizerView,
    Refused,
};
use super::batch::Batch;
use super::networks::{ActorNet, CriticNet, Network, SequentialActor};
use super::noise::{Exploration, Increments, Noise, NoiseConfig};
use super::update::{ActorCritic, TargetNoise, UpdateStats};
use crate::env::constants::{ACT_DIM, OBS_DIM};
use crate::nn::serialize::{Loaded, SerializeError, TensorData};
use crate::nn::state_dict::Match;
use crate::rng::Pcg64;

/// The four networks, in the order a checkpoint holds them.
pub const NETWORKS: [&str; 4] = ["actor", "actor_target", "critic", "critic_target"];

/// TD3's own settings (Fujimoto et al. 2018; SB3's `TD3` arguments): the delayed actor, the
/// target policy's smoothing noise, and how its actor explores.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Td3Settings {
    /// Update the actor (and the targets) every this many critic updates.
    pub policy_delay: u64,
    /// The target policy's smoothing noise: its sigma (0: none) and its clip.
    pub target_noise: f64,
    pub target_noise_clip: f64,
    #[serde(flatten)]
    pub explore: ExploreSettings,
}

impl Td3Settings {
    pub const FIELDS: [&'static str; 9] = [
        "policy_delay",
        "target_noise",
        "target_noise_clip",
        EXPLORE_FIELDS[0],
        EXPLORE_FIELDS[1],
        EXPLORE_FIELDS[2],
        EXPLORE_FIELDS[3],
        EXPLORE_FIELDS[4],
        EXPLORE_FIELDS[5],
    ];

    /// Drops from TD3's part of a table what TD3 never reads under these settings and that
    /// changes nothing: the Ornstein-Uhlenbeck fields beside Gaussian noise, which
    /// configurations written before each algorithm had its own settings carry.
    pub fn drop_inert(table: &mut toml::Table) -> Result<(), Refused> {
        ExploreSettings::drop_inert(table);
        Ok(())
    }

    pub fn check(&self) -> Result<(), Refused> {
        if self.policy_delay == 0 {
            return Err(Refused::new("policy_delay", 0, "must be at least 1"));
        }
        non_negative("target_noise", self.target_noise)?;
        non_negative("target_noise_clip", self.target_noise_clip)?;
        self.explore.check()
    }

    /// The target policy's smoothing, None when `target_noise` is 0.
    pub fn target_noise(&self) -> Option<TargetNoise> {
        (self.target_noise > 0.0).then_some(TargetNoise {
            sigma: self.target_noise,
            clip: self.target_noise_clip,
        })
    }
}

/// DDPG's own settings (Lillicrap et al. 2016): how its actor explores; it updates its actor
/// at every update and smooths no target, so TD3's fields are not its.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DdpgSettings {
    #[serde(flatten)]
    pub explore: ExploreSettings,
}

impl DdpgSettings {
    pub const FIELDS: [&'static str; 6] = EXPLORE_FIELDS;

    /// Drops what configurations written before each algorithm had its own settings gave
    /// DDPG at neutral values (`policy_delay = 1`, `target_noise = 0` and its clip, and the
    /// Ornstein-Uhlenbeck fields beside Gaussian noise); TD3's fields at other values would
    /// make another algorithm than this DDPG, and are refused.
    pub fn drop_inert(table: &mut toml::Table) -> Result<(), Refused> {
        if let Some(delay) = table.remove("policy_delay") {
            if delay.as_integer() != Some(1) {
                return Err(Refused::new(
                    "policy_delay",
                    delay,
                    "DDPG updates its actor at every update (a delayed actor is TD3's)",
                ));
            }
        }
        if let Some(sigma) = table.remove("target_noise") {
            let number = sigma.as_float().or(sigma.as_integer().map(|i| i as f64));
            if number != Some(0.0) {
                return Err(Refused::new(
                    "target_noise",
                    sigma,
                    "DDPG's target policy is not smoothed (target noise is TD3's)",
                ));
            }
            table.remove("target_noise_clip");
        }
        ExploreSettings::drop_inert(table);
        Ok(())
    }

    pub fn check(&self) -> Result<(), Refused> {
        self.explore.check()
    }
}

/// The names of [`ExploreSettings`]' fields, as config files and `--set` spell them.
pub const EXPLORE_FIELDS: [&str; 6] = [
    "exploration",
    "exploration_sigma",
    "ou_theta",
    "ou_increments",
    "ou_reset_each_episode",
    "clip_actions",
];

/// How TD3's and DDPG's deterministic actor explores, as their settings name it: Gaussian
/// noise reads `exploration_sigma`; Ornstein-Uhlenbeck noise also `ou_theta`,
/// `ou_increments` and `ou_reset_each_episode`, which only it has.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ExploreSettings {
    pub exploration: Exploration,
    pub exploration_sigma: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ou_theta: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ou_increments: Option<Increments>,
    /// `OUNoise.reset()` before every episode.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ou_reset_each_episode: Option<bool>,
    /// Clip the noisy action to the action box (the study's DDPG did not).
    pub clip_actions: bool,
}

impl ExploreSettings {
    /// The Ornstein-Uhlenbeck fields beside Gaussian noise, which nothing reads, dropped.
    fn drop_inert(table: &mut toml::Table) {
        if table.get("exploration").and_then(|v| v.as_str()) == Some("gaussian") {
            for field in &EXPLORE_FIELDS[2..5] {
                table.remove(*field);
            }
        }
    }

    pub fn check(&self) -> Result<(), Refused> {
        non_negative("exploration_sigma", self.exploration_sigma)?;
        let ou = [
            ("ou_theta", self.ou_theta.is_some()),
            ("ou_increments", self.ou_increments.is_some()),
            (
                "ou_reset_each_episode",
                self.ou_reset_each_episode.is_some(),
            ),
        ];
        for (field, given) in ou {
            match (self.exploration, given) {
                (Exploration::Ou, false) => {
                    return Err(Refused::new(
                        "exploration",
                        "\"ou\"",
                        format!("Ornstein-Uhlenbeck noise needs '{field}'"),
                    ))
                }
                (Exploration::Gaussian, true) => {
                    return Err(Refused::new(
                        field,
                        "(given)",
                        "only Ornstein-Uhlenbeck noise (exploration = \"ou\") reads it",
                    ))
                }
                _ => {}
            }
        }
        if let Some(theta) = self.ou_theta {
            non_negative("ou_theta", theta)?;
        }
        Ok(())
    }

    /// The noise process (Gaussian noise ignores the Ornstein-Uhlenbeck parameters).
    pub fn noise(&self) -> NoiseConfig {
        NoiseConfig {
            kind: self.exploration,
            sigma: self.exploration_sigma,
            theta: self.ou_theta.unwrap_or(0.0),
            increments: self.ou_increments.unwrap_or(Increments::Normal),
        }
    }

    /// How the actor explores.
    pub fn config(&self) -> ExploreConfig {
        ExploreConfig {
            noise: self.noise(),
            reset_noise_each_episode: self.ou_reset_each_episode.unwrap_or(false),
            clip_actions: self.clip_actions,
        }
    }
}

/// How the deterministic actor explores.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExploreConfig {
    pub noise: NoiseConfig,
    /// `OUNoise.reset()` before every episode.
    pub reset_noise_each_episode: bool,
    /// Clip the noisy action to the action box (the study's DDPG did not).
    pub clip_actions: bool,
}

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
