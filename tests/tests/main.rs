//! End-to-end tests: the built binaries run on small scenes, as a user runs them. This is the
//! one test binary for the crate (one link, not one per file); each file is a module.

mod chain;
mod cli;
mod flip;
mod foxglove;
mod guarantees;
mod interop;
mod live;
mod pipeline;
mod reproduce;
mod sim_cli;
mod slurm;
mod stability;
mod sweep;
mod writers;
