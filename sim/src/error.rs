//! The application's one error type: the model's errors, and what recording and the live
//! view add.

use model::ModelError;
use thiserror::Error;

#[derive(Debug, Error)]
pub enum SimError {
    /// Refused or stopped by the model (parameters, the stability guard, a checkpoint).
    #[error(transparent)]
    Model(#[from] ModelError),
    /// Writing the run's file failed.
    #[error("recording failed: {0}")]
    Output(String),
    /// The live view's server could not start (`granrot-sim --live`): the address is taken
    /// or not this machine's.
    #[error("--live: {0}")]
    Live(String),
}
