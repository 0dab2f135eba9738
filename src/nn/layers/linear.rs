//! `y = x W^T + b`, with W stored `[out, in]` like PyTorch.

use ndarray::{ArrayView2, Axis, Zip};

use crate::nn::buffer::RowBuf;
use crate::nn::gemm::{gemm, gemm_bias};
use crate::nn::params::{Params, Slot1, Slot2};
use crate::nn::Real;

#[derive(Debug, Clone)]
pub struct Linear<T> {
    pub weight: Slot2,
    pub bias: Slot1,
    out: RowBuf<T>,
    grad_in: RowBuf<T>,
}

impl<T: Real> Linear<T> {
    /// Registers `{name}.weight` `[outputs, inputs]` and `{name}.bias` `[outputs]`.
    pub fn new(params: &mut Params<T>, name: &str, inputs: usize, outputs: usize) -> Linear<T> {
        Linear {
            weight: params.add_matrix(
                &crate::nn::params::qualified(name, "weight"),
                outputs,
                inputs,
            ),
            bias: params.add_vector(&crate::nn::params::qualified(name, "bias"), outputs),
            out: RowBuf::default(),
            grad_in: RowBuf::default(),
        }
    }

    pub fn inputs(&self) -> usize {
        self.weight.cols
    }

    pub fn outputs(&self) -> usize {
        self.weight.rows
    }

    pub fn forward(&mut self, values: &[T], x: ArrayView2<T>) -> ArrayView2<'_, T> {
        assert_eq!(
            x.ncols(),
            self.inputs(),
            "Linear: input has {} columns, expected {}",
            x.ncols(),
            self.inputs()
        );
        let w = self.weight.view(values);
        let b = self.bias.view(values);
        let out = self.out.prepare(x.nrows(), self.outputs());
        gemm_bias(x, w.t(), b, out);
        self.out.view()
    }

    pub fn output(&self) -> ArrayView2<'_, T> {
        self.out.view()
    }

    pub fn grad_input(&self) -> ArrayView2<'_, T> {
        self.grad_in.view()
    }

    /// Given the forward input `x` and `dy`: writes dL/dW and dL/db into `grads` (when given)
    /// and dL/dx into its own buffer (when `want_dx`).
    pub fn backward(
        &mut self,
        values: &[T],
        grads: Option<&mut [T]>,
        x: ArrayView2<T>,
        dy: ArrayView2<T>,
        want_dx: bool,
    ) {
        if let Some(grads) = grads {
            gemm(T::one(), dy.t(), x, T::zero(), self.weight.view_mut(grads));
            let mut db = self.bias.view_mut(grads);
            db.fill(T::zero());
            for row in dy.axis_iter(Axis(0)) {
                Zip::from(&mut db).and(&row).for_each(|d, &g| *d += g);
            }
        }
        if want_dx {
            let w = self.weight.view(values);
            let dx = self.grad_in.prepare(dy.nrows(), self.inputs());
            gemm(T::one(), dy, w, T::zero(), dx);
        }
    }
}
