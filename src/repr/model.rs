//! The hybrid action representation model (paper Section 4): embedding table E_zeta,
//! conditional encoder q_phi and decoder p_psi with the dynamics head, trained on
//! L_HyAR (Eq. 12). Also the batch operations the agents need: decode a latent action into a
//! hybrid one (Eq. 6), encode a hybrid action into the latent space, and the LSC pass.

use crate::error::{Error, Result};
use crate::float::Float;
use crate::nn::{Adam, Buf, Module};
use crate::repr::config::{ReprConfig, ReprDims};
use crate::repr::decoder::Decoder;
use crate::repr::embedding::Embedding;
use crate::repr::encoder::Encoder;
use crate::repr::loss::{self, LossParts};
use crate::repr::lsc::LatentBounds;
use crate::rng::Rng;
use ndarray::{ArrayView2, Zip};
use serde::{Deserialize, Serialize};

/// Transitions the representation learns from: s, k, x_k (padded to X, agent space [-1, 1])
/// and delta = s' - s.
#[derive(Clone, Copy, Debug)]
pub struct ReprBatch<'a, T> {
    /// B x state.
    pub s: ArrayView2<'a, T>,
    /// The executed discrete actions.
    pub k: &'a [usize],
    /// Their parameters, B x X.
    pub x: ArrayView2<'a, T>,
    /// s' - s, B x state.
    pub delta: ArrayView2<'a, T>,
}

/// HyAR's representation: the embedding table, the conditional VAE and its optimiser.
/// E_zeta, one row per discrete action.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(bound = "")]
pub struct ActionRepr<T: Float> {
    /// The sizes it was built for (from the env).
    pub dims: ReprDims,
    /// Its `[repr]` settings.
    pub cfg: ReprConfig,
    /// E_zeta, one row per discrete action.
    pub embedding: Embedding<T>,
    /// q_phi.
    pub encoder: Encoder<T>,
    /// p_psi with the dynamics head.
    pub decoder: Decoder<T>,
    /// One Adam over every tensor.
    pub adam: Adam<T>,
    /// Optimiser steps taken.
    pub steps: u64,
    #[serde(skip)]
    scratch: Scratch<T>,
}

#[derive(Clone, Debug, Default)]
struct Scratch<T> {
    e: Buf<T>,
    eps: Buf<T>,
    z: Buf<T>,
    d_recon: Buf<T>,
    d_dyn: Buf<T>,
    d_mu: Buf<T>,
    d_log_std: Buf<T>,
    d_e: Buf<T>,
    /// The LSC pass: both samples' noise and the first sample's z for all M rows.
    lsc_eps: Buf<T>,
    lsc_eps2: Buf<T>,
    lsc_z: Buf<T>,
}

impl<T: Float> ActionRepr<T> {
    /// A new model (PyTorch-default init) for `dims` and `cfg`.
    pub fn new(dims: ReprDims, cfg: ReprConfig, rng: &mut Rng) -> Result<Self> {
        dims.check()?;
        cfg.check()?;
        let embedding = Embedding::new(dims.num_actions, cfg.embed_dim, cfg.embedding_tanh, rng);
        let encoder = Encoder::new(&dims, &cfg, rng)?;
        let decoder = Decoder::new(&dims, &cfg, rng)?;
        let adam = Adam::with(cfg.lr, 0.9, 0.999, 1e-8, cfg.adam_reset)?;
        Ok(ActionRepr {
            dims,
            cfg,
            embedding,
            encoder,
            decoder,
            adam,
            steps: 0,
            scratch: Scratch::default(),
        })
    }

    /// Call after deserialising: rebuilds caches that are not saved.
    pub fn restore(&mut self) {
        self.visit_mut(&mut |p| p.restore_grad());
        self.embedding.refresh();
    }

    /// A fork's training schedule (`Run::reconfigure`): the learning rate, the refresh cadence
    /// (`update_every_episodes`, 0 freezing the model from here on) and the LSC range, which the
    /// next refresh of the bounds uses. Every other setting stays the one the model was built under.
    pub fn set_schedule(&mut self, cfg: &ReprConfig) -> Result<()> {
        cfg.check()?;
        self.cfg.lr = cfg.lr;
        self.adam.lr = cfg.lr;
        self.cfg.update_every_episodes = cfg.update_every_episodes;
        self.cfg.lsc_range_pct = cfg.lsc_range_pct;
        Ok(())
    }

