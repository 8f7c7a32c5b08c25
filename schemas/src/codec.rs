//! The particle-frame codec: positions quantised to a stated precision, split into byte planes,
//! each plane compressed on its own with zstd.
//!
//! Why this layout: at one frame per turn the particles have moved far since the previous frame
//! and their ids are spatially random, so what is left to exploit is the range of each quantised
//! coordinate. Subtracting the per-axis minimum and splitting the offsets into byte planes (most
//! significant first) puts the few-valued high bytes in planes of their own, where zstd's
//! Huffman stage codes them near their entropy, while the low bytes stay near-random.
//! Compressing every plane as a separate zstd frame matters: one frame would share one Huffman
//! table between all planes. Sorting the particles spatially and coding the permutation was
//! measured to cost more than it saves (see `examples/frame_size.rs`).
//!
//! For closely spaced frames an optional delta layout stores zigzag differences to an earlier
//! keyframe's quantised coordinates in the same plane layout.
//!
//! The byte layout is given in `FORMAT.md`; `examples/read_run.py` is a Python port of the decoder.

use crate::{Error, Result};

/// Default quantisation step of frame coordinates (reduced units).
pub const DEFAULT_PRECISION: f64 = 0.001;
/// Largest particle count a frame may hold; keeps a corrupt header from requesting huge buffers.
pub const MAX_PARTICLES: u32 = 1 << 24;
/// First four bytes of every encoded frame.
pub const MAGIC: [u8; 4] = *b"GRF1";
/// Length of the fixed header that precedes the planes.
pub const HEADER_LEN: usize = 48;

/// Quantised coordinates must stay exactly representable as f64 integers.
const MAX_QUANTUM: f64 = (1u64 << 52) as f64;
/// zstd level for the planes: Huffman coding does the work on this data, so higher levels
/// (slower match search) gain almost nothing.
const ZSTD_LEVEL: i32 = 9;

/// Which transform produced the plane values.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Layout {
    /// Offsets of the quantised coordinates from their per-axis minimum; self-contained.
    Key = 1,
    /// Zigzag differences to the quantised coordinates of a keyframe.
    Delta = 2,
}

/// Output of the encoder.
#[derive(Debug, Clone, PartialEq)]
pub struct EncodedFrame {
    pub layout: Layout,
    /// Number of particles.
    pub count: u32,
    pub precision: f64,
    /// Header and planes as described in FORMAT.md.
    pub data: Vec<u8>,
}

/// The fixed-size header of an encoded frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameHeader {
    pub layout: Layout,
    /// The encoder wrapped y into a periodic box.
    pub periodic: bool,
    pub count: u32,
    pub precision: f64,
    /// Per-axis value added to every plane value (Key layout), zero for Delta.
    pub origin: [i64; 3],
    /// Number of byte planes per axis (0 to 8).
    pub planes: [u8; 3],
}

impl FrameHeader {
    /// Parses and validates the header at the start of `data`.
    pub fn parse(data: &[u8]) -> Result<Self> {
        let header: &[u8; HEADER_LEN] = data
            .get(..HEADER_LEN)
            .and_then(|h| h.try_into().ok())
            .ok_or_else(|| corrupt(format!("{} bytes is shorter than the header", data.len())))?;
        if header[..4] != MAGIC {
            return Err(corrupt("bad magic"));
        }
        let layout = match header[4] {
            1 => Layout::Key,
            2 => Layout::Delta,
            other => return Err(corrupt(format!("unknown layout {other}"))),
        };
        let flags = header[5];
        if flags & !1 != 0 || header[6] != 0 || header[7] != 0 || header[47] != 0 {
            return Err(corrupt("reserved bits set"));
        }
        let count = u32::from_le_bytes(header[8..12].try_into().expect("4 bytes"));
        if count > MAX_PARTICLES {
            return Err(corrupt(format!("count {count} exceeds {MAX_PARTICLES}")));
        }
        let precision = f64::from_le_bytes(header[12..20].try_into().expect("8 bytes"));
        if !(precision.is_finite() && precision > 0.0) {
            return Err(corrupt(format!("precision {precision}")));
        }
        let mut origin = [0i64; 3];
        for (a, o) in origin.iter_mut().enumerate() {
            let at = 20 + 8 * a;
            *o = i64::from_le_bytes(header[at..at + 8].try_into().expect("8 bytes"));
        }
        let planes = [header[44], header[45], header[46]];
        if planes.iter().any(|&p| p > 8) {
            return Err(corrupt(format!("plane counts {planes:?}")));
        }
        Ok(Self {
            layout,
            periodic: flags & 1 != 0,
            count,
            precision,
            origin,
            planes,
        })
    }

