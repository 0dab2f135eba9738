//! Gymnasium's BipedalWalker-v3, normal and hardcore, on Box2D.
//!
//! What matches Gymnasium exactly on every backend: the course and initial push for a seed
//! (numpy's generator ported bit for bit), the observation, reward and termination rules, and
//! the time limit. Step-by-step trajectories match only on the `gym-exact` backend (Box2D
//! r253); on Debian's Box2D 2.4.1 the joint-limit solver and contact order differ.

mod bipedal;
pub mod constants;
mod heuristic;
pub mod terrain;

pub use bipedal::{BipedalWalker, BodyPose, LidarRay};
pub use heuristic::Heuristic;

use crate::physics::PhysicsError;

/// The 24 numbers the walker sees.
pub type Observation = [f32; constants::OBS_DIM];
/// Four motor commands: hip 0, knee 0, hip 1, knee 1.
pub type Action = [f64; constants::ACT_DIM];

/// What `step` returns (Gymnasium's 5-tuple without the empty info dict).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Step {
    pub obs: Observation,
    pub reward: f64,
    pub terminated: bool,
    pub truncated: bool,
}

impl Step {
    pub fn done(&self) -> bool {
        self.terminated || self.truncated
    }
}

/// What `reset` returns beside the observation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ResetInfo {
    pub seed: Option<u64>,
    pub initial_force: f64,
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum EnvError {
    #[error("action[{index}] = {value} is not a finite number")]
    InvalidAction { index: usize, value: f64 },
    #[error("step() after the episode ended (terminated or truncated): call reset() first")]
    EpisodeOver,
    #[error("step() before reset(): call reset(Some(seed)) first")]
    NotReset,
    #[error("reset(None) on an environment that was never seeded: pass a seed first")]
    NotSeeded,
    #[error("the time limit must be at least one step")]
    InvalidTimeLimit,
    #[error("physics: {0}")]
    Physics(#[from] PhysicsError),
}

#[cfg(test)]
mod tests;
