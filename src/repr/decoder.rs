//! Conditional decoder p_psi(x_k, delta | z, s, e_k) with the dynamics head (paper Eq. 4, 10,
//! Table 5; algorithms spec 2.3):
//!   c = ReLU(M_c [s, e_k]),  h = ReLU(M_z z),  v = c * h  (or [c, h]),
//!   v = ReLU(M_2 ReLU(M_1 v)),
//!   x_hat = tanh(M_x v)                                   (reconstruction, Eq. 4)
//!   delta_hat = tanh(M_s ReLU(M_3 v))   cascaded head     (prediction, Eq. 10)
//!   delta_hat = tanh(M_s v)             parallel head     (Table 8 ablation)

use crate::error::{Error, Result};
use crate::float::Float;
use crate::nn::{Activation, Buf, Linear, Mlp};
use crate::repr::config::{DynamicsHead, Fusion, ReprConfig, ReprDims};
use crate::repr::fusion;
use crate::rng::Rng;
use ndarray::{ArrayView2, s};
use serde::{Deserialize, Serialize};

/// The conditional decoder p_psi(x_k, delta | z, s, e_k) (paper Sec. 4.2).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(bound = "")]
pub struct Decoder<T: Float> {
    /// The condition layer on [s, e_k].
    pub cond: Linear<T>,
    /// The input layer on z.
    pub latent: Linear<T>,
    /// The body after the fusion.
    pub body: Mlp<T>,
    /// The reconstruction head: x_k, tanh.
    pub recon: Linear<T>,
    /// M_3 of the cascaded head; absent for the parallel head.
    pub dyn_hidden: Option<Linear<T>>,
    /// The dynamics head: delta, tanh.
    pub dyn_out: Linear<T>,
    fusion: Fusion,
    state_dim: usize,
    #[serde(skip)]
    cond_in: Buf<T>,
    #[serde(skip)]
    fused: Buf<T>,
    #[serde(skip)]
    d_body: Buf<T>,
    #[serde(skip)]
    d_c: Buf<T>,
    #[serde(skip)]
    d_h: Buf<T>,
}

impl<T: Float> Decoder<T> {
    /// A decoder for the given sizes and settings.
    pub fn new(dims: &ReprDims, cfg: &ReprConfig, rng: &mut Rng) -> Result<Self> {
        let h = cfg.hidden;
        let dyn_hidden = match cfg.dynamics_head {
            DynamicsHead::Cascaded => Some(Linear::new("decoder.dyn_hidden", h, h, Activation::Relu, rng)?),
            DynamicsHead::Parallel => None,
        };
        Ok(Decoder {
            cond: Linear::new("decoder.cond", dims.state_dim + cfg.embed_dim, h, Activation::Relu, rng)?,
            latent: Linear::new("decoder.latent", cfg.latent_dim, h, Activation::Relu, rng)?,
            body: Mlp::new(
                "decoder.body",
                &[fusion::width(cfg.fusion, h), h, h],
                Activation::Relu,
                rng,
            )?,
            recon: Linear::new("decoder.recon", h, dims.param_dim, Activation::Tanh, rng)?,
            dyn_hidden,
            dyn_out: Linear::new("decoder.dyn_out", h, dims.state_dim, Activation::Tanh, rng)?,
            fusion: cfg.fusion,
            state_dim: dims.state_dim,
            cond_in: Buf::new(),
            fused: Buf::new(),
            d_body: Buf::new(),
            d_c: Buf::new(),
            d_h: Buf::new(),
        })
    }

