//! Reading a recorded run for the analyses. This is the one module that knows the file
//! format (through the `schemas` crate): it turns the run's messages into the plain inputs
//! the analysis modules take (container geometry, slice profiles with their turn, particle
//! species and diameters, positions). A run may be in several files (a resumed run's
//! pieces); it is read as one history through [`schemas::RunChain`].

use std::path::{Path, PathBuf};

use schemas::chain::Found;
use schemas::{RunChain, RunMetadata, topics};

use crate::error::{Result, ToolsError};
use crate::scene::{AxialGrid, Container, Species};

/// A run file opened for analysis.
#[derive(Debug)]
pub struct Recording {
    reader: RunChain,
}

/// Per-particle constants of a run.
#[derive(Clone, Debug, PartialEq)]
pub struct Particles {
    pub species: Vec<Species>,
    pub diameters: Vec<f64>,
}

/// The motion state of a checkpoint, per particle in id order (full f64).
#[derive(Clone, Debug, PartialEq)]
pub struct State {
    pub step: u64,
    pub turn: f64,
    pub positions: Vec<[f64; 3]>,
    pub velocities: Vec<[f64; 3]>,
    pub angular_velocities: Vec<[f64; 3]>,
}

/// One configuration: its turn and every particle's position.
#[derive(Clone, Debug, PartialEq)]
pub struct Positions {
    pub step: u64,
    pub turn: f64,
    pub positions: Vec<[f64; 3]>,
}

impl Recording {
    /// Opens one file alone.
    pub fn open(path: impl AsRef<Path>) -> Result<Recording> {
        Ok(Recording {
            reader: RunChain::open(&[path.as_ref()])?,
        })
    }

    /// Opens a run: several files are its pieces, oldest first (checked to chain); one file
    /// is read with its earlier pieces when they are found beside it, unless `alone`.
    pub fn open_run(paths: &[PathBuf], alone: bool) -> Result<Recording> {
        let reader = match paths {
            [one] if !alone => RunChain::open_discovering(one)?,
            _ => RunChain::open(paths)?,
        };
        Ok(Recording { reader })
    }

    /// The run's files, oldest first.
    pub fn paths(&self) -> Vec<&Path> {
        self.reader.paths()
    }

    /// The underlying chain of files.
    pub fn chain(&self) -> &RunChain {
        &self.reader
    }

    /// One line for stderr saying how the run's pieces were found, when that is not simply
    /// the files given: earlier pieces found beside the file, or an earlier piece missing.
    pub fn chain_note(&self) -> Option<String> {
        let names = || {
            self.paths()
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        };
        let span = self
            .turn_span()
            .map(|(a, b)| format!("turns {a:.2} to {b:.2}"))
            .unwrap_or_else(|| "no messages".into());
        match self.reader.found() {
            Found::Given => None,
            Found::Discovered => Some(format!(
                "reading the run as {} pieces: {} ({span}; --alone reads the one file)",
                self.paths().len(),
                names()
            )),
            Found::Orphan { from } => Some(format!(
                "warning: {} continues {from}, which is not beside it; reading {span} only",
                names()
            )),
        }
    }

    pub fn metadata(&self) -> &RunMetadata {
        self.reader.metadata()
    }

    /// Corrupt chunks skipped while reading (see [`schemas::reader::Damage`]).
    pub fn damage(&self) -> Vec<schemas::reader::Damage> {
        self.reader.damage().into_iter().map(|(_, d)| d).collect()
    }

    /// Prints one warning line per corrupt chunk skipped so far, on stderr: the result is
    /// still written, but the user learns which part of the run it lacks.
    pub fn warn_damage(&self, tool: &str) {
        for (path, d) in self.reader.damage() {
            cmdline::note!("{tool}: warning: {}: {d}", path.display());
        }
    }

    /// False for a file cut short (readable up to its last complete chunk).
    pub fn is_complete(&self) -> bool {
        self.reader.is_complete()
    }

    pub fn container(&self) -> Result<Container> {
        let m = self.metadata();
        Container::new(m.length, m.diameter, m.periodic)
    }

