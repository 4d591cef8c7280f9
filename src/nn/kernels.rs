//! The three products of a dense layer, each with a general path (our blocked GEMM, `gemm.rs`;
//! matrixmultiply as the reference with `Path::General`) and narrow paths for the shapes where a
//! general matrix multiply wastes its packing: a handful of rows (acting at batch 1) and a single output column (the
//! critic's 256 -> 1 head). The narrow paths are dot / axpy loops written to vectorise; on
//! x86-64 with AVX2 and FMA (detected at run time) they are compiled for those instructions.
//! Tests check them against the general path ("otherwise identical").
//!
//! The narrow paths take views whose rows are contiguous (a single column read as one slice must
//! have unit row stride); any other view, strided or reversed, goes to the general path, so the
//! public kernels are sound and exact for every view, bar one: `dense` writes y row by row, so it
//! refuses an output whose rows are not contiguous.

use crate::float::Float;
use crate::nn::activation::Activation;
use crate::nn::par;
use ndarray::linalg::general_mat_mul;
use ndarray::{ArrayView2, ArrayViewMut2, Axis, s};

/// The general product: our blocked GEMM (thread-owned packing buffers, no allocation once
/// warmed up), split over the caller's rayon pool, or, for `Path::General`, matrixmultiply as
/// the independent reference (always on one thread).
fn gemm<T: Float>(a: &ArrayView2<T>, b: &ArrayView2<T>, beta: T, c: &mut ArrayViewMut2<T>, path: Path) {
    match path {
        Path::Auto => par_gemm(a, b, beta, c, &|_, _| {}),
        Path::General => general_mat_mul(T::one(), a, b, beta, c),
    }
}

/// c = a b + beta c, then `epilogue(first column, block)` on each block of c, with c cut into
/// one block per thread of the caller's pool (`nn::par`) along its longer side: rows of a for
/// a tall c, columns of b for a wide one, so each thread packs only its own part of b. Each
/// element still sums over the whole of k in the undivided product's order; for beta 0 or 1
/// (the only values the layers use) a block's edge tiles and orientation give the same bits
/// as the whole product's (gemm.rs tests both), so the result does not depend on the split.
/// Any other beta, and products too small to share, run undivided.
fn par_gemm<T: Float>(
    a: &ArrayView2<T>,
    b: &ArrayView2<T>,
    beta: T,
    c: &mut ArrayViewMut2<T>,
    epilogue: &(impl Fn(usize, &mut ArrayViewMut2<T>) + Sync),
) {
    let (m, n) = c.dim();
    let (axis, align) = if n >= m { (Axis(1), 32) } else { (Axis(0), 24) };
    let blocks = if beta == T::zero() || beta == T::one() {
        par::blocks(m * n * a.ncols(), par::MIN_MULADDS, c.len_of(axis), align)
    } else {
        1
    };
    if blocks <= 1 {
        super::gemm::gemm(a, b, beta, c);
        return epilogue(0, c);
    }
    par::for_blocks(c.view_mut(), axis, blocks, align, &|off, mut block| {
        let len = block.len_of(axis);
        if axis == Axis(0) {
            super::gemm::gemm(&a.slice(s![off..off + len, ..]), b, beta, &mut block);
            epilogue(0, &mut block);
        } else {
            super::gemm::gemm(a, &b.slice(s![.., off..off + len]), beta, &mut block);
            epilogue(off, &mut block);
        }
    });
}

/// At or below this many rows the row-by-row kernels beat packing for a GEMM.
pub const NARROW_ROWS: usize = 4;

/// Which implementation to use; `Auto` picks by shape, `General` forces the reference path
/// (matrixmultiply), which the tests compare against.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Path {
    /// By shape: the narrow kernels where they apply, else the general GEMM.
    Auto,
    /// Always the general GEMM.
    General,
}

/// a * b + c, fused when FMA is compiled in.
#[inline(always)]
fn madd<T: Float, const FMA: bool>(a: T, b: T, c: T) -> T {
    if FMA { a.mul_add(b, c) } else { a * b + c }
}

#[inline(always)]
fn dot_impl<T: Float, const FMA: bool>(a: &[T], b: &[T]) -> T {
    debug_assert_eq!(a.len(), b.len());
    let mut acc = [T::zero(); 16];
    let ca = a.chunks_exact(16);
    let cb = b.chunks_exact(16);
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for j in 0..16 {
            acc[j] = madd::<T, FMA>(x[j], y[j], acc[j]);
        }
    }
    let mut tail = T::zero();
    for (x, y) in ra.iter().zip(rb) {
        tail = madd::<T, FMA>(*x, *y, tail);
    }
    for j in 0..8 {
        acc[j] += acc[j + 8];
    }
    ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7])) + tail
}

