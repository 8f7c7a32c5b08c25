//! The model's one error type: what the physics can refuse or detect, nothing of files or
//! servers (those are the application's, `granrot-sim`'s `ModelError`).

use thiserror::Error;

#[derive(Debug, Error)]
pub enum ModelError {
    /// Parameters that cannot describe a run; nothing has run.
    #[error("invalid parameters: {0}")]
    Config(String),
    /// The integration has gone wrong at `step`; `advice` says what to change.
    #[error("unstable at step {step} (t = {time:.3}): {what}; {advice}")]
    Unstable {
        step: u64,
        time: f64,
        what: String,
        advice: String,
    },
    /// A checkpoint that does not fit the run it is meant to continue.
    #[error("cannot resume: {0}")]
    Resume(String),
}
