//! Representation Shift Correction (paper Sec. 5, App. A; algorithms spec 5). The
//! representation keeps training while the RL buffer holds latent actions chosen under older
//! versions of it; before every critic update the stored latents are checked against the
//! current model and relabelled where they no longer mean the executed hybrid action.
//!
//! Discrete part: if the stored e no longer decodes to the executed k, use
//!   `e = clamp(tanh(E[k]) + clamp(N(0, sigma^2), -c, c), -1, 1)`
//! (with raw embedding rows, `E[k]` in place of `tanh(E[k])`).
//! Continuous part: predict delta_hat from the stored z; if the per-sample mean squared error
//! against the observed s' - s is at least `threshold_mult` * D_ref, replace z by the
//! encoding of the executed x_k, mapped back to actor space by the LSC inverse.

use crate::error::{Error, Result};
use crate::float::Float;
use crate::nn::Buf;
use crate::repr::lsc::LatentBounds;
use crate::repr::model::ActionRepr;
use crate::rng::Rng;
use crate::validate::Keys;
use ndarray::{ArrayView2, Zip};
use serde::{Deserialize, Serialize};

/// RSC's settings, inside the learner's section (`[td3.rsc]`, `[ddpg.rsc]`; algorithms spec 5).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RscConfig {
    /// Off: the stored latents are used as they are.
    pub enabled: bool,
    /// Relabel z when the dynamics error is at least this multiple of D_ref (CODE 5, PAPER 4).
    pub threshold_mult: f64,
    /// Std of the noise added to `e_k = tanh(E[k])` for a relabelled e (0.1).
    pub disc_noise_std: f64,
    /// That noise is clipped to +-this (CODE 0.5).
    pub disc_noise_clip: f64,
    /// Map the stored actor-space z through LSC before the dynamics check. The CODE feeds it
    /// unmapped (false), a quirk kept by default.
    pub lsc_map_in_check: bool,
}

impl Default for RscConfig {
    fn default() -> Self {
        RscConfig {
            enabled: true,
            threshold_mult: 5.0,
            disc_noise_std: 0.1,
            disc_noise_clip: 0.5,
            lsc_map_in_check: false,
        }
    }
}

impl RscConfig {
    /// Every value usable, or a typed error naming `<section>.<key>`.
    pub fn check(&self, section: &str) -> Result<()> {
        let k = Keys::new(section);
        k.non_negative("threshold_mult", self.threshold_mult)?;
        k.non_negative("disc_noise_std", self.disc_noise_std)?;
        k.non_negative("disc_noise_clip", self.disc_noise_clip)
    }
}

/// What RSC needs besides the batch: the current representation, the LSC bounds of z (and of
/// e when the PAPER's variant constrains e too) and the dynamics reference loss D_ref.
pub struct Rsc<'a, T: Float> {
    /// The representation as it is now.
    pub repr: &'a mut ActionRepr<T>,
    /// LSC bounds of z.
    pub bounds: &'a LatentBounds<T>,
    /// LSC bounds of e, when the PAPER's variant constrains e.
    pub e_bounds: Option<&'a LatentBounds<T>>,
    /// D_ref, the dynamics loss the threshold multiplies.
    pub d_ref: f64,
}

/// A stored minibatch as RSC sees it (actor-space e and z_a as they were stored).
#[derive(Clone, Copy, Debug)]
pub struct RscBatch<'a, T> {
    /// B x state.
    pub s: ArrayView2<'a, T>,
    /// The executed discrete actions.
    pub k: &'a [usize],
    /// Their executed parameters, B x X.
    pub x: ArrayView2<'a, T>,
    /// The stored actor-space e, B x d1.
    pub e: ArrayView2<'a, T>,
    /// The stored actor-space z_a, B x d2.
    pub z: ArrayView2<'a, T>,
    /// s' - s, B x state.
    pub delta: ArrayView2<'a, T>,
}

/// Counts from the last relabelling.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RscStats {
    /// Rows whose e was replaced (steps 1-4).
    pub discrete_relabelled: usize,
    /// Rows whose z was replaced (steps 5-8).
    pub continuous_relabelled: usize,
}

