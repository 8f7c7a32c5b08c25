//! Analysis of granrot runs.
//!
//! The analyses are pure functions and streaming accumulators on in-memory data (slice
//! concentration profiles, particle positions) and know nothing of the file format:
//!
//! - [`spacetime`]: the paper's space-time plot, resampled to a fixed picture size.
//! - [`bands`]: band detection in one concentration profile.
//! - [`tracking`]: bands followed through time, band counts, the Table I summary.
//! - [`wavelength`]: dominant axial wavelength of the pattern.
//! - [`merges`]: merges, births, drift and other events of the pattern.
//! - [`profile`]: free-surface height across the cylinder per species and its slope.
//! - [`render`]: software renderer of a configuration.
//! - [`export`]: the run's frames in the formats of OVITO, ParaView, LAMMPS and numpy.
//! - [`scaling`]: benchmark timings against particle count (reads `granrot-sim bench --json`).
//! - [`thermo`]: the diagnostics as a LAMMPS-style thermo table and as CSV.
//! - [`chart`]: every chart and picture as SVG or PNG (plotters, embedded font).
//! - [`layout`]: the Foxglove layout of a run (3D view, slice and energy plots by turn).
//!
//! [`recording`] is the one module that reads run files (through `schemas`) and feeds the
//! analyses; the binaries in `src/bin` are thin wrappers around it. Lengths are in
//! small-particle diameters, times in turns of the cylinder.

pub mod bands;
pub mod chart;
pub mod cli;
pub mod colormap;
pub mod error;
pub mod export;
pub mod layout;
pub mod merges;
pub mod output;
pub mod profile;
pub mod raster;
pub mod recording;
pub mod render;
pub mod scaling;
pub mod scene;
pub mod spacetime;
pub mod synthetic;
pub mod thermo;
pub mod tracking;
pub mod wavelength;

pub use error::{Result, ToolsError};
