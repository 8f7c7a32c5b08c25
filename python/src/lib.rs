//! The Rust side of the `granrot` Python package: a run file read through the `schemas`
//! reader (the same reader and frame codec as the command-line tools) into flat arrays that
//! the bindings hand to numpy without copying.
//!
//! [`run::Run`] and its tables are plain Rust and tested without Python; the PyO3 module
//! (`granrot._granrot`, in [`bindings`]) is compiled only with the `python` feature, which
//! maturin turns on. The Python-facing API (`granrot.open`, `run.frames`, ...) is the pure
//! Python layer in `granrot/__init__.py` over that module.

mod error;
pub mod run;

#[cfg(feature = "python")]
mod bindings;

pub use error::{Error, Result};
pub use run::Run;
