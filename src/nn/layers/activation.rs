//! Element-wise activations; backward uses the cached output.

use ndarray::{ArrayView2, Zip};

use crate::nn::buffer::RowBuf;
use crate::nn::Real;

#[derive(Debug, Clone)]
pub struct Relu<T> {
    out: RowBuf<T>,
    grad_in: RowBuf<T>,
}

impl<T: Real> Default for Relu<T> {
    fn default() -> Self {
        Relu {
            out: RowBuf::default(),
            grad_in: RowBuf::default(),
        }
    }
}

impl<T: Real> Relu<T> {
    pub fn forward(&mut self, x: ArrayView2<T>) -> ArrayView2<'_, T> {
        let out = self.out.prepare(x.nrows(), x.ncols());
        Zip::from(out)
            .and(&x)
            .for_each(|o, &v| *o = if v > T::zero() { v } else { T::zero() });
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
            .for_each(|d, &g, &y| *d = if y > T::zero() { g } else { T::zero() });
    }
}

#[derive(Debug, Clone)]
pub struct Tanh<T> {
    out: RowBuf<T>,
    grad_in: RowBuf<T>,
}

impl<T: Real> Default for Tanh<T> {
    fn default() -> Self {
        Tanh {
            out: RowBuf::default(),
            grad_in: RowBuf::default(),
        }
    }
}

impl<T: Real> Tanh<T> {
    pub fn forward(&mut self, x: ArrayView2<T>) -> ArrayView2<'_, T> {
        let out = self.out.prepare(x.nrows(), x.ncols());
        Zip::from(out).and(&x).for_each(|o, &v| *o = v.tanh());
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
            .for_each(|d, &g, &y| *d = g * (T::one() - y * y));
    }
}
