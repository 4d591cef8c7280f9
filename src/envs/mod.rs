//! The paper's parameterized-action benchmarks, faithful to the code that produced its numbers
//! (`docs/spec/environments.md`): Platform, Goal, Hard Goal, Catch Point and Hard Move(n).
//!
//! Every env takes a discrete action `k` and its parameters `x_k` in [-1, 1]^{P_k}, maps them
//! exactly as the reference wrappers do (environments spec 2.1), simulates in f64, and returns a scaled
//! observation (environments spec 2.2). Each env owns its random stream, seeded explicitly, and validates
//! every action before touching its state.

pub mod catch_point;
pub mod goal;
pub mod hard_move;
mod noise;
mod particle;
pub use particle::Placement;
pub mod platform;
mod registry;
mod replay;

pub use catch_point::{CatchPoint, CatchPointConfig};
pub use goal::{Goal, GoalConfig, GoalVariant, HardGoalSegments};
pub use hard_move::{HardMove, HardMoveConfig};
pub use noise::Noise;
pub use platform::{Platform, PlatformConfig};
pub use registry::{Env, EnvId, EnvInit, EnvOptions};
pub use replay::replay_line;

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// The metric the paper reports for an env (environments spec 2.5).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Metric {
    /// Mean undiscounted evaluation return (Platform).
    MeanReturn,
    /// Fraction of evaluation episodes flagged successful (every other env).
    SuccessRate,
}

impl Metric {
    /// The metric's name in logs and final.json.
    pub fn name(self) -> &'static str {
        match self {
            Metric::MeanReturn => "mean return",
            Metric::SuccessRate => "success rate",
        }
    }
}

/// The hybrid action space: K discrete actions, action k carrying `param_sizes[k]` parameters,
/// each in [-1, 1] on the agent's side.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct ActionSpace {
    /// P_k for every discrete action k.
    pub param_sizes: Vec<usize>,
}

impl ActionSpace {
    /// K, the number of discrete actions.
    pub fn num_actions(&self) -> usize {
        self.param_sizes.len()
    }
    /// The widest parameter vector (the X of the representation model).
    pub fn max_params(&self) -> usize {
        self.param_sizes.iter().copied().max().unwrap_or(0)
    }
    /// Sum of P_k (the width of a baseline's flat parameter output).
    pub fn total_params(&self) -> usize {
        self.param_sizes.iter().sum()
    }
    /// Offset of action k's parameters in the flat all-actions vector.
    pub fn offset(&self, k: usize) -> usize {
        self.param_sizes[..k].iter().sum()
    }
}

/// Where each action's parameters start in the concatenation of all of them (the offset of
/// every k, as [`ActionSpace::offset`] gives one), for agents that keep the table.
pub fn param_offsets(param_sizes: &[usize]) -> Vec<usize> {
    param_sizes
        .iter()
        .scan(0, |acc, &n| {
            let o = *acc;
            *acc += n;
            Some(o)
        })
        .collect()
}

/// What one agent step returns besides the observation (read it with [`HybridEnv::obs`]).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Step {
    /// The env's reward for the step.
    pub reward: f64,
    /// The episode ended in a terminal state (no bootstrapping through it).
    pub terminated: bool,
    /// The episode was cut by the step cap.
    pub truncated: bool,
    /// The env's success flag (environments spec 8.1): Platform reached the end, Goal scored, Catch Point
    /// caught, Hard Move reached the target.
    pub success: bool,
    /// Simulator sub-steps this macro-action took (1 for Catch Point and Hard Move).
    pub substeps: u32,
}

impl Step {
    /// The episode ended here (terminated or truncated).
    pub fn done(&self) -> bool {
        self.terminated || self.truncated
    }
}

