//! Ring replay buffer of latent transitions for HyAR (algorithms spec 5): preallocated
//! arrays, `ptr` / `len`, uniform sampling with replacement into a reusable batch.

use crate::error::{Error, Result};
use crate::float::Float;
use crate::rng::Rng;
use ndarray::{Array1, Array2, ArrayView1};
use serde::{Deserialize, Serialize};

/// Sizes of one stored transition.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct LatentDims {
    /// Observation width.
    pub state: usize,
    /// Stored parameter width (HyAR: X, zero-padded; the baselines: their own layout).
    pub param: usize,
    /// Width of the stored e (HyAR: d1; the baselines: their discrete outputs).
    pub embed: usize,
    /// Width of the stored z (HyAR: d2; the baselines: their parameter outputs).
    pub latent: usize,
}

/// `dst` <- `src` as f32, zero-padded (or cut) to `len`; reallocates only when `len` changes,
/// so an agent converting each env step's f64 vectors for storage allocates nothing.
fn fill_f32(dst: &mut Array1<f32>, src: &[f64], len: usize) {
    if dst.len() != len {
        *dst = Array1::zeros(len);
    }
    for (i, d) in dst.iter_mut().enumerate() {
        *d = src.get(i).map_or(0.0, |&v| v as f32);
    }
}

/// An env step's f64 vectors as f32 rows, kept between steps for storing transitions.
#[derive(Clone, Debug, Default)]
pub struct StoreRows {
    /// s.
    pub s: Array1<f32>,
    /// s'.
    pub s_next: Array1<f32>,
    /// The executed parameters, zero-padded.
    pub x: Array1<f32>,
}

impl StoreRows {
    /// s, s' and the parameters `x` zero-padded to `x_dim`, as f32 (sized once, then reused).
    pub fn fill(&mut self, s: &[f64], s_next: &[f64], x: &[f64], x_dim: usize) {
        fill_f32(&mut self.s, s, s.len());
        fill_f32(&mut self.s_next, s_next, s_next.len());
        fill_f32(&mut self.x, x, x_dim);
    }
}

/// One transition: s, executed (k, x_k), the actor-space latents (e, z_a) it came from,
/// r, s', and whether s' is terminal.
#[derive(Clone, Copy, Debug)]
pub struct LatentTransition<'a, T> {
    /// s.
    pub s: ArrayView1<'a, T>,
    /// The executed discrete action.
    pub k: usize,
    /// Its executed parameters (zero-padded).
    pub x: ArrayView1<'a, T>,
    /// The actor-space embedding part the action came from.
    pub e: ArrayView1<'a, T>,
    /// The actor-space latent part.
    pub z: ArrayView1<'a, T>,
    /// The reward.
    pub r: T,
    /// s'.
    pub s_next: ArrayView1<'a, T>,
    /// No bootstrapping through s'.
    pub terminal: bool,
}

/// A sampled minibatch (arrays reused across calls).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(bound = "")]
pub struct LatentBatch<T: Float> {
    /// B x state.
    pub s: Array2<T>,
    /// B discrete actions.
    pub k: Vec<usize>,
    /// B x param.
    pub x: Array2<T>,
    /// B x embed.
    pub e: Array2<T>,
    /// B x latent.
    pub z: Array2<T>,
    /// B x 1
    pub r: Array2<T>,
    /// B x state.
    pub s_next: Array2<T>,
    /// s' - s
    pub delta: Array2<T>,
    /// B x 1, 1 - terminal
    pub not_done: Array2<T>,
}

impl<T: Float> LatentBatch<T> {
    /// `n` zero rows of the given widths.
    pub fn zeros(n: usize, d: LatentDims) -> Self {
        LatentBatch {
            s: Array2::zeros((n, d.state)),
            k: vec![0; n],
            x: Array2::zeros((n, d.param)),
            e: Array2::zeros((n, d.embed)),
            z: Array2::zeros((n, d.latent)),
            r: Array2::zeros((n, 1)),
            s_next: Array2::zeros((n, d.state)),
            delta: Array2::zeros((n, d.state)),
            not_done: Array2::zeros((n, 1)),
        }
    }

    /// B, the number of rows.
    pub fn len(&self) -> usize {
        self.k.len()
    }

    /// Row `n` of self <- row `i` of `src`.
    pub fn copy_row_from(&mut self, n: usize, src: &LatentBatch<T>, i: usize) {
        // Row slices of owned row-major arrays: plain memcpys, no per-row view set-up.
        fn copy<T: Float>(dst: &mut Array2<T>, n: usize, src: &Array2<T>, i: usize) {
            let w = dst.ncols();
            debug_assert_eq!(w, src.ncols());
            let d = dst.as_slice_mut().expect("batch arrays are row-major");
            let s = src.as_slice().expect("batch arrays are row-major");
            d[n * w..(n + 1) * w].copy_from_slice(&s[i * w..(i + 1) * w]);
        }
        copy(&mut self.s, n, &src.s, i);
        self.k[n] = src.k[i];
        copy(&mut self.x, n, &src.x, i);
        copy(&mut self.e, n, &src.e, i);
        copy(&mut self.z, n, &src.z, i);
        copy(&mut self.r, n, &src.r, i);
        copy(&mut self.s_next, n, &src.s_next, i);
        copy(&mut self.delta, n, &src.delta, i);
        copy(&mut self.not_done, n, &src.not_done, i);
    }
    /// No rows.
    pub fn is_empty(&self) -> bool {
        self.k.is_empty()
    }
}

