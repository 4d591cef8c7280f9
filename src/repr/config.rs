//! Configuration of the hybrid action representation model. Defaults follow the official
//! code (algorithms spec 2); every PAPER alternative is a field.

use crate::error::Result;
use crate::validate::Keys;
use serde::{Deserialize, Serialize};

/// How the condition features c = ReLU(L_c[s, e_k]) meet the input features h.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Fusion {
    /// u = c * h, element-wise (paper Table 5; CODE).
    Product,
    /// u = [c, h] (paper Table 8 ablation).
    Concat,
}

/// Where the dynamics prediction branches off the decoder.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DynamicsHead {
    /// An extra 256 ReLU layer after the decoder body, then the prediction (paper Sec. 4.2).
    Cascaded,
    /// The prediction read directly off the decoder body, beside the reconstruction head
    /// (paper Table 8 ablation).
    Parallel,
}

/// Per-term reduction of the loss.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Reduction {
    /// Mean over every element of the batch tensor (CODE).
    Mean,
    /// Squared norm (or KL) summed over dimensions, mean over the batch (PAPER Eq. 5, 11).
    Sum,
}

/// The weights and reduction of L_HyAR's three terms (Eq. 12).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct LossWeights {
    /// Weight of the dynamics term.
    pub dynamics: f64,
    /// Weight of the reconstruction term.
    pub reconstruction: f64,
    /// Weight of the KL term.
    pub kl: f64,
    /// How each term is reduced over the batch.
    pub reduction: Reduction,
}

impl LossWeights {
    /// CODE: 1 * L_dyn + 2 * L_rec + 0.5 * L_KL, per-element means.
    pub const CODE: LossWeights = LossWeights {
        dynamics: 1.0,
        reconstruction: 2.0,
        kl: 0.5,
        reduction: Reduction::Mean,
    };
    /// PAPER Eq. 12 with beta = 10: ||x - x_hat||^2 + 0.5 KL + 10 ||delta - delta_hat||^2.
    pub const PAPER: LossWeights = LossWeights {
        dynamics: 10.0,
        reconstruction: 1.0,
        kl: 0.5,
        reduction: Reduction::Sum,
    };
}

/// The sizes a representation is built for; they come from the env, not from the config.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct ReprDims {
    /// Observation dimension.
    pub state_dim: usize,
    /// K, the number of discrete actions.
    pub num_actions: usize,
    /// X = max_k P_k, width of the (zero-padded) parameter vector.
    pub param_dim: usize,
}

impl ReprDims {
    /// The dims for an env with `state_dim` observations and `param_sizes[k]` parameters per
    /// discrete action k (X = max_k P_k, at least 1: a padded column when no action has any).
    pub fn of_env(state_dim: usize, param_sizes: &[usize]) -> Self {
        ReprDims {
            state_dim,
            num_actions: param_sizes.len(),
            param_dim: param_sizes.iter().copied().max().unwrap_or(0).max(1),
        }
    }
}

/// HyAR's `[repr]` section: the representation model and its training schedule. Defaults are
/// the official code's (algorithms spec 2); every PAPER alternative and Table 8 ablation is a
/// field.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ReprConfig {
    /// d1, embedding width (CODE 6; Catch Point 4). Table 8 ablation: 3 / 6 / 12.
    pub embed_dim: usize,
    /// d2, latent z width (CODE 6; Catch Point 4).
    pub latent_dim: usize,
    /// Hidden width of every layer (256).
    pub hidden: usize,
    /// How the condition meets the input features (Table 8: product or concatenation).
    pub fusion: Fusion,
    /// Where the dynamics prediction branches off the decoder (Table 8: cascaded or parallel).
    pub dynamics_head: DynamicsHead,
    /// Weight of the dynamics term L_Dyn (Eq. 12's beta; CODE 1, PAPER 10).
    pub w_dynamics: f64,
    /// Weight of the reconstruction term L_Recon (CODE 2, PAPER 1).
    pub w_reconstruction: f64,
    /// Weight of the KL term (0.5).
    pub w_kl: f64,
    /// Per-element means (CODE) or sums over dimensions (PAPER).
    pub reduction: Reduction,
    /// Adam learning rate (1e-4).
    pub lr: f64,
    /// Reset Adam's state before every VAE step, as the CODE does (algorithms spec 2.5).
    pub adam_reset: bool,
    /// Use `tanh(E[k])` as the embedding of action k (CODE) or the raw row `E[k]` (PAPER,
    /// algorithms spec 3 and 10, item 3), in the VAE conditions, the nearest-neighbour decoding
    /// and the relabelling.
    pub embedding_tanh: bool,
    /// The encoder's log_std is clamped to [log_std_min, log_std_max] (CODE [-4, 15]).
    pub log_std_min: f64,
    /// Upper end of the log_std clamp.
    pub log_std_max: f64,
    /// VAE batch size (64).
    pub batch_size: usize,
    /// Pre-training: at least this many steps, then the early stop (algorithms spec 2.7).
    pub pretrain_steps: u64,
    /// One VAE step every this many training episodes (0: the representation stays fixed
    /// after pre-training, the "fixed" ablation).
    pub update_every_episodes: u64,
    /// ... from this training episode on (CODE 1000).
    pub update_start_episode: u64,
    /// LSC: central range c in percent (96) ...
    pub lsc_range_pct: f64,
    /// ... over this many encoded samples (5000).
    pub lsc_samples: usize,
    /// Apply LSC to the embedding part e too (PAPER); the CODE constrains z only.
    pub lsc_rescale_e: bool,
}

