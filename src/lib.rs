//! walker: DDPG and TD3 on BipedalWalker-v3, reproduced from an MSc study.
//!
//! * [`physics`]: the one safe wrapper over Box2D (`box2d-sys`).
//! * [`rng`]: numpy's SeedSequence/PCG64/Generator, bit for bit.
//! * [`env`](mod@env): Gymnasium's BipedalWalker-v3, normal and hardcore.

#![deny(unsafe_code)]

pub mod agent;
pub mod cli;
pub mod env;
pub mod files;
pub mod learn;
pub mod nn;
pub mod physics;
pub mod policy;
pub mod report;
pub mod rng;
pub mod stats;