/// y += alpha * x
#[inline(always)]
fn axpy_impl<T: Float, const FMA: bool>(alpha: T, x: &[T], y: &mut [T]) {
    debug_assert_eq!(x.len(), y.len());
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi = madd::<T, FMA>(alpha, *xi, *yi);
    }
}

/// Dot product (portable build).
pub fn dot<T: Float>(a: &[T], b: &[T]) -> T {
    dot_impl::<T, false>(a, b)
}

/// y += alpha * x (portable build).
pub fn axpy<T: Float>(alpha: T, x: &[T], y: &mut [T]) {
    axpy_impl::<T, false>(alpha, x, y)
}

#[inline(always)]
fn row<'a, T: Float>(m: &'a ArrayView2<T>, r: usize) -> &'a [T] {
    let n = m.ncols();
    debug_assert!(r < m.nrows() && contiguous_rows(m));
    // SAFETY: every caller is reached only through a public kernel that checked its operands'
    // rows contiguous (a row of one element always is) and loops r over 0..nrows; row r starts
    // r row strides (of either sign) from the first element.
    unsafe { std::slice::from_raw_parts(m.as_ptr().offset(r as isize * m.strides()[0]), n) }
}

#[inline(always)]
fn row_mut<'a, T: Float>(m: &'a mut ArrayViewMut2<T>, r: usize) -> &'a mut [T] {
    let n = m.ncols();
    debug_assert!(r < m.nrows() && contiguous_rows_mut(m));
    let stride = m.strides()[0];
    // SAFETY: as in `row`; the view is uniquely borrowed.
    unsafe { std::slice::from_raw_parts_mut(m.as_mut_ptr().offset(r as isize * stride), n) }
}

fn contiguous_rows<T>(m: &ArrayView2<T>) -> bool {
    m.ncols() <= 1 || m.strides()[1] == 1
}

fn contiguous_rows_mut<T>(m: &ArrayViewMut2<T>) -> bool {
    m.ncols() <= 1 || m.strides()[1] == 1
}

/// A single column whose elements are contiguous (what the column paths read as one slice).
fn unit_column<T>(w: &ArrayView2<T>) -> bool {
    w.ncols() == 1 && (w.nrows() <= 1 || w.strides()[0] == 1)
}

/// Run `$body` (an expression generic over `const FMA: bool` via `$fma`) compiled for
/// AVX2 + FMA when the CPU has them, portable otherwise.
macro_rules! dispatch {
    ($name:ident, $avx:ident, ($($arg:ident : $ty:ty),*)) => {
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2,fma")]
        fn $avx<T: Float>($($arg: $ty),*) {
            $name::<T, true>($($arg),*)
        }

        #[inline]
        pub(super) fn run<T: Float>($($arg: $ty),*) {
            #[cfg(target_arch = "x86_64")]
            {
                if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
                    // SAFETY: the CPU supports the features the function was compiled for.
                    return unsafe { $avx::<T>($($arg),*) };
                }
            }
            $name::<T, false>($($arg),*)
        }
    };
}

#[inline(always)]
fn forward_rows<T: Float, const FMA: bool>(x: ArrayView2<T>, w: ArrayView2<T>, mut y: ArrayViewMut2<T>) {
    for r in 0..x.nrows() {
        let xr = row(&x, r);
        let yr = row_mut(&mut y, r);
        for (i, &xi) in xr.iter().enumerate() {
            axpy_impl::<T, FMA>(xi, row(&w, i), yr);
        }
    }
}

#[inline(always)]
fn forward_column<T: Float, const FMA: bool>(x: ArrayView2<T>, w: ArrayView2<T>, mut y: ArrayViewMut2<T>) {
    let wc = w.as_slice_memory_order().expect("one contiguous column (unit_column)");
    for r in 0..x.nrows() {
        y[[r, 0]] += dot_impl::<T, FMA>(row(&x, r), wc);
    }
}

#[inline(always)]
fn input_grad_rows<T: Float, const FMA: bool>(dy: ArrayView2<T>, w: ArrayView2<T>, mut dx: ArrayViewMut2<T>) {
    for r in 0..dy.nrows() {
        let dyr = row(&dy, r);
        let dxr = row_mut(&mut dx, r);
        for (j, d) in dxr.iter_mut().enumerate() {
            *d = dot_impl::<T, FMA>(row(&w, j), dyr);
        }
    }
}

#[inline(always)]
fn input_grad_column<T: Float, const FMA: bool>(dy: ArrayView2<T>, w: ArrayView2<T>, mut dx: ArrayViewMut2<T>) {
    let wc = w.as_slice_memory_order().expect("one contiguous column (unit_column)");
    for r in 0..dy.nrows() {
        let g = dy[[r, 0]];
        for (d, &wi) in row_mut(&mut dx, r).iter_mut().zip(wc) {
            *d = g * wi;
        }
    }
}

