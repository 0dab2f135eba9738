//! The learning core: the study's networks, the actor-critic update shared by TD3 and
//! DDPG (DDPG = one critic, no target smoothing, no delay, plus batch-norm networks), SAC,
//! and the seam they all plug into (`algorithm::Algorithm`).

pub mod algorithm;
pub mod batch;
pub mod bench;
pub mod networks;
pub mod noise;
pub mod noisy_actor;
pub mod sac;
pub mod squashed_gaussian;
pub mod study;
pub mod update;

pub use algorithm::{Algorithm, DeterministicActor};
pub use batch::Batch;
pub use networks::{ActorNet, CriticNet, DdpgCritic, Network, SequentialActor, Td3Critic};
pub use update::{ActorCritic, TargetNoise, UpdateConfig, UpdateStats};

#[cfg(test)]
mod tests;
