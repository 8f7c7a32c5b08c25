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

/// Standard output followed by standard error, for assertions on what a user sees.
pub fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Checks that two run files end in the same state: their last checkpoints agree in step,
/// positions, velocities, spins, accelerations and RNG state. (`rebuilds` is not compared:
/// a resumed engine builds its neighbour list afresh on a schedule of its own, which the
/// trajectory does not depend on, so the counter may differ by one.) Returns what differs.
pub fn same_end(a: &Path, b: &Path) -> Result<(), String> {
    let last = |p: &Path| {
        schemas::RunReader::open(p)
            .map_err(|e| format!("{}: {e}", p.display()))?
            .last_checkpoint()
            .map_err(|e| format!("{}: {e}", p.display()))?
            .ok_or_else(|| format!("{} has no checkpoint", p.display()))
    };
    let (x, y) = (last(a)?, last(b)?);
    let differ: Vec<&str> = [
        ("step", x.step == y.step),
        ("positions", x.positions == y.positions),
        ("velocities", x.velocities == y.velocities),
        (
            "angular_velocities",
            x.angular_velocities == y.angular_velocities,
        ),
        ("accelerations", x.accelerations == y.accelerations),
        (
            "angular_accelerations",
            x.angular_accelerations == y.angular_accelerations,
        ),
        ("rng_state", x.rng_state == y.rng_state),
    ]
    .into_iter()
    .filter(|(_, same)| !same)
    .map(|(k, _)| k)
    .collect();
    if differ.is_empty() {
        Ok(())
    } else {
        Err(format!(
            "the last checkpoints of {} and {} differ in {differ:?}",
            a.display(),
            b.display()
        ))
    }
}

/// Checks that two run files hold the same deterministic content: metadata, run.toml,
/// particles, every frame (decoded positions), slice snapshot and checkpoint, and the
/// diagnostics but for their wall-clock fields (`wall_seconds`, `particle_steps_per_second`),
/// which differ between any two runs, and what live viewers lost (`live_lost`). Returns what differs first.
pub fn same_run(a: &Path, b: &Path) -> Result<(), String> {
    use schemas::RunReader;
    let open = |p: &Path| RunReader::open(p).map_err(|e| format!("{}: {e}", p.display()));
    let (ra, rb) = (open(a)?, open(b)?);
    let what = |w: &str| format!("{} and {} differ in {w}", a.display(), b.display());
    if ra.metadata() != rb.metadata() {
        return Err(what("metadata"));
    }
    if ra.run_toml() != rb.run_toml() {
        return Err(what("run.toml"));
    }
    let part = |r: &RunReader| r.particles().map_err(|e| e.to_string());
    if part(&ra)? != part(&rb)? {
        return Err(what("particles"));
    }
    fn all<T>(it: impl Iterator<Item = schemas::Result<T>>) -> Result<Vec<T>, String> {
        it.collect::<Result<Vec<_>, _>>().map_err(|e| e.to_string())
    }
    type Steps = Vec<(u64, Vec<[f64; 3]>)>;
    let frames = |r: &RunReader| -> Result<Steps, String> {
        Ok(all(r.frames())?
            .into_iter()
            .map(|f| (f.step, f.positions))
            .collect())
    };
    if frames(&ra)? != frames(&rb)? {
        return Err(what("frames"));
    }
    if all(ra.slices())? != all(rb.slices())? {
        return Err(what("slices"));
    }
    if all(ra.checkpoints())? != all(rb.checkpoints())? {
        return Err(what("checkpoints"));
    }
    let diags = |r: &RunReader| -> Result<Vec<_>, String> {
        Ok(all(r.diagnostics())?
            .into_iter()
            .map(|mut d| {
                d.wall_seconds = 0.0;
                d.particle_steps_per_second = 0.0;
                d.live_lost = 0;
                d
            })
            .collect())
    };
    if diags(&ra)? != diags(&rb)? {
        return Err(what("diagnostics (wall-clock fields aside)"));
    }
    Ok(())
}

/// Writes a copy of examples/sweep/tiny.toml (4 runs of a 10 x 12 drum) with `turns` into
/// `dir` and returns its path.
pub fn tiny_sweep(dir: &Path, turns: f64) -> PathBuf {
    let text = std::fs::read_to_string(root().join("examples/sweep/tiny.toml"))
        .expect("examples/sweep/tiny.toml");
    let text = text.replace("turns = 0.2", &format!("turns = {turns}"));
    let p = dir.join("tiny.toml");
    std::fs::write(&p, text).expect("write the sweep description");
    p
}
