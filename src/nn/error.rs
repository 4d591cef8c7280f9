//! The numerics layer's own errors: a batch of the wrong shape or a constructor value that
//! cannot be used. No RL or environment words; the crate's [`crate::Error`] wraps them.

use thiserror::Error;

/// What `nn` can refuse.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum NnError {
    /// An input batch whose shape does not fit a layer.
    #[error("shape mismatch in {layer}: expected {expected}, got {got}")]
    Shape {
        /// The layer's name.
        layer: String,
        /// The shape it takes.
        expected: String,
        /// The shape it was given.
        got: String,
    },
    /// A constructor value that cannot be used (a zero size, a learning rate out of range).
    #[error("invalid configuration: {field}: {reason}")]
    Config {
        /// The value's name.
        field: String,
        /// Why it cannot be used.
        reason: String,
    },
}

/// A result of the numerics layer.
pub type Result<T> = std::result::Result<T, NnError>;

impl NnError {
    /// A constructor value that cannot be used.
    pub fn config(field: impl Into<String>, reason: impl Into<String>) -> Self {
        NnError::Config {
            field: field.into(),
            reason: reason.into(),
        }
    }

    /// An input of the wrong shape for `layer`.
    pub fn shape(layer: &str, expected: impl Into<String>, got: impl Into<String>) -> Self {
        NnError::Shape {
            layer: layer.to_string(),
            expected: expected.into(),
            got: got.into(),
        }
    }
}
