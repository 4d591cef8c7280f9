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
                m[j] = b1 * m[j] + c1 * gj;
                v[j] = b2 * v[j] + c2 * gj * gj;
                w[j] -= step_size * m[j] / (v[j].sqrt() * inv_sqrt_bc2 + eps);
            }
            i += 1;
        });
    }
}
