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
    /// Reading or writing a file failed (the message carries the cause, so it is not also
    /// a `source`, which would print it twice in an error chain).
    #[error("{}: {cause}", path.display())]
    Io {
        path: PathBuf,
        cause: std::io::Error,
    },
    /// A request refused before any work: a missing input, an output that would destroy an
    /// input or cannot be written, a parameter out of range. Tools exit with code 2.
    #[error("{0}")]
    Usage(String),
    /// Drawing a chart failed (a font or backend error from plotters).
    #[error("drawing the chart failed: {0}")]
    Chart(String),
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
