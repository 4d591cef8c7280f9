//! Experiments: a run = (env, algorithm, config, seed) -> curve + final score, with run
//! directories, checkpoints and resume; and the reproduction of the paper's Table 2.

pub mod config;
pub mod files;
pub mod geometry;
pub mod paper;
pub(crate) mod plot;
pub mod reproduce;
pub mod run;
pub mod run_dir;
pub mod run_lock;
pub mod tensorboard;
pub mod tsne;

pub use config::{Algo, EvalEnv, ReprConfig, RunConfig, TrainSettings};
pub use run::{AnyAgent, Change, EpisodeRecord, EvalRecord, FORKABLE, Run, RunView, env_seeds};
pub use run_dir::TrainEnv;
