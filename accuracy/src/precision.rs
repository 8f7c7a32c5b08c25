//! The frame `precision` knob: frames are stored quantised ([`schemas::codec`]), so what the
//! analyses compute from them differs from what the exact positions give. For each
//! precision, the study encodes and decodes exact frames with the recorder's codec and
//! compares the axial slice concentrations ([`model::slices`], width 1), the band counts
//! ([`tools::bands`], default parameters) and the surface slope ([`tools::profile`])
//! computed from the decoded positions with those from the exact ones. The cost is the
//! size of a keyframe in bytes per particle (the writer stores deltas between keyframes,
//! smaller still) and the time to encode it.

use crate::error::Result;
use crate::observe::tool_species;
use model::RunConfig;
use model::slices;
use serde::{Deserialize, Serialize};
use std::time::Instant;
use tools::bands::{BandParams, detect_bands};
use tools::profile::{ProfileParams, SurfaceAccumulator};
use tools::scene::{AxialGrid, Container, FrameView};

/// What one precision changes.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PrecisionRow {
    #[serde(deserialize_with = "crate::json::nan_if_null")]
    pub precision: f64,
    #[serde(deserialize_with = "crate::json::nan_if_null")]
    pub bytes_per_particle: f64,
    #[serde(deserialize_with = "crate::json::nan_if_null")]
    pub encode_ns_per_particle: f64,
    /// Largest coordinate error after decoding.
    #[serde(deserialize_with = "crate::json::nan_if_null")]
    pub max_position_error: f64,
    /// Largest change of a slice's small-particle fraction over all frames and slices.
    #[serde(deserialize_with = "crate::json::nan_if_null")]
    pub max_concentration_change: f64,
    #[serde(deserialize_with = "crate::json::nan_if_null")]
    pub rms_concentration_change: f64,
    /// Frames whose band count differs from the exact frame's.
    pub band_count_mismatches: usize,
    pub frames: usize,
    /// Change of the surface slope angle (degrees) averaged over the frames.
    #[serde(deserialize_with = "crate::json::nan_if_null")]
    pub slope_change_deg: f64,
}

fn fractions(cfg: &RunConfig, species: &[u8], diameters: &[f64], pos: &[[f64; 3]]) -> Vec<f64> {
    slices::slice_volumes(
        pos.iter().map(|p| p[1]),
        species,
        diameters,
        cfg.length,
        1.0,
        cfg.periodic(),
    )
    .small_fraction()
}

fn slope(
    cfg: &RunConfig,
    species: &[u8],
    diameters: &[f64],
    frames: &[Vec<[f64; 3]>],
) -> Result<f64> {
    let c = Container::new(cfg.length, cfg.diameter, cfg.periodic())?;
    let mut acc = SurfaceAccumulator::new(c, ProfileParams::default())?;
    let sp = tool_species(species);
    for f in frames {
        acc.add_frame(&FrameView {
            positions: f,
            diameters,
            species: &sp,
        })?;
    }
    Ok(acc.finish().fit_all.map_or(f64::NAN, |f| f.angle_deg))
}

