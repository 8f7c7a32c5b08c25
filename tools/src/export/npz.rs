//! numpy `.npz` export, and the small writer of the format it needs: a zip archive of `.npy`
//! arrays, deflate-compressed as `numpy.savez_compressed` writes them.
//!
//! Arrays whose length is only known at the end (positions, the slice matrix) are streamed
//! into their zip entry: the `.npy` header is written with room for any length and
//! rewritten in place once the length is known. That works inside a compressed entry
//! because the header goes into the deflate stream as a *stored* (uncompressed) block of
//! its own, whose bytes sit at a known offset; the data follow as ordinary compressed
//! blocks. The entry's CRC is the data's CRC combined with the final header's, so nothing
//! is read back. Archives and entries are limited to 4 GiB (no zip64); a longer export is
//! refused with a hint to choose fewer frames.
//!
//! Arrays: `positions` (frames x N x 3, float64), `ids` (int64, run ids of the N particles),
//! `species` (uint8: 0 small, 1 big), `diameters`, `masses` (m = d^3), `times`, `turns`, `steps` (uint64),
//! `slice_small_fraction` (snapshots x slices), `slice_turns`, `slice_centres`,
//! `checkpoint_steps`, `checkpoint_turns`, `checkpoint_positions`, `checkpoint_velocities`,
//! `checkpoint_angular_velocities` (checkpoints x N x 3: the only velocities a run keeps),
//! `frame_precision`, `container` (length, diameter) and `periodic`.

use std::io::Write;
use std::path::Path;

use flate2::Compression;
use flate2::write::DeflateEncoder;

use super::{AtomicFile, Context, Finished, FrameRef, FrameSink, Selection};
use crate::error::{Result, ToolsError};
use crate::recording::Recording;
use crate::scene::Species;

/// A zip archive of `.npy` arrays being written.
pub(crate) struct NpzWriter {
    out: AtomicFile,
    entries: Vec<Entry>,
    open: Option<Open>,
}

struct Entry {
    name: Vec<u8>,
    offset: u64,
    crc: u32,
    /// Uncompressed size (header and data).
    size: u64,
    /// Size in the archive.
    compressed: u64,
}

/// The array being streamed.
struct Open {
    entry: Entry,
    descr: &'static str,
    item_size: usize,
    tail: Vec<usize>,
    header_len: usize,
    data: crc32fast::Hasher,
    data_len: u64,
    /// Compresses the data; its output is moved to the file as it grows.
    deflate: DeflateEncoder<Vec<u8>>,
    /// Compressed bytes written after the stored block of the header.
    deflated: u64,
}

const LOCAL_HEADER: u32 = 0x0403_4b50;
const CENTRAL_HEADER: u32 = 0x0201_4b50;
const END_OF_CENTRAL: u32 = 0x0605_4b50;
/// 1980-01-01 00:00, the zip epoch: the archive's content does not depend on the clock.
const DOS_DATE: u16 = (1 << 5) | 1;
/// Zip compression method 8, deflate.
const DEFLATE: u16 = 8;
/// Bytes of a deflate stored-block header: one byte of block type (not final, stored,
/// padded to the byte), then LEN and its complement NLEN.
const STORED_HEADER: usize = 5;
/// Moved from the compressor to the file once this much has accumulated.
const FLUSH_BYTES: usize = 1 << 20;

/// zlib level 1: positions are quantised doubles whose low mantissa bytes are noise, so a
/// higher level gains little and costs much (measured on run A in the commit).
fn level() -> Compression {
    Compression::fast()
}

/// The stored-block header of a deflate block holding `len` raw bytes.
fn stored_block(len: usize) -> [u8; STORED_HEADER] {
    let len = len as u16;
    let [a, b] = len.to_le_bytes();
    let [c, d] = (!len).to_le_bytes();
    [0, a, b, c, d]
}

