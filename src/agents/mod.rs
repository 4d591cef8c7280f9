//! Agents: one file per algorithm behind the `HybridAgent` surface, and their shared parts
//! (latent-policy networks, replay, the TD3 / DDPG updates).

pub mod agent;
pub mod ddpg;
pub mod hhqn;
pub mod hppo;
pub mod hyar;
pub mod networks;
pub mod pa;
pub mod pdqn;
pub mod registry;
pub mod replay;
pub mod schedule;
pub mod td3;

pub use crate::repr::Rsc;
pub use agent::{Experience, HybridAgent, TrainStats};
pub use ddpg::{Ddpg, DdpgConfig};
pub use networks::{Critic, LatentActor, TwinCritic};
pub use replay::{LatentBatch, LatentDims, LatentReplay, LatentTransition};
pub use td3::{ActorUpdate, Td3, Td3Config};
