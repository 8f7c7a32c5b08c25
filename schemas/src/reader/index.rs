//! The index of a run file: from its summary section when the file is complete, else from a
//! linear scan that stops at the first record cut short (a file left by a killed writer).
//!
//! Nothing here trusts a length or offset read from the file beyond the file's size, and the
//! summary is used only when its CRC (in the footer) matches: a summary with a flipped byte
//! is damage, and the file is then indexed by the scan, which reads the same chunks.

use std::borrow::Cow;
use std::collections::{BTreeMap, BTreeSet};
use std::ops::Range;

use mcap::records::{self, Record, op};

use super::Damage;
use super::chunk::{chunk_reason, for_each_chunk_record};
use super::record;
use super::source::Source;
use crate::topics;
use crate::{Error, Result};

/// Where a chunk lives and what it holds.
#[derive(Debug, Clone)]
pub(super) struct ChunkRef {
    /// The chunk record's body (after opcode and length) within the file.
    pub(super) body: Range<u64>,
    pub(super) start_time: u64,
    pub(super) end_time: u64,
    /// Channels with messages in the chunk, when known.
    pub(super) channels: Option<BTreeSet<u16>>,
    /// Offsets of the chunk's message index records, per channel (from the summary).
    pub(super) message_indexes: BTreeMap<u16, u64>,
}

/// The index built when a file is opened.
#[derive(Debug, Default)]
pub(super) struct FileIndex {
    pub(super) chunks: Vec<ChunkRef>,
    pub(super) topics: BTreeMap<u16, String>,
    pub(super) channel_counts: BTreeMap<u16, u64>,
    /// The `granrot.run` metadata record, if it decoded.
    pub(super) metadata: Option<BTreeMap<String, String>>,
    /// Its copy (`granrot.run.copy`, with run.toml and a CRC), if it decoded.
    pub(super) metadata_copy: Option<BTreeMap<String, String>>,
    pub(super) run_toml: Option<Vec<u8>>,
    /// Offsets of the metadata records and attachments, by name (for the damage list).
    pub(super) offsets: BTreeMap<String, u64>,
    /// First and last message log time.
    pub(super) time_range: Option<(u64, u64)>,
    /// Bytes of the file that were understood (all of it for a complete file).
    pub(super) readable: u64,
    /// The scan reached the Data End record: the data section is whole.
    pub(super) data_end: bool,
    pub(super) complete: bool,
    /// Corrupt records found while indexing.
    pub(super) damage: Vec<Damage>,
}

/// What the end of a file says about its summary.
pub(super) enum Summary {
    /// No footer or no summary section (a file cut short, or written without one).
    Absent,
    /// A summary that fails its CRC or does not decode: the reason.
    Damaged(String),
    Indexed(Box<FileIndex>),
}

fn le64(b: &[u8]) -> u64 {
    u64::from_le_bytes(b[..8].try_into().expect("8 bytes"))
}

/// Footer record (opcode, length, summary start, summary offset start, CRC) and magic.
const FOOTER_BYTES: u64 = 9 + 20;

