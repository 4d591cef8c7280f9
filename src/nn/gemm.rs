//! C = A B + beta C for the layer products, with packing storage owned by the calling thread, so
//! a warmed-up caller allocates nothing (matrixmultiply allocates its packing buffer in every
//! call and offers no way to pass one in).
//!
//! The usual blocked scheme, trimmed to the shapes of 256-wide layers at batch 128: B is packed
//! into column panels NR wide (zero-padded), a KC-deep slice at a time; A is read in place
//! through its strides (row- or column-major, both stream well), only a last partial row panel is
//! copied and zero-padded. A register-tiled micro-kernel multiplies an MR-row slice of A by one B
//! panel: explicit AVX-512 or AVX2 + FMA intrinsics for f32, detected at run time, and plain Rust
//! for f64 (the gradient audit) and other CPUs. A narrow C (a 6-wide latent head at batch 128) is
//! computed transposed, so the short side is padded to MR rather than NR.
//! The summation order depends only on the shapes and the kernel family, so results are
//! deterministic on a given machine.
//!
//! Operands are any 2-D views (transposes included); the strides are read, not assumed.

use crate::float::Float;
use ndarray::{ArrayView2, ArrayViewMut2};
use std::cell::RefCell;

/// Depth of one packed slice of the inner dimension.
const KC: usize = 256;
/// Columns of B packed at a time.
const NC: usize = 512;

/// A cache line of storage, so packed panels start 64-byte aligned.
#[derive(Clone, Copy)]
#[repr(C, align(64))]
struct Line([u8; 64]);

std::thread_local! {
    /// (A block, B block) packing storage of this thread; grows, never shrinks.
    static PACK: RefCell<(Vec<Line>, Vec<Line>)> = const { RefCell::new((Vec::new(), Vec::new())) };
}

/// A `len`-element slice of `T` over `store`, growing it if needed to `cap` elements, the
/// most any call asks for (the only allocation here: one per thread and buffer, so a thread
/// that first multiplies a small block and later a large one allocates nothing then either;
/// the threads of a pool take blocks of any size).
fn scratch<T: Float>(store: &mut Vec<Line>, len: usize, cap: usize) -> &mut [T] {
    // Float is implemented for f32 and f64 only: plain bit patterns, no drop, alignment <= 64.
    debug_assert!(std::mem::align_of::<T>() <= 64 && len <= cap);
    let lines = (len * std::mem::size_of::<T>()).div_ceil(64);
    if store.len() < lines {
        store.resize((cap * std::mem::size_of::<T>()).div_ceil(64), Line([0; 64]));
    }
    // SAFETY: the storage holds at least `len` elements of T, is suitably aligned, and every
    // bit pattern is a valid f32 / f64; the packing writes each element before it is read.
    unsafe { std::slice::from_raw_parts_mut(store.as_mut_ptr() as *mut T, len) }
}

/// A strided read-only matrix: element (i, j) at `ptr + i * rs + j * cs`.
#[derive(Clone, Copy)]
struct Mat<T> {
    ptr: *const T,
    rs: isize,
    cs: isize,
}

impl<T: Copy> Mat<T> {
    /// # Safety
    /// (i, j) lies inside the matrix.
    #[inline(always)]
    unsafe fn at(&self, i: usize, j: usize) -> T {
        unsafe { *self.ptr.offset(i as isize * self.rs + j as isize * self.cs) }
    }

    /// The submatrix starting at (i, j).
    #[inline(always)]
    fn from(self, i: usize, j: usize) -> Self {
        Mat {
            ptr: self.ptr.wrapping_offset(i as isize * self.rs + j as isize * self.cs),
            ..self
        }
    }

    fn t(self) -> Self {
        Mat {
            ptr: self.ptr,
            rs: self.cs,
            cs: self.rs,
        }
    }

    fn cast<U>(self) -> Mat<U> {
        Mat {
            ptr: self.ptr as *const U,
            rs: self.rs,
            cs: self.cs,
        }
    }
}

