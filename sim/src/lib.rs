//! granrot's simulation library: the discrete-particle model of D. C. Rapaport, "Simulational
//! studies of axial granular segregation in a rotating cylinder", Phys. Rev. E 65, 061306
//! (2002), for a binary mixture in a horizontal rotating cylinder.
//!
//! Pipeline of one step ([`engine::Engine::step`]): kick-drift ([`engine`]) → neighbours
//! ([`neighbor`]) → forces ([`contact`] for pairs, [`container`] for walls) → kick.
//! Runs are described by [`params::RunConfig`], from [`presets`] (Table I) or by hand, and
//! start from [`init`].

pub mod audit;
/// The timing harness behind `granrot-sim bench` and the criterion benches (it needs the
/// engine's lanes); not part of the model's API.
#[doc(hidden)]
pub mod bench;
mod chunks;
pub mod contact;
pub mod container;
pub mod dispatch;
pub mod engine;
pub mod error;
pub mod init;
pub mod live;
pub mod neighbor;
pub mod params;
pub mod periodic;
pub mod presets;
pub mod progress;
pub mod real;
pub mod record;
pub mod reference;
pub mod rng;
pub mod run;
pub mod slices;
mod trigger;
pub mod vec;
mod wavefront;

pub use engine::{Checkpoint, Diagnostics, Engine};
pub use error::SimError;
pub use params::RunConfig;