/// Indexes a file from its summary section.
pub(super) fn index_from_summary(src: &Source) -> Result<Summary> {
    let len = src.len();
    let magic = mcap::MAGIC.len() as u64;
    let Some(footer_at) = len.checked_sub(FOOTER_BYTES + magic) else {
        return Ok(Summary::Absent);
    };
    if footer_at < magic {
        return Ok(Summary::Absent);
    }
    let tail = src.bytes(footer_at..len)?;
    let (footer, end_magic) = tail.split_at(FOOTER_BYTES as usize);
    if end_magic != mcap::MAGIC {
        return Ok(Summary::Absent);
    }
    if footer[0] != op::FOOTER || le64(&footer[1..]) != 20 {
        return Ok(Summary::Damaged("damaged footer".into()));
    }
    let summary_start = le64(&footer[9..]);
    let crc = u32::from_le_bytes(footer[25..29].try_into().expect("4 bytes"));
    if summary_start == 0 {
        return Ok(Summary::Absent);
    }
    if !(magic..=footer_at).contains(&summary_start) {
        return Ok(Summary::Damaged(
            "the footer points outside the file".into(),
        ));
    }
    let summary = src.bytes(summary_start..footer_at)?;
    if crc != 0 {
        let mut h = crc32fast::Hasher::new();
        h.update(&summary);
        h.update(&footer[..25]);
        if h.finalize() != crc {
            return Ok(Summary::Damaged("summary CRC mismatch".into()));
        }
    }
    let mut index = FileIndex {
        complete: true,
        readable: len,
        ..Default::default()
    };
    let mut chunk_indexes = Vec::new();
    let mut metadata_at = Vec::new();
    let mut attachments_at = Vec::new();
    let mut stats = None;
    let mut rest: &[u8] = &summary;
    while !rest.is_empty() {
        let Some(head) = rest.get(..9) else {
            return Ok(Summary::Damaged("summary record cut short".into()));
        };
        let Some(body) = usize::try_from(le64(&head[1..]))
            .ok()
            .and_then(|l| rest.get(9..9usize.checked_add(l)?))
        else {
            return Ok(Summary::Damaged("summary record cut short".into()));
        };
        match record::parse(head[0], body) {
            Ok(Record::Channel(c)) => {
                index.topics.insert(c.id, c.topic);
            }
            Ok(Record::ChunkIndex(c)) => chunk_indexes.push(c),
            Ok(Record::MetadataIndex(m)) => metadata_at.push(m),
            Ok(Record::AttachmentIndex(a)) => attachments_at.push(a),
            Ok(Record::Statistics(s)) => stats = Some(s),
            Ok(_) => {}
            Err(e) => return Ok(Summary::Damaged(format!("summary record: {e}"))),
        }
        rest = &rest[9 + body.len()..];
    }
    let Some(stats) = stats else {
        return Ok(Summary::Damaged("no statistics in the summary".into()));
    };
    if chunk_indexes.is_empty() {
        return Ok(Summary::Absent);
    }
    // Without any message index the writer did not emit them, and a chunk's channels are
    // unknown; with them, a chunk without any holds no messages.
    let indexed = chunk_indexes
        .iter()
        .any(|c| !c.message_index_offsets.is_empty());
    for chunk in chunk_indexes {
        let start = chunk.chunk_start_offset;
        let Some(end) = start.checked_add(chunk.chunk_length) else {
            return Ok(Summary::Damaged(
                "a chunk index past the end of the file".into(),
            ));
        };
        if chunk.chunk_length < 9 || end > summary_start {
            return Ok(Summary::Damaged(
                "a chunk index past the end of the file".into(),
            ));
        }
        let chunk_ref = ChunkRef {
            body: start + 9..end,
            start_time: chunk.message_start_time,
            end_time: chunk.message_end_time,
            channels: indexed.then(|| chunk.message_index_offsets.keys().copied().collect()),
            message_indexes: chunk.message_index_offsets.clone(),
        };
        // The summary says where the chunk is; a damaged record header there makes the
        // chunk unreadable, not the file.
        let head = src.bytes(start..start + 9)?;
        if head[0] == op::CHUNK && le64(&head[1..]) == chunk.chunk_length - 9 {
            index.chunks.push(chunk_ref);
        } else {
            let mut lost = BTreeMap::new();
            for (channel, &at) in &chunk_ref.message_indexes {
                if let (Some(topic), Some(n)) =
                    (index.topics.get(channel), message_index_len(src, at)?)
                {
                    *lost.entry(topic.clone()).or_default() += n;
                }
            }
            index.damage.push(Damage {
                offset: start,
                what: "chunk".into(),
                reason: "damaged chunk record header".into(),
                lost,
            });
        }
    }
    index.channel_counts = stats.channel_message_counts.clone();
    index.time_range =
        (stats.message_count > 0).then_some((stats.message_start_time, stats.message_end_time));
    for entry in metadata_at {
        index.offsets.insert(entry.name.clone(), entry.offset);
        let record = indexed_record(src, entry.offset, entry.length, op::METADATA)?;
        match record
            .as_deref()
            .map(|body| record::parse(op::METADATA, body))
        {
            Some(Ok(Record::Metadata(m))) if m.name == entry.name => {
                note_record(Record::Metadata(m), &mut index)
            }
            _ if is_ours_metadata(&entry.name) => index.damage.push(Damage::record(
                entry.offset,
                format!("{} metadata record", entry.name),
                "does not decode".into(),
            )),
            _ => {}
        }
    }
    for entry in attachments_at {
        if entry.name != topics::RUN_TOML {
            continue;
        }
        index.offsets.insert(entry.name.clone(), entry.offset);
        let record = indexed_record(src, entry.offset, entry.length, op::ATTACHMENT)?;
        match record
            .as_deref()
            .map(|body| record::parse(op::ATTACHMENT, body))
        {
            Some(Ok(r @ Record::Attachment { .. })) => note_record(r, &mut index),
            Some(Err(e)) => index.damage.push(Damage::record(
                entry.offset,
                format!("{} attachment", entry.name),
                e.to_string(),
            )),
            _ => index.damage.push(Damage::record(
                entry.offset,
                format!("{} attachment", entry.name),
                "damaged record header".into(),
            )),
        }
    }
    Ok(Summary::Indexed(Box::new(index)))
}

