//! Latent Space Constraint (paper Sec. 5, App. A; algorithms spec 4). The actor acts in
//! [-1, 1]^d2; LSC maps that box onto the central c % of the latent values the encoder
//! produces for real transitions, so the policy explores where the decoder is reliable:
//!   z = z_a * half + mid,   z_a = (z - mid) / half,
//! with, per dimension j over M sorted samples and border b = floor((100 - c)/2 * M / 100),
//! `lower_j = sorted[b]`, `upper_j = sorted[M - b - 1]`, mid = (upper + lower)/2, half = (upper - lower)/2.

use crate::error::{Error, Result};
use crate::float::Float;
use ndarray::{ArrayView2, ArrayViewMut2, Zip};
use serde::{Deserialize, Serialize};

/// LSC's per-dimension bounds of a latent: the central c % of encoded samples.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(bound = "")]
pub struct LatentBounds<T: Float> {
    /// Per-dimension lower bounds.
    pub lower: Vec<T>,
    /// Per-dimension upper bounds.
    pub upper: Vec<T>,
    mid: Vec<T>,
    half: Vec<T>,
}

impl<T: Float> LatentBounds<T> {
    /// Bounds from their ends (as many lower as upper, at least one).
    pub fn new(lower: Vec<T>, upper: Vec<T>) -> Result<Self> {
        if lower.len() != upper.len() || lower.is_empty() {
            return Err(Error::config(
                "lsc",
                format!("{} lower vs {} upper bounds", lower.len(), upper.len()),
            ));
        }
        let two = T::from_f64(2.0);
        let mid = lower.iter().zip(&upper).map(|(&l, &u)| (u + l) / two).collect();
        let half = lower.iter().zip(&upper).map(|(&l, &u)| (u - l) / two).collect();
        Ok(LatentBounds {
            lower,
            upper,
            mid,
            half,
        })
    }

    /// [-1, 1] in every dimension: the map is the identity.
    pub fn identity(dim: usize) -> Self {
        Self::new(vec![-T::one(); dim], vec![T::one(); dim]).expect("dim > 0")
    }

    /// The latent's width.
    pub fn dim(&self) -> usize {
        self.lower.len()
    }

    /// Bounds from M latent samples (rows), keeping the central `range_pct` % per dimension.
    pub fn from_samples(z: ArrayView2<T>, range_pct: f64) -> Result<Self> {
        if !(range_pct > 0.0 && range_pct <= 100.0) {
            return Err(Error::config(
                "lsc.range_pct",
                format!("must lie in (0, 100], got {range_pct}"),
            ));
        }
        let m = z.nrows();
        let border = ((100.0 - range_pct) / 2.0 * m as f64 / 100.0).floor() as usize;
        if m == 0 || 2 * border >= m {
            return Err(Error::config(
                "lsc",
                format!("{m} samples are too few for a {range_pct} % range"),
            ));
        }
        let mut col: Vec<T> = Vec::with_capacity(m);
        let (mut lower, mut upper) = (Vec::new(), Vec::new());
        for c in z.columns() {
            col.clear();
            col.extend(c.iter().copied());
            if col.iter().any(|v| !v.is_finite()) {
                return Err(Error::NonFinite {
                    what: "latent sample for LSC",
                    value: f64::NAN,
                    step: 0,
                });
            }
            col.sort_by(|a, b| a.partial_cmp(b).expect("finite"));
            lower.push(col[border]);
            upper.push(col[m - border - 1]);
        }
        Self::new(lower, upper)
    }

    /// Actor space -> latent space: z = z_a * half + mid.
    pub fn to_latent(&self, z_actor: ArrayView2<T>, mut out: ArrayViewMut2<T>) {
        for (mut o, a) in out.rows_mut().into_iter().zip(z_actor.rows()) {
            Zip::from(&mut o)
                .and(&a)
                .and(&self.half[..])
                .and(&self.mid[..])
                .for_each(|o, &a, &h, &m| *o = a * h + m);
        }
    }

    /// `to_latent` of one value of dimension j.
    pub fn to_latent_value(&self, j: usize, z_actor: T) -> T {
        z_actor * self.half[j] + self.mid[j]
    }

    /// `to_actor` of one value of dimension j.
    pub fn to_actor_value(&self, j: usize, z: T) -> T {
        (z - self.mid[j]) / self.half[j]
    }

