//! Gradient audit helpers: central finite differences in f64 against analytic gradients.
//!
//! The difference is the fourth-order central stencil
//!   f'(x) ~ (f(x - 2h) - 8 f(x - h) + 8 f(x + h) - f(x + 2h)) / (12 h),
//! whose truncation error O(h^4) lets h be large enough for rounding noise (about
//! 1e-16 |f| / h) to stay far below the 1e-6 tolerance, even where exp(log_std) bends sharply.
//!
//! Error measure per element: |a - n| / max(|a| + |n|, 1e-8); a tensor passes when its worst
//! element is at most [`REL_TOL`].

use crate::nn::param::Module;
use ndarray::Array2;

/// The relative error an f64 backward must stay under (centred differences).
pub const REL_TOL: f64 = 1e-6;
/// Default central-difference step.
pub const STEP: f64 = 1e-5;

/// |a - n| / max(|a| + |n|, 1e-8): the error measure of every audit.
pub fn rel_err(analytic: f64, numeric: f64) -> f64 {
    (analytic - numeric).abs() / (analytic.abs() + numeric.abs()).max(1e-8)
}

/// The audit of one tensor.
#[derive(Clone, Debug)]
pub struct GradReport {
    /// The tensor's name.
    pub name: String,
    /// Elements checked.
    pub elements: usize,
    /// The largest relative error over them.
    pub max_rel_err: f64,
    /// Flat index of the worst element with its analytic and numeric values.
    pub worst: (usize, f64, f64),
    /// Largest |analytic| seen: a tensor of all-zero gradients audits nothing.
    pub max_abs_grad: f64,
}

impl GradReport {
    /// Whether the tensor's largest relative error is within [`REL_TOL`].
    pub fn passes(&self) -> bool {
        self.max_rel_err <= REL_TOL
    }
}

impl std::fmt::Display for GradReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let (i, a, n) = self.worst;
        write!(
            f,
            "{:<28} {:>6} elems  max rel err {:.2e}  (at {i}: analytic {a:.6e}, numeric {n:.6e})  max |g| {:.2e}",
            self.name, self.elements, self.max_rel_err, self.max_abs_grad
        )
    }
}

fn report(name: String, analytic: &[f64], numeric: &[f64]) -> GradReport {
    let mut worst = (0, 0.0, 0.0);
    let mut max_err = 0.0;
    let mut max_abs = 0.0f64;
    for (i, (&a, &n)) in analytic.iter().zip(numeric).enumerate() {
        let e = rel_err(a, n);
        if e > max_err || i == 0 {
            max_err = e;
            worst = (i, a, n);
        }
        max_abs = max_abs.max(a.abs());
    }
    GradReport {
        name,
        elements: analytic.len(),
        max_rel_err: max_err,
        worst,
        max_abs_grad: max_abs,
    }
}

/// Audit every parameter tensor of `module`. The caller has run forward + backward once, so the
/// module's gradient buffers hold the analytic gradient of `loss`; `loss` recomputes the scalar
/// loss from the current parameter values (forward only, same fixed noise).
pub fn check_params<M: Module<f64>>(module: &mut M, step: f64, mut loss: impl FnMut(&mut M) -> f64) -> Vec<GradReport> {
    let mut analytic: Vec<(String, Vec<f64>)> = Vec::new();
    module.visit(&mut |p| analytic.push((p.name.clone(), p.grad.iter().copied().collect())));
    let mut reports = Vec::new();
    for (t, (name, a)) in analytic.into_iter().enumerate() {
        let mut numeric = vec![0.0; a.len()];
        for (j, nj) in numeric.iter_mut().enumerate() {
            let mut orig = 0.0;
            nudge(module, t, j, |v| orig = *v);
            let mut at = |d: f64| {
                nudge(module, t, j, |v| *v = orig + d);
                loss(module)
            };
            *nj = stencil(step, &mut at);
            nudge(module, t, j, |v| *v = orig);
        }
        reports.push(report(name, &a, &numeric));
    }
    reports
}

/// The fourth-order central difference of `f` at offset 0.
fn stencil(h: f64, f: &mut dyn FnMut(f64) -> f64) -> f64 {
    let (m2, m1, p1, p2) = (f(-2.0 * h), f(-h), f(h), f(2.0 * h));
    // Differences first: equal evaluations (a dead unit) give exactly 0.
    (8.0 * (p1 - m1) - (p2 - m2)) / (12.0 * h)
}

fn nudge<M: Module<f64>>(module: &mut M, tensor: usize, elem: usize, mut f: impl FnMut(&mut f64)) {
    let mut t = 0;
    module.visit_mut(&mut |p| {
        if t == tensor {
            f(p.value
                .as_slice_mut()
                .expect("parameters are contiguous")
                .get_mut(elem)
                .unwrap());
        }
        t += 1;
    });
}

