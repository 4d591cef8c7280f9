//! Operations on whole modules: global gradient-norm clipping, soft target updates, and the
//! inverting-gradients transform of Hausknecht and Stone (2016) used on dQ/da.

use crate::float::Float;
use crate::nn::par;
use crate::nn::param::Module;
use ndarray::{ArrayView2, ArrayViewMut2, Zip};

/// Global L2 norm of all gradients of `module`.
pub fn grad_norm<T: Float, M: Module<T>>(module: &M) -> f64 {
    let mut s = 0.0;
    module.visit(&mut |p| s += sum_squares(p.grad.as_slice_memory_order().expect("gradients are contiguous")));
    s.sqrt()
}

/// Sum of squares in f64 with eight running sums, so the loop is not bound by the latency of
/// one chain of additions (a fixed order: deterministic).
fn sum_squares<T: Float>(x: &[T]) -> f64 {
    let mut acc = [0.0f64; 8];
    let chunks = x.chunks_exact(8);
    let tail: f64 = chunks.remainder().iter().map(|g| g.to_f64() * g.to_f64()).sum();
    for c in chunks {
        for j in 0..8 {
            acc[j] += c[j].to_f64() * c[j].to_f64();
        }
    }
    ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7])) + tail
}

/// Rescale the module's gradients so their global norm is at most `max_norm`, as PyTorch's
/// `clip_grad_norm_`: factor max_norm / (norm + 1e-6) when that factor is below 1.
/// Returns the norm before clipping.
pub fn clip_grad_norm<T: Float, M: Module<T>>(module: &mut M, max_norm: f64) -> f64 {
    let norm = grad_norm(module);
    let coef = max_norm / (norm + 1e-6);
    if coef < 1.0 {
        let c = T::from_f64(coef);
        module.visit_mut(&mut |p| {
            let g = p.grad.as_slice_memory_order_mut().expect("gradients are contiguous");
            par::for_ranges(g, &|g: &mut [T]| g.iter_mut().for_each(|g| *g *= c));
        });
    }
    norm
}

/// target <- tau * online + (1 - tau) * target, tensor by tensor.
pub fn soft_update<T: Float, M: Module<T>>(target: &mut M, online: &M, tau: f64) {
    // A target weight decaying towards a zero online weight would pass through the subnormal
    // range, slow to compute with (see nn::adam): stored as 0 instead.
    soft_update_with_floor(target, online, tau, T::MIN_POSITIVE)
}

/// `soft_update`, storing as 0 every target weight below `floor`: the target of a network
/// trained with weight decay follows its online weights to 0 at the floor Adam stores them
/// as 0 at (`Adam::weight_floor`), instead of decaying by (1 - tau) per step from there
/// through magnitudes whose products are subnormal.
pub fn soft_update_with_floor<T: Float, M: Module<T>>(target: &mut M, online: &M, tau: f64, floor: T) {
    let (a, b) = (T::from_f64(tau), T::from_f64(1.0 - tau));
    target.visit_pair(online, &mut |t, o| {
        let t = t.value.as_slice_memory_order_mut().expect("parameters are contiguous");
        let o = o.value.as_slice_memory_order().expect("parameters are contiguous");
        assert_eq!(t.len(), o.len());
        par::for_ranges((t, o), &|(t, o): (&mut [T], &[T])| {
            t.iter_mut().zip(o).for_each(|(t, &o)| {
                let new = a * o + b * *t;
                *t = if new.abs() < floor { T::zero() } else { new };
            })
        });
    });
}

/// target <- online.
pub fn hard_update<T: Float, M: Module<T>>(target: &mut M, online: &M) {
    target.visit_pair(online, &mut |t, o| t.value.assign(&o.value));
}

