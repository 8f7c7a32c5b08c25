//! Run files written with `schemas::RunWriter` (keyframes and delta frames, several chunks),
//! read back through [`Run`] and compared with the plain reader.

use std::collections::BTreeMap;
use std::path::PathBuf;

use schemas::{RunMetadata, RunReader, RunWriter, WriterOptions, pb};

use super::*;

const N: usize = 40;

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("granrot-python-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn metadata() -> RunMetadata {
    RunMetadata {
        name: "custom".into(),
        n_particles: N as u64,
        length: 12.0,
        diameter: 6.0,
        periodic: true,
        omega: 0.5,
        dt: 0.005,
        big_diameter: 1.3,
        seed: 1,
        steps_per_turn: 2.0 * std::f64::consts::PI / (0.5 * 0.005),
        slice_width: 1.0,
        frame_precision: 0.001,
        granrot_version: "test".into(),
        extra: BTreeMap::new(),
    }
}

fn positions(k: u64) -> Vec<f64> {
    (0..N)
        .flat_map(|i| {
            let s = (i as f64 + 1.0) * (k as f64 + 1.0);
            [
                (s * 0.37).sin() * 2.5,
                (s * 0.11).cos() * 5.5,
                (s * 0.23).sin() - 1.5,
            ]
        })
        .collect()
}

/// Writes `frames` frames (a keyframe every 3), slices and diagnostics with each, and a
/// checkpoint at the end; small chunks so that the file has many. `finish = false` leaves
/// the file without a summary, as a killed writer does.
fn write(path: &std::path::Path, frames: u64, finish: bool) {
    let options = WriterOptions {
        chunk_size: 4096,
        flush_interval: None,
        keyframe_interval: 3,
        ..WriterOptions::default()
    };
    let meta = metadata();
    let mut w = RunWriter::create(path, options, &meta, "name = \"custom\"\n").unwrap();
    w.write_particles(
        0.0,
        &pb::Particles {
            species: (0..N as u32).map(|i| i % 2).collect(),
            diameters: (0..N).map(|i| 0.9 + 0.01 * i as f64).collect(),
        },
    )
    .unwrap();
    for k in 0..frames {
        let step = 100 * k;
        let time = step as f64 * meta.dt;
        let turn = step as f64 / meta.steps_per_turn;
        w.write_frame(step, time, turn, &positions(k), meta.frame_precision)
            .unwrap();
        w.write_slices(&pb::SliceConcentrations {
            step,
            time,
            turn,
            y_min: -6.0,
            slice_width: 4.0,
            small_fraction: vec![0.5, f64::NAN, 0.1 * k as f64],
            small_volume: vec![1.0, 0.0, k as f64],
            big_volume: vec![1.0, 0.0, 2.0],
        })
        .unwrap();
        w.write_diagnostics(&pb::Diagnostics {
            step,
            time,
            turn,
            kinetic_translational: k as f64,
            contacts: 10 + k,
            ..Default::default()
        })
        .unwrap();
    }
    let p = positions(frames);
    w.write_checkpoint(&pb::Checkpoint {
        step: 100 * frames,
        velocities: p.iter().map(|v| 0.5 * v).collect(),
        positions: p,
        arithmetic: "f64".into(),
        ..Default::default()
    })
    .unwrap();
    if finish {
        w.finish().unwrap();
    } else {
        // Dropped unfinished: the open chunk is flushed, no summary is written.
        drop(w);
    }
}

/// Every frame through the plain reader: (step, flat positions).
fn reference(path: &std::path::Path) -> Vec<(u64, Vec<f64>)> {
    RunReader::open(path)
        .unwrap()
        .frames()
        .map(|f| {
            let f = f.unwrap();
            (f.step, f.positions.as_flattened().to_vec())
        })
        .collect()
}

