//! Typed errors for every layer of the crate.

use thiserror::Error;

/// The crate's error: every fallible call returns one, naming what was wrong.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum Error {
    /// An input batch whose shape does not fit a layer.
    #[error("shape mismatch in {layer}: expected {expected}, got {got}")]
    Shape {
        /// The layer or buffer that received it.
        layer: String,
        /// The shape it takes.
        expected: String,
        /// The shape it got.
        got: String,
    },
    /// A constructor or configuration value that cannot be used.
    #[error("invalid configuration: {field}: {reason}")]
    Config {
        /// The dotted config key (or argument) at fault.
        field: String,
        /// What is wrong with its value.
        reason: String,
    },
    /// A loss that became NaN or infinite; the update was not applied.
    #[error("non-finite {what} ({value}) at update {step}")]
    NonFinite {
        /// Which loss.
        what: &'static str,
        /// Its value (NaN or infinite).
        value: f64,
        /// The optimiser's update count.
        step: u64,
    },
    /// A run directory another process (pid, when it has written it) is training in.
    #[error("{dir} is being trained by another process ({}); wait for it or stop it", match pid { Some(p) => format!("pid {p}"), None => "pid not written yet".into() })]
    Busy {
        /// The run directory.
        dir: String,
        /// The other process, once its lock file names it.
        pid: Option<u32>,
    },
    /// An env rejected an action, option or initial state.
    #[error(transparent)]
    Env(#[from] crate::envs::EnvError),
    /// The driver asked the run to stop (a Python caller's Ctrl-C); its checkpoint is saved,
    /// so training it again resumes there.
    #[error(
        "{dir}: stopped at env step {step} at the caller's request; the checkpoint is saved, train again to resume"
    )]
    Stopped {
        /// The run directory.
        dir: String,
        /// RL env steps taken when it stopped.
        step: u64,
    },
}

/// The crate's result type.
pub type Result<T> = std::result::Result<T, Error>;

/// The numerics layer's errors keep their variant and message one layer up.
impl From<crate::nn::NnError> for Error {
    fn from(e: crate::nn::NnError) -> Self {
        match e {
            crate::nn::NnError::Shape { layer, expected, got } => Error::Shape { layer, expected, got },
            crate::nn::NnError::Config { field, reason } => Error::Config { field, reason },
        }
    }
}

impl Error {
    /// [`Error::Config`] for `field`.
    pub fn config(field: impl Into<String>, reason: impl Into<String>) -> Self {
        Error::Config {
            field: field.into(),
            reason: reason.into(),
        }
    }

    /// `value` if it is finite, else the [`Error::NonFinite`] naming `what` and the update
    /// count `step` (the guard every loss passes before its update is applied).
    pub fn check_finite(what: &'static str, value: f64, step: u64) -> Result<f64> {
        if value.is_finite() {
            Ok(value)
        } else {
            Err(Error::NonFinite { what, value, step })
        }
    }

    /// [`Error::Shape`] for `layer`.
    pub fn shape(layer: &str, expected: impl Into<String>, got: impl Into<String>) -> Self {
        Error::Shape {
            layer: layer.to_string(),
            expected: expected.into(),
            got: got.into(),
        }
    }
}
