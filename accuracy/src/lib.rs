//! Speed against accuracy for the discrete-particle model of Rapaport (2002).
//!
//! For a fixed scene (preset A's cross-section on a shorter axis), the study sweeps the
//! settings that trade speed for accuracy, δt of the leapfrog (Sec. II), the neighbour
//! skin, f32 against f64 arithmetic and the frame precision, and measures for each its cost
//! and its error on the observables the science uses against a reference run at the
//! smallest δt in f64. It also finds where leapfrog stops being usable, audits the energy
//! with dissipation off (the error of leapfrog scales as δt²) and the balance of the
//! wall's power input against the dissipation of Eqs. (2)-(3) in steady rotation.
//!
//! - [`study`]: the settings, the runs, the timing, the choice of defaults;
//! - [`observe`]: one measurement run and its observables;
//! - [`power`]: wall power and dissipation through the one force law;
//! - [`contact_time`]: t_c of the WCA force against the impact speed;
//! - [`precision`]: what the frame precision changes in slice concentrations and bands;
//! - [`fit`]: power-law and line fits, medians;
//! - [`study::charts`], [`study::output`]: the study's charts, its JSON/CSV/markdown tables;
//! - [`outcomes`], [`outcomes::chart`]: segregation outcomes (onset, band count, wavelength,
//!   contrast) over seed ensembles against dt, f32 and skin, and the rule that picks the
//!   cheapest setting that keeps them.
//!
//! The binary `granrot-accuracy` runs [`study::run`] and writes [`study::output::write_all`];
//! `granrot-accuracy outcomes` runs the outcome ensembles.

pub mod contact_time;
pub mod error;
pub mod fit;
mod json;
pub mod observe;
pub mod outcomes;
pub mod power;
pub mod precision;
pub mod study;

pub use error::{AccuracyError, Result};
