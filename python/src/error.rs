//! The crate's single error type; the bindings turn every variant into `granrot.RunError`
//! (or `IndexError` for [`Error::Index`]) with this message.

/// What can go wrong reading a run for Python.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// From the `schemas` reader: I/O, not MCAP, missing metadata, undecodable messages.
    #[error(transparent)]
    Schemas(#[from] schemas::Error),
    /// From the analysis tools (band tracking).
    #[error(transparent)]
    Tools(#[from] tools::error::ToolsError),
    /// A frame index outside `0..len`.
    #[error("frame {index} out of range (the run has {len} frames)")]
    Index { index: usize, len: usize },
    /// A request that cannot be answered (bad `every`, mixed particle counts, ...).
    #[error("{0}")]
    Invalid(String),
    /// The file does not hold what its own index promised (a frame that no longer decodes).
    #[error("{0}")]
    Inconsistent(String),
}

/// `Result` with this crate's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;