/// Pack rows `p0..p0+kc`, columns `j0..j0+nc` of B into panels of NR columns: panel c holds,
/// for each p, the NR values B[p0 + p][j0 + c NR + 0..NR] (zero past the last column).
///
/// # Safety
/// Rows `p0..p0 + kc` and columns `j0..j0 + nc` lie inside `b`, and `out` holds at least
/// `kc * nc.div_ceil(NR) * NR` values.
#[inline(always)]
unsafe fn pack_b<T: Float, const NR: usize>(b: Mat<T>, p0: usize, kc: usize, j0: usize, nc: usize, out: &mut [T]) {
    let mut done = 0;
    if b.cs == 1 {
        // Rows of B are contiguous: copy the full panels row by row, so the reads stream through
        // each row in order rather than jumping a row's length for every NR values.
        done = nc / NR;
        for p in 0..kc {
            let row = b.from(p0 + p, j0);
            for c in 0..done {
                // SAFETY: row p0 + p of B holds columns j0 .. j0 + nc contiguously.
                let src = unsafe { std::slice::from_raw_parts(row.from(0, c * NR).ptr, NR) };
                out[(c * kc + p) * NR..][..NR].copy_from_slice(src);
            }
        }
    }
    // A strided B (a transposed weight matrix) and the last, partial panel: column by column.
    let panels = out.chunks_exact_mut(NR * kc).take(nc.div_ceil(NR));
    for (c, panel) in panels.enumerate().skip(done) {
        let cols = NR.min(nc - c * NR);
        let src = b.from(p0, j0 + c * NR);
        for jj in 0..NR {
            for p in 0..kc {
                panel[p * NR + jj] = if jj < cols { unsafe { src.at(p, jj) } } else { T::zero() };
            }
        }
    }
}

/// Pack the last, partial row panel of A (`rows` < MR rows, kc columns) zero-padded to MR rows,
/// as a matrix with row stride 1 and column stride MR.
///
/// # Safety
/// `a` has at least `rows` rows and `kc` columns, and `out` holds at least `MR * kc` values
/// (the returned matrix points into `out`).
#[inline(always)]
unsafe fn pack_a_edge<T: Float, const MR: usize>(a: Mat<T>, rows: usize, kc: usize, out: &mut [T]) -> Mat<T> {
    for p in 0..kc {
        for ii in 0..MR {
            out[p * MR + ii] = if ii < rows { unsafe { a.at(ii, p) } } else { T::zero() };
        }
    }
    Mat {
        ptr: out.as_ptr(),
        rs: 1,
        cs: MR as isize,
    }
}

/// C tile (rows x cols, strides rs / cs) = ab + beta C, not reading C when beta = 0.
///
/// # Safety
/// `c` points at a tile of at least `rows` x `cols` elements (rows, cols <= MR, NR) reachable
/// through the strides `rs` and `cs`, writable and not aliased by `ab`.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
unsafe fn store<T: Float, const MR: usize, const NR: usize>(
    ab: &[[T; NR]; MR],
    c: *mut T,
    rs: isize,
    cs: isize,
    rows: usize,
    cols: usize,
    beta: T,
) {
    for (i, abi) in ab.iter().enumerate().take(rows) {
        for (j, &v) in abi.iter().enumerate().take(cols) {
            // SAFETY: (i, j) is inside the caller's tile.
            let p = unsafe { c.offset(i as isize * rs + j as isize * cs) };
            unsafe { *p = if beta == T::zero() { v } else { beta * *p + v } };
        }
    }
}

/// The portable micro-kernel (f64, and f32 without SIMD).
#[inline(always)]
fn micro<T: Float, const MR: usize, const NR: usize>(kc: usize, a: Mat<T>, b: &[T], c: *mut T, rs: isize, beta: T) {
    let mut ab = [[T::zero(); NR]; MR];
    for (p, bp) in b.chunks_exact(NR).take(kc).enumerate() {
        for (i, abi) in ab.iter_mut().enumerate() {
            // SAFETY: the caller passes an A slice of MR rows and kc columns.
            let ai = unsafe { a.at(i, p) };
            for (x, &bj) in abi.iter_mut().zip(bp) {
                *x += ai * bj;
            }
        }
    }
    // SAFETY: the caller passes a tile of MR rows of NR contiguous elements.
    unsafe { store::<T, MR, NR>(&ab, c, rs, 1, MR, NR, beta) }
}

