//! The study's two learners (listings 8.5 and 8.13), and SAC beside them, built from a
//! configuration. Their
//! hyperparameters have one source: the presets (`src/agent/presets/*.toml`, read by
//! `AgentConfig::preset(..).learner()`).

use serde::{Deserialize, Serialize};

use super::networks::{DdpgCritic, SequentialActor, Td3Critic, ACT, OBS};
use super::sac::{Sac, SacConfig};
use super::squashed_gaussian::SquashedGaussianActor;
use super::update::{ActorCritic, UpdateConfig};
use crate::nn::Real;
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

/// Network sizes and update hyperparameters of a SAC learner.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SacLearnerConfig {
    pub actor_hidden: [usize; 2],
    pub critic_hidden: [usize; 2],
    pub update: SacConfig,
}

/// Builds SAC's networks as CleanRL does: the actor, then `qf1` and `qf2` (PyTorch's default
/// initialisation), the critics' target a copy.
pub fn sac<T: Real>(config: &SacLearnerConfig, rng: &mut Pcg64) -> Sac<T> {
    let actor = SquashedGaussianActor::new(OBS, ACT, config.actor_hidden, rng);
    let critic = Td3Critic::soft_q(OBS, ACT, config.critic_hidden, rng);
    Sac::new(config.update, actor, critic)
}
