//! Export of a recorded run to the formats other particle tools read: extended XYZ (OVITO,
//! ASE), LAMMPS text dumps (OVITO, LAMMPS/LIGGGHTS users' scripts), VTK PolyData with a
//! ParaView collection, and numpy `.npz`. Each keeps the grains' types (named), radii and
//! masses, and the container's box.
//!
//! Frames are streamed: one decoded frame is held at a time, and every output is written
//! through a temporary file (or files) that replace the target only when the export
//! succeeded. Coordinates are the simulation's (axis along y, centred on the origin), so
//! the container is the box `[-D/2, D/2] x [-L/2, L/2] x [-D/2, D/2]`, periodic along y for
//! periodic runs. Particle ids are the run's (0-based), except in LAMMPS dumps where they
//! are shifted by one because LAMMPS ids start at 1.

mod npz;
mod text;
mod vtk;

use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::error::{Result, ToolsError, invalid_param};
use crate::recording::{Particles, Recording};
use crate::render::SpeciesFilter;
use crate::scene::{Container, Species};

/// What an export writes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Format {
    /// Extended XYZ: one file, all chosen frames.
    Xyz,
    /// LAMMPS text dump (`ITEM: ATOMS id type mass radius x y z`, types labelled `small` and
    /// `big`): one file, all chosen frames.
    LammpsDump,
    /// VTK XML PolyData: a directory with one `.vtp` per frame and `run.pvd` listing them.
    Vtk,
    /// numpy `.npz`: positions, per-particle constants, frame times, slice history.
    Npz,
}

/// Which frames and particles are exported.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Selection {
    /// First turn (inclusive); None = from the start.
    pub from_turn: Option<f64>,
    /// Last turn (inclusive); None = to the end.
    pub until_turn: Option<f64>,
    /// Keep every n-th frame of those in the turn range, starting with the first.
    pub every: usize,
    pub species: SpeciesFilter,
}

impl Default for Selection {
    fn default() -> Self {
        Selection {
            from_turn: None,
            until_turn: None,
            every: 1,
            species: SpeciesFilter::All,
        }
    }
}

impl Selection {
    fn check(&self) -> Result<()> {
        if self.every == 0 {
            return Err(invalid_param("every", "must be at least 1"));
        }
        for (name, v) in [("from", self.from_turn), ("until", self.until_turn)] {
            if v.is_some_and(|t| !t.is_finite()) {
                return Err(invalid_param(name, "not a finite turn"));
            }
        }
        if let (Some(a), Some(b)) = (self.from_turn, self.until_turn)
            && a > b
        {
            return Err(invalid_param("from", format!("turn {a} is after turn {b}")));
        }
        Ok(())
    }

    fn admits_turn(&self, turn: f64) -> bool {
        // Turns are computed from rounded times; a tolerance keeps `--from 10` on frame 10.
        const EPS: f64 = 1e-9;
        self.from_turn.is_none_or(|a| turn >= a - EPS)
            && self.until_turn.is_none_or(|b| turn <= b + EPS)
    }
}

/// A grain's mass, the model's m = d^3 (one density for both species, in units of the small
/// diameter: see DESIGN.md).
pub(crate) fn mass(diameter: f64) -> f64 {
    diameter * diameter * diameter
}

/// What an export wrote.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ExportSummary {
    pub format: Format,
    /// Frames written.
    pub frames: u64,
    /// Particles per frame (after the species filter).
    pub particles: usize,
    /// Slice snapshots written (npz only).
    pub slice_snapshots: u64,
    /// Turns of the first and last frame written.
    pub turns: (f64, f64),
    /// Every file written.
    pub files: Vec<PathBuf>,
    /// Their total size.
    pub bytes: u64,
}

/// The particles an export keeps, with their constants.
#[derive(Clone, Debug)]
pub(crate) struct Subset {
    /// Run ids of the kept particles, ascending.
    pub ids: Vec<usize>,
    pub species: Vec<Species>,
    pub diameters: Vec<f64>,
}

impl Subset {
    fn new(particles: &Particles, filter: SpeciesFilter) -> Subset {
        let ids: Vec<usize> = (0..particles.species.len())
            .filter(|&i| filter.admits(particles.species[i]))
            .collect();
        Subset {
            species: ids.iter().map(|&i| particles.species[i]).collect(),
            diameters: ids.iter().map(|&i| particles.diameters[i]).collect(),
            ids,
        }
    }

    pub fn len(&self) -> usize {
        self.ids.len()
    }
}