#[test]
fn frames_one_by_one_and_as_one_array_equal_the_reader_bit_for_bit() {
    let dir = scratch("frames");
    let path = dir.join("run.mcap");
    write(&path, 25, true);
    let want = reference(&path);
    assert_eq!(want.len(), 25);
    let run = Run::open(&path).unwrap();
    assert!(run.is_complete());
    let index = run.frame_index().unwrap();
    assert_eq!(index.entries.len(), 25);
    assert_eq!(index.orphaned, 0);
    // Random access, delta frames included (their keyframe is found by the reader).
    for i in [24, 0, 13, 14, 2] {
        let f = run.frame(i).unwrap();
        assert_eq!(f.step, want[i].0);
        let got: Vec<u64> = f
            .positions
            .as_flattened()
            .iter()
            .map(|v| v.to_bits())
            .collect();
        let exp: Vec<u64> = want[i].1.iter().map(|v| v.to_bits()).collect();
        assert_eq!(got, exp, "frame {i}");
    }
    let (flat, chosen, n) = run.positions(0, usize::MAX, 1).unwrap();
    assert_eq!((chosen.len(), n), (25, N));
    let exp: Vec<f64> = want.iter().flat_map(|(_, p)| p.clone()).collect();
    assert!(
        flat.iter()
            .zip(&exp)
            .all(|(a, b)| a.to_bits() == b.to_bits())
    );
    // A strided range starting on a delta frame.
    let (flat, chosen, _) = run.positions(4, 20, 5).unwrap();
    assert_eq!(chosen, vec![4, 9, 14, 19]);
    for (j, &k) in chosen.iter().enumerate() {
        assert_eq!(&flat[j * 3 * N..(j + 1) * 3 * N], want[k].1.as_slice());
    }
    // Empty selections and bad requests.
    assert!(run.positions(30, 40, 1).unwrap().0.is_empty());
    assert!(matches!(run.positions(0, 5, 0), Err(Error::Invalid(_))));
    assert!(matches!(
        run.frame(25),
        Err(Error::Index { index: 25, len: 25 })
    ));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_file_without_summary_reads_up_to_its_last_chunk() {
    let dir = scratch("truncated");
    let path = dir.join("run.mcap");
    write(&path, 30, false);
    // Cut inside a chunk well before the end, as a kill in mid-write would.
    let bytes = std::fs::read(&path).unwrap();
    std::fs::write(&path, &bytes[..bytes.len() * 3 / 5]).unwrap();
    let want = reference(&path);
    assert!(!want.is_empty() && want.len() < 30, "{} frames", want.len());
    let run = Run::open(&path).unwrap();
    assert!(!run.is_complete());
    assert!(run.readable_bytes() < run.file_size());
    let (flat, chosen, _) = run.positions(0, usize::MAX, 1).unwrap();
    assert_eq!(chosen.len(), want.len());
    let exp: Vec<f64> = want.iter().flat_map(|(_, p)| p.clone()).collect();
    assert_eq!(flat, exp);
    let last = run.frame(want.len() - 1).unwrap();
    assert_eq!(last.step, want.last().unwrap().0);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn slices_diagnostics_and_checkpoints_as_columns() {
    let dir = scratch("tables");
    let path = dir.join("run.mcap");
    write(&path, 6, true);
    let run = Run::open(&path).unwrap();
    let s = run.slices().unwrap();
    assert_eq!((s.steps.len(), s.n_slices), (6, 3));
    assert_eq!(s.centres(), vec![-4.0, 0.0, 4.0]);
    assert_eq!(s.small_fraction.len(), 18);
    assert!(s.small_fraction[4].is_nan());
    assert_eq!(s.small_volume[3 * 5 + 2], 5.0);
    let d = run.diagnostics().unwrap();
    let col = |name: &str| d.iter().find(|(n, _)| *n == name).unwrap().1.clone();
    assert_eq!(col("contacts"), Column::U64((10..16).collect()));
    assert_eq!(
        col("kinetic_translational"),
        Column::F64((0..6).map(f64::from).collect())
    );
    let c = run.checkpoints().unwrap();
    assert_eq!(c.len(), 1);
    assert_eq!(c[0].velocities.len(), 3 * N);
    assert_eq!(run.particles().unwrap().unwrap().species.len(), N);
    assert_eq!(run.run_toml(), Some("name = \"custom\"\n"));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_files_are_errors() {
    let dir = scratch("bad");
    assert!(matches!(
        Run::open(dir.join("missing.mcap")),
        Err(Error::Schemas(schemas::Error::Io { .. }))
    ));
    std::fs::write(dir.join("text.mcap"), b"not a run file at all").unwrap();
    assert!(matches!(
        Run::open(dir.join("text.mcap")),
        Err(Error::Schemas(schemas::Error::NotMcap { .. }))
    ));
    std::fs::write(dir.join("empty.mcap"), b"").unwrap();
    assert!(Run::open(dir.join("empty.mcap")).is_err());
    std::fs::remove_dir_all(&dir).unwrap();
}