/// Relabelling with reusable buffers.
#[derive(Clone, Debug, Default)]
pub struct Relabeler<T> {
    e: Buf<T>,
    z: Buf<T>,
    e_tab: Buf<T>,
    e_lat: Buf<T>,
    z_check: Buf<T>,
    err: Vec<f64>,
    k_old: Vec<usize>,
    /// The rows that fail the dynamics check, and their (s, k, x, eps) gathered for encoding.
    stale: Vec<usize>,
    k_stale: Vec<usize>,
    eps: Buf<T>,
    s_stale: Buf<T>,
    x_stale: Buf<T>,
    eps_stale: Buf<T>,
    /// Counts of the last call.
    pub stats: RscStats,
}

impl<T: Float> Relabeler<T> {
    /// Empty buffers, sized at the first call.
    pub fn new() -> Self {
        Relabeler {
            e: Buf::new(),
            z: Buf::new(),
            e_tab: Buf::new(),
            e_lat: Buf::new(),
            z_check: Buf::new(),
            err: Vec::new(),
            k_old: Vec::new(),
            stale: Vec::new(),
            k_stale: Vec::new(),
            eps: Buf::new(),
            s_stale: Buf::new(),
            x_stale: Buf::new(),
            eps_stale: Buf::new(),
            stats: RscStats::default(),
        }
    }

    /// Relabel a batch; afterwards `e()` and `z()` hold the latents the critic regresses on,
    /// both clamped to [-1, 1].
    pub fn relabel(&mut self, cfg: &RscConfig, mut ctx: Rsc<'_, T>, batch: RscBatch<T>, rng: &mut Rng) -> Result<()> {
        check_batch(&ctx, &batch)?;
        let (n, d1, d2) = (batch.s.nrows(), batch.e.ncols(), batch.z.ncols());
        self.stats = RscStats::default();
        self.e.rows(n, d1).assign(&batch.e);
        self.z.rows(n, d2).assign(&batch.z);
        if cfg.enabled {
            ctx.repr.embedding.gather(batch.k, self.e_tab.rows(n, d1));
            self.relabel_discrete(cfg, &mut ctx, &batch, rng);
            self.relabel_continuous(cfg, &mut ctx, &batch, rng)?;
        }
        // Step 9.
        let (one, lo) = (T::one(), -T::one());
        Zip::from(&mut self.e.view_mut()).for_each(|v| *v = v.clamp_to(lo, one));
        Zip::from(&mut self.z.view_mut()).for_each(|v| *v = v.clamp_to(lo, one));
        Ok(())
    }

    /// Steps 1-4: a stored e whose nearest embedding is no longer the executed k is replaced
    /// by k's current embedding plus clipped noise (`e_tab` holds the batch's embeddings).
    fn relabel_discrete(&mut self, cfg: &RscConfig, ctx: &mut Rsc<'_, T>, batch: &RscBatch<T>, rng: &mut Rng) {
        let (repr, e_bounds) = (&mut *ctx.repr, ctx.e_bounds);
        let (n, d1) = (batch.s.nrows(), batch.e.ncols());
        let (one, lo) = (T::one(), -T::one());
        self.k_old.resize(n, 0);
        // With LSC on e (the PAPER's variant) the stored actor-space e is mapped first.
        match e_bounds {
            Some(eb) => {
                eb.to_latent(batch.e, self.e_lat.rows(n, d1));
                repr.embedding.nearest(self.e_lat.view(), &mut self.k_old);
            }
            None => repr.embedding.nearest(batch.e, &mut self.k_old),
        }
        let clip = cfg.disc_noise_clip;
        let squash = repr.embedding.squash;
        for r in 0..n {
            // The noise is drawn for every row, as the CODE does, so the stream does not
            // depend on which rows are relabelled.
            let mut e_row = self.e.view_mut();
            let relabel = self.k_old[r] != batch.k[r];
            for j in 0..d1 {
                let noise = (rng.normal() * cfg.disc_noise_std).clamp(-clip, clip);
                if relabel {
                    // Step 9 clamps e to the actor's [-1, 1]. With LSC on e the relabelled e
                    // lives in the latent space and is mapped back first; tanh rows are
                    // clamped to their own [-1, 1] before that map, as the CODE clamps them.
                    let mut v = self.e_tab.view()[[r, j]] + T::from_f64(noise);
                    if let Some(eb) = e_bounds {
                        if squash {
                            v = v.clamp_to(lo, one);
                        }
                        v = eb.to_actor_value(j, v);
                    }
                    e_row[[r, j]] = v;
                }
            }
            if relabel {
                self.stats.discrete_relabelled += 1;
            }
        }
    }

