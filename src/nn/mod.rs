//! Hand-written neural-network numerics: no RL words here.

pub mod activation;
pub mod adam;
pub mod buf;
pub mod error;
pub mod gemm;
pub mod grad_ops;
pub mod gradcheck;
pub mod kernels;
pub mod linear;
pub mod loss;
pub mod mlp;
pub mod par;
pub mod param;

pub use activation::Activation;
pub use adam::Adam;
pub use buf::Buf;
pub use error::NnError;
pub use grad_ops::{clip_grad_norm, grad_norm, hard_update, invert_gradients, soft_update, soft_update_with_floor};
pub use linear::Linear;
pub use loss::mse;
pub use mlp::Mlp;
pub use param::{Module, Param};
