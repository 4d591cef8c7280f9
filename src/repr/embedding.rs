//! The discrete action embedding table E_zeta (paper Section 4, Eq. 3): K rows of width d1,
//! initialised U(-1, 1). In the CODE every use goes through tanh (algorithms spec 2.1):
//! `e_k = tanh(E[k])` is the VAE condition, the nearest-neighbour target and the relabel target.
//! The PAPER uses the raw rows, `e_k = E[k]` (`squash` false).
//!
//! The rows as used ("squashed": tanh(E), or E itself) and their norms are cached for decoding;
//! `refresh` must follow every change of E (the representation model calls it after each
//! optimiser step and after loading).

use crate::float::Float;
use crate::nn::param::Param;
use crate::rng::Rng;
use ndarray::{Array1, Array2, ArrayView2, ArrayViewMut2};
use ndarray_rand::RandomExt;
use rand_distr::Uniform;
use serde::{Deserialize, Serialize};

/// The embedding table E_zeta of the discrete actions, with the nearest-embedding decoding.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(bound = "")]
pub struct Embedding<T: Float> {
    /// K x d1, the raw table.
    pub table: Param<T>,
    /// `e_k = tanh(E[k])` (CODE) or `E[k]` (PAPER).
    pub squash: bool,
    #[serde(skip)]
    squashed: Array2<T>,
    #[serde(skip)]
    sq_norms: Array1<T>,
    /// tanh(E) transposed (d1 x K): distances to all K rows as d1 contiguous axpys.
    #[serde(skip)]
    squashed_t: Array2<T>,
    #[serde(skip)]
    coef: Vec<T>,
}

impl<T: Float> Embedding<T> {
    /// K rows of width d1, drawn U(-1, 1).
    pub fn new(k: usize, d1: usize, squash: bool, rng: &mut Rng) -> Self {
        let one = T::one();
        let table = Array2::random_using((k, d1), Uniform::new_inclusive(-one, one).unwrap(), rng);
        Self::from_table(table, squash)
    }

    /// A table given row by row.
    pub fn from_table(table: Array2<T>, squash: bool) -> Self {
        let mut e = Embedding {
            table: Param::new("embedding", table),
            squash,
            squashed: Array2::zeros((0, 0)),
            sq_norms: Array1::zeros(0),
            squashed_t: Array2::zeros((0, 0)),
            coef: Vec::new(),
        };
        e.refresh();
        e
    }

    /// K.
    pub fn num_actions(&self) -> usize {
        self.table.value.nrows()
    }
    /// d1.
    pub fn dim(&self) -> usize {
        self.table.value.ncols()
    }

    /// Recompute the rows as used, their transpose and their squared norms from the table
    /// (in place once sized: called after every optimiser step).
    pub fn refresh(&mut self) {
        self.table.restore_grad();
        let (k, d) = self.table.value.dim();
        if self.squashed.dim() != (k, d) {
            self.squashed = Array2::zeros((k, d));
            self.squashed_t = Array2::zeros((d, k));
            self.sq_norms = Array1::zeros(k);
            self.coef = Vec::with_capacity(d);
        }
        ndarray::Zip::from(&mut self.squashed)
            .and(&self.table.value)
            .for_each(|s, &v| *s = if self.squash { v.tanh() } else { v });
        self.squashed_t.assign(&self.squashed.t());
        for (n, r) in self.sq_norms.iter_mut().zip(self.squashed.rows()) {
            *n = r.dot(&r);
        }
    }

    /// The rows as used (tanh(E) or E), K x d1.
    pub fn squashed(&self) -> ArrayView2<'_, T> {
        self.squashed.view()
    }

    /// `out[n] = e_{k[n]}`.
    pub fn gather(&self, k: &[usize], mut out: ArrayViewMut2<T>) {
        for (n, &kn) in k.iter().enumerate() {
            out.row_mut(n).assign(&self.squashed.row(kn));
        }
    }

    /// `dL/dE[k[n]] += de[n] * (1 - tanh(E[k[n]])^2)`, or `+= de[n]` for raw rows.
    pub fn accumulate_grad(&mut self, k: &[usize], de: ArrayView2<T>) {
        for (n, &kn) in k.iter().enumerate() {
            let sq = self.squashed.row(kn);
            let mut g = self.table.grad.row_mut(kn);
            for j in 0..sq.len() {
                let d = if self.squash {
                    T::one() - sq[j] * sq[j]
                } else {
                    T::one()
                };
                g[j] += de[[n, j]] * d;
            }
        }
    }

    /// Nearest-neighbour decoding (algorithms spec 3, paper Eq. 6): k = argmin_j ||e_j - e||^2,
    /// computed as ||t_j||^2 - 2 t_j . e (||e||^2 is common to all j); ties go to the lowest j.
    pub fn nearest(&mut self, e: ArrayView2<T>, out: &mut [usize]) {
        let minus_two = T::from_f64(-2.0);
        let norms = self.sq_norms.as_slice().expect("contiguous");
        let table_t = self.squashed_t.as_slice().expect("standard layout");
        for (n, row) in e.rows().into_iter().enumerate() {
            // The -2 e coefficients, in a buffer sized by `refresh`.
            self.coef.clear();
            self.coef.extend(row.iter().map(|&v| minus_two * v));
            out[n] = crate::nn::kernels::argmin_affine(norms, table_t, &self.coef);
        }
    }
}

crate::impl_module!(Embedding { table });

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::array;

    #[test]
    fn nearest_matches_brute_force_and_breaks_ties_low() {
        let mut rng = Rng::new(5);
        let mut emb = Embedding::<f64>::new(37, 6, true, &mut rng);
        assert_eq!((emb.num_actions(), emb.dim()), (37, 6));
        let e = Array2::from_shape_fn((50, 6), |_| rng.uniform() * 2.0 - 1.0);
        let mut k = vec![0; 50];
        emb.nearest(e.view(), &mut k);
        for (n, &kn) in k.iter().enumerate() {
            let d = |j: usize| (&emb.squashed().row(j) - &e.row(n)).mapv(|v| v * v).sum();
            let best = (0..37).min_by(|&a, &b| d(a).partial_cmp(&d(b)).unwrap()).unwrap();
            assert_eq!(kn, best);
        }
        // Two identical rows: the lower index wins.
        let mut tied = Embedding::from_table(array![[0.5, 0.1], [0.5, 0.1], [-0.5, 0.0]], false);
        let mut k = [9];
        tied.nearest(array![[0.4, 0.1]].view(), &mut k);
        assert_eq!(k[0], 0);
    }
}