fn is_ours_metadata(name: &str) -> bool {
    name == topics::RUN_METADATA || name == topics::RUN_METADATA_COPY
}

/// The body of the record an index entry points at, if its header is the one expected.
fn indexed_record(src: &Source, offset: u64, length: u64, opcode: u8) -> Result<Option<Vec<u8>>> {
    let Some(end) = offset.checked_add(length) else {
        return Ok(None);
    };
    if length < 9 {
        return Ok(None);
    }
    let Some(record) = src.get(offset..end)? else {
        return Ok(None);
    };
    if record[0] != opcode || le64(&record[1..]) != length - 9 {
        return Ok(None);
    }
    Ok(Some(record[9..].to_vec()))
}

/// Indexes a file record by record from the start, stopping at the first record that is cut
/// short or fails to decode (the open chunk of a killed writer).
pub(super) fn linear_scan(src: &Source) -> Result<FileIndex> {
    let mut index = FileIndex::default();
    let len = src.len();
    let mut pos = mcap::MAGIC.len() as u64;
    let mut readable = pos;
    // The damage entry that message index records right after a corrupt chunk belong to.
    let mut counting: Option<usize> = None;
    while let Some(head) = src.get(pos..pos + 9)? {
        let opcode = head[0];
        let Some(end) = (pos + 9)
            .checked_add(le64(&head[1..]))
            .filter(|&end| end <= len)
        else {
            break;
        };
        if opcode != op::MESSAGE_INDEX {
            counting = None;
        }
        // Records the index does not need are not read (no allocation for them).
        let wanted = matches!(
            opcode,
            op::CHUNK
                | op::MESSAGE_INDEX
                | op::SCHEMA
                | op::CHANNEL
                | op::METADATA
                | op::ATTACHMENT
        );
        let body = if wanted {
            src.bytes(pos + 9..end)?
        } else {
            Vec::new()
        };
        // Framed within the file but corrupt inside: skipped when a record follows it (the
        // message indexes that follow a chunk say what it held). A record that cannot be the
        // last one is damage; the last one may be a writer's unfinished chunk.
        let not_last = || -> Result<bool> { Ok(end < len && next_is_record(src, end)?) };
        let ok = match opcode {
            op::CHUNK => match scan_chunk(&body, pos + 9..end, &mut index) {
                Ok(()) => true,
                Err(e) if not_last()? => {
                    index.damage.push(Damage {
                        offset: pos,
                        what: "chunk".into(),
                        reason: chunk_reason(&e),
                        lost: BTreeMap::new(),
                    });
                    counting = Some(index.damage.len() - 1);
                    true
                }
                Err(_) => false,
            },
            op::MESSAGE_INDEX => {
                if let (Some(i), Ok(Record::MessageIndex(mi))) =
                    (counting, record::parse(opcode, &body))
                    && let Some(topic) = index.topics.get(&mi.channel_id).cloned()
                {
                    *index.damage[i].lost.entry(topic).or_default() += mi.records.len() as u64;
                }
                true
            }
            op::SCHEMA | op::CHANNEL | op::METADATA | op::ATTACHMENT => {
                match record::parse(opcode, &body) {
                    Ok(record) => {
                        let name = match &record {
                            Record::Metadata(m) => Some(m.name.clone()),
                            Record::Attachment { header, .. } => Some(header.name.clone()),
                            _ => None,
                        };
                        if let Some(name) = name {
                            index.offsets.insert(name, pos);
                        }
                        note_record(record, &mut index);
                        true
                    }
                    Err(e) if not_last()? => {
                        let what = match opcode {
                            op::METADATA => "metadata record",
                            op::ATTACHMENT => "run.toml attachment (probably)",
                            _ => "schema or channel record",
                        };
                        index
                            .damage
                            .push(Damage::record(pos, what.into(), e.to_string()));
                        true
                    }
                    Err(_) => false,
                }
            }
            _ => true,
        };
        if !ok {
            break;
        }
        pos = end;
        readable = end;
        if opcode == op::DATA_END || opcode == op::FOOTER {
            index.data_end = true;
            break;
        }
    }
    index.readable = readable;
    Ok(index)
}