    fn write(&self, out: &mut Vec<u8>) {
        out.extend_from_slice(&MAGIC);
        out.push(self.layout as u8);
        out.push(u8::from(self.periodic));
        out.extend_from_slice(&[0, 0]);
        out.extend_from_slice(&self.count.to_le_bytes());
        out.extend_from_slice(&self.precision.to_le_bytes());
        for o in self.origin {
            out.extend_from_slice(&o.to_le_bytes());
        }
        out.extend_from_slice(&self.planes);
        out.push(0);
    }
}

fn corrupt(msg: impl Into<String>) -> Error {
    Error::CorruptFrame(msg.into())
}

fn bad_input(msg: impl Into<String>) -> Error {
    Error::Input(msg.into())
}

fn check_precision(precision: f64) -> Result<()> {
    if precision.is_finite() && precision > 0.0 {
        Ok(())
    } else {
        Err(bad_input(format!(
            "precision must be positive and finite, got {precision}"
        )))
    }
}

fn particle_count(xyz: &[f64]) -> Result<u32> {
    if !xyz.len().is_multiple_of(3) {
        return Err(bad_input(format!(
            "{} values is not a whole number of xyz triples",
            xyz.len()
        )));
    }
    u32::try_from(xyz.len() / 3)
        .ok()
        .filter(|&n| n <= MAX_PARTICLES)
        .ok_or_else(|| {
            bad_input(format!(
                "{} particles exceed {MAX_PARTICLES}",
                xyz.len() / 3
            ))
        })
}

/// Quantises one coordinate (already wrapped) to an integer multiple of `precision`.
fn quantum(c: f64, precision: f64) -> Result<i64> {
    let q = (c / precision).round();
    if q.is_finite() && q.abs() <= MAX_QUANTUM {
        Ok(q as i64)
    } else {
        Err(bad_input(format!(
            "coordinate {c} cannot be quantised at precision {precision}"
        )))
    }
}

/// Quantises every coordinate; with `periodic_y = Some((y_min, length))`, y is first wrapped into
/// `[y_min, y_min + length)`.
fn quantise(xyz: &[f64], precision: f64, periodic_y: Option<(f64, f64)>) -> Result<Vec<i64>> {
    check_precision(precision)?;
    if let Some((y_min, length)) = periodic_y
        && !(y_min.is_finite() && length.is_finite() && length > 0.0)
    {
        return Err(bad_input(format!(
            "periodic box y_min {y_min}, length {length}"
        )));
    }
    xyz.iter()
        .enumerate()
        .map(|(k, &c)| {
            if !c.is_finite() {
                return Err(bad_input(format!(
                    "particle {} has a non-finite coordinate {c}",
                    k / 3
                )));
            }
            let c = match periodic_y {
                Some((y_min, length)) if k % 3 == 1 => y_min + (c - y_min).rem_euclid(length),
                _ => c,
            };
            quantum(c, precision)
        })
        .collect()
}

/// Encodes positions (xyz interleaved, particle-id order) as a self-contained keyframe.
///
/// Every coordinate decodes to within `precision / 2` of its input; with `periodic_y`, of its
/// input wrapped into `[y_min, y_min + length)` (so a decoded y can equal `y_min + length` to
/// within `precision / 2`).
pub fn encode_positions(
    xyz: &[f64],
    precision: f64,
    periodic_y: Option<(f64, f64)>,
) -> Result<EncodedFrame> {
    let count = particle_count(xyz)?;
    let q = quantise(xyz, precision, periodic_y)?;
    let mut origin = [0i64; 3];
    for (a, o) in origin.iter_mut().enumerate() {
        *o = q.iter().skip(a).step_by(3).copied().min().unwrap_or(0);
    }
    // Offsets fit in u64 because every |q| <= 2^52.
    let values = |a: usize| {
        q.iter()
            .skip(a)
            .step_by(3)
            .map(move |&v| (v - origin[a]) as u64)
    };
    finish_encoding(
        Layout::Key,
        count,
        precision,
        periodic_y.is_some(),
        origin,
        values,
    )
}

