//! Shared fixtures for the integration tests: a small run's metadata, messages and a scratch
//! directory.

#![allow(dead_code)]

use std::collections::BTreeMap;
use std::path::PathBuf;

use schemas::{RunMetadata, pb};

pub const N: usize = 60;
pub const TOML: &str = "name = \"custom\"\nlength = 12.0\n";

/// A fresh directory under the system temp dir, unique per test.
pub fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("granrot-schemas-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

pub fn metadata() -> RunMetadata {
    RunMetadata {
        name: "custom".into(),
        n_particles: N as u64,
        length: 12.0,
        diameter: 6.0,
        periodic: true,
        omega: 0.25,
        dt: 0.005,
        big_diameter: 1.3,
        seed: 42,
        steps_per_turn: 2.0 * std::f64::consts::PI / (0.25 * 0.005),
        slice_width: 1.5,
        frame_precision: 0.001,
        granrot_version: "test".into(),
        extra: BTreeMap::from([("note".into(), "fixture".into())]),
    }
}

/// Deterministic pseudo-random numbers in [0, 1).
pub struct Lcg(pub u64);

impl Lcg {
    pub fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

pub fn particles() -> pb::Particles {
    let mut rng = Lcg(7);
    pb::Particles {
        species: (0..N as u32).map(|i| i % 2).collect(),
        diameters: (0..N)
            .map(|i| if i % 2 == 0 { 0.8 } else { 1.1 } + 0.2 * rng.next())
            .collect(),
    }
}

/// Positions of frame `k`: random in the box, some y beyond the periodic ends.
pub fn positions(k: u64) -> Vec<f64> {
    let mut rng = Lcg(1000 + k);
    (0..N)
        .flat_map(|_| {
            [
                6.0 * rng.next() - 3.0,
                14.0 * rng.next() - 7.0,
                3.0 * rng.next() - 3.0,
            ]
        })
        .collect()
}

pub fn slices(k: u64) -> pb::SliceConcentrations {
    let t = k as f64;
    pb::SliceConcentrations {
        step: 10 * k,
        time: t,
        turn: t * 0.25 / (2.0 * std::f64::consts::PI),
        y_min: -6.0,
        slice_width: 1.5,
        small_fraction: vec![0.5, f64::NAN, 0.25 + 0.01 * t],
        small_volume: vec![1.0, 0.0, 0.5],
        big_volume: vec![1.0, 0.0, 1.5],
    }
}

pub fn diagnostics(k: u64) -> pb::Diagnostics {
    let t = k as f64;
    pb::Diagnostics {
        step: 10 * k,
        time: t,
        turn: t / 25.0,
        kinetic_translational: 1.5 * t,
        kinetic_rotational: 0.5,
        potential: -2.0,
        max_overlap: 0.01,
        mean_overlap: 0.002,
        contacts: 100 + k,
        rebuilds: k,
        particle_steps_per_second: 1.0e6,
        wall_seconds: 0.1 * t,
        live_lost: 0,
    }
}

pub fn checkpoint(k: u64) -> pb::Checkpoint {
    let p = positions(k);
    pb::Checkpoint {
        step: 10 * k,
        time: k as f64,
        turn: k as f64 / 25.0,
        velocities: p.iter().map(|v| v * 0.5).collect(),
        angular_velocities: p.iter().map(|v| v * 0.25).collect(),
        accelerations: p.iter().map(|v| -v).collect(),
        angular_accelerations: vec![0.0; 3 * N],
        positions: p,
        rng_state: vec![k, u64::MAX, 3, 4],
        rebuilds: k,
        arithmetic: "f64".into(),
        reference_positions: Vec::new(),
    }
}

/// Largest distance between a decoded coordinate and the original, y taken modulo the periodic
/// length `period` when given.
pub fn max_error(original: &[f64], decoded: &[f64], period: Option<f64>) -> f64 {
    assert_eq!(original.len(), decoded.len());
    original
        .iter()
        .zip(decoded)
        .enumerate()
        .map(|(k, (a, b))| match period {
            Some(l) if k % 3 == 1 => {
                let d = (a - b).rem_euclid(l);
                d.min(l - d)
            }
            _ => (a - b).abs(),
        })
        .fold(0.0, f64::max)
}
