//! The crate's one error type.

use crate::config::ConfigError;

/// Why the network refused an input, a set of weights or a file.
#[derive(Debug, thiserror::Error)]
pub enum QNetError {
    /// The network's sizes are unusable.
    #[error("invalid network configuration: {0}")]
    Config(#[from] ConfigError),
    /// An input's size does not fit the network or the batch.
    #[error("{what}: expected {expected}, got {got}")]
    Shape {
        /// Which input.
        what: &'static str,
        /// The size the network needs.
        expected: String,
        /// The size it was given.
        got: String,
    },
    /// A value is out of its domain (an action index, a discount, a window length).
    #[error("{0}")]
    Invalid(String),
    /// A set of weights is not this network's: a tensor is missing, extra or has another shape.
    #[error("weights do not match this network: {0}")]
    Weights(String),
    /// libtorch refused an operation (including bytes it cannot parse).
    #[error("libtorch: {0}")]
    Torch(#[from] tch::TchError),
    /// Reading or writing a weights file failed.
    #[error("weights file: {0}")]
    Io(#[from] std::io::Error),
    /// A checkpoint directory is missing, incomplete, of another format or another network.
    #[error("checkpoint {0}")]
    Checkpoint(String),
}

impl QNetError {
    pub(crate) fn shape(
        what: &'static str,
        expected: impl Into<Detail>,
        got: impl Into<Detail>,
    ) -> Self {
        Self::Shape {
            what,
            expected: expected.into().0,
            got: got.into().0,
        }
    }
}

/// A size or shape as text for [`QNetError::Shape`].
pub(crate) struct Detail(String);

impl From<usize> for Detail {
    fn from(n: usize) -> Self {
        Self(n.to_string())
    }
}

impl From<String> for Detail {
    fn from(s: String) -> Self {
        Self(s)
    }
}

impl From<&str> for Detail {
    fn from(s: &str) -> Self {
        Self(s.to_owned())
    }
}
