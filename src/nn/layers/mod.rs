//! Layers. Each keeps what its backward pass needs from the forward pass (its output, or
//! BatchNorm's normalised input) and writes gradients by overwriting, never accumulating.

mod activation;
mod batchnorm;
mod linear;

pub use activation::{Activation, Pointwise, Relu, ReluFn, Tanh, TanhFn};
pub use batchnorm::BatchNorm1d;
pub use linear::Linear;

/// PyTorch's `train()` / `eval()`: only BatchNorm behaves differently.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Batch statistics, and the running statistics are updated.
    Train,
    /// Running statistics, nothing updated.
    Eval,
}

#[cfg(test)]
mod tests;
