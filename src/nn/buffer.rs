//! Activation buffers that keep their allocation across batch sizes, and the vector every
//! matrix of a network lives in, its first element on a cache line.

use ndarray::{ArrayView2, ArrayViewMut2};

use super::Real;

/// Bytes of a cache line: each matrix starts on one, so that a tile's row of 16 floats is
/// one line, not parts of two.
const LINE: usize = 64;

/// A vector of fixed length whose first element starts a cache line. A `Vec`'s own memory
/// may start anywhere in one (glibc's large blocks start 16 bytes in), and then every
/// 16-float row of a 256-wide matrix in it spans two lines: its loads are split in two and
/// a product's packing of it reads twice the lines.
pub struct LineVec<T> {
    /// The elements from `start`, up to a line's worth of spare ones before them.
    data: Vec<T>,
    start: usize,
    len: usize,
}

/// Elements of a `T` in a cache line: a tensor that starts a multiple of this many elements
/// into a [`LineVec`] starts a line.
pub const fn line_elements<T>() -> usize {
    let size = std::mem::size_of::<T>();
    if size == 0 || size > LINE {
        1
    } else {
        LINE / size
    }
}

impl<T> LineVec<T> {
    /// Empty.
    pub const fn new() -> LineVec<T> {
        LineVec {
            data: Vec::new(),
            start: 0,
            len: 0,
        }
    }
}

impl<T> Default for LineVec<T> {
    fn default() -> Self {
        LineVec::new()
    }
}

impl<T: Clone> LineVec<T> {
    /// `len` copies of `value`.
    pub fn filled(len: usize, value: T) -> LineVec<T> {
        let slack = line_elements::<T>();
        let data = vec![value; len + slack];
        let start = data.as_ptr().align_offset(LINE).min(slack);
        LineVec { data, start, len }
    }

    /// Lengthened to `len` with copies of `value` (a new allocation, on a line again).
    pub fn grow(&mut self, len: usize, value: T) {
        if len > self.len {
            let mut longer = LineVec::filled(len, value);
            longer[..self.len].clone_from_slice(self);
            *self = longer;
        }
    }
}

impl<T> std::ops::Deref for LineVec<T> {
    type Target = [T];

    fn deref(&self) -> &[T] {
        &self.data[self.start..self.start + self.len]
    }
}

impl<T> std::ops::DerefMut for LineVec<T> {
    fn deref_mut(&mut self) -> &mut [T] {
        &mut self.data[self.start..self.start + self.len]
    }
}

impl<'a, T> IntoIterator for &'a LineVec<T> {
    type Item = &'a T;
    type IntoIter = std::slice::Iter<'a, T>;

    fn into_iter(self) -> Self::IntoIter {
        self.iter()
    }
}

/// A copy starts on a cache line too (a clone of the vector would start anywhere).
impl<T: Clone> Clone for LineVec<T> {
    fn clone(&self) -> Self {
        match self.first() {
            None => LineVec::new(),
            Some(first) => {
                let mut copy = LineVec::filled(self.len, first.clone());
                copy.clone_from_slice(self);
                copy
            }
        }
    }
}

impl<T: PartialEq> PartialEq for LineVec<T> {
    fn eq(&self, other: &Self) -> bool {
        **self == **other
    }
}

impl<T: std::fmt::Debug> std::fmt::Debug for LineVec<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        (**self).fmt(f)
    }
}

/// A rows x cols matrix whose allocation only grows: asking for fewer rows (acting on one
/// observation after learning on a batch of 100) reuses the memory.
#[derive(Debug, Clone)]
pub struct RowBuf<T> {
    /// The storage: the matrix's room (`room` rows of `cols`).
    data: LineVec<T>,
    room: usize,
    cols: usize,
    rows: usize,
}

impl<T: Real> Default for RowBuf<T> {
    fn default() -> Self {
        RowBuf {
            data: LineVec::default(),
            room: 0,
            cols: 0,
            rows: 0,
        }
    }
}

impl<T: Real> RowBuf<T> {
    fn allocate(&mut self, room: usize, cols: usize) {
        self.data = LineVec::filled(room * cols, T::zero());
        self.room = room;
        self.cols = cols;
    }

    /// The first `rows` rows, `cols` wide, for writing; contents are unspecified.
    pub fn prepare(&mut self, rows: usize, cols: usize) -> ArrayViewMut2<'_, T> {
        if self.cols != cols || self.room < rows {
            let room = rows.max(if self.cols == cols { self.room } else { 0 });
            self.allocate(room, cols);
        }
        self.rows = rows;
        self.view_mut()
    }

    /// [`RowBuf::prepare`] keeping room for `room` rows: a part of a batch (whose size
    /// varies from call to call) then never allocates once the batch has been seen.
    pub fn prepare_within(
        &mut self,
        rows: usize,
        room: usize,
        cols: usize,
    ) -> ArrayViewMut2<'_, T> {
        self.prepare(room.max(rows), cols);
        self.prepare(rows, cols)
    }

    /// The rows last prepared.
    pub fn view(&self) -> ArrayView2<'_, T> {
        let len = self.rows * self.cols;
        ArrayView2::from_shape((self.rows, self.cols), &self.data[..len])
            .expect("rows x cols elements")
    }

    pub fn view_mut(&mut self) -> ArrayViewMut2<'_, T> {
        let len = self.rows * self.cols;
        ArrayViewMut2::from_shape((self.rows, self.cols), &mut self.data[..len])
            .expect("rows x cols elements")
    }

    pub fn rows(&self) -> usize {
        self.rows
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_buffer_and_its_copy_start_on_a_cache_line_and_keep_their_rows() {
        let mut buf = RowBuf::<f32>::default();
        buf.prepare(3, 5).fill(2.0);
        buf.prepare(2, 5);
        let copy = buf.clone();
        for b in [&buf, &copy] {
            assert_eq!(b.view().dim(), (2, 5));
            assert!(b.view().iter().all(|&v| v == 2.0));
            assert_eq!(b.view().as_ptr() as usize % LINE, 0);
        }
        // Fewer rows reuse the room; another width does not.
        let before = buf.view().as_ptr();
        buf.prepare(3, 5);
        assert_eq!(buf.view().as_ptr(), before);
        assert_eq!(buf.prepare(1, 7).dim(), (1, 7));
    }

    #[test]
    fn a_line_vector_its_copy_and_its_longer_self_start_on_a_line() {
        let mut v = LineVec::filled(5, 1.5f32);
        v[4] = 3.0;
        let copy = v.clone();
        v.grow(300, -1.0);
        for (x, len) in [(&copy, 5), (&v, 300)] {
            assert_eq!(x.as_ptr() as usize % LINE, 0);
            assert_eq!(x.len(), len);
            assert_eq!(x[..5], [1.5, 1.5, 1.5, 1.5, 3.0]);
        }
        assert!(v[5..].iter().all(|&x| x == -1.0));
        let mut want = LineVec::filled(5, 1.5);
        want[4] = 3.0;
        assert_eq!(copy, want);
    }
}
