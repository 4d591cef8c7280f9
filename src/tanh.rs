//! tanh for f32, evaluated in f64 from an exp of our own, so that a slice of them vectorises
//! and every platform gives the same bits. libm's `tanhf` is a scalar call whose last bit
//! differs between libm versions; on the actors' wide tanh heads it took 16.5 % of a Hard Move 8
//! PADDPG step (docs/performance.md).
//!
//! tanh |x| = (e^{2|x|} - 1) / (e^{2|x|} + 1), with e^y - 1 from y = k ln 2 + r, |r| <= ln(2) / 2:
//! e^y - 1 = 2^k (e^r - 1) + (2^k - 1), and e^r - 1 by its Taylor series to r^13 (the next term
//! is under 4e-18 of it). For k = 0 (|x| < 0.17) that is e^r - 1 itself, so small arguments lose
//! nothing to cancellation. The f64 value is within a few 1e-16 of tanh |x|, so its rounding to
//! f32 is the correctly rounded tanh except within that distance of a rounding midpoint: at most
//! 1 ulp off (tests below). Over every 7th f32 in [0, 10] (1.56e8 values) each result was the
//! correctly rounded one (glibc 2.36's `tanhf`: 94.6 % of them). Above |x| = 9.1 the f32 result
//! is 1 (1 - tanh 9.1 < 2^-25).
//!
//! Only IEEE add, multiply, divide and integer bit operations, no FMA: the AVX-512, AVX2 and
//! portable builds of the loop give identical bits.

const LN_2: f64 = std::f64::consts::LN_2;
const LOG2_E: f64 = std::f64::consts::LOG2_E;
/// |x| beyond which tanh x rounds to +-1 in f32 (it does from 8.67 on).
const SATURATE: f64 = 9.1;
/// 1.5 * 2^52: adding it rounds a value below 2^51 to an integer (ties to even) and leaves that
/// integer in the low mantissa bits.
const SHIFTER: f64 = 6_755_399_441_055_744.0;

/// 1 / n! for n = 1..=13, the Taylor coefficients of e^r - 1.
const INV_FACT: [f64; 13] = {
    let mut c = [0.0; 13];
    let mut f = 1.0;
    let mut n = 0;
    while n < 13 {
        f *= (n + 1) as f64;
        c[n] = 1.0 / f;
        n += 1;
    }
    c
};

/// tanh of one value.
#[inline(always)]
pub fn tanh(x: f32) -> f32 {
    let xd = x as f64;
    // NaN would pass `min` as 9.1; it is put back at the end.
    let y = 2.0 * xd.abs().min(SATURATE);
    let shifted = y * LOG2_E + SHIFTER;
    let k = shifted - SHIFTER;
    let r = y - k * LN_2;
    let mut p = INV_FACT[12];
    for &c in INV_FACT[..12].iter().rev() {
        p = p * r + c;
    }
    let em1_r = p * r;
    // 2^k from its exponent bits: 0 <= k <= 27 sits in the low bits of `shifted`.
    let k_bits = shifted.to_bits().wrapping_sub(SHIFTER.to_bits());
    let two_k = f64::from_bits((k_bits + 1023) << 52);
    let em1 = two_k * em1_r + (two_k - 1.0);
    let t = (em1 / (em1 + 2.0)) as f32;
    if x.is_nan() { x } else { t.copysign(x) }
}

/// tanh in place over a slice, compiled for the widest vectors the CPU has.
pub fn tanh_in_place(xs: &mut [f32]) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU supports the features the function was compiled for.
            return unsafe { tanh_avx512(xs) };
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: as above.
            return unsafe { tanh_avx2(xs) };
        }
    }
    tanh_portable(xs)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn tanh_avx512(xs: &mut [f32]) {
    tanh_portable(xs)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn tanh_avx2(xs: &mut [f32]) {
    tanh_portable(xs)
}

/// The loop, inlined into each build above so it vectorises for that build's registers.
#[inline(always)]
fn tanh_portable(xs: &mut [f32]) {
    xs.iter_mut().for_each(|x| *x = tanh(*x));
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Distance in representable f32 values (same sign).
    fn ulps(a: f32, b: f32) -> u32 {
        assert_eq!(a.is_sign_negative(), b.is_sign_negative(), "{a} {b}");
        a.to_bits().abs_diff(b.to_bits())
    }

    #[test]
    fn within_one_ulp_of_the_correctly_rounded_tanh() {
        // Every 61st f32 bit pattern of either sign up to |x| = 10 (2.2e7 values), and the
        // region where f32 tanh reaches 1.
        let top = 10.0f32.to_bits();
        let (mut n, mut exact, mut worst) = (0u64, 0u64, 0u32);
        let mut check = |x: f32| {
            let want = (x as f64).tanh() as f32;
            let got = tanh(x);
            let d = ulps(got, want);
            worst = worst.max(d);
            n += 1;
            exact += u64::from(d == 0);
            assert!(d <= 1, "tanh({x:e}) = {got:e}, want {want:e}");
        };
        for bits in (0..=top).step_by(61) {
            check(f32::from_bits(bits));
            check(-f32::from_bits(bits));
        }
        for i in 0..20_000 {
            check(8.6 + i as f32 * 3e-5);
        }
        assert!(
            exact as f64 > 0.9999 * n as f64,
            "{exact} of {n} exact, worst {worst} ulp"
        );
    }

    #[test]
    fn special_values() {
        assert_eq!(tanh(0.0).to_bits(), 0.0f32.to_bits());
        assert_eq!(tanh(-0.0).to_bits(), (-0.0f32).to_bits());
        assert_eq!(tanh(f32::INFINITY), 1.0);
        assert_eq!(tanh(f32::NEG_INFINITY), -1.0);
        assert_eq!(tanh(1e30), 1.0);
        assert_eq!(tanh(-9.1), -1.0);
        assert!(tanh(f32::NAN).is_nan());
        let sub = f32::MIN_POSITIVE / 4.0;
        assert_eq!(tanh(sub), sub);
        assert_eq!(tanh(-1e-20), -1e-20);
        assert_eq!(tanh(f32::MIN_POSITIVE), f32::MIN_POSITIVE);
    }

    #[test]
    fn every_build_of_the_loop_gives_the_same_bits() {
        let xs: Vec<f32> = (0..4099).map(|i| (i as f32 - 2049.0) * 7.3e-3).collect();
        let scalar: Vec<u32> = xs.iter().map(|&x| tanh(x).to_bits()).collect();
        let mut builds = vec![xs.clone()];
        tanh_portable(&mut builds[0]);
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                let mut v = xs.clone();
                unsafe { tanh_avx2(&mut v) };
                builds.push(v);
            }
            if std::arch::is_x86_feature_detected!("avx512f") {
                let mut v = xs.clone();
                unsafe { tanh_avx512(&mut v) };
                builds.push(v);
            }
        }
        let mut dispatched = xs.clone();
        tanh_in_place(&mut dispatched);
        builds.push(dispatched);
        for b in builds {
            assert_eq!(b.iter().map(|v| v.to_bits()).collect::<Vec<_>>(), scalar);
        }
    }
}