#[inline(always)]
fn weight_grad_column<T: Float, const FMA: bool>(x: ArrayView2<T>, dy: ArrayView2<T>, mut gw: ArrayViewMut2<T>) {
    let g = gw.as_slice_mut().expect("standard layout");
    for r in 0..x.nrows() {
        axpy_impl::<T, FMA>(dy[[r, 0]], row(&x, r), g);
    }
}

#[inline(always)]
fn weight_grad_rows<T: Float, const FMA: bool>(x: ArrayView2<T>, dy: ArrayView2<T>, mut gw: ArrayViewMut2<T>) {
    for r in 0..x.nrows() {
        let dyr = row(&dy, r);
        let xr = row(&x, r);
        for (i, &xi) in xr.iter().enumerate() {
            axpy_impl::<T, FMA>(xi, dyr, row_mut(&mut gw, i));
        }
    }
}

mod fwd_rows {
    use super::*;
    dispatch!(forward_rows, avx, (x: ArrayView2<T>, w: ArrayView2<T>, y: ArrayViewMut2<T>));
}
mod fwd_col {
    use super::*;
    dispatch!(forward_column, avx, (x: ArrayView2<T>, w: ArrayView2<T>, y: ArrayViewMut2<T>));
}
mod ig_rows {
    use super::*;
    dispatch!(input_grad_rows, avx, (dy: ArrayView2<T>, w: ArrayView2<T>, dx: ArrayViewMut2<T>));
}
mod ig_col {
    use super::*;
    dispatch!(input_grad_column, avx, (dy: ArrayView2<T>, w: ArrayView2<T>, dx: ArrayViewMut2<T>));
}
mod wg_rows {
    use super::*;
    dispatch!(weight_grad_rows, avx, (x: ArrayView2<T>, dy: ArrayView2<T>, gw: ArrayViewMut2<T>));
}
mod wg_col {
    use super::*;
    dispatch!(weight_grad_column, avx, (x: ArrayView2<T>, dy: ArrayView2<T>, gw: ArrayViewMut2<T>));
}

/// Index of the column j minimising norms[j] + sum_i c[i] * t[i][j] (t: rows of length
/// norms.len(), row-major in `t`), lowest j among ties, in one pass over t. With
/// c = -2 e and norms = |t_j|^2 this is the nearest column to e.
#[inline(always)]
fn argmin_affine_impl<T: Float, const FMA: bool>(norms: &[T], t: &[T], c: &[T]) -> usize {
    let k = norms.len();
    let mut best = (T::zero(), usize::MAX);
    let full = k - k % 8;
    let mut j = 0;
    while j < full {
        let mut acc = [T::zero(); 8];
        acc.copy_from_slice(&norms[j..j + 8]);
        for (i, &ci) in c.iter().enumerate() {
            let row = &t[i * k + j..i * k + j + 8];
            for l in 0..8 {
                acc[l] = madd::<T, FMA>(ci, row[l], acc[l]);
            }
        }
        let mut m = acc[0];
        for &a in &acc[1..] {
            m = if a < m { a } else { m };
        }
        if best.1 == usize::MAX || m < best.0 {
            let l = acc.iter().position(|&a| a == m).expect("lane minimum");
            best = (m, j + l);
        }
        j += 8;
    }
    for jj in full..k {
        let mut a = norms[jj];
        for (i, &ci) in c.iter().enumerate() {
            a = madd::<T, FMA>(ci, t[i * k + jj], a);
        }
        if best.1 == usize::MAX || a < best.0 {
            best = (a, jj);
        }
    }
    best.1
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn argmin_affine_avx<T: Float>(norms: &[T], t: &[T], c: &[T]) -> usize {
    argmin_affine_impl::<T, true>(norms, t, c)
}

/// See `argmin_affine_impl`; compiled for AVX2 + FMA where available.
pub fn argmin_affine<T: Float>(norms: &[T], t: &[T], c: &[T]) -> usize {
    assert!(!norms.is_empty() && t.len() == norms.len() * c.len());
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
            // SAFETY: the CPU supports the features the function was compiled for.
            return unsafe { argmin_affine_avx(norms, t, c) };
        }
    }
    argmin_affine_impl::<T, false>(norms, t, c)
}

