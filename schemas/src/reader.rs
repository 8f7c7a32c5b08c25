//! [`RunReader`]: streaming access to a granrot file for the analysis tools.
//!
//! The file is memory-mapped and only one chunk is decompressed at a time, so memory use does not
//! grow with the file. A complete file is indexed from its summary (chunk index with time bounds
//! and channels, statistics, metadata and attachment indexes). A file without a valid summary, as
//! left by a killed writer, is indexed by a linear scan that stops at the first record that is
//! cut short; everything before it is readable and [`RunReader::is_complete`] is false.
//!
//! A chunk that is corrupt (bad CRC, bad compression, a damaged record header) but framed
//! within the file is skipped, not fatal: the chunks before and after it stay readable, and
//! [`RunReader::damage`] lists it with its offset, the reason and the messages lost (from the
//! message indexes). A file with a valid summary is complete even with damaged chunks; a
//! damaged chunk is reported as corruption, never as truncation. Bad bytes give errors or
//! [`Damage`], never panics.

use std::borrow::Cow;
use std::collections::{BTreeMap, BTreeSet, VecDeque};
use std::fs::File;
use std::ops::Range;
use std::path::{Path, PathBuf};

use mcap::records::{self, Record, op};
use prost::Message;

use crate::codec;
use crate::topics::{self, ns_to_time, time_to_ns};
use crate::{Error, Result, RunMetadata, pb};

/// One decoded position frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    pub step: u64,
    pub time: f64,
    pub turn: f64,
    pub precision: f64,
    /// Position of every particle, in particle-id order.
    pub positions: Vec<[f64; 3]>,
}

/// A message as stored, before protobuf decoding.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RawMessage {
    /// MCAP log time in nanoseconds of simulated time.
    pub log_time: u64,
    pub data: Vec<u8>,
}

/// A corrupt chunk that the reader skipped.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Damage {
    /// Byte offset of the chunk record in the file.
    pub offset: u64,
    /// What is wrong with it.
    pub reason: String,
    /// Messages it held, per topic, when the message indexes say (empty when unknown).
    pub lost: BTreeMap<String, u64>,
}

impl std::fmt::Display for Damage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "corrupt chunk at byte {} ({}) skipped",
            self.offset, self.reason
        )?;
        if self.lost.is_empty() {
            write!(f, "; the messages it held are lost")
        } else {
            let total: u64 = self.lost.values().sum();
            let per: Vec<String> = self.lost.iter().map(|(t, n)| format!("{n} {t}")).collect();
            write!(f, "; {total} messages lost ({})", per.join(", "))
        }
    }
}

/// Where a chunk lives and what it holds.
#[derive(Debug, Clone)]
struct ChunkRef {
    /// The chunk record's body (after opcode and length) within the file.
    body: Range<usize>,
    start_time: u64,
    end_time: u64,
    /// Channels with messages in the chunk, when known.
    channels: Option<BTreeSet<u16>>,
    /// Offsets of the chunk's message index records, per channel (from the summary).
    message_indexes: BTreeMap<u16, u64>,
}

/// The index built when a file is opened.
#[derive(Debug, Default)]
struct FileIndex {
    chunks: Vec<ChunkRef>,
    topics: BTreeMap<u16, String>,
    channel_counts: BTreeMap<u16, u64>,
    metadata: Option<BTreeMap<String, String>>,
    run_toml: Option<Vec<u8>>,
    /// First and last message log time.
    time_range: Option<(u64, u64)>,
    /// Bytes of the file that were understood (all of it for a complete file).
    readable: usize,
    complete: bool,
    /// Corrupt chunks found while indexing.
    damage: Vec<Damage>,
}

/// A granrot run file opened for reading.
pub struct RunReader {
    mmap: memmap2::Mmap,
    path: PathBuf,
    index: FileIndex,
    metadata: RunMetadata,
    run_toml: Option<String>,
    counts: BTreeMap<String, u64>,
    /// Corrupt chunks found so far (at opening, or later when a chunk is first read).
    damage: std::sync::Mutex<Vec<Damage>>,
}

