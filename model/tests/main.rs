//! The model's integration tests: golden trajectories and physics laws. This is the
//! one test binary for the crate (one link, not one per file); each file is a module.

mod golden;
mod physics;
