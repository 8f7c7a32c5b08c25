//! [`Run`]: one run (a file, or a resumed run's pieces) opened through [`schemas::RunChain`], with its messages gathered
//! into column arrays (frames, slices, diagnostics) for the Python bindings.
//!
//! Frames are found once, by reading only the header fields of every `/granrot/frame`
//! message (the position bytes are skipped, not decoded), so that `len(run.frames)`,
//! `run.frames[i]` and a range of frames can be answered without decoding the others. A
//! frame is then decoded by the reader itself, over a time window that holds just the
//! wanted frames, so keyframes and delta frames are resolved exactly as the tools resolve
//! them.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use prost::Message;
use schemas::reader::Damage;
use schemas::time_to_ns;
use schemas::topics::{self, ns_to_time};
use schemas::{RunChain, RunMetadata, pb};

use crate::{Error, Result};

/// The header fields of a `granrot.v1.ParticleFrame` (same tags), decoded without copying
/// its `data` bytes (field 8, skipped as an unknown field).
#[derive(Clone, PartialEq, Message)]
struct FrameHeader {
    #[prost(uint64, tag = "1")]
    step: u64,
    #[prost(double, tag = "2")]
    time: f64,
    #[prost(double, tag = "3")]
    turn: f64,
    #[prost(uint32, tag = "5")]
    count: u32,
    #[prost(int32, tag = "6")]
    codec: i32,
    #[prost(uint64, tag = "7")]
    reference_step: u64,
}

/// One readable frame of the file, in file order.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrameEntry {
    pub step: u64,
    pub time: f64,
    pub turn: f64,
    /// Particles in the frame.
    pub count: u32,
    /// MCAP log time (ns of simulated time), the key the reader selects frames by.
    log_time: u64,
}

/// Every frame the reader can decode, in file order.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FrameIndex {
    pub entries: Vec<FrameEntry>,
    /// Delta frames left out because their keyframe was in a corrupt chunk (the reader
    /// skips them too).
    pub orphaned: usize,
}

/// Slice snapshots as columns; the per-slice arrays are row-major, snapshots x slices.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SliceTable {
    pub steps: Vec<u64>,
    pub times: Vec<f64>,
    pub turns: Vec<f64>,
    /// Lower end of slice 0 and the slice width (of the first snapshot; every snapshot must
    /// share them).
    pub y_min: f64,
    pub slice_width: f64,
    pub n_slices: usize,
    pub small_fraction: Vec<f64>,
    pub small_volume: Vec<f64>,
    pub big_volume: Vec<f64>,
}

impl SliceTable {
    /// Centre of slice k along the axis.
    pub fn centres(&self) -> Vec<f64> {
        (0..self.n_slices)
            .map(|k| self.y_min + (k as f64 + 0.5) * self.slice_width)
            .collect()
    }
}

/// One column of the diagnostics table.
#[derive(Clone, Debug, PartialEq)]
pub enum Column {
    F64(Vec<f64>),
    U64(Vec<u64>),
}

