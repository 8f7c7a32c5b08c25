//! [`summarize`]: the facts about a run file that `granrot-info` prints.

use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};

use crate::{Result, RunMetadata, RunReader, topics};

/// What [`summarize`] found out about a file.
#[derive(Debug, Clone, PartialEq)]
pub struct FileInfo {
    pub path: PathBuf,
    pub file_size: u64,
    /// Summary and footer present (the writer finished).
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
    pub message_counts: BTreeMap<String, u64>,
    /// Mean size of a `/granrot/frame` message in bytes.
    pub mean_frame_bytes: Option<f64>,
    /// `mean_frame_bytes / particle_count`.
    pub bytes_per_particle_per_frame: Option<f64>,
    /// Corrupt chunks (every chunk is checked).
    pub damage: Vec<crate::reader::Damage>,
}

/// Opens `path` and gathers a [`FileInfo`]; reads every frame message once (without decoding
/// positions) to measure frame sizes.
pub fn summarize(path: impl AsRef<Path>) -> Result<FileInfo> {
    let reader = RunReader::open(path.as_ref())?;
    let metadata = reader.metadata().clone();
    let particle_count = match reader.particles()? {
        Some(p) => p.species.len() as u64,
        None => metadata.n_particles,
    };
    let time_range = reader.time_range();
    let span_turns = time_range.map_or(0.0, |(a, b)| {
        (b - a) * metadata.omega / (2.0 * std::f64::consts::PI)
    });
    let (mut frames, mut frame_bytes) = (0u64, 0u64);
    for raw in reader.raw_messages(topics::FRAME, 0, u64::MAX) {
        frames += 1;
        frame_bytes += raw?.data.len() as u64;
    }
    let mean_frame_bytes = (frames > 0).then(|| frame_bytes as f64 / frames as f64);
    reader.verify();
    Ok(FileInfo {
        path: path.as_ref().to_owned(),
        file_size: reader.file_size(),
        complete: reader.is_complete(),
        readable_bytes: reader.readable_bytes(),
        bytes_per_particle_per_frame: mean_frame_bytes
            .filter(|_| particle_count > 0)
            .map(|b| b / particle_count as f64),
        metadata,
        particle_count,
        time_range,
        span_turns,
        message_counts: reader.message_counts().clone(),
        mean_frame_bytes,
        damage: reader.damage(),
    })
}

impl fmt::Display for FileInfo {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let m = &self.metadata;
        writeln!(f, "file        {}", self.path.display())?;
        writeln!(f, "size        {} bytes", self.file_size)?;
        if self.complete {
            writeln!(f, "state       complete")?;
        } else {
            writeln!(
                f,
                "state       TRUNCATED (no summary; {} of {} bytes readable)",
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
            m.omega, m.dt, m.steps_per_turn
        )?;
        match self.time_range {
            Some((a, b)) => writeln!(
                f,
                "span        t = {a} .. {b} ({:.3} turns)",
                self.span_turns
            )?,
            None => writeln!(f, "span        no messages")?,
        }
        writeln!(f, "messages")?;
        for (topic, n) in &self.message_counts {
            writeln!(f, "  {topic:<22} {n}")?;
        }
        if let (Some(bytes), Some(per)) = (self.mean_frame_bytes, self.bytes_per_particle_per_frame)
        {
            writeln!(
                f,
                "frames      {bytes:.0} bytes each, {per:.3} bytes/particle at precision {}",
                m.frame_precision
            )?;
        }
        for (k, v) in &m.extra {
            writeln!(f, "extra       {k} = {v}")?;
        }
        Ok(())
    }
}
