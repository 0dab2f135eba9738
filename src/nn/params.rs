//! All parameters of one network in one flat buffer, with their gradients beside them.

use ndarray::{ArrayView1, ArrayView2, ArrayViewMut1, ArrayViewMut2, ShapeBuilder};

use super::buffer::{line_elements, LineVec};
use super::Real;

/// `module.leaf` as PyTorch names state_dict entries; a top-level module (empty name) gives
/// just `leaf`.
pub fn qualified(module: &str, leaf: &str) -> String {
    if module.is_empty() {
        leaf.to_string()
    } else {
        format!("{module}.{leaf}")
    }
}

/// Where a named tensor lives in a [`Params`] buffer.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TensorSpec {
    pub name: String,
    /// The tensor's shape as PyTorch has it (a Linear weight `[out, in]`).
    pub shape: Vec<usize>,
    pub offset: usize,
    /// Stored as the transpose of `shape` (a matrix only): the layout the products want.
    pub transposed: bool,
}

impl TensorSpec {
    /// The tensor's elements in row-major order of `shape` (PyTorch's), from its buffer.
    pub fn logical<T: Copy>(&self, buffer: &[T]) -> Vec<T> {
        let stored = &buffer[self.range()];
        match (self.transposed, self.shape.as_slice()) {
            (true, &[rows, cols]) => (0..rows * cols)
                .map(|q| stored[(q % cols) * rows + q / cols])
                .collect(),
            _ => stored.to_vec(),
        }
    }

    /// Writes `logical` (row-major order of `shape`) into the tensor's place in `buffer`.
    ///
    /// # Panics
    /// When `logical` is not the tensor's length.
    pub fn store<T: Copy>(&self, buffer: &mut [T], logical: &[T]) {
        assert_eq!(logical.len(), self.len(), "{}: wrong length", self.name);
        let range = self.range();
        let stored = &mut buffer[range];
        match (self.transposed, self.shape.as_slice()) {
            (true, &[rows, cols]) => {
                for (q, &v) in logical.iter().enumerate() {
                    stored[(q % cols) * rows + q / cols] = v;
                }
            }
            _ => stored.copy_from_slice(logical),
        }
    }

    pub fn len(&self) -> usize {
        self.shape.iter().product()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    pub fn range(&self) -> std::ops::Range<usize> {
        self.offset..self.offset + self.len()
    }
}

/// A matrix parameter: `rows x cols` at `offset` (a Linear weight is `[out, in]`, as PyTorch),
/// stored row-major, or column-major when `transposed` (its views are `rows x cols` either way).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Slot2 {
    pub offset: usize,
    pub rows: usize,
    pub cols: usize,
    pub transposed: bool,
}

/// A vector parameter of `len` at `offset`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Slot1 {
    pub offset: usize,
    pub len: usize,
}

impl Slot2 {
    fn shape(&self) -> ndarray::StrideShape<ndarray::Ix2> {
        let (rows, cols) = (self.rows, self.cols);
        if self.transposed {
            (rows, cols).strides((1, rows))
        } else {
            (rows, cols).into()
        }
    }

    pub fn view<'a, T>(&self, data: &'a [T]) -> ArrayView2<'a, T> {
        ArrayView2::from_shape(
            self.shape(),
            &data[self.offset..self.offset + self.rows * self.cols],
        )
        .expect("slot lies inside its buffer")
    }

    pub fn view_mut<'a, T>(&self, data: &'a mut [T]) -> ArrayViewMut2<'a, T> {
        ArrayViewMut2::from_shape(
            self.shape(),
            &mut data[self.offset..self.offset + self.rows * self.cols],
        )
        .expect("slot lies inside its buffer")
    }
}

impl Slot1 {
    pub fn view<'a, T>(&self, data: &'a [T]) -> ArrayView1<'a, T> {
        ArrayView1::from(&data[self.offset..self.offset + self.len])
    }

    pub fn view_mut<'a, T>(&self, data: &'a mut [T]) -> ArrayViewMut1<'a, T> {
        ArrayViewMut1::from(self.slice_mut(data))
    }

    pub fn slice_mut<'a, T>(&self, data: &'a mut [T]) -> &'a mut [T] {
        &mut data[self.offset..self.offset + self.len]
    }
}

/// Parameter values and gradients of one network, each tensor named as PyTorch's
/// `state_dict` would name it.
#[derive(Debug, Clone, PartialEq)]
pub struct Params<T> {
    /// On a cache line, each tensor a whole number of lines in (`push`), so that every
    /// matrix starts on one.
    values: LineVec<T>,
    grads: LineVec<T>,
    specs: Vec<TensorSpec>,
}

impl<T: Real> Default for Params<T> {
    fn default() -> Self {
        Params {
            values: LineVec::default(),
            grads: LineVec::default(),
            specs: Vec::new(),
        }
    }
}

