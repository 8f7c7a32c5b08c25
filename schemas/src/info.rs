//! [`summarize`]: the facts about a run file that `granrot-info` prints.

use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};

use crate::{Result, RunChain, RunMetadata, pb, topics};

/// What [`summarize`] found out about a run (one file, or the pieces of a resumed run).
#[derive(Debug, Clone, PartialEq)]
pub struct FileInfo {
    /// The last file of the run (the one given, when pieces were found beside it).
    pub path: PathBuf,
    /// Bytes of all its files.
    pub file_size: u64,
    /// Summary and footer present in the last file (its writer finished).
    pub complete: bool,
    /// Bytes that could be read (less than `file_size` when truncated).
    pub readable_bytes: u64,
    pub metadata: RunMetadata,
    /// From the `/granrot/particles` message, or the metadata when that is missing.
    pub particle_count: u64,
    /// First and last message time (simulated units).
    pub time_range: Option<(f64, f64)>,
    /// Simulated span in cylinder turns, `(end - start) * omega / (2 pi)`.
    pub span_turns: f64,
    /// The turn the last piece was asked to reach (its `turns` metadata), when recorded.
    pub target_turns: Option<f64>,
    pub message_counts: BTreeMap<String, u64>,
    /// Mean size of a `/granrot/frame` message in bytes.
    pub mean_frame_bytes: Option<f64>,
    /// Mean message size in bytes per topic with messages (what each `/scene` update or
    /// `/particles` cloud costs before the chunks' zstd).
    pub mean_message_bytes: BTreeMap<String, f64>,
    /// `mean_frame_bytes / particle_count`.
    pub bytes_per_particle_per_frame: Option<f64>,
    /// Corrupt chunks (every chunk is checked).
    pub damage: Vec<crate::reader::Damage>,
    /// The files of the run, oldest first (one for a run in one file).
    pub pieces: Vec<PieceInfo>,
    /// How each live view of the run ended (`granrot-sim --live`): its `live` and `viewer`
    /// records on `/granrot/events` (viewers, messages sent, lost by slow viewers), in order.
    pub live: Vec<pb::Event>,
}

/// One file of a run and the part of the history it gives.
#[derive(Debug, Clone, PartialEq)]
pub struct PieceInfo {
    pub path: PathBuf,
    pub file_size: u64,
    pub complete: bool,
    /// Simulated times the piece contributes (to where the next piece starts).
    pub span: Option<(f64, f64)>,
    /// False when the next piece starts before this file ends (the rest is overlap).
    pub read_whole: bool,
}

/// Opens `path` alone and gathers a [`FileInfo`]; see [`summarize_chain`].
pub fn summarize(path: impl AsRef<Path>) -> Result<FileInfo> {
    summarize_chain(&RunChain::open(&[path.as_ref()])?)
}

/// Gathers a [`FileInfo`] about a run; reads every message once (without decoding it) to
/// measure message sizes, and checks every chunk.
pub fn summarize_chain(chain: &RunChain) -> Result<FileInfo> {
    let metadata = chain.metadata().clone();
    let particle_count = match chain.particles()? {
        Some(p) => p.species.len() as u64,
        None => metadata.n_particles,
    };
    let time_range = chain.time_range();
    let turns = |t: f64| t * metadata.omega / (2.0 * std::f64::consts::PI);
    let span_turns = time_range.map_or(0.0, |(a, b)| turns(b - a));
    let mut mean_message_bytes = BTreeMap::new();
    for topic in chain.message_counts().keys() {
        let (mut n, mut bytes) = (0u64, 0u64);
        for raw in chain.raw_messages(topic, 0, u64::MAX) {
            n += 1;
            bytes += raw?.data.len() as u64;
        }
        if n > 0 {
            mean_message_bytes.insert(topic.clone(), bytes as f64 / n as f64);
        }
    }
    let mean_frame_bytes = mean_message_bytes.get(topics::FRAME).copied();
    let mut live = Vec::new();
    for e in chain.events() {
        let e = e?;
        if e.kind == "live" || e.kind == "viewer" {
            live.push(e);
        }
    }
    chain.verify()?;
    let pieces: Vec<PieceInfo> = chain
        .pieces()
        .iter()
        .map(|p| PieceInfo {
            path: p.path().to_owned(),
            file_size: p.reader().file_size(),
            complete: p.reader().is_complete(),
            span: p.span(),
            read_whole: p.read_whole(),
        })
        .collect();
    let last = chain.pieces()[chain.pieces().len() - 1].reader();
    Ok(FileInfo {
        path: last.path().to_owned(),
        file_size: pieces.iter().map(|p| p.file_size).sum(),
        complete: chain.is_complete(),
        readable_bytes: chain
            .pieces()
            .iter()
            .map(|p| p.reader().readable_bytes())
            .sum(),
        bytes_per_particle_per_frame: mean_frame_bytes
            .filter(|_| particle_count > 0)
            .map(|b| b / particle_count as f64),
        target_turns: last
            .metadata()
            .extra
            .get("turns")
            .and_then(|t| t.parse().ok()),
        metadata,
        particle_count,
        time_range,
        span_turns,
        message_counts: chain.message_counts().clone(),
        mean_frame_bytes,
        mean_message_bytes,
        damage: chain.damage().into_iter().map(|(_, d)| d).collect(),
        pieces,
        live,
    })
}

