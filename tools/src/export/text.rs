//! The two text formats: extended XYZ and the LAMMPS dump. Both are one file holding every
//! chosen frame, written as the frames arrive.

use std::io::Write;
use std::path::Path;

use super::{AtomicFile, Context, Finished, FrameRef, FrameSink, io_err};
use crate::error::Result;
use crate::recording::Recording;
use crate::scene::Species;

/// Decimals of radii: far below any contact overlap, and what OVITO and LAMMPS print.
const RADIUS_DECIMALS: usize = 6;

/// Extended XYZ as OVITO and ASE read it: per frame the particle count, then a comment line
/// of key=value pairs (cell as `Lattice` plus `Origin`, `pbc`, the column layout in
/// `Properties`, and the frame's `Time`, `Turn`, `Step`), then one line per particle:
/// type (`small`, `big`), x y z, radius, masses (m = d^3), id.
///
/// The first column is `type`, not `species`: ASE turns a `species` column into chemical
/// symbols (S and B became sulfur and boron, with their atomic masses), while any other
/// name leaves ASE's atoms as dummies (`X`) and the column as `arrays["type"]`; OVITO still
/// takes `type` as the particle type, and MDAnalysis as the atom name. `masses` is the
/// property ASE reads into `get_masses()`.
pub(crate) struct Xyz {
    out: AtomicFile,
}

impl Xyz {
    pub fn create(path: &Path) -> Result<Xyz> {
        Ok(Xyz {
            out: AtomicFile::create(path)?,
        })
    }
}

/// The type label in XYZ files: words, so that no reader takes them for elements.
pub(crate) fn xyz_label(s: Species) -> &'static str {
    match s {
        Species::Small => "small",
        Species::Big => "big",
    }
}

/// Decimals of masses (d^3, of order 1): as many as the radii.
const MASS_DECIMALS: usize = RADIUS_DECIMALS;

impl FrameSink for Xyz {
    fn frame(&mut self, ctx: &Context, f: &FrameRef) -> Result<()> {
        let (lo, len) = ctx.bounds();
        let pbc = if ctx.container.periodic {
            "F T F"
        } else {
            "F F F"
        };
        let dec = ctx.decimals();
        let path = self.out.path().to_path_buf();
        let w = self.out.writer();
        (|| -> std::io::Result<()> {
            writeln!(w, "{}", ctx.subset.len())?;
            writeln!(
                w,
                "Lattice=\"{} 0 0 0 {} 0 0 0 {}\" Origin=\"{} {} {}\" pbc=\"{pbc}\" \
                 Properties=type:S:1:pos:R:3:radius:R:1:masses:R:1:id:I:1 Time={} Turn={} Step={}",
                len[0], len[1], len[2], lo[0], lo[1], lo[2], f.time, f.turn, f.step
            )?;
            for (k, &id) in ctx.subset.ids.iter().enumerate() {
                let p = f.positions[id];
                let d = ctx.subset.diameters[k];
                writeln!(
                    w,
                    "{} {:.dec$} {:.dec$} {:.dec$} {:.RADIUS_DECIMALS$} {:.MASS_DECIMALS$} {id}",
                    xyz_label(ctx.subset.species[k]),
                    p[0],
                    p[1],
                    p[2],
                    d / 2.0,
                    super::mass(d),
                )?;
            }
            Ok(())
        })()
        .map_err(|e| io_err(&path, e))
    }

    fn finish(self: Box<Self>, _ctx: &Context, _rec: &Recording) -> Result<Finished> {
        Ok(Finished {
            files: vec![self.out.commit_len()?],
            slice_snapshots: 0,
        })
    }
}

/// A LAMMPS text dump, as `dump custom ... id type mass radius x y z` with `dump_modify
/// types labels` writes it: per frame `ITEM: TIMESTEP` (the simulation step), the count,
/// `ITEM: BOX BOUNDS` with boundary flags (`pp` along the axis of periodic runs, `ff` for
/// walls), and the atoms. Types are LAMMPS type labels, the words `small` and `big` (as in
/// the XYZ), so that the readers name them: OVITO makes named particle types, MDAnalysis
/// (2.10 and later) takes them as atom types and the `mass` column as the masses (m = d^3);
/// the radius is OVITO's `Radius` and MDAnalysis's `additional_columns=["radius"]`. Ids are
/// the run's plus one.
///
/// No `ITEM: TIME` block (`dump_modify time yes`): MDAnalysis reads a dump as frames of
/// exactly N + 9 lines starting with `ITEM: TIMESTEP`, and the block made it read the
/// header as atoms ("No id column found"). A frame's time is its step times the run's dt
/// exactly (granrot's clock is `step * dt`), which MDAnalysis computes when given `dt`.
pub(crate) struct LammpsDump {
    out: AtomicFile,
}

impl LammpsDump {
    pub fn create(path: &Path) -> Result<LammpsDump> {
        Ok(LammpsDump {
            out: AtomicFile::create(path)?,
        })
    }
}

impl FrameSink for LammpsDump {
    fn frame(&mut self, ctx: &Context, f: &FrameRef) -> Result<()> {
        let (lo, len) = ctx.bounds();
        let y_flags = if ctx.container.periodic { "pp" } else { "ff" };
        let dec = ctx.decimals();
        let path = self.out.path().to_path_buf();
        let w = self.out.writer();
        (|| -> std::io::Result<()> {
            writeln!(w, "ITEM: TIMESTEP\n{}", f.step)?;
            writeln!(w, "ITEM: NUMBER OF ATOMS\n{}", ctx.subset.len())?;
            writeln!(w, "ITEM: BOX BOUNDS ff {y_flags} ff")?;
            for a in 0..3 {
                writeln!(w, "{} {}", lo[a], lo[a] + len[a])?;
            }
            writeln!(w, "ITEM: ATOMS id type mass radius x y z")?;
            for (k, &id) in ctx.subset.ids.iter().enumerate() {
                let p = f.positions[id];
                let d = ctx.subset.diameters[k];
                writeln!(
                    w,
                    "{} {} {:.MASS_DECIMALS$} {:.RADIUS_DECIMALS$} {:.dec$} {:.dec$} {:.dec$}",
                    id + 1,
                    xyz_label(ctx.subset.species[k]),
                    super::mass(d),
                    d / 2.0,
                    p[0],
                    p[1],
                    p[2],
                )?;
            }
            Ok(())
        })()
        .map_err(|e| io_err(&path, e))
    }

    fn finish(self: Box<Self>, _ctx: &Context, _rec: &Recording) -> Result<Finished> {
        Ok(Finished {
            files: vec![self.out.commit_len()?],
            slice_snapshots: 0,
        })
    }
}
