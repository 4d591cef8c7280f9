//! The representation loss (paper Eq. 5, 11, 12; algorithms spec 2.4):
//!   L = w_dyn L_dyn + w_rec L_rec + w_kl L_KL
//!   L_rec = |x_hat - x|^2,  L_dyn = |delta_hat - (s' - s)|^2,
//!   L_KL  = -1/2 (1 + log std^2 - mu^2 - std^2)   (KL(q || N(0, I)) per latent dim),
//! each reduced by the configured `Reduction`: CODE means over every element (weights 1, 2,
//! 0.5); PAPER sums over dimensions and means over the batch (weights 10, 1, 0.5).

use crate::float::Float;
use crate::nn::{self, Buf};
use crate::repr::config::{LossWeights, Reduction};
use ndarray::{ArrayView2, Zip};
use serde::{Deserialize, Serialize};

/// The loss of one batch, term by term (unweighted terms, weighted total).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct LossParts {
    /// The weighted total (what is minimised).
    pub total: f64,
    /// The dynamics term, unweighted.
    pub dynamics: f64,
    /// The reconstruction term, unweighted.
    pub reconstruction: f64,
    /// The KL term, unweighted.
    pub kl: f64,
}

fn denom(r: Reduction, rows: usize, cols: usize) -> f64 {
    match r {
        Reduction::Mean => (rows * cols) as f64,
        Reduction::Sum => rows as f64,
    }
}

/// Squared error term reduced by `r`: returns the unweighted loss and writes
/// weight * d(term)/d(pred) into `grad` (the project's one squared error, [`nn::loss`]).
pub fn squared_error<T: Float>(
    pred: ArrayView2<T>,
    target: ArrayView2<T>,
    weight: f64,
    r: Reduction,
    grad: &mut Buf<T>,
) -> f64 {
    let (b, n) = pred.dim();
    nn::loss::squared_error(pred, target, weight, denom(r, b, n), grad)
}

/// KL term: returns the reduced KL and writes weight * dKL/dmu and weight * dKL/dlog_std.
pub fn kl_divergence<T: Float>(
    mu: ArrayView2<T>,
    log_std: ArrayView2<T>,
    std: ArrayView2<T>,
    weight: f64,
    r: Reduction,
    d_mu: &mut Buf<T>,
    d_log_std: &mut Buf<T>,
) -> f64 {
    let (b, n) = mu.dim();
    let d = denom(r, b, n);
    let scale = T::from_f64(weight / d);
    let mut sum = 0.0;
    let mut gm = d_mu.rows(b, n);
    Zip::from(&mut gm).and(&mu).for_each(|g, &m| *g = scale * m);
    let mut gl = d_log_std.rows(b, n);
    Zip::from(&mut gl)
        .and(&mu)
        .and(&log_std)
        .and(&std)
        .for_each(|g, &m, &l, &s| {
            let (m, l, s) = (m.to_f64(), l.to_f64(), s.to_f64());
            sum += -0.5 * (1.0 + 2.0 * l - m * m - s * s);
            *g = scale * T::from_f64(s * s - 1.0);
        });
    sum / d
}

impl LossParts {
    /// The parts with their weighted total.
    pub fn weighted(w: &LossWeights, dynamics: f64, reconstruction: f64, kl: f64) -> Self {
        LossParts {
            total: w.dynamics * dynamics + w.reconstruction * reconstruction + w.kl * kl,
            dynamics,
            reconstruction,
            kl,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::array;

    /// A 2 x 3 batch by hand: the CODE's mean divides by the 6 elements, the PAPER's sum over
    /// dimensions by the 2 rows, the value and the gradient alike.
    #[test]
    fn each_reduction_divides_by_its_own_count() {
        let pred = array![[1.0, 0.0, 2.0], [0.5, -1.0, 0.0]];
        let target = array![[0.0, 0.0, 1.0], [0.5, 1.0, 0.0]];
        // (p - t)^2 sums to 1 + 0 + 1 + 0 + 4 + 0 = 6.
        let mut grad = Buf::<f64>::new();
        for (r, denom) in [(Reduction::Mean, 6.0), (Reduction::Sum, 2.0)] {
            let l = squared_error(pred.view(), target.view(), 3.0, r, &mut grad);
            assert_eq!(l, 6.0 / denom, "{r:?}");
            let want = (&pred - &target) * (2.0 * 3.0 / denom);
            assert_eq!(grad.view(), want.view(), "{r:?}");
        }
        // KL per element -1/2 (1 + 2 l - m^2 - s^2): 0 at (m, l) = (0, 0); 1/2 at (1, 0);
        // -1/2 (1 + 2 ln 2 - 4) at (0, ln 2) (s^2 as exp rounds it); 0 elsewhere.
        let ln2 = 2f64.ln();
        let mu = array![[0.0, 1.0, 0.0], [0.0, 0.0, 0.0]];
        let log_std = array![[0.0, 0.0, ln2], [0.0, 0.0, 0.0]];
        let std = log_std.mapv(f64::exp);
        let sum = 0.5 - 0.5 * (1.0 + 2.0 * ln2 - std[[0, 2]] * std[[0, 2]]);
        let (mut d_mu, mut d_log_std) = (Buf::<f64>::new(), Buf::<f64>::new());
        for (r, denom) in [(Reduction::Mean, 6.0), (Reduction::Sum, 2.0)] {
            let kl = kl_divergence(mu.view(), log_std.view(), std.view(), 0.5, r, &mut d_mu, &mut d_log_std);
            assert!((kl - sum / denom).abs() < 1e-15, "{r:?}: {kl} against {}", sum / denom);
            assert_eq!(d_mu.view(), (&mu * (0.5 / denom)).view(), "{r:?}");
            let want = std.mapv(|s| (s * s - 1.0) * (0.5 / denom));
            assert_eq!(d_log_std.view(), want.view(), "{r:?}");
        }
    }
}
