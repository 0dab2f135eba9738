//! `y = x W^T + b`, with W stored `[out, in]` like PyTorch; optionally `y = max(x W^T + b, 0)`,
//! the ReLU after a Linear fused into the product's epilogue (one pass over y fewer).

use std::ops::Range;

use ndarray::{ArrayView2, ArrayViewMut2, Axis, Zip};

use crate::nn::buffer::RowBuf;
use crate::nn::gemm::{gemm, gemm_bias, gemm_bias_relu, gemm_columns, DOT_MAX_N};
use crate::nn::layers::activation::{grad_of_rows, Pointwise, ReluFn};
use crate::nn::params::{Params, Slot1, Slot2};
use crate::nn::Real;

/// Whether a layer keeps its weight as `W^T` row-major. Layers of at most [`DOT_MAX_N`]
/// outputs or inputs keep `W` row-major: their narrow products are dot products over W's
/// rows, summed in another order than the tiles', and which path a product takes must not
/// change with the storage (the bits of every committed run depend on it).
pub fn weight_stored_transposed(inputs: usize, outputs: usize) -> bool {
    inputs > DOT_MAX_N && outputs > DOT_MAX_N
}

#[derive(Debug, Clone)]
pub struct Linear<T> {
    pub weight: Slot2,
    pub bias: Slot1,
    /// Whether the ReLU after this layer is computed here (see [`Linear::fuse_relu`]).
    relu: bool,
    out: RowBuf<T>,
    /// dL/d(pre-activation) when the ReLU is fused.
    grad_pre: RowBuf<T>,
    grad_in: RowBuf<T>,
}

impl<T: Real> Linear<T> {
    /// Registers `{name}.weight` `[outputs, inputs]` and `{name}.bias` `[outputs]`. A layer
    /// wider than a few units either way stores its weight transposed (`[in, out]`
    /// row-major), so that the forward product reads it without a transpose
    /// (`weight_stored_transposed`); state dicts keep PyTorch's `[out, in]`.
    pub fn new(params: &mut Params<T>, name: &str, inputs: usize, outputs: usize) -> Linear<T> {
        let weight_name = crate::nn::params::qualified(name, "weight");
        let weight = if weight_stored_transposed(inputs, outputs) {
            params.add_matrix_transposed(&weight_name, outputs, inputs)
        } else {
            params.add_matrix(&weight_name, outputs, inputs)
        };
        Linear {
            weight,
            bias: params.add_vector(&crate::nn::params::qualified(name, "bias"), outputs),
            relu: false,
            out: RowBuf::default(),
            grad_pre: RowBuf::default(),
            grad_in: RowBuf::default(),
        }
    }

    /// Computes the ReLU that follows this layer as part of it: the output and the
    /// gradients are those of `Linear` then `Relu`, bit for bit.
    pub fn fuse_relu(&mut self) {
        self.relu = true;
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
        if self.relu {
            gemm_bias_relu(x, w.t(), b, out);
        } else {
            gemm_bias(x, w.t(), b, out);
        }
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
        mut grads: Option<&mut [T]>,
        x: ArrayView2<T>,
        dy: ArrayView2<T>,
        want_dx: bool,
    ) {
        let Linear {
            weight,
            bias,
            relu,
            out,
            grad_pre,
            grad_in,
            ..
        } = self;
        let (rows, cols) = dy.dim();
        // dy in one slice (a RowBuf, as every network passes): the ReLU's backward and the
        // bias gradient in one vectorized pass; otherwise the two passes it replaces.
        if *relu {
            assert_eq!(
                out.view().dim(),
                (rows, cols),
                "Linear: dy is not the output's shape"
            );
        }
        let dy = match (*relu, dy.as_slice()) {
            (true, Some(dy_rows)) if cols > 0 => {
                let mut d = grad_pre.prepare(rows, cols);
                let d = d.as_slice_mut().expect("a RowBuf is one slice");
                let y = out.view();
                let y = y.as_slice().expect("a RowBuf is one slice");
                let db = grads.as_deref_mut().map(|g| bias.slice_mut(g));
                crate::nn::kernel::active().dispatch(ReluBackward {
                    y,
                    dy: dy_rows,
                    d,
                    db,
                });
                grad_pre.view()
            }
            _ => {
                let dy = if *relu {
                    let mut d = grad_pre.prepare(rows, cols);
                    Zip::from(&mut d)
                        .and(&dy)
                        .and(&out.view())
                        .for_each(|d, &g, &y| *d = ReluFn::grad(y, g));
                    grad_pre.view()
                } else {
                    dy.reborrow()
                };
                if let Some(grads) = grads.as_deref_mut() {
                    let mut db = bias.view_mut(grads);
                    db.fill(T::zero());
                    for row in dy.axis_iter(Axis(0)) {
                        Zip::from(&mut db).and(&row).for_each(|d, &g| *d += g);
                    }
                }
                dy
            }
        };
        if let Some(grads) = grads {
            gemm(T::one(), dy.t(), x, T::zero(), weight.view_mut(grads));
        }
        if want_dx {
            let dx = grad_in.prepare(dy.nrows(), weight.cols);
            input_grad(weight, values, dy, T::zero(), dx);
        }
    }

