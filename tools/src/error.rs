//! The one error type of the analysis library.

use std::path::PathBuf;

/// Everything that can go wrong in an analysis or while writing its output.
#[derive(Debug, thiserror::Error)]
pub enum ToolsError {
    /// An input does not have the shape an analysis needs (wrong length, empty, out of range).
    #[error("invalid input: {0}")]
    InvalidInput(String),
    /// A parameter is outside the range where the method is defined.
    #[error("invalid parameter {name}: {reason}")]
    InvalidParameter { name: &'static str, reason: String },
    /// Reading or writing a file failed.
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// PNG encoding failed.
    #[error("PNG encoding failed: {0}")]
    Png(#[from] png::EncodingError),
    /// The run file could not be read or decoded.
    #[error(transparent)]
    Run(#[from] schemas::Error),
}

/// Shorthand used throughout the library.
pub type Result<T, E = ToolsError> = std::result::Result<T, E>;

pub(crate) fn invalid_param(name: &'static str, reason: impl Into<String>) -> ToolsError {
    ToolsError::InvalidParameter {
        name,
        reason: reason.into(),
    }
}