    fn body_forward(&mut self, z: ArrayView2<T>, s: ArrayView2<T>, e: ArrayView2<T>) -> Result<()> {
        let b = z.nrows();
        if s.nrows() != b || e.nrows() != b || s.ncols() != self.state_dim {
            return Err(Error::shape(
                "decoder",
                format!("z, s (B x {}) and e with the same B", self.state_dim),
                format!("z {:?}, s {:?}, e {:?}", z.dim(), s.dim(), e.dim()),
            ));
        }
        let sd = self.state_dim;
        let mut ci = self.cond_in.rows(b, sd + e.ncols());
        ci.slice_mut(s![.., ..sd]).assign(&s);
        ci.slice_mut(s![.., sd..]).assign(&e);
        self.cond.forward(self.cond_in.view())?;
        self.latent.forward(z)?;
        fusion::forward(self.fusion, self.cond.output(), self.latent.output(), &mut self.fused);
        self.body.forward(self.fused.view())?;
        Ok(())
    }

    /// Both heads: afterwards `recon()` is x_hat and `dynamics()` is delta_hat.
    pub fn forward(&mut self, z: ArrayView2<T>, s: ArrayView2<T>, e: ArrayView2<T>) -> Result<()> {
        self.body_forward(z, s, e)?;
        self.recon.forward(self.body.output())?;
        self.dynamics_forward()
    }

    /// Reconstruction head only (acting: the dynamics prediction is not needed).
    pub fn forward_recon(&mut self, z: ArrayView2<T>, s: ArrayView2<T>, e: ArrayView2<T>) -> Result<ArrayView2<'_, T>> {
        self.body_forward(z, s, e)?;
        Ok(self.recon.forward(self.body.output())?)
    }

    /// Dynamics head only (the RSC check).
    pub fn forward_dynamics(
        &mut self,
        z: ArrayView2<T>,
        s: ArrayView2<T>,
        e: ArrayView2<T>,
    ) -> Result<ArrayView2<'_, T>> {
        self.body_forward(z, s, e)?;
        self.dynamics_forward()?;
        Ok(self.dyn_out.output())
    }

    fn dynamics_forward(&mut self) -> Result<()> {
        match &mut self.dyn_hidden {
            Some(m3) => {
                m3.forward(self.body.output())?;
                self.dyn_out.forward(m3.output())?;
            }
            None => {
                self.dyn_out.forward(self.body.output())?;
            }
        }
        Ok(())
    }

    /// The reconstruction of the last forward, B x X.
    pub fn recon(&self) -> ArrayView2<'_, T> {
        self.recon.output()
    }
    /// The predicted s' - s of the last forward, B x state.
    pub fn dynamics(&self) -> ArrayView2<'_, T> {
        self.dyn_out.output()
    }

    /// Backward from dL/dx_hat and dL/ddelta_hat after `forward`; accumulates every decoder
    /// gradient. Afterwards `d_latent()` is dL/dz and `d_cond()`'s last d1 columns dL/de_k.
    pub fn backward(&mut self, d_recon: ArrayView2<T>, d_dyn: ArrayView2<T>) -> Result<()> {
        self.recon.backward(d_recon)?;
        let d_v = self.dyn_out.backward(d_dyn)?;
        let d_v = match &mut self.dyn_hidden {
            Some(m3) => m3.backward(d_v)?,
            None => d_v,
        };
        // Both heads read the body output: their input gradients add.
        let mut db = self.d_body.rows(d_recon.nrows(), self.body.outputs());
        db.assign(&d_v);
        db += &self.recon.input_grad();
        let d_fused = self.body.backward(self.d_body.view())?;
        fusion::backward(
            self.fusion,
            d_fused,
            self.cond.output(),
            self.latent.output(),
            &mut self.d_c,
            &mut self.d_h,
        );
        self.latent.backward(self.d_h.view())?;
        self.cond.backward(self.d_c.view())?;
        Ok(())
    }

    /// dL/dz from the last backward.
    pub fn d_latent(&self) -> ArrayView2<'_, T> {
        self.latent.input_grad()
    }

    /// dL/de_k from the last backward.
    pub fn d_embedding(&self) -> ArrayView2<'_, T> {
        self.cond.input_grad().slice_move(s![.., self.state_dim..])
    }
}

crate::impl_module!(Decoder {
    cond,
    latent,
    body,
    recon,
    dyn_hidden,
    dyn_out
});