/// The `.npy` (version 1.0) header for `shape`, padded with spaces to `len` bytes (at least
/// the smallest multiple of 64 that fits).
fn npy_header(descr: &str, shape: &[usize], len: Option<usize>) -> Vec<u8> {
    let dims = match shape {
        [] => "()".to_string(),
        [n] => format!("({n},)"),
        _ => format!(
            "({})",
            shape
                .iter()
                .map(|d| d.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    };
    let dict = format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {dims}, }}");
    let min = (10 + dict.len() + 1).div_ceil(64) * 64;
    let total = len.unwrap_or(min).max(min);
    let mut h = Vec::with_capacity(total);
    h.extend_from_slice(b"\x93NUMPY\x01\x00");
    h.extend_from_slice(&((total - 10) as u16).to_le_bytes());
    h.extend_from_slice(dict.as_bytes());
    h.resize(total - 1, b' ');
    h.push(b'\n');
    h
}

fn too_big() -> ToolsError {
    ToolsError::InvalidInput(
        "the npz archive would exceed 4 GiB (zip64 is not written); choose fewer frames with \
         --every, --from/--until or --species"
            .into(),
    )
}

fn u32_of(v: u64) -> Result<u32> {
    u32::try_from(v).map_err(|_| too_big())
}

impl NpzWriter {
    pub fn create(path: &Path) -> Result<NpzWriter> {
        Ok(NpzWriter {
            out: AtomicFile::create(path)?,
            entries: Vec::new(),
            open: None,
        })
    }

    /// Starts array `name` of shape (n, tail...) with n given to [`NpzWriter::end`].
    pub fn begin(
        &mut self,
        name: &str,
        descr: &'static str,
        item_size: usize,
        tail: &[usize],
    ) -> Result<()> {
        assert!(self.open.is_none(), "one array at a time");
        let name = format!("{name}.npy").into_bytes();
        let offset = self.out.position()?;
        let mut local = Vec::with_capacity(30 + name.len());
        local.extend_from_slice(&LOCAL_HEADER.to_le_bytes());
        local.extend_from_slice(&20u16.to_le_bytes()); // version needed: 2.0
        local.extend_from_slice(&0u16.to_le_bytes()); // flags
        local.extend_from_slice(&DEFLATE.to_le_bytes()); // method
        local.extend_from_slice(&0u16.to_le_bytes()); // time
        local.extend_from_slice(&DOS_DATE.to_le_bytes());
        local.extend_from_slice(&[0; 12]); // crc, sizes: patched in `end`
        local.extend_from_slice(&(name.len() as u16).to_le_bytes());
        local.extend_from_slice(&0u16.to_le_bytes()); // extra length
        local.extend_from_slice(&name);
        self.out.write_all(&local)?;
        // Room for the longest leading dimension there can be.
        let mut widest = vec![usize::MAX];
        widest.extend_from_slice(tail);
        let header_len = npy_header(descr, &widest, None).len();
        // The header as a stored block (patched in `close`), so the compressed data after
        // it start on a byte boundary with a fresh compressor.
        self.out.write_all(&stored_block(header_len))?;
        self.out.write_all(&vec![b' '; header_len])?;
        self.open = Some(Open {
            entry: Entry {
                name,
                offset,
                crc: 0,
                size: 0,
                compressed: 0,
            },
            descr,
            item_size,
            tail: tail.to_vec(),
            header_len,
            data: crc32fast::Hasher::new(),
            data_len: 0,
            deflate: DeflateEncoder::new(Vec::new(), level()),
            deflated: 0,
        });
        Ok(())
    }

    /// Moves what the compressor has produced to the file.
    fn drain(&mut self) -> Result<()> {
        let open = self.open.as_mut().expect("an array is open");
        let bytes = std::mem::take(open.deflate.get_mut());
        open.deflated += bytes.len() as u64;
        self.out.write_all(&bytes)
    }

    /// Appends raw little-endian data to the open array.
    pub fn write(&mut self, bytes: &[u8]) -> Result<()> {
        let open = self.open.as_mut().expect("an array is open");
        open.data.update(bytes);
        open.data_len += bytes.len() as u64;
        let path = self.out.path().to_path_buf();
        open.deflate
            .write_all(bytes)
            .map_err(|e| super::io_err(&path, e))?;
        if open.deflate.get_ref().len() >= FLUSH_BYTES {
            self.drain()?;
        }
        Ok(())
    }

