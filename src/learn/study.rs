//! The study's two learners with its hyperparameters (listings 8.5 and 8.13), configurable.

use serde::{Deserialize, Serialize};

use super::networks::{DdpgCritic, SequentialActor, Td3Critic, ACT, OBS};
use super::update::{ActorCritic, TargetNoise, UpdateConfig};
use crate::nn::{AdamConfig, Real};
use crate::rng::Pcg64;

pub type Td3<T> = ActorCritic<T, SequentialActor<T>, Td3Critic<T>>;
pub type Ddpg<T> = ActorCritic<T, SequentialActor<T>, DdpgCritic<T>>;

/// Network sizes and update hyperparameters of one learner.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LearnerConfig {
    pub actor_hidden: [usize; 2],
    pub critic_hidden: [usize; 2],
    pub update: UpdateConfig,
}

impl LearnerConfig {
    /// TD3 as listing 8.13: gamma 0.99, tau 0.005, policy noise 0.2 clipped at 0.5, delay 2,
    /// Adam 1e-3 for both, 256-256 networks.
    pub fn td3() -> LearnerConfig {
        LearnerConfig {
            actor_hidden: [256, 256],
            critic_hidden: [256, 256],
            update: UpdateConfig {
                gamma: 0.99,
                tau: 0.005,
                policy_delay: 2,
                target_noise: Some(TargetNoise {
                    sigma: 0.2,
                    clip: 0.5,
                }),
                max_action: 1.0,
                actor_optimizer: AdamConfig::new(1e-3),
                critic_optimizer: AdamConfig::new(1e-3),
            },
        }
    }

    /// DDPG as listing 8.5: gamma 0.99, tau 0.001, actor Adam 1e-4, critic Adam 1e-3 with
    /// L2 weight decay 0.001 (PyTorch `Adam(weight_decay=)`), 600-300 networks, batch-norm.
    pub fn ddpg() -> LearnerConfig {
        LearnerConfig {
            actor_hidden: [600, 300],
            critic_hidden: [600, 300],
            update: UpdateConfig {
                gamma: 0.99,
                tau: 0.001,
                policy_delay: 1,
                target_noise: None,
                max_action: 1.0,
                actor_optimizer: AdamConfig::new(1e-4),
                critic_optimizer: AdamConfig::new(1e-3).with_weight_decay(0.001),
            },
        }
    }
}

/// Builds TD3's networks (actor first, then critic) from one generator.
pub fn td3<T: Real>(config: &LearnerConfig, rng: &mut Pcg64) -> Td3<T> {
    let actor = SequentialActor::td3(OBS, ACT, config.actor_hidden, rng);
    let critic = Td3Critic::new(OBS, ACT, config.critic_hidden, rng);
    ActorCritic::new(config.update, actor, critic)
}

/// Builds DDPG's networks. The listing seeds each network with the same seed, so the
/// targets start equal to their networks; here they are copies.
pub fn ddpg<T: Real>(config: &LearnerConfig, rng: &mut Pcg64) -> Ddpg<T> {
    let actor = SequentialActor::ddpg(OBS, ACT, config.actor_hidden, rng);
    let critic = DdpgCritic::new(OBS, ACT, config.critic_hidden, rng);
    ActorCritic::new(config.update, actor, critic)
}