    fn check_batch(&self, b: &ReprBatch<T>) -> Result<()> {
        let n = b.s.nrows();
        let c = &self.dims;
        if b.s.ncols() != c.state_dim
            || b.x.dim() != (n, c.param_dim)
            || b.delta.dim() != (n, c.state_dim)
            || b.k.len() != n
        {
            return Err(Error::shape(
                "repr batch",
                format!("s, delta B x {}, x B x {}, k of length B", c.state_dim, c.param_dim),
                format!(
                    "s {:?}, x {:?}, delta {:?}, k {}",
                    b.s.dim(),
                    b.x.dim(),
                    b.delta.dim(),
                    b.k.len()
                ),
            ));
        }
        if let Some(&bad) = b.k.iter().find(|&&k| k >= c.num_actions) {
            return Err(Error::shape(
                "repr batch",
                format!("k < {}", c.num_actions),
                format!("k = {bad}"),
            ));
        }
        Ok(())
    }

    /// Forward and backward of L_HyAR (Eq. 12) with the given reparameterisation noise `eps`
    /// (B x d2); gradients are ACCUMULATED into every tensor. Returns the loss terms.
    pub fn loss_backward(&mut self, batch: ReprBatch<T>, eps: ArrayView2<T>) -> Result<LossParts> {
        self.check_batch(&batch)?;
        let n = batch.s.nrows();
        let w = self.cfg.loss();
        let sc = &mut self.scratch;
        self.embedding.gather(batch.k, sc.e.rows(n, self.cfg.embed_dim));
        // Eq. 4: z ~ q_phi(. | x_k, s, e_k), then decode with the true e_k.
        self.encoder.forward(batch.s, sc.e.view(), batch.x, eps)?;
        self.decoder.forward(self.encoder.z(), batch.s, sc.e.view())?;
        // Eq. 5 and 11.
        let rec = loss::squared_error(
            self.decoder.recon(),
            batch.x,
            w.reconstruction,
            w.reduction,
            &mut sc.d_recon,
        );
        let dyn_ = loss::squared_error(
            self.decoder.dynamics(),
            batch.delta,
            w.dynamics,
            w.reduction,
            &mut sc.d_dyn,
        );
        let enc = &self.encoder;
        let kl = loss::kl_divergence(
            enc.mu(),
            enc.log_std(),
            enc.std(),
            w.kl,
            w.reduction,
            &mut sc.d_mu,
            &mut sc.d_log_std,
        );
        self.decoder.backward(sc.d_recon.view(), sc.d_dyn.view())?;
        // Reparameterisation: z = mu + std * eps, std = exp(log_std).
        let dz = self.decoder.d_latent();
        sc.d_mu.view_mut().zip_mut_with(&dz, |g, &d| *g += d);
        Zip::from(&mut sc.d_log_std.view_mut())
            .and(&dz)
            .and(&eps)
            .and(&self.encoder.std())
            .for_each(|g, &d, &ep, &s| *g += d * ep * s);
        let de_enc = self.encoder.backward(sc.d_mu.view(), sc.d_log_std.view())?;
        // e_k conditions both networks: its gradients add before going through tanh.
        let mut de = sc.d_e.rows(n, self.cfg.embed_dim);
        de.assign(&de_enc);
        de += &self.decoder.d_embedding();
        self.embedding.accumulate_grad(batch.k, sc.d_e.view());
        Ok(LossParts::weighted(&w, dyn_, rec, kl))
    }

    /// One optimiser step on a batch (algorithms spec 2.4, 2.5). A non-finite loss is an error and the
    /// parameters are left untouched.
    pub fn train_step(&mut self, batch: ReprBatch<T>, rng: &mut Rng) -> Result<LossParts> {
        let n = batch.s.nrows();
        let d2 = self.cfg.latent_dim;
        let mut eps = std::mem::take(&mut self.scratch.eps);
        eps.rows(n, d2).mapv_inplace(|_| T::from_f64(rng.normal()));
        self.zero_grad();
        let parts = self.loss_backward(batch, eps.view());
        self.scratch.eps = eps;
        let parts = parts?;
        Error::check_finite("representation loss", parts.total, self.steps)?;
        let mut adam = std::mem::replace(&mut self.adam, Adam::new(1.0).expect("valid"));
        adam.step(self);
        self.adam = adam;
        self.embedding.refresh();
        self.steps += 1;
        Ok(parts)
    }

