//! Adam with PyTorch semantics (Kingma and Ba 2015, bias-corrected):
//!   m <- b1 m + (1 - b1) g;  v <- b2 v + (1 - b2) g^2;
//!   theta <- theta - lr * (m / (1 - b1^t)) / (sqrt(v / (1 - b2^t)) + eps).
//! `reset_every_step` zeroes m, v and t before each step, reproducing the official VAE code,
//! which builds a fresh optimiser inside every training call: the step is then exactly
//! -lr * g / (|g| + eps), a sign-SGD (algorithms spec 2.5).
//!
//! One departure from the plain f32 arithmetic: no subnormal is stored. A moment or weight that
//! would be subnormal is 0, and so is a gradient term, (1 - b1) g or (1 - b2) g^2, that would be.
//! Arithmetic on subnormals takes a microcode assist on x86, about 75x slower per element
//! (benches/adam.rs), and training produces them:
//! - weights whose gradient is zero on most batches (behind ReLU units that rarely fire) see m
//!   decay by b1 per step through the subnormal range, and v by b2 into it. In a Hard Move 8 PDQN
//!   run half the hidden layers' m were subnormal and Adam took a third of the time.
//! - under weight decay (HHQN's critic) such weights shrink geometrically, with gradients wd w,
//!   through the subnormal range, and every product with them takes the assist: a Platform HHQN
//!   run had a quarter of its critic's hidden weights subnormal and ran several times slower
//!   than the seeds before it. `step_with_weight_decay` takes them to 0 (see there).
//!
//! Each flush moves a value by under MIN_POSITIVE (1.2e-38 in f32). At the usual eps (1e-8) a
//! flushed moment changes no step: a subnormal v adds under 1e-19 to a denominator of at least
//! eps, and a subnormal m moves w by under 1.2e-30 lr / (1 - b1^t), which rounds away unless
//! |w| < 1e-23. Runs without such weights are bit-identical to the plain update (tests below,
//! and docs/performance.md).

use super::error::{NnError as Error, Result};
use crate::float::Float;
use crate::nn::par;
use crate::nn::param::Module;
use ndarray::Array2;
use serde::{Deserialize, Serialize};

/// Adam (PyTorch's form), with the CODE's option of a state reset before every step.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(bound = "")]
pub struct Adam<T: Float> {
    /// Learning rate.
    pub lr: f64,
    /// First-moment decay.
    pub beta1: f64,
    /// Second-moment decay.
    pub beta2: f64,
    /// Denominator epsilon.
    pub eps: f64,
    /// Reset the moments and step count before every step (the CODE's representation optimiser).
    pub reset_every_step: bool,
    t: u64,
    m: Vec<Array2<T>>,
    v: Vec<Array2<T>>,
}

impl<T: Float> Adam<T> {
    /// PyTorch's defaults (0.9, 0.999, 1e-8) at learning rate `lr`.
    pub fn new(lr: f64) -> Result<Self> {
        Self::with(lr, 0.9, 0.999, 1e-8, false)
    }

    /// Every hyperparameter given; a typed error for one that cannot be used.
    pub fn with(lr: f64, beta1: f64, beta2: f64, eps: f64, reset_every_step: bool) -> Result<Self> {
        if !(lr.is_finite() && lr > 0.0) {
            return Err(Error::config(
                "adam.lr",
                format!("must be positive and finite, got {lr}"),
            ));
        }
        for (name, b) in [("adam.beta1", beta1), ("adam.beta2", beta2)] {
            if !(0.0..1.0).contains(&b) {
                return Err(Error::config(name, format!("must lie in [0, 1), got {b}")));
            }
        }
        if !(eps.is_finite() && eps > 0.0) {
            return Err(Error::config("adam.eps", format!("must be positive, got {eps}")));
        }
        Ok(Adam {
            lr,
            beta1,
            beta2,
            eps,
            reset_every_step,
            t: 0,
            m: Vec::new(),
            v: Vec::new(),
        })
    }

    /// Steps taken since the last reset.
    pub fn steps(&self) -> u64 {
        self.t
    }

    /// Apply one update from the module's accumulated gradients (the gradients are left as they are).
    pub fn step<M: Module<T>>(&mut self, module: &mut M) {
        self.step_inner::<M, false>(module, 0.0)
    }