    /// Closes the open array with leading dimension `n`.
    pub fn end(&mut self, n: usize) -> Result<()> {
        let open = self.open.as_ref().expect("an array is open");
        let mut shape = vec![n];
        shape.extend_from_slice(&open.tail);
        self.close(shape)
    }

    /// Closes the open array with its final shape.
    fn close(&mut self, shape: Vec<usize>) -> Result<()> {
        let path = self.out.path().to_path_buf();
        let open = self.open.as_mut().expect("an array is open");
        open.deflate
            .try_finish()
            .map_err(|e| super::io_err(&path, e))?;
        self.drain()?;
        let mut open = self.open.take().expect("an array is open");
        let expected = (shape.iter().product::<usize>() * open.item_size) as u64;
        if open.data_len != expected {
            return Err(ToolsError::InvalidInput(format!(
                "array {} got {} bytes for shape {shape:?}, expected {expected}",
                String::from_utf8_lossy(&open.entry.name),
                open.data_len
            )));
        }
        let header = npy_header(open.descr, &shape, Some(open.header_len));
        debug_assert_eq!(header.len(), open.header_len);
        let mut crc = crc32fast::Hasher::new();
        crc.update(&header);
        crc.combine(&open.data);
        open.entry.crc = crc.finalize();
        open.entry.size = header.len() as u64 + open.data_len;
        open.entry.compressed = (STORED_HEADER + header.len()) as u64 + open.deflated;
        let at = open.entry.offset;
        let mut fields = Vec::with_capacity(12);
        fields.extend_from_slice(&open.entry.crc.to_le_bytes());
        fields.extend_from_slice(&u32_of(open.entry.compressed)?.to_le_bytes());
        fields.extend_from_slice(&u32_of(open.entry.size)?.to_le_bytes());
        self.out.patch(at + 14, &fields)?;
        let header_at = at + 30 + open.entry.name.len() as u64 + STORED_HEADER as u64;
        self.out.patch(header_at, &header)?;
        self.entries.push(open.entry);
        Ok(())
    }

    /// Writes a whole array of the given shape at once.
    pub fn array(
        &mut self,
        name: &str,
        descr: &'static str,
        item_size: usize,
        shape: &[usize],
        bytes: &[u8],
    ) -> Result<()> {
        match shape {
            [] => {
                self.begin(name, descr, item_size, &[])?;
                self.write(bytes)?;
                self.close(vec![])
            }
            [n, tail @ ..] => {
                self.begin(name, descr, item_size, tail)?;
                self.write(bytes)?;
                self.end(*n)
            }
        }
    }

    /// Writes the central directory and puts the archive in place.
    pub fn finish(mut self) -> Result<(std::path::PathBuf, u64)> {
        assert!(self.open.is_none(), "the last array was not ended");
        let start = self.out.position()?;
        let mut cd = Vec::new();
        for e in &self.entries {
            cd.extend_from_slice(&CENTRAL_HEADER.to_le_bytes());
            cd.extend_from_slice(&20u16.to_le_bytes()); // made by
            cd.extend_from_slice(&20u16.to_le_bytes()); // needed
            cd.extend_from_slice(&0u16.to_le_bytes()); // flags
            cd.extend_from_slice(&DEFLATE.to_le_bytes()); // method
            cd.extend_from_slice(&0u16.to_le_bytes()); // time
            cd.extend_from_slice(&DOS_DATE.to_le_bytes());
            cd.extend_from_slice(&e.crc.to_le_bytes());
            cd.extend_from_slice(&u32_of(e.compressed)?.to_le_bytes());
            cd.extend_from_slice(&u32_of(e.size)?.to_le_bytes());
            cd.extend_from_slice(&(e.name.len() as u16).to_le_bytes());
            cd.extend_from_slice(&[0; 12]); // extra, comment, disk, internal, external attrs
            cd.extend_from_slice(&u32_of(e.offset)?.to_le_bytes());
            cd.extend_from_slice(&e.name);
        }
        let n = self.entries.len() as u16;
        cd.extend_from_slice(&END_OF_CENTRAL.to_le_bytes());
        cd.extend_from_slice(&[0; 4]); // disk numbers
        cd.extend_from_slice(&n.to_le_bytes());
        cd.extend_from_slice(&n.to_le_bytes());
        // Everything so far but the 12 bytes of the end record written above.
        let cd_len = cd.len() as u64 - 12;
        cd.extend_from_slice(&u32_of(cd_len)?.to_le_bytes());
        cd.extend_from_slice(&u32_of(start)?.to_le_bytes());
        cd.extend_from_slice(&0u16.to_le_bytes()); // comment length
        self.out.write_all(&cd)?;
        u32_of(self.out.position()?)?;
        self.out.commit_len()
    }
}

