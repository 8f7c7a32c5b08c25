//! The crate's single error type.

use std::path::PathBuf;

/// Everything that can go wrong while writing, reading or decoding a granrot file.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The message carries the cause, so it is not also a `source` (which would print it
    /// twice in an error chain).
    #[error("{}: {cause}", path.display())]
    Io {
        path: PathBuf,
        cause: std::io::Error,
    },
    /// Another process holds the file's writer lock.
    #[error("{}: {what}", path.display())]
    Locked { path: PathBuf, what: String },
    /// An output no writer may replace (a FIFO, another user's file, a piece of the run
    /// being continued), refused before anything is written.
    #[error("{}: {why}", path.display())]
    Refused { path: PathBuf, why: String },
    #[error("MCAP: {0}")]
    Mcap(#[from] mcap::McapError),
    /// A file cut shorter while a reader had it open (another program truncated or
    /// replaced it): reading stops with this error instead of dying of SIGBUS.
    #[error(
        "{}: the file shrank from {was} to {now} bytes while it was being read (another program truncated or rewrote it); read it again once that program is done",
        path.display()
    )]
    Shrunk { path: PathBuf, was: u64, now: u64 },
    #[error("{path}: not an MCAP file")]
    NotMcap { path: PathBuf },
    #[error("cannot decode a {what} message: {source}")]
    Decode {
        what: &'static str,
        source: prost::DecodeError,
    },
    #[error("cannot encode a message: {0}")]
    Encode(#[from] prost::EncodeError),
    /// Arguments the format cannot represent (non-finite coordinates, mismatched lengths, ...).
    #[error("invalid input: {0}")]
    Input(String),
    /// Frame bytes that do not follow the layout in FORMAT.md.
    #[error("corrupt frame data: {0}")]
    CorruptFrame(String),
    #[error("corrupt record: {0}")]
    CorruptRecord(String),
    #[error("corrupt chunk: {0}")]
    CorruptChunk(String),
    #[error("run metadata: {0}")]
    Metadata(String),
    #[error("{0} is missing from the file")]
    Missing(String),
    #[error("the writer was already finished")]
    Finished,
    /// Files given as the pieces of one run that do not chain (the message names them).
    #[error("{0}")]
    Chain(String),
}

/// `Result` with this crate's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;
