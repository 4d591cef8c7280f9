//! Data parallelism for the batch-parallel work of a training call, over the rayon pool the
//! caller runs in (`ThreadPool::install`); outside any pool everything runs on the calling
//! thread, exactly as before.
//!
//! Every split here leaves each output element's arithmetic unchanged: a product is cut into
//! blocks of its output (rows or columns of C), each block summing over the whole inner
//! dimension in the same order as the undivided product; Adam is cut into ranges of elements.
//! So the bits do not depend on the thread count, nor on which thread runs which block.

use ndarray::{ArrayViewMut2, Axis};

/// Below this many multiply-adds a block is not worth a thread: a `rayon::join` costs about a
/// microsecond when the other worker is awake, and 2^16 multiply-adds take one to two.
pub const MIN_MULADDS: usize = 1 << 16;

/// Below this many elements per block Adam's pass (memory-bound, ~1 ns per element) stays on
/// one thread.
pub const MIN_ELEMENTS: usize = 1 << 13;

/// A pool of `threads` workers for [`install`], each with its f32 packing storage sized when
/// it starts (`gemm::reserve`), so a worker's first block allocates nothing either.
pub fn pool(threads: usize) -> Result<rayon::ThreadPool, rayon::ThreadPoolBuildError> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .thread_name(|i| format!("hyar-train-{i}"))
        .start_handler(|_| super::gemm::reserve::<f32>())
        .build()
}

/// `f` on `pool`, with the pool's other workers kept awake until it returns: each spins on the
/// pool's queues, taking the blocks `f`'s splits offer as soon as they appear. Left to rayon, a
/// worker sleeps after about 30 µs without work, and the serial stretches between a training
/// call's products are longer than that, so most splits would first wait for a futex wake-up
/// (measured: 1.4x on 2 threads against 1.7x kept awake). Nothing is allocated.
pub fn install<R: Send>(pool: &rayon::ThreadPool, f: impl FnOnce() -> R + Send) -> R {
    use std::sync::atomic::{AtomicBool, Ordering};
    pool.install(|| {
        let done = AtomicBool::new(false);
        let home = rayon::current_thread_index();
        let helpers = rayon::current_num_threads() - 1;
        // Set when `f` returns or unwinds: a panic in `f` must stop the spinners too, or the
        // join would wait for them for ever instead of passing the panic on.
        struct Done<'a>(&'a AtomicBool);
        impl Drop for Done<'_> {
            fn drop(&mut self) {
                self.0.store(true, Ordering::Release);
            }
        }
        let (r, ()) = rayon::join(
            || {
                let _done = Done(&done);
                f()
            },
            || keep_busy(&done, home, helpers),
        );
        r
    })
}

/// `helpers` spinners (one per stolen job), each taking pool work until `done`. One that runs
/// on `home`, the thread running `f` (which pops it while waiting inside one of `f`'s joins),
/// returns at once: spinning there would never let `f` finish.
fn keep_busy(done: &std::sync::atomic::AtomicBool, home: Option<usize>, helpers: usize) {
    use std::sync::atomic::Ordering;
    match helpers {
        0 => {}
        1 => {
            if rayon::current_thread_index() == home {
                return;
            }
            while !done.load(Ordering::Acquire) {
                if rayon::yield_now() != Some(rayon::Yield::Executed) {
                    spin();
                }
            }
        }
        n => {
            rayon::join(|| keep_busy(done, home, 1), || keep_busy(done, home, n - 1));
        }
    }
}

/// Threads available to split over: the size of the rayon pool the caller runs in, or 1 when it
/// runs in none (so code outside a pool, the grid's workers included, never fans out).
pub fn threads() -> usize {
    if rayon::current_thread_index().is_some() {
        rayon::current_num_threads()
    } else {
        1
    }
}

/// `a` and `b` side by side on the caller's pool when it has more than one thread, else `a` then
/// `b` on the calling thread (never on rayon's global pool). For work on disjoint state, such as
/// TD3's twin critics, whose results are then the same either way; each side's own products
/// still split over whatever worker is free.
pub fn join<RA: Send, RB: Send>(a: impl FnOnce() -> RA + Send, b: impl FnOnce() -> RB + Send) -> (RA, RB) {
    if threads() > 1 {
        rayon::join(a, b)
    } else {
        let ra = a();
        (ra, b())
    }
}

/// How many blocks `work` units split into: at most one per thread, each at least `min` units,
/// and no more than `len / align` so every block holds at least one aligned piece.
pub fn blocks(work: usize, min: usize, len: usize, align: usize) -> usize {
    threads().min(work / min.max(1)).min(len / align.max(1)).max(1)
}

