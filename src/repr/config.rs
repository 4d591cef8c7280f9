//! Configuration of the hybrid action representation model. Defaults follow the official
//! code (algorithms spec 2); every PAPER alternative is a field.

use crate::error::{Error, Result};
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

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct LossWeights {
    pub dynamics: f64,
    pub reconstruction: f64,
    pub kl: f64,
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

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ReprConfig {
    /// Observation dimension.
    pub state_dim: usize,
    /// K, the number of discrete actions.
    pub num_actions: usize,
    /// X = max_k P_k, width of the (zero-padded) parameter vector.
    pub param_dim: usize,
    /// d1, embedding width.
    pub embed_dim: usize,
    /// d2, latent z width.
    pub latent_dim: usize,
    /// Hidden width of every layer (256).
    pub hidden: usize,
    pub fusion: Fusion,
    pub dynamics_head: DynamicsHead,
    /// log_std is clamped to [min, max] (CODE [-4, 15]).
    pub log_std_min: f64,
    pub log_std_max: f64,
    pub loss: LossWeights,
    /// Adam learning rate (1e-4).
    pub lr: f64,
    /// Reset Adam's state before every step, as the CODE does (algorithms spec 2.5).
    pub adam_reset: bool,
    /// Use `tanh(E[k])` as the embedding of action k (CODE) or the raw row `E[k]` (PAPER,
    /// algorithms spec 3 and 10, item 3), in the VAE conditions, the nearest-neighbour decoding and the relabelling.
    pub embedding_tanh: bool,
}

impl ReprConfig {
    /// CODE defaults for the given sizes.
    pub fn new(state_dim: usize, num_actions: usize, param_dim: usize, embed_dim: usize, latent_dim: usize) -> Self {
        ReprConfig {
            state_dim,
            num_actions,
            param_dim,
            embed_dim,
            latent_dim,
            hidden: 256,
            fusion: Fusion::Product,
            dynamics_head: DynamicsHead::Cascaded,
            log_std_min: -4.0,
            log_std_max: 15.0,
            loss: LossWeights::CODE,
            lr: 1e-4,
            adam_reset: true,
            embedding_tanh: true,
        }
    }

    pub fn check(&self) -> Result<()> {
        for (field, v) in [
            ("state_dim", self.state_dim),
            ("num_actions", self.num_actions),
            ("param_dim", self.param_dim),
            ("embed_dim", self.embed_dim),
            ("latent_dim", self.latent_dim),
            ("hidden", self.hidden),
        ] {
            if v == 0 {
                return Err(Error::config(format!("repr.{field}"), "must be at least 1"));
            }
        }
        if !(self.log_std_min.is_finite() && self.log_std_max.is_finite() && self.log_std_min < self.log_std_max) {
            return Err(Error::config(
                "repr.log_std_min/log_std_max",
                format!(
                    "need finite min < max, got [{}, {}]",
                    self.log_std_min, self.log_std_max
                ),
            ));
        }
        for (field, w) in [
            ("loss.dynamics", self.loss.dynamics),
            ("loss.reconstruction", self.loss.reconstruction),
            ("loss.kl", self.loss.kl),
        ] {
            if !(w.is_finite() && w >= 0.0) {
                return Err(Error::config(
                    format!("repr.{field}"),
                    format!("weight must be finite and >= 0, got {w}"),
                ));
            }
        }
        if !(self.lr.is_finite() && self.lr > 0.0) {
            return Err(Error::config("repr.lr", format!("must be positive, got {}", self.lr)));
        }
        Ok(())
    }
}
