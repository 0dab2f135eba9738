//! Activation buffers that keep their allocation across batch sizes.

use ndarray::{ArrayView2, ArrayViewMut2};

use super::Real;

/// Bytes of a cache line: each matrix starts on one, so that a tile's row of 16 floats is
/// one line, not parts of two.
const LINE: usize = 64;

/// A rows x cols matrix whose allocation only grows: asking for fewer rows (acting on one
/// observation after learning on a batch of 100) reuses the memory.
#[derive(Debug)]
pub struct RowBuf<T> {
    /// The storage: the matrix's room (`room` rows of `cols`) from `start`, the first element
    /// on a cache line, and up to a line's worth of elements before it.
    data: Vec<T>,
    start: usize,
    room: usize,
    cols: usize,
    rows: usize,
}

impl<T: Real> Default for RowBuf<T> {
    fn default() -> Self {
        RowBuf {
            data: Vec::new(),
            start: 0,
            room: 0,
            cols: 0,
            rows: 0,
        }
    }
}

/// A copy starts on a cache line too (a clone of the vector would start anywhere).
impl<T: Clone> Clone for RowBuf<T> {
    fn clone(&self) -> Self {
        let Some(first) = self.data.first() else {
            return RowBuf {
                data: Vec::new(),
                ..*self
            };
        };
        let slack = LINE / std::mem::size_of::<T>().max(1);
        let len = self.room * self.cols;
        let mut data: Vec<T> = Vec::with_capacity(self.data.len());
        let start = data.as_ptr().align_offset(LINE).min(slack);
        data.extend(std::iter::repeat_n(first.clone(), start));
        data.extend_from_slice(&self.data[self.start..self.start + len]);
        data.resize(self.data.len(), first.clone());
        RowBuf {
            data,
            start,
            ..*self
        }
    }
}

impl<T: Real> RowBuf<T> {
    fn allocate(&mut self, room: usize, cols: usize) {
        let slack = LINE / std::mem::size_of::<T>();
        self.data = vec![T::zero(); room * cols + slack];
        self.start = self.data.as_ptr().align_offset(LINE).min(slack);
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
        ArrayView2::from_shape(
            (self.rows, self.cols),
            &self.data[self.start..self.start + len],
        )
        .expect("rows x cols elements")
    }

    pub fn view_mut(&mut self) -> ArrayViewMut2<'_, T> {
        let len = self.rows * self.cols;
        ArrayViewMut2::from_shape(
            (self.rows, self.cols),
            &mut self.data[self.start..self.start + len],
        )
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
}
