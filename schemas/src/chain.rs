//! [`RunChain`]: a run recorded in several files (pieces), read as one history.
//!
//! A run that was stopped and continued with `granrot-sim --resume a.mcap -o b.mcap` is in
//! two files: `b.mcap` starts at a checkpoint of `a.mcap`. The resumed file names its
//! predecessor in its `granrot.run` metadata ([`ResumeLink`]: the file name, its path when
//! written, the step and the CRC-32 of the checkpoint message it started from), so a chain is
//! followed backwards from its last piece and checked without trusting file names: piece
//! k + 1 continues piece k only if piece k holds a checkpoint message with exactly those
//! bytes. Files written before the link existed are chained by the campaign runner's
//! naming (`<stem>.seg1.mcap`, `<stem>.seg2.mcap`, ... before `<stem>.mcap` or
//! `<stem>.part.mcap`) and checked by the step the next piece starts at.
//!
//! Each piece contributes the messages logged before the step the next piece starts at; the
//! next piece records that step's scheduled messages itself (sim's run loop), so overlap
//! (what a killed piece wrote after its last checkpoint, the final frame of a stopped one) is
//! dropped, never counted twice. A later piece's own first particles message (its start) is
//! dropped too: the chain has the unbroken run's, at the start and beside each checkpoint.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::reader::{Damage, Frames, RawMessage, RunReader};
use crate::topics::{self, ns_to_time};
use crate::{Error, Result, RunMetadata, pb};

/// Metadata keys of a resumed file's link to the piece it continues.
const FROM: &str = "resumed_from";
const FROM_PATH: &str = "resumed_from_path";
const AT_STEP: &str = "resumed_at_step";
const CRC: &str = "resumed_checkpoint_crc32";

/// Metadata keys that may differ between the pieces of one run (the target turn and the
/// links themselves); everything else in the metadata is the run's physics and must match.
const PER_PIECE: [&str; 5] = ["turns", FROM, FROM_PATH, AT_STEP, CRC];

/// Most pieces a chain may have (a guard against a cycle of links).
const MAX_PIECES: usize = 100_000;

/// Where a resumed file's history continues from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ResumeLink {
    /// File name of the piece resumed from, as it was when resumed.
    pub from: String,
    /// Its path as given to `--resume` (absolute when it could be resolved).
    pub from_path: PathBuf,
    /// Step of the checkpoint resumed from.
    pub step: u64,
    /// CRC-32 of that checkpoint's message bytes, as stored in the earlier piece.
    pub checkpoint_crc32: u32,
}

impl ResumeLink {
    /// The link of a resumed piece to the checkpoint message `raw` of the file at `path`.
    pub fn new(path: &Path, step: u64, raw: &[u8]) -> Self {
        Self {
            from: path
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default(),
            from_path: std::path::absolute(path).unwrap_or_else(|_| path.to_owned()),
            step,
            checkpoint_crc32: crc32fast::hash(raw),
        }
    }

    /// Adds the link to a file's extra metadata.
    pub fn insert_into(&self, extra: &mut BTreeMap<String, String>) {
        extra.insert(FROM.into(), self.from.clone());
        extra.insert(
            FROM_PATH.into(),
            self.from_path.to_string_lossy().into_owned(),
        );
        extra.insert(AT_STEP.into(), self.step.to_string());
        extra.insert(CRC.into(), format!("{:08x}", self.checkpoint_crc32));
    }

    /// The link recorded in a file's metadata; None for a run that started afresh (or was
    /// written before links existed).
    pub fn of(meta: &RunMetadata) -> Result<Option<Self>> {
        let Some(from) = meta.extra.get(FROM) else {
            return Ok(None);
        };
        let bad = |k: &str| Error::Metadata(format!("resumed file: key {k:?} missing or bad"));
        let step = meta
            .extra
            .get(AT_STEP)
            .and_then(|s| s.parse().ok())
            .ok_or_else(|| bad(AT_STEP))?;
        let checkpoint_crc32 = meta
            .extra
            .get(CRC)
            .and_then(|s| u32::from_str_radix(s, 16).ok())
            .ok_or_else(|| bad(CRC))?;
        Ok(Some(Self {
            from: from.clone(),
            from_path: meta
                .extra
                .get(FROM_PATH)
                .map(PathBuf::from)
                .unwrap_or_default(),
            step,
            checkpoint_crc32,
        }))
    }
}