/// The npz export: positions are streamed as frames arrive, everything else is written at
/// the end.
pub(crate) struct Npz {
    w: NpzWriter,
    selection: Selection,
    times: Vec<f64>,
    turns: Vec<f64>,
    steps: Vec<u64>,
    row: Vec<u8>,
}

fn f64_bytes(v: impl IntoIterator<Item = f64>) -> Vec<u8> {
    v.into_iter().flat_map(f64::to_le_bytes).collect()
}

impl Npz {
    pub fn create(path: &Path, ctx: &Context, selection: &Selection) -> Result<Npz> {
        let mut w = NpzWriter::create(path)?;
        w.begin("positions", "<f8", 8, &[ctx.subset.len(), 3])?;
        Ok(Npz {
            w,
            selection: *selection,
            times: Vec::new(),
            turns: Vec::new(),
            steps: Vec::new(),
            row: Vec::with_capacity(24 * ctx.subset.len()),
        })
    }
}

impl FrameSink for Npz {
    fn frame(&mut self, ctx: &Context, f: &FrameRef) -> Result<()> {
        self.row.clear();
        for &i in &ctx.subset.ids {
            for c in f.positions[i] {
                self.row.extend_from_slice(&c.to_le_bytes());
            }
        }
        self.w.write(&self.row)?;
        self.times.push(f.time);
        self.turns.push(f.turn);
        self.steps.push(f.step);
        Ok(())
    }