/// Cut `c` along `axis` into `blocks` pieces (cut points at multiples of `align` where the length
/// allows) and run `f(offset, piece)` for each, in parallel by recursive `rayon::join` (which
/// allocates nothing). One block runs `f(0, c)` on the calling thread.
pub fn for_blocks<T, F>(c: ArrayViewMut2<'_, T>, axis: Axis, blocks: usize, align: usize, f: &F)
where
    T: Send,
    F: Fn(usize, ArrayViewMut2<'_, T>) + Sync,
{
    split(c, 0, axis, blocks, align, f)
}

fn split<T, F>(c: ArrayViewMut2<'_, T>, offset: usize, axis: Axis, blocks: usize, align: usize, f: &F)
where
    T: Send,
    F: Fn(usize, ArrayViewMut2<'_, T>) + Sync,
{
    let len = c.len_of(axis);
    let cut = cut_point(len, blocks, align);
    if blocks <= 1 || cut == 0 || cut >= len {
        return f(offset, c);
    }
    let left = blocks / 2;
    let (a, b) = c.split_at(axis, cut);
    rayon::join(
        || split(a, offset, axis, left, align, f),
        || split(b, offset + cut, axis, blocks - left, align, f),
    );
}

/// Where to cut `len` for `blocks` blocks, the left part taking `blocks / 2` of them: the even
/// share rounded to a multiple of `align` (or not rounded, if that leaves a side empty).
fn cut_point(len: usize, blocks: usize, align: usize) -> usize {
    let even = len * (blocks / 2) / blocks.max(1);
    let aligned = (even + align / 2) / align.max(1) * align.max(1);
    if aligned > 0 && aligned < len { aligned } else { even }
}

/// Equal-length slices walked element by element together (some written, some read), which
/// [`for_ranges`] cuts at the same points.
pub trait Slices: Send + Sized {
    /// Their common length.
    fn elements(&self) -> usize;
    /// The parts before and after element `cut` of every slice.
    fn split_at(self, cut: usize) -> (Self, Self);
}

impl<T: Send> Slices for &mut [T] {
    fn elements(&self) -> usize {
        self.len()
    }
    fn split_at(self, cut: usize) -> (Self, Self) {
        self.split_at_mut(cut)
    }
}

impl<T: Send + Sync> Slices for (&mut [T], &[T]) {
    fn elements(&self) -> usize {
        assert_eq!(self.0.len(), self.1.len(), "equal-length slices");
        self.0.len()
    }
    fn split_at(self, cut: usize) -> (Self, Self) {
        let ((a0, a1), (b0, b1)) = (self.0.split_at_mut(cut), self.1.split_at(cut));
        ((a0, b0), (a1, b1))
    }
}

impl<T: Send + Sync> Slices for (&mut [T], &[T], &mut [T], &mut [T]) {
    fn elements(&self) -> usize {
        let n = self.0.len();
        assert!(
            self.1.len() == n && self.2.len() == n && self.3.len() == n,
            "equal-length slices"
        );
        n
    }
    fn split_at(self, cut: usize) -> (Self, Self) {
        let (w, g, m, v) = self;
        let ((w0, w1), (g0, g1)) = (w.split_at_mut(cut), g.split_at(cut));
        let ((m0, m1), (v0, v1)) = (m.split_at_mut(cut), v.split_at_mut(cut));
        ((w0, g0, m0, v0), (w1, g1, m1, v1))
    }
}

/// Run `f` on disjoint element ranges of `parts`, one per thread of the caller's pool and each
/// at least [`MIN_ELEMENTS`] long (so one, on the calling thread, outside a pool or for short
/// slices); cut points at multiples of 16 elements (a 64-byte line of f32).
pub fn for_ranges<P: Slices>(parts: P, f: &(impl Fn(P) + Sync)) {
    let len = parts.elements();
    ranges(parts, blocks(len, MIN_ELEMENTS, len, 16), f)
}

fn ranges<P: Slices>(parts: P, blocks: usize, f: &(impl Fn(P) + Sync)) {
    let len = parts.elements();
    let cut = cut_point(len, blocks, 16);
    if blocks <= 1 || cut == 0 || cut >= len {
        return f(parts);
    }
    let left = blocks / 2;
    let (a, b) = parts.split_at(cut);
    rayon::join(|| ranges(a, left, f), || ranges(b, blocks - left, f));
}

/// Cut the columns of `c` and the matching elements of `v` (one per column) into `blocks`
/// pieces (cut points at multiples of 16 columns) and run `f(first column, c piece, v piece)`
/// for each, in parallel.
pub fn for_column_blocks<T, F>(c: ArrayViewMut2<'_, T>, v: &mut [T], blocks: usize, f: &F)
where
    T: Send,
    F: Fn(usize, ArrayViewMut2<'_, T>, &mut [T]) + Sync,
{
    column_split(c, v, 0, blocks, f)
}

fn column_split<T, F>(c: ArrayViewMut2<'_, T>, v: &mut [T], offset: usize, blocks: usize, f: &F)
where
    T: Send,
    F: Fn(usize, ArrayViewMut2<'_, T>, &mut [T]) + Sync,
{
    let len = c.ncols();
    assert_eq!(v.len(), len, "one element of v per column");
    let cut = cut_point(len, blocks, 16);
    if blocks <= 1 || cut == 0 || cut >= len {
        return f(offset, c, v);
    }
    let left = blocks / 2;
    let (c0, c1) = c.split_at(Axis(1), cut);
    let (v0, v1) = v.split_at_mut(cut);
    rayon::join(
        || column_split(c0, v0, offset, left, f),
        || column_split(c1, v1, offset + cut, blocks - left, f),
    );
}

/// A spinner's pause between polls of an empty queue (counted in tests, to see it spin).
#[inline(always)]
fn spin() {
    #[cfg(test)]
    SPINS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    std::hint::spin_loop();
}

/// Pauses of every spinner so far (tests only).
#[cfg(test)]
static SPINS: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::Array2;

    /// `install` returns f's value with every helper stopped, and a panic in f reaches the
    /// caller (the spinners stop) instead of hanging.
    #[test]
    fn install_returns_and_passes_a_panic_on() {
        let pool = pool(3).unwrap();
        assert_eq!(install(&pool, || threads() * 7), 21);
        let caught = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            install(&pool, || -> usize { panic!("in the update") })
        }));
        assert!(caught.is_err());
        assert_eq!(install(&pool, || 5), 5, "the pool still works");
    }

    /// Whether `cond` holds within 10 s, polled every millisecond (a broken pool shows as false,
    /// not as a hang).
    fn within_10_s(cond: impl Fn() -> bool) -> bool {
        let start = std::time::Instant::now();
        while !cond() {
            if start.elapsed().as_secs() >= 10 {
                return false;
            }
            std::thread::sleep(std::time::Duration::from_millis(1));
        }
        true
    }

    /// While `f` runs, `install` keeps the pool's other worker awake, polling the queues and
    /// pausing between empty polls, instead of letting it fall asleep; `f` here waits (at most
    /// 10 s) until some spinner has paused. (Other tests' spinners count too: with spinning
    /// broken, none does.) A spinner that never stopped would hang `install`.
    #[test]
    fn install_keeps_the_other_worker_spinning_while_f_runs() {
        use std::sync::atomic::Ordering::Relaxed;
        let pool = pool(2).unwrap();
        let before = SPINS.load(Relaxed);
        let spun = install(&pool, || within_10_s(|| SPINS.load(Relaxed) > before));
        assert!(spun, "no spinner paused while f ran");
    }

    /// Outside a pool `join` runs `a` then `b` on the calling thread (never on rayon's global
    /// pool); inside one of two threads both run, side by side, and return their values.
    #[test]
    fn join_runs_in_order_outside_a_pool_and_both_inside() {
        use std::sync::Mutex;
        let order = Mutex::new(Vec::new());
        let caller = std::thread::current().id();
        let (a, b) = join(
            || {
                order
                    .lock()
                    .unwrap()
                    .push(("a", std::thread::current().id(), rayon::current_thread_index()));
                1
            },
            || {
                order
                    .lock()
                    .unwrap()
                    .push(("b", std::thread::current().id(), rayon::current_thread_index()));
                2
            },
        );
        assert_eq!((a, b), (1, 2));
        assert_eq!(*order.lock().unwrap(), vec![("a", caller, None), ("b", caller, None)]);
        let pool = pool(2).unwrap();
        let (a, b) = install(&pool, || join(|| threads() * 3, || threads() * 5));
        assert_eq!((a, b), (6, 10));
        // Inside the pool side by side: each side waits (at most 10 s) for the other to start.
        use std::sync::atomic::{AtomicBool, Ordering::SeqCst};
        let started = [AtomicBool::new(false), AtomicBool::new(false)];
        let meet = |me: usize| {
            started[me].store(true, SeqCst);
            within_10_s(|| started[1 - me].load(SeqCst))
        };
        assert_eq!(
            install(&pool, || join(|| meet(0), || meet(1))),
            (true, true),
            "side by side"
        );
    }

    #[test]
    fn cut_points_are_aligned_inside_and_fall_back_to_even() {
        assert_eq!(cut_point(256, 2, 32), 128);
        assert_eq!(cut_point(128, 3, 24), 48);
        assert_eq!(cut_point(130, 2, 24), 72);
        // The left part's share for four and five blocks (two of them), unaligned.
        assert_eq!(cut_point(100, 4, 1), 50);
        assert_eq!(cut_point(100, 5, 1), 40);
        // Too short to align: the even share.
        assert_eq!(cut_point(20, 2, 24), 10);
        // Rounding up to the whole length would leave the right side empty: the even share.
        assert_eq!(cut_point(16, 2, 16), 8);
    }

    /// At most one block per thread, each at least `min` units of work and one aligned piece of
    /// the length, and one outside a pool.
    #[test]
    fn block_counts_are_bounded_by_threads_work_and_length() {
        assert_eq!(blocks(1000, 100, 1000, 1), 1, "outside a pool");
        pool(4).unwrap().install(|| {
            assert_eq!(blocks(1000, 100, 1000, 1), 4, "one per thread");
            assert_eq!(blocks(250, 100, 1000, 1), 2, "at least min units each");
            assert_eq!(blocks(1000, 100, 48, 16), 3, "at least one aligned piece each");
            assert_eq!(blocks(10, 100, 10, 1), 1, "too little work for two");
        });
    }

    /// The pieces a split hands out, as sorted (offset, length) pairs.
    fn pieces(record: std::sync::Mutex<Vec<(usize, usize)>>) -> Vec<(usize, usize)> {
        let mut p = record.into_inner().unwrap();
        p.sort();
        p
    }

    /// `for_blocks` cuts into exactly the pieces `cut_point` places, none empty, on either axis:
    /// a split that ran whole, or cut in more or fewer pieces, would still cover every element.
    #[test]
    fn blocks_are_cut_where_cut_point_says() {
        use std::sync::Mutex;
        for (len, blocks, align, expected) in [
            (100, 4, 1, &[(0, 25), (25, 25), (50, 25), (75, 25)][..]),
            (70, 3, 8, &[(0, 24), (24, 24), (48, 22)][..]),
            (16, 2, 16, &[(0, 8), (8, 8)][..]),
            (1, 2, 8, &[(0, 1)][..]),
            (40, 1, 8, &[(0, 40)][..]),
        ] {
            for axis in [Axis(0), Axis(1)] {
                let shape = if axis == Axis(0) { (len, 3) } else { (3, len) };
                let mut c = Array2::<u8>::zeros(shape);
                let record = Mutex::new(Vec::new());
                for_blocks(c.view_mut(), axis, blocks, align, &|off, piece| {
                    record.lock().unwrap().push((off, piece.len_of(axis)));
                });
                assert_eq!(pieces(record), expected, "{len} in {blocks} along {axis:?}");
            }
        }
    }

    /// `for_ranges` cuts every slice of a tuple at the same points, one range per thread of at
    /// least `MIN_ELEMENTS` elements, at multiples of 16; whole outside a pool or when short.
    #[test]
    fn ranges_cut_every_slice_alike_per_thread() {
        use std::sync::Mutex;
        let n = 3 * MIN_ELEMENTS + 5;
        let split = [(0, 8192), (8192, 8192), (16384, 8197)];
        let index: Vec<f32> = (0..n).map(|i| i as f32).collect();
        // Each range writes its own offset and length into every element of the written slices.
        let run = |len: usize| {
            let (mut w, mut m, mut v) = (vec![-1.0f32; len], vec![-1.0f32; len], vec![-1.0f32; len]);
            let record = Mutex::new(Vec::new());
            let parts = (&mut w[..], &index[..len], &mut m[..], &mut v[..]);
            for_ranges(parts, &|(w, g, m, v): (&mut [f32], &[f32], &mut [f32], &mut [f32])| {
                let off = g.first().map_or(0, |&g| g as usize);
                record.lock().unwrap().push((off, w.len()));
                w.copy_from_slice(g);
                m.fill(off as f32);
                v.fill(w.len() as f32);
            });
            let p = pieces(record);
            for &(off, l) in &p {
                for i in off..off + l {
                    assert_eq!((w[i], m[i], v[i]), (i as f32, off as f32, l as f32), "element {i}");
                }
            }
            p
        };
        assert_eq!(run(n), [(0, n)], "outside a pool");
        pool(3).unwrap().install(|| {
            assert_eq!(run(n), split);
            assert_eq!(run(MIN_ELEMENTS), [(0, MIN_ELEMENTS)], "too short for two");
            // One slice, and one written beside one read.
            let record = Mutex::new(Vec::new());
            let mut g = vec![0u32; n];
            let base = g.as_ptr() as usize;
            for_ranges(&mut g[..], &|g: &mut [u32]| {
                let off = (g.as_ptr() as usize - base) / std::mem::size_of::<u32>();
                record.lock().unwrap().push((off, g.len()));
                g.iter_mut().for_each(|x| *x += 1);
            });
            assert_eq!(pieces(record), split);
            assert!(g.iter().all(|&x| x == 1));
            let (record, mut t) = (Mutex::new(Vec::new()), vec![0.0f32; n]);
            for_ranges((&mut t[..], &index[..]), &|(t, o): (&mut [f32], &[f32])| {
                record.lock().unwrap().push((o[0] as usize, t.len()));
                t.copy_from_slice(o);
            });
            assert_eq!(pieces(record), split);
            assert_eq!(t, index);
        });
    }

    /// `ranges` asked for more blocks than its slices can share (counts `for_ranges` never asks
    /// for, since it gives each block at least `MIN_ELEMENTS`) runs them whole, in one call: a
    /// cut at 0 would hand out an empty piece.
    #[test]
    fn ranges_too_short_to_cut_run_whole() {
        use std::sync::Mutex;
        for (len, blocks) in [(0, 2), (1, 2), (1, 3)] {
            let mut v = vec![0u32; len];
            let calls = Mutex::new(Vec::new());
            ranges(&mut v[..], blocks, &|p: &mut [u32]| calls.lock().unwrap().push(p.len()));
            assert_eq!(calls.into_inner().unwrap(), [len], "{len} in {blocks}");
        }
    }

    /// `for_column_blocks` hands each piece of columns its own elements of `v` and its first
    /// column, cut at multiples of 16 columns.
    #[test]
    fn column_blocks_carry_their_elements_of_v() {
        use std::sync::Mutex;
        for (len, blocks, expected) in [
            (70, 3, &[(0, 16), (16, 32), (48, 22)][..]),
            (64, 4, &[(0, 16), (16, 16), (32, 16), (48, 16)][..]),
            (1, 2, &[(0, 1)][..]),
        ] {
            let mut c = Array2::<u32>::zeros((3, len));
            let mut v: Vec<u32> = (0..len as u32).collect();
            let record = Mutex::new(Vec::new());
            for_column_blocks(c.view_mut(), &mut v, blocks, &|off, mut c, v| {
                record.lock().unwrap().push((off, c.ncols()));
                assert_eq!(v.len(), c.ncols());
                for (j, x) in v.iter_mut().enumerate() {
                    assert_eq!(*x as usize, off + j, "v's element of column {}", off + j);
                    c.column_mut(j).fill(*x + 1);
                    *x = 0;
                }
            });
            assert_eq!(pieces(record), expected, "{len} columns in {blocks}");
            assert!(v.iter().all(|&x| x == 0));
            for ((_, j), &x) in c.indexed_iter() {
                assert_eq!(x as usize, j + 1);
            }
        }
    }

    /// Every element is visited exactly once, with its own offset, for any block count and
    /// on either axis, inside a pool of three threads.
    #[test]
    fn blocks_cover_every_element_once() {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(3).build().unwrap();
        pool.install(|| {
            assert_eq!(threads(), 3);
            for axis in [Axis(0), Axis(1)] {
                for blocks in 1..=5 {
                    let mut c = Array2::<u32>::zeros((37, 70));
                    for_blocks(c.view_mut(), axis, blocks, 8, &|off, mut piece| {
                        for ((i, j), x) in piece.indexed_iter_mut() {
                            let (gi, gj) = if axis == Axis(0) { (i + off, j) } else { (i, j + off) };
                            *x += (gi * 100 + gj) as u32 + 1;
                        }
                    });
                    for ((i, j), &x) in c.indexed_iter() {
                        assert_eq!(x, (i * 100 + j) as u32 + 1, "{axis:?} {blocks} at ({i}, {j})");
                    }
                }
            }
        });
        assert_eq!(threads(), 1, "outside a pool");
    }
}