/// Encodes positions as differences to a keyframe, given as the keyframe's decoded positions
/// (what [`decode_positions`] returned for it) at the same precision.
///
/// Decoding needs the same keyframe; the accuracy guarantee is that of [`encode_positions`].
pub fn encode_delta(
    xyz: &[f64],
    precision: f64,
    periodic_y: Option<(f64, f64)>,
    keyframe: &[f64],
) -> Result<EncodedFrame> {
    let count = particle_count(xyz)?;
    if keyframe.len() != xyz.len() {
        return Err(bad_input(format!(
            "keyframe has {} values, frame {}",
            keyframe.len(),
            xyz.len()
        )));
    }
    let q = quantise(xyz, precision, periodic_y)?;
    let q_ref = quantise(keyframe, precision, None)?;
    let diffs: Vec<u64> = q.iter().zip(&q_ref).map(|(&a, &b)| zigzag(a - b)).collect();
    let values = |a: usize| diffs.iter().skip(a).step_by(3).copied();
    finish_encoding(
        Layout::Delta,
        count,
        precision,
        periodic_y.is_some(),
        [0; 3],
        values,
    )
}

fn finish_encoding<I: Iterator<Item = u64>>(
    layout: Layout,
    count: u32,
    precision: f64,
    periodic: bool,
    origin: [i64; 3],
    values: impl Fn(usize) -> I,
) -> Result<EncodedFrame> {
    let mut planes = [0u8; 3];
    for (a, p) in planes.iter_mut().enumerate() {
        let max = values(a).max().unwrap_or(0);
        *p = (8 - max.leading_zeros() / 8) as u8;
    }
    let header = FrameHeader {
        layout,
        periodic,
        count,
        precision,
        origin,
        planes,
    };
    let mut data = Vec::with_capacity(HEADER_LEN + 6 * count as usize);
    header.write(&mut data);
    let mut plane = Vec::with_capacity(count as usize);
    for (a, &n_planes) in planes.iter().enumerate() {
        for byte in (0..n_planes).rev() {
            plane.clear();
            plane.extend(values(a).map(|v| (v >> (8 * byte)) as u8));
            let packed = zstd::bulk::compress(&plane, ZSTD_LEVEL)
                .map_err(|e| bad_input(format!("zstd: {e}")))?;
            let len = u32::try_from(packed.len()).map_err(|_| bad_input("plane too large"))?;
            data.extend_from_slice(&len.to_le_bytes());
            data.extend_from_slice(&packed);
        }
    }
    Ok(EncodedFrame {
        layout,
        count,
        precision,
        data,
    })
}

fn zigzag(v: i64) -> u64 {
    ((v << 1) ^ (v >> 63)) as u64
}

fn unzigzag(v: u64) -> i64 {
    ((v >> 1) as i64) ^ -((v & 1) as i64)
}

/// Decodes the planes into per-axis u64 values, validating every length.
fn decode_planes(data: &[u8], header: &FrameHeader) -> Result<[Vec<u64>; 3]> {
    let n = header.count as usize;
    let mut rest = &data[HEADER_LEN..];
    let mut axes: [Vec<u64>; 3] = Default::default();
    for (a, values) in axes.iter_mut().enumerate() {
        *values = vec![0u64; n];
        for byte in (0..header.planes[a]).rev() {
            let len_bytes: [u8; 4] = rest
                .get(..4)
                .and_then(|b| b.try_into().ok())
                .ok_or_else(|| corrupt("plane length cut short"))?;
            let len = u32::from_le_bytes(len_bytes) as usize;
            let packed = rest
                .get(4..4 + len)
                .ok_or_else(|| corrupt(format!("plane of {len} bytes cut short")))?;
            rest = &rest[4 + len..];
            let plane = zstd::bulk::decompress(packed, n)
                .map_err(|e| corrupt(format!("zstd plane: {e}")))?;
            if plane.len() != n {
                return Err(corrupt(format!(
                    "plane holds {} bytes, expected {n}",
                    plane.len()
                )));
            }
            for (v, &b) in values.iter_mut().zip(&plane) {
                *v |= u64::from(b) << (8 * byte);
            }
        }
    }
    if !rest.is_empty() {
        return Err(corrupt(format!("{} trailing bytes", rest.len())));
    }
    Ok(axes)
}

fn interleave(axes: [Vec<i64>; 3], precision: f64) -> Vec<f64> {
    let n = axes[0].len();
    let mut out = Vec::with_capacity(3 * n);
    for i in 0..n {
        for axis in &axes {
            out.push(axis[i] as f64 * precision);
        }
    }
    out
}

