//! Writes a small synthetic granrot file with every topic, for the Python interop scripts:
//! `cargo run -p granrot-schemas --example write_sample -- out.mcap`.
//!
//! Particles sit on a jittered lattice in the lower half of the cylinder and the whole bed turns
//! rigidly with the wall, which is enough to exercise every message type.

use std::collections::BTreeMap;
use std::f64::consts::PI;

use schemas::{RunMetadata, RunWriter, WriterOptions, pb};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = std::env::args()
        .nth(1)
        .ok_or("usage: write_sample OUT.mcap")?;
    let (length, diameter, omega, dt) = (16.0, 8.0, 0.2, 0.005);
    let steps_per_turn = 2.0 * PI / (omega * dt);
    let mut species = Vec::new();
    let mut diameters = Vec::new();
    let mut base = Vec::new();
    let mut state = 12345u64;
    let mut jitter = move || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    for iy in 0..14 {
        for ix in -3..=3 {
            for iz in -3..=0 {
                let (x, y, z) = (ix as f64, iy as f64 - 7.0 + 0.5, iz as f64);
                if x * x + z * z > 3.2 * 3.2 {
                    continue;
                }
                let big = (ix + iy + iz) % 2 == 0;
                species.push(u32::from(big));
                diameters.push(if big { 1.2 } else { 0.9 } + 0.1 * jitter());
                base.extend([x + 0.1 * jitter(), y + 0.1 * jitter(), z + 0.1 * jitter()]);
            }
        }
    }
    let n = species.len();
    let metadata = RunMetadata {
        name: "custom".into(),
        n_particles: n as u64,
        length,
        diameter,
        periodic: true,
        omega,
        dt,
        big_diameter: 1.3,
        seed: 12345,
        steps_per_turn,
        slice_width: 2.0,
        frame_precision: 0.001,
        granrot_version: env!("CARGO_PKG_VERSION").into(),
        extra: BTreeMap::from([("source".into(), "write_sample".into())]),
    };
    let toml = "# synthetic sample\nlength = 16.0\ndiameter = 8.0\nperiodic = true\n";
    let options = WriterOptions {
        keyframe_interval: 3,
        point_cloud: true,
        ..WriterOptions::default()
    };
    let mut writer = RunWriter::create(&path, options, &metadata, toml)?;
    writer.write_particles(
        0.0,
        &pb::Particles {
            species: species.clone(),
            diameters: diameters.clone(),
        },
    )?;

    let turn_time = 2.0 * PI / omega;
    let positions_at = |turn: f64| -> Vec<f64> {
        let a = 2.0 * PI * turn;
        base.chunks_exact(3)
            .flat_map(|p| {
                [
                    p[0] * a.cos() - p[2] * a.sin(),
                    p[1] + 0.3 * turn,
                    p[0] * a.sin() + p[2] * a.cos(),
                ]
            })
            .collect()
    };
    let slices = (length / metadata.slice_width) as usize;
    for tenth in 0..=50u64 {
        let turn = tenth as f64 / 10.0;
        let time = turn * turn_time;
        let step = (turn * steps_per_turn).round() as u64;
        let xyz = positions_at(turn);
        let mut small = vec![0.0; slices];
        let mut big = vec![0.0; slices];
        for i in 0..n {
            let y = (xyz[3 * i + 1] + 0.5 * length).rem_euclid(length);
            let k = ((y / metadata.slice_width) as usize).min(slices - 1);
            let v = PI / 6.0 * diameters[i].powi(3);
            if species[i] == 0 {
                small[k] += v
            } else {
                big[k] += v
            }
        }
        writer.write_slices(&pb::SliceConcentrations {
            step,
            time,
            turn,
            y_min: -0.5 * length,
            slice_width: metadata.slice_width,
            small_fraction: small
                .iter()
                .zip(&big)
                .map(|(s, b)| if s + b > 0.0 { s / (s + b) } else { f64::NAN })
                .collect(),
            small_volume: small,
            big_volume: big,
        })?;
        writer.write_diagnostics(&pb::Diagnostics {
            step,
            time,
            turn,
            kinetic_translational: 10.0 + turn,
            kinetic_rotational: 1.0,
            potential: -5.0,
            max_overlap: 0.02,
            mean_overlap: 0.005,
            contacts: 3 * n as u64,
            rebuilds: tenth,
            particle_steps_per_second: 1e6,
            wall_seconds: turn,
            live_lost: 0,
        })?;
        if tenth % 5 == 0 {
            writer.write_frame(step, time, turn, &xyz, metadata.frame_precision)?;
            writer.write_scene(time, &species, &diameters, &xyz, &metadata)?;
            writer.write_point_cloud(time, &species, &xyz)?;
        }
        if tenth % 25 == 0 {
            writer.write_checkpoint(&pb::Checkpoint {
                step,
                time,
                turn,
                positions: xyz.clone(),
                velocities: vec![0.0; 3 * n],
                angular_velocities: vec![0.0; 3 * n],
                accelerations: vec![0.0; 3 * n],
                angular_accelerations: vec![0.0; 3 * n],
                rng_state: vec![1, 2, 3, 4],
                rebuilds: tenth,
                arithmetic: "f64".into(),
                reference_positions: Vec::new(),
            })?;
        }
    }
    writer.finish()?;
    let info = schemas::info::summarize(&path)?;
    print!("{info}");
    Ok(())
}
