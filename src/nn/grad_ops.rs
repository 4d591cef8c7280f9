//! Operations on whole modules: global gradient-norm clipping, soft target updates, and the
//! inverting-gradients transform of Hausknecht and Stone (2016) used on dQ/da.

use crate::float::Float;
use crate::nn::param::Module;
use ndarray::{ArrayView2, ArrayViewMut2, Zip};

/// Global L2 norm of all gradients of `module`.
pub fn grad_norm<T: Float, M: Module<T>>(module: &M) -> f64 {
    let mut s = 0.0;
    module.visit(&mut |p| s += p.grad.iter().map(|g| g.to_f64() * g.to_f64()).sum::<f64>());
    s.sqrt()
}

/// Rescale the module's gradients so their global norm is at most `max_norm`, as PyTorch's
/// `clip_grad_norm_`: factor max_norm / (norm + 1e-6) when that factor is below 1.
/// Returns the norm before clipping.
pub fn clip_grad_norm<T: Float, M: Module<T>>(module: &mut M, max_norm: f64) -> f64 {
    let norm = grad_norm(module);
    let coef = max_norm / (norm + 1e-6);
    if coef < 1.0 {
        let c = T::from_f64(coef);
        module.visit_mut(&mut |p| p.grad.mapv_inplace(|g| g * c));
    }
    norm
}

/// target <- tau * online + (1 - tau) * target, tensor by tensor.
pub fn soft_update<T: Float, M: Module<T>>(target: &mut M, online: &M, tau: f64) {
    let (a, b) = (T::from_f64(tau), T::from_f64(1.0 - tau));
    target.visit_pair(online, &mut |t, o| {
        Zip::from(&mut t.value)
            .and(&o.value)
            .for_each(|t, &o| *t = a * o + b * *t);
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