/// One chosen frame, as handed to a format writer.
#[derive(Clone, Copy, Debug)]
pub(crate) struct FrameRef<'a> {
    pub step: u64,
    pub time: f64,
    pub turn: f64,
    /// Positions of all particles of the run, by id; writers pick the subset's ids.
    pub positions: &'a [[f64; 3]],
}

/// What every format writer knows about the run.
#[derive(Clone, Debug)]
pub(crate) struct Context {
    pub container: Container,
    pub precision: f64,
    pub subset: Subset,
}

impl Context {
    /// Lower corner and edge lengths of the container's box.
    pub fn bounds(&self) -> ([f64; 3], [f64; 3]) {
        let (l, d) = (self.container.length, self.container.diameter);
        ([-d / 2.0, -l / 2.0, -d / 2.0], [d, l, d])
    }

    /// Decimals that print every coordinate of the file's precision within a tenth of it
    /// (exactly, for precisions such as 0.001 or 0.005 that have a short decimal form).
    pub fn decimals(&self) -> usize {
        let p = self.precision;
        let tenth = (-(p / 10.0).log10()).ceil().clamp(0.0, 15.0) as usize;
        (0..tenth)
            .find(|&d| {
                let s = p * 10f64.powi(d as i32);
                (s - s.round()).abs() <= 1e-6
            })
            .unwrap_or(tenth)
    }
}

/// A format writer fed one frame at a time.
pub(crate) trait FrameSink {
    fn frame(&mut self, ctx: &Context, frame: &FrameRef) -> Result<()>;
    /// Completes the output (after the last frame) and returns the files written.
    fn finish(self: Box<Self>, ctx: &Context, rec: &Recording) -> Result<Finished>;
}

pub(crate) struct Finished {
    /// Every file written, with its size.
    pub files: Vec<(PathBuf, u64)>,
    pub slice_snapshots: u64,
}

/// Exports the chosen frames of `rec` to `out` (a file; a directory for [`Format::Vtk`]).
pub fn export(
    rec: &Recording,
    format: Format,
    selection: &Selection,
    out: &Path,
) -> Result<ExportSummary> {
    selection.check()?;
    let particles = rec.particles()?;
    let ctx = Context {
        container: rec.container()?,
        precision: rec.metadata().frame_precision,
        subset: Subset::new(&particles, selection.species),
    };
    if !(ctx.precision.is_finite() && ctx.precision > 0.0) {
        return Err(ToolsError::InvalidInput(format!(
            "the run's frame precision {} is not positive",
            ctx.precision
        )));
    }
    if rec.frame_count() == 0 {
        return Err(ToolsError::InvalidInput(
            "the run has no frames (/granrot/frame)".into(),
        ));
    }
    let mut sink: Box<dyn FrameSink> = match format {
        Format::Xyz => Box::new(text::Xyz::create(out)?),
        Format::LammpsDump => Box::new(text::LammpsDump::create(out)?),
        Format::Vtk => Box::new(vtk::Vtk::create(out)?),
        Format::Npz => Box::new(npz::Npz::create(out, &ctx, selection)?),
    };
    // Log times are whole nanoseconds: a margin keeps frames on the range's ends.
    let t0 = selection
        .from_turn
        .map_or(f64::NEG_INFINITY, |t| rec.time_of(t) - 1e-6);
    let t1 = selection
        .until_turn
        .map_or(f64::INFINITY, |t| rec.time_of(t) + 1e-6);
    let n_all = particles.species.len();
    let (mut written, mut in_range) = (0u64, 0u64);
    let mut turns = (f64::NAN, f64::NAN);
    for frame in rec.frames_between(t0, t1) {
        let frame = frame?;
        if !selection.admits_turn(frame.turn) {
            continue;
        }
        in_range += 1;
        if (in_range - 1) % selection.every as u64 != 0 {
            continue;
        }
        if frame.positions.len() != n_all {
            return Err(ToolsError::InvalidInput(format!(
                "frame at turn {:.3} has {} particles, the run {}",
                frame.turn,
                frame.positions.len(),
                n_all
            )));
        }
        sink.frame(
            &ctx,
            &FrameRef {
                step: frame.step,
                time: rec.time_of(frame.turn),
                turn: frame.turn,
                positions: &frame.positions,
            },
        )?;
        if written == 0 {
            turns.0 = frame.turn;
        }
        turns.1 = frame.turn;
        written += 1;
    }
    if written == 0 {
        return Err(ToolsError::InvalidInput(format!(
            "no frames between turns {} and {}",
            selection
                .from_turn
                .map_or("start".to_string(), |t| t.to_string()),
            selection
                .until_turn
                .map_or("end".to_string(), |t| t.to_string()),
        )));
    }
    let finished = sink.finish(&ctx, rec)?;
    let bytes = finished.files.iter().map(|(_, n)| n).sum();
    Ok(ExportSummary {
        format,
        frames: written,
        particles: ctx.subset.len(),
        slice_snapshots: finished.slice_snapshots,
        turns,
        files: finished.files.into_iter().map(|(p, _)| p).collect(),
        bytes,
    })
}

