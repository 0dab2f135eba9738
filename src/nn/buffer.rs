//! Activation buffers that keep their allocation across batch sizes.

use ndarray::{s, Array2, ArrayView2, ArrayViewMut2};

use super::Real;

/// A rows x cols matrix whose allocation only grows: asking for fewer rows (acting on one
/// observation after learning on a batch of 100) reuses the memory.
#[derive(Debug, Clone)]
pub struct RowBuf<T> {
    data: Array2<T>,
    rows: usize,
}

impl<T: Real> Default for RowBuf<T> {
    fn default() -> Self {
        RowBuf {
            data: Array2::zeros((0, 0)),
            rows: 0,
        }
    }
}

impl<T: Real> RowBuf<T> {
    /// The first `rows` rows, `cols` wide, for writing; contents are unspecified.
    pub fn prepare(&mut self, rows: usize, cols: usize) -> ArrayViewMut2<'_, T> {
        if self.data.ncols() != cols || self.data.nrows() < rows {
            let capacity = rows.max(if self.data.ncols() == cols {
                self.data.nrows()
            } else {
                0
            });
            self.data = Array2::zeros((capacity, cols));
        }
        self.rows = rows;
        self.data.slice_mut(s![..rows, ..])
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
        self.data.slice(s![..self.rows, ..])
    }

    pub fn view_mut(&mut self) -> ArrayViewMut2<'_, T> {
        self.data.slice_mut(s![..self.rows, ..])
    }

    pub fn rows(&self) -> usize {
        self.rows
    }
}
