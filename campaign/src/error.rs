//! The campaign library's one error type.

use std::path::PathBuf;

/// Everything that can go wrong while planning, running, submitting or collecting a campaign.
#[derive(Debug, thiserror::Error)]
pub enum CampaignError {
    /// Reading or writing a file or folder failed (the message carries the cause, so it is
    /// not also a `source`, which would print it twice in an error chain).
    #[error("{path}: {cause}")]
    Io {
        path: PathBuf,
        cause: std::io::Error,
    },
    /// The `granrot-sim` binary could not be found or started.
    #[error("granrot-sim: {0}")]
    SimBinary(String),
    /// A sweep description that cannot be planned (bad TOML, unknown key, empty axis, ...).
    #[error("{path}: {reason}")]
    Description { path: PathBuf, reason: String },
    /// Parameters that `sim` refuses.
    #[error(transparent)]
    Sim(#[from] sim::SimError),
    /// A run file that cannot be read.
    #[error(transparent)]
    File(#[from] schemas::Error),
    /// An analysis of a run file failed.
    #[error(transparent)]
    Tools(#[from] tools::ToolsError),
    /// `sbatch`, `squeue` or `sacct` failed or answered something unexpected.
    #[error("slurm: {0}")]
    Slurm(String),
    /// Anything else that is not a valid request (bad argument values and the like).
    #[error("{0}")]
    Invalid(String),
}

/// Shorthand used throughout the crate.
pub type Result<T, E = CampaignError> = std::result::Result<T, E>;

/// Attach a path to an I/O error.
pub(crate) fn io(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> CampaignError {
    let path = path.into();
    move |cause| CampaignError::Io { path, cause }
}
