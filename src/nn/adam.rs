//! Adam with PyTorch semantics (Kingma and Ba 2015, bias-corrected):
//!   m <- b1 m + (1 - b1) g;  v <- b2 v + (1 - b2) g^2;
//!   theta <- theta - lr * (m / (1 - b1^t)) / (sqrt(v / (1 - b2^t)) + eps).
//! `reset_every_step` zeroes m, v and t before each step, reproducing the official VAE code,
//! which builds a fresh optimiser inside every training call: the step is then exactly
//! -lr * g / (|g| + eps), a sign-SGD (specs/algorithms.md 2.5).

use crate::error::{Error, Result};
use crate::float::Float;
use crate::nn::param::Module;
use ndarray::Array2;
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(bound = "")]
pub struct Adam<T: Float> {
    pub lr: f64,
    pub beta1: f64,
    pub beta2: f64,
    pub eps: f64,
    pub reset_every_step: bool,
    t: u64,
    m: Vec<Array2<T>>,
    v: Vec<Array2<T>>,
}

impl<T: Float> Adam<T> {
    pub fn new(lr: f64) -> Result<Self> {
        Self::with(lr, 0.9, 0.999, 1e-8, false)
    }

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

    // Subnormal moments are set to zero where that cannot change a weight. Why: weights whose
    // gradient is zero on most batches (behind ReLU units that rarely fire) see m decay by beta1
    // per step through the subnormal range, and v by beta2 into it; arithmetic on subnormals takes
    // a microcode assist on x86, about 75x slower per element. In a Hard Move 8 PDQN run half of
    // the hidden layers' m were subnormal and Adam took a third of the run's time.

    /// Below what v is set to zero: `T::MIN_POSITIVE` when that leaves every step unchanged, else
    /// 0 (no flush). A subnormal v adds at most sqrt(MIN_POSITIVE / (1 - beta2^t)) to a
    /// denominator of at least eps; while that is under a quarter of eps's rounding unit in `T`,
    /// the sum rounds to what v = 0 gives.
    fn v_flush(&self, bc2: f64) -> f64 {
        let min = T::MIN_POSITIVE.to_f64();
        // eps's rounding unit in T is at least eps * EPSILON / 2.
        let negligible = 0.125 * self.eps * T::EPSILON.to_f64();
        if (min / bc2).sqrt() < negligible { min } else { 0.0 }
    }

    /// The smallest |w| whose subnormal m is set to zero. A subnormal m moves w by at most
    /// lr / (1 - beta1^t) * MIN_POSITIVE / eps; from this |w| on, that is under a quarter of w's
    /// rounding unit (at least |w| * EPSILON / 2), so w - step rounds back to w, as for m = 0.
    fn m_flush_floor(&self, bc1: f64) -> f64 {
        let max_step = self.lr / bc1 * T::MIN_POSITIVE.to_f64() / self.eps;
        8.0 * max_step / T::EPSILON.to_f64()
    }

