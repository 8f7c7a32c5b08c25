//! Campaigns of many granrot-sim runs: the Table I reproduction suite and phase-diagram
//! sweeps (the "more extensive exploration of the phase diagram" that Rapaport, Phys. Rev. E
//! 65, 061306 (2002), ends by asking for), run on this machine or on a Slurm cluster.
//!
//! - [`runner`]: which runs are complete, resumable or missing, and a bounded local pool
//!   that runs `granrot-sim` processes with temporary names and `--resume`.
//! - [`error`]: the crate's one error type.

pub mod collect;
pub mod error;
pub mod reproduce;
pub mod runner;
pub mod slurm;
pub mod sweep;

pub use error::{CampaignError, Result};