impl<T: Real> Params<T> {
    pub fn new() -> Params<T> {
        Params::default()
    }

    fn push(&mut self, name: &str, shape: Vec<usize>, transposed: bool) -> usize {
        assert!(
            self.specs.iter().all(|s| s.name != name),
            "parameter '{name}' registered twice"
        );
        // Each tensor starts a cache line: the products read a weight's rows 16 floats at a
        // time, and a row that spans two lines is read twice. The gap between tensors stays
        // 0 (no gradient reaches it, so every optimizer and soft update leaves it so), and
        // nothing outside this buffer sees it: files and views go by each tensor's place.
        let offset = self.values.len().next_multiple_of(line_elements::<T>());
        let len: usize = shape.iter().product();
        self.values.grow(offset + len, T::zero());
        self.grads.grow(offset + len, T::zero());
        self.specs.push(TensorSpec {
            name: name.to_string(),
            shape,
            offset,
            transposed,
        });
        offset
    }

    pub fn add_matrix(&mut self, name: &str, rows: usize, cols: usize) -> Slot2 {
        Slot2 {
            offset: self.push(name, vec![rows, cols], false),
            rows,
            cols,
            transposed: false,
        }
    }

    /// A `rows x cols` matrix stored column-major (its transpose row-major); state dicts
    /// and [`Params::tensor`] still give it `rows x cols`, row-major.
    pub fn add_matrix_transposed(&mut self, name: &str, rows: usize, cols: usize) -> Slot2 {
        Slot2 {
            offset: self.push(name, vec![rows, cols], true),
            rows,
            cols,
            transposed: true,
        }
    }

    pub fn add_vector(&mut self, name: &str, len: usize) -> Slot1 {
        Slot1 {
            offset: self.push(name, vec![len], false),
            len,
        }
    }

    pub fn values(&self) -> &[T] {
        &self.values
    }

    pub fn values_mut(&mut self) -> &mut [T] {
        &mut self.values
    }

    pub fn grads(&self) -> &[T] {
        &self.grads
    }

    pub fn grads_mut(&mut self) -> &mut [T] {
        &mut self.grads
    }

    /// Values for reading and gradients for writing at once (the shape of a backward pass).
    pub fn split(&mut self) -> (&[T], &mut [T]) {
        (&self.values, &mut self.grads)
    }

    /// Values and gradients both writable (the shape of an optimizer step).
    pub fn split_mut(&mut self) -> (&mut [T], &mut [T]) {
        (&mut self.values, &mut self.grads)
    }

    pub fn specs(&self) -> &[TensorSpec] {
        &self.specs
    }

    /// The buffer's length: every tensor's elements and the gaps that start each tensor on
    /// a cache line (what an optimizer's moments must match).
    pub fn len(&self) -> usize {
        self.values.len()
    }

    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }

    pub fn spec(&self, name: &str) -> Option<&TensorSpec> {
        self.specs.iter().find(|s| s.name == name)
    }

    /// A tensor's values, row-major in its (PyTorch) shape.
    pub fn tensor(&self, name: &str) -> Option<Vec<T>> {
        self.spec(name).map(|s| s.logical(&self.values))
    }

    /// A tensor's gradient, row-major in its (PyTorch) shape.
    pub fn grad(&self, name: &str) -> Option<Vec<T>> {
        self.spec(name).map(|s| s.logical(&self.grads))
    }

    /// True when both hold the same tensors (names and shapes) in the same layout.
    pub fn same_layout(&self, other: &Params<T>) -> bool {
        self.specs == other.specs
    }

    /// Polyak averaging, as the study writes it: `target = tau * source + (1 - tau) * target`
    /// for every parameter (not for BatchNorm running statistics, which are buffers).
    /// With `flush`, subnormal results are set to 0 ([`flush_subnormal`]).
    ///
    /// # Panics
    /// When the two do not have the same layout.
    pub fn soft_update_from(&mut self, source: &Params<T>, tau: f64, flush: bool) {
        assert!(
            self.same_layout(source),
            "soft update between networks of different shapes"
        );
        let tau_t = T::of(tau);
        let keep = T::of(1.0 - tau);
        let kernel = crate::nn::kernel::active();
        crate::nn::threads::elementwise(
            [&mut self.values[..]],
            &source.values,
            &|[target], source| {
                kernel.dispatch(Polyak {
                    target,
                    source,
                    tau: tau_t,
                    keep,
                    flush,
                })
            },
        );
    }

    /// Hard copy of every parameter value.
    ///
    /// # Panics
    /// When the two do not have the same layout.
    pub fn copy_from(&mut self, source: &Params<T>) {
        assert!(
            self.same_layout(source),
            "copy between networks of different shapes"
        );
        self.values.copy_from_slice(&source.values);
    }
}

