//! hyar: Hybrid Action Representation (Li et al., ICLR 2022) and its baselines, with
//! hand-written numerics.
//!
//! Layers, each knowing only those below it: [`nn`] -> [`repr`] -> [`agents`].

pub mod agents;
pub mod envs;
pub mod error;
pub mod experiment;
pub mod float;
pub mod nn;
pub mod repr;
pub mod rng;
pub mod tanh;

pub use error::{Error, Result};
pub use float::Float;
pub use rng::Rng;
