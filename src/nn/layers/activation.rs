//! Element-wise activations; backward uses the cached output.

use std::marker::PhantomData;

use ndarray::{ArrayView2, ArrayViewMut2, Axis, Zip};

use crate::nn::buffer::RowBuf;
use crate::nn::Real;

/// An element-wise function whose derivative can be written from its output, so backward
/// needs only what forward cached.
pub trait Pointwise: std::fmt::Debug + Clone {
    fn value<T: Real>(x: T) -> T;
    /// dL/dx from the output `y` and dL/dy.
    fn grad<T: Real>(y: T, dy: T) -> T;
}

#[derive(Debug, Clone)]
pub struct ReluFn;

impl Pointwise for ReluFn {
    fn value<T: Real>(x: T) -> T {
        if x > T::zero() {
            x
        } else {
            T::zero()
        }
    }
    fn grad<T: Real>(y: T, dy: T) -> T {
        if y > T::zero() {
            dy
        } else {
            T::zero()
        }
    }
}

/// `dx[i] = F'(out[rows[i]]) dy[i]` row by row: the backward of some rows of a batch
/// (compiled for the detected instruction set: SAC's actor step runs each critic head on the
/// rows whose gradient goes through it, about half the batch each, every update).
///
/// # Panics
/// When `dy`, `dx` and `out`'s rows are not all as wide, or `dy` and `dx` not as tall.
pub fn grad_of_rows<T: Real, F: Pointwise>(
    out: ArrayView2<T>,
    rows: &[usize],
    dy: ArrayView2<T>,
    dx: ArrayViewMut2<T>,
) {
    assert_eq!(rows.len(), dy.nrows(), "one output gradient per row");
    assert_eq!(dx.dim(), dy.dim(), "one input gradient per output gradient");
    assert_eq!(
        out.ncols(),
        dy.ncols(),
        "the outputs are the gradients' width"
    );
    crate::nn::kernel::active().dispatch(GradOfRows::<T, F> {
        out,
        rows,
        dy,
        dx,
        function: PhantomData,
    });
}

struct GradOfRows<'o, 'r, 'g, 'd, T, F> {
    out: ArrayView2<'o, T>,
    rows: &'r [usize],
    dy: ArrayView2<'g, T>,
    dx: ArrayViewMut2<'d, T>,
    function: PhantomData<F>,
}

impl<T: Real, F: Pointwise> pulp::WithSimd for GradOfRows<'_, '_, '_, '_, T, F> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        let GradOfRows {
            out,
            rows,
            dy,
            mut dx,
            ..
        } = self;
        for ((mut d, g), &r) in dx
            .axis_iter_mut(Axis(0))
            .zip(dy.axis_iter(Axis(0)))
            .zip(rows)
        {
            let y = out.row(r);
            match (d.as_slice_mut(), g.as_slice(), y.as_slice()) {
                (Some(d), Some(g), Some(y)) => {
                    for ((d, &g), &y) in d.iter_mut().zip(g).zip(y) {
                        *d = F::grad(y, g);
                    }
                }
                _ => Zip::from(&mut d)
                    .and(&g)
                    .and(&y)
                    .for_each(|d, &g, &y| *d = F::grad(y, g)),
            }
        }
    }
}

#[derive(Debug, Clone)]
pub struct TanhFn;

impl Pointwise for TanhFn {
    fn value<T: Real>(x: T) -> T {
        x.tanh()
    }
    fn grad<T: Real>(y: T, dy: T) -> T {
        dy * (T::one() - y * y)
    }
}

pub type Relu<T> = Activation<T, ReluFn>;
pub type Tanh<T> = Activation<T, TanhFn>;

#[derive(Debug, Clone)]
pub struct Activation<T, F> {
    out: RowBuf<T>,
    grad_in: RowBuf<T>,
    function: PhantomData<F>,
}

impl<T: Real, F: Pointwise> Default for Activation<T, F> {
    fn default() -> Self {
        Activation {
            out: RowBuf::default(),
            grad_in: RowBuf::default(),
            function: PhantomData,
        }
    }
}

impl<T: Real, F: Pointwise> Activation<T, F> {
    pub fn forward(&mut self, x: ArrayView2<T>) -> ArrayView2<'_, T> {
        let out = self.out.prepare(x.nrows(), x.ncols());
        Zip::from(out).and(&x).for_each(|o, &v| *o = F::value(v));
        self.out.view()
    }

    pub fn output(&self) -> ArrayView2<'_, T> {
        self.out.view()
    }

    pub fn grad_input(&self) -> ArrayView2<'_, T> {
        self.grad_in.view()
    }

    pub fn backward(&mut self, dy: ArrayView2<T>) {
        let dx = self.grad_in.prepare(dy.nrows(), dy.ncols());
        Zip::from(dx)
            .and(&dy)
            .and(&self.out.view())
            .for_each(|d, &g, &y| *d = F::grad(y, g));
    }

    /// [`Activation::backward`] of some rows of the last forward: `dy`'s row `i` (and the
    /// result's) is row `rows[i]`'s.
    pub fn backward_rows(&mut self, rows: &[usize], dy: ArrayView2<T>) {
        let out = self.out.view();
        let dx = self
            .grad_in
            .prepare_within(dy.nrows(), out.nrows(), dy.ncols());
        grad_of_rows::<T, F>(out, rows, dy, dx);
    }
}