    /// Apply one update from the module's accumulated gradients (the gradients are left as they are).
    pub fn step<M: Module<T>>(&mut self, module: &mut M) {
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
        let step_size = T::from_f64(self.lr / bc1);
        let inv_sqrt_bc2 = T::from_f64(1.0 / bc2.sqrt());
        let eps = T::from_f64(self.eps);
        let v_flush = T::from_f64(self.v_flush(bc2));
        let w_floor = T::from_f64(self.m_flush_floor(bc1));
        let min = T::MIN_POSITIVE;
        let mut i = 0;
        let (ms, vs) = (&mut self.m, &mut self.v);
        module.visit_mut(&mut |p| {
            // Plain slices (every tensor is one contiguous block) so the loop vectorises.
            let w = p.value.as_slice_memory_order_mut().expect("parameters are contiguous");
            let g = p.grad.as_slice_memory_order().expect("gradients are contiguous");
            let m = ms[i].as_slice_memory_order_mut().expect("moments are contiguous");
            let v = vs[i].as_slice_memory_order_mut().expect("moments are contiguous");
            assert!(g.len() == w.len() && m.len() == w.len() && v.len() == w.len());
            for j in 0..w.len() {
                let gj = g[j];
                let mj = b1 * m[j] + c1 * gj;
                m[j] = if mj.abs() < min && w[j].abs() >= w_floor {
                    T::zero()
                } else {
                    mj
                };
                let vj = b2 * v[j] + c2 * gj * gj;
                v[j] = if vj < v_flush { T::zero() } else { vj };
                w[j] -= step_size * m[j] / (v[j].sqrt() * inv_sqrt_bc2 + eps);
            }
            i += 1;
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nn::param::Param;
    use crate::rng::Rng;
    use ndarray::Array2;

    struct One(Param<f32>);
    impl Module<f32> for One {
        fn visit(&self, f: &mut dyn FnMut(&Param<f32>)) {
            f(&self.0)
        }
        fn visit_mut(&mut self, f: &mut dyn FnMut(&mut Param<f32>)) {
            f(&mut self.0)
        }
        fn visit_pair(&mut self, o: &Self, f: &mut dyn FnMut(&mut Param<f32>, &Param<f32>)) {
            f(&mut self.0, &o.0)
        }
    }

    /// Adam in f32 as the header states it, with no flushing: (w, m, v) after step t.
    fn reference_step(opt: &Adam<f32>, t: u64, (w, m, v): (f32, f32, f32), g: f32) -> (f32, f32, f32) {
        let (b1, b2) = (opt.beta1 as f32, opt.beta2 as f32);
        let m = b1 * m + (1.0 - b1) * g;
        let v = b2 * v + (1.0 - b2) * g * g;
        let step = (opt.lr / (1.0 - opt.beta1.powi(t as i32))) as f32;
        let inv = (1.0 / (1.0 - opt.beta2.powi(t as i32)).sqrt()) as f32;
        (w - step * m / (v.sqrt() * inv + opt.eps as f32), m, v)
    }

    /// One step from given moments, at t = 1 (the largest bias corrections) and late: weights take
    /// exactly the unflushed step; subnormal moments become 0, except m where |w| is tiny.
    #[test]
    fn flushing_subnormal_moments_leaves_the_step_unchanged() {
        let sub = f32::MIN_POSITIVE / 3.0;
        let w0 = [0.5f32, -1e-3, 0.0, 2.0, 0.0];
        let m0 = [1e-6f32, -3e-39, sub, 1e-3, 0.0];
        let v0 = [sub, sub, sub, 1e-6, 0.0];
        let g = [0.0f32, 0.0, 0.0, 1e-2, 1e-22];
        for t0 in [0u64, 20_000] {
            let mut opt = Adam::<f32>::new(1e-3).unwrap();
            let mut p = One(Param::new("p", Array2::from_shape_vec((1, 5), w0.to_vec()).unwrap()));
            opt.step(&mut p); // sizes the moments
            opt.t = t0;
            opt.m[0].assign(&Array2::from_shape_vec((1, 5), m0.to_vec()).unwrap());
            opt.v[0].assign(&Array2::from_shape_vec((1, 5), v0.to_vec()).unwrap());
            p.0.value.assign(&Array2::from_shape_vec((1, 5), w0.to_vec()).unwrap());
            p.0.grad.assign(&Array2::from_shape_vec((1, 5), g.to_vec()).unwrap());
            opt.step(&mut p);
            for j in 0..5 {
                let (w, m, v) = reference_step(&opt, t0 + 1, (w0[j], m0[j], v0[j]), g[j]);
                let (ow, om, ov) = (p.0.value[[0, j]], opt.m[0][[0, j]], opt.v[0][[0, j]]);
                assert_eq!(ow.to_bits(), w.to_bits(), "t0 {t0}: weight {j}");
                let m_flushed = m != 0.0 && m.abs() < f32::MIN_POSITIVE && w0[j] != 0.0;
                assert_eq!(om, if m_flushed { 0.0 } else { m }, "t0 {t0}: m {j} ({m:e})");
                let v_flushed = v != 0.0 && v < f32::MIN_POSITIVE;
                assert_eq!(ov, if v_flushed { 0.0 } else { v }, "t0 {t0}: v {j} ({v:e})");
            }
            // The cases the test is about did occur: m kept beside w = 0, m and v flushed.
            assert!(opt.m[0][[0, 2]] != 0.0 && opt.m[0][[0, 1]] == 0.0 && opt.v[0][[0, 0]] == 0.0);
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
        let mut p = One(Param::new("p", Array2::from_shape_vec((1, n), init.clone()).unwrap()));
        let mut reference: Vec<(f32, f32, f32)> = init.iter().map(|&w| (w, 0.0, 0.0)).collect();
        let (mut flushed_m, mut flushed_v) = (0, 0);
        for t in 1..=30_000u64 {
            for j in 0..n {
                // Weight j fires with probability 2^-(j % 12): from every step to every 2048th.
                let fires = rng.uniform() < 0.5f64.powi((j % 12) as i32);
                p.0.grad[[0, j]] = if fires { (rng.normal() * 1e-2) as f32 } else { 0.0 };
            }
            opt.step(&mut p);
            for (j, r) in reference.iter_mut().enumerate() {
                let (w, m, v) = reference_step(&opt, t, *r, p.0.grad[[0, j]]);
                *r = (w, m, v);
                assert_eq!(p.0.value[[0, j]].to_bits(), w.to_bits(), "step {t}, weight {j}");
                flushed_m += usize::from(m != 0.0 && m.abs() < f32::MIN_POSITIVE && opt.m[0][[0, j]] == 0.0);
                flushed_v += usize::from(v != 0.0 && v < f32::MIN_POSITIVE && opt.v[0][[0, j]] == 0.0);
            }
        }
        assert!(
            flushed_m > 1000 && flushed_v > 1000,
            "m flushed {flushed_m} times, v {flushed_v}"
        );
    }

    /// With an eps so small that a subnormal moment could reach the step, nothing is flushed.
    #[test]
    fn no_flush_when_a_subnormal_moment_could_reach_the_step() {
        let usual = Adam::<f32>::new(1e-3).unwrap();
        assert_eq!(usual.v_flush(1.0 - 0.999), f32::MIN_POSITIVE as f64);
        assert!(usual.m_flush_floor(0.1) < 1e-22);
        let mut opt = Adam::<f32>::with(1e-3, 0.9, 0.999, 1e-40, false).unwrap();
        assert_eq!(opt.v_flush(1.0), 0.0);
        let mut p = One(Param::new("p", Array2::from_elem((1, 1), 1.0f32)));
        opt.step(&mut p);
        opt.m[0].fill(f32::MIN_POSITIVE / 4.0);
        opt.v[0].fill(f32::MIN_POSITIVE / 4.0);
        p.0.grad.fill(0.0);
        opt.step(&mut p);
        assert!(
            opt.m[0][[0, 0]] > 0.0 && opt.v[0][[0, 0]] > 0.0,
            "subnormal moments are kept when they matter"
        );
    }
}
