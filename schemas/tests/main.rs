//! The file format's integration tests: codec, descriptors, round trips, truncation. This is the
//! one test binary for the crate (one link, not one per file); each file is a module.

mod common;

mod codec;
mod descriptor;
mod round_trip;
mod truncation;