impl Default for ReprConfig {
    fn default() -> Self {
        let w = LossWeights::CODE;
        ReprConfig {
            embed_dim: 6,
            latent_dim: 6,
            hidden: 256,
            fusion: Fusion::Product,
            dynamics_head: DynamicsHead::Cascaded,
            w_dynamics: w.dynamics,
            w_reconstruction: w.reconstruction,
            w_kl: w.kl,
            reduction: w.reduction,
            lr: 1e-4,
            adam_reset: true,
            embedding_tanh: true,
            log_std_min: -4.0,
            log_std_max: 15.0,
            batch_size: 64,
            pretrain_steps: 5000,
            update_every_episodes: 10,
            update_start_episode: 1000,
            lsc_range_pct: 96.0,
            lsc_samples: 5000,
            lsc_rescale_e: false,
        }
    }
}

impl ReprConfig {
    /// The CODE's defaults with embedding width d1 and latent width d2.
    pub fn sized(embed_dim: usize, latent_dim: usize) -> Self {
        ReprConfig {
            embed_dim,
            latent_dim,
            ..ReprConfig::default()
        }
    }

    /// The loss's weights and reduction (Eq. 12).
    pub fn loss(&self) -> LossWeights {
        LossWeights {
            dynamics: self.w_dynamics,
            reconstruction: self.w_reconstruction,
            kl: self.w_kl,
            reduction: self.reduction,
        }
    }

    /// The same config with the loss `w` (e.g. [`LossWeights::PAPER`]).
    pub fn with_loss(mut self, w: LossWeights) -> Self {
        self.w_dynamics = w.dynamics;
        self.w_reconstruction = w.reconstruction;
        self.w_kl = w.kl;
        self.reduction = w.reduction;
        self
    }

    /// Every value usable, or a typed error naming the key.
    pub fn check(&self) -> Result<()> {
        let k = Keys::new("repr");
        k.size("embed_dim", self.embed_dim)?;
        k.size("latent_dim", self.latent_dim)?;
        k.size("hidden", self.hidden)?;
        k.non_negative("w_dynamics", self.w_dynamics)?;
        k.non_negative("w_reconstruction", self.w_reconstruction)?;
        k.non_negative("w_kl", self.w_kl)?;
        k.positive("lr", self.lr)?;
        k.require(
            "log_std_min",
            self.log_std_min.is_finite() && self.log_std_max.is_finite() && self.log_std_min < self.log_std_max,
            format!(
                "need finite log_std_min < log_std_max, got [{}, {}]",
                self.log_std_min, self.log_std_max
            ),
        )?;
        k.size("batch_size", self.batch_size)?;
        k.above_at_most("lsc_range_pct", self.lsc_range_pct, 0.0, 100.0)?;
        k.size("lsc_samples", self.lsc_samples)
    }
}

impl ReprDims {
    /// Every size at least 1, or a typed error naming it.
    pub fn check(&self) -> Result<()> {
        let k = Keys::new("repr");
        k.size("state_dim", self.state_dim)?;
        k.size("num_actions", self.num_actions)?;
        k.size("param_dim", self.param_dim)
    }
}