/// The blocked product with tile MR x NR; see the module comment. `kernel(kc, a, b, c, rs,
/// beta)`: the C tile (MR rows of NR contiguous elements, row stride `rs`) = beta C + the product
/// of an MR x kc slice of A (read in place through its strides) and a packed kc x NR B panel;
/// beta = 0 does not read C.
///
/// # Safety
/// `a` is m x k and `b` k x n inside their allocations, `c` points at an m x n matrix with
/// strides `crs` / `ccs`, writable and aliasing neither; `abuf` and `bbuf` are the sizes
/// `gemm_with` allocates for MR and NR; `kernel` upholds the contract above.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
unsafe fn blocked<T: Float, const MR: usize, const NR: usize>(
    kernel: impl Fn(usize, Mat<T>, &[T], *mut T, isize, T),
    m: usize,
    n: usize,
    k: usize,
    a: Mat<T>,
    b: Mat<T>,
    beta: T,
    c: *mut T,
    crs: isize,
    ccs: isize,
    abuf: &mut [T],
    bbuf: &mut [T],
) {
    // A narrow C (a few columns, many rows, e.g. a 6-wide latent head at batch 128) wastes most
    // of each NR-wide tile; computing C^T = B^T A^T pads the short side to MR instead. Only for
    // C narrower than one panel: transposed, every tile is stored element by element with a
    // stride, which costs more than a few padded rows save (128 x 256 on the 6 x 16 tiles: 2 %
    // less padding, the forward 128 x 16 x 256 twice as slow). For beta 0 or 1, the layers' only
    // values, both orientations give the same bits.
    let padded = |rows: usize, cols: usize| rows.div_ceil(MR) * MR * cols.div_ceil(NR) * NR;
    let (m, n, a, b, crs, ccs) = if n < NR && padded(n, m) < padded(m, n) {
        (n, m, b.t(), a.t(), ccs, crs)
    } else {
        (m, n, a, b, crs, ccs)
    };
    let bbuf = &mut bbuf[..NC.min(n).div_ceil(NR) * NR * KC.min(k)];
    for j0 in (0..n).step_by(NC) {
        let nc = NC.min(n - j0);
        for p0 in (0..k).step_by(KC) {
            let kc = KC.min(k - p0);
            unsafe { pack_b::<T, NR>(b, p0, kc, j0, nc, bbuf) };
            let beta = if p0 == 0 { beta } else { T::one() };
            // Full panels of A are read in place; only the last partial one is copied, once per
            // slice rather than once per B panel.
            let edge_rows = m % MR;
            let edge = (edge_rows > 0)
                .then(|| unsafe { pack_a_edge::<T, MR>(a.from(m - edge_rows, p0), edge_rows, kc, abuf) });
            for (jc, bp) in bbuf.chunks_exact(NR * kc).take(nc.div_ceil(NR)).enumerate() {
                let cols = NR.min(nc - jc * NR);
                for i0 in (0..m).step_by(MR) {
                    let rows = MR.min(m - i0);
                    let ct = c.wrapping_offset(i0 as isize * crs + (j0 + jc * NR) as isize * ccs);
                    let ap = match edge {
                        Some(e) if rows < MR => e,
                        _ => a.from(i0, p0),
                    };
                    if rows == MR && cols == NR && ccs == 1 {
                        kernel(kc, ap, bp, ct, crs, beta);
                    } else {
                        let mut ab = [[T::zero(); NR]; MR];
                        kernel(kc, ap, bp, ab.as_mut_ptr() as *mut T, NR as isize, T::zero());
                        unsafe { store::<T, MR, NR>(&ab, ct, crs, ccs, rows, cols, beta) };
                    }
                }
            }
        }
    }
}