/// Compare analyses of `frames` (exact positions of a run of `cfg`) with those of the same
/// frames stored at each of `precisions`.
pub fn study(
    cfg: &RunConfig,
    species: &[u8],
    diameters: &[f64],
    frames: &[Vec<[f64; 3]>],
    precisions: &[f64],
) -> Result<Vec<PrecisionRow>> {
    let grid = slice_grid(cfg)?;
    let params = BandParams::default();
    let periodic_y = cfg.periodic().then_some((-0.5 * cfg.length, cfg.length));
    let exact_slope = slope(cfg, species, diameters, frames)?;
    let mut rows = Vec::new();
    for &p in precisions {
        let (mut bytes, mut ns, mut max_dx, mut max_dc, mut sum_dc2, mut cells) =
            (0usize, 0.0, 0.0f64, 0.0f64, 0.0, 0usize);
        let mut mismatches = 0;
        let mut decoded_frames = Vec::new();
        for f in frames {
            let xyz: Vec<f64> = f.iter().flatten().copied().collect();
            let t = Instant::now();
            let enc = schemas::codec::encode_positions(&xyz, p, periodic_y)?;
            ns += t.elapsed().as_secs_f64() * 1e9;
            bytes += enc.data.len();
            let dec = schemas::codec::decode_positions(&enc.data)?;
            let dec: Vec<[f64; 3]> = dec.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
            for (a, b) in f.iter().zip(&dec) {
                for k in 0..3 {
                    let mut d = (a[k] - b[k]).abs();
                    if k == 1 && cfg.periodic() {
                        d = d.min((d - cfg.length).abs());
                    }
                    max_dx = max_dx.max(d);
                }
            }
            let (ce, cd) = (
                fractions(cfg, species, diameters, f),
                fractions(cfg, species, diameters, &dec),
            );
            for (a, b) in ce.iter().zip(&cd) {
                if a.is_finite() && b.is_finite() {
                    let d = (a - b).abs();
                    max_dc = max_dc.max(d);
                    sum_dc2 += d * d;
                    cells += 1;
                }
            }
            let be = detect_bands(&ce, &grid, &params)?.len();
            let bd = detect_bands(&cd, &grid, &params)?.len();
            if be != bd {
                mismatches += 1;
            }
            decoded_frames.push(dec);
        }
        let np = (frames.len() * species.len()).max(1) as f64;
        rows.push(PrecisionRow {
            precision: p,
            bytes_per_particle: bytes as f64 / np,
            encode_ns_per_particle: ns / np,
            max_position_error: max_dx,
            max_concentration_change: max_dc,
            rms_concentration_change: (sum_dc2 / cells.max(1) as f64).sqrt(),
            band_count_mismatches: mismatches,
            frames: frames.len(),
            slope_change_deg: (slope(cfg, species, diameters, &decoded_frames)? - exact_slope)
                .abs(),
        });
    }
    Ok(rows)
}

/// Band count of one exact frame (the study reports it beside the mismatches).
pub fn band_count(
    cfg: &RunConfig,
    species: &[u8],
    diameters: &[f64],
    frame: &[[f64; 3]],
) -> Result<usize> {
    let grid = slice_grid(cfg)?;
    Ok(detect_bands(
        &fractions(cfg, species, diameters, frame),
        &grid,
        &BandParams::default(),
    )?
    .len())
}

/// The unit-width axial slices of the scene, as the recorder writes them.
fn slice_grid(cfg: &RunConfig) -> Result<AxialGrid> {
    let n_slices = slices::slice_count(cfg.length, 1.0);
    Ok(AxialGrid::new(
        -0.5 * cfg.length,
        cfg.length / n_slices as f64,
        n_slices,
        cfg.periodic(),
    )?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coarser_frames_change_concentrations_more_and_cost_fewer_bytes() {
        let mixed = RunConfig {
            diameter: 10.0,
            length: 12.0,
            ..RunConfig::default()
        };
        let s = model::initial_state(&mixed);
        // Off the lattice (whose sites can fall on the quantisation grid).
        let jittered: Vec<[f64; 3]> = s
            .positions
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let j = 0.3 * (i as f64 * 1.7).sin();
                [p[0] + 0.1 * j, p[1] + j, p[2]]
            })
            .collect();
        let frames = vec![jittered];
        let rows = study(
            &mixed,
            &s.species,
            &s.diameters,
            &frames,
            &[1e-4, 1e-2, 0.1],
        )
        .unwrap();
        assert!(rows[0].max_position_error <= 0.5e-4 + 1e-12);
        assert!(rows[2].max_position_error <= 0.05 + 1e-12);
        assert!(rows[0].max_concentration_change < rows[2].max_concentration_change);
        assert!(rows[0].max_concentration_change < 1e-3);
        assert!(rows[0].bytes_per_particle > rows[2].bytes_per_particle);
        // A segregated start has bands, and 1e-4 keeps their count.
        // (A wider drum: in D = 10 the filling rule places no big grain in a segregated start.)
        let seg = RunConfig {
            init: model::InitialState::Segregated,
            diameter: 16.0,
            length: 24.0,
            ..mixed
        };
        let s = model::initial_state(&seg);
        let frames = vec![s.positions.clone()];
        assert!(band_count(&seg, &s.species, &s.diameters, &frames[0]).unwrap() >= 2);
        let rows = study(&seg, &s.species, &s.diameters, &frames, &[1e-4]).unwrap();
        assert_eq!(rows[0].band_count_mismatches, 0);
    }
}
