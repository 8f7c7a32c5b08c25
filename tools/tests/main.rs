//! The tools' integration tests: the binaries and the library on synthetic runs. This is the
//! one test binary for the crate (one link, not one per file); each file is a module.

mod common;
#[path = "common/pdf.rs"]
mod pdf;
#[path = "common/svg.rs"]
mod svg;

mod binaries;
mod export;
mod layout;
mod sizes;
mod thermo;