pub(crate) fn io_err(path: &Path, cause: std::io::Error) -> ToolsError {
    ToolsError::Io {
        path: path.to_path_buf(),
        cause,
    }
}

pub(crate) use crate::output::AtomicFile;

/// Checks a VTK output folder before any work: it may exist (as a folder) or not; its
/// parent must take new entries; the input must not be inside it under a name the export
/// writes (`run.pvd`, `frame_NNNNNN.vtp`).
pub fn check_vtk_output(input: &Path, dir: &Path) -> Result<()> {
    match std::fs::metadata(dir) {
        Ok(m) if !m.is_dir() => {
            return Err(ToolsError::Usage(format!(
                "{} exists and is not a folder: vtk writes a folder of files",
                dir.display()
            )));
        }
        Ok(_) => crate::output::check_dir_writable(dir, dir)?,
        Err(_) => {
            // A folder name the file system cannot hold would fail only once it is made.
            schemas::limits::check_output_name(dir)
                .map_err(|e| ToolsError::Usage(format!("cannot make {}: {e}", dir.display())))?;
            let parent = match dir.parent() {
                Some(p) if !p.as_os_str().is_empty() => p,
                _ => Path::new("."),
            };
            crate::output::check_dir_writable(parent, dir)?
        }
    }
    if let (Ok(inside), Some(name)) = (
        std::fs::canonicalize(input).map(|p| p.parent().map(Path::to_path_buf)),
        input.file_name().and_then(|n| n.to_str()),
    ) && inside.is_some()
        && inside == std::fs::canonicalize(dir).ok()
        && (name == vtk::COLLECTION || (name.starts_with("frame_") && name.ends_with(".vtp")))
    {
        return Err(ToolsError::Usage(format!(
            "the input {} would be overwritten by the export into {}",
            input.display(),
            dir.display()
        )));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ctx(precision: f64) -> Context {
        Context {
            container: Container::new(128.0, 16.0, true).unwrap(),
            precision,
            subset: Subset {
                ids: vec![],
                species: vec![],
                diameters: vec![],
            },
        }
    }

    #[test]
    fn decimals_print_the_precision_exactly_when_it_has_a_short_form() {
        assert_eq!(ctx(0.001).decimals(), 3);
        assert_eq!(ctx(0.005).decimals(), 3);
        assert_eq!(ctx(0.5).decimals(), 1);
        assert_eq!(ctx(1.0).decimals(), 0);
        // No short form: a tenth of the precision.
        assert_eq!(ctx(1.0 / 3.0 * 1e-3).decimals(), 5);
    }

    #[test]
    fn turn_range_is_inclusive_and_checked() {
        let s = Selection {
            from_turn: Some(2.0),
            until_turn: Some(4.0),
            ..Selection::default()
        };
        assert!(s.check().is_ok());
        assert!(s.admits_turn(2.0 - 1e-12) && s.admits_turn(4.0) && !s.admits_turn(4.1));
        let bad = Selection {
            from_turn: Some(5.0),
            ..s
        };
        assert!(bad.check().is_err());
        let zero = Selection { every: 0, ..s };
        assert!(zero.check().is_err());
    }

    #[test]
    fn atomic_file_leaves_nothing_when_dropped() {
        let dir =
            std::env::temp_dir().join(format!("granrot-export-atomic-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("x.txt");
        std::fs::write(&p, b"old").unwrap();
        {
            let mut f = AtomicFile::create(&p).unwrap();
            f.write_all(b"new, unfinished").unwrap();
        }
        assert_eq!(std::fs::read(&p).unwrap(), b"old");
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1);
        let mut f = AtomicFile::create(&p).unwrap();
        f.write_all(b"abcdef").unwrap();
        f.patch(1, b"XY").unwrap();
        f.write_all(b"g").unwrap();
        f.commit().unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"aXYdefg");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