impl std::fmt::Debug for RunReader {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RunReader")
            .field("path", &self.path)
            .field("complete", &self.index.complete)
            .field("chunks", &self.index.chunks.len())
            .field("counts", &self.counts)
            .finish_non_exhaustive()
    }
}

impl RunReader {
    /// Opens and indexes a file; fails if it is not MCAP or lacks the `granrot.run` metadata.
    pub fn open(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref().to_owned();
        let io = |cause| Error::Io {
            path: path.clone(),
            cause,
        };
        let file = File::open(&path).map_err(io)?;
        // SAFETY: the map is read-only and granrot files are not modified once written; a file
        // still being appended to is only ever grown, which leaves the mapped prefix valid.
        let mmap = unsafe { memmap2::Mmap::map(&file) }.map_err(io)?;
        if !mmap.starts_with(mcap::MAGIC) {
            return Err(Error::NotMcap { path });
        }
        let index = index_from_summary(&mmap).unwrap_or_else(|| linear_scan(&mmap));
        let metadata = index
            .metadata
            .as_ref()
            .ok_or_else(|| Error::Missing(format!("the {} metadata record", topics::RUN_METADATA)))
            .and_then(RunMetadata::from_map)?;
        let run_toml = index
            .run_toml
            .as_ref()
            .map(|bytes| String::from_utf8_lossy(bytes).into_owned());
        let mut counts: BTreeMap<String, u64> = index
            .topics
            .values()
            .map(|topic| (topic.clone(), 0))
            .collect();
        for (channel, n) in &index.channel_counts {
            if let Some(topic) = index.topics.get(channel) {
                *counts.entry(topic.clone()).or_default() += n;
            }
        }
        let damage = std::sync::Mutex::new(index.damage.clone());
        Ok(Self {
            mmap,
            path,
            index,
            metadata,
            run_toml,
            counts,
            damage,
        })
    }

    /// Corrupt chunks skipped so far: those found when the file was opened, and those found
    /// since while reading (a chunk's CRC is only checked when it is decompressed). Tools
    /// print them as warnings once their reading is done.
    pub fn damage(&self) -> Vec<Damage> {
        self.damage.lock().map(|d| d.clone()).unwrap_or_default()
    }

    /// Decompresses and checks every chunk, so that [`Self::damage`] lists all corrupt ones
    /// (reading otherwise finds a chunk's damage only when it is first decompressed).
    pub fn verify(&self) {
        let none = BTreeSet::new();
        for chunk in &self.index.chunks {
            if let Err(e) = chunk_messages(&self.mmap, chunk, &none, 0, u64::MAX) {
                self.note_damage(chunk, &e);
            }
        }
    }

