//! The `/particles` point cloud: every grain as one 13-byte point of a `foxglove.PointCloud`
//! (f32 x, y, z, then a u8 species), written on the frame schedule when a run asks for it so
//! that Foxglove's 3D panel plays a file back frame by frame; [`points`] reads one back.
//!
//! 13 B per grain is what the 3D panel needs and no more: it draws points of a fixed
//! on-screen size coloured by a field, so diameters (in `/granrot/particles`, and in the
//! sphere `/scene` kept for stills) are not repeated per frame. f32 resolves positions to
//! ~4e-6 on a drum of length 128, finer than any frame precision the simulator accepts.

use fg::packed_element_field::NumericType;
use foxglove::messages as fg;

use crate::{Error, Result, time_to_ns, topics};

/// Bytes per point: three f32 coordinates and a u8 species.
pub const STRIDE: usize = 13;

/// The fields of every point, as `(name, byte offset, type)`.
pub const FIELDS: [(&str, u32, NumericType); 4] = [
    ("x", 0, NumericType::Float32),
    ("y", 4, NumericType::Float32),
    ("z", 8, NumericType::Float32),
    ("species", 12, NumericType::Uint8),
];

pub(crate) fn timestamp(time: f64) -> fg::Timestamp {
    let ns = time_to_ns(time);
    let sec = u32::try_from(ns / 1_000_000_000).unwrap_or(u32::MAX);
    fg::Timestamp::new(sec, (ns % 1_000_000_000) as u32)
}

/// The cloud of `species.len()` particles at `xyz` (interleaved, id order) at `time`; species
/// above 254 are stored as 255. The caller checks that the lengths match.
pub fn point_cloud(time: f64, species: &[u32], xyz: &[f64]) -> fg::PointCloud {
    let mut data = Vec::with_capacity(STRIDE * species.len());
    for (i, &s) in species.iter().enumerate() {
        for c in &xyz[3 * i..3 * i + 3] {
            data.extend_from_slice(&(*c as f32).to_le_bytes());
        }
        data.push(u8::try_from(s).unwrap_or(u8::MAX));
    }
    fg::PointCloud {
        timestamp: Some(timestamp(time)),
        frame_id: topics::FRAME_ID.into(),
        pose: Some(crate::pose::identity()),
        point_stride: STRIDE as u32,
        fields: FIELDS
            .iter()
            .map(|&(name, offset, kind)| fg::PackedElementField {
                name: name.into(),
                offset,
                r#type: kind as i32,
            })
            .collect(),
        data: data.into(),
    }
}

/// Positions and species of a cloud written by [`point_cloud`]; refuses any other layout
/// (stride, fields, a data length that is not a whole number of points).
pub fn points(cloud: &fg::PointCloud) -> Result<(Vec<[f32; 3]>, Vec<u8>)> {
    let bad = |m: String| Error::Input(format!("point cloud: {m}"));
    if cloud.point_stride as usize != STRIDE {
        return Err(bad(format!(
            "stride {}, expected {STRIDE}",
            cloud.point_stride
        )));
    }
    let fields: Vec<_> = cloud
        .fields
        .iter()
        .map(|f| (f.name.as_str(), f.offset, f.r#type))
        .collect();
    let expected: Vec<_> = FIELDS.iter().map(|&(n, o, t)| (n, o, t as i32)).collect();
    if fields != expected {
        return Err(bad(format!("fields {fields:?}, expected {expected:?}")));
    }
    if !cloud.data.len().is_multiple_of(STRIDE) {
        return Err(bad(format!(
            "{} data bytes are not a whole number of {STRIDE}-byte points",
            cloud.data.len()
        )));
    }
    let f32_at = |p: &[u8], k: usize| f32::from_le_bytes(p[k..k + 4].try_into().expect("4 bytes"));
    Ok(cloud
        .data
        .chunks_exact(STRIDE)
        .map(|p| ([f32_at(p, 0), f32_at(p, 4), f32_at(p, 8)], p[12]))
        .unzip())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn points_round_trip_at_f32_precision() {
        let xyz = [1.0, -63.99, 0.25, 1e-3 / 3.0, 63.5, -7.123456789];
        let cloud = point_cloud(2.5, &[0, 1], &xyz);
        assert_eq!(cloud.data.len(), 2 * STRIDE);
        let (p, s) = points(&cloud).unwrap();
        assert_eq!(s, [0, 1]);
        for (i, c) in xyz.iter().enumerate() {
            assert_eq!(p[i / 3][i % 3], *c as f32);
        }
        assert_eq!(cloud.timestamp.unwrap(), fg::Timestamp::new(2, 500_000_000));
    }

    #[test]
    fn another_layout_is_refused() {
        let mut cloud = point_cloud(0.0, &[0], &[0.0; 3]);
        cloud.point_stride = 16;
        assert!(points(&cloud).is_err());
        let mut cloud = point_cloud(0.0, &[0], &[0.0; 3]);
        cloud.fields.swap(0, 1);
        assert!(points(&cloud).is_err());
        let mut cloud = point_cloud(0.0, &[0], &[0.0; 3]);
        cloud.data = cloud.data[..12].to_vec().into();
        assert!(points(&cloud).is_err());
    }
}