/// A ring buffer of preallocated rows. It serialises only its filled rows, so a checkpoint of
/// a large, mostly empty buffer stays small.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(bound = "", into = "ReplaySnapshot<T>", try_from = "ReplaySnapshot<T>")]
pub struct LatentReplay<T: Float> {
    dims: LatentDims,
    capacity: usize,
    ptr: usize,
    len: usize,
    data: LatentBatch<T>,
}

#[derive(Serialize, Deserialize)]
#[serde(bound = "")]
struct ReplaySnapshot<T: Float> {
    dims: LatentDims,
    capacity: usize,
    ptr: usize,
    len: usize,
    data: LatentBatch<T>,
}

impl<T: Float> From<LatentReplay<T>> for ReplaySnapshot<T> {
    fn from(r: LatentReplay<T>) -> Self {
        let mut data = LatentBatch::zeros(r.len, r.dims);
        for i in 0..r.len {
            data.copy_row_from(i, &r.data, i);
        }
        ReplaySnapshot {
            dims: r.dims,
            capacity: r.capacity,
            ptr: r.ptr,
            len: r.len,
            data,
        }
    }
}

impl<T: Float> TryFrom<ReplaySnapshot<T>> for LatentReplay<T> {
    type Error = Error;
    fn try_from(s: ReplaySnapshot<T>) -> Result<Self> {
        if s.len > s.capacity || s.ptr >= s.capacity.max(1) || s.data.len() != s.len {
            return Err(Error::config("replay", "inconsistent snapshot"));
        }
        let mut r = LatentReplay::new(s.capacity, s.dims)?;
        for i in 0..s.len {
            r.data.copy_row_from(i, &s.data, i);
        }
        r.ptr = s.ptr;
        r.len = s.len;
        Ok(r)
    }
}

impl<T: Float> LatentReplay<T> {
    /// An empty buffer of `capacity` preallocated rows.
    pub fn new(capacity: usize, dims: LatentDims) -> Result<Self> {
        if capacity == 0 {
            return Err(Error::config("replay.capacity", "must be at least 1"));
        }
        Ok(LatentReplay {
            dims,
            capacity,
            ptr: 0,
            len: 0,
            data: LatentBatch::zeros(capacity, dims),
        })
    }

    /// Transitions stored (at most the capacity).
    pub fn len(&self) -> usize {
        self.len
    }
    /// Nothing stored yet.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
    /// The widths of a stored transition.
    pub fn dims(&self) -> LatentDims {
        self.dims
    }

    /// Store `t`, overwriting the oldest transition once full; a shape error if a width differs.
    pub fn push(&mut self, t: LatentTransition<T>) -> Result<()> {
        let d = self.dims;
        let lens = [t.s.len(), t.x.len(), t.e.len(), t.z.len(), t.s_next.len()];
        if lens != [d.state, d.param, d.embed, d.latent, d.state] {
            return Err(Error::shape(
                "replay.push",
                format!(
                    "s {}, x {}, e {}, z {}, s' {}",
                    d.state, d.param, d.embed, d.latent, d.state
                ),
                format!("{lens:?}"),
            ));
        }
        let i = self.ptr;
        let b = &mut self.data;
        b.s.row_mut(i).assign(&t.s);
        b.k[i] = t.k;
        b.x.row_mut(i).assign(&t.x);
        b.e.row_mut(i).assign(&t.e);
        b.z.row_mut(i).assign(&t.z);
        b.r[[i, 0]] = t.r;
        b.s_next.row_mut(i).assign(&t.s_next);
        let mut dl = b.delta.row_mut(i);
        dl.assign(&t.s_next);
        dl -= &t.s;
        b.not_done[[i, 0]] = if t.terminal { T::zero() } else { T::one() };
        self.ptr = (self.ptr + 1) % self.capacity;
        self.len = (self.len + 1).min(self.capacity);
        Ok(())
    }

    /// Fill `out` (its length fixes the batch size) with uniformly drawn stored transitions.
    pub fn sample(&self, rng: &mut Rng, out: &mut LatentBatch<T>) -> Result<()> {
        if self.len == 0 {
            return Err(Error::config("replay.sample", "the buffer is empty"));
        }
        for n in 0..out.len() {
            let i = rng.below(self.len);
            out.copy_row_from(n, &self.data, i);
        }
        Ok(())
    }
}