/// `target = tau * source + keep * target`, compiled for the detected instruction set.
struct Polyak<'a, T> {
    target: &'a mut [T],
    source: &'a [T],
    tau: T,
    keep: T,
    flush: bool,
}

impl<T: Real> pulp::WithSimd for Polyak<'_, T> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        if self.flush {
            // A target weight whose network's weight is 0 decays by `keep` every update.
            for (t, &s) in self.target.iter_mut().zip(self.source) {
                *t = flush_subnormal(self.tau * s + self.keep * *t);
            }
        } else {
            for (t, &s) in self.target.iter_mut().zip(self.source) {
                *t = self.tau * s + self.keep * *t;
            }
        }
    }
}

/// `x`, or 0 when `x` is subnormal (below the smallest normal float in magnitude).
///
/// The moments of a unit whose gradient is exactly 0 (a ReLU that never fires) decay by
/// beta1 and beta2 every step, and a weight under L2 decay (the study's DDPG critic) decays
/// towards 0: left alone they sink into subnormal floats, on which Intel CPUs take a
/// microcode assist for every vector instruction that touches one. Measured on DDPG's
/// thesis preset: from 5 ms an update to 40 ms within three episodes. A subnormal moment or
/// weight is below 1.2e-38, but zero is not the same bits: a run with the flush follows
/// another trajectory than PyTorch's arithmetic (kept by default). Every kernel flushes
/// alike, so a run with it is as reproducible as one without.
#[inline(always)]
pub fn flush_subnormal<T: Real>(x: T) -> T {
    if x.abs() < T::min_positive_value() {
        T::zero()
    } else {
        x
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A matrix stored transposed is viewed, listed and written as `rows x cols` row-major
    /// (PyTorch's order), while its buffer holds the transpose.
    #[test]
    fn a_transposed_matrix_keeps_its_logical_shape() {
        let mut p = Params::<f64>::new();
        let w = p.add_matrix_transposed("fc.weight", 2, 3);
        let spec = p.spec("fc.weight").unwrap().clone();
        spec.store(p.values_mut(), &[0.0, 1.0, 2.0, 10.0, 11.0, 12.0]);
        assert_eq!(p.values(), &[0.0, 10.0, 1.0, 11.0, 2.0, 12.0]);
        assert_eq!(w.view(p.values())[(1, 2)], 12.0);
        assert_eq!(w.view(p.values()).row(1).to_vec(), vec![10.0, 11.0, 12.0]);
        assert_eq!(
            p.tensor("fc.weight").unwrap(),
            vec![0.0, 1.0, 2.0, 10.0, 11.0, 12.0]
        );
        let state = crate::nn::state_dict::state_dict(&p, &[]);
        assert_eq!(state[0].shape, vec![2, 3]);
        assert_eq!(
            state[0].bytes,
            [0.0f64, 1.0, 2.0, 10.0, 11.0, 12.0]
                .iter()
                .flat_map(|v| v.to_le_bytes())
                .collect::<Vec<u8>>()
        );
    }

    #[test]
    fn slots_view_their_part_of_the_buffer() {
        let mut p = Params::<f64>::new();
        let w = p.add_matrix("fc.weight", 2, 3);
        let b = p.add_vector("fc.bias", 2);
        // Each tensor starts a cache line: 8 f64 a line, so the bias 8 in.
        assert_eq!((w.offset, b.offset, p.len()), (0, 8, 10));
        assert_eq!(p.values().as_ptr() as usize % 64, 0);
        p.values_mut()
            .iter_mut()
            .enumerate()
            .for_each(|(i, v)| *v = i as f64);
        assert_eq!(w.view(p.values())[(1, 2)], 5.0);
        assert_eq!(b.view(p.values())[1], 9.0);
        assert_eq!(p.tensor("fc.bias").unwrap(), vec![8.0, 9.0]);
        assert!(p.tensor("nope").is_none());
    }

    #[test]
    fn soft_update_moves_by_tau_and_copy_equalises() {
        let mut a = Params::<f64>::new();
        a.add_vector("x", 3);
        let mut b = a.clone();
        a.values_mut().copy_from_slice(&[1.0, 2.0, 3.0]);
        b.soft_update_from(&a, 0.25, false);
        assert_eq!(b.values(), &[0.25, 0.5, 0.75]);
        b.copy_from(&a);
        assert_eq!(b.values(), a.values());
    }

    #[test]
    #[should_panic(expected = "different shapes")]
    fn soft_update_refuses_other_shapes() {
        let mut a = Params::<f64>::new();
        a.add_vector("x", 3);
        let mut b = Params::<f64>::new();
        b.add_vector("x", 4);
        b.soft_update_from(&a, 0.5, false);
    }
}
