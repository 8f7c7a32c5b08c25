//! VTK XML PolyData for ParaView: one `.vtp` per frame in the output directory and a
//! `run.pvd` collection that gives each its simulated time, so ParaView plays the run.
//!
//! Each `.vtp` holds the particles as points with one vertex cell each (so they show without
//! a filter), point arrays `id`, `species` (0 small, 1 big), `diameter`, `radius` (for
//! Glyph scaling) and `mass` (m = d^3), and field data `TimeValue`, `turn` and `step`. Arrays are stored raw in
//! the appended-data section (little-endian, 64-bit size headers): compact, exact, and fast
//! to read.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use super::{Context, Finished, FrameRef, FrameSink, io_err};
use crate::error::Result;
use crate::output::write_atomic;
use crate::recording::Recording;
use crate::scene::Species;

pub(crate) struct Vtk {
    dir: PathBuf,
    /// (time, file name) of every frame written.
    frames: Vec<(f64, String)>,
    files: Vec<(PathBuf, u64)>,
    /// Whether the output folder was made by this export (removed again if it fails).
    made_dir: bool,
    /// Set once the collection file is written; until then a drop removes what was written.
    done: bool,
}

/// The collection file inside the output directory.
pub const COLLECTION: &str = "run.pvd";

impl Vtk {
    pub fn create(dir: &Path) -> Result<Vtk> {
        let made_dir = !dir.exists();
        std::fs::create_dir_all(dir).map_err(|e| io_err(dir, e))?;
        Ok(Vtk {
            dir: dir.to_path_buf(),
            frames: Vec::new(),
            files: Vec::new(),
            made_dir,
            done: false,
        })
    }
}

impl Drop for Vtk {
    /// A failed export takes back the frame files it wrote, and the folder if it made it,
    /// so that no half-written collection is left to be mistaken for a whole one.
    fn drop(&mut self) {
        if self.done {
            return;
        }
        for (f, _) in &self.files {
            let _ = std::fs::remove_file(f);
        }
        if self.made_dir {
            let _ = std::fs::remove_dir(&self.dir);
        }
    }
}

/// Appended-data blocks and the XML that refers to them by offset.
struct Appended {
    data: Vec<u8>,
}

impl Appended {
    /// Appends one array and returns its offset.
    fn push(&mut self, bytes: impl IntoIterator<Item = u8>, len: usize) -> usize {
        let offset = self.data.len();
        self.data.extend_from_slice(&(len as u64).to_le_bytes());
        self.data.extend(bytes);
        debug_assert_eq!(self.data.len(), offset + 8 + len);
        offset
    }
}

fn species_code(s: Species) -> u8 {
    match s {
        Species::Small => 0,
        Species::Big => 1,
    }
}

