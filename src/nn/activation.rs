//! Pointwise activations. Derivatives are taken from the OUTPUT y, which the layer keeps.

use crate::float::Float;
use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Activation {
    Identity,
    Relu,
    Tanh,
    /// clamp(x, lo, hi); gradient 1 strictly inside, 0 on or beyond the bounds (a value
    /// clamped exactly onto a bound is indistinguishable from one beyond it).
    Clamp {
        lo: f64,
        hi: f64,
    },
}

impl Activation {
    #[inline(always)]
    pub fn apply<T: Float>(self, x: T) -> T {
        match self {
            Activation::Identity => x,
            Activation::Relu => x.max(T::zero()),
            Activation::Tanh => x.tanh(),
            Activation::Clamp { lo, hi } => x.clamp_to(T::from_f64(lo), T::from_f64(hi)),
        }
    }

    /// dy/dx written in terms of y = apply(x).
    #[inline(always)]
    pub fn derivative<T: Float>(self, y: T) -> T {
        match self {
            Activation::Identity => T::one(),
            Activation::Relu => {
                if y > T::zero() {
                    T::one()
                } else {
                    T::zero()
                }
            }
            Activation::Tanh => T::one() - y * y,
            Activation::Clamp { lo, hi } => {
                if y > T::from_f64(lo) && y < T::from_f64(hi) {
                    T::one()
                } else {
                    T::zero()
                }
            }
        }
    }
}
