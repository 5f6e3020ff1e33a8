//! What can go wrong with the bus.

/// A failure of the bus (set-up or sending).
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    /// A configuration value Zenoh refused.
    #[error("invalid Zenoh configuration {key} = {value}: {message}")]
    Config {
        /// Configuration key.
        key: &'static str,
        /// Value given.
        value: String,
        /// Zenoh's message.
        message: String,
    },
    /// A Zenoh configuration file could not be read.
    #[error("Zenoh configuration file {path}: {message}")]
    ConfigFile {
        /// The file.
        path: std::path::PathBuf,
        /// Zenoh's message.
        message: String,
    },
    /// Zenoh failed to open the session or declare an entity.
    #[error("zenoh: {0}")]
    Zenoh(String),
    /// A message could not be encoded (a bug of the sender).
    #[error("cannot encode message for {key}: {source}")]
    Encode {
        /// Destination key.
        key: String,
        /// Why.
        source: swarmbridge_protocol::EncodeError,
    },
}

pub(crate) fn zenoh_err(e: impl std::fmt::Display) -> BusError {
    BusError::Zenoh(e.to_string())
}
