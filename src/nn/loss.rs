//! The squared-error loss every regression in the project uses: the critics' TD regression
//! (TD3, DDPG, HHQN, P-DQN), HPPO's value fit and the representation's reconstruction and
//! dynamics terms all call [`squared_error`], so the loss and its gradient are written once.

use crate::float::Float;
use crate::nn::Buf;
use ndarray::{ArrayView2, Zip};

/// Squared error reduced by `denom`: returns sum (pred - target)^2 / denom (unweighted) and
/// writes weight * d(loss)/d(pred) = 2 weight (pred - target) / denom into `grad` (shaped
/// like `pred`). The sum runs in f64 whatever `T` is.
///
/// `denom` is the number of elements for a mean, the number of rows for a sum over columns
/// and mean over rows (see [`mse`] for the common case).
pub fn squared_error<T: Float>(
    pred: ArrayView2<T>,
    target: ArrayView2<T>,
    weight: f64,
    denom: f64,
    grad: &mut Buf<T>,
) -> f64 {
    let (b, n) = pred.dim();
    let scale = T::from_f64(2.0 * weight / denom);
    let mut g = grad.rows(b, n);
    let mut sum = 0.0;
    Zip::from(&mut g).and(&pred).and(&target).for_each(|g, &p, &t| {
        let diff = p - t;
        sum += diff.to_f64() * diff.to_f64();
        *g = scale * diff;
    });
    sum / denom
}

/// Mean squared error over every element of `pred`, with its gradient in `grad`.
pub fn mse<T: Float>(pred: ArrayView2<T>, target: ArrayView2<T>, grad: &mut Buf<T>) -> f64 {
    let elems = pred.len() as f64;
    squared_error(pred, target, 1.0, elems, grad)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nn::gradcheck::{REL_TOL, STEP, rel_err};
    use ndarray::Array2;

    fn sample() -> (Array2<f64>, Array2<f64>) {
        let p = Array2::from_shape_fn((5, 3), |(i, j)| (i as f64 * 0.7 - j as f64 * 1.3).sin());
        let t = Array2::from_shape_fn((5, 3), |(i, j)| (i as f64 * 0.2 + j as f64).cos());
        (p, t)
    }

    /// The analytic gradient against a fourth-order central difference, element by element.
    fn audit(weight: f64, denom: f64) -> f64 {
        let (p, t) = sample();
        let mut g = Buf::default();
        squared_error(p.view(), t.view(), weight, denom, &mut g);
        let analytic = g.view().to_owned();
        let f = |p: &Array2<f64>| weight * squared_error(p.view(), t.view(), 1.0, denom, &mut Buf::default());
        let mut worst = 0.0f64;
        for idx in 0..p.len() {
            let at = |h: f64| {
                let mut q = p.clone();
                q.as_slice_mut().unwrap()[idx] += h;
                f(&q)
            };
            let numeric = (at(-2.0 * STEP) - 8.0 * at(-STEP) + 8.0 * at(STEP) - at(2.0 * STEP)) / (12.0 * STEP);
            worst = worst.max(rel_err(analytic.as_slice().unwrap()[idx], numeric));
        }
        worst
    }

    #[test]
    fn gradient_matches_finite_differences() {
        for (w, d) in [(1.0, 15.0), (0.5, 5.0), (10.0, 1.0)] {
            let err = audit(w, d);
            assert!(err <= REL_TOL, "weight {w} denom {d}: max rel err {err:.2e}");
        }
    }

    #[test]
    fn mse_is_the_mean_of_squares() {
        let (p, t) = sample();
        let want = p.iter().zip(&t).map(|(a, b)| (a - b) * (a - b)).sum::<f64>() / 15.0;
        let got = mse(p.view(), t.view(), &mut Buf::default());
        assert!((got - want).abs() < 1e-15, "{got} vs {want}");
    }
}