/// One file of a chain and the part of it the chain reads.
#[derive(Debug)]
pub struct Piece {
    reader: RunReader,
    /// Log times read: `lo..hi` in nanoseconds (`hi` is exclusive; `u64::MAX` = to the end).
    lo: u64,
    hi: u64,
}

impl Piece {
    pub fn reader(&self) -> &RunReader {
        &self.reader
    }

    pub fn path(&self) -> &Path {
        self.reader.path()
    }

    /// Simulated times this piece contributes to the chain: from its first message (or the
    /// step it resumed at) to the step the next piece starts at (or its last message).
    pub fn span(&self) -> Option<(f64, f64)> {
        let (a, b) = self.reader.time_range()?;
        let lo = if self.lo > 0 { ns_to_time(self.lo) } else { a };
        let hi = if self.hi < u64::MAX {
            ns_to_time(self.hi)
        } else {
            b
        };
        Some((lo.max(a), hi))
    }

    /// Whether the chain reads all of this file (false when the next piece starts before its
    /// end, e.g. after a kill, or at an interrupted piece's final snapshot).
    pub fn read_whole(&self) -> bool {
        let Some((_, b)) = self.reader.time_range() else {
            return true;
        };
        self.hi == u64::MAX || crate::time_to_ns(b) < self.hi
    }

    fn window(&self, t0: u64, t1: u64) -> Option<(u64, u64)> {
        let lo = t0.max(self.lo);
        let hi = if self.hi == u64::MAX {
            t1
        } else {
            // A next piece starting at log time 0 leaves this one nothing.
            t1.min(self.hi.checked_sub(1)?)
        };
        (lo <= hi).then_some((lo, hi))
    }
}

/// How the pieces of a chain were found.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Found {
    /// As given.
    Given,
    /// Earlier pieces were found beside the given file (links or the campaign's names).
    Discovered,
    /// The given file continues a piece that is not there (`from` names it): read alone.
    Orphan { from: String },
}

/// A run in one or more files, read as one history; see the module docs.
#[derive(Debug)]
pub struct RunChain {
    pieces: Vec<Piece>,
    found: Found,
    /// The run's metadata: the first piece's physics, the last piece's target turns.
    metadata: RunMetadata,
    /// Messages per topic, counted once when first asked for.
    counts: std::sync::OnceLock<BTreeMap<String, u64>>,
}

impl RunChain {
    /// Opens the pieces in order (oldest first) and checks that they chain.
    pub fn open(paths: &[impl AsRef<Path>]) -> Result<Self> {
        if paths.is_empty() {
            return Err(Error::Input("no run file given".into()));
        }
        let readers = paths
            .iter()
            .map(RunReader::open)
            .collect::<Result<Vec<_>>>()?;
        Self::join(readers, Found::Given)
    }

    /// Opens `path` with the earlier pieces of its run, when they are found beside it: the
    /// file's [`ResumeLink`] is followed backwards (the linked file name in the same folder,
    /// then its recorded path), and for files without one the campaign runner's
    /// `<stem>.seg<k>.mcap` pieces are taken.
    pub fn open_discovering(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let mut readers = vec![RunReader::open(path)?];
        let mut seen = vec![identity(path)];
        let mut orphan = None;
        loop {
            let first = &readers[0];
            let earlier: Vec<PathBuf> = match ResumeLink::of(first.metadata())? {
                Some(link) => {
                    let beside = first.path().with_file_name(&link.from);
                    match [beside, link.from_path.clone()]
                        .into_iter()
                        .find(|p| !p.as_os_str().is_empty() && p.is_file())
                    {
                        Some(p) => vec![p],
                        None => {
                            orphan = Some(link.from);
                            break;
                        }
                    }
                }
                None => campaign_segments(first.path()),
            };
            if earlier.is_empty() {
                break;
            }
            let mut opened = Vec::with_capacity(earlier.len());
            for p in &earlier {
                let id = identity(p);
                if seen.contains(&id) || seen.len() >= MAX_PIECES {
                    return Err(Error::Chain(format!(
                        "{}: the links between the pieces form a loop",
                        p.display()
                    )));
                }
                seen.push(id);
                opened.push(RunReader::open(p)?);
            }
            opened.append(&mut readers);
            readers = opened;
        }
        let found = match orphan {
            Some(from) => Found::Orphan { from },
            None if readers.len() > 1 => Found::Discovered,
            None => Found::Given,
        };
        Self::join(readers, found)
    }

