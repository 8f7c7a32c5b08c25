//! The granrot file format, in one place: protobuf schemas (`granrot.v1`), topic names, the
//! particle-frame codec, and the MCAP writer (used by the simulation) and reader (used by the
//! analysis tools).
//!
//! A run is one MCAP file: chunked, zstd-compressed, with message indexes and a summary. Every
//! channel carries protobuf messages whose schema record holds a FileDescriptorSet, so any MCAP
//! reader (Foxglove, the Python `mcap` package) decodes them without this crate. See
//! `FORMAT.md` next to this crate's `Cargo.toml` for the byte-level description.

pub mod chain;
pub mod cloud;
pub mod codec;
pub mod descriptor;
pub mod drum;
mod error;
pub mod info;
pub mod layout;
pub mod limits;
pub mod lock;
pub mod metadata;
pub mod pose;
pub mod reader;
pub mod topics;
pub mod writer;

pub use chain::{ResumeLink, RunChain};

/// The version every binary reports: the package version and the commit it was built from.
pub const VERSION: &str = concat!(env!("CARGO_PKG_VERSION"), " (", env!("GRANROT_COMMIT"), ")");
pub use error::{ChunkFault, Error, Result};
pub use metadata::RunMetadata;
pub use reader::{Frame, RunReader};
pub use topics::time_to_ns;
pub use writer::{RunWriter, WriterOptions};

/// Rust types generated from `proto/granrot/v1/*.proto` (package `granrot.v1`).
pub mod pb {
    #![allow(missing_docs)]
    include!(concat!(env!("OUT_DIR"), "/granrot.v1.rs"));
}
