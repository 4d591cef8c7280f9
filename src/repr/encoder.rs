//! Conditional encoder q_phi(z | x_k, s, e_k) (paper Eq. 4, Table 5; algorithms spec 2.2):
//!   c = ReLU(L_c [s, e_k]),  h = ReLU(L_x x_k),  u = c * h  (or [c, h]),
//!   u = ReLU(L_2 ReLU(L_1 u)),  mu = L_mu u,  log_std = clamp(L_ls u, -4, 15),
//!   z = mu + exp(log_std) * eps   (reparameterisation, eps ~ N(0, I) given by the caller).

use crate::error::{Error, Result};
use crate::float::Float;
use crate::nn::{Activation, Buf, Linear, Mlp};
use crate::repr::config::{Fusion, ReprConfig, ReprDims};
use crate::repr::fusion;
use crate::rng::Rng;
use ndarray::{ArrayView2, Zip, s};
use serde::{Deserialize, Serialize};

/// The conditional encoder q_phi(z | x_k, s, e_k) (paper Sec. 4.2).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(bound = "")]
pub struct Encoder<T: Float> {
    /// The condition layer on [s, e_k].
    pub cond: Linear<T>,
    /// The input layer on x_k.
    pub input: Linear<T>,
    /// The body after the fusion.
    pub body: Mlp<T>,
    /// The mean head.
    pub mu: Linear<T>,
    /// The log-std head (clamped).
    pub log_std: Linear<T>,
    fusion: Fusion,
    state_dim: usize,
    #[serde(skip)]
    cond_in: Buf<T>,
    #[serde(skip)]
    fused: Buf<T>,
    #[serde(skip)]
    d_fused: Buf<T>,
    #[serde(skip)]
    d_c: Buf<T>,
    #[serde(skip)]
    d_h: Buf<T>,
    #[serde(skip)]
    std: Buf<T>,
    #[serde(skip)]
    z: Buf<T>,
}

impl<T: Float> Encoder<T> {
    /// An encoder for the given sizes and settings.
    pub fn new(dims: &ReprDims, cfg: &ReprConfig, rng: &mut Rng) -> Result<Self> {
        let h = cfg.hidden;
        let fused = fusion::width(cfg.fusion, h);
        let clamp = Activation::Clamp {
            lo: cfg.log_std_min,
            hi: cfg.log_std_max,
        };
        Ok(Encoder {
            cond: Linear::new("encoder.cond", dims.state_dim + cfg.embed_dim, h, Activation::Relu, rng)?,
            input: Linear::new("encoder.input", dims.param_dim, h, Activation::Relu, rng)?,
            body: Mlp::new("encoder.body", &[fused, h, h], Activation::Relu, rng)?,
            mu: Linear::new("encoder.mu", h, cfg.latent_dim, Activation::Identity, rng)?,
            log_std: Linear::new("encoder.log_std", h, cfg.latent_dim, clamp, rng)?,
            fusion: cfg.fusion,
            state_dim: dims.state_dim,
            cond_in: Buf::new(),
            fused: Buf::new(),
            d_fused: Buf::new(),
            d_c: Buf::new(),
            d_h: Buf::new(),
            std: Buf::new(),
            z: Buf::new(),
        })
    }

    /// Forward pass; `eps` (B x d2) is the reparameterisation noise. Afterwards `mu()`,
    /// `log_std()`, `std()` and `z()` hold the batch.
    pub fn forward(&mut self, s: ArrayView2<T>, e: ArrayView2<T>, x: ArrayView2<T>, eps: ArrayView2<T>) -> Result<()> {
        let b = s.nrows();
        if e.nrows() != b || x.nrows() != b || eps.nrows() != b || s.ncols() != self.state_dim {
            return Err(Error::shape(
                "encoder",
                format!("s B x {}, e, x and eps with the same B", self.state_dim),
                format!("s {:?}, e {:?}, x {:?}, eps {:?}", s.dim(), e.dim(), x.dim(), eps.dim()),
            ));
        }
        let sd = self.state_dim;
        let mut ci = self.cond_in.rows(b, sd + e.ncols());
        ci.slice_mut(s![.., ..sd]).assign(&s);
        ci.slice_mut(s![.., sd..]).assign(&e);
        self.cond.forward(self.cond_in.view())?;
        self.input.forward(x)?;
        fusion::forward(self.fusion, self.cond.output(), self.input.output(), &mut self.fused);
        self.body.forward(self.fused.view())?;
        self.mu.forward(self.body.output())?;
        self.log_std.forward(self.body.output())?;
        let d2 = self.mu.outputs();
        if eps.ncols() != d2 {
            return Err(Error::shape(
                "encoder.eps",
                format!("B x {d2}"),
                format!("{:?}", eps.dim()),
            ));
        }
        let mut std = self.std.rows(b, d2);
        Zip::from(&mut std)
            .and(&self.log_std.output())
            .for_each(|s, &l| *s = l.exp());
        let mut z = self.z.rows(b, d2);
        Zip::from(&mut z)
            .and(&self.mu.output())
            .and(&self.std.view())
            .and(&eps)
            .for_each(|z, &m, &sd, &ep| *z = m + sd * ep);
        Ok(())
    }

    /// The mean of the last forward, B x d2.
    pub fn mu(&self) -> ArrayView2<'_, T> {
        self.mu.output()
    }
    /// The clamped log standard deviation.
    pub fn log_std(&self) -> ArrayView2<'_, T> {
        self.log_std.output()
    }
    /// The standard deviation of the last forward.
    pub fn std(&self) -> ArrayView2<'_, T> {
        self.std.view()
    }
    /// The sampled z = mu + std * eps of the last forward.
    pub fn z(&self) -> ArrayView2<'_, T> {
        self.z.view()
    }

    /// Backward from dL/dmu and dL/dlog_std (the clamped output); accumulates every encoder
    /// gradient and returns dL/de_k (B x d1). dL/ds and dL/dx are not needed (data).
    pub fn backward(&mut self, d_mu: ArrayView2<T>, d_log_std: ArrayView2<T>) -> Result<ArrayView2<'_, T>> {
        self.mu.backward(d_mu)?;
        self.log_std.backward(d_log_std)?;
        // Both heads read the body output: their input gradients add.
        let mut du = self.d_fused.rows(d_mu.nrows(), self.body.outputs());
        du.assign(&self.mu.input_grad());
        du += &self.log_std.input_grad();
        let d_fused = self.body.backward(self.d_fused.view())?;
        fusion::backward(
            self.fusion,
            d_fused,
            self.cond.output(),
            self.input.output(),
            &mut self.d_c,
            &mut self.d_h,
        );
        self.input.backward_params(self.d_h.view())?;
        let dci = self.cond.backward(self.d_c.view())?;
        Ok(dci.slice_move(s![.., self.state_dim..]))
    }
}

crate::impl_module!(Encoder {
    cond,
    input,
    body,
    mu,
    log_std
});