/// The `granrot.v1.Diagnostics` fields, one column per field, in the proto's order.
pub type DiagnosticsTable = Vec<(&'static str, Column)>;

/// A run file open for reading.
#[derive(Debug)]
pub struct Run {
    reader: RunChain,
    /// Built on first use: opening stays cheap when only slices or diagnostics are read.
    frames: OnceLock<FrameIndex>,
}

impl Run {
    /// Opens and indexes `path` (a complete, truncated or still-growing run file) alone.
    pub fn open(path: impl AsRef<Path>) -> Result<Run> {
        Self::open_run(&[path.as_ref().to_path_buf()], true)
    }

    /// Opens a run: several paths are its pieces, oldest first (checked to chain); one path
    /// is read with the earlier pieces found beside it unless `alone` (as the tools do).
    pub fn open_run(paths: &[PathBuf], alone: bool) -> Result<Run> {
        let reader = match paths {
            [one] if !alone => RunChain::open_discovering(one)?,
            _ => RunChain::open(paths)?,
        };
        Ok(Run {
            reader,
            frames: OnceLock::new(),
        })
    }

    /// The last file of the run.
    pub fn path(&self) -> PathBuf {
        self.pieces().pop().unwrap_or_default()
    }

    /// The run's files, oldest first.
    pub fn pieces(&self) -> Vec<PathBuf> {
        self.reader
            .paths()
            .into_iter()
            .map(Path::to_path_buf)
            .collect()
    }

    pub fn metadata(&self) -> &RunMetadata {
        self.reader.metadata()
    }

    /// The `run.toml` attachment: the run's whole configuration as given.
    pub fn run_toml(&self) -> Option<&str> {
        self.reader.run_toml()
    }

    /// Summary and footer present: the writer finished.
    pub fn is_complete(&self) -> bool {
        self.reader.is_complete()
    }

    /// Whether a writer holds the file's lock right now (checked at each call).
    pub fn being_written(&self) -> bool {
        schemas::writer::being_written(self.path())
    }

    /// Bytes of all the run's files.
    pub fn file_size(&self) -> u64 {
        self.reader
            .pieces()
            .iter()
            .map(|p| p.reader().file_size())
            .sum()
    }

    /// Bytes read from the start of each file (all of them unless truncated).
    pub fn readable_bytes(&self) -> u64 {
        self.reader
            .pieces()
            .iter()
            .map(|p| p.reader().readable_bytes())
            .sum()
    }

    /// Corrupt chunks skipped so far.
    pub fn damage(&self) -> Vec<Damage> {
        self.reader.damage().into_iter().map(|(_, d)| d).collect()
    }

    /// Messages per topic as the file's index counts them.
    pub fn message_counts(&self) -> Vec<(String, u64)> {
        self.reader
            .message_counts()
            .iter()
            .map(|(t, n)| (t.clone(), *n))
            .collect()
    }

    /// Species and diameters per particle id, if the file has them.
    pub fn particles(&self) -> Result<Option<pb::Particles>> {
        Ok(self.reader.particles()?)
    }

    /// The frame index, built on the first call.
    pub fn frame_index(&self) -> Result<&FrameIndex> {
        if let Some(index) = self.frames.get() {
            return Ok(index);
        }
        let index = self.build_frame_index()?;
        // Another thread may have won the race; either index is the same.
        Ok(self.frames.get_or_init(|| index))
    }

    fn build_frame_index(&self) -> Result<FrameIndex> {
        let mut index = FrameIndex::default();
        let mut keys = BTreeSet::new();
        for raw in self.reader.raw_messages(topics::FRAME, 0, u64::MAX) {
            let raw = raw?;
            let h = FrameHeader::decode(raw.data.as_slice()).map_err(|source| {
                schemas::Error::Decode {
                    what: "ParticleFrame",
                    source,
                }
            })?;
            if h.codec == pb::FrameCodec::Delta as i32 {
                // The reader resolves a delta frame against an earlier keyframe of that step;
                // without one it skips the frame, and so must the index.
                if !keys.contains(&h.reference_step) {
                    index.orphaned += 1;
                    continue;
                }
            } else {
                keys.insert(h.step);
            }
            index.entries.push(FrameEntry {
                step: h.step,
                time: h.time,
                turn: h.turn,
                count: h.count,
                log_time: raw.log_time,
            });
        }
        Ok(index)
    }

    /// Decodes frames `first..=last` of the index through the reader, handing each with its
    /// index to `f`, in order.
    fn decode_frames(
        &self,
        first: usize,
        last: usize,
        mut f: impl FnMut(usize, schemas::Frame) -> Result<()>,
    ) -> Result<()> {
        let entries = &self.frame_index()?.entries;
        let len = entries.len();
        if first > last || last >= len {
            return Err(Error::Index {
                index: last.max(first),
                len,
            });
        }
        // A window from halfway to the frame before the first to halfway to the frame after
        // the last: it holds exactly the wanted frames, and the nanosecond-to-time rounding
        // of the reader's bounds (well under 1 ns) cannot move a neighbour into it.
        let lo = match first {
            0 => 0,
            _ => {
                entries[first - 1]
                    .log_time
                    .midpoint(entries[first].log_time)
                    + 1
            }
        };
        let hi = match entries.get(last + 1) {
            Some(next) => entries[last].log_time.midpoint(next.log_time),
            None => u64::MAX,
        };
        let (t0, t1) = (
            ns_to_time(lo),
            if hi == u64::MAX {
                f64::INFINITY
            } else {
                ns_to_time(hi)
            },
        );
        let mut k = first;
        for frame in self.reader.frames_between(t0, t1) {
            let frame = frame?;
            let want = entries.get(k).filter(|_| k <= last).ok_or_else(|| {
                Error::Inconsistent(format!(
                    "frame at step {} was not expected after frame {last}",
                    frame.step
                ))
            })?;
            if frame.step != want.step {
                return Err(Error::Inconsistent(format!(
                    "frame {k} should be step {}, the reader gave step {}",
                    want.step, frame.step
                )));
            }
            f(k, frame)?;
            k += 1;
        }
        if k != last + 1 {
            return Err(Error::Inconsistent(format!(
                "frames {k}..={last} could not be read (the reader stopped at a frame it could not decode)"
            )));
        }
        Ok(())
    }

    /// Frame `i` (index order): step, time, turn and positions (xyz interleaved, id order).
    pub fn frame(&self, i: usize) -> Result<schemas::Frame> {
        let mut out = None;
        self.decode_frames(i, i, |_, frame| {
            out = Some(frame);
            Ok(())
        })?;
        out.ok_or_else(|| Error::Inconsistent(format!("frame {i} could not be read")))
    }

    /// Positions of frames `start, start + every, ...` below `stop` (index order), as one
    /// row-major array frames x particles x 3; returns it with the frame indices taken.
    pub fn positions(
        &self,
        start: usize,
        stop: usize,
        every: usize,
    ) -> Result<(Vec<f64>, Vec<usize>, usize)> {
        if every == 0 {
            return Err(Error::Invalid("every must be at least 1".into()));
        }
        let entries = &self.frame_index()?.entries;
        let stop = stop.min(entries.len());
        let chosen: Vec<usize> = (start..stop).step_by(every).collect();
        let (Some(&first), Some(&last)) = (chosen.first(), chosen.last()) else {
            let n = entries.first().map_or(0, |e| e.count as usize);
            return Ok((Vec::new(), chosen, n));
        };
        let n = entries[first].count as usize;
        if let Some(e) = chosen
            .iter()
            .map(|&k| &entries[k])
            .find(|e| e.count as usize != n)
        {
            return Err(Error::Invalid(format!(
                "frames of {n} and of {} particles (step {}) cannot form one array",
                e.count, e.step
            )));
        }
        let mut out = Vec::with_capacity(chosen.len() * n * 3);
        self.decode_frames(first, last, |k, frame| {
            if (k - first) % every != 0 {
                return Ok(());
            }
            if frame.positions.len() != n {
                return Err(Error::Inconsistent(format!(
                    "frame {k} holds {} particles, its header says {n}",
                    frame.positions.len()
                )));
            }
            out.extend_from_slice(frame.positions.as_flattened());
            Ok(())
        })?;
        Ok((out, chosen, n))
    }

    /// Every slice snapshot.
    pub fn slices(&self) -> Result<SliceTable> {
        let mut t = SliceTable::default();
        for msg in self.reader.slices() {
            let msg = msg?;
            let n = msg.small_fraction.len();
            if t.steps.is_empty() {
                t.y_min = msg.y_min;
                t.slice_width = msg.slice_width;
                t.n_slices = n;
            } else if n != t.n_slices || msg.y_min != t.y_min || msg.slice_width != t.slice_width {
                return Err(Error::Invalid(format!(
                    "slice snapshot at step {} has {n} slices of {} from {}, the first had {} of {} from {}",
                    msg.step, msg.slice_width, msg.y_min, t.n_slices, t.slice_width, t.y_min
                )));
            }
            t.steps.push(msg.step);
            t.times.push(msg.time);
            t.turns.push(msg.turn);
            t.small_fraction.extend_from_slice(&msg.small_fraction);
            for (column, values) in [
                (&mut t.small_volume, &msg.small_volume),
                (&mut t.big_volume, &msg.big_volume),
            ] {
                match values.len() {
                    // Not written: unknown, not zero.
                    0 => column.extend(std::iter::repeat_n(f64::NAN, n)),
                    m if m == n => column.extend_from_slice(values),
                    m => {
                        return Err(Error::Invalid(format!(
                            "slice snapshot at step {} has {m} volumes for {n} slices",
                            msg.step
                        )));
                    }
                }
            }
        }
        Ok(t)
    }

    /// The log times (ns) each piece contributes, `lo..=hi`, and for all but the last piece
    /// the time `hi + 1` the next piece takes over at (the step of the checkpoint it resumed
    /// from, for linked pieces).
    fn windows(&self) -> Vec<Option<(u64, u64, Option<u64>)>> {
        let pieces = self.reader.pieces();
        let last = pieces.len().saturating_sub(1);
        pieces
            .iter()
            .enumerate()
            .map(|(k, p)| {
                let (a, b) = p.span()?;
                let lo = time_to_ns(a);
                if k == last {
                    return Some((lo, u64::MAX, None));
                }
                // A next piece starting at log time 0 leaves this one nothing.
                let next = time_to_ns(b);
                Some((lo, next.checked_sub(1)?, Some(next)))
            })
            .collect()
    }

    /// Every diagnostics message, one column per field. The wall clock continues across
    /// the pieces of a resumed run: a piece's `wall_seconds` (counted from its own start)
    /// is offset by the wall time the pieces before it took up to the step it resumed at.
    pub fn diagnostics(&self) -> Result<DiagnosticsTable> {
        let decode = |raw: schemas::reader::RawMessage| {
            pb::Diagnostics::decode(raw.data.as_slice()).map_err(|source| {
                Error::Schemas(schemas::Error::Decode {
                    what: "Diagnostics",
                    source,
                })
            })
        };
        let mut rows: Vec<pb::Diagnostics> = Vec::new();
        let mut offset = 0.0;
        for (p, w) in self.reader.pieces().iter().zip(self.windows()) {
            let Some((lo, hi, next)) = w else { continue };
            let mut at_boundary = None;
            for raw in p
                .reader()
                .raw_messages(topics::DIAGNOSTICS, lo, next.unwrap_or(hi))
            {
                let raw = raw?;
                let log_time = raw.log_time;
                let mut d = decode(raw)?;
                at_boundary = Some(d.wall_seconds);
                if log_time <= hi {
                    d.wall_seconds += offset;
                    rows.push(d);
                }
            }
            offset += at_boundary.unwrap_or(0.0);
        }
        let f = |g: fn(&pb::Diagnostics) -> f64| Column::F64(rows.iter().map(g).collect());
        let u = |g: fn(&pb::Diagnostics) -> u64| Column::U64(rows.iter().map(g).collect());
        Ok(vec![
            ("step", u(|d| d.step)),
            ("time", f(|d| d.time)),
            ("turn", f(|d| d.turn)),
            ("kinetic_translational", f(|d| d.kinetic_translational)),
            ("kinetic_rotational", f(|d| d.kinetic_rotational)),
            ("potential", f(|d| d.potential)),
            ("max_overlap", f(|d| d.max_overlap)),
            ("mean_overlap", f(|d| d.mean_overlap)),
            ("contacts", u(|d| d.contacts)),
            ("rebuilds", u(|d| d.rebuilds)),
            (
                "particle_steps_per_second",
                f(|d| d.particle_steps_per_second),
            ),
            ("wall_seconds", f(|d| d.wall_seconds)),
            ("live_lost", u(|d| d.live_lost)),
        ])
    }

    /// Every checkpoint (full f64 state), in step order, the ones resumed from included: a
    /// piece that ends where the next resumed keeps that checkpoint (the chain's reader
    /// leaves it out with the rest of the step's messages, which the next piece records
    /// again; it does not record its starting checkpoint).
    pub fn checkpoints(&self) -> Result<Vec<pb::Checkpoint>> {
        let mut out: Vec<pb::Checkpoint> = Vec::new();
        for (p, w) in self.reader.pieces().iter().zip(self.windows()) {
            let Some((lo, hi, next)) = w else { continue };
            for raw in p
                .reader()
                .raw_messages(topics::CHECKPOINT, lo, next.unwrap_or(hi))
            {
                let c = pb::Checkpoint::decode(raw?.data.as_slice()).map_err(|source| {
                    schemas::Error::Decode {
                        what: "Checkpoint",
                        source,
                    }
                })?;
                if out.last().is_none_or(|l| c.step > l.step) {
                    out.push(c);
                }
            }
        }
        Ok(out)
    }

    /// The band tracker of `granrot-bands` over the run's slice history, with its options;
    /// the report as `granrot-bands --json` prints it (summary and report).
    pub fn bands_json(&self, args: &tools::cli::TrackerArgs) -> Result<String> {
        let rec = tools::recording::Recording::open_run(&self.pieces(), true)?;
        let report = tools::tracking::track(&rec, |span| args.params(span))?;
        let v = serde_json::json!({ "summary": report.summary(), "report": report });
        serde_json::to_string(&v).map_err(|e| Error::Invalid(format!("bands: {e}")))
    }
}

#[cfg(test)]
mod tests;