    /// Steps 5-8: a stored z whose predicted dynamics miss the observed s' - s by at least
    /// `threshold_mult * d_ref` is replaced by the current encoding of the executed (k, x_k).
    fn relabel_continuous(
        &mut self,
        cfg: &RscConfig,
        ctx: &mut Rsc<'_, T>,
        batch: &RscBatch<T>,
        rng: &mut Rng,
    ) -> Result<()> {
        let (repr, bounds) = (&mut *ctx.repr, ctx.bounds);
        let (n, d2) = (batch.s.nrows(), batch.z.ncols());
        let z_check = if cfg.lsc_map_in_check {
            bounds.to_latent(batch.z, self.z_check.rows(n, d2));
            self.z_check.view()
        } else {
            batch.z
        };
        let d_hat = repr.decoder.forward_dynamics(z_check, batch.s, self.e_tab.view())?;
        self.err.clear();
        for (p, t) in d_hat.rows().into_iter().zip(batch.delta.rows()) {
            let sq: f64 = p.iter().zip(t.iter()).map(|(&a, &b)| (a - b).to_f64().powi(2)).sum();
            self.err.push(sq / p.len() as f64);
        }
        let threshold = cfg.threshold_mult * ctx.d_ref;
        // The CODE encodes the whole batch and keeps the stale rows. The noise is drawn for
        // every row (so the stream does not depend on which rows are stale), but only the
        // stale rows (a few per cent) go through the encoder.
        self.eps.rows(n, d2).mapv_inplace(|_| T::from_f64(rng.normal()));
        self.stale.clear();
        self.stale.extend((0..n).filter(|&r| self.err[r] >= threshold));
        let m = self.stale.len();
        if m == 0 {
            return Ok(());
        }
        // Sized for the whole batch once, so a varying m never reallocates.
        self.s_stale.rows(n, batch.s.ncols());
        self.x_stale.rows(n, batch.x.ncols());
        self.eps_stale.rows(n, d2);
        let (mut s_st, mut x_st) = (
            self.s_stale.rows(m, batch.s.ncols()),
            self.x_stale.rows(m, batch.x.ncols()),
        );
        let mut eps_st = self.eps_stale.rows(m, d2);
        self.k_stale.clear();
        for (i, &r) in self.stale.iter().enumerate() {
            s_st.row_mut(i).assign(&batch.s.row(r));
            x_st.row_mut(i).assign(&batch.x.row(r));
            eps_st.row_mut(i).assign(&self.eps.view().row(r));
            self.k_stale.push(batch.k[r]);
        }
        let z_enc = repr.encode_with_noise(
            self.s_stale.view(),
            &self.k_stale,
            self.x_stale.view(),
            self.eps_stale.view(),
        )?;
        let mut z = self.z.view_mut();
        for (i, &r) in self.stale.iter().enumerate() {
            bounds.to_actor(
                z_enc.slice(ndarray::s![i..i + 1, ..]),
                z.slice_mut(ndarray::s![r..r + 1, ..]),
            );
        }
        self.stats.continuous_relabelled += m;
        Ok(())
    }

    /// The relabelled (and clamped) e of the last call.
    pub fn e(&self) -> ArrayView2<'_, T> {
        self.e.view()
    }
    /// The relabelled (and clamped) z of the last call.
    pub fn z(&self) -> ArrayView2<'_, T> {
        self.z.view()
    }
}

/// Every batch tensor has B rows and z the bounds' width.
fn check_batch<T: Float>(ctx: &Rsc<'_, T>, batch: &RscBatch<T>) -> Result<()> {
    let n = batch.s.nrows();
    let b = &batch;
    if b.k.len() != n || b.e.nrows() != n || b.z.nrows() != n || b.z.ncols() != ctx.bounds.dim() {
        return Err(Error::shape(
            "rsc batch",
            format!("B rows everywhere, z B x {}", ctx.bounds.dim()),
            format!(
                "s {:?}, k {}, e {:?}, z {:?}",
                b.s.dim(),
                b.k.len(),
                b.e.dim(),
                b.z.dim()
            ),
        ));
    }
    Ok(())
}
