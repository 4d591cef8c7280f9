//! A batch buffer that keeps its allocation: `rows(b, cols)` hands out the first `b` rows,
//! growing (the only allocation) when a larger batch or a new width arrives. Acting at batch 1 and training at batch
//! 128 through the same layer therefore allocate nothing once both sizes have been seen.

use crate::float::Float;
use ndarray::{Array2, ArrayView2, ArrayViewMut2, s};

/// A 2-D buffer kept between calls: grows to the largest batch seen, then never reallocates.
#[derive(Clone, Debug, Default)]
pub struct Buf<T> {
    data: Array2<T>,
    rows: usize,
}

impl<T: Float> Buf<T> {
    /// An empty buffer.
    pub fn new() -> Self {
        Buf {
            data: Array2::zeros((0, 0)),
            rows: 0,
        }
    }

    /// Its width.
    pub fn cols(&self) -> usize {
        self.data.ncols()
    }

    /// Rows in use (the batch of the last `rows` call).
    pub fn len(&self) -> usize {
        self.rows
    }

    /// No rows in use.
    pub fn is_empty(&self) -> bool {
        self.rows == 0
    }

    /// Set the batch size to `b` and return the rows, uninitialised from the caller's view
    /// (they hold whatever the last batch left).
    pub fn rows(&mut self, b: usize, cols: usize) -> ArrayViewMut2<'_, T> {
        if b > self.data.nrows() || cols != self.data.ncols() {
            let cap = b.max(self.data.nrows());
            self.data = Array2::zeros((cap, cols));
        }
        self.rows = b;
        self.data.slice_mut(s![..b, ..])
    }

    /// The rows set by the last `rows` call.
    pub fn view(&self) -> ArrayView2<'_, T> {
        self.data.slice(s![..self.rows, ..])
    }

    /// The rows set by the last `rows` call, writable.
    pub fn view_mut(&mut self) -> ArrayViewMut2<'_, T> {
        self.data.slice_mut(s![..self.rows, ..])
    }
}
