//! Agents: latent-policy networks, replay, and the HyAR update.

pub mod hyar_ddpg;
pub mod hyar_td3;
pub mod networks;
pub mod replay;

pub use hyar_ddpg::{DdpgConfig, HyarDdpg};
pub use hyar_td3::{ActorUpdate, HyarTd3, Td3Config, TrainStats};
pub use networks::{Critic, LatentActor, TwinCritic};
pub use replay::{LatentBatch, LatentDims, LatentReplay, LatentTransition};