/// The bytes of one `.vtp` file.
fn polydata(ctx: &Context, f: &FrameRef) -> Vec<u8> {
    let s = &ctx.subset;
    let n = s.len();
    let mut app = Appended {
        data: Vec::with_capacity(n * 65 + 80),
    };
    let le8 = |v: f64| v.to_le_bytes();
    let o_id = app.push(s.ids.iter().flat_map(|&i| (i as i64).to_le_bytes()), 8 * n);
    let o_species = app.push(s.species.iter().map(|&x| species_code(x)), n);
    let o_diameter = app.push(s.diameters.iter().flat_map(|&d| le8(d)), 8 * n);
    let o_radius = app.push(s.diameters.iter().flat_map(|&d| le8(d / 2.0)), 8 * n);
    let o_mass = app.push(s.diameters.iter().flat_map(|&d| le8(super::mass(d))), 8 * n);
    let o_points = app.push(
        s.ids.iter().flat_map(|&i| f.positions[i]).flat_map(le8),
        24 * n,
    );
    let o_conn = app.push((0..n as u32).flat_map(u32::to_le_bytes), 4 * n);
    let o_offsets = app.push((1..=n as u32).flat_map(u32::to_le_bytes), 4 * n);
    let mut x = String::with_capacity(2048);
    let arr = |x: &mut String, ty: &str, name: &str, comps: usize, off: usize| {
        let _ = writeln!(
            x,
            "        <DataArray type=\"{ty}\" Name=\"{name}\" NumberOfComponents=\"{comps}\" format=\"appended\" offset=\"{off}\"/>"
        );
    };
    x.push_str("<?xml version=\"1.0\"?>\n");
    x.push_str("<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n");
    x.push_str("  <PolyData>\n    <FieldData>\n");
    let _ = writeln!(
        x,
        "      <DataArray type=\"Float64\" Name=\"TimeValue\" NumberOfTuples=\"1\" format=\"ascii\">{}</DataArray>",
        f.time
    );
    let _ = writeln!(
        x,
        "      <DataArray type=\"Float64\" Name=\"turn\" NumberOfTuples=\"1\" format=\"ascii\">{}</DataArray>",
        f.turn
    );
    let _ = writeln!(
        x,
        "      <DataArray type=\"Int64\" Name=\"step\" NumberOfTuples=\"1\" format=\"ascii\">{}</DataArray>",
        f.step
    );
    x.push_str("    </FieldData>\n");
    let _ = writeln!(
        x,
        "    <Piece NumberOfPoints=\"{n}\" NumberOfVerts=\"{n}\" NumberOfLines=\"0\" NumberOfStrips=\"0\" NumberOfPolys=\"0\">"
    );
    x.push_str("      <PointData Scalars=\"species\">\n");
    arr(&mut x, "Int64", "id", 1, o_id);
    arr(&mut x, "UInt8", "species", 1, o_species);
    arr(&mut x, "Float64", "diameter", 1, o_diameter);
    arr(&mut x, "Float64", "radius", 1, o_radius);
    arr(&mut x, "Float64", "mass", 1, o_mass);
    x.push_str("      </PointData>\n      <Points>\n");
    arr(&mut x, "Float64", "Points", 3, o_points);
    x.push_str("      </Points>\n      <Verts>\n");
    arr(&mut x, "UInt32", "connectivity", 1, o_conn);
    arr(&mut x, "UInt32", "offsets", 1, o_offsets);
    x.push_str("      </Verts>\n    </Piece>\n  </PolyData>\n");
    x.push_str("  <AppendedData encoding=\"raw\">\n   _");
    let mut bytes = x.into_bytes();
    bytes.extend_from_slice(&app.data);
    bytes.extend_from_slice(b"\n  </AppendedData>\n</VTKFile>\n");
    bytes
}

impl FrameSink for Vtk {
    fn frame(&mut self, ctx: &Context, f: &FrameRef) -> Result<()> {
        let name = format!("frame_{:06}.vtp", self.frames.len());
        let path = self.dir.join(&name);
        let bytes = polydata(ctx, f);
        write_atomic(&path, &bytes)?;
        self.frames.push((f.time, name));
        self.files.push((path, bytes.len() as u64));
        Ok(())
    }

    fn finish(mut self: Box<Self>, _ctx: &Context, _rec: &Recording) -> Result<Finished> {
        let mut x = String::from(
            "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\">\n  <Collection>\n",
        );
        for (t, name) in &self.frames {
            let _ = writeln!(
                x,
                "    <DataSet timestep=\"{t}\" group=\"\" part=\"0\" file=\"{name}\"/>"
            );
        }
        x.push_str("  </Collection>\n</VTKFile>\n");
        let pvd = self.dir.join(COLLECTION);
        write_atomic(&pvd, x.as_bytes())?;
        self.done = true;
        let mut files = std::mem::take(&mut self.files);
        files.insert(0, (pvd, x.len() as u64));
        Ok(Finished {
            files,
            slice_snapshots: 0,
        })
    }
}
