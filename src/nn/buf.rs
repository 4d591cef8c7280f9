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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_grow_to_the_largest_batch_and_then_reuse_the_allocation() {
        let mut b = Buf::<f32>::new();
        assert!(b.is_empty());
        assert_eq!((b.len(), b.cols(), b.view().dim()), (0, 0, (0, 0)));
        b.rows(4, 3).fill(1.0);
        assert!(!b.is_empty());
        assert_eq!((b.len(), b.cols(), b.view().dim()), (4, 3, (4, 3)));
        let at = b.view().as_ptr();
        // A smaller batch, then the same one again: the same storage, the rows the last batch left.
        assert_eq!(b.rows(1, 3).dim(), (1, 3));
        assert_eq!((b.len(), b.view_mut().dim()), (1, (1, 3)));
        assert_eq!(b.view().as_ptr(), at);
        assert_eq!(b.rows(4, 3)[[3, 2]], 1.0);
        assert_eq!(b.view().as_ptr(), at);
        // A larger batch or another width reallocates (to zeros) and keeps the larger row count.
        assert_eq!(b.rows(6, 3).dim(), (6, 3));
        assert_eq!(b.view().sum(), 0.0);
        assert_eq!(b.rows(2, 5).dim(), (2, 5));
        assert_eq!(b.cols(), 5);
        let wide = b.view().as_ptr();
        assert_eq!(b.rows(6, 5).dim(), (6, 5));
        assert_eq!(b.view().as_ptr(), wide);
    }
}
