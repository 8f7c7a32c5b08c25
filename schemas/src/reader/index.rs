//! The index of a run file: from its summary section when the file is complete, else from a
//! linear scan that stops at the first record cut short (a file left by a killed writer).

use std::borrow::Cow;
use std::collections::{BTreeMap, BTreeSet};
use std::ops::Range;

use mcap::records::{self, Record, op};

use super::Damage;
use super::chunk::for_each_chunk_record;
use crate::topics;
use crate::{Error, Result};

/// Where a chunk lives and what it holds.
#[derive(Debug, Clone)]
pub(super) struct ChunkRef {
    /// The chunk record's body (after opcode and length) within the file.
    pub(super) body: Range<usize>,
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
    pub(super) metadata: Option<BTreeMap<String, String>>,
    pub(super) run_toml: Option<Vec<u8>>,
    /// First and last message log time.
    pub(super) time_range: Option<(u64, u64)>,
    /// Bytes of the file that were understood (all of it for a complete file).
    pub(super) readable: usize,
    pub(super) complete: bool,
    /// Corrupt chunks found while indexing.
    pub(super) damage: Vec<Damage>,
}

/// Indexes a file from its summary section; None if it has no usable one.
pub(super) fn index_from_summary(file: &[u8]) -> Option<FileIndex> {
    let summary = mcap::Summary::read(file).ok()??;
    if summary.chunk_indexes.is_empty() {
        return None;
    }
    let mut index = FileIndex {
        complete: true,
        readable: file.len(),
        ..Default::default()
    };
    let mut pending_lost: Vec<(usize, BTreeMap<u16, u64>)> = Vec::new();
    // Without any message index the writer did not emit them, and a chunk's channels are unknown;
    // with them, a chunk without any holds no messages.
    let indexed = summary
        .chunk_indexes
        .iter()
        .any(|c| !c.message_index_offsets.is_empty());
    for chunk in &summary.chunk_indexes {
        let start = usize::try_from(chunk.chunk_start_offset).ok()?;
        let end = start.checked_add(usize::try_from(chunk.chunk_length).ok()?)?;
        if chunk.chunk_length < 9 || end > file.len() {
            return None;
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
        let header_ok = file[start] == op::CHUNK
            && file
                .get(start + 1..start + 9)
                .map(|b| u64::from_le_bytes(b.try_into().expect("8 bytes")))
                == Some(chunk.chunk_length - 9);
        if header_ok {
            index.chunks.push(chunk_ref);
        } else {
            index.damage.push(Damage {
                offset: start as u64,
                reason: "damaged chunk record header".into(),
                lost: BTreeMap::new(),
            });
            pending_lost.push((index.damage.len() - 1, chunk_ref.message_indexes));
        }
    }
    index.topics = summary
        .channels
        .iter()
        .map(|(&id, channel)| (id, channel.topic.clone()))
        .collect();
    for (i, offsets) in pending_lost {
        for (channel, at) in offsets {
            if let (Some(topic), Some(n)) =
                (index.topics.get(&channel), message_index_len(file, at))
            {
                *index.damage[i].lost.entry(topic.clone()).or_default() += n;
            }
        }
    }
    let stats = summary.stats.as_ref()?;
    index.channel_counts = stats.channel_message_counts.clone();
    index.time_range =
        (stats.message_count > 0).then_some((stats.message_start_time, stats.message_end_time));
    for entry in &summary.metadata_indexes {
        if entry.name == topics::RUN_METADATA {
            index.metadata = Some(mcap::read::metadata(file, entry).ok()?.metadata);
        }
    }
    for entry in &summary.attachment_indexes {
        if entry.name == topics::RUN_TOML {
            index.run_toml = Some(mcap::read::attachment(file, entry).ok()?.data.into_owned());
        }
    }
    Some(index)
}

/// Indexes a file record by record from the start, stopping at the first record that is cut
/// short or fails to decode (the open chunk of a killed writer).
pub(super) fn linear_scan(file: &[u8]) -> FileIndex {
    let mut index = FileIndex::default();
    let mut pos = mcap::MAGIC.len();
    let mut readable = pos;
    // The damage entry that message index records right after a corrupt chunk belong to.
    let mut counting: Option<usize> = None;
    while let Some(head) = file.get(pos..pos + 9) {
        let opcode = head[0];
        let len = u64::from_le_bytes(head[1..9].try_into().expect("8 bytes"));
        let Some(end) = usize::try_from(len)
            .ok()
            .and_then(|len| (pos + 9).checked_add(len))
            .filter(|&end| end <= file.len())
        else {
            break;
        };
        let body = &file[pos + 9..end];
        if opcode != op::MESSAGE_INDEX {
            counting = None;
        }
        let ok = match opcode {
            op::CHUNK => match scan_chunk(body, pos + 9..end, &mut index) {
                Ok(()) => true,
                // Framed within the file but corrupt inside: skip it, keep scanning; the
                // message indexes that follow it say what it held. A chunk that cannot be
                // the last one is damage; the last one may be a writer's unfinished chunk.
                Err(e) if end < file.len() && next_is_record(file, end) => {
                    index.damage.push(Damage {
                        offset: pos as u64,
                        reason: e.to_string(),
                        lost: BTreeMap::new(),
                    });
                    counting = Some(index.damage.len() - 1);
                    true
                }
                Err(_) => false,
            },
            op::MESSAGE_INDEX => {
                if let (Some(i), Ok(Record::MessageIndex(mi))) =
                    (counting, mcap::parse_record(opcode, body))
                    && let Some(topic) = index.topics.get(&mi.channel_id).cloned()
                {
                    *index.damage[i].lost.entry(topic).or_default() += mi.records.len() as u64;
                }
                true
            }
            op::SCHEMA | op::CHANNEL | op::METADATA | op::ATTACHMENT => {
                match mcap::parse_record(opcode, body) {
                    Ok(record) => {
                        note_record(record, &mut index);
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
            break;
        }
    }
    index.readable = readable;
    index
}

/// Whether a plausible record header starts at `at` (a known opcode and a length that fits
/// in the file): the sign that a corrupt chunk before it is damage, not a cut-off end.
pub(super) fn next_is_record(file: &[u8], at: usize) -> bool {
    let Some(head) = file.get(at..at + 9) else {
        return false;
    };
    let len = u64::from_le_bytes(head[1..9].try_into().expect("8 bytes"));
    (0x01..=0x0f).contains(&head[0])
        && usize::try_from(len)
            .ok()
            .and_then(|l| (at + 9).checked_add(l))
            .is_some_and(|e| e <= file.len())
}

/// The number of entries of the message index record at `at`, if it decodes.
pub(super) fn message_index_len(file: &[u8], at: u64) -> Option<u64> {
    let at = usize::try_from(at).ok()?;
    let head = file.get(at..at.checked_add(9)?)?;
    if head[0] != op::MESSAGE_INDEX {
        return None;
    }
    let len = usize::try_from(u64::from_le_bytes(head[1..9].try_into().ok()?)).ok()?;
    let body = file.get(at + 9..(at + 9).checked_add(len)?)?;
    match mcap::parse_record(op::MESSAGE_INDEX, body).ok()? {
        Record::MessageIndex(mi) => Some(mi.records.len() as u64),
        _ => None,
    }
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
        Record::Attachment { header, data, .. } if header.name == topics::RUN_TOML => {
            index.run_toml = Some(Cow::into_owned(data));
        }
        _ => {}
    }
}

/// Decompresses a chunk during the linear scan, noting its channels, message counts and times.
/// Nothing is kept unless the whole chunk decodes.
pub(super) fn scan_chunk(body: &[u8], range: Range<usize>, index: &mut FileIndex) -> Result<()> {
    let Record::Chunk { header, data } = mcap::parse_record(op::CHUNK, body)? else {
        return Err(Error::Mcap(mcap::McapError::BadIndex));
    };
    let mut records = Vec::new();
    let mut counts: BTreeMap<u16, u64> = BTreeMap::new();
    let mut times: Option<(u64, u64)> = None;
    for_each_chunk_record(&header, &data, |record| {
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
