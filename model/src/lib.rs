//! granrot's model: the discrete-particle model of D. C. Rapaport, "Simulational studies of
//! axial granular segregation in a rotating cylinder", Phys. Rev. E 65, 061306 (2002), for a
//! binary mixture in a horizontal rotating cylinder. No files, no threads but the engine's
//! own, no async runtime: the application (`granrot-sim`) records, serves and reports.
//!
//! One step ([`Engine::step`]): kick and drift → neighbour check and rebuild → pair pass
//! ([`contact`], Eqs. 1-4) → wall and gravity pass (Sec. II's container) → closing kick →
//! guard. Runs are described by [`RunConfig`], from [`presets`] (Table I) or by hand, and
//! start from [`initial_state`] or from a [`Checkpoint`].
//!
//! The modules are private; what is public is re-exported here, plus five modules whose
//! names are the paper's terms ([`contact`], [`reference`], [`presets`], [`slices`],
//! [`audit`]) and the run-size [`limits`].

pub mod audit;
mod bed;
mod chunks;
pub mod contact;
mod container;
mod dispatch;
mod engine;
mod error;
mod init;
#[cfg(feature = "bench")]
pub mod lanes_bench;
mod neighbor;
mod params;
mod periodic;
pub mod presets;
mod real;
pub mod reference;
mod rng;
pub mod slices;
mod trigger;
mod vec;
mod wavefront;

pub use bed::{Settled, settle};
pub use dispatch::Kernels;
pub use engine::{Checkpoint, Diagnostics, Engine, Tuning};
pub use error::ModelError;
pub use init::{
    BIG, InitialParticles, SMALL, check_particle_budget, initial_state, particle_count,
};
pub use neighbor::{Bounds, NeighborList};
pub use params::{Arithmetic, Ends, Friction, InitialState, RunConfig, Schedule};
pub use presets::Preset;
pub use real::Real;
pub use rng::Rng;
pub use vec::Vec3;

/// The largest runs and steps the model accepts, and the defaults the command lines show.
pub mod limits {
    pub use crate::engine::REARRANGE_EVERY;
    pub use crate::params::{DEFAULT_MAX_PARTICLES, MAX_PARTICLES, MAX_STEPS, MAX_THREADS};
}
