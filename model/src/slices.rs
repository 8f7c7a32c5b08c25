//! Axial slice concentrations: the volume of each species in each slice of the cylinder,
//! with every sphere's volume split between slices by the exact sphere-slab overlap.
//!
//! The relative concentration of a slice is its small-particle volume over its total
//! particle volume (DESIGN §4); the paper's space-time plots show it against time.

use crate::init::BIG;
use std::f64::consts::PI;

/// Per-slice volumes of one snapshot.
#[derive(Clone, Debug, PartialEq)]
pub struct SliceVolumes {
    pub y_min: f64,
    pub slice_width: f64,
    pub small_volume: Vec<f64>,
    pub big_volume: Vec<f64>,
}

impl SliceVolumes {
    /// Small volume over total volume per slice; NaN where a slice holds no particle.
    pub fn small_fraction(&self) -> Vec<f64> {
        self.small_volume
            .iter()
            .zip(&self.big_volume)
            .map(|(&s, &b)| if s + b > 0.0 { s / (s + b) } else { f64::NAN })
            .collect()
    }
}

/// Volume of the part of a sphere of radius `r` centred at 0 that lies in `[a, b]`.
pub fn sphere_slab_volume(r: f64, a: f64, b: f64) -> f64 {
    let lo = a.max(-r);
    let hi = b.min(r);
    if hi <= lo {
        return 0.0;
    }
    let prim = |u: f64| r * r * u - u * u * u / 3.0;
    PI * (prim(hi) - prim(lo))
}

/// The number of slices of (about) `width` that tile a cylinder of `length`.
pub fn slice_count(length: f64, width: f64) -> usize {
    ((length / width).round() as usize).max(1)
}

/// Split every particle's volume between the axial slices of `[-L/2, L/2]`.
/// Periodic runs wrap a sphere that crosses an end into the slices at the other end.
pub fn slice_volumes(
    ys: impl Iterator<Item = f64>,
    species: &[u8],
    diameters: &[f64],
    length: f64,
    width: f64,
    periodic: bool,
) -> SliceVolumes {
    let n = slice_count(length, width);
    let w = length / n as f64;
    let y_min = -0.5 * length;
    let mut small = vec![0.0; n];
    let mut big = vec![0.0; n];
    for ((y, &s), &d) in ys.zip(species).zip(diameters) {
        let r = 0.5 * d;
        let out = if s == BIG { &mut big } else { &mut small };
        let u = (y - y_min) / w;
        let first = ((u - r / w).floor()) as i64;
        let last = ((u + r / w).floor()) as i64;
        for k in first..=last {
            let idx = if periodic {
                k.rem_euclid(n as i64) as usize
            } else if k < 0 || k >= n as i64 {
                continue;
            } else {
                k as usize
            };
            let a = y_min + k as f64 * w - y;
            out[idx] += sphere_slab_volume(r, a, a + w);
        }
    }
    SliceVolumes {
        y_min,
        slice_width: w,
        small_volume: small,
        big_volume: big,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slabs_of_a_sphere_add_up_to_its_volume() {
        let r = 0.65;
        let full = 4.0 / 3.0 * PI * r * r * r;
        assert!((sphere_slab_volume(r, -1.0, 1.0) - full).abs() < 1e-12);
        assert!((sphere_slab_volume(r, 0.0, 1.0) - 0.5 * full).abs() < 1e-12);
        // A cap of height h: π h² (3r − h)/3.
        let h = 0.2;
        assert!(
            (sphere_slab_volume(r, r - h, 5.0) - PI * h * h * (3.0 * r - h) / 3.0).abs() < 1e-12
        );
        assert_eq!(sphere_slab_volume(r, 0.7, 2.0), 0.0);
    }

    #[test]
    fn volumes_are_conserved_and_wrap_periodically() {
        let ys = [-7.9, 0.3, 7.95, 2.5];
        let species = [0, 1, 0, 1];
        let d = [1.0, 1.3, 0.9, 1.2];
        let total: f64 = d.iter().map(|d: &f64| PI * d * d * d / 6.0).sum();
        let p = slice_volumes(ys.iter().copied(), &species, &d, 16.0, 1.0, true);
        let sum: f64 = p.small_volume.iter().chain(&p.big_volume).sum();
        assert!((sum - total).abs() < 1e-12);
        assert_eq!(p.small_volume.len(), 16);
        // The sphere at y = 7.95 (radius 0.45) spills into slice 0 at the other end.
        assert!(p.small_volume[0] > 0.0 && p.small_volume[15] > 0.0);
        let c = slice_volumes(ys.iter().copied(), &species, &d, 16.0, 1.0, false);
        let csum: f64 = c.small_volume.iter().chain(&c.big_volume).sum();
        assert!(csum < total);
        let f = p.small_fraction();
        assert_eq!(f[0], 1.0);
        assert_eq!(f[10], 0.0);
        assert!(f[5].is_nan());
        assert_eq!(f[8], 0.0);
    }
}
