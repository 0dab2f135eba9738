//! A small neural-network library on ndarray: layers whose backward passes are written by
//! hand beside their forward passes, checked against finite differences and PyTorch.
//!
//! Parameters of a network live in one flat [`Params`] buffer (values and gradients), so an
//! Adam step, a soft update or a copy is one fused pass over contiguous memory. Layers keep
//! offsets into it and own their activation buffers, which keep their allocation across
//! batch sizes: after warm-up nothing allocates.

pub mod buffer;
pub mod gemm;
pub mod init;
pub mod kernel;
pub mod layers;
pub mod loss;
pub mod optim;
pub mod params;
pub mod sequential;
pub mod serialize;
pub mod state_dict;
pub mod threads;

#[cfg(test)]
pub(crate) mod gradcheck;

pub use buffer::RowBuf;
pub use layers::{BatchNorm1d, Linear, Mode};
pub use optim::{Adam, AdamConfig, AdamState};
pub use params::{Params, TensorSpec};
pub use sequential::{Layer, Sequential};

use gemm::GemmScalar;
use ndarray::NdFloat;
use num_traits::FromPrimitive;

/// The element types networks are built from: f32 for learning, f64 for gradient checks.
pub trait Real: GemmScalar + NdFloat + FromPrimitive + serialize::Dtype {
    fn of(v: f64) -> Self;
    fn as_f64(self) -> f64;
}

impl Real for f32 {
    fn of(v: f64) -> f32 {
        v as f32
    }
    fn as_f64(self) -> f64 {
        self as f64
    }
}

impl Real for f64 {
    fn of(v: f64) -> f64 {
        v
    }
    fn as_f64(self) -> f64 {
        self
    }
}