/// The f32 micro-kernel for AVX-512: 8 x 32, i.e. 16 zmm accumulators, two B loads and eight
/// broadcasts per step of p. (Left to the compiler, the portable loop is vectorised across the
/// wrong axis and spills.)
///
/// # Safety
/// The CPU has AVX-512F; `a` has 8 rows and `kc` columns in bounds, `b` holds 32 `kc` packed
/// values (asserted), and `c` points at an 8 x 32 tile with row stride `rs`, writable.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
#[inline]
unsafe fn micro_f32_avx512(kc: usize, a: Mat<f32>, b: &[f32], c: *mut f32, rs: isize, beta: f32) {
    use std::arch::x86_64::*;
    assert!(b.len() >= 32 * kc);
    let mut acc = [_mm512_setzero_ps(); 16];
    for p in 0..kc {
        // SAFETY: B in bounds by the assertion; the caller's A slice has 8 rows, kc columns.
        unsafe {
            let b0 = _mm512_loadu_ps(b.as_ptr().add(p * 32));
            let b1 = _mm512_loadu_ps(b.as_ptr().add(p * 32 + 16));
            for i in 0..8 {
                let ai = _mm512_set1_ps(a.at(i, p));
                acc[2 * i] = _mm512_fmadd_ps(ai, b0, acc[2 * i]);
                acc[2 * i + 1] = _mm512_fmadd_ps(ai, b1, acc[2 * i + 1]);
            }
        }
    }
    let vb = _mm512_set1_ps(beta);
    for i in 0..8 {
        // SAFETY: the caller's tile has 8 rows of 32 contiguous floats.
        unsafe {
            let ci = c.offset(i as isize * rs);
            for h in 0..2 {
                let mut v = acc[2 * i + h];
                if beta != 0.0 {
                    v = _mm512_fmadd_ps(vb, _mm512_loadu_ps(ci.add(16 * h)), v);
                }
                _mm512_storeu_ps(ci.add(16 * h), v);
            }
        }
    }
}

/// The f32 micro-kernel for AVX2 + FMA: 6 x 16, 12 ymm accumulators.
///
/// # Safety
/// The CPU has AVX2 and FMA; `a` has 6 rows and `kc` columns in bounds, `b` holds 16 `kc` packed
/// values (asserted), and `c` points at a 6 x 16 tile with row stride `rs`, writable.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
unsafe fn micro_f32_avx2(kc: usize, a: Mat<f32>, b: &[f32], c: *mut f32, rs: isize, beta: f32) {
    use std::arch::x86_64::*;
    assert!(b.len() >= 16 * kc);
    let mut acc = [_mm256_setzero_ps(); 12];
    for p in 0..kc {
        // SAFETY: B in bounds by the assertion; the caller's A slice has 6 rows, kc columns.
        unsafe {
            let b0 = _mm256_loadu_ps(b.as_ptr().add(p * 16));
            let b1 = _mm256_loadu_ps(b.as_ptr().add(p * 16 + 8));
            for i in 0..6 {
                let ai = _mm256_set1_ps(a.at(i, p));
                acc[2 * i] = _mm256_fmadd_ps(ai, b0, acc[2 * i]);
                acc[2 * i + 1] = _mm256_fmadd_ps(ai, b1, acc[2 * i + 1]);
            }
        }
    }
    let vb = _mm256_set1_ps(beta);
    for i in 0..6 {
        // SAFETY: the caller's tile has 6 rows of 16 contiguous floats.
        unsafe {
            let ci = c.offset(i as isize * rs);
            for h in 0..2 {
                let mut v = acc[2 * i + h];
                if beta != 0.0 {
                    v = _mm256_fmadd_ps(vb, _mm256_loadu_ps(ci.add(8 * h)), v);
                }
                _mm256_storeu_ps(ci.add(8 * h), v);
            }
        }
    }
}

/// `blocked` for f32 with the AVX-512 kernel, packing and stores compiled for AVX-512 too.
///
/// # Safety
/// The CPU has AVX-512F, and the arguments meet `blocked`'s contract with MR = 8, NR = 32.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
#[allow(clippy::too_many_arguments)]
unsafe fn blocked_f32_avx512(
    m: usize,
    n: usize,
    k: usize,
    a: Mat<f32>,
    b: Mat<f32>,
    beta: f32,
    c: *mut f32,
    crs: isize,
    ccs: isize,
    abuf: &mut [f32],
    bbuf: &mut [f32],
) {
    let kernel = |kc, a, b: &[f32], c, rs, beta| unsafe { micro_f32_avx512(kc, a, b, c, rs, beta) };
    unsafe { blocked::<f32, 8, 32>(kernel, m, n, k, a, b, beta, c, crs, ccs, abuf, bbuf) }
}

