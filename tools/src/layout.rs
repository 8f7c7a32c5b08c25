//! The Foxglove layout for a run: [`schemas::layout`] (where the simulator reaches it too),
//! re-exported for the tools.

pub use schemas::layout::*;
