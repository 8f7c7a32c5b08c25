//! [`RunReader`]: streaming access to a granrot file for the analysis tools.
//!
//! The file is read with positioned reads, never mapped (a file truncated under a mapping
//! kills its reader with SIGBUS; here it gives [`Error::Shrunk`]), and only one chunk is
//! decompressed at a time, so memory use does not grow with the file. A complete file is indexed from its summary (chunk index with time bounds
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
//!
//! The run's parameters are stored twice: the `granrot.run` metadata record and the
//! `run.toml` attachment, and their copy `granrot.run.copy` (both, under a CRC). A damaged
//! record is read from the other and listed in [`RunReader::damage`]; nothing is lost.
//!
//! A run is read from a file ([`RunReader::open`]: positioned reads, so that threads read it
//! in parallel), from bytes in memory ([`RunReader::from_bytes`]) or from any [`Read`] +
//! [`Seek`] ([`RunReader::from_reader`]), with the same guarantees: bad bytes give errors or
//! [`Damage`], a damaged or cut run is read up to the damage.
//!
//! The index is built in `index` (summary or linear scan), chunks are decompressed and
//! checked in `chunk`, bytes are read in `source`; this file holds the reader and its
//! iterators.

use std::collections::{BTreeMap, BTreeSet, VecDeque};
use std::io::{Read, Seek};
use std::path::Path;

use prost::Message;

mod chunk;
mod index;
mod record;
mod source;

use chunk::{chunk_may_hold, chunk_messages, chunk_reason, is_damage};
use index::{ChunkRef, FileIndex, Summary, index_from_summary, linear_scan, message_index_len};
use source::Source;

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

/// A corrupt record that the reader skipped: a chunk (its messages are lost), or another
/// record (the summary, a copy of the run's parameters, the header) whose content was
/// found elsewhere.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Damage {
    /// Byte offset of the record in the file.
    pub offset: u64,
    /// Which record: `"chunk"`, `"summary"`, `"granrot.run metadata record"`, ...
    pub what: String,
    /// What is wrong with it (and, for a record other than a chunk, where its content was
    /// read from instead).
    pub reason: String,
    /// Messages it held, per topic, when the message indexes say (empty when unknown, and
    /// for records other than chunks, which hold no messages).
    pub lost: BTreeMap<String, u64>,
}

impl Damage {
    /// Damage of a record that holds no messages.
    pub(crate) fn record(offset: u64, what: String, reason: String) -> Self {
        Self {
            offset,
            what,
            reason,
            lost: BTreeMap::new(),
        }
    }

    /// Whether it is a chunk, whose messages are lost.
    pub fn is_chunk(&self) -> bool {
        self.what == "chunk"
    }
}

impl std::fmt::Display for Damage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if !self.is_chunk() {
            return write!(
                f,
                "damaged {} at byte {}: {}",
                self.what, self.offset, self.reason
            );
        }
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

/// A granrot run file opened for reading.
pub struct RunReader {
    src: Source,
    index: FileIndex,
    metadata: RunMetadata,
    run_toml: Option<String>,
    counts: BTreeMap<String, u64>,
    /// Corrupt records found so far (at opening, or later when a chunk is first read).
    damage: std::sync::Mutex<Vec<Damage>>,
}

impl std::fmt::Debug for RunReader {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RunReader")
            .field("path", &self.path())
            .field("complete", &self.index.complete)
            .field("chunks", &self.index.chunks.len())
            .field("counts", &self.counts)
            .finish_non_exhaustive()
    }
}

impl RunReader {
    /// Opens and indexes a file; fails if it is not MCAP or lacks the `granrot.run` metadata
    /// (in both of its copies).
    pub fn open(path: impl AsRef<Path>) -> Result<Self> {
        Self::index(Source::open(path.as_ref())?)
    }

    /// As [`Self::open`], over a run's bytes in memory; [`Self::path`] and errors call it
    /// `<bytes>`.
    pub fn from_bytes(bytes: Vec<u8>) -> Result<Self> {
        Self::index(Source::memory(bytes, "<bytes>"))
    }