    /// PyTorch's `Adam(weight_decay = wd)`: the step of `step` on the gradient g + wd w (the
    /// module's gradients are left as they are).
    ///
    /// A weight below `weight_floor(wd)` (MIN_POSITIVE / (lr (1 - b1) wd): 3.9e-31 at lr 1e-3,
    /// wd 3e-4 in f32) is stored as 0. A weight that no batch reaches has only the decay term
    /// as its gradient and shrinks towards 0; below the floor its step, lr (1 - b1) wd w at the
    /// eps-dominated denominator, is subnormal, so it stalls there, oscillating, instead (a
    /// Platform HHQN critic held 10k of its 136k weights between 1e-34 and 1e-32), and its
    /// products with small backward deltas are subnormal: that run spent most of its time on
    /// them (docs/performance.md, "Subnormals"). Zero is where the decay takes it; a live
    /// weight moves by steps of about lr and all but never lands that close to 0.
    pub fn step_with_weight_decay<M: Module<T>>(&mut self, module: &mut M, wd: f64) {
        if wd > 0.0 {
            self.step_inner::<M, true>(module, wd)
        } else {
            self.step_inner::<M, false>(module, 0.0)
        }
    }

    /// The magnitude below which `step_with_weight_decay(_, wd)` stores a weight as 0: where
    /// the decay's own step, lr (1 - b1) wd w, is subnormal (never below MIN_POSITIVE). A
    /// soft-updated target of a network trained so uses the same floor
    /// (`soft_update_with_floor`).
    pub fn weight_floor(&self, wd: f64) -> T {
        let min = T::MIN_POSITIVE;
        if wd > 0.0 {
            (min / T::from_f64(self.lr * (1.0 - self.beta1) * wd)).max(min)
        } else {
            min
        }
    }

    fn step_inner<M: Module<T>, const DECAY: bool>(&mut self, module: &mut M, wd: f64) {
        if self.m.is_empty() {
            module.visit(&mut |p| {
                self.m.push(Array2::zeros(p.value.raw_dim()));
                self.v.push(Array2::zeros(p.value.raw_dim()));
            });
        }
        if self.reset_every_step {
            self.t = 0;
            self.m.iter_mut().for_each(|a| a.fill(T::zero()));
            self.v.iter_mut().for_each(|a| a.fill(T::zero()));
        }
        self.t += 1;
        let (b1, b2) = (T::from_f64(self.beta1), T::from_f64(self.beta2));
        let (c1, c2) = (T::one() - b1, T::one() - b2);
        let bc1 = 1.0 - self.beta1.powi(self.t as i32);
        let bc2 = 1.0 - self.beta2.powi(self.t as i32);
        let min = T::MIN_POSITIVE;
        let k = Coefs {
            b1,
            b2,
            c1,
            c2,
            step_size: T::from_f64(self.lr / bc1),
            inv_sqrt_bc2: T::from_f64(1.0 / bc2.sqrt()),
            eps: T::from_f64(self.eps),
            // Below these, (1 - beta1) g and (1 - beta2) g^2 would be subnormal.
            g_min: min / c1,
            g_min_sq: (min / c2).sqrt(),
            wd: T::from_f64(wd),
            w_min: self.weight_floor(wd),
        };
        let mut i = 0;
        let (ms, vs) = (&mut self.m, &mut self.v);
        module.visit_mut(&mut |p| {
            // Plain slices (every tensor is one contiguous block) so the loop vectorises.
            let w = p.value.as_slice_memory_order_mut().expect("parameters are contiguous");
            let g = p.grad.as_slice_memory_order().expect("gradients are contiguous");
            let m = ms[i].as_slice_memory_order_mut().expect("moments are contiguous");
            let v = vs[i].as_slice_memory_order_mut().expect("moments are contiguous");
            // Elementwise: split over the caller's rayon pool (if any) with the same bits.
            par::for_ranges((w, g, m, v), &|(w, g, m, v)| update::<T, DECAY>(w, g, m, v, k));
            i += 1;
        });
    }
}

/// One step's constants.
#[derive(Clone, Copy)]
struct Coefs<T> {
    b1: T,
    b2: T,
    c1: T,
    c2: T,
    step_size: T,
    inv_sqrt_bc2: T,
    eps: T,
    g_min: T,
    g_min_sq: T,
    /// Weight decay (DECAY only) and the magnitude below which a weight is stored as 0.
    wd: T,
    w_min: T,
}

