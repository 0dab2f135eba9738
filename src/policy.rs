//! Anything that maps observations to actions: the heuristic, baselines, trained actors.

use rand::Rng;

use crate::env::{Action, Heuristic, Observation};
use crate::rng::Pcg64;

pub trait Policy {
    /// Called at the start of every episode.
    fn reset(&mut self) {}
    fn act(&mut self, obs: &Observation) -> Action;
}

/// Always the zero action: the walker stands (or slumps) where it is.
#[derive(Debug, Clone, Copy, Default)]
pub struct ZeroPolicy;

impl Policy for ZeroPolicy {
    fn act(&mut self, _obs: &Observation) -> Action {
        [0.0; 4]
    }
}

/// Independent uniform actions in [-1, 1] from a seeded generator.
#[derive(Debug, Clone)]
pub struct RandomPolicy {
    rng: Pcg64,
}

impl RandomPolicy {
    pub fn new(rng: Pcg64) -> RandomPolicy {
        RandomPolicy { rng }
    }
}

impl Policy for RandomPolicy {
    fn act(&mut self, _obs: &Observation) -> Action {
        std::array::from_fn(|_| self.rng.random_range(-1.0..=1.0))
    }
}

impl Policy for Heuristic {
    fn reset(&mut self) {
        Heuristic::reset(self);
    }

    fn act(&mut self, obs: &Observation) -> Action {
        Heuristic::act(self, obs)
    }
}