    /// Simulated time to turns of the cylinder.
    pub fn turn_of(&self, time: f64) -> f64 {
        time * self.metadata().omega / std::f64::consts::TAU
    }

    /// Turns to simulated time.
    pub fn time_of(&self, turn: f64) -> f64 {
        turn * std::f64::consts::TAU / self.metadata().omega
    }

    /// First and last message time of the file, in turns.
    pub fn turn_span(&self) -> Option<(f64, f64)> {
        let (a, b) = self.reader.time_range()?;
        Some((self.turn_of(a), self.turn_of(b)))
    }

    fn count(&self, topic: &str) -> u64 {
        self.reader
            .message_counts()
            .get(topic)
            .copied()
            .unwrap_or(0)
    }

    /// Number of slice snapshots.
    pub fn slice_snapshots(&self) -> u64 {
        self.count(topics::SLICES)
    }

    /// Number of position frames.
    pub fn frame_count(&self) -> u64 {
        self.count(topics::FRAME)
    }

    /// The axial grid of the slice snapshots (from the first one), None without snapshots.
    pub fn slice_grid(&self) -> Result<Option<AxialGrid>> {
        let Some(first) = self.reader.slices().next().transpose()? else {
            return Ok(None);
        };
        AxialGrid::new(
            first.y_min,
            first.slice_width,
            first.small_fraction.len(),
            self.metadata().periodic,
        )
        .map(Some)
    }

    /// Calls `f(turn, small_fraction)` for every slice snapshot in file order; returns how
    /// many there were. Every snapshot must be on `grid`.
    pub fn stream_slices(
        &self,
        grid: &AxialGrid,
        mut f: impl FnMut(f64, &[f64]) -> Result<()>,
    ) -> Result<u64> {
        let mut n = 0;
        for msg in self.reader.slices() {
            let msg = msg?;
            let same = msg.small_fraction.len() == grid.n_slices
                && (msg.y_min - grid.y_min).abs() <= 1e-9 * grid.length()
                && (msg.slice_width - grid.slice_width).abs() <= 1e-9 * grid.slice_width;
            if !same {
                return Err(ToolsError::InvalidInput(format!(
                    "slice snapshot at turn {:.3} has {} slices of {} from {}, the first had {} of {} from {}",
                    msg.turn,
                    msg.small_fraction.len(),
                    msg.slice_width,
                    msg.y_min,
                    grid.n_slices,
                    grid.slice_width,
                    grid.y_min
                )));
            }
            f(msg.turn, &msg.small_fraction)?;
            n += 1;
        }
        Ok(n)
    }

    /// Species and diameters of every particle.
    pub fn particles(&self) -> Result<Particles> {
        let p = self
            .reader
            .particles()?
            .ok_or_else(|| ToolsError::InvalidInput("the run has no particles message".into()))?;
        if p.species.len() != p.diameters.len() {
            return Err(ToolsError::InvalidInput(format!(
                "particles message has {} species but {} diameters",
                p.species.len(),
                p.diameters.len()
            )));
        }
        let species = p
            .species
            .iter()
            .map(|&s| Species::from_code(s))
            .collect::<Result<Vec<_>>>()?;
        Ok(Particles {
            species,
            diameters: p.diameters,
        })
    }

    /// Every diagnostics message (energies, overlaps, contacts, speed), in file order.
    pub fn diagnostics(&self) -> Result<Vec<schemas::pb::Diagnostics>> {
        Ok(self.reader.diagnostics().collect::<Result<_, _>>()?)
    }