    /// Notes a chunk found corrupt while reading (once per chunk).
    fn note_damage(&self, chunk: &ChunkRef, e: &Error) {
        let offset = (chunk.body.start - 9) as u64;
        if let Ok(mut d) = self.damage.lock()
            && !d.iter().any(|x| x.offset == offset)
        {
            let mut lost = BTreeMap::new();
            for (channel, &at) in &chunk.message_indexes {
                if let (Some(topic), Some(n)) = (
                    self.index.topics.get(channel),
                    message_index_len(&self.mmap, at),
                ) {
                    *lost.entry(topic.clone()).or_default() += n;
                }
            }
            d.push(Damage {
                offset,
                reason: e.to_string(),
                lost,
            });
        }
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The run parameters from the `granrot.run` metadata record.
    pub fn metadata(&self) -> &RunMetadata {
        &self.metadata
    }

    /// The `run.toml` attachment, if present (lossily decoded as UTF-8).
    pub fn run_toml(&self) -> Option<&str> {
        self.run_toml.as_deref()
    }

    /// True when the file has its summary and footer, i.e. the writer finished.
    pub fn is_complete(&self) -> bool {
        self.index.complete
    }

    /// Size of the file in bytes.
    pub fn file_size(&self) -> u64 {
        self.mmap.len() as u64
    }

    /// Bytes from the start of the file that could be read; less than [`Self::file_size`] for a
    /// truncated file.
    pub fn readable_bytes(&self) -> u64 {
        self.index.readable as u64
    }

    /// Number of messages per topic (every registered topic is listed, possibly with 0).
    pub fn message_counts(&self) -> &BTreeMap<String, u64> {
        &self.counts
    }

    /// First and last message log time, in simulated time units.
    pub fn time_range(&self) -> Option<(f64, f64)> {
        let (start, end) = self.index.time_range?;
        Some((ns_to_time(start), ns_to_time(end)))
    }

    fn channels_of(&self, topic: &str) -> BTreeSet<u16> {
        self.index
            .topics
            .iter()
            .filter(|(_, t)| t.as_str() == topic)
            .map(|(&id, _)| id)
            .collect()
    }

    /// Undecoded messages of one topic with log time in `[t0_ns, t1_ns]`, in file order.
    pub fn raw_messages(&self, topic: &str, t0_ns: u64, t1_ns: u64) -> RawMessages<'_> {
        RawMessages {
            reader: self,
            channels: self.channels_of(topic),
            t0: t0_ns,
            t1: t1_ns,
            next_chunk: 0,
            pending: VecDeque::new(),
            done: false,
        }
    }

    fn decoded<T: Message + Default>(
        &self,
        topic: &str,
        what: &'static str,
    ) -> impl Iterator<Item = Result<T>> + '_ {
        self.raw_messages(topic, 0, u64::MAX)
            .map(move |raw| decode_message(&raw?.data, what))
    }

    /// Species and diameters (the first message on `/granrot/particles`), if written.
    pub fn particles(&self) -> Result<Option<pb::Particles>> {
        self.decoded(topics::PARTICLES, "Particles")
            .next()
            .transpose()
    }

    /// Every position frame, decoded.
    pub fn frames(&self) -> Frames<'_> {
        self.frames_between(f64::NEG_INFINITY, f64::INFINITY)
    }

    /// Frames with time in `[t0, t1]` (simulated time units); only chunks overlapping that range
    /// are decompressed.
    pub fn frames_between(&self, t0: f64, t1: f64) -> Frames<'_> {
        self.frames_between_ns(time_to_ns(t0), time_to_ns(t1))
    }

    /// Frames with log time in `[t0_ns, t1_ns]`.
    pub(crate) fn frames_between_ns(&self, t0_ns: u64, t1_ns: u64) -> Frames<'_> {
        Frames {
            reader: self,
            messages: self.raw_messages(topics::FRAME, t0_ns, t1_ns),
            keyframe: None,
        }
    }

    /// Every `SliceConcentrations` message.
    pub fn slices(&self) -> impl Iterator<Item = Result<pb::SliceConcentrations>> + '_ {
        self.decoded(topics::SLICES, "SliceConcentrations")
    }

    /// Every `Diagnostics` message.
    pub fn diagnostics(&self) -> impl Iterator<Item = Result<pb::Diagnostics>> + '_ {
        self.decoded(topics::DIAGNOSTICS, "Diagnostics")
    }

    /// Every `/particles` point cloud (`foxglove.PointCloud`, see [`crate::cloud::points`]).
    pub fn point_clouds(
        &self,
    ) -> impl Iterator<Item = Result<foxglove::messages::PointCloud>> + '_ {
        self.decoded(topics::POINT_CLOUD, "PointCloud")
    }

    /// Every `Checkpoint` message.
    pub fn checkpoints(&self) -> impl Iterator<Item = Result<pb::Checkpoint>> + '_ {
        self.decoded(topics::CHECKPOINT, "Checkpoint")
    }

    /// The last readable checkpoint, found by decompressing chunks from the end.
    pub fn last_checkpoint(&self) -> Result<Option<pb::Checkpoint>> {
        self.last_checkpoint_raw()?
            .map(|raw| decode_message(&raw.data, "Checkpoint"))
            .transpose()
    }

    /// The last readable checkpoint message as stored (a resumed file records its CRC).
    pub fn last_checkpoint_raw(&self) -> Result<Option<RawMessage>> {
        let channels = self.channels_of(topics::CHECKPOINT);
        for chunk in self.index.chunks.iter().rev() {
            if !chunk_may_hold(chunk, &channels, 0, u64::MAX) {
                continue;
            }
            let mut messages = match chunk_messages(&self.mmap, chunk, &channels, 0, u64::MAX) {
                Ok(m) => m,
                Err(e) => {
                    self.note_damage(chunk, &e);
                    continue;
                }
            };
            if let Some(last) = messages.pop() {
                return Ok(Some(last));
            }
        }
        Ok(None)
    }

    /// Finds the keyframe with `step` among frames logged at or before `before_ns`.
    fn find_keyframe(&self, step: u64, before_ns: u64) -> Result<Vec<f64>> {
        let channels = self.channels_of(topics::FRAME);
        for chunk in self.index.chunks.iter().rev() {
            if !chunk_may_hold(chunk, &channels, 0, before_ns) {
                continue;
            }
            let messages = match chunk_messages(&self.mmap, chunk, &channels, 0, before_ns) {
                Ok(m) => m,
                Err(e) => {
                    self.note_damage(chunk, &e);
                    continue;
                }
            };
            for raw in messages {
                let frame: pb::ParticleFrame = decode_message(&raw.data, "ParticleFrame")?;
                if frame.step == step && frame.codec() == pb::FrameCodec::Key {
                    return codec::decode_positions(&frame.data);
                }
            }
        }
        Err(Error::Missing(format!("keyframe at step {step}")))
    }
}