/// `blocked` for f32 with the AVX2 kernel.
///
/// # Safety
/// The CPU has AVX2 and FMA, and the arguments meet `blocked`'s contract with MR = 6, NR = 16.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[allow(clippy::too_many_arguments)]
unsafe fn blocked_f32_avx2(
    m: usize,
    n: usize,
    k: usize,
    a: Mat<f32>,
    b: Mat<f32>,
    beta: f32,
    c: *mut f32,
    crs: isize,
    ccs: isize,
    abuf: &mut [f32],
    bbuf: &mut [f32],
) {
    let kernel = |kc, a, b: &[f32], c, rs, beta| unsafe { micro_f32_avx2(kc, a, b, c, rs, beta) };
    unsafe { blocked::<f32, 6, 16>(kernel, m, n, k, a, b, beta, c, crs, ccs, abuf, bbuf) }
}

/// Which micro-kernel family a call uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Isa {
    /// f32 on AVX-512 (8 x 32 tiles).
    Avx512,
    /// f32 on AVX2 + FMA (6 x 16 tiles).
    Avx2,
    /// Plain Rust (4 x 8 tiles); always what f64 uses.
    Portable,
}

impl Isa {
    /// The fastest this CPU supports.
    pub fn best() -> Isa {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f") {
                return Isa::Avx512;
            }
            if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
                return Isa::Avx2;
            }
        }
        Isa::Portable
    }

    /// Whether this CPU can run it.
    pub fn available(self) -> bool {
        match self {
            Isa::Avx512 => Isa::best() == Isa::Avx512,
            Isa::Avx2 => matches!(Isa::best(), Isa::Avx512 | Isa::Avx2),
            Isa::Portable => true,
        }
    }
}

/// Size this thread's packing storage for the largest product of `T` now, so that its first
/// product allocates nothing (the workers of a training pool call it when they start).
pub fn reserve<T: Float>() {
    PACK.with(|pack| {
        let mut pack = pack.borrow_mut();
        let (astore, bstore) = &mut *pack;
        scratch::<T>(astore, 8 * KC, 8 * KC);
        scratch::<T>(bstore, NC * KC, NC * KC);
    });
}

/// c = a b + beta c (beta = 0: c is overwritten, not read). Panics on mismatched shapes.
pub fn gemm<T: Float>(a: &ArrayView2<T>, b: &ArrayView2<T>, beta: T, c: &mut ArrayViewMut2<T>) {
    gemm_with(Isa::best(), a, b, beta, c)
}