/// A dense layer's forward: y = act(x w + b)   (x: b x k, w: k x n, b: 1 x n, y: b x n),
/// overwriting y. Panics if y's rows are not contiguous.
///
/// On the general path the product overwrites y (beta = 0, C never read) and one pass then
/// adds the bias and applies the activation, instead of three (bias broadcast, C read by the
/// product, activation). Each element is ab + b either way, so the paths agree bit for bit
/// with the bias-first order whenever the inner dimension fits one packed slice (k <= 256).
pub fn dense<T: Float>(
    x: ArrayView2<T>,
    w: ArrayView2<T>,
    bias: ArrayView2<T>,
    act: Activation,
    mut y: ArrayViewMut2<T>,
    path: Path,
) {
    let n = w.ncols();
    let b = bias.as_slice().expect("bias is a contiguous 1 x out row");
    debug_assert_eq!(b.len(), n);
    // Every path adds the bias and applies the activation row by row, in place.
    assert!(
        contiguous_rows_mut(&y),
        "dense: y's rows must be contiguous (strides {:?})",
        y.strides()
    );
    let narrow = path == Path::Auto
        && contiguous_rows(&x)
        && contiguous_rows(&w)
        && (x.nrows() <= NARROW_ROWS || unit_column(&w));
    if narrow {
        for r in 0..y.nrows() {
            row_mut(&mut y, r).copy_from_slice(b);
        }
        if x.nrows() <= NARROW_ROWS {
            fwd_rows::run(x, w, y.view_mut());
        } else {
            fwd_col::run(x, w, y.view_mut());
        }
        for r in 0..y.nrows() {
            act.apply_slice(row_mut(&mut y, r));
        }
        return;
    }
    let bias_act = |col: usize, y: &mut ArrayViewMut2<T>| {
        let b = &b[col..col + y.ncols()];
        for r in 0..y.nrows() {
            act.apply_slice_with_bias(row_mut(y, r), b);
        }
    };
    match path {
        // The bias and activation pass runs on each block right after its product, while the
        // block is in that thread's cache.
        Path::Auto => par_gemm(&x, &w, T::zero(), &mut y, &bias_act),
        Path::General => {
            gemm(&x, &w, T::zero(), &mut y, path);
            bias_act(0, &mut y);
        }
    }
}

/// dx = dy w^T   (dy: b x n, w: k x n, dx: b x k), overwriting dx.
pub fn input_grad<T: Float>(dy: ArrayView2<T>, w: ArrayView2<T>, mut dx: ArrayViewMut2<T>, path: Path) {
    if path == Path::Auto && contiguous_rows(&dy) && contiguous_rows(&w) && contiguous_rows_mut(&dx) {
        if dy.nrows() <= NARROW_ROWS {
            return ig_rows::run(dy, w, dx);
        }
        if unit_column(&w) {
            return ig_col::run(dy, w, dx);
        }
    }
    gemm(&dy, &w.t(), T::zero(), &mut dx, path);
}