/// Decodes a checkpoint message as returned by [`RunReader::last_checkpoint_raw`].
pub fn decode_checkpoint(raw: &RawMessage) -> Result<pb::Checkpoint> {
    decode_message(&raw.data, "Checkpoint")
}

fn decode_message<T: Message + Default>(data: &[u8], what: &'static str) -> Result<T> {
    T::decode(data).map_err(|source| Error::Decode { what, source })
}

fn chunk_may_hold(chunk: &ChunkRef, channels: &BTreeSet<u16>, t0: u64, t1: u64) -> bool {
    chunk.end_time >= t0
        && chunk.start_time <= t1
        && chunk
            .channels
            .as_ref()
            .is_none_or(|present| !present.is_disjoint(channels))
}

/// Decompresses one chunk and returns its messages on `channels` within `[t0, t1]`.
fn chunk_messages(
    file: &[u8],
    chunk: &ChunkRef,
    channels: &BTreeSet<u16>,
    t0: u64,
    t1: u64,
) -> Result<Vec<RawMessage>> {
    let body = file
        .get(chunk.body.clone())
        .ok_or_else(|| Error::Missing("chunk past the end of the file".into()))?;
    let Record::Chunk { header, data } = mcap::parse_record(op::CHUNK, body)? else {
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

/// Largest uncompressed chunk accepted, so a corrupt header cannot demand absurd buffers.
const MAX_CHUNK_BYTES: u64 = 1 << 32;

/// Decompresses a chunk, checks its size and CRC, and hands each record inside to `f`.
///
/// This does not use mcap's streaming chunk reader: that one reserves whatever record length the
/// (possibly corrupt) decompressed bytes claim before the chunk CRC can be checked.
fn for_each_chunk_record(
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
        f(mcap::parse_record(head[0], body)?)?;
        rest = &rest[9 + body.len()..];
    }
    Ok(())
}

/// Iterator over undecoded messages of one topic; see [`RunReader::raw_messages`].
pub struct RawMessages<'a> {
    reader: &'a RunReader,
    channels: BTreeSet<u16>,
    t0: u64,
    t1: u64,
    next_chunk: usize,
    pending: VecDeque<RawMessage>,
    done: bool,
}

