//! The accuracy library's one error type.

use thiserror::Error;

#[derive(Debug, Error)]
pub enum AccuracyError {
    /// The model refused a setting or failed outside the runs meant to probe failure.
    #[error(transparent)]
    Model(#[from] model::ModelError),
    /// Recording a run failed.
    #[error(transparent)]
    Sim(#[from] sim::SimError),
    #[error(transparent)]
    Tools(#[from] tools::ToolsError),
    #[error(transparent)]
    Schemas(#[from] schemas::Error),
    /// Options that cannot describe a study.
    #[error("invalid study options: {0}")]
    Invalid(String),
    #[error("cannot write {path}: {why}")]
    Write { path: String, why: String },
    #[error("cannot read {path}: {why}")]
    Read { path: String, why: String },
}

pub type Result<T> = std::result::Result<T, AccuracyError>;