    /// `dx = dy W + beta dx`: the input gradient for the output gradient `dy` (no ReLU of
    /// this layer's applied), written into `dx` instead of the layer's own buffer. With beta 1
    /// it is added to what `dx` holds as each sum is stored, one rounding, the bits of the two
    /// computed apart and added: two heads reading one input write its gradient once.
    pub fn input_grad_into(&self, values: &[T], dy: ArrayView2<T>, beta: T, dx: ArrayViewMut2<T>) {
        assert!(
            !self.relu,
            "Linear::input_grad_into: a fused ReLU's mask is not applied"
        );
        input_grad(&self.weight, values, dy, beta, dx);
    }

    /// The input gradient of some rows of the last forward only, and of the input columns
    /// `columns` only: `dy`'s row `i` is the gradient at row `rows[i]`, and so is the
    /// result's (in [`Linear::grad_input`], `columns.len()` wide). No parameter gradients.
    /// Each value is the sum [`Linear::backward`] gives it on the whole batch and every
    /// column: a row of a product does not depend on the others, and [`gemm_columns`] sums
    /// a column as the whole product does. (A critic's actor step reads the gradient of its
    /// first layer's 4 action inputs of 28.)
    ///
    /// # Panics
    /// When `columns` is not within the layer's inputs.
    pub fn backward_rows(
        &mut self,
        values: &[T],
        rows: &[usize],
        dy: ArrayView2<T>,
        columns: Range<usize>,
    ) {
        let Linear {
            weight,
            relu,
            out,
            grad_pre,
            grad_in,
            ..
        } = self;
        assert!(
            columns.start <= columns.end && columns.end <= weight.cols,
            "Linear: input columns {columns:?} of {}",
            weight.cols
        );
        let batch = out.rows();
        let dy = if *relu {
            let d = grad_pre.prepare_within(dy.nrows(), batch, dy.ncols());
            grad_of_rows::<T, ReluFn>(out.view(), rows, dy, d);
            grad_pre.view()
        } else {
            dy.reborrow()
        };
        let dx = grad_in.prepare_within(dy.nrows(), batch, columns.len());
        gemm_columns(T::one(), dy, weight.view(values), columns, T::zero(), dx);
    }
}

/// `dx = dy W + beta dx`, W read where the layer keeps it.
fn input_grad<T: Real>(
    weight: &Slot2,
    values: &[T],
    dy: ArrayView2<T>,
    beta: T,
    dx: ArrayViewMut2<T>,
) {
    gemm(T::one(), dy, weight.view(values), beta, dx);
}

/// The backward of a fused ReLU, `d = y > 0 ? dy : 0` over rows of `db.len()` (or any)
/// columns, and, when given, the bias gradient `db = sum over rows of d` accumulated row by
/// row from zero (the order of the separate pass it replaces, so the same bits). One pass
/// over the gradient instead of two, compiled for the detected instruction set.
struct ReluBackward<'a, T> {
    y: &'a [T],
    dy: &'a [T],
    d: &'a mut [T],
    db: Option<&'a mut [T]>,
}

impl<T: Real> pulp::WithSimd for ReluBackward<'_, T> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        let ReluBackward { y, dy, d, db } = self;
        match db {
            Some(db) => {
                db.fill(T::zero());
                let cols = db.len();
                for ((d, dy), y) in d
                    .chunks_exact_mut(cols)
                    .zip(dy.chunks_exact(cols))
                    .zip(y.chunks_exact(cols))
                {
                    for (((d, &g), &y), b) in d.iter_mut().zip(dy).zip(y).zip(db.iter_mut()) {
                        *d = ReluFn::grad(y, g);
                        *b += *d;
                    }
                }
            }
            None => {
                for ((d, &g), &y) in d.iter_mut().zip(dy).zip(y) {
                    *d = ReluFn::grad(y, g);
                }
            }
        }
    }
}