/// The step over one tensor, compiled for the widest vectors the CPU has (AVX-512 or AVX2; no
/// FMA, so the rounding is the portable build's). A function of its own: its slices cannot
/// alias each other or the constants, so the loop vectorises (inside the visiting closure it
/// ran scalar, 7x slower).
fn update<T: Float, const DECAY: bool>(w: &mut [T], g: &[T], m: &mut [T], v: &mut [T], k: Coefs<T>) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU supports the features the function was compiled for.
            return unsafe { update_avx512::<T, DECAY>(w, g, m, v, k) };
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: as above.
            return unsafe { update_avx2::<T, DECAY>(w, g, m, v, k) };
        }
    }
    update_body::<T, DECAY>(w, g, m, v, k)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn update_avx512<T: Float, const DECAY: bool>(w: &mut [T], g: &[T], m: &mut [T], v: &mut [T], k: Coefs<T>) {
    update_body::<T, DECAY>(w, g, m, v, k)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn update_avx2<T: Float, const DECAY: bool>(w: &mut [T], g: &[T], m: &mut [T], v: &mut [T], k: Coefs<T>) {
    update_body::<T, DECAY>(w, g, m, v, k)
}

#[inline(always)]
fn update_body<T: Float, const DECAY: bool>(w: &mut [T], g: &[T], m: &mut [T], v: &mut [T], k: Coefs<T>) {
    assert!(g.len() == w.len() && m.len() == w.len() && v.len() == w.len());
    for (((w, &g), m), v) in w.iter_mut().zip(g).zip(m.iter_mut()).zip(v.iter_mut()) {
        let g = if DECAY { g + k.wd * *w } else { g };
        // Selects, not branches, so the loop stays vectorised.
        let g = if g.abs() < k.g_min { T::zero() } else { g };
        let g2 = if g.abs() < k.g_min_sq { T::zero() } else { k.c2 * g * g };
        *m = (k.b1 * *m + k.c1 * g).flush_subnormal();
        *v = (k.b2 * *v + g2).flush_subnormal();
        let w_new = *w - k.step_size * *m / (v.sqrt() * k.inv_sqrt_bc2 + k.eps);
        *w = if w_new.abs() < k.w_min { T::zero() } else { w_new };
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nn::param::Param;
    use crate::rng::Rng;
    use ndarray::Array2;

    /// Adam in f32 as the header states it, with no flushing: (w, m, v) after step t.
    fn reference_step(opt: &Adam<f32>, t: u64, (w, m, v): (f32, f32, f32), g: f32) -> (f32, f32, f32) {
        let (b1, b2) = (opt.beta1 as f32, opt.beta2 as f32);
        let m = b1 * m + (1.0 - b1) * g;
        let v = b2 * v + (1.0 - b2) * g * g;
        let step = (opt.lr / (1.0 - opt.beta1.powi(t as i32))) as f32;
        let inv = (1.0 / (1.0 - opt.beta2.powi(t as i32)).sqrt()) as f32;
        (w - step * m / (v.sqrt() * inv + opt.eps as f32), m, v)
    }

    /// Every hyperparameter out of range is refused with its name; the edges that are
    /// usable (beta 0, a tiny eps) are accepted.
    #[test]
    fn bad_hyperparameters_are_refused_by_name() {
        let bad = [
            (0.0, 0.9, 0.999, 1e-8, "adam.lr"),
            (f64::NAN, 0.9, 0.999, 1e-8, "adam.lr"),
            (1e-3, 1.0, 0.999, 1e-8, "adam.beta1"),
            (1e-3, 0.9, -0.1, 1e-8, "adam.beta2"),
            (1e-3, 0.9, 0.999, 0.0, "adam.eps"),
            (1e-3, 0.9, 0.999, -1e-8, "adam.eps"),
            (1e-3, 0.9, 0.999, f64::INFINITY, "adam.eps"),
            (1e-3, 0.9, 0.999, f64::NAN, "adam.eps"),
        ];
        for (lr, b1, b2, eps, key) in bad {
            let e = Adam::<f32>::with(lr, b1, b2, eps, false).unwrap_err().to_string();
            assert!(e.contains(key), "lr {lr} betas {b1} {b2} eps {eps}: {e}");
        }
        assert!(Adam::<f32>::with(1e-3, 0.0, 0.0, 1e-300, true).is_ok());
    }

    /// One step from subnormal moments, at t = 1 (the largest bias corrections) and late: weights
    /// take exactly the unflushed step; the moments that would be subnormal are 0.
    #[test]
    fn subnormal_moments_are_zero_and_the_step_unchanged() {
        let sub = f32::MIN_POSITIVE / 3.0;
        let w0 = [0.5f32, -1e-3, 0.25, 2.0, 1.0];
        let m0 = [1e-6f32, -3e-39, sub, 1e-3, 0.0];
        let v0 = [sub, sub, sub, 1e-6, 0.0];
        let g = [0.0f32, 0.0, 0.0, 1e-2, 1e-22];
        for t0 in [0u64, 20_000] {
            let mut opt = Adam::<f32>::new(1e-3).unwrap();
            let mut p = Param::new("p", Array2::from_shape_vec((1, 5), w0.to_vec()).unwrap());
            opt.step(&mut p); // sizes the moments
            opt.t = t0;
            opt.m[0].assign(&Array2::from_shape_vec((1, 5), m0.to_vec()).unwrap());
            opt.v[0].assign(&Array2::from_shape_vec((1, 5), v0.to_vec()).unwrap());
            p.value.assign(&Array2::from_shape_vec((1, 5), w0.to_vec()).unwrap());
            p.grad.assign(&Array2::from_shape_vec((1, 5), g.to_vec()).unwrap());
            opt.step(&mut p);
            for j in 0..5 {
                let (w, m, v) = reference_step(&opt, t0 + 1, (w0[j], m0[j], v0[j]), g[j]);
                let (ow, om, ov) = (p.value[[0, j]], opt.m[0][[0, j]], opt.v[0][[0, j]]);
                assert_eq!(ow.to_bits(), w.to_bits(), "t0 {t0}: weight {j}");
                let flushed = |x: f32| if x.abs() < f32::MIN_POSITIVE { 0.0 } else { x };
                assert_eq!(om, flushed(m), "t0 {t0}: m {j} ({m:e})");
                assert_eq!(ov, flushed(v), "t0 {t0}: v {j} ({v:e})");
            }
            // The cases the test is about did occur: subnormal m and v, and a tiny gradient
            // whose square underflows.
            let (_, m1, v1) = reference_step(&opt, t0 + 1, (w0[1], m0[1], v0[1]), 0.0);
            assert!(m1 != 0.0 && m1.abs() < f32::MIN_POSITIVE && v1 != 0.0 && v1 < f32::MIN_POSITIVE);
            assert!(opt.m[0][[0, 4]] > 0.0 && opt.v[0][[0, 4]] == 0.0);
        }
    }

    /// Sparse gradients (a weight's gradient is zero on most steps, as behind a ReLU unit that
    /// rarely fires) drive m and v through the subnormal range (beta2 = 0.99, so that v gets there
    /// within the test); over 30000 steps the weights stay bit-identical to unflushed Adam.
    #[test]
    fn sparse_gradients_give_the_unflushed_weights() {
        let n = 64;
        let mut rng = Rng::new(7);
        let mut opt = Adam::<f32>::with(1e-3, 0.9, 0.99, 1e-8, false).unwrap();
        let init: Vec<f32> = (0..n).map(|_| rng.normal() as f32 * 0.1).collect();
        let mut p = Param::new("p", Array2::from_shape_vec((1, n), init.clone()).unwrap());
        let mut reference: Vec<(f32, f32, f32)> = init.iter().map(|&w| (w, 0.0, 0.0)).collect();
        let (mut flushed_m, mut flushed_v) = (0, 0);
        for t in 1..=30_000u64 {
            for j in 0..n {
                // Weight j fires with probability 2^-(j % 12): from every step to every 2048th.
                let fires = rng.uniform() < 0.5f64.powi((j % 12) as i32);
                p.grad[[0, j]] = if fires { (rng.normal() * 1e-2) as f32 } else { 0.0 };
            }
            opt.step(&mut p);
            for (j, r) in reference.iter_mut().enumerate() {
                let (w, m, v) = reference_step(&opt, t, *r, p.grad[[0, j]]);
                *r = (w, m, v);
                assert_eq!(p.value[[0, j]].to_bits(), w.to_bits(), "step {t}, weight {j}");
                flushed_m += usize::from(m != 0.0 && m.abs() < f32::MIN_POSITIVE && opt.m[0][[0, j]] == 0.0);
                flushed_v += usize::from(v != 0.0 && v < f32::MIN_POSITIVE && opt.v[0][[0, j]] == 0.0);
            }
        }
        assert!(
            flushed_m > 1000 && flushed_v > 1000,
            "m flushed {flushed_m} times, v {flushed_v}"
        );
    }

    /// A gradient term that would be subnormal adds nothing, even to a moment just above
    /// MIN_POSITIVE, where a subnormal addend would still change its bits: (1 - b1) g for m,
    /// (1 - b2) g^2 for v, each zeroed exactly where it falls below MIN_POSITIVE.
    #[test]
    fn subnormal_gradient_terms_add_nothing_to_moments_near_the_smallest_normal() {
        let (b1, b2) = (0.9f32, 0.999f32);
        let min = f32::MIN_POSITIVE;
        let moments = |g0: f32, g1: f32| {
            let mut opt = Adam::<f32>::with(1e-3, 0.9, 0.999, 1e-8, false).unwrap();
            let mut p = Param::new("p", Array2::from_elem((1, 1), 1.0f32));
            p.grad[[0, 0]] = g0;
            opt.step(&mut p);
            let first = (opt.m[0][[0, 0]], opt.v[0][[0, 0]]);
            p.grad[[0, 0]] = g1;
            opt.step(&mut p);
            (first, (opt.m[0][[0, 0]], opt.v[0][[0, 0]]))
        };
        // m: m1 = 0.1 * 2e-37 = 2e-38; (1 - b1) * 5e-38 = 5e-39 is subnormal, so m2 = b1 m1.
        let ((m1, _), (m2, _)) = moments(2e-37, 5e-38);
        assert!(m1 > min && m1 < 2.0 * min, "{m1}");
        assert_eq!(m2.to_bits(), (b1 * m1).to_bits());
        // Just above the edge the term is normal and counts.
        let ((m1, _), (m2, _)) = moments(2e-37, 1.2e-37);
        assert!((1.0 - b1) * 1.2e-37 >= min);
        assert_eq!(m2.to_bits(), (b1 * m1 + (1.0 - b1) * 1.2e-37f32).to_bits());
        // v: v1 = 0.001 * (4e-18)^2 = 1.6e-38; 0.001 * (1e-19)^2 = 1e-41 is subnormal, so v2 = b2 v1.
        let ((_, v1), (_, v2)) = moments(4e-18, 1e-19);
        assert!(v1 > min && v1 < 2.0 * min, "{v1}");
        assert_eq!(v2.to_bits(), (b2 * v1).to_bits());
        let ((_, v1), (_, v2)) = moments(4e-18, 4e-18);
        assert_eq!(v2.to_bits(), (b2 * v1 + (1.0 - b2) * 4e-18f32 * 4e-18f32).to_bits());
    }

    /// Under weight decay a weight that no batch reaches gets only g = wd * w and shrinks towards
    /// zero: unflushed, it and its moments pass through the subnormal range; here none of them
    /// is ever stored subnormal. (The weight stops near 1e-34 where wd * w falls below what m can
    /// hold as a normal number.)
    #[test]
    fn weight_decay_on_a_dead_weight_leaves_no_subnormal() {
        let wd = 3e-4f32;
        let mut opt = Adam::<f32>::new(1e-3).unwrap();
        let mut p = Param::new("p", Array2::from_elem((1, 4), 0.0f32));
        p.value
            .assign(&Array2::from_shape_vec((1, 4), vec![0.3, -0.05, 1e-3, 2.0]).unwrap());
        let mut reference: Vec<(f32, f32, f32)> = p.value.iter().map(|&w| (w, 0.0, 0.0)).collect();
        let is_sub = |x: f32| x != 0.0 && x.abs() < f32::MIN_POSITIVE;
        let mut reference_subnormals = 0;
        for t in 1..=60_000u64 {
            let w_now: Vec<f32> = p.value.iter().copied().collect();
            for (j, &w) in w_now.iter().enumerate() {
                p.grad[[0, j]] = wd * w;
            }
            opt.step(&mut p);
            for r in reference.iter_mut() {
                *r = reference_step(&opt, t, *r, wd * r.0);
                reference_subnormals += usize::from(is_sub(r.0) || is_sub(r.1) || is_sub(r.2));
            }
            for j in 0..4 {
                let (w, m, v) = (p.value[[0, j]], opt.m[0][[0, j]], opt.v[0][[0, j]]);
                assert!(
                    !is_sub(w) && !is_sub(m) && !is_sub(v),
                    "step {t}, element {j}: {w:e} {m:e} {v:e}"
                );
            }
        }
        assert!(
            reference_subnormals > 1000,
            "unflushed Adam met {reference_subnormals} subnormals"
        );
        assert!(p.value.iter().all(|&w| w.abs() < 1e-30), "{:?}", p.value);
    }

    /// `step_with_weight_decay` is `step` on g + wd w, bit for bit, for weights that batches
    /// reach. A weight no batch reaches decays to exactly 0 and its soft-updated target follows,
    /// where `step` on g + wd w leaves it stalled just above 0, at magnitudes whose products
    /// with small deltas are subnormal.
    #[test]
    fn weight_decay_takes_unreached_weights_to_zero_and_leaves_the_rest_as_step_on_g_plus_wd_w() {
        let (n, dead) = (64, 4);
        let wd = 3e-4;
        let mut rng = Rng::new(11);
        let init: Vec<f32> = (0..n + dead).map(|_| rng.normal() as f32 * 0.05).collect();
        let mut p = Param::new("p", Array2::from_shape_vec((1, n + dead), init).unwrap());
        let (mut reference, mut target) = (p.clone(), p.clone());
        let mut opt = Adam::<f32>::new(1e-3).unwrap();
        let mut ref_opt = opt.clone();
        let floor = opt.weight_floor(wd);
        assert!(floor > 1e-31 && floor < 1e-30, "{floor:e}");
        for t in 1..=20_000u64 {
            for j in 0..n + dead {
                let g = if j < n { (rng.normal() * 1e-2) as f32 } else { 0.0 };
                p.grad[[0, j]] = g;
                reference.grad[[0, j]] = g + wd as f32 * reference.value[[0, j]];
            }
            opt.step_with_weight_decay(&mut p, wd);
            ref_opt.step(&mut reference);
            crate::nn::soft_update_with_floor(&mut target, &p, 0.005, floor);
            for j in 0..n {
                assert_eq!(
                    p.value[[0, j]].to_bits(),
                    reference.value[[0, j]].to_bits(),
                    "step {t}, weight {j}"
                );
            }
            // Nothing is stored between 0 and the floor, so no subnormal either.
            assert!(
                p.value
                    .iter()
                    .chain(target.value.iter())
                    .all(|&w| w == 0.0 || w.abs() >= floor),
                "step {t}"
            );
        }
        for j in n..n + dead {
            let stalled = reference.value[[0, j]].abs();
            assert!(stalled > 0.0 && stalled < floor, "weight {j}: {stalled:e}");
            assert_eq!(p.value[[0, j]], 0.0, "weight {j}");
            assert_eq!(target.value[[0, j]], 0.0, "target of weight {j}");
        }
    }

    /// Inside pools of 2 and 3 threads a large tensor's step is split into element ranges
    /// (`nn::par`); the weights and moments keep the one-thread bits, with and without decay.
    #[test]
    fn split_steps_give_the_one_thread_bits() {
        let run = |threads: usize| {
            let mut rng = Rng::new(12);
            let n = 3 * par::MIN_ELEMENTS + 37;
            let init: Vec<f32> = (0..n).map(|_| rng.normal() as f32 * 0.05).collect();
            let mut p = Param::new("p", Array2::from_shape_vec((1, n), init).unwrap());
            let mut opt = Adam::<f32>::new(1e-3).unwrap();
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            for t in 0..5 {
                p.grad.mapv_inplace(|_| (rng.normal() * 1e-2) as f32);
                pool.install(|| {
                    assert_eq!(par::threads(), threads);
                    if t % 2 == 0 {
                        opt.step(&mut p)
                    } else {
                        opt.step_with_weight_decay(&mut p, 3e-4)
                    }
                });
            }
            (p.value, opt.m, opt.v)
        };
        let one = run(1);
        for threads in [2, 3] {
            assert!(run(threads) == one, "{threads} threads");
        }
    }
}