/// `gemm` with the kernel family chosen by the caller (tests and benchmarks compare them).
/// Panics if `isa` is not available on this CPU.
pub fn gemm_with<T: Float>(isa: Isa, a: &ArrayView2<T>, b: &ArrayView2<T>, beta: T, c: &mut ArrayViewMut2<T>) {
    assert!(isa.available(), "gemm: {isa:?} is not supported by this CPU");
    let (m, k) = a.dim();
    let n = b.ncols();
    assert!(
        b.nrows() == k && c.dim() == (m, n),
        "gemm: {m}x{k} times {}x{n} into {:?}",
        b.nrows(),
        c.dim()
    );
    if m == 0 || n == 0 {
        return;
    }
    if k == 0 {
        c.mapv_inplace(|v| if beta == T::zero() { T::zero() } else { beta * v });
        return;
    }
    let am = Mat {
        ptr: a.as_ptr(),
        rs: a.strides()[0],
        cs: a.strides()[1],
    };
    let bm = Mat {
        ptr: b.as_ptr(),
        rs: b.strides()[0],
        cs: b.strides()[1],
    };
    let (crs, ccs) = (c.strides()[0], c.strides()[1]);
    let cp = c.as_mut_ptr();
    // Packing storage for the largest tile any variant uses (MR <= 8, NR <= 32), either
    // orientation: one edge panel of A, a KC x NC block of B.
    let kc = KC.min(k);
    let blen = NC.min(m.max(n)).div_ceil(32) * 32 * kc;
    PACK.with(|pack| {
        let mut pack = pack.borrow_mut();
        let (astore, bstore) = &mut *pack;
        let abuf = scratch::<T>(astore, 8 * kc, 8 * KC);
        let bbuf = scratch::<T>(bstore, blen, NC * KC);
        // SAFETY: the views' pointers and strides address exactly their (checked) shapes; c is
        // borrowed uniquely; a T that is f32 is reinterpreted as f32; the CPU has the features
        // each kernel was compiled for.
        unsafe {
            #[cfg(target_arch = "x86_64")]
            if isa != Isa::Portable && std::any::TypeId::of::<T>() == std::any::TypeId::of::<f32>() {
                let (a32, b32, c32) = (am.cast::<f32>(), bm.cast::<f32>(), cp as *mut f32);
                let abuf = std::slice::from_raw_parts_mut(abuf.as_mut_ptr() as *mut f32, abuf.len());
                let bbuf = std::slice::from_raw_parts_mut(bbuf.as_mut_ptr() as *mut f32, bbuf.len());
                let beta = beta.to_f64() as f32;
                return match isa {
                    Isa::Avx512 => blocked_f32_avx512(m, n, k, a32, b32, beta, c32, crs, ccs, abuf, bbuf),
                    _ => blocked_f32_avx2(m, n, k, a32, b32, beta, c32, crs, ccs, abuf, bbuf),
                };
            }
            blocked::<T, 4, 8>(micro::<T, 4, 8>, m, n, k, am, bm, beta, cp, crs, ccs, abuf, bbuf)
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;
    use ndarray::Array2;
    use ndarray::linalg::general_mat_mul;

    fn rand(r: &mut Rng, m: usize, n: usize) -> Array2<f64> {
        Array2::from_shape_fn((m, n), |_| r.normal())
    }

    /// Against matrixmultiply on edge shapes (partial tiles, several KC / MC / NC blocks),
    /// transposed operands and every beta case.
    #[test]
    fn matches_matrixmultiply() {
        let mut r = Rng::new(11);
        for &(m, k, n) in &[
            (1, 1, 1),
            (5, 3, 7),
            (8, 32, 32),
            (9, 33, 31),
            (128, 256, 256),
            (130, 300, 520),
            (257, 17, 65),
            (128, 4, 256),
        ] {
            for (ta, tb) in [(false, false), (true, false), (false, true), (true, true)] {
                let a = if ta { rand(&mut r, k, m) } else { rand(&mut r, m, k) };
                let b = if tb { rand(&mut r, n, k) } else { rand(&mut r, k, n) };
                let av = if ta { a.t() } else { a.view() };
                let bv = if tb { b.t() } else { b.view() };
                for beta in [0.0, 1.0, -0.5] {
                    let c0 = rand(&mut r, m, n);
                    let mut ours = c0.clone();
                    let mut reference = c0.clone();
                    gemm(&av, &bv, beta, &mut ours.view_mut());
                    general_mat_mul(1.0, &av, &bv, beta, &mut reference);
                    let err = (&ours - &reference).iter().fold(0.0f64, |e, v| e.max(v.abs()));
                    assert!(err < 1e-11, "{m}x{k}x{n} ta {ta} tb {tb} beta {beta}: {err}");
                }
            }
        }
    }

    /// Every f32 kernel family this CPU runs, against matrixmultiply.
    #[test]
    fn f32_kernels_match_matrixmultiply() {
        let mut r = Rng::new(5);
        for &(m, k, n) in &[
            (8, 32, 32),
            (6, 16, 16),
            (128, 256, 256),
            (131, 300, 45),
            (7, 3, 70),
            (128, 256, 12),
            (128, 16, 6),
        ] {
            for (ta, tb) in [(false, false), (true, false), (false, true)] {
                let a = if ta { rand(&mut r, k, m) } else { rand(&mut r, m, k) }.mapv(|v| v as f32);
                let b = if tb { rand(&mut r, n, k) } else { rand(&mut r, k, n) }.mapv(|v| v as f32);
                let av = if ta { a.t() } else { a.view() };
                let bv = if tb { b.t() } else { b.view() };
                for beta in [0.0f32, 1.0, 0.25] {
                    let c0 = rand(&mut r, m, n).mapv(|v| v as f32);
                    let mut reference = c0.clone();
                    general_mat_mul(1.0, &av, &bv, beta, &mut reference);
                    for isa in [Isa::Avx512, Isa::Avx2, Isa::Portable] {
                        if !isa.available() {
                            continue;
                        }
                        let mut ours = c0.clone();
                        gemm_with(isa, &av, &bv, beta, &mut ours.view_mut());
                        // Both sum k products of unit normals in different orders: f32 rounding.
                        let tol = 1e-5 * (k as f32).sqrt() * 4.0;
                        let err = (&ours - &reference).iter().fold(0.0f32, |e, v| e.max(v.abs()));
                        assert!(err < tol, "{isa:?} {m}x{k}x{n} ta {ta} tb {tb} beta {beta}: {err}");
                    }
                }
            }
        }
    }

    /// beta = 0 overwrites without reading: NaN in C does not leak into the result.
    #[test]
    fn beta_zero_ignores_old_values() {
        let a = Array2::from_shape_fn((9, 5), |(i, j)| (i + j) as f32);
        let b = Array2::from_shape_fn((5, 40), |(i, j)| (i * j) as f32 * 0.1);
        let mut c = Array2::from_elem((9, 40), f32::NAN);
        gemm(&a.view(), &b.view(), 0.0, &mut c.view_mut());
        assert_eq!(c, a.dot(&b));
        // Into a transposed C as well.
        let mut ct = Array2::from_elem((40, 9), f32::NAN);
        gemm(&a.view(), &b.view(), 0.0, &mut ct.view_mut().reversed_axes());
        assert_eq!(ct.t(), a.dot(&b));
    }

    /// Empty products: no rows or no columns leave C as it is; an empty inner dimension makes C
    /// beta C (zeros for beta = 0, whatever C held).
    #[test]
    fn empty_products_scale_or_keep_c() {
        let c0 = Array2::from_shape_fn((3, 4), |(i, j)| (i * 4 + j) as f64 + 1.0);
        for beta in [0.0, 0.5, 2.0] {
            let (a, b) = (Array2::<f64>::zeros((3, 0)), Array2::<f64>::zeros((0, 4)));
            let mut c = c0.clone();
            gemm(&a.view(), &b.view(), beta, &mut c.view_mut());
            assert_eq!(c, &c0 * beta, "k = 0, beta {beta}");
            let mut nan = Array2::from_elem((3, 4), f64::NAN);
            gemm(&a.view(), &b.view(), 0.0, &mut nan.view_mut());
            assert_eq!(nan, Array2::<f64>::zeros((3, 4)), "k = 0, beta 0 does not read C");
        }
        let mut none = Array2::<f64>::zeros((0, 4));
        gemm(
            &Array2::zeros((0, 5)).view(),
            &Array2::ones((5, 4)).view(),
            1.0,
            &mut none.view_mut(),
        );
        let mut c = c0.clone();
        let mut no_cols = c.slice_mut(ndarray::s![.., ..0]);
        gemm(
            &Array2::ones((3, 5)).view(),
            &Array2::zeros((5, 0)).view(),
            0.0,
            &mut no_cols,
        );
        assert_eq!(c, c0);
    }

    /// `reserve` sizes a fresh thread's packing storage for the largest product of its float
    /// type at once, so that no product on the thread grows it afterwards.
    #[test]
    fn reserve_sizes_the_storage_for_the_largest_product() {
        fn check<T: Float>() {
            let lines = |elems: usize| (elems * std::mem::size_of::<T>()).div_ceil(64);
            let lens = || PACK.with(|p| (p.borrow().0.len(), p.borrow().1.len()));
            assert_eq!(lens(), (0, 0), "a fresh thread");
            reserve::<T>();
            assert_eq!(lens(), (lines(8 * KC), lines(NC * KC)));
            let (a, b) = (Array2::<T>::ones((300, 700)), Array2::<T>::ones((700, 600)));
            let mut c = Array2::<T>::zeros((300, 600));
            gemm(&a.view(), &b.view(), T::zero(), &mut c.view_mut());
            assert_eq!(lens(), (lines(8 * KC), lines(NC * KC)), "not grown by a large product");
        }
        std::thread::spawn(check::<f32>).join().unwrap();
        std::thread::spawn(check::<f64>).join().unwrap();
    }

    /// Each family is available exactly when the CPU has its features, `best` is the first
    /// available of AVX-512, AVX2, portable, and asking for one the CPU lacks panics.
    #[test]
    fn isa_availability_follows_the_cpu() {
        #[cfg(target_arch = "x86_64")]
        let (avx512, avx2) = (
            std::arch::is_x86_feature_detected!("avx512f"),
            std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma"),
        );
        #[cfg(not(target_arch = "x86_64"))]
        let (avx512, avx2) = (false, false);
        assert!(Isa::Portable.available());
        assert_eq!(Isa::Avx512.available(), avx512);
        assert_eq!(Isa::Avx2.available(), avx2 || avx512);
        let best = [Isa::Avx512, Isa::Avx2, Isa::Portable]
            .into_iter()
            .find(|i| i.available());
        assert_eq!(Some(Isa::best()), best);
        let (a, b) = (Array2::<f32>::ones((2, 3)), Array2::<f32>::ones((3, 2)));
        for isa in [Isa::Avx512, Isa::Avx2] {
            if !isa.available() {
                let mut c = Array2::zeros((2, 2));
                let call =
                    std::panic::AssertUnwindSafe(|| gemm_with(isa, &a.view(), &b.view(), 0.0, &mut c.view_mut()));
                assert!(std::panic::catch_unwind(call).is_err(), "{isa:?} refused");
            }
        }
    }

    /// The portable family in f32 is the plain loop: each element summed over k in order, a
    /// multiply then an add (no fused step), for k within one packed block. (The SIMD families
    /// fuse, so an f32 product sent to them instead would differ in its last bits.)
    #[test]
    fn portable_f32_is_the_plain_loop() {
        let mut r = Rng::new(21);
        let (m, k, n) = (13, 200, 37);
        let a = rand(&mut r, m, k).mapv(|v| v as f32);
        let b = rand(&mut r, k, n).mapv(|v| v as f32);
        let mut c = Array2::from_elem((m, n), f32::NAN);
        gemm_with(Isa::Portable, &a.view(), &b.view(), 0.0, &mut c.view_mut());
        let plain = Array2::from_shape_fn((m, n), |(i, j)| (0..k).fold(0.0f32, |s, p| s + a[[i, p]] * b[[p, j]]));
        assert_eq!(c, plain);
        if Isa::Avx2.available() {
            gemm_with(Isa::Avx2, &a.view(), &b.view(), 0.0, &mut c.view_mut());
            assert_ne!(c, plain, "the fused family rounds differently somewhere");
        }
    }

    /// A narrow C is computed transposed (C^T = B^T A^T) and a wide one in place: the same
    /// products summed in the same order, so the two give the same bits.
    #[test]
    fn orientation_does_not_change_the_bits() {
        let mut r = Rng::new(8);
        for &(m, k, n) in &[(128, 256, 12), (128, 16, 6), (64, 300, 3)] {
            let a = rand(&mut r, m, k).mapv(|v| v as f32);
            let b = rand(&mut r, k, n).mapv(|v| v as f32);
            for beta in [0.0f32, 1.0] {
                let c0 = rand(&mut r, m, n).mapv(|v| v as f32);
                for isa in [Isa::Avx512, Isa::Avx2, Isa::Portable] {
                    if !isa.available() {
                        continue;
                    }
                    // On the SIMD tiles n < NR: transposed inside; the explicit transpose has
                    // n >= NR columns and is not.
                    let mut narrow = c0.clone();
                    gemm_with(isa, &a.view(), &b.view(), beta, &mut narrow.view_mut());
                    let mut wide = c0.t().to_owned();
                    gemm_with(isa, &b.t(), &a.t(), beta, &mut wide.view_mut());
                    assert_eq!(narrow, wide.t(), "{isa:?} {m}x{k}x{n} beta {beta}");
                }
            }
        }
    }
}
