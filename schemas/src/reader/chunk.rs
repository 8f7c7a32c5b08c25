//! One chunk of a run file: decompressed, its size and CRC checked before any record inside
//! is trusted, and its messages on some channels within a time window.

use std::borrow::Cow;
use std::collections::BTreeSet;

use mcap::records::{self, Record, op};

use super::RawMessage;
use super::index::ChunkRef;
use super::record;
use super::source::Source;
use crate::{Error, Result};

pub(super) fn chunk_may_hold(chunk: &ChunkRef, channels: &BTreeSet<u16>, t0: u64, t1: u64) -> bool {
    chunk.end_time >= t0
        && chunk.start_time <= t1
        && chunk
            .channels
            .as_ref()
            .is_none_or(|present| !present.is_disjoint(channels))
}

/// Decompresses one chunk and returns its messages on `channels` within `[t0, t1]`.
///
/// An I/O error (the file shrank, the disk failed) is returned as such; anything else wrong
/// with the chunk is its damage (see [`is_damage`]).
pub(super) fn chunk_messages(
    src: &Source,
    chunk: &ChunkRef,
    channels: &BTreeSet<u16>,
    t0: u64,
    t1: u64,
) -> Result<Vec<RawMessage>> {
    let body = src.bytes(chunk.body.clone())?;
    let Record::Chunk { header, data } = record::parse(op::CHUNK, &body)? else {
        return Err(Error::Mcap(mcap::McapError::BadIndex));
    };
    let mut out = Vec::new();
    for_each_chunk_record(&header, &data, |record| {
        if let Record::Message { header, data } = record
            && channels.contains(&header.channel_id)
            && (t0..=t1).contains(&header.log_time)
        {
            out.push(RawMessage {
                log_time: header.log_time,
                data: data.into_owned(),
            });
        }
        Ok(())
    })?;
    Ok(out)
}

/// Whether an error reading a chunk is damage of that chunk (skipped, listed, the rest read)
/// rather than a failure to read the file at all.
pub(super) fn is_damage(e: &Error) -> bool {
    !matches!(e, Error::Io { .. } | Error::Shrunk { .. })
}

/// Largest uncompressed chunk accepted, so a corrupt header cannot demand absurd buffers.
const MAX_CHUNK_BYTES: u64 = 1 << 32;

/// Decompresses a chunk, checks its size and CRC, and hands each record inside to `f`.
///
/// This does not use mcap's streaming chunk reader: that one reserves whatever record length the
/// (possibly corrupt) decompressed bytes claim before the chunk CRC can be checked.
pub(super) fn for_each_chunk_record(
    header: &records::ChunkHeader,
    data: &[u8],
    mut f: impl FnMut(Record<'_>) -> Result<()>,
) -> Result<()> {
    use std::io::Read;
    let bad = |what: &str| Error::CorruptChunk(what.to_owned());
    if header.compressed_size != data.len() as u64 || header.uncompressed_size > MAX_CHUNK_BYTES {
        return Err(bad("implausible chunk sizes"));
    }
    let decompressed: Cow<'_, [u8]> = match header.compression.as_str() {
        "" => Cow::Borrowed(data),
        "zstd" => {
            let mut out = Vec::new();
            zstd::stream::read::Decoder::with_buffer(data)
                .map_err(|e| bad(&format!("zstd: {e}")))?
                .take(header.uncompressed_size + 1)
                .read_to_end(&mut out)
                .map_err(|e| bad(&format!("zstd: {e}")))?;
            Cow::Owned(out)
        }
        other => {
            return Err(Error::Mcap(mcap::McapError::UnsupportedCompression(
                other.into(),
            )));
        }
    };
    if decompressed.len() as u64 != header.uncompressed_size {
        return Err(bad("chunk decompresses to the wrong size"));
    }
    // A CRC of 0 means the writer did not compute one.
    if header.uncompressed_crc != 0 && crc32fast::hash(&decompressed) != header.uncompressed_crc {
        return Err(bad("chunk CRC mismatch"));
    }
    let mut rest: &[u8] = &decompressed;
    while !rest.is_empty() {
        let head = rest
            .get(..9)
            .ok_or_else(|| bad("record header cut short"))?;
        let len = u64::from_le_bytes(head[1..9].try_into().expect("8 bytes"));
        let body = usize::try_from(len)
            .ok()
            .and_then(|len| rest.get(9..9usize.checked_add(len)?))
            .ok_or_else(|| bad("record cut short"))?;
        f(record::parse(head[0], body)?)?;
        rest = &rest[9 + body.len()..];
    }
    Ok(())
}
