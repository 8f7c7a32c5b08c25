//! One chunk of a run file: decompressed, its size and CRC checked before any record inside
//! is trusted, and its messages on some channels within a time window.

use std::borrow::Cow;
use std::collections::BTreeSet;

use mcap::records::{self, Record, op};

use super::RawMessage;
use super::index::ChunkRef;
use super::record;
use super::source::Source;
use crate::error::ChunkFault;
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
    for_each_chunk_record(
        chunk.body.start.saturating_sub(9),
        &header,
        &data,
        |record| {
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
        },
    )?;
    Ok(out)
}

/// Why a chunk is damage, for [`Damage`](crate::reader::Damage)'s reason: the fault alone
/// when it is one (the damage already gives the offset), else the error.
pub(crate) fn chunk_reason(e: &Error) -> String {
    match e {
        Error::CorruptChunk { fault, .. } => fault.to_string(),
        e => e.to_string(),
    }
}

/// Whether an error reading a chunk is damage of that chunk (skipped, listed, the rest read)
/// rather than a failure to read the file at all.
pub(super) fn is_damage(e: &Error) -> bool {
    !matches!(e, Error::Io { .. } | Error::Shrunk { .. })
}

/// Largest uncompressed chunk accepted, so a corrupt header cannot demand absurd buffers.
const MAX_CHUNK_BYTES: u64 = 1 << 32;

/// Decompresses a chunk (its record at byte `offset` of the file), checks its size and CRC,
/// and hands each record inside to `f`.
///
/// This does not use mcap's streaming chunk reader: that one reserves whatever record length the
/// (possibly corrupt) decompressed bytes claim before the chunk CRC can be checked.
pub(super) fn for_each_chunk_record(
    offset: u64,
    header: &records::ChunkHeader,
    data: &[u8],
    mut f: impl FnMut(Record<'_>) -> Result<()>,
) -> Result<()> {
    use std::io::Read;
    let bad = |fault: ChunkFault| Error::CorruptChunk { offset, fault };
    if header.compressed_size != data.len() as u64 || header.uncompressed_size > MAX_CHUNK_BYTES {
        return Err(bad(ChunkFault::Sizes {
            compressed: header.compressed_size,
            present: data.len() as u64,
            uncompressed: header.uncompressed_size,
        }));
    }
    let decompressed: Cow<'_, [u8]> = match header.compression.as_str() {
        "" => Cow::Borrowed(data),
        "zstd" => {
            let mut out = Vec::new();
            zstd::stream::read::Decoder::with_buffer(data)
                .map_err(|e| bad(ChunkFault::Zstd(e.to_string())))?
                .take(header.uncompressed_size + 1)
                .read_to_end(&mut out)
                .map_err(|e| bad(ChunkFault::Zstd(e.to_string())))?;
            Cow::Owned(out)
        }
        other => {
            return Err(Error::Mcap(mcap::McapError::UnsupportedCompression(
                other.into(),
            )));
        }
    };
    if decompressed.len() as u64 != header.uncompressed_size {
        return Err(bad(ChunkFault::Length {
            expected: header.uncompressed_size,
            found: decompressed.len() as u64,
        }));
    }
    // A CRC of 0 means the writer did not compute one.
    let crc = crc32fast::hash(&decompressed);
    if header.uncompressed_crc != 0 && crc != header.uncompressed_crc {
        return Err(bad(ChunkFault::Crc {
            expected: header.uncompressed_crc,
            found: crc,
        }));
    }
    let mut rest: &[u8] = &decompressed;
    while !rest.is_empty() {
        let at = (decompressed.len() - rest.len()) as u64;
        let cut = || bad(ChunkFault::RecordCut { at });
        let head = rest.get(..9).ok_or_else(cut)?;
        let len = u64::from_le_bytes(head[1..9].try_into().expect("8 bytes"));
        let body = usize::try_from(len)
            .ok()
            .and_then(|len| rest.get(9..9usize.checked_add(len)?))
            .ok_or_else(cut)?;
        f(record::parse(head[0], body)?)?;
        rest = &rest[9 + body.len()..];
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header(data: &[u8], crc: u32) -> records::ChunkHeader {
        records::ChunkHeader {
            message_start_time: 0,
            message_end_time: 0,
            uncompressed_size: data.len() as u64,
            uncompressed_crc: crc,
            compression: String::new(),
            compressed_size: data.len() as u64,
        }
    }

    fn fault(r: Result<()>) -> (u64, ChunkFault) {
        match r {
            Err(Error::CorruptChunk { offset, fault }) => (offset, fault),
            other => panic!("expected a corrupt chunk, got {other:?}"),
        }
    }

    #[test]
    fn a_chunk_fault_names_the_offset_and_what_was_expected_and_found() {
        // An empty record of opcode 0x42 and a length that claims 100 bytes.
        let mut data = vec![0x42];
        data.extend(100u64.to_le_bytes());
        let good = crc32fast::hash(&data);
        let (offset, f) = fault(for_each_chunk_record(
            77,
            &header(&data, good ^ 1),
            &data,
            |_| Ok(()),
        ));
        assert_eq!(offset, 77);
        assert_eq!(
            f,
            ChunkFault::Crc {
                expected: good ^ 1,
                found: good
            }
        );
        let (_, f) = fault(for_each_chunk_record(
            77,
            &header(&data, good),
            &data,
            |_| Ok(()),
        ));
        assert_eq!(f, ChunkFault::RecordCut { at: 0 });
        let mut h = header(&data, good);
        h.uncompressed_size += 1;
        let (_, f) = fault(for_each_chunk_record(5, &h, &data, |_| Ok(())));
        assert_eq!(
            f,
            ChunkFault::Length {
                expected: data.len() as u64 + 1,
                found: data.len() as u64
            }
        );
        let e = Error::CorruptChunk {
            offset: 77,
            fault: f,
        };
        assert_eq!(
            e.to_string(),
            "corrupt chunk at byte 77: chunk decompresses to 9 bytes, its header says 10"
        );
    }
}
