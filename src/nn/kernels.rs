//! The three products of a dense layer, each with a general path (matrixmultiply through
//! ndarray's `general_mat_mul`) and narrow paths for the shapes where a general matrix multiply
//! wastes its packing: a handful of rows (acting at batch 1) and a single output column (the
//! critic's 256 -> 1 head). The narrow paths are plain dot/axpy loops written to vectorise;
//! tests check them against the general path ("otherwise identical").
//!
//! Contract: every operand is a row-major view whose rows are contiguous.

use crate::float::Float;
use ndarray::linalg::general_mat_mul;
use ndarray::{ArrayView2, ArrayViewMut2};

/// At or below this many rows the row-by-row kernels beat packing for a GEMM.
pub const NARROW_ROWS: usize = 4;

/// Which implementation to use; `Auto` picks by shape, `General` forces the reference path.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Path {
    Auto,
    General,
}

#[inline]
pub fn dot<T: Float>(a: &[T], b: &[T]) -> T {
    debug_assert_eq!(a.len(), b.len());
    let mut acc = [T::zero(); 8];
    let ca = a.chunks_exact(8);
    let cb = b.chunks_exact(8);
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for j in 0..8 {
            acc[j] += x[j] * y[j];
        }
    }
    let mut tail = T::zero();
    for (x, y) in ra.iter().zip(rb) {
        tail += *x * *y;
    }
    ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7])) + tail
}

/// y += alpha * x
#[inline]
pub fn axpy<T: Float>(alpha: T, x: &[T], y: &mut [T]) {
    debug_assert_eq!(x.len(), y.len());
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += alpha * *xi;
    }
}

fn row<'a, T: Float>(m: &'a ArrayView2<T>, r: usize) -> &'a [T] {
    let n = m.ncols();
    let stride = m.strides()[0] as usize;
    debug_assert!(m.strides()[1] == 1 || n <= 1);
    // SAFETY: rows are contiguous (module contract) and r < nrows.
    unsafe { std::slice::from_raw_parts(m.as_ptr().add(r * stride), n) }
}

fn row_mut<'a, T: Float>(m: &'a mut ArrayViewMut2<T>, r: usize) -> &'a mut [T] {
    let n = m.ncols();
    let stride = m.strides()[0] as usize;
    debug_assert!(m.strides()[1] == 1 || n <= 1);
    // SAFETY: as in `row`; the view is uniquely borrowed.
    unsafe { std::slice::from_raw_parts_mut(m.as_mut_ptr().add(r * stride), n) }
}

fn contiguous_rows<T>(m: &ArrayView2<T>) -> bool {
    m.ncols() <= 1 || m.strides()[1] == 1
}

/// y = x w + y   (x: b x k, w: k x n, y: b x n). The caller initialises y (bias).
pub fn forward<T: Float>(x: ArrayView2<T>, w: ArrayView2<T>, mut y: ArrayViewMut2<T>, path: Path) {
    let (b, k) = x.dim();
    let n = w.ncols();
    if path == Path::Auto && contiguous_rows(&x) && contiguous_rows(&w) {
        if b <= NARROW_ROWS {
            for r in 0..b {
                let xr = row(&x, r);
                let yr = row_mut(&mut y, r);
                for (i, &xi) in xr.iter().enumerate() {
                    axpy(xi, row(&w, i), yr);
                }
            }
            return;
        }
        if n == 1 {
            // w is one contiguous column of length k.
            let wc = unsafe { std::slice::from_raw_parts(w.as_ptr(), k) };
            for r in 0..b {
                y[[r, 0]] += dot(row(&x, r), wc);
            }
            return;
        }
    }
    general_mat_mul(T::one(), &x, &w, T::one(), &mut y);
}