    fn finish(mut self: Box<Self>, ctx: &Context, rec: &Recording) -> Result<Finished> {
        let w = &mut self.w;
        let nf = self.times.len();
        w.end(nf)?;
        let n = ctx.subset.len();
        w.array(
            "times",
            "<f8",
            8,
            &[nf],
            &f64_bytes(self.times.iter().copied()),
        )?;
        w.array(
            "turns",
            "<f8",
            8,
            &[nf],
            &f64_bytes(self.turns.iter().copied()),
        )?;
        let steps: Vec<u8> = self.steps.iter().flat_map(|s| s.to_le_bytes()).collect();
        w.array("steps", "<u8", 8, &[nf], &steps)?;
        let ids: Vec<u8> = ctx
            .subset
            .ids
            .iter()
            .flat_map(|&i| (i as i64).to_le_bytes())
            .collect();
        w.array("ids", "<i8", 8, &[n], &ids)?;
        let species: Vec<u8> = ctx
            .subset
            .species
            .iter()
            .map(|&s| u8::from(s == Species::Big))
            .collect();
        w.array("species", "|u1", 1, &[n], &species)?;
        w.array(
            "diameters",
            "<f8",
            8,
            &[n],
            &f64_bytes(ctx.subset.diameters.iter().copied()),
        )?;
        w.array(
            "masses",
            "<f8",
            8,
            &[n],
            &f64_bytes(ctx.subset.diameters.iter().map(|&d| super::mass(d))),
        )?;
        // The slice history over the same turn range (every snapshot: --every thins frames).
        let mut slice_turns = Vec::new();
        let mut n_slices = 0;
        let mut centres = Vec::new();
        if let Some(grid) = rec.slice_grid()? {
            n_slices = grid.n_slices;
            centres = (0..grid.n_slices).map(|i| grid.centre(i)).collect();
            w.begin("slice_small_fraction", "<f8", 8, &[n_slices])?;
            let sel = self.selection;
            rec.stream_slices(&grid, |turn, fractions| {
                if sel.admits_turn(turn) {
                    w.write(&f64_bytes(fractions.iter().copied()))?;
                    slice_turns.push(turn);
                }
                Ok(())
            })?;
            w.end(slice_turns.len())?;
        } else {
            w.array("slice_small_fraction", "<f8", 8, &[0, 0], &[])?;
        }
        w.array(
            "slice_turns",
            "<f8",
            8,
            &[slice_turns.len()],
            &f64_bytes(slice_turns.iter().copied()),
        )?;
        w.array("slice_centres", "<f8", 8, &[n_slices], &f64_bytes(centres))?;
        write_checkpoints(w, ctx, rec, &self.selection)?;
        w.array(
            "frame_precision",
            "<f8",
            8,
            &[],
            &ctx.precision.to_le_bytes(),
        )?;
        w.array(
            "container",
            "<f8",
            8,
            &[2],
            &f64_bytes([ctx.container.length, ctx.container.diameter]),
        )?;
        w.array(
            "periodic",
            "|b1",
            1,
            &[],
            &[u8::from(ctx.container.periodic)],
        )?;
        let slice_snapshots = slice_turns.len() as u64;
        Ok(Finished {
            files: vec![self.w.finish()?],
            slice_snapshots,
        })
    }
}

/// The checkpoints in the turn range (all of them: `--every` thins frames only), with the
/// velocities that frames do not carry: `checkpoint_steps`, `checkpoint_turns` and
/// `checkpoint_positions`, `checkpoint_velocities`, `checkpoint_angular_velocities`
/// (checkpoints x N x 3, full f64). One pass over the checkpoints per array, so that one
/// checkpoint is held at a time.
fn write_checkpoints(
    w: &mut NpzWriter,
    ctx: &Context,
    rec: &Recording,
    selection: &Selection,
) -> Result<()> {
    type Pick = fn(&crate::recording::State) -> &[[f64; 3]];
    let picks: [(&str, Pick); 3] = [
        ("checkpoint_positions", |c| &c.positions),
        ("checkpoint_velocities", |c| &c.velocities),
        ("checkpoint_angular_velocities", |c| &c.angular_velocities),
    ];
    let n_all = rec.particles()?.species.len();
    let (mut steps, mut turns) = (Vec::new(), Vec::new());
    for (k, (name, pick)) in picks.into_iter().enumerate() {
        w.begin(name, "<f8", 8, &[ctx.subset.len(), 3])?;
        let mut rows = 0;
        for c in rec.checkpoints() {
            let c = c?;
            if !selection.admits_turn(c.turn) {
                continue;
            }
            let v = pick(&c);
            if v.len() != n_all {
                return Err(ToolsError::InvalidInput(format!(
                    "checkpoint at step {} has {} {name} entries, the run {n_all} particles",
                    c.step,
                    v.len()
                )));
            }
            let row: Vec<u8> = ctx
                .subset
                .ids
                .iter()
                .flat_map(|&i| v[i])
                .flat_map(f64::to_le_bytes)
                .collect();
            w.write(&row)?;
            if k == 0 {
                steps.push(c.step);
                turns.push(c.turn);
            }
            rows += 1;
        }
        w.end(rows)?;
    }
    let step_bytes: Vec<u8> = steps.iter().flat_map(|s| s.to_le_bytes()).collect();
    w.array("checkpoint_steps", "<u8", 8, &[steps.len()], &step_bytes)?;
    w.array(
        "checkpoint_turns",
        "<f8",
        8,
        &[turns.len()],
        &f64_bytes(turns.iter().copied()),
    )
}

#[cfg(test)]
mod tests;