/// A number for people: at most `digits` significant digits, trailing zeros dropped
/// (`--json` gives the exact values).
pub fn rounded(x: f64, digits: usize) -> String {
    if !x.is_finite() || x == 0.0 {
        return format!("{x}");
    }
    let magnitude = x.abs().log10().floor() as i64;
    let decimals = (digits as i64 - 1 - magnitude).max(0) as usize;
    let text = format!("{x:.decimals$}");
    if text.contains('.') {
        text.trim_end_matches('0').trim_end_matches('.').to_owned()
    } else {
        text
    }
}

impl fmt::Display for FileInfo {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let m = &self.metadata;
        let turn = |t: f64| t * m.omega / (2.0 * std::f64::consts::PI);
        writeln!(f, "file        {}", self.path.display())?;
        if self.pieces.len() > 1 {
            writeln!(f, "pieces      {} files, oldest first:", self.pieces.len())?;
            for (k, p) in self.pieces.iter().enumerate() {
                let span = match p.span {
                    Some((a, b)) => {
                        format!("turns {} .. {}", rounded(turn(a), 6), rounded(turn(b), 6))
                    }
                    None => "no messages".into(),
                };
                let state = match (p.complete, p.read_whole) {
                    (true, true) => "complete",
                    (true, false) => "complete, read to where the next starts",
                    (false, true) => "truncated",
                    (false, false) => "truncated, read to where the next starts",
                };
                writeln!(f, "  {:<3} {}  {span}  ({state})", k + 1, p.path.display())?;
            }
        }
        writeln!(f, "size        {} bytes", self.file_size)?;
        let what = if self.pieces.len() > 1 {
            "last piece "
        } else {
            ""
        };
        if self.complete {
            writeln!(f, "state       {what}complete")?;
        } else {
            writeln!(
                f,
                "state       {what}TRUNCATED (no summary; {} of {} bytes readable)",
                self.readable_bytes, self.file_size
            )?;
        }
        for d in &self.damage {
            writeln!(f, "damage      {d}")?;
        }
        writeln!(f, "run         {} (granrot {})", m.name, m.granrot_version)?;
        writeln!(
            f,
            "container   L = {}, D = {}, {}",
            m.length,
            m.diameter,
            if m.periodic { "periodic" } else { "end caps" }
        )?;
        writeln!(
            f,
            "particles   {} (b = {}), seed {}",
            self.particle_count, m.big_diameter, m.seed
        )?;
        writeln!(
            f,
            "motion      omega = {}, dt = {}, {} steps/turn",
            rounded(m.omega, 6),
            m.dt,
            rounded(m.steps_per_turn, 6)
        )?;
        match self.time_range {
            Some((a, b)) => writeln!(
                f,
                "span        t = {} .. {} (turns {} .. {}, {} turns{})",
                rounded(a, 6),
                rounded(b, 6),
                rounded(turn(a), 6),
                rounded(turn(b), 6),
                rounded(self.span_turns, 6),
                match self.target_turns {
                    Some(t) if turn(b) + 1e-9 * t.max(1.0) < t => format!(" of {}", rounded(t, 6)),
                    _ => String::new(),
                }
            )?,
            None => writeln!(f, "span        no messages")?,
        }
        writeln!(f, "messages")?;
        for (topic, n) in &self.message_counts {
            match self.mean_message_bytes.get(topic) {
                Some(b) => writeln!(f, "  {topic:<22} {n:<8} {} bytes each", rounded(*b, 6))?,
                None => writeln!(f, "  {topic:<22} {n}")?,
            }
        }
        if let (Some(bytes), Some(per)) = (self.mean_frame_bytes, self.bytes_per_particle_per_frame)
        {
            writeln!(
                f,
                "frames      {bytes:.0} bytes each, {per:.3} bytes/particle at precision {}",
                m.frame_precision
            )?;
        }
        for (k, e) in self.live.iter().enumerate() {
            match e.kind.as_str() {
                "live" => writeln!(
                    f,
                    "live        to turn {}: {} viewers, lost by slow viewers {} of {} sent, dropped (queue full) {}",
                    rounded(e.turn, 6),
                    self.live[k + 1..]
                        .iter()
                        .take_while(|v| v.kind == "viewer")
                        .count(),
                    e.lost,
                    e.sent,
                    e.queue_dropped
                )?,
                _ => writeln!(f, "  viewer    {}", e.detail)?,
            }
        }
        for (k, v) in &m.extra {
            writeln!(f, "extra       {k} = {v}")?;
        }
        Ok(())
    }
}