/// Decodes a keyframe back to positions (xyz interleaved, particle-id order).
///
/// Returns an error, never panics, on bytes that are not a valid keyframe (a delta frame needs
/// [`decode_delta`]).
pub fn decode_positions(data: &[u8]) -> Result<Vec<f64>> {
    let header = FrameHeader::parse(data)?;
    if header.layout != Layout::Key {
        return Err(corrupt("a delta frame needs its keyframe to decode"));
    }
    let planes = decode_planes(data, &header)?;
    let mut axes: [Vec<i64>; 3] = Default::default();
    for (a, values) in planes.into_iter().enumerate() {
        axes[a] = values
            .into_iter()
            .map(|v| {
                i64::try_from(v)
                    .ok()
                    .and_then(|v| v.checked_add(header.origin[a]))
                    .ok_or_else(|| corrupt("coordinate overflows"))
            })
            .collect::<Result<_>>()?;
    }
    Ok(interleave(axes, header.precision))
}

/// Decodes a delta frame given the decoded positions of its keyframe.
pub fn decode_delta(data: &[u8], keyframe: &[f64]) -> Result<Vec<f64>> {
    let header = FrameHeader::parse(data)?;
    if header.layout != Layout::Delta {
        return Err(corrupt("not a delta frame"));
    }
    if keyframe.len() != 3 * header.count as usize {
        return Err(corrupt(format!(
            "keyframe has {} values, frame needs {}",
            keyframe.len(),
            3 * header.count as usize
        )));
    }
    let q_ref = quantise(keyframe, header.precision, None).map_err(|e| corrupt(e.to_string()))?;
    let planes = decode_planes(data, &header)?;
    let mut axes: [Vec<i64>; 3] = Default::default();
    for (a, values) in planes.into_iter().enumerate() {
        axes[a] = values
            .into_iter()
            .zip(q_ref.iter().skip(a).step_by(3))
            .map(|(v, &r)| {
                r.checked_add(unzigzag(v))
                    .filter(|q| (*q as f64).abs() <= MAX_QUANTUM)
                    .ok_or_else(|| corrupt("coordinate overflows"))
            })
            .collect::<Result<_>>()?;
    }
    Ok(interleave(axes, header.precision))
}

/// Decodes either layout; `keyframe` is needed (and only used) for delta frames.
pub fn decode(data: &[u8], keyframe: Option<&[f64]>) -> Result<Vec<f64>> {
    match (FrameHeader::parse(data)?.layout, keyframe) {
        (Layout::Key, _) => decode_positions(data),
        (Layout::Delta, Some(key)) => decode_delta(data, key),
        (Layout::Delta, None) => Err(corrupt("a delta frame needs its keyframe to decode")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zigzag_round_trips() {
        for v in [0i64, 1, -1, 2, -2, i64::MAX, i64::MIN, 123_456, -987_654] {
            assert_eq!(unzigzag(zigzag(v)), v);
        }
        assert_eq!(zigzag(-1), 1);
        assert_eq!(zigzag(1), 2);
    }

    #[test]
    fn plane_counts_follow_the_range() {
        // x spans 0..0.255 (one plane), y is constant (no plane), z spans 0..65.535 (two planes).
        let xyz = [0.0, 5.0, 0.0, 0.255, 5.0, 65.535];
        let enc = encode_positions(&xyz, 0.001, None).unwrap();
        let h = FrameHeader::parse(&enc.data).unwrap();
        assert_eq!(h.planes, [1, 0, 2]);
        assert_eq!(h.origin, [0, 5000, 0]);
        assert_eq!(decode_positions(&enc.data).unwrap().len(), 6);
    }

    #[test]
    fn empty_frame() {
        let enc = encode_positions(&[], 0.001, None).unwrap();
        assert_eq!(enc.data.len(), HEADER_LEN);
        assert!(decode_positions(&enc.data).unwrap().is_empty());
    }

    #[test]
    fn rejects_bad_input() {
        assert!(encode_positions(&[0.0, 1.0], 0.001, None).is_err());
        assert!(encode_positions(&[0.0, f64::NAN, 0.0], 0.001, None).is_err());
        assert!(encode_positions(&[0.0, 1.0, 0.0], 0.0, None).is_err());
        assert!(encode_positions(&[0.0, 1.0, 0.0], -1.0, None).is_err());
        assert!(encode_positions(&[1e300, 1.0, 0.0], 0.001, None).is_err());
        assert!(encode_positions(&[0.0, 1.0, 0.0], 0.001, Some((0.0, 0.0))).is_err());
        assert!(encode_delta(&[0.0, 1.0, 0.0], 0.001, None, &[]).is_err());
    }
}
