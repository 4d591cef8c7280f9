//! The hybrid action representation (paper Section 4): embedding table, conditional VAE with
//! the dynamics head, latent decoding, Latent Space Constraint and Representation Shift
//! Correction.

pub mod audit;
pub mod config;
pub mod decoder;
pub mod embedding;
pub mod encoder;
pub mod fusion;
pub mod loss;
pub mod lsc;
pub mod model;
pub mod rsc;

pub use config::{DynamicsHead, Fusion, LossWeights, Reduction, ReprConfig, ReprDims};
pub use embedding::Embedding;
pub use loss::LossParts;
pub use lsc::LatentBounds;
pub use model::{ActionRepr, ReprBatch};
pub use rsc::{Relabeler, Rsc, RscBatch, RscConfig, RscStats};
