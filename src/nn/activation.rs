//! Pointwise activations. Derivatives are taken from the OUTPUT y, which the layer keeps.

use crate::float::Float;
use serde::{Deserialize, Serialize};

/// A layer's output nonlinearity.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Activation {
    /// y = x.
    Identity,
    /// y = max(x, 0).
    Relu,
    /// y = tanh(x).
    Tanh,
    /// clamp(x, lo, hi); gradient 1 strictly inside, 0 on or beyond the bounds (a value
    /// clamped exactly onto a bound is indistinguishable from one beyond it).
    Clamp {
        /// The lower bound.
        lo: f64,
        /// The upper bound.
        hi: f64,
    },
}

impl Activation {
    /// The activation of one value.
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

impl Activation {
    /// y = act(y) in place, with the match hoisted out of the loop so each case vectorises.
    pub fn apply_slice<T: Float>(self, y: &mut [T]) {
        match self {
            Activation::Identity => {}
            Activation::Relu => y.iter_mut().for_each(|v| *v = v.max(T::zero())),
            Activation::Tanh => T::tanh_in_place(y),
            Activation::Clamp { lo, hi } => {
                let (lo, hi) = (T::from_f64(lo), T::from_f64(hi));
                y.iter_mut().for_each(|v| *v = v.clamp_to(lo, hi));
            }
        }
    }

    /// y = act(y + b) in place over one row (`b` as long as `y`), the match hoisted out.
    pub fn apply_slice_with_bias<T: Float>(self, y: &mut [T], b: &[T]) {
        debug_assert_eq!(y.len(), b.len());
        let it = y.iter_mut().zip(b);
        match self {
            Activation::Identity => it.for_each(|(v, &b)| *v += b),
            Activation::Relu => it.for_each(|(v, &b)| *v = (*v + b).max(T::zero())),
            Activation::Tanh => {
                it.for_each(|(v, &b)| *v += b);
                T::tanh_in_place(y);
            }
            Activation::Clamp { lo, hi } => {
                let (lo, hi) = (T::from_f64(lo), T::from_f64(hi));
                it.for_each(|(v, &b)| *v = (*v + b).clamp_to(lo, hi));
            }
        }
    }

    /// out = dy * act'(y) (y the output), the match hoisted out of the loop.
    pub fn backward_slice<T: Float>(self, dy: &[T], y: &[T], out: &mut [T]) {
        let it = out.iter_mut().zip(dy.iter().zip(y));
        match self {
            Activation::Identity => out.copy_from_slice(dy),
            Activation::Relu => it.for_each(|(o, (&g, &y))| *o = if y > T::zero() { g } else { T::zero() }),
            Activation::Tanh => it.for_each(|(o, (&g, &y))| *o = g * (T::one() - y * y)),
            Activation::Clamp { lo, hi } => {
                let (lo, hi) = (T::from_f64(lo), T::from_f64(hi));
                it.for_each(|(o, (&g, &y))| *o = if y > lo && y < hi { g } else { T::zero() });
            }
        }
    }
}
