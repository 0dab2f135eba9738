//! The learning core: the study's networks and the actor-critic update shared by TD3 and
//! DDPG (DDPG = one critic, no target smoothing, no delay, plus batch-norm networks).

pub mod batch;
pub mod bench;
pub mod networks;
pub mod sac;
pub mod squashed_gaussian;
pub mod study;
pub mod update;

pub use batch::Batch;
pub use networks::{ActorNet, CriticNet, DdpgCritic, Network, SequentialActor, Td3Critic};
pub use update::{ActorCritic, TargetNoise, UpdateConfig, UpdateStats};

#[cfg(test)]
mod tests;