    /// Latent space -> actor space: z_a = (z - mid) / half (no guard for half = 0, as the CODE).
    pub fn to_actor(&self, z: ArrayView2<T>, mut out: ArrayViewMut2<T>) {
        for (mut o, a) in out.rows_mut().into_iter().zip(z.rows()) {
            Zip::from(&mut o)
                .and(&a)
                .and(&self.half[..])
                .and(&self.mid[..])
                .for_each(|o, &z, &h, &m| *o = (z - m) / h);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::{Array2, array};

    #[test]
    fn percentile_bounds_on_a_known_sample() {
        // Column 0 holds 0..5000, column 1 the same reversed and doubled: c = 96 keeps
        // sorted[100] and sorted[4899].
        let z = Array2::from_shape_fn(
            (5000, 2),
            |(i, j)| if j == 0 { i as f64 } else { 2.0 * (4999 - i) as f64 },
        );
        let b = LatentBounds::from_samples(z.view(), 96.0).unwrap();
        assert_eq!(b.lower, vec![100.0, 200.0]);
        assert_eq!(b.upper, vec![4899.0, 9798.0]);
        // c = 100 keeps the extremes; c = 80 drops 10 % per side.
        let b = LatentBounds::from_samples(z.view(), 100.0).unwrap();
        assert_eq!((b.lower[0], b.upper[0]), (0.0, 4999.0));
        let b = LatentBounds::from_samples(z.view(), 80.0).unwrap();
        assert_eq!((b.lower[0], b.upper[0]), (500.0, 4499.0));
    }

    #[test]
    fn maps_are_inverse_and_hit_the_bounds() {
        let b = LatentBounds::new(vec![-0.5, 1.0], vec![1.5, 4.0]).unwrap();
        let za = array![[-1.0, 1.0], [0.0, 0.0], [0.25, -0.5]];
        let mut z = Array2::zeros((3, 2));
        b.to_latent(za.view(), z.view_mut());
        assert_eq!(z.row(0).to_vec(), vec![-0.5, 4.0]);
        assert_eq!(z.row(1).to_vec(), vec![0.5, 2.5]);
        let mut back = Array2::zeros((3, 2));
        b.to_actor(z.view(), back.view_mut());
        for (a, c) in back.iter().zip(za.iter()) {
            assert!((a - c).abs() < 1e-12);
        }
        for ((i, j), &v) in z.indexed_iter() {
            assert_eq!(b.to_actor_value(j, v), back[[i, j]], "element ({i}, {j})");
        }
        assert_eq!(b.dim(), 2);
        let id = LatentBounds::<f64>::identity(3);
        let mut same = Array2::zeros((1, 3));
        id.to_latent(array![[-1.0, 0.3, 1.0]].view(), same.view_mut());
        assert_eq!((id.dim(), same), (3, array![[-1.0, 0.3, 1.0]]));
        assert!(LatentBounds::<f64>::from_samples(z.view(), 0.0).is_err());
        let mut bad = z.clone();
        bad[[1, 1]] = f64::NAN;
        assert!(LatentBounds::<f64>::from_samples(bad.view(), 96.0).is_err());
    }

    /// The range must lie in (0, 100]; a sample too few for it (none, or two for a range that
    /// rounds to nothing) is refused; two samples
    /// at 100 % bound at their extremes, three at 0.1 % at their median.
    #[test]
    fn ranges_outside_zero_to_one_hundred_and_empty_samples_are_refused() {
        let z = array![[0.5, -2.0], [1.5, 3.0], [1.0, 0.0]];
        for pct in [0.0, -1.0, 100.5, 150.0, f64::NAN] {
            assert!(LatentBounds::<f64>::from_samples(z.view(), pct).is_err(), "{pct}");
        }
        assert!(LatentBounds::<f64>::from_samples(z.slice(ndarray::s![..0, ..]), 100.0).is_err());
        // A range so small that each border rounds to half the sample: no sample lies inside.
        assert!(LatentBounds::<f64>::from_samples(z.slice(ndarray::s![..2, ..]), 1e-20).is_err());
        let two = LatentBounds::<f64>::from_samples(z.slice(ndarray::s![..2, ..]), 100.0).unwrap();
        assert_eq!((two.lower, two.upper), (vec![0.5, -2.0], vec![1.5, 3.0]));
        let tiny = LatentBounds::<f64>::from_samples(z.view(), 0.1).unwrap();
        assert_eq!((tiny.lower, tiny.upper), (vec![1.0, 0.0], vec![1.0, 0.0]), "the median");
    }
}
