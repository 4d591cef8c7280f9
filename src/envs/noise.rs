//! An env's random stream, with the spec's noise-free mode (section 8): every normal draw
//! returns its mean and every uniform its midpoint, so only geometry decides.

use crate::rng::Rng;
use serde::{Deserialize, Serialize};

/// An env's random stream, or none in noise-free mode.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Noise {
    rng: Rng,
    noise_free: bool,
}

impl Noise {
    /// A stream seeded by `seed` (unused when `noise_free`).
    pub fn new(seed: u64, noise_free: bool) -> Self {
        Noise {
            rng: Rng::new(seed),
            noise_free,
        }
    }

    /// Whether the env draws nothing.
    pub fn noise_free(&self) -> bool {
        self.noise_free
    }

    /// N(mean, std^2).
    #[inline]
    pub fn normal(&mut self, mean: f64, std: f64) -> f64 {
        if self.noise_free {
            mean
        } else {
            mean + std * self.rng.normal()
        }
    }

    /// U(low, high); always consumes one draw, like numpy, even when low == high.
    #[inline]
    pub fn uniform(&mut self, low: f64, high: f64) -> f64 {
        if self.noise_free {
            0.5 * (low + high)
        } else {
            low + (high - low) * self.rng.uniform()
        }
    }

    /// U[0, 1) for probability tests; 0 in noise-free mode (so a probability-1 test passes).
    #[inline]
    pub fn probability_draw(&mut self) -> f64 {
        if self.noise_free { 0.0 } else { self.rng.uniform() }
    }

    /// A uniform index for random policies; never affected by noise-free mode.
    pub fn rng(&mut self) -> &mut Rng {
        &mut self.rng
    }
}