    /// Checks that each piece continues the one before and sets what each contributes.
    fn join(readers: Vec<RunReader>, found: Found) -> Result<Self> {
        let mut pieces: Vec<Piece> = readers
            .into_iter()
            .map(|reader| Piece {
                reader,
                lo: 0,
                hi: u64::MAX,
            })
            .collect();
        for k in 1..pieces.len() {
            let (before, after) = pieces.split_at_mut(k);
            let (prev, next) = (&mut before[k - 1], &mut after[0]);
            let (lo, hi) = boundary(&prev.reader, &next.reader)?;
            prev.hi = hi;
            next.lo = lo;
        }
        let mut metadata = pieces[0].reader.metadata().clone();
        metadata
            .extra
            .retain(|k, _| !PER_PIECE.contains(&k.as_str()));
        if let Some(t) = pieces[pieces.len() - 1]
            .reader
            .metadata()
            .extra
            .get("turns")
        {
            metadata.extra.insert("turns".into(), t.clone());
        }
        Ok(Self {
            pieces,
            found,
            metadata,
            counts: std::sync::OnceLock::new(),
        })
    }

    pub fn pieces(&self) -> &[Piece] {
        &self.pieces
    }

    pub fn found(&self) -> &Found {
        &self.found
    }

    /// The pieces' paths, oldest first.
    pub fn paths(&self) -> Vec<&Path> {
        self.pieces.iter().map(Piece::path).collect()
    }

    fn first(&self) -> &RunReader {
        &self.pieces[0].reader
    }

    fn last(&self) -> &RunReader {
        &self.pieces[self.pieces.len() - 1].reader
    }

    /// The run's parameters: the physics (the same in every piece) and the last piece's
    /// target `turns`; the pieces' links are left out.
    pub fn metadata(&self) -> &RunMetadata {
        &self.metadata
    }

    /// The `run.toml` of the last piece (its recording settings and target turns).
    pub fn run_toml(&self) -> Option<&str> {
        self.last().run_toml()
    }

    /// True when the last piece was closed by its writer (earlier pieces are read up to where
    /// the next one starts, so their state does not matter).
    pub fn is_complete(&self) -> bool {
        self.last().is_complete()
    }

    /// Corrupt records skipped so far, with the piece they are in.
    pub fn damage(&self) -> Vec<(PathBuf, Damage)> {
        self.pieces
            .iter()
            .flat_map(|p| {
                p.reader
                    .damage()
                    .into_iter()
                    .map(|d| (p.path().to_owned(), d))
            })
            .collect()
    }

    /// Decompresses and checks every chunk of every piece (see [`RunReader::verify`]).
    pub fn verify(&self) -> Result<()> {
        for p in &self.pieces {
            p.reader.verify()?;
        }
        Ok(())
    }

    /// First and last message time of the chain, in simulated time units.
    pub fn time_range(&self) -> Option<(f64, f64)> {
        let a = self.pieces.iter().find_map(Piece::span)?.0;
        let b = self.pieces.iter().rev().find_map(Piece::span)?.1;
        Some((a, b))
    }

    /// Messages per topic in the chain (every topic of any piece is listed, possibly with 0).
    pub fn message_counts(&self) -> &BTreeMap<String, u64> {
        self.counts.get_or_init(|| self.count_messages())
    }

    fn count_messages(&self) -> BTreeMap<String, u64> {
        let mut counts = BTreeMap::new();
        for (k, p) in self.pieces.iter().enumerate() {
            for (topic, &n) in p.reader.message_counts() {
                // A later piece's first particles message is its own start, not one of the
                // unbroken run's (those come with its checkpoints).
                let start = u64::from(k > 0 && topic == topics::PARTICLES);
                let n = if p.lo == 0 && p.hi == u64::MAX {
                    n
                } else {
                    let outside = |t0, t1| p.reader.raw_messages(topic, t0, t1).count() as u64;
                    let before = if p.lo > 0 { outside(0, p.lo - 1) } else { 0 };
                    let after = if p.hi < u64::MAX {
                        outside(p.hi, u64::MAX)
                    } else {
                        0
                    };
                    n.saturating_sub(before + after)
                };
                *counts.entry(topic.clone()).or_default() += n.saturating_sub(start);
            }
        }
        counts
    }