/// Inverting gradients on g = dQ/da for actions a bounded in [lo, hi] (element-wise):
/// g > 0 (the critic wants a larger a): g * (hi - a) / (hi - lo); else g * (a - lo) / (hi - lo).
/// The gradient shrinks as a approaches the bound it pushes towards, and reverses once a
/// has passed it.
pub fn invert_gradients<T: Float>(mut g: ArrayViewMut2<T>, a: ArrayView2<T>, lo: T, hi: T) {
    let range = hi - lo;
    Zip::from(&mut g).and(&a).for_each(|g, &a| {
        *g = if *g > T::zero() {
            *g * (hi - a) / range
        } else {
            *g * (a - lo) / range
        };
    });
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nn::{Activation, Linear};
    use crate::rng::Rng;

    #[test]
    fn sum_squares_matches_the_naive_sum_on_every_tail_length() {
        for n in 0..40 {
            let x: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin()).collect();
            let naive: f64 = x.iter().map(|v| v * v).sum();
            assert!((sum_squares(&x) - naive).abs() < 1e-13, "n = {n}");
        }
    }

    /// Clipping rescales every gradient by max / (norm + 1e-6) when the norm exceeds max, and
    /// leaves gradients under the bound untouched.
    #[test]
    fn clip_grad_norm_rescales_to_the_bound() {
        let mut layer = Linear::<f64>::new("l", 5, 3, Activation::Identity, &mut Rng::new(1)).unwrap();
        layer.visit_mut(&mut |p| {
            for (i, g) in p.grad.iter_mut().enumerate() {
                *g = i as f64 - 4.0;
            }
        });
        let before = grad_norm(&layer);
        let naive = {
            let mut s = 0.0;
            layer.visit(&mut |p| s += p.grad.iter().map(|g| g * g).sum::<f64>());
            s.sqrt()
        };
        assert!((before - naive).abs() < 1e-12);
        assert_eq!(clip_grad_norm(&mut layer, before * 2.0), before);
        assert!((grad_norm(&layer) - before).abs() < 1e-12, "under the bound: unchanged");
        clip_grad_norm(&mut layer, 1.5);
        let want = 1.5 * before / (before + 1e-6);
        assert!((grad_norm(&layer) - want).abs() < 1e-12);
    }

    /// A target following an online weight of 0 decays by (1 - tau) per update; it goes from the
    /// normal range straight to 0, never through the subnormals, and is otherwise the plain blend.
    /// Every tensor of a two-layer net: the soft update mixes tau of the online value into the
    /// target, and a floor zeroes what falls below it. (The hard update's copy of every tensor
    /// is tests/repr_behaviour.rs's `hard_updates_copy_every_tensor_of_the_representation`.)
    #[test]
    fn soft_update_reaches_every_tensor_with_its_weights() {
        let mut rng = Rng::new(3);
        let online = crate::nn::Mlp::<f64>::new("o", &[3, 4, 2], Activation::Identity, &mut rng).unwrap();
        let start = crate::nn::Mlp::<f64>::new("t", &[3, 4, 2], Activation::Identity, &mut rng).unwrap();
        let values = |m: &crate::nn::Mlp<f64>| {
            let mut v = Vec::new();
            m.visit(&mut |p| v.extend(p.value.iter().copied()));
            v
        };
        let (o, t0) = (values(&online), values(&start));
        assert_eq!(o.len(), 3 * 4 + 4 + 4 * 2 + 2);
        let mut target = start.clone();
        soft_update(&mut target, &online, 0.3);
        let want: Vec<f64> = o.iter().zip(&t0).map(|(o, t)| 0.3 * o + (1.0 - 0.3) * t).collect();
        assert_eq!(values(&target), want);
        let mut target = start.clone();
        soft_update_with_floor(&mut target, &online, 0.3, 0.2);
        let floored: Vec<f64> = want.iter().map(|&w| if w.abs() < 0.2 { 0.0 } else { w }).collect();
        assert!(floored.contains(&0.0) && floored.iter().any(|&w| w != 0.0));
        assert_eq!(values(&target), floored);
    }

    #[test]
    fn soft_update_stores_no_subnormal() {
        let mut online = Linear::<f32>::new("l", 2, 1, Activation::Identity, &mut Rng::new(2)).unwrap();
        let mut target = online.clone();
        online.visit_mut(&mut |p| p.value.fill(0.0));
        target.visit_mut(&mut |p| p.value.fill(1e-30));
        let mut reached_zero = false;
        for _ in 0..2000 {
            let before = target.w.value[[0, 0]];
            soft_update(&mut target, &online, 0.05);
            let after = target.w.value[[0, 0]];
            let plain = 0.95f32 * before;
            assert!(after == 0.0 || after.abs() >= f32::MIN_POSITIVE, "{after:e}");
            assert!(after == plain || (plain.abs() < f32::MIN_POSITIVE && after == 0.0));
            reached_zero |= before != 0.0 && after == 0.0;
        }
        assert!(reached_zero && target.w.value.iter().all(|&w| w == 0.0));
    }
}
