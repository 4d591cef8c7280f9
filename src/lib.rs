//! hyar: Hybrid Action Representation (Li et al., ICLR 2022) and its baselines, with
//! hand-written numerics.
//!
//! Layers, each knowing only those below it: [`nn`] -> [`repr`] -> [`agents`] ->
//! [`experiment`]; [`envs`] beside them (docs/architecture.md).
//!
//! Make an env and step it (parameters in the agent's [-1, 1]; a bad action is a typed error
//! and leaves the env as it was):
//!
//! ```
//! use hyar::envs::{Env, EnvId, EnvOptions, HybridEnv};
//!
//! let mut env = Env::new(EnvId::Platform, &EnvOptions::default(), 0)?;
//! let s0 = env.reset().to_vec();
//! assert_eq!(s0.len(), env.obs_dim());
//! // Platform: run (k = 0), hop (1) or leap (2), one parameter each.
//! let step = env.step(0, &[0.5])?;
//! assert!(step.reward.is_finite());
//! assert!(env.step(3, &[0.5]).is_err());
//! # Ok::<(), hyar::envs::EnvError>(())
//! ```
//!
//! Build an agent from a run's config and act (the CODE's per-env values from
//! `data/configs/`, any key overridden as on the command line):
//!
//! ```
//! use hyar::envs::{Env, EnvId, HybridEnv};
//! use hyar::experiment::{Algo, AnyAgent, RunConfig};
//! use std::path::Path;
//!
//! let configs = Path::new(env!("CARGO_MANIFEST_DIR")).join("data/configs");
//! let cfg = RunConfig::load(&configs, EnvId::Goal, Algo::HyarTd3, 0, &["repr.hidden=32".into()])?;
//! let mut env = Env::new(cfg.env, &cfg.env_options, 1)?;
//! let sizes = env.action_space().param_sizes.clone();
//! let mut agent = AnyAgent::new(&cfg.agent_context(env.obs_dim(), &sizes))?;
//! let s = env.reset().to_vec();
//! let (k, x) = agent.inner().act(&s, false)?;
//! assert!(k < sizes.len() && x.iter().all(|v| (-1.0..=1.0).contains(v)));
//! # Ok::<(), hyar::Error>(())
//! ```
//!
//! Train one run from code, episode by episode (what `hyar train` does, without the files):
//!
//! ```
//! use hyar::envs::EnvId;
//! use hyar::experiment::{Algo, Run, RunConfig};
//! use std::path::Path;
//!
//! let configs = Path::new(env!("CARGO_MANIFEST_DIR")).join("data/configs");
//! let set = ["train.total_steps=300", "train.eval_every=150", "train.eval_episodes=2"].map(String::from);
//! let cfg = RunConfig::load(&configs, EnvId::Platform, Algo::Pdqn, 0, &set)?;
//! let mut run = Run::new(cfg)?;
//! run.prepare(&mut |_, _, _| ())?;
//! while !run.finished() {
//!     let episode = run.train_episode()?;
//!     assert!(episode.ret.is_finite());
//! }
//! assert_eq!(run.evals.len(), 2);
//! println!("score {:?}", run.final_score());
//! # Ok::<(), hyar::Error>(())
//! ```

#![warn(missing_docs)]

pub mod agents;
pub mod envs;
pub mod error;
pub mod experiment;
pub mod float;
pub mod nn;
pub mod repr;
pub mod rng;
pub mod tanh;
pub mod validate;

pub use error::{Error, Result};
pub use float::Float;
pub use rng::Rng;
