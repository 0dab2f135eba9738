//! A chain of layers; the shape of every network in the study except the DDPG critic.

use std::ops::Range;

use ndarray::ArrayView2;

use super::layers::{BatchNorm1d, Linear, Mode, Relu, Tanh};
use super::params::Params;
use super::Real;

#[derive(Debug, Clone)]
pub enum Layer<T> {
    Linear(Linear<T>),
    BatchNorm(Box<BatchNorm1d<T>>),
    Relu(Relu<T>),
    Tanh(Tanh<T>),
}

impl<T: Real> Layer<T> {
    pub fn linear(params: &mut Params<T>, name: &str, inputs: usize, outputs: usize) -> Layer<T> {
        Layer::Linear(Linear::new(params, name, inputs, outputs))
    }

    pub fn relu() -> Layer<T> {
        Layer::Relu(Relu::default())
    }

    pub fn tanh() -> Layer<T> {
        Layer::Tanh(Tanh::default())
    }

    fn forward(&mut self, values: &[T], x: ArrayView2<T>, mode: Mode) -> ArrayView2<'_, T> {
        match self {
            Layer::Linear(l) => l.forward(values, x),
            Layer::BatchNorm(l) => l.forward(values, x, mode),
            Layer::Relu(l) => l.forward(x),
            Layer::Tanh(l) => l.forward(x),
        }
    }

    fn output(&self) -> ArrayView2<'_, T> {
        match self {
            Layer::Linear(l) => l.output(),
            Layer::BatchNorm(l) => l.output(),
            Layer::Relu(l) => l.output(),
            Layer::Tanh(l) => l.output(),
        }
    }

    fn grad_input(&self) -> ArrayView2<'_, T> {
        match self {
            Layer::Linear(l) => l.grad_input(),
            Layer::BatchNorm(l) => l.grad_input(),
            Layer::Relu(l) => l.grad_input(),
            Layer::Tanh(l) => l.grad_input(),
        }
    }

    fn backward(
        &mut self,
        values: &[T],
        grads: Option<&mut [T]>,
        x: ArrayView2<T>,
        dy: ArrayView2<T>,
        want_dx: bool,
    ) {
        match self {
            Layer::Linear(l) => l.backward(values, grads, x, dy, want_dx),
            Layer::BatchNorm(l) => l.backward(values, grads, dy, want_dx),
            Layer::Relu(l) => l.backward(dy),
            Layer::Tanh(l) => l.backward(dy),
        }
    }
}

#[derive(Debug, Clone)]
pub struct Sequential<T> {
    pub layers: Vec<Layer<T>>,
}

impl<T: Real> Sequential<T> {
    /// A ReLU straight after a Linear is folded into it ([`Linear::fuse_relu`]).
    pub fn new(layers: Vec<Layer<T>>) -> Sequential<T> {
        assert!(!layers.is_empty(), "a Sequential needs at least one layer");
        let mut folded: Vec<Layer<T>> = Vec::with_capacity(layers.len());
        for layer in layers {
            match (folded.last_mut(), layer) {
                (Some(Layer::Linear(linear)), Layer::Relu(_)) => linear.fuse_relu(),
                (_, layer) => folded.push(layer),
            }
        }
        Sequential { layers: folded }
    }

    pub fn forward(&mut self, values: &[T], x: ArrayView2<T>, mode: Mode) -> ArrayView2<'_, T> {
        for i in 0..self.layers.len() {
            let (done, rest) = self.layers.split_at_mut(i);
            let input = match done.last() {
                Some(prev) => prev.output(),
                None => x.view(),
            };
            rest[0].forward(values, input, mode);
        }
        self.output()
    }

    pub fn output(&self) -> ArrayView2<'_, T> {
        self.layers.last().expect("never empty").output()
    }

    /// Backward through the last forward from `x`. Parameter gradients are written into
    /// `grads` when given (None: only input gradients, as when the actor learns through a
    /// critic whose own gradients are not wanted). Returns dL/dx when `want_dx`.
    pub fn backward(
        &mut self,
        values: &[T],
        mut grads: Option<&mut [T]>,
        x: ArrayView2<T>,
        dy: ArrayView2<T>,
        want_dx: bool,
    ) -> Option<ArrayView2<'_, T>> {
        let last = self.layers.len() - 1;
        for i in (0..=last).rev() {
            let (done, rest) = self.layers.split_at_mut(i);
            let (current, after) = rest.split_at_mut(1);
            let input = match done.last() {
                Some(prev) => prev.output(),
                None => x.view(),
            };
            let grad_out = match after.first() {
                Some(next) => next.grad_input(),
                None => dy.view(),
            };
            current[0].backward(
                values,
                grads.as_deref_mut(),
                input,
                grad_out,
                i > 0 || want_dx,
            );
        }
        want_dx.then(|| self.layers[0].grad_input())
    }

    /// dL/dx of some rows of the last forward and some input columns, no parameter
    /// gradients: `dy`'s row `i` is the output gradient at row `rows[i]`, and so is the
    /// result's; its columns are the inputs `columns`. Each value is the sum
    /// [`Sequential::backward`] gives it on the whole batch (rows do not mix, nor do
    /// columns), for a fraction of the work when most rows' gradients are zero or few inputs
    /// are wanted.
    ///
    /// # Panics
    /// On a network with a batch norm, whose gradient mixes the rows of a batch; on columns
    /// other than all the inputs when the first layer is not a linear one.
    pub fn input_grad_of_rows(
        &mut self,
        values: &[T],
        rows: &[usize],
        dy: ArrayView2<T>,
        columns: Range<usize>,
    ) -> ArrayView2<'_, T> {
        assert_eq!(rows.len(), dy.nrows(), "one output gradient per row");
        let last = self.layers.len() - 1;
        for i in (0..=last).rev() {
            let (current, after) = self.layers.split_at_mut(i + 1);
            let grad_out = match after.first() {
                Some(next) => next.grad_input(),
                None => dy.view(),
            };
            match &mut current[i] {
                Layer::Linear(l) => {
                    let wanted = if i == 0 {
                        columns.clone()
                    } else {
                        0..l.inputs()
                    };
                    l.backward_rows(values, rows, grad_out, wanted)
                }
                Layer::Relu(l) => l.backward_rows(rows, grad_out),
                Layer::Tanh(l) => l.backward_rows(rows, grad_out),
                Layer::BatchNorm(_) => {
                    panic!("a batch norm's gradient mixes the rows of its batch")
                }
            }
        }
        let dx = self.layers[0].grad_input();
        assert!(
            matches!(self.layers[0], Layer::Linear(_)) || columns == (0..dx.ncols()),
            "some input columns' gradient needs a linear first layer"
        );
        dx
    }

    pub fn batch_norms(&self) -> impl Iterator<Item = &BatchNorm1d<T>> {
        self.layers.iter().filter_map(|l| match l {
            Layer::BatchNorm(bn) => Some(bn.as_ref()),
            _ => None,
        })
    }

    pub fn batch_norms_mut(&mut self) -> impl Iterator<Item = &mut BatchNorm1d<T>> {
        self.layers.iter_mut().filter_map(|l| match l {
            Layer::BatchNorm(bn) => Some(bn.as_mut()),
            _ => None,
        })
    }
}
