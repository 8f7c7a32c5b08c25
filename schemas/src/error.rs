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
    /// A record whose length-prefixed fields run past its own end (checked before mcap
    /// parses it, so that a flipped length is never trusted for an allocation).
    #[error(
        "corrupt record: a field of a record (opcode {opcode:#04x}, {len} bytes) runs past its end"
    )]
    CorruptRecord { opcode: u8, len: u64 },
    /// A chunk at byte `offset` of the file (its record's start) that does not decode.
    #[error("corrupt chunk at byte {offset}: {fault}")]
    CorruptChunk { offset: u64, fault: ChunkFault },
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

/// What is wrong with a chunk ([`Error::CorruptChunk`]).
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum ChunkFault {
    /// The header's compressed size is not the bytes the record holds, or its uncompressed
    /// size is past the reader's limit.
    Sizes {
        compressed: u64,
        present: u64,
        uncompressed: u64,
    },
    /// zstd refused the bytes.
    Zstd(String),
    /// The bytes decompress to `found` bytes where the header says `expected`.
    Length { expected: u64, found: u64 },
    /// The decompressed bytes' CRC-32 is `found` where the header says `expected`.
    Crc { expected: u32, found: u32 },
    /// A record inside the chunk, at byte `at` of the decompressed bytes, runs past the end.
    RecordCut { at: u64 },
}

impl std::fmt::Display for ChunkFault {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ChunkFault::Sizes {
                compressed,
                present,
                uncompressed,
            } => write!(
                f,
                "implausible chunk sizes (compressed {compressed} in {present} bytes, uncompressed {uncompressed})"
            ),
            ChunkFault::Zstd(e) => write!(f, "zstd: {e}"),
            ChunkFault::Length { expected, found } => write!(
                f,
                "chunk decompresses to {found} bytes, its header says {expected}"
            ),
            ChunkFault::Crc { expected, found } => write!(
                f,
                "chunk CRC mismatch (header {expected:#010x}, bytes {found:#010x})"
            ),
            ChunkFault::RecordCut { at } => {
                write!(f, "a record at byte {at} of the chunk is cut short")
            }
        }
    }
}

/// `Result` with this crate's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;
