//! A minibatch of transitions, laid out as the networks read it.

use ndarray::Array2;

use crate::nn::Real;

/// `B` transitions: rows of observations, actions, rewards, next observations and the
/// "stop bootstrapping" flag (1 where the target must not look past the transition).
#[derive(Debug, Clone, PartialEq)]
pub struct Batch<T> {
    pub obs: Array2<T>,
    pub actions: Array2<T>,
    pub rewards: Array2<T>,
    pub next_obs: Array2<T>,
    pub dones: Array2<T>,
}

impl<T: Real> Batch<T> {
    pub fn zeros(batch: usize, obs: usize, act: usize) -> Batch<T> {
        Batch {
            obs: Array2::zeros((batch, obs)),
            actions: Array2::zeros((batch, act)),
            rewards: Array2::zeros((batch, 1)),
            next_obs: Array2::zeros((batch, obs)),
            dones: Array2::zeros((batch, 1)),
        }
    }

    pub fn len(&self) -> usize {
        self.obs.nrows()
    }

    pub fn is_empty(&self) -> bool {
        self.obs.nrows() == 0
    }
}