    /// Undecoded messages of one topic with log time in `[t0_ns, t1_ns]`, in time order.
    pub fn raw_messages(
        &self,
        topic: &str,
        t0_ns: u64,
        t1_ns: u64,
    ) -> impl Iterator<Item = Result<RawMessage>> + '_ {
        let topic = topic.to_owned();
        // A later piece's first particles message is its start, which the unbroken run does
        // not have; its others are the copies beside its checkpoints.
        let particles = topic == topics::PARTICLES;
        self.pieces
            .iter()
            .enumerate()
            .filter_map(move |(k, p)| Some((k, p, p.window(t0_ns, t1_ns)?)))
            .flat_map(move |(k, p, (a, b))| {
                let start = p.reader.time_range_ns().map(|r| r.0);
                let mut dropped = !(particles && k > 0);
                p.reader.raw_messages(&topic, a, b).filter(move |m| {
                    let drop = !dropped && matches!(m, Ok(m) if Some(m.log_time) == start);
                    dropped |= drop;
                    !drop
                })
            })
    }

    fn decoded<T: prost::Message + Default>(
        &self,
        topic: &str,
        what: &'static str,
    ) -> impl Iterator<Item = Result<T>> + '_ {
        self.raw_messages(topic, 0, u64::MAX).map(move |raw| {
            T::decode(raw?.data.as_slice()).map_err(|source| Error::Decode { what, source })
        })
    }

    /// Species and diameters, from the first piece.
    pub fn particles(&self) -> Result<Option<pb::Particles>> {
        self.first().particles()
    }

    /// Frames with time in `[t0, t1]` (simulated time units), piece after piece.
    pub fn frames_between(
        &self,
        t0: f64,
        t1: f64,
    ) -> impl Iterator<Item = Result<crate::Frame>> + '_ {
        let (t0, t1) = (crate::time_to_ns(t0), crate::time_to_ns(t1));
        self.pieces
            .iter()
            .filter_map(move |p| Some((p, p.window(t0, t1)?)))
            .flat_map(|(p, (a, b))| -> Frames<'_> { p.reader.frames_between_ns(a, b) })
    }

    /// Every position frame, decoded.
    pub fn frames(&self) -> impl Iterator<Item = Result<crate::Frame>> + '_ {
        self.frames_between(f64::NEG_INFINITY, f64::INFINITY)
    }

    /// Every `SliceConcentrations` message.
    pub fn slices(&self) -> impl Iterator<Item = Result<pb::SliceConcentrations>> + '_ {
        self.decoded(topics::SLICES, "SliceConcentrations")
    }

    /// Every `Diagnostics` message.
    pub fn diagnostics(&self) -> impl Iterator<Item = Result<pb::Diagnostics>> + '_ {
        self.decoded(topics::DIAGNOSTICS, "Diagnostics")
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

    /// The last readable checkpoint of the chain.
    pub fn last_checkpoint(&self) -> Result<Option<pb::Checkpoint>> {
        for p in self.pieces.iter().rev() {
            if let Some(c) = p.reader.last_checkpoint()? {
                return Ok(Some(c));
            }
        }
        Ok(None)
    }
}

/// A file's identity for loop detection: its canonical path (the path itself if that fails).
fn identity(p: &Path) -> PathBuf {
    std::fs::canonicalize(p).unwrap_or_else(|_| p.to_owned())
}

/// The temporary file a campaign run writes into: `<stem>.part.mcap` beside `output`.
pub fn partial_path(output: &Path) -> PathBuf {
    with_suffix(output, "part")
}

/// The k-th (1-based) stopped piece of a campaign run that was continued:
/// `<stem>.seg<k>.mcap` beside `output`.
pub fn segment_path(output: &Path, k: usize) -> PathBuf {
    with_suffix(output, &format!("seg{k}"))
}

fn with_suffix(output: &Path, suffix: &str) -> PathBuf {
    let stem = output
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let ext = output
        .extension()
        .map(|e| e.to_string_lossy().into_owned())
        .unwrap_or_else(|| "mcap".into());
    output.with_file_name(format!("{stem}.{suffix}.{ext}"))
}