    /// Every checkpoint's positions and velocities, in file order (checkpoints are the only
    /// messages with velocities: frames hold positions only).
    pub fn checkpoints(&self) -> impl Iterator<Item = Result<State>> + '_ {
        fn triples(v: &[f64], what: &str, step: u64) -> Result<Vec<[f64; 3]>> {
            if !v.len().is_multiple_of(3) {
                return Err(ToolsError::InvalidInput(format!(
                    "checkpoint at step {step}: {} {what} values are not xyz triples",
                    v.len()
                )));
            }
            Ok(v.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect())
        }
        self.reader.checkpoints().map(|c| {
            let c = c?;
            Ok(State {
                step: c.step,
                turn: c.turn,
                positions: triples(&c.positions, "position", c.step)?,
                velocities: triples(&c.velocities, "velocity", c.step)?,
                angular_velocities: triples(&c.angular_velocities, "angular velocity", c.step)?,
            })
        })
    }

    /// Simulated times of all frames, read without decoding their positions.
    pub fn frame_times(&self) -> Result<Vec<f64>> {
        self.reader
            .raw_messages(topics::FRAME, 0, u64::MAX)
            .map(|raw| Ok(schemas::topics::ns_to_time(raw?.log_time)))
            .collect()
    }

    /// Decoded frames with simulated time in [t0, t1].
    pub fn frames_between(&self, t0: f64, t1: f64) -> impl Iterator<Item = Result<Positions>> + '_ {
        self.reader.frames_between(t0, t1).map(|f| {
            let f = f?;
            Ok(Positions {
                step: f.step,
                turn: f.turn,
                positions: f.positions,
            })
        })
    }

    /// Typical simulated time between frames (from the frame count and the file's span).
    fn frame_interval(&self) -> Option<f64> {
        let n = self.frame_count();
        let (a, b) = self.reader.time_range()?;
        (n >= 2 && b > a).then(|| (b - a) / (n - 1) as f64)
    }

    /// Times of the frames near `time`: only the chunks around it are read when the frame
    /// interval is known, all frames otherwise (or when the window holds too few).
    fn frame_times_near(&self, time: f64, before: usize, after: usize) -> Result<Vec<f64>> {
        if let Some(dt) = self.frame_interval() {
            let (t0, t1) = (
                time - (before as f64 + 2.0) * dt,
                time + (after as f64 + 2.0) * dt,
            );
            let times: Vec<f64> = self
                .reader
                .raw_messages(
                    topics::FRAME,
                    schemas::time_to_ns(t0.max(0.0)),
                    schemas::time_to_ns(t1.max(0.0)),
                )
                .map(|raw| Ok(schemas::topics::ns_to_time(raw?.log_time)))
                .collect::<Result<_>>()?;
            let n_before = times.iter().filter(|&&t| t <= time).count();
            if n_before > before && times.len() - n_before >= after.min(1) {
                return Ok(times);
            }
        }
        self.frame_times()
    }

    /// The `n` frames ending at the one nearest `turn` (default: the last frame), oldest
    /// first; fewer if the run has fewer.
    pub fn frames_ending_at(&self, turn: Option<f64>, n: usize) -> Result<Vec<Positions>> {
        let target = match turn {
            Some(t) => self.time_of(t),
            None => self
                .reader
                .time_range()
                .map(|r| r.1)
                .ok_or_else(|| ToolsError::InvalidInput("the run has no messages".into()))?,
        };
        let times = self.frame_times_near(target, n, 0)?;
        let last = nearest(&times, target)
            .ok_or_else(|| ToolsError::InvalidInput("the run has no frames".into()))?;
        let first = (last + 1).saturating_sub(n.max(1));
        // A small margin: log times are rounded to nanoseconds.
        let frames: Vec<Positions> = self
            .frames_between(times[first] - 1e-6, times[last] + 1e-6)
            .collect::<Result<_>>()?;
        if frames.is_empty() {
            return Err(ToolsError::InvalidInput(format!(
                "frames at t = {} .. {} could not be read",
                times[first], times[last]
            )));
        }
        Ok(frames)
    }

    /// The frame nearest to `turn` (default: the last frame).
    pub fn frame_near(&self, turn: Option<f64>) -> Result<Positions> {
        let mut frames = self.frames_ending_at(turn, 1)?;
        Ok(frames.pop().expect("frames_ending_at returns at least one"))
    }
}

fn nearest(times: &[f64], t: f64) -> Option<usize> {
    (0..times.len()).min_by(|&a, &b| (times[a] - t).abs().total_cmp(&(times[b] - t).abs()))
}
