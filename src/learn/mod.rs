//! The learning core: the study's networks, the algorithms each in a file of its own (TD3's
//! update in `td3.rs`, DDPG as it with TD3's tricks off in `ddpg.rs`, SAC in `sac.rs`; the
//! parts their updates share in `update.rs`, TD3's and DDPG's exploring actor in
//! `noisy_actor.rs`), and the seam they all plug into (`algorithm::Algorithm`).

pub mod algorithm;
pub mod batch;
pub mod bench;
pub mod ddpg;
pub mod explore;
pub mod networks;
pub mod noise;
pub mod noisy_actor;
pub mod sac;
pub mod squashed_gaussian;
pub mod td3;
pub mod update;

pub use algorithm::{Algorithm, DeterministicActor};
pub use batch::Batch;
pub use networks::{ActorNet, CriticNet, DdpgCritic, Network, SequentialActor, TwinCritic};
pub use td3::{ActorCritic, TargetNoise, UpdateConfig};
pub use update::UpdateStats;

#[cfg(test)]
mod tests;
