//! Helpers for the end-to-end tests in `tests/tests/`: locate the workspace's built
//! binaries and give each test its own scratch folder.
//!
//! The binaries must be built first, in the same profile as the tests
//! (`cargo build --release --workspace --bins`; the README's test command does it).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// `target/<profile>/`, found from the running test executable (`.../deps/test-hash`).
fn profile_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    exe.parent()
        .and_then(Path::parent)
        .expect("target/<profile>/deps layout")
        .to_path_buf()
}

/// Path of a workspace binary; panics with the command to build it if it is missing.
pub fn bin(name: &str) -> PathBuf {
    let p = profile_dir().join(name);
    assert!(
        p.exists(),
        "{} is not built; run `cargo build --release --workspace --bins` (same profile as the tests) first",
        p.display()
    );
    p
}

/// Run a workspace binary with arguments and return its output.
pub fn run(name: &str, args: &[&str]) -> Output {
    Command::new(bin(name))
        .args(args)
        .output()
        .expect("spawn binary")
}

/// A fresh, empty scratch folder for one test.
pub fn scratch(test: &str) -> PathBuf {
    let d = profile_dir().join("e2e-scratch").join(test);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("create scratch folder");
    d
}

/// The workspace root.
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("workspace root")
        .to_path_buf()
}

/// Arguments of a small, fast drum (a few hundred grains) for the tests.
pub const SMALL_DRUM: &[&str] = &[
    "--length",
    "12",
    "--diameter",
    "10",
    "--density",
    "0.3",
    "--threads",
    "2",
    "-q",
];

pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}