/// The campaign runner's earlier pieces of `path` (`<stem>.seg1.mcap` ... for `<stem>.mcap`
/// or `<stem>.part.mcap`; `<stem>.seg1..k-1` for `<stem>.seg<k>.mcap`), oldest first.
fn campaign_segments(path: &Path) -> Vec<PathBuf> {
    let Some(name) = path.file_name().and_then(|n| n.to_str()) else {
        return Vec::new();
    };
    let Some((stem, ext)) = name.rsplit_once('.') else {
        return Vec::new();
    };
    let (stem, below) = match stem.rsplit_once('.') {
        Some((s, "part")) => (s, usize::MAX),
        Some((s, seg)) => match seg.strip_prefix("seg").and_then(|k| k.parse().ok()) {
            Some(k) => (s, k),
            None => (stem, usize::MAX),
        },
        None => (stem, usize::MAX),
    };
    let output = path.with_file_name(format!("{stem}.{ext}"));
    (1..below)
        .map(|k| segment_path(&output, k))
        .take_while(|p| p.is_file())
        .collect()
}

/// What differs between two pieces' physics, if anything.
fn physics_difference(a: &RunMetadata, b: &RunMetadata) -> Option<String> {
    let fixed = [
        ("name", a.name.clone(), b.name.clone()),
        (
            "particles",
            a.n_particles.to_string(),
            b.n_particles.to_string(),
        ),
        ("length", a.length.to_string(), b.length.to_string()),
        ("diameter", a.diameter.to_string(), b.diameter.to_string()),
        ("periodic", a.periodic.to_string(), b.periodic.to_string()),
        ("omega", a.omega.to_string(), b.omega.to_string()),
        ("dt", a.dt.to_string(), b.dt.to_string()),
        (
            "big_diameter",
            a.big_diameter.to_string(),
            b.big_diameter.to_string(),
        ),
        ("seed", a.seed.to_string(), b.seed.to_string()),
    ];
    if let Some((k, x, y)) = fixed.into_iter().find(|(_, x, y)| x != y) {
        return Some(format!("{k} {x} against {y}"));
    }
    let physics = |m: &RunMetadata| -> BTreeMap<String, String> {
        m.extra
            .iter()
            .filter(|(k, _)| !PER_PIECE.contains(&k.as_str()))
            .map(|(k, v)| (k.clone(), v.clone()))
            .collect()
    };
    let (pa, pb) = (physics(a), physics(b));
    pa.keys()
        .chain(pb.keys())
        .find(|k| pa.get(*k) != pb.get(*k))
        .map(|k| {
            let show = |v: Option<&String>| v.cloned().unwrap_or_else(|| "none".into());
            format!("{k} {} against {}", show(pa.get(k)), show(pb.get(k)))
        })
}

/// Where `next` takes over from `prev`: `(next.lo, prev.hi)` in log-time nanoseconds.
fn boundary(prev: &RunReader, next: &RunReader) -> Result<(u64, u64)> {
    let names = || format!("{} then {}", prev.path().display(), next.path().display());
    if let Some(diff) = physics_difference(prev.metadata(), next.metadata()) {
        return Err(Error::Chain(format!(
            "{}: not pieces of one run ({diff})",
            names()
        )));
    }
    let checkpoints = || prev.raw_messages(topics::CHECKPOINT, 0, u64::MAX);
    match ResumeLink::of(next.metadata())? {
        Some(link) => {
            for raw in checkpoints() {
                let raw = raw?;
                if crc32fast::hash(&raw.data) == link.checkpoint_crc32 {
                    // The next piece records this step's scheduled messages itself.
                    return Ok((raw.log_time, raw.log_time));
                }
            }
            Err(Error::Chain(format!(
                "{}: the second resumes from step {} of {}, which the first does not hold \
                 (a piece missing between them, or listed out of order?)",
                names(),
                link.step,
                link.from
            )))
        }
        None => {
            // Written before links: the next piece's first message (its particles) is at the
            // step it resumed at, which must be a checkpoint of the previous piece; that
            // piece keeps the step's messages, as resumed runs then did not record them.
            let start = next
                .raw_messages(topics::PARTICLES, 0, u64::MAX)
                .next()
                .transpose()?
                .map(|m| m.log_time)
                .ok_or_else(|| Error::Chain(format!("{}: the second has no particles", names())))?;
            if start == 0 {
                return Err(Error::Chain(format!(
                    "{}: the second starts at step 0, so it is a run of its own, not a continuation",
                    names()
                )));
            }
            for raw in checkpoints() {
                if raw?.log_time == start {
                    return Ok((start + 1, start + 1));
                }
            }
            Err(Error::Chain(format!(
                "{}: the second starts at t = {}, where the first has no checkpoint \
                 (a piece missing between them, or listed out of order?)",
                names(),
                ns_to_time(start)
            )))
        }
    }
}
