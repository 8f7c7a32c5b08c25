//! `granrot-info --diagnostics` and `--diagnostics-csv` on a real run of granrot-sim: one
//! row per diagnostics message, aligned columns with units, CSV values equal to the file's
//! to the bit. Skipped (with a note) when granrot-sim is not built in this profile.

use crate::common;

use std::path::{Path, PathBuf};
use std::process::Command;

use schemas::RunReader;

fn profile_dir() -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    exe.parent().and_then(Path::parent).unwrap().to_path_buf()
}

fn info(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_granrot-info"))
        .args(args)
        .output()
        .unwrap()
}

/// A 0.5-turn run of 160 grains with diagnostics every 0.05 turn, or None without the sim.
fn small_run() -> Option<PathBuf> {
    let sim = profile_dir().join("granrot-sim");
    if !sim.exists() {
        eprintln!("SKIP: {} is not built in this profile", sim.display());
        return None;
    }
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("granrot-thermo-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("run.mcap");
    let out = Command::new(sim)
        .args(common::SMALL_DRUM)
        .args([
            "--turns",
            "0.5",
            "--diag-every",
            "0.05",
            "--threads",
            "1",
            "-q",
            "-o",
        ])
        .arg(&p)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    Some(p)
}

#[test]
fn thermo_table_and_csv_of_a_real_run() {
    let Some(run) = small_run() else { return };
    let path = run.to_str().unwrap();
    let want: Vec<_> = RunReader::open(&run)
        .unwrap()
        .diagnostics()
        .map(Result::unwrap)
        .collect();
    assert!(want.len() >= 10, "{} diagnostics", want.len());

    let out = info(&[path, "--diagnostics"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let table = String::from_utf8(out.stdout).unwrap();
    let lines: Vec<&str> = table.lines().collect();
    assert!(lines[0].starts_with("# units:"), "{table}");
    assert_eq!(lines.len(), 3 + want.len(), "{table}");
    let names: Vec<&str> = lines[1].split_whitespace().collect();
    assert_eq!(&names[..4], ["Step", "Turn", "Time", "KinTrans"]);
    assert!(lines[2].contains("[E]") && lines[2].contains("[d]"));
    assert!(
        lines[1..].iter().all(|l| l.len() == lines[1].len()),
        "{table}"
    );
    for (d, line) in want.iter().zip(&lines[3..]) {
        let f: Vec<&str> = line.split_whitespace().collect();
        assert_eq!(f.len(), names.len());
        assert_eq!(f[0].parse::<u64>().unwrap(), d.step);
        let ke: f64 = f[3].parse().unwrap();
        assert!((ke - d.kinetic_translational).abs() <= 1e-7 * d.kinetic_translational.abs());
        assert_eq!(f[9].parse::<u64>().unwrap(), d.contacts);
    }

    let out = info(&[path, "--diagnostics-csv"]);
    assert!(out.status.success());
    let csv = String::from_utf8(out.stdout).unwrap();
    let mut rows = csv.lines();
    let header: Vec<&str> = rows.next().unwrap().split(',').collect();
    assert_eq!(header[2], "time [t]");
    let bits = |s: &str| s.parse::<f64>().unwrap().to_bits();
    let mut n = 0;
    for (d, line) in want.iter().zip(rows) {
        let f: Vec<&str> = line.split(',').collect();
        assert_eq!(f.len(), header.len());
        assert_eq!(bits(f[2]), d.time.to_bits());
        assert_eq!(bits(f[5]), d.potential.to_bits());
        assert_eq!(bits(f[7]), d.max_overlap.to_bits());
        assert_eq!(f[10].parse::<u64>().unwrap(), d.rebuilds);
        n += 1;
    }
    assert_eq!(n, want.len());

    // The table and JSON are alternatives: asking for both is refused (exit 2).
    let out = info(&[path, "--diagnostics", "--json"]);
    assert_eq!(out.status.code(), Some(2));
}
