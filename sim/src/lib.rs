//! granrot's simulation application: runs the model (`granrot-model`, Rapaport, Phys. Rev. E
//! 65, 061306 (2002)) and does what a run needs around it: the run loop and its observers
//! ([`run`]), the recorder into one MCAP file ([`record`]), the live view for Foxglove
//! ([`live`]), progress bars ([`progress`]) and the timing harness of `granrot-sim bench`
//! ([`bench`]).

pub mod bench;
pub mod error;
pub mod live;
pub mod progress;
pub mod record;
pub mod run;

pub use error::SimError;

// The model's particle limit is the run file's: a run the model accepts must fit a frame.
const _: () = assert!(model::limits::MAX_PARTICLES == schemas::codec::MAX_PARTICLES);
