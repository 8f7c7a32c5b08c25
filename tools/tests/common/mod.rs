//! Writes small synthetic run files through the real file format, for the binaries' tests
//! and the `synthetic_run` example.

#![allow(dead_code)]

use std::collections::BTreeMap;
use std::f64::consts::TAU;
use std::path::Path;

use model::Rng;
use schemas::{RunMetadata, RunWriter, WriterOptions, pb};
use tools::scene::Species;
use tools::synthetic::SyntheticHistory;

pub const OMEGA: f64 = 0.5;

/// A real drum of 160 grains (L = 12, D = 10, density 0.3): a granrot-sim run of it takes a
/// fraction of a second, for the tests that need a simulated file rather than a synthetic one.
pub const SMALL_DRUM: [&str; 6] = ["--length", "12", "--diameter", "10", "--density", "0.3"];
/// Slope of the synthetic bed's surface, degrees.
pub const BED_ANGLE: f64 = 15.0;

/// Run A in miniature: the slice history of [`SyntheticHistory::eight_to_six`] (8 bands, a
/// small band centred at y = 16 vanishing at `vanish_turn`) and, every `frame_every` turns,
/// a frame of a bed with a plane surface at BED_ANGLE whose top layer follows the band
/// pattern.
pub fn write_run(path: &Path, turns: f64, vanish_turn: f64, frame_every: f64) {
    let history = SyntheticHistory::eight_to_six(turns, vanish_turn);
    let (length, diameter) = (128.0, 16.0);
    let metadata = RunMetadata {
        name: "A".into(),
        n_particles: 0,
        length,
        diameter,
        periodic: true,
        omega: OMEGA,
        dt: 0.005,
        big_diameter: 1.3,
        seed: 1,
        steps_per_turn: TAU / (OMEGA * 0.005),
        slice_width: history.grid.slice_width,
        frame_precision: 0.001,
        granrot_version: "test".into(),
        extra: BTreeMap::new(),
    };
    let (species, diameters, base) = bed(length, diameter);
    let metadata = RunMetadata {
        n_particles: species.len() as u64,
        ..metadata
    };
    let mut w = RunWriter::create(path, WriterOptions::default(), &metadata, "[run]\n").unwrap();
    w.write_particles(
        0.0,
        &pb::Particles {
            species: species
                .iter()
                .map(|s| if *s == Species::Small { 0 } else { 1 })
                .collect(),
            diameters: diameters.clone(),
        },
    )
    .unwrap();
    let steps_per_turn = metadata.steps_per_turn;
    let mut buf = vec![0.0; history.grid.n_slices];
    let mut next_frame = 0.0;
    for k in 0..history.snapshots() {
        let turn = history.fill(k, &mut buf);
        let time = turn * TAU / OMEGA;
        let step = (turn * steps_per_turn).round() as u64;
        w.write_slices(&pb::SliceConcentrations {
            step,
            time,
            turn,
            y_min: history.grid.y_min,
            slice_width: history.grid.slice_width,
            small_fraction: buf.clone(),
            small_volume: vec![],
            big_volume: vec![],
        })
        .unwrap();
        if turn + 1e-9 >= next_frame {
            let mut rng = Rng::new(k as u64);
            let xyz: Vec<f64> = base
                .iter()
                .flat_map(|p| {
                    [
                        p[0] + 0.01 * rng.symmetric(),
                        p[1],
                        p[2] + 0.01 * rng.symmetric(),
                    ]
                })
                .collect();
            w.write_frame(step, time, turn, &xyz, 0.001).unwrap();
            next_frame += frame_every;
        }
    }
    w.finish().unwrap();
}

/// Particles on a jittered lattice below z = -2 + tan(BED_ANGLE) x inside the cylinder;
/// the top layer's species follows the initial band pattern (small over the small bands),
/// the rest is mixed.
fn bed(length: f64, diameter: f64) -> (Vec<Species>, Vec<f64>, Vec<[f64; 3]>) {
    let r = diameter / 2.0;
    let slope = BED_ANGLE.to_radians().tan();
    let small_at = |y: f64| {
        [-56.0, -24.0, 8.0, 40.0]
            .iter()
            .any(|&a| y >= a && y < a + 16.0)
    };
    let mut rng = Rng::new(99);
    let (mut sp, mut dia, mut pos) = (Vec::new(), Vec::new(), Vec::new());
    let a = 1.35;
    let nx = (diameter / a) as i64;
    let ny = (length / a) as i64;
    for ix in 0..nx {
        for iy in 0..ny {
            for iz in 0..nx {
                let x = -r + (ix as f64 + 0.5) * a + 0.1 * rng.symmetric();
                let y = -length / 2.0 + (iy as f64 + 0.5) * a;
                let z = -r + (iz as f64 + 0.5) * a + 0.1 * rng.symmetric();
                let surface = -2.0 + slope * x;
                let top = z > surface - 2.0;
                let s = if top {
                    if small_at(y) {
                        Species::Small
                    } else {
                        Species::Big
                    }
                } else if rng.uniform() < 0.5 {
                    Species::Small
                } else {
                    Species::Big
                };
                let d = if s == Species::Small { 1.0 } else { 1.3 };
                if z + d / 2.0 > surface || x * x + z * z > (r - d / 2.0).powi(2) {
                    continue;
                }
                sp.push(s);
                dia.push(d);
                pos.push([x, y, z]);
            }
        }
    }
    (sp, dia, pos)
}