/// A rejected action or initial state. The env's state is unchanged when this is returned.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum EnvError {
    /// k >= K.
    #[error("{env}: discrete action {k} out of range (K = {num_actions})")]
    ActionOutOfRange {
        /// The env's name.
        env: &'static str,
        /// The discrete action given.
        k: usize,
        /// K.
        num_actions: usize,
    },
    /// x does not hold P_k values.
    #[error("{env}: action {k} takes {expected} parameter(s), got {got}")]
    ParamCount {
        /// The env's name.
        env: &'static str,
        /// The discrete action given.
        k: usize,
        /// P_k.
        expected: usize,
        /// The number of parameters given.
        got: usize,
    },
    /// A parameter that is not finite or not in [-1, 1].
    #[error("{env}: parameter {index} of action {k} is {value}; parameters must be finite and in [-1, 1]")]
    BadParam {
        /// The env's name.
        env: &'static str,
        /// The discrete action given.
        k: usize,
        /// Which of its parameters.
        index: usize,
        /// The value given.
        value: f64,
    },
    /// A step after the episode ended, before `reset`.
    #[error("{env}: the episode is over; call reset before stepping again")]
    EpisodeOver {
        /// The env's name.
        env: &'static str,
    },
    /// An initial state (`hyar env replay --init`) the env cannot start from.
    #[error("{env}: invalid initial state: {reason}")]
    BadInit {
        /// The env's name.
        env: &'static str,
        /// What is wrong with it.
        reason: String,
    },
    /// An env option outside its range, naming the option and the value given.
    #[error("invalid environment option: {0}")]
    BadOption(String),
    /// A custom env's own failure (a Python env that raised, say), with its message.
    #[error("{env}: {reason}")]
    Failed {
        /// The env's name.
        env: &'static str,
        /// What went wrong, in the env's words.
        reason: String,
    },
}

/// A discrete-continuous ("parameterized action") environment.
pub trait HybridEnv {
    /// The env's name, as errors and logs give it.
    fn name(&self) -> &'static str;
    /// The observation's width.
    fn obs_dim(&self) -> usize;
    /// Its discrete actions and their parameter counts.
    fn action_space(&self) -> &ActionSpace;
    /// The paper's metric on this env.
    fn metric(&self) -> Metric;
    /// The CODE fed `truncated` to the learner as terminal on this env (Platform's gym
    /// TimeLimit, environments spec 2.3); the training loop uses it to reproduce that.
    fn truncation_is_terminal(&self) -> bool {
        false
    }
    /// Start a new episode; returns the first observation.
    fn reset(&mut self) -> &[f64];
    /// One agent step with parameters in [-1, 1]. On error nothing has changed.
    fn step(&mut self, k: usize, x: &[f64]) -> Result<Step, EnvError>;
    /// The current observation.
    fn obs(&self) -> &[f64];
    /// Whether the last step ended the episode (stepping again is an error until reset).
    fn episode_over(&self) -> bool;
}

/// Checks k, the parameter count and every parameter's value (finite, in [-1, 1]): what every
/// env does before it touches its state, and what a custom env can call to do the same.
pub fn validate(env: &'static str, space: &ActionSpace, k: usize, x: &[f64]) -> Result<(), EnvError> {
    let num_actions = space.num_actions();
    if k >= num_actions {
        return Err(EnvError::ActionOutOfRange { env, k, num_actions });
    }
    let expected = space.param_sizes[k];
    if x.len() != expected {
        return Err(EnvError::ParamCount {
            env,
            k,
            expected,
            got: x.len(),
        });
    }
    for (index, &value) in x.iter().enumerate() {
        if !(value.is_finite() && (-1.0..=1.0).contains(&value)) {
            return Err(EnvError::BadParam { env, k, index, value });
        }
    }
    Ok(())
}

/// The reference wrapper's affine map from [-1, 1] to raw units: low + (x + 1)(high - low)/2.
#[inline]
pub(crate) fn to_raw(x: f64, low: f64, high: f64) -> f64 {
    low + (x + 1.0) * (high - low) / 2.0
}

/// The reference wrapper's observation scaling into [-1, 1] (not clipped).
#[inline]
pub(crate) fn scale_obs(s: f64, low: f64, high: f64) -> f64 {
    2.0 * (s - low) / (high - low) - 1.0
}
