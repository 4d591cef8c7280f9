//! The scalar type the numerics are generic over: `f32` for training and benchmarks, `f64` for
//! the gradient audit, so the audited code is the trained code.

use ndarray::{LinalgScalar, ScalarOperand};
use rand_distr::uniform::SampleUniform;
use serde::{Serialize, de::DeserializeOwned};
use std::fmt::{Debug, Display};
use std::ops::{AddAssign, DivAssign, MulAssign, Neg, SubAssign};

/// A real floating-point scalar usable in every layer.
pub trait Float:
    LinalgScalar
    + ScalarOperand
    + SampleUniform
    + PartialOrd
    + Debug
    + Display
    + Default
    + Send
    + Sync
    + Serialize
    + DeserializeOwned
    + AddAssign
    + SubAssign
    + MulAssign
    + DivAssign
    + Neg<Output = Self>
{
    /// The smallest positive normal value; below it lie the subnormals.
    const MIN_POSITIVE: Self;
    /// The nearest value of the type.
    fn from_f64(v: f64) -> Self;
    /// The value as f64 (exact).
    fn to_f64(self) -> f64;
    /// e^self.
    fn exp(self) -> Self;
    /// The natural logarithm.
    fn ln(self) -> Self;
    /// The hyperbolic tangent (f32: our own, `crate::tanh`).
    fn tanh(self) -> Self;
    /// `tanh` of every element in place.
    fn tanh_in_place(xs: &mut [Self]);
    /// The square root.
    fn sqrt(self) -> Self;
    /// The absolute value.
    fn abs(self) -> Self;
    /// The larger of the two.
    fn max(self, other: Self) -> Self;
    /// The smaller of the two.
    fn min(self, other: Self) -> Self;
    /// Neither NaN nor infinite.
    fn is_finite(self) -> bool;
    /// self * a + b, fused (one rounding). Only fast where FMA instructions are enabled.
    fn mul_add(self, a: Self, b: Self) -> Self;
    /// 0 where `self` is subnormal, else `self`: what `nn::adam` and soft updates store, since
    /// arithmetic on subnormals is ~75x slower on x86. A select, so loops stay vectorised.
    #[inline(always)]
    fn flush_subnormal(self) -> Self {
        if self.abs() < Self::MIN_POSITIVE {
            Self::zero()
        } else {
            self
        }
    }
    /// `min(max(self, lo), hi)`.
    fn clamp_to(self, lo: Self, hi: Self) -> Self {
        self.max(lo).min(hi)
    }
}

macro_rules! impl_float {
    ($t:ty, $tanh:expr, $tanh_in_place:expr) => {
        impl Float for $t {
            const MIN_POSITIVE: Self = <$t>::MIN_POSITIVE;
            #[inline(always)]
            fn from_f64(v: f64) -> Self {
                v as $t
            }
            #[inline(always)]
            fn to_f64(self) -> f64 {
                self as f64
            }
            #[inline(always)]
            fn exp(self) -> Self {
                <$t>::exp(self)
            }
            #[inline(always)]
            fn ln(self) -> Self {
                <$t>::ln(self)
            }
            #[inline(always)]
            fn tanh(self) -> Self {
                $tanh(self)
            }
            fn tanh_in_place(xs: &mut [Self]) {
                $tanh_in_place(xs)
            }
            #[inline(always)]
            fn sqrt(self) -> Self {
                <$t>::sqrt(self)
            }
            #[inline(always)]
            fn abs(self) -> Self {
                <$t>::abs(self)
            }
            #[inline(always)]
            fn max(self, other: Self) -> Self {
                <$t>::max(self, other)
            }
            #[inline(always)]
            fn min(self, other: Self) -> Self {
                <$t>::min(self, other)
            }
            #[inline(always)]
            fn is_finite(self) -> bool {
                <$t>::is_finite(self)
            }
            #[inline(always)]
            fn mul_add(self, a: Self, b: Self) -> Self {
                <$t>::mul_add(self, a, b)
            }
        }
    };
}

// f32, the trained type, takes our tanh: vectorised, and the same bits on every platform
// (`crate::tanh`). f64 serves the gradient audit, where libm's is exact enough.
impl_float!(f32, crate::tanh::tanh, crate::tanh::tanh_in_place);
impl_float!(f64, f64::tanh, |xs: &mut [f64]| xs
    .iter_mut()
    .for_each(|v| *v = v.tanh()));