/// Whether a plausible record header starts at `at` (a known opcode and a length that fits
/// in the file): the sign that a corrupt record before it is damage, not a cut-off end.
pub(super) fn next_is_record(src: &Source, at: u64) -> Result<bool> {
    let Some(head) = src.get(at..at + 9)? else {
        return Ok(false);
    };
    Ok((0x01..=0x0f).contains(&head[0])
        && (at + 9)
            .checked_add(le64(&head[1..]))
            .is_some_and(|e| e <= src.len()))
}

/// The number of entries of the message index record at `at`, if it decodes.
pub(super) fn message_index_len(src: &Source, at: u64) -> Result<Option<u64>> {
    let Some(head) = src.get(at..at.saturating_add(9))? else {
        return Ok(None);
    };
    if head[0] != op::MESSAGE_INDEX {
        return Ok(None);
    }
    let Some(end) = (at + 9).checked_add(le64(&head[1..])) else {
        return Ok(None);
    };
    let Some(body) = src.get(at + 9..end)? else {
        return Ok(None);
    };
    Ok(match record::parse(op::MESSAGE_INDEX, &body) {
        Ok(Record::MessageIndex(mi)) => Some(mi.records.len() as u64),
        _ => None,
    })
}

/// Records the parts of a top-level or in-chunk record that the index keeps.
pub(super) fn note_record(record: Record<'_>, index: &mut FileIndex) {
    match record {
        Record::Channel(records::Channel { id, topic, .. }) => {
            index.topics.insert(id, topic);
        }
        Record::Metadata(records::Metadata { name, metadata }) if name == topics::RUN_METADATA => {
            index.metadata = Some(metadata);
        }
        Record::Metadata(records::Metadata { name, metadata })
            if name == topics::RUN_METADATA_COPY =>
        {
            index.metadata_copy = Some(metadata);
        }
        Record::Attachment { header, data, .. } if header.name == topics::RUN_TOML => {
            index.run_toml = Some(Cow::into_owned(data));
        }
        _ => {}
    }
}

/// Decompresses a chunk during the linear scan, noting its channels, message counts and times.
/// Nothing is kept unless the whole chunk decodes.
pub(super) fn scan_chunk(body: &[u8], range: Range<u64>, index: &mut FileIndex) -> Result<()> {
    let Record::Chunk { header, data } = record::parse(op::CHUNK, body)? else {
        return Err(Error::Mcap(mcap::McapError::BadIndex));
    };
    let mut records = Vec::new();
    let mut counts: BTreeMap<u16, u64> = BTreeMap::new();
    let mut times: Option<(u64, u64)> = None;
    for_each_chunk_record(range.start.saturating_sub(9), &header, &data, |record| {
        match record {
            Record::Message { header, .. } => {
                *counts.entry(header.channel_id).or_default() += 1;
                let t = header.log_time;
                times = Some(times.map_or((t, t), |(a, b)| (a.min(t), b.max(t))));
            }
            other => records.push(other.into_owned()),
        }
        Ok(())
    })?;
    for record in records {
        note_record(record, index);
    }
    if let Some((a, b)) = times {
        index.time_range = Some(
            index
                .time_range
                .map_or((a, b), |(start, end)| (start.min(a), end.max(b))),
        );
    }
    let (start_time, end_time) = times.unwrap_or((0, 0));
    index.chunks.push(ChunkRef {
        body: range,
        start_time,
        end_time,
        channels: Some(counts.keys().copied().collect()),
        message_indexes: BTreeMap::new(),
    });
    for (channel, n) in counts {
        *index.channel_counts.entry(channel).or_default() += n;
    }
    Ok(())
}