    /// As [`Self::open`], over any reader that can seek (read under a lock, one range at a
    /// time, so threads sharing the reader take turns); [`Self::path`] and errors call it
    /// `<reader>`. Its length is found by seeking to its end.
    pub fn from_reader(reader: impl Read + Seek + Send + 'static) -> Result<Self> {
        Self::index(Source::stream(Box::new(reader), "<reader>")?)
    }

    fn index(src: Source) -> Result<Self> {
        let magic = mcap::MAGIC.len() as u64;
        let head_ok = src.get(0..magic)?.is_some_and(|m| m == mcap::MAGIC);
        let mut index = match index_from_summary(&src)? {
            Summary::Indexed(index) => *index,
            // Without a summary the leading magic is all that says this is MCAP.
            _ if !head_ok => {
                return Err(Error::NotMcap {
                    path: src.path().to_owned(),
                });
            }
            Summary::Absent => linear_scan(&src)?,
            Summary::Damaged(why) => {
                let mut index = linear_scan(&src)?;
                // The footer is there, so the writer finished: with its data section whole
                // the file is complete, only its summary is damaged.
                index.complete = index.data_end;
                index.damage.insert(
                    0,
                    Damage::record(
                        index.readable,
                        "summary".into(),
                        format!("{why}; the file was indexed by reading it from the start"),
                    ),
                );
                index
            }
        };
        if !head_ok {
            index.damage.insert(
                0,
                Damage::record(
                    0,
                    "leading magic".into(),
                    "not MCAP's; the footer and summary are intact and were used".into(),
                ),
            );
        }
        let (metadata, run_toml) = parameters(&mut index)?;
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
            src,
            index,
            metadata,
            run_toml,
            counts,
            damage,
        })
    }

    /// Corrupt records skipped so far: those found when the file was opened, and chunks found
    /// since while reading (a chunk's CRC is only checked when it is decompressed). Tools
    /// print them as warnings once their reading is done.
    pub fn damage(&self) -> Vec<Damage> {
        self.damage.lock().map(|d| d.clone()).unwrap_or_default()
    }

    /// Decompresses and checks every chunk, so that [`Self::damage`] lists all corrupt ones
    /// (reading otherwise finds a chunk's damage only when it is first decompressed).
    ///
    /// Fails only when the file cannot be read at all (it shrank, the disk failed).
    pub fn verify(&self) -> Result<()> {
        let none = BTreeSet::new();
        for chunk in &self.index.chunks {
            if let Err(e) = chunk_messages(&self.src, chunk, &none, 0, u64::MAX) {
                self.note_damage(chunk, e)?;
            }
        }
        Ok(())
    }

    /// Notes a chunk found corrupt while reading (once per chunk); gives back an error that
    /// is not the chunk's damage but a failure to read the file.
    fn note_damage(&self, chunk: &ChunkRef, e: Error) -> Result<()> {
        if !is_damage(&e) {
            return Err(e);
        }
        let offset = chunk.body.start - 9;
        if let Ok(mut d) = self.damage.lock()
            && !d.iter().any(|x| x.offset == offset)
        {
            let mut lost = BTreeMap::new();
            for (channel, &at) in &chunk.message_indexes {
                if let (Some(topic), Some(n)) = (
                    self.index.topics.get(channel),
                    message_index_len(&self.src, at).ok().flatten(),
                ) {
                    *lost.entry(topic.clone()).or_default() += n;
                }
            }
            d.push(Damage {
                offset,
                what: "chunk".into(),
                reason: chunk_reason(&e),
                lost,
            });
        }
        Ok(())
    }

    /// The file's path (`<bytes>` or `<reader>` for a run not read from a file).
    pub fn path(&self) -> &Path {
        self.src.path()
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
        self.src.len()
    }

    /// Bytes from the start of the file that could be read; less than [`Self::file_size`] for a
    /// truncated file.
    pub fn readable_bytes(&self) -> u64 {
        self.index.readable
    }

    /// Number of messages per topic (every registered topic is listed, possibly with 0).
    pub fn message_counts(&self) -> &BTreeMap<String, u64> {
        &self.counts
    }

    /// First and last message log time, in nanoseconds of simulated time.
    pub(crate) fn time_range_ns(&self) -> Option<(u64, u64)> {
        self.index.time_range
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

    /// Every `/granrot/events` record: the viewers' service calls and how the live view
    /// ended (none in a run nobody watched).
    pub fn events(&self) -> impl Iterator<Item = Result<pb::Event>> + '_ {
        self.decoded(topics::EVENTS, "Event")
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
            let mut messages = match chunk_messages(&self.src, chunk, &channels, 0, u64::MAX) {
                Ok(m) => m,
                Err(e) => {
                    self.note_damage(chunk, e)?;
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
            let messages = match chunk_messages(&self.src, chunk, &channels, 0, before_ns) {
                Ok(m) => m,
                Err(e) => {
                    self.note_damage(chunk, e)?;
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

/// The run's metadata and run.toml from the index: each from its own record when that is
/// intact, else from the CRC-checked copy (`granrot.run.copy`), noting the damage.
fn parameters(index: &mut FileIndex) -> Result<(RunMetadata, Option<String>)> {
    let copy = index.metadata_copy.as_ref().map(crate::metadata::read_copy);
    let at = |index: &FileIndex, name: &str| index.offsets.get(name).copied().unwrap_or(0);
    if let Some(Err(why)) = &copy {
        index.damage.push(Damage::record(
            at(index, topics::RUN_METADATA_COPY),
            format!("{} metadata record", topics::RUN_METADATA_COPY),
            format!("{why}; the original records were used"),
        ));
    }
    let copy = copy.and_then(|c| c.ok());
    let primary = index.metadata.as_ref().map(RunMetadata::from_map);
    let metadata = match (primary, &copy) {
        // The copy carries a CRC; the original does not, so a flipped digit that still
        // parses is caught by comparing with the copy.
        (Some(Ok(m)), Some(c)) if index.metadata.as_ref() == Some(&c.metadata) => m,
        (Some(Ok(m)), None) => m,
        (primary, Some(c)) => {
            let why = match primary {
                None => "missing or does not decode".to_string(),
                Some(Ok(_)) => "differs from its CRC-checked copy".to_string(),
                Some(Err(e)) => e.to_string(),
            };
            index.damage.push(Damage::record(
                at(index, topics::RUN_METADATA),
                format!("{} metadata record", topics::RUN_METADATA),
                format!("{why}; read from its copy in {}", topics::RUN_METADATA_COPY),
            ));
            RunMetadata::from_map(&c.metadata)?
        }
        (Some(Err(e)), None) => return Err(e),
        (None, None) => {
            return Err(Error::Missing(format!(
                "the {} metadata record",
                topics::RUN_METADATA
            )));
        }
    };
    let run_toml = match (&index.run_toml, copy) {
        (Some(bytes), _) => Some(String::from_utf8_lossy(bytes).into_owned()),
        (None, Some(c)) => {
            // Damage of the attachment itself is already listed when it was found; an
            // attachment missing from an intact file is listed here.
            if !index
                .damage
                .iter()
                .any(|d| d.what.contains(topics::RUN_TOML))
            {
                index.damage.push(Damage::record(
                    at(index, topics::RUN_TOML),
                    format!("{} attachment", topics::RUN_TOML),
                    "missing".into(),
                ));
            }
            if let Some(d) = index
                .damage
                .iter_mut()
                .find(|d| d.what.contains(topics::RUN_TOML))
            {
                d.reason = format!(
                    "{}; read from its copy in {}",
                    d.reason,
                    topics::RUN_METADATA_COPY
                );
            }
            Some(c.run_toml)
        }
        (None, None) => None,
    };
    Ok((metadata, run_toml))
}

/// Decodes a checkpoint message as returned by [`RunReader::last_checkpoint_raw`].
pub fn decode_checkpoint(raw: &RawMessage) -> Result<pb::Checkpoint> {
    decode_message(&raw.data, "Checkpoint")
}

fn decode_message<T: Message + Default>(data: &[u8], what: &'static str) -> Result<T> {
    T::decode(data).map_err(|source| Error::Decode { what, source })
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
            match chunk_messages(&self.reader.src, chunk, &self.channels, self.t0, self.t1) {
                Ok(messages) => self.pending = messages.into(),
                // A corrupt chunk is skipped (and listed in `damage`); the rest is read. A
                // file that cannot be read any more ends the stream with its error.
                Err(e) => {
                    if let Err(e) = self.reader.note_damage(chunk, e) {
                        self.done = true;
                        return Some(Err(e));
                    }
                }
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
