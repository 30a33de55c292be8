//! Errors of the formation library.

use std::path::PathBuf;

/// Why a formation run or its outputs failed.
#[derive(Debug, thiserror::Error)]
pub enum FormationError {
    /// A parameter of the run is invalid (the message names it).
    #[error("invalid configuration: {0}")]
    Config(String),
    /// Writing an output file failed.
    #[error("{path}: {source}")]
    Io {
        /// The file being written.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// Serialising the metrics failed.
    #[error("{path}: cannot serialise metrics: {source}")]
    Json {
        /// The file being written.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: serde_json::Error,
    },
    /// Drawing a plot failed.
    #[error("plot '{name}': {source}")]
    Plot {
        /// The plot's file name.
        name: String,
        /// The underlying error.
        #[source]
        source: plotting::PlotError,
    },
    /// A networked run failed: a socket error or an agent that stopped
    /// answering (the message says which).
    #[error("networked run: {0}")]
    Network(String),
}
