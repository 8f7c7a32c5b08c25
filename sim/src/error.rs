//! The simulation library's one error type.

use thiserror::Error;

#[derive(Debug, Error)]
pub enum SimError {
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
    /// Writing the run's file failed.
    #[error("recording failed: {0}")]
    Output(String),
    /// The live view's server could not start (`granrot-sim --live`): the address is taken
    /// or not this machine's.
    #[error("--live: {0}")]
    Live(String),
    /// A checkpoint that does not fit the run it is meant to continue.
    #[error("cannot resume: {0}")]
    Resume(String),
}
