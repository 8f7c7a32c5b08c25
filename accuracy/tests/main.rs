//! The accuracy study's integration tests: charts and outcome ensembles. This is the
//! one test binary for the crate (one link, not one per file); each file is a module.

#[path = "../../tools/tests/common/pdf.rs"]
mod pdf;
#[path = "../../tools/tests/common/svg.rs"]
mod svg;

mod charts;
mod outcomes;