impl Iterator for RawMessages<'_> {
    type Item = Result<RawMessage>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            if let Some(message) = self.pending.pop_front() {
                return Some(Ok(message));
            }
            if self.done {
                return None;
            }
            let Some(chunk) = self.reader.index.chunks.get(self.next_chunk) else {
                self.done = true;
                return None;
            };
            self.next_chunk += 1;
            if !chunk_may_hold(chunk, &self.channels, self.t0, self.t1) {
                continue;
            }
            match chunk_messages(&self.reader.mmap, chunk, &self.channels, self.t0, self.t1) {
                Ok(messages) => self.pending = messages.into(),
                // A corrupt chunk is skipped (and listed in `damage`); the rest is read.
                Err(e) => self.reader.note_damage(chunk, &e),
            }
        }
    }
}

/// Iterator over decoded frames; delta frames are resolved against their keyframe.
pub struct Frames<'a> {
    reader: &'a RunReader,
    messages: RawMessages<'a>,
    /// The most recent keyframe: its step and decoded positions.
    keyframe: Option<(u64, Vec<f64>)>,
}

impl Frames<'_> {
    fn decode(&mut self, raw: RawMessage) -> Result<Frame> {
        let message: pb::ParticleFrame = decode_message(&raw.data, "ParticleFrame")?;
        let flat = match message.codec() {
            pb::FrameCodec::Delta => {
                let cached = self
                    .keyframe
                    .as_ref()
                    .is_some_and(|(step, _)| *step == message.reference_step);
                if !cached {
                    let positions = self
                        .reader
                        .find_keyframe(message.reference_step, raw.log_time)?;
                    self.keyframe = Some((message.reference_step, positions));
                }
                let key = &self.keyframe.as_ref().expect("set above").1;
                codec::decode_delta(&message.data, key)?
            }
            _ => {
                let positions = codec::decode_positions(&message.data)?;
                self.keyframe = Some((message.step, positions.clone()));
                positions
            }
        };
        if flat.len() != 3 * message.count as usize {
            return Err(Error::CorruptFrame(format!(
                "message says {} particles, data holds {}",
                message.count,
                flat.len() / 3
            )));
        }
        Ok(Frame {
            step: message.step,
            time: message.time,
            turn: message.turn,
            precision: message.precision,
            positions: flat.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect(),
        })
    }
}

impl Iterator for Frames<'_> {
    type Item = Result<Frame>;

    fn next(&mut self) -> Option<Self::Item> {
        let raw = match self.messages.next()? {
            Ok(raw) => raw,
            Err(e) => return Some(Err(e)),
        };
        let mut frame = self.decode(raw);
        // A delta frame whose keyframe was in a corrupt chunk cannot be decoded: skip it
        // (the chunk is listed in `damage`) and go on with the frames after it.
        while matches!(&frame, Err(Error::Missing(what)) if what.starts_with("keyframe")) {
            let raw = match self.messages.next()? {
                Ok(raw) => raw,
                Err(e) => return Some(Err(e)),
            };
            frame = self.decode(raw);
        }
        if frame.is_err() {
            // A frame that does not decode ends the stream, like a bad chunk.
            self.messages.done = true;
            self.messages.pending.clear();
        }
        Some(frame)
    }
}

/// Indexes a file from its summary section; None if it has no usable one.
fn index_from_summary(file: &[u8]) -> Option<FileIndex> {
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
fn linear_scan(file: &[u8]) -> FileIndex {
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
fn next_is_record(file: &[u8], at: usize) -> bool {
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
fn message_index_len(file: &[u8], at: u64) -> Option<u64> {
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
fn note_record(record: Record<'_>, index: &mut FileIndex) {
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
fn scan_chunk(body: &[u8], range: Range<usize>, index: &mut FileIndex) -> Result<()> {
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