    /// Decode latent actions (algorithms spec 3, paper Eq. 6): k = nearest row of tanh(E) to e;
    /// z = LSC map of the actor-space z_a; x = decoder reconstruction head at `(z, s, tanh(E[k]))`.
    /// Writes k into `k_out` and returns x (B x X, each row in (-1, 1)).
    pub fn decode(
        &mut self,
        s: ArrayView2<T>,
        e: ArrayView2<T>,
        z_actor: ArrayView2<T>,
        bounds: &LatentBounds<T>,
        k_out: &mut [usize],
    ) -> Result<ArrayView2<'_, T>> {
        let n = s.nrows();
        if e.dim() != (n, self.cfg.embed_dim) || z_actor.dim() != (n, self.cfg.latent_dim) || k_out.len() != n {
            return Err(Error::shape(
                "decode",
                format!(
                    "e B x {}, z B x {}, k of length B",
                    self.cfg.embed_dim, self.cfg.latent_dim
                ),
                format!("e {:?}, z {:?}, k {}", e.dim(), z_actor.dim(), k_out.len()),
            ));
        }
        self.embedding.nearest(e, k_out);
        let sc = &mut self.scratch;
        self.embedding.gather(k_out, sc.e.rows(n, self.cfg.embed_dim));
        bounds.to_latent(z_actor, sc.z.rows(n, self.cfg.latent_dim));
        self.decoder.forward_recon(sc.z.view(), s, sc.e.view())
    }

    /// The dynamics head's delta_hat (predicted s' - s, B x state) for the hybrid actions that
    /// latent actions decode to: the decoder at `(LSC map of z_actor, s, tanh(E[k]))`, with k as
    /// [`decode`](Self::decode) chose it. What the paper's t-SNE colours latent actions by (App. C).
    pub fn predict_dynamics(
        &mut self,
        s: ArrayView2<T>,
        k: &[usize],
        z_actor: ArrayView2<T>,
        bounds: &LatentBounds<T>,
    ) -> Result<ArrayView2<'_, T>> {
        let n = s.nrows();
        if z_actor.dim() != (n, self.cfg.latent_dim) {
            return Err(Error::shape(
                "predict_dynamics",
                format!("z B x {}", self.cfg.latent_dim),
                format!("z {:?}", z_actor.dim()),
            ));
        }
        self.gather_conditions(n, k)?;
        let sc = &mut self.scratch;
        bounds.to_latent(z_actor, sc.z.rows(n, self.cfg.latent_dim));
        self.decoder.forward_dynamics(sc.z.view(), s, sc.e.view())
    }

    /// Encode hybrid actions into latent z = mu + std * eps (z-space, before any LSC map), with
    /// fresh noise. Returns z (B x d2).
    pub fn encode(
        &mut self,
        s: ArrayView2<T>,
        k: &[usize],
        x: ArrayView2<T>,
        rng: &mut Rng,
    ) -> Result<ArrayView2<'_, T>> {
        self.gather_conditions(s.nrows(), k)?;
        let sc = &mut self.scratch;
        sc.eps
            .rows(s.nrows(), self.cfg.latent_dim)
            .mapv_inplace(|_| T::from_f64(rng.normal()));
        self.encoder.forward(s, sc.e.view(), x, sc.eps.view())?;
        Ok(self.encoder.z())
    }

    /// e_k of the batch's actions into the scratch buffer, checking k's length.
    fn gather_conditions(&mut self, n: usize, k: &[usize]) -> Result<()> {
        if k.len() != n {
            return Err(Error::shape(
                "encode",
                format!("k of length {n}"),
                format!("{}", k.len()),
            ));
        }
        self.embedding.gather(k, self.scratch.e.rows(n, self.cfg.embed_dim));
        Ok(())
    }

    /// `encode` with the reparameterisation noise given (B x d2).
    pub fn encode_with_noise(
        &mut self,
        s: ArrayView2<T>,
        k: &[usize],
        x: ArrayView2<T>,
        eps: ArrayView2<T>,
    ) -> Result<ArrayView2<'_, T>> {
        self.gather_conditions(s.nrows(), k)?;
        self.encoder.forward(s, self.scratch.e.view(), x, eps)?;
        Ok(self.encoder.z())
    }

    /// The LSC pass (algorithms spec 4, paper App. A): encode M transitions with fresh noise, take the
    /// central `range_pct` % of each latent dimension as the bounds, and measure the dynamics
    /// reference loss D_ref = mean (delta_hat - delta)^2 with the VAE's own new sample.
    ///
    /// M = 5000 rows at once would leave every 256-wide activation (5 MB) outside the core's
    /// cache, so the rows go through encoder and decoder in chunks of `LSC_CHUNK`. Nothing
    /// depends on the chunking: both samples' noise is drawn up front in the order a
    /// whole-batch pass draws it (the first sample for every row, then the second), each row's
    /// products do not depend on the other rows, and the squared errors are summed row by row.
    pub fn latent_bounds(
        &mut self,
        batch: ReprBatch<T>,
        range_pct: f64,
        rng: &mut Rng,
    ) -> Result<(LatentBounds<T>, f64)> {
        self.latent_bounds_in_chunks(batch, range_pct, rng, LSC_CHUNK)
    }

    /// `latent_bounds` with `chunk` rows at a time (the benchmark compares chunk sizes; the
    /// result is the same for any chunk of more than a few rows).
    pub fn latent_bounds_in_chunks(
        &mut self,
        batch: ReprBatch<T>,
        range_pct: f64,
        rng: &mut Rng,
        chunk: usize,
    ) -> Result<(LatentBounds<T>, f64)> {
        self.check_batch(&batch)?;
        let (n, d2) = (batch.s.nrows(), self.cfg.latent_dim);
        let sc = &mut self.scratch;
        sc.lsc_eps.rows(n, d2).mapv_inplace(|_| T::from_f64(rng.normal()));
        sc.lsc_eps2.rows(n, d2).mapv_inplace(|_| T::from_f64(rng.normal()));
        sc.lsc_z.rows(n, d2);
        let mut sum = 0.0;
        let chunks = n.div_ceil(chunk.max(1)).max(1);
        for c in 0..chunks {
            // Near-equal chunks, so no tail is small enough to take the few-row kernels.
            let rows = (c * n / chunks)..((c + 1) * n / chunks);
            let s = batch.s.slice(ndarray::s![rows.clone(), ..]);
            let x = batch.x.slice(ndarray::s![rows.clone(), ..]);
            let delta = batch.delta.slice(ndarray::s![rows.clone(), ..]);
            let m = rows.len();
            self.embedding
                .gather(&batch.k[rows.clone()], sc.e.rows(m, self.cfg.embed_dim));
            let eps = sc.lsc_eps.view().slice_move(ndarray::s![rows.clone(), ..]);
            self.encoder.forward(s, sc.e.view(), x, eps)?;
            sc.lsc_z
                .view_mut()
                .slice_mut(ndarray::s![rows.clone(), ..])
                .assign(&self.encoder.z());
            // The second sample: mu and std depend only on the inputs, so only the noise is new.
            let mut z = sc.z.rows(m, d2);
            Zip::from(&mut z)
                .and(&self.encoder.mu())
                .and(&self.encoder.std())
                .and(&sc.lsc_eps2.view().slice_move(ndarray::s![rows, ..]))
                .for_each(|z, &mu, &sd, &ep| *z = mu + sd * ep);
            let d_hat = self.decoder.forward_dynamics(sc.z.view(), s, sc.e.view())?;
            Zip::from(&d_hat).and(&delta).for_each(|&p, &t| {
                let d = (p - t).to_f64();
                sum += d * d;
            });
        }
        let bounds = LatentBounds::from_samples(sc.lsc_z.view(), range_pct)?;
        Ok((bounds, sum / batch.delta.len() as f64))
    }
}

/// Rows per chunk of the LSC pass: a 128-256 row chunk keeps the encoder's and decoder's
/// activations in the core's L2 cache.
const LSC_CHUNK: usize = 256;

crate::impl_module!(ActionRepr {
    embedding,
    encoder,
    decoder
});