/// dx = dy w^T   (dy: b x n, w: k x n, dx: b x k), overwriting dx.
pub fn input_grad<T: Float>(dy: ArrayView2<T>, w: ArrayView2<T>, mut dx: ArrayViewMut2<T>, path: Path) {
    let (b, n) = dy.dim();
    let k = w.nrows();
    if path == Path::Auto && contiguous_rows(&dy) && contiguous_rows(&w) {
        if b <= NARROW_ROWS {
            for r in 0..b {
                let dyr = row(&dy, r);
                let dxr = row_mut(&mut dx, r);
                for (j, d) in dxr.iter_mut().enumerate() {
                    *d = dot(row(&w, j), dyr);
                }
            }
            return;
        }
        if n == 1 {
            let wc = unsafe { std::slice::from_raw_parts(w.as_ptr(), k) };
            for r in 0..b {
                let g = dy[[r, 0]];
                for (d, &wi) in row_mut(&mut dx, r).iter_mut().zip(wc) {
                    *d = g * wi;
                }
            }
            return;
        }
    }
    general_mat_mul(T::one(), &dy, &w.t(), T::zero(), &mut dx);
}

/// gw += x^T dy   (x: b x k, dy: b x n, gw: k x n).
pub fn weight_grad<T: Float>(x: ArrayView2<T>, dy: ArrayView2<T>, mut gw: ArrayViewMut2<T>, path: Path) {
    let (b, k) = x.dim();
    let n = dy.ncols();
    if path == Path::Auto && contiguous_rows(&x) && contiguous_rows(&dy) && gw.is_standard_layout() {
        if n == 1 {
            let g = gw.as_slice_mut().expect("standard layout");
            debug_assert_eq!(g.len(), k);
            for r in 0..b {
                axpy(dy[[r, 0]], row(&x, r), g);
            }
            return;
        }
        if b <= NARROW_ROWS {
            for r in 0..b {
                let dyr = row(&dy, r);
                let xr = row(&x, r);
                for (i, &xi) in xr.iter().enumerate() {
                    axpy(xi, dyr, row_mut(&mut gw, i));
                }
            }
            return;
        }
    }
    general_mat_mul(T::one(), &x.t(), &dy, T::one(), &mut gw);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;
    use ndarray::Array2;

    fn rand(r: &mut Rng, m: usize, n: usize) -> Array2<f64> {
        Array2::from_shape_fn((m, n), |_| r.normal())
    }

    /// Every narrow path equals the general path on the shapes that select it.
    #[test]
    fn narrow_paths_match_general() {
        let mut r = Rng::new(3);
        for &(b, k, n) in &[
            (1, 7, 5),
            (3, 17, 9),
            (4, 256, 256),
            (128, 256, 1),
            (2, 9, 1),
            (9, 5, 3),
        ] {
            let x = rand(&mut r, b, k);
            let w = rand(&mut r, k, n);
            let y0 = rand(&mut r, b, n);
            let mut ya = y0.clone();
            let mut yg = y0.clone();
            forward(x.view(), w.view(), ya.view_mut(), Path::Auto);
            forward(x.view(), w.view(), yg.view_mut(), Path::General);
            let dy = rand(&mut r, b, n);
            let mut da = Array2::zeros((b, k));
            let mut dg = Array2::zeros((b, k));
            input_grad(dy.view(), w.view(), da.view_mut(), Path::Auto);
            input_grad(dy.view(), w.view(), dg.view_mut(), Path::General);
            let g0 = rand(&mut r, k, n);
            let mut ga = g0.clone();
            let mut gg = g0.clone();
            weight_grad(x.view(), dy.view(), ga.view_mut(), Path::Auto);
            weight_grad(x.view(), dy.view(), gg.view_mut(), Path::General);
            for (a, g) in [(&ya, &yg), (&da, &dg), (&ga, &gg)] {
                let err = (a - g).iter().fold(0.0f64, |m, v| m.max(v.abs()));
                assert!(err < 1e-12, "shape {b}x{k}x{n}: {err}");
            }
        }
    }
}