/// gw += x^T dy   (x: b x k, dy: b x n, gw: k x n).
pub fn weight_grad<T: Float>(x: ArrayView2<T>, dy: ArrayView2<T>, mut gw: ArrayViewMut2<T>, path: Path) {
    if path == Path::Auto && contiguous_rows(&x) && contiguous_rows(&dy) && gw.is_standard_layout() {
        if dy.ncols() == 1 {
            return wg_col::run(x, dy, gw);
        }
        if x.nrows() <= NARROW_ROWS {
            return wg_rows::run(x, dy, gw);
        }
    }
    gemm(&x.t(), &dy, T::one(), &mut gw, path);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;
    use ndarray::Array2;

    fn rand(r: &mut Rng, m: usize, n: usize) -> Array2<f64> {
        Array2::from_shape_fn((m, n), |_| r.normal())
    }

    /// `argmin_affine` against a brute-force minimum for lengths with and without whole lanes
    /// of 8 and a tail; ties go to the lowest column within a lane, across lanes, between a lane
    /// and the tail and within the tail.
    #[test]
    fn argmin_affine_finds_the_lowest_minimising_column() {
        let mut r = Rng::new(17);
        let d = 3;
        for k in [1, 5, 8, 13, 16, 29] {
            let t: Vec<f64> = (0..d * k).map(|_| r.normal()).collect();
            let norms: Vec<f64> = (0..k).map(|_| r.normal()).collect();
            for _ in 0..20 {
                let c: Vec<f64> = (0..d).map(|_| r.normal()).collect();
                let value = |j: usize| norms[j] + (0..d).map(|i| c[i] * t[i * k + j]).sum::<f64>();
                let best = (0..k).min_by(|&a, &b| value(a).total_cmp(&value(b))).unwrap();
                assert_eq!(argmin_affine(&norms, &t, &c), best, "k = {k}");
            }
        }
        // Twenty columns (two lanes and a tail of four); the listed ones share the lowest value.
        let k = 20;
        let t: Vec<f64> = (0..d * k)
            .map(|n| if n % k == 0 { 0.0 } else { r.normal() * 0.1 })
            .collect();
        let column = |j: usize| (0..d).map(|i| t[i * k + j]).collect::<Vec<_>>();
        for (tied, want) in [
            (&[5, 6][..], 5),
            (&[2, 10], 2),
            (&[3, 11, 17], 3),
            (&[11, 17], 11),
            (&[17, 18], 17),
            (&[19], 19),
        ] {
            let mut t = t.clone();
            let mut norms = vec![0.0; k];
            for &j in tied {
                for (i, &v) in column(tied[0]).iter().enumerate() {
                    t[i * k + j] = v;
                }
                norms[j] = -100.0;
            }
            assert_eq!(argmin_affine(&norms, &t, &[1.0, -0.5, 0.25]), want, "{tied:?}");
            let t32: Vec<f32> = t.iter().map(|&v| v as f32).collect();
            let n32: Vec<f32> = norms.iter().map(|&v| v as f32).collect();
            assert_eq!(argmin_affine(&n32, &t32, &[1.0, -0.5, 0.25]), want, "f32 {tied:?}");
        }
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
            (1, 40, 33),
        ] {
            let x = rand(&mut r, b, k);
            let w = rand(&mut r, k, n);
            let bias = rand(&mut r, 1, n);
            // Whatever y held before is overwritten.
            let mut ya = rand(&mut r, b, n);
            let mut yg = rand(&mut r, b, n);
            dense(
                x.view(),
                w.view(),
                bias.view(),
                Activation::Tanh,
                ya.view_mut(),
                Path::Auto,
            );
            dense(
                x.view(),
                w.view(),
                bias.view(),
                Activation::Tanh,
                yg.view_mut(),
                Path::General,
            );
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

    /// dense = act(x w + b) against a naive triple loop, for every activation, on the narrow
    /// and both general shapes (one packed slice of k and several).
    #[test]
    fn dense_is_act_of_affine() {
        let mut r = Rng::new(5);
        let acts = [
            Activation::Identity,
            Activation::Relu,
            Activation::Tanh,
            Activation::Clamp { lo: -0.5, hi: 0.5 },
        ];
        for &(b, k, n) in &[(1, 7, 5), (128, 21, 1), (37, 21, 256), (16, 300, 40)] {
            let x = rand(&mut r, b, k);
            let w = rand(&mut r, k, n);
            let bias = rand(&mut r, 1, n);
            for act in acts {
                let mut y = Array2::from_elem((b, n), f64::NAN);
                dense(x.view(), w.view(), bias.view(), act, y.view_mut(), Path::Auto);
                for i in 0..b {
                    for j in 0..n {
                        let pre = bias[[0, j]] + (0..k).map(|p| x[[i, p]] * w[[p, j]]).sum::<f64>();
                        let want = act.apply(pre);
                        assert!((y[[i, j]] - want).abs() < 1e-12, "{act:?} {b}x{k}x{n} at ({i}, {j})");
                    }
                }
            }
        }
    }

    /// The public kernels take any view: a single column cut from a wider matrix (row stride
    /// > 1) and rows in reverse order (a negative row stride) give the general path's result.
    #[test]
    fn strided_and_reversed_views_give_the_general_result() {
        use ndarray::s;
        let mut r = Rng::new(9);
        for &(b, k) in &[(2usize, 6usize), (9, 6), (40, 17)] {
            let x = rand(&mut r, b, k);
            let wide = rand(&mut r, k, 3);
            let bias = rand(&mut r, 1, 1);
            let dy = rand(&mut r, b, 1);
            for w in [wide.slice(s![.., 1..2]), wide.slice(s![..;-1, 2..3])] {
                let xr = x.slice(s![..;-1, ..]);
                let (mut ya, mut yg) = (Array2::zeros((b, 1)), Array2::zeros((b, 1)));
                dense(xr, w, bias.view(), Activation::Identity, ya.view_mut(), Path::Auto);
                dense(xr, w, bias.view(), Activation::Identity, yg.view_mut(), Path::General);
                let (mut da, mut dg) = (Array2::zeros((b, k)), Array2::zeros((b, k)));
                input_grad(dy.view(), w, da.view_mut(), Path::Auto);
                input_grad(dy.view(), w, dg.view_mut(), Path::General);
                let (mut ga, mut gg) = (Array2::zeros((k, 1)), Array2::zeros((k, 1)));
                weight_grad(xr, dy.view(), ga.view_mut(), Path::Auto);
                weight_grad(xr, dy.view(), gg.view_mut(), Path::General);
                for (a, g) in [(&ya, &yg), (&da, &dg), (&ga, &gg)] {
                    let err = (a - g).iter().fold(0.0f64, |m, v| m.max(v.abs()));
                    assert!(err < 1e-12, "{b}x{k}, w strides {:?}: {err}", w.strides());
                }
            }
        }
    }

    /// (dense, input_grad, weight_grad) of one product's operands, as f32 from f64 draws.
    fn products<T: Float>(r: &mut Rng, b: usize, k: usize, n: usize) -> [Array2<T>; 3] {
        let f = |a: Array2<f64>| a.mapv(T::from_f64);
        let (x, w, bias, dy, g0) = (
            f(rand(r, b, k)),
            f(rand(r, k, n)),
            f(rand(r, 1, n)),
            f(rand(r, b, n)),
            f(rand(r, k, n)),
        );
        let mut y = Array2::zeros((b, n));
        dense(
            x.view(),
            w.view(),
            bias.view(),
            Activation::Tanh,
            y.view_mut(),
            Path::Auto,
        );
        let mut dx = Array2::zeros((b, k));
        input_grad(dy.view(), w.view(), dx.view_mut(), Path::Auto);
        let mut gw = g0;
        weight_grad(x.view(), dy.view(), gw.view_mut(), Path::Auto);
        [y, dx, gw]
    }

    /// Inside pools of 2 and 3 threads the products are split into blocks of rows or columns
    /// (`par_gemm`); every element must keep the undivided product's bits, in f32 (this CPU's
    /// SIMD kernel) and f64, on the layers' shapes (batch 128, 256 wide, narrow heads, a
    /// 9-wide input) and on odd ones that leave partial tiles in each block.
    #[test]
    fn split_products_give_the_undivided_bits() {
        let shapes = [
            (128, 256, 256),
            (128, 9, 256),
            (128, 256, 6),
            (130, 300, 520),
            (64, 70, 33),
            (5, 300, 300),
        ];
        fn check<T: Float>(shapes: &[(usize, usize, usize)]) {
            for &(b, k, n) in shapes {
                let one = products::<T>(&mut Rng::new(4), b, k, n);
                for threads in [2, 3] {
                    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
                    let many = pool.install(|| products::<T>(&mut Rng::new(4), b, k, n));
                    for (name, (a, m)) in ["dense", "input_grad", "weight_grad"].iter().zip(one.iter().zip(&many)) {
                        assert!(a == m, "{name} {b}x{k}x{n} on {threads} threads");
                    }
                }
            }
        }
        check::<f32>(&shapes);
        check::<f64>(&shapes);
        // The products above are large enough to split.
        const { assert!(par::MIN_MULADDS * 2 <= 128 * 9 * 256) };
    }

    /// How `par_gemm` cuts a product: along c's longer side (columns aligned to 32, rows to 24),
    /// one block per thread for beta 0 or 1 and a product large enough, whole otherwise; each
    /// block's epilogue gets its first column. Every cut gives the undivided product.
    #[test]
    fn par_gemm_blocks_follow_the_longer_side() {
        use std::sync::Mutex;
        let mut r = Rng::new(9);
        let mut cut = |m: usize, k: usize, n: usize, beta: f64| {
            let (a, b, c0) = (rand(&mut r, m, k), rand(&mut r, k, n), rand(&mut r, m, n));
            let record = Mutex::new(Vec::new());
            let mut c = c0.clone();
            par_gemm(&a.view(), &b.view(), beta, &mut c.view_mut(), &|col, block| {
                record.lock().unwrap().push((col, block.nrows(), block.ncols()));
            });
            let mut whole = c0.clone();
            super::super::gemm::gemm(&a.view(), &b.view(), beta, &mut whole.view_mut());
            assert_eq!(c, whole, "{m}x{k}x{n} beta {beta}");
            let mut blocks = record.into_inner().unwrap();
            blocks.sort();
            blocks
        };
        assert_eq!(cut(64, 32, 128, 0.0), [(0, 64, 128)], "outside a pool");
        par::pool(2).unwrap().install(|| {
            assert_eq!(cut(64, 32, 128, 0.0), [(0, 64, 64), (64, 64, 64)], "wide: columns");
            assert_eq!(cut(64, 32, 128, 1.0), [(0, 64, 64), (64, 64, 64)], "beta 1");
            assert_eq!(cut(128, 32, 64, 0.0), [(0, 56, 64), (0, 72, 64)], "tall: rows");
            assert_eq!(cut(64, 32, 128, 0.5), [(0, 64, 128)], "other beta: whole");
            assert_eq!(cut(16, 8, 32, 0.0), [(0, 16, 32)], "too small to share");
        });
    }

    /// Which kernel each call runs: under `Path::Auto` the rows kernels at up to `NARROW_ROWS`
    /// rows, the column kernels for one contiguous output column (the weight gradient tries the
    /// column first), our GEMM for every other shape and for any operand whose rows are not
    /// contiguous; under `Path::General` always matrixmultiply. Every kernel is right to rounding
    /// on every shape it accepts (the tests above), so only the bits say which one ran: each call
    /// must give its kernel's bits, on shapes where the kernels' bits differ (checked first).
    #[test]
    fn each_call_runs_the_kernel_its_shape_selects() {
        use ndarray::s;
        #[derive(Clone, Copy, Debug, PartialEq)]
        enum K {
            Rows,
            Column,
            Ours,
            Reference,
        }
        type M = Array2<f64>;
        const OPS: [&str; 3] = ["dense", "input_grad", "weight_grad"];
        // No squashing: tanh rounds most of these sums to the same value, whatever their last bits.
        let act = Activation::Identity;
        let dense_by = |k: K, x: ArrayView2<f64>, w: ArrayView2<f64>, bias: &M| -> M {
            let mut y = M::zeros((x.nrows(), w.ncols()));
            let b = bias.as_slice().unwrap();
            if let K::Rows | K::Column = k {
                y.rows_mut().into_iter().for_each(|mut row| row.assign(&bias.row(0)));
                match k {
                    K::Rows => fwd_rows::run(x, w, y.view_mut()),
                    _ => fwd_col::run(x, w, y.view_mut()),
                }
                y.rows_mut()
                    .into_iter()
                    .for_each(|mut row| act.apply_slice(row.as_slice_mut().unwrap()));
            } else {
                match k {
                    K::Ours => super::super::gemm::gemm(&x, &w, 0.0, &mut y.view_mut()),
                    _ => general_mat_mul(1.0, &x, &w, 0.0, &mut y),
                }
                let bias_act =
                    |mut row: ndarray::ArrayViewMut1<f64>| act.apply_slice_with_bias(row.as_slice_mut().unwrap(), b);
                y.rows_mut().into_iter().for_each(bias_act);
            }
            y
        };
        let input_grad_by = |k: K, dy: ArrayView2<f64>, w: ArrayView2<f64>| -> M {
            let mut dx = M::zeros((dy.nrows(), w.nrows()));
            match k {
                K::Rows => ig_rows::run(dy, w, dx.view_mut()),
                K::Column => ig_col::run(dy, w, dx.view_mut()),
                K::Ours => super::super::gemm::gemm(&dy, &w.t(), 0.0, &mut dx.view_mut()),
                K::Reference => general_mat_mul(1.0, &dy, &w.t(), 0.0, &mut dx),
            }
            dx
        };
        let weight_grad_by = |k: K, x: ArrayView2<f64>, dy: ArrayView2<f64>, g0: &M| -> M {
            let mut gw = g0.clone();
            match k {
                K::Rows => wg_rows::run(x, dy, gw.view_mut()),
                K::Column => wg_col::run(x, dy, gw.view_mut()),
                K::Ours => super::super::gemm::gemm(&x.t(), &dy, 1.0, &mut gw.view_mut()),
                K::Reference => general_mat_mul(1.0, &x.t(), &dy, 1.0, &mut gw),
            }
            gw
        };
        // What each of dense, input_grad and weight_grad must run under Auto. (9, 1, 5) is a
        // one-row w of five columns, not a column whatever its strides: a column kernel run on
        // it gives wrong values, so its sums of one to five terms need not round apart.
        let cases = [
            (1, 40, 33, [K::Rows, K::Rows, K::Rows]),
            (4, 40, 33, [K::Rows, K::Rows, K::Rows]),
            (5, 40, 33, [K::Ours, K::Ours, K::Ours]),
            (3, 40, 1, [K::Rows, K::Rows, K::Column]),
            (64, 40, 1, [K::Column, K::Column, K::Column]),
            (9, 1, 5, [K::Ours, K::Ours, K::Ours]),
        ];
        let mut r = Rng::new(21);
        for (b, k, n, want) in cases {
            let (x, w, bias, dy, g0) = (
                rand(&mut r, b, k),
                rand(&mut r, k, n),
                rand(&mut r, 1, n),
                rand(&mut r, b, n),
                rand(&mut r, k, n),
            );
            let (x, w, dy) = (x.view(), w.view(), dy.view());
            // The column kernels take one output column only; the others take any shape.
            let kernels: Vec<K> = [K::Rows, K::Column, K::Ours, K::Reference]
                .into_iter()
                .filter(|&c| c != K::Column || n == 1)
                .collect();
            let runs: [Vec<M>; 3] = [
                kernels.iter().map(|&c| dense_by(c, x, w, &bias)).collect(),
                kernels.iter().map(|&c| input_grad_by(c, dy, w)).collect(),
                kernels.iter().map(|&c| weight_grad_by(c, x, dy, &g0)).collect(),
            ];
            for (name, results) in OPS.iter().zip(&runs).filter(|_| k > 1) {
                for i in 0..kernels.len() {
                    for j in i + 1..kernels.len() {
                        // Pairs that may round alike, where which kernel runs changes only the time:
                        // our GEMM and matrixmultiply (no call chooses between them); with one
                        // column of dL/dy, every input-gradient kernel (each element is one
                        // product) and the two narrow weight-gradient kernels (the same sums in
                        // the same order).
                        let alike = match (kernels[i], kernels[j]) {
                            (K::Ours, K::Reference) => true,
                            _ if *name == "input_grad" => n == 1,
                            (K::Rows, K::Column) => *name == "weight_grad",
                            _ => false,
                        };
                        assert!(
                            alike || results[i] != results[j],
                            "{name} {b}x{k}x{n}: {:?} and {:?} give the same bits",
                            kernels[i],
                            kernels[j]
                        );
                    }
                }
            }
            let result = |op: usize, kind: K| &runs[op][kernels.iter().position(|&c| c == kind).unwrap()];
            for path in [Path::Auto, Path::General] {
                let want = |op: usize| if path == Path::Auto { want[op] } else { K::Reference };
                let mut y = M::from_elem((b, n), f64::NAN);
                dense(x, w, bias.view(), act, y.view_mut(), path);
                let mut dx = M::from_elem((b, k), f64::NAN);
                input_grad(dy, w, dx.view_mut(), path);
                let mut gw = g0.clone();
                weight_grad(x, dy, gw.view_mut(), path);
                for (op, (name, got)) in OPS.iter().zip([&y, &dx, &gw]).enumerate() {
                    assert!(
                        got == result(op, want(op)),
                        "{name} {b}x{k}x{n} {path:?}: not {:?}'s bits",
                        want(op)
                    );
                }
            }
        }
        // Two rows of every other column of a wider matrix (rows not contiguous) as x, dy or the
        // dx written: our GEMM, although two rows would select the rows kernels.
        let (b, k, n) = (2, 40, 33);
        let (wide_x, w, bias, wide_dy, g0) = (
            rand(&mut r, b, 2 * k),
            rand(&mut r, k, n),
            rand(&mut r, 1, n),
            rand(&mut r, b, 2 * n),
            rand(&mut r, k, n),
        );
        let (x, dy) = (wide_x.slice(s![.., ..;2]), wide_dy.slice(s![.., ..;2]));
        let mut y = M::zeros((b, n));
        dense(x, w.view(), bias.view(), act, y.view_mut(), Path::Auto);
        assert!(y == dense_by(K::Ours, x, w.view(), &bias), "dense on strided x");
        let (dy_rows, mut wide_dx) = (dy.to_owned(), M::zeros((b, 2 * k)));
        input_grad(dy_rows.view(), w.view(), wide_dx.slice_mut(s![.., ..;2]), Path::Auto);
        let want = input_grad_by(K::Ours, dy_rows.view(), w.view());
        assert!(wide_dx.slice(s![.., ..;2]) == want, "input_grad into strided dx");
        let mut dx = M::zeros((b, k));
        input_grad(dy, w.view(), dx.view_mut(), Path::Auto);
        assert!(dx == input_grad_by(K::Ours, dy, w.view()), "input_grad of strided dy");
        let mut gw = g0.clone();
        weight_grad(x, dy, gw.view_mut(), Path::Auto);
        assert!(
            gw == weight_grad_by(K::Ours, x, dy, &g0),
            "weight_grad of strided x, dy"
        );
    }

    /// `dense` writes y row by row as one slice each: an output whose rows are not contiguous is
    /// refused, on every path, before anything is written.
    #[test]
    fn dense_refuses_an_output_whose_rows_are_not_contiguous() {
        use ndarray::s;
        let (x, w, bias) = (Array2::<f64>::ones((2, 3)), Array2::ones((3, 4)), Array2::ones((1, 4)));
        for path in [Path::Auto, Path::General] {
            let mut wide = Array2::<f64>::zeros((2, 8));
            let refused = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                dense(
                    x.view(),
                    w.view(),
                    bias.view(),
                    Activation::Identity,
                    wide.slice_mut(s![.., ..;2]),
                    path,
                )
            }));
            let message = *refused
                .expect_err("a strided y is refused")
                .downcast::<String>()
                .unwrap();
            assert!(message.contains("y's rows must be contiguous"), "{path:?}: {message}");
            assert!(wide.iter().all(|&v| v == 0.0), "{path:?}: nothing written");
        }
    }

    #[test]
    fn dot_and_axpy_on_odd_lengths() {
        for n in [0usize, 1, 5, 15, 16, 17, 33, 100] {
            let a: Vec<f64> = (0..n).map(|i| i as f64 * 0.5 - 3.0).collect();
            let b: Vec<f64> = (0..n).map(|i| (i % 7) as f64 - 2.0).collect();
            let naive: f64 = a.iter().zip(&b).map(|(x, y)| x * y).sum();
            assert!((dot(&a, &b) - naive).abs() < 1e-12);
            let mut y = b.clone();
            axpy(2.0, &a, &mut y);
            for i in 0..n {
                assert_eq!(y[i], b[i] + 2.0 * a[i]);
            }
        }
    }
}