/// Audit the gradient `analytic` of `loss` with respect to an input array `x`.
pub fn check_input(
    name: &str,
    x: &Array2<f64>,
    analytic: &Array2<f64>,
    step: f64,
    mut loss: impl FnMut(&Array2<f64>) -> f64,
) -> GradReport {
    assert_eq!(x.dim(), analytic.dim(), "{name}: gradient shape");
    let mut xp = x.clone();
    let mut numeric = Vec::with_capacity(x.len());
    for j in 0..x.len() {
        let orig = x.as_slice().expect("contiguous")[j];
        let mut at = |d: f64| {
            xp.as_slice_mut().unwrap()[j] = orig + d;
            loss(&xp)
        };
        numeric.push(stencil(step, &mut at));
        xp.as_slice_mut().unwrap()[j] = orig;
    }
    let a: Vec<f64> = analytic.iter().copied().collect();
    report(name.to_string(), &a, &numeric)
}

/// Panic with every failing report listed (for tests).
pub fn assert_all_pass(reports: &[GradReport]) {
    let failing: Vec<String> = reports.iter().filter(|r| !r.passes()).map(|r| r.to_string()).collect();
    assert!(failing.is_empty(), "gradient audit failed:\n{}", failing.join("\n"));
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nn::{Activation, Linear};
    use crate::rng::Rng;

    #[test]
    fn rel_err_is_the_difference_over_the_summed_magnitudes_floored_at_1e_8() {
        assert_eq!(rel_err(3.0, 1.0), 0.5);
        assert_eq!(rel_err(-1.0, 1.0), 1.0);
        assert_eq!(rel_err(2.0, 2.0), 0.0);
        assert_eq!(rel_err(0.0, 0.0), 0.0);
        // Below the floor the error is absolute, in units of 1e-8.
        assert!((rel_err(1e-9, 0.0) - 0.1).abs() < 1e-15);
    }

    #[test]
    fn the_stencil_is_exact_on_quartics() {
        // A fourth-order central difference has no truncation error up to degree 4.
        let mut f = |d: f64| 1.0 + 2.0 * d - 3.0 * d * d + 4.0 * d.powi(3) - 5.0 * d.powi(4);
        assert!((stencil(0.25, &mut f) - 2.0).abs() < 1e-13);
        let mut g = |d: f64| (1.0 + d).powi(4);
        assert!((stencil(0.5, &mut g) - 4.0).abs() < 1e-13);
    }

    #[test]
    fn a_report_names_its_worst_element_the_first_among_ties() {
        let r = report("t".into(), &[1.0, -4.0, 1.0, 2.0], &[1.0, -2.0, 0.5, 1.0]);
        assert_eq!(r.elements, 4);
        assert_eq!(r.max_abs_grad, 4.0);
        // Errors 0, 1/3, 1/3, 1/3: the first of the three.
        assert_eq!(r.worst, (1, -4.0, -2.0));
        assert!((r.max_rel_err - 1.0 / 3.0).abs() < 1e-15);
        let first = report("u".into(), &[3.0, 1.0], &[1.0, 1.0]);
        assert_eq!((first.worst.0, first.max_rel_err), (0, 0.5));
        let text = r.to_string();
        assert!(
            text.starts_with("t ") && text.contains("4 elems") && text.contains("3.33e-1"),
            "{text}"
        );
    }

    #[test]
    fn a_tensor_passes_at_the_tolerance_and_not_above() {
        let mut r = report("t".into(), &[1.0], &[1.0]);
        assert!(r.passes());
        r.max_rel_err = REL_TOL;
        assert!(r.passes());
        r.max_rel_err = REL_TOL * (1.0 + 1e-9);
        assert!(!r.passes());
    }

    #[test]
    fn check_params_reports_every_tensor_against_its_own_differences() {
        let mut rng = Rng::new(5);
        let mut l = Linear::<f64>::new("l", 3, 2, Activation::Tanh, &mut rng).unwrap();
        let x = ndarray::Array2::from_shape_fn((4, 3), |_| rng.normal());
        let probe = ndarray::Array2::from_shape_fn((4, 2), |_| rng.normal());
        l.forward(x.view()).unwrap();
        l.backward(probe.view()).unwrap();
        let before = (l.w.value.clone(), l.b.value.clone());
        let reports = check_params(&mut l, STEP, |l| (&l.forward(x.view()).unwrap() * &probe).sum());
        let seen: Vec<(&str, usize)> = reports.iter().map(|r| (r.name.as_str(), r.elements)).collect();
        assert_eq!(seen, [("l.w", 6), ("l.b", 2)]);
        assert_all_pass(&reports);
        // The parameters are left as they were.
        assert_eq!((l.w.value, l.b.value), before);
    }

    #[test]
    #[should_panic(expected = "gradient audit failed")]
    fn assert_all_pass_panics_on_a_failing_tensor() {
        let ok = report("ok".into(), &[1.0], &[1.0]);
        let bad = report("bad".into(), &[1.0], &[2.0]);
        assert_all_pass(&[ok, bad]);
    }
}
