//! granrot-export on a real run, checked by the readers of the target programs
//! (examples/export/verify.py: OVITO, ASE, MDAnalysis, VTK, numpy) against the run file decoded by the
//! Python port of the frame codec. The run comes from granrot-sim when it is built in the
//! same profile (as in CI), else from a synthetic run written through the file format.
//!
//! Needs examples/requirements.txt and examples/export/requirements.txt installed. Under CI
//! (CI set) OVITO and MDAnalysis must work; elsewhere a reader that cannot run is skipped with its reason
//! printed.

use crate::common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("workspace root")
        .to_path_buf()
}

/// `target/<profile>/`, from the test executable's path (`.../deps/export-hash`).
fn profile_dir() -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    exe.parent().and_then(Path::parent).unwrap().to_path_buf()
}

fn dir() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
            .join(format!("granrot-export-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d
    })
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn ok(out: &Output, what: &str) -> String {
    assert!(
        out.status.success(),
        "{what} failed:\n{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// A small run file: made by granrot-sim if it is built, else synthetic.
fn make_run(name: &str, capped: bool) -> PathBuf {
    let p = dir().join(format!("{name}.mcap"));
    let sim = profile_dir().join("granrot-sim");
    if sim.exists() {
        let mut args = common::SMALL_DRUM.to_vec();
        args.extend([
            "--turns",
            "0.3",
            "--frame-every",
            "0.1",
            "--threads",
            "2",
            "-q",
            "-o",
            s(&p),
        ]);
        if capped {
            args.extend(["--ends", "capped"]);
        }
        ok(
            &Command::new(&sim).args(&args).output().unwrap(),
            "granrot-sim",
        );
    }
    if !p.exists() {
        // Not built in this profile, or a stale build from before recording existed.
        eprintln!(
            "{} made no run file: exporting a synthetic run instead",
            sim.display()
        );
        common::write_run(&p, 3.0, 2.0, 1.0);
    }
    p
}

/// Whether the run was made by granrot-sim (then capped runs are capped).
fn simulated(run: &Path) -> bool {
    let out = Command::new(env!("CARGO_BIN_EXE_granrot-info"))
        .args([s(run), "--json"])
        .output()
        .unwrap();
    let v: serde_json::Value = serde_json::from_str(&ok(&out, "granrot-info")).unwrap();
    v["metadata"]["granrot_version"] != "test"
}

fn periodic_run() -> &'static Path {
    static RUN: OnceLock<PathBuf> = OnceLock::new();
    RUN.get_or_init(|| make_run("periodic", false))
}

fn export(run: &Path, args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_granrot-export"))
        .arg(run)
        .args(args)
        .output()
        .unwrap();
    ok(&out, &format!("granrot-export {args:?}"))
}

fn in_ci() -> bool {
    std::env::var_os("CI").is_some_and(|v| !v.is_empty() && v != "false")
}

/// Runs verify.py; returns its output after asserting success, with any SKIP line echoed.
fn verify(run: &Path, args: &[&str]) -> String {
    let mut cmd = Command::new("python3");
    cmd.arg(root().join("examples/export/verify.py"))
        .arg(run)
        .args(args);
    if in_ci() {
        cmd.args(["--require", "ovito", "--require", "mdanalysis"]);
    }
    let out = ok(
        &cmd.output().unwrap(),
        "verify.py (install examples/export/requirements.txt)",
    );
    for line in out.lines().filter(|l| l.starts_with("SKIP")) {
        eprintln!("verify.py: {line}");
    }
    assert!(out.contains(" 0 failed"), "{out}");
    out
}

#[test]
fn all_four_formats_load_in_the_stock_readers() {
    let run = periodic_run();
    let d = dir().join("all");
    std::fs::create_dir_all(&d).unwrap();
    let (xyz, dump, vtk, npz) = (
        d.join("run.xyz"),
        d.join("run.dump"),
        d.join("vtk"),
        d.join("run.npz"),
    );
    export(run, &["--to", "xyz", "-o", s(&xyz)]);
    export(run, &["--to", "lammps-dump", "-o", s(&dump)]);
    export(run, &["--to", "vtk", "-o", s(&vtk)]);
    let summary: serde_json::Value =
        serde_json::from_str(&export(run, &["--to", "npz", "-o", s(&npz), "--json"])).unwrap();
    let info = d.join("info.json");
    let out = Command::new(env!("CARGO_BIN_EXE_granrot-info"))
        .args([s(run), "--json"])
        .output()
        .unwrap();
    std::fs::write(&info, ok(&out, "granrot-info")).unwrap();
    let frames = summary["summary"]["frames"].as_u64().unwrap();
    assert!(frames >= 3, "{summary}");
    let out = verify(
        run,
        &[
            "--xyz",
            s(&xyz),
            "--dump",
            s(&dump),
            "--pvd",
            s(&vtk.join("run.pvd")),
            "--npz",
            s(&npz),
            "--info",
            s(&info),
        ],
    );
    for check in [
        "ase xyz",
        "mdanalysis xyz",
        "mdanalysis lammps-dump",
        "vtk pvd/vtp",
        "numpy npz",
    ] {
        assert!(out.contains(&format!("PASS {check}")), "{out}");
    }
    // One .vtp per frame next to the collection.
    assert_eq!(
        std::fs::read_dir(&vtk).unwrap().count() as u64,
        frames + 1,
        "files in {}",
        vtk.display()
    );
}

#[test]
fn frame_and_species_selection_is_what_the_readers_see() {
    let run = periodic_run();
    let d = dir().join("selected");
    std::fs::create_dir_all(&d).unwrap();
    let sel = ["--from", "0.1", "--every", "2", "--species", "small"];
    let (xyz, dump, vtk, npz) = (
        d.join("run.xyz"),
        d.join("run.dump"),
        d.join("vtk"),
        d.join("run.npz"),
    );
    for (format, out) in [
        ("xyz", &xyz),
        ("lammps-dump", &dump),
        ("vtk", &vtk),
        ("npz", &npz),
    ] {
        let mut args = vec!["--to", format, "-o", s(out)];
        args.extend(sel);
        export(run, &args);
    }
    let pvd = vtk.join("run.pvd");
    let mut args = vec![
        "--xyz",
        s(&xyz),
        "--dump",
        s(&dump),
        "--pvd",
        s(&pvd),
        "--npz",
        s(&npz),
    ];
    args.extend(sel);
    let out = verify(run, &args);
    assert!(out.contains("PASS numpy npz"), "{out}");
    // The same files checked against the unfiltered selection must fail: verify can tell.
    let out = Command::new("python3")
        .arg(root().join("examples/export/verify.py"))
        .args([s(run), "--npz", s(&npz)])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stdout).contains("FAIL numpy npz"));
}

#[test]
fn capped_runs_have_fixed_boundaries() {
    let run = make_run("capped", true);
    let d = dir().join("capped");
    std::fs::create_dir_all(&d).unwrap();
    let (xyz, dump) = (d.join("run.xyz"), d.join("run.dump"));
    export(&run, &["--to", "xyz", "-o", s(&xyz)]);
    export(&run, &["--to", "lammps-dump", "-o", s(&dump)]);
    let text = std::fs::read_to_string(&dump).unwrap();
    // The synthetic fallback is periodic; granrot-sim's run is capped.
    if simulated(&run) {
        assert!(text.contains("ITEM: BOX BOUNDS ff ff ff\n"), "{text:.400}");
        assert!(
            std::fs::read_to_string(&xyz)
                .unwrap()
                .contains("pbc=\"F F F\"")
        );
    }
    verify(&run, &["--xyz", s(&xyz), "--dump", s(&dump)]);
}

#[test]
fn ovito_renders_an_exported_frame_headless() {
    let run = periodic_run();
    let d = dir().join("render");
    std::fs::create_dir_all(&d).unwrap();
    let xyz = d.join("run.xyz");
    export(run, &["--to", "xyz", "-o", s(&xyz)]);
    let png = d.join("frame.png");
    let out = Command::new("python3")
        .arg(root().join("examples/export/ovito_render.py"))
        .args([s(&xyz), s(&png), "--size", "320", "160"])
        .output()
        .unwrap();
    if !out.status.success() {
        let err = String::from_utf8_lossy(&out.stderr);
        let reason = err
            .lines()
            .rev()
            .find(|l| !l.trim().is_empty())
            .unwrap_or("no message");
        assert!(!in_ci(), "OVITO cannot render here (CI requires it): {err}");
        eprintln!("SKIP ovito_render.py: OVITO cannot render here: {reason}");
        return;
    }
    let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&png).unwrap()));
    let mut reader = dec.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!((info.width, info.height), (320, 160));
    buf.truncate(info.buffer_size());
    let channels = info.color_type.samples();
    // Particles were drawn: a good share of the pixels is not the white background.
    let drawn = buf
        .chunks(channels)
        .filter(|p| p[..3].iter().any(|&c| c < 200))
        .count();
    let total = (info.width * info.height) as usize;
    assert!(drawn * 50 > total, "{drawn} of {total} pixels drawn");
}

#[test]
fn bad_requests_fail_with_one_line() {
    let run = periodic_run();
    for args in [
        vec!["--to", "xyz", "-o", "/nonexistent-dir/x.xyz"],
        vec!["--to", "xyz", "-o", "x.xyz", "--every", "0"],
        vec!["--to", "xyz", "-o", "x.xyz", "--from", "1e6"],
    ] {
        let out = Command::new(env!("CARGO_BIN_EXE_granrot-export"))
            .arg(run)
            .args(&args)
            .current_dir(dir())
            .output()
            .unwrap();
        assert!(!out.status.success(), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(err.starts_with("granrot-export: "), "{err}");
    }
    // Nothing was left behind by the refused exports.
    assert!(!dir().join("x.xyz").exists());
}

/// granrot-export with its standard output as the test's pipe (never the system's
/// /dev/stdout): what it writes there, its standard error and its exit status.
fn export_to_pipe(run: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_granrot-export"))
        .arg(run)
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn standard_output_takes_every_single_file_format() {
    let run = periodic_run();
    let d = dir().join("stdout");
    std::fs::create_dir_all(&d).unwrap();
    for (format, name) in [
        ("xyz", "run.xyz"),
        ("lammps-dump", "run.dump"),
        ("npz", "run.npz"),
    ] {
        let file = d.join(name);
        export(run, &["--to", format, "-o", s(&file)]);
        let want = std::fs::read(&file).unwrap();
        let outputs: &[&str] = if format == "npz" {
            &["/dev/stdout", "-"]
        } else {
            &["-", "/dev/stdout"]
        };
        for out in outputs {
            let got = export_to_pipe(run, &["--to", format, "-o", out, "--json"]);
            let err = String::from_utf8_lossy(&got.stderr);
            assert!(got.status.success(), "{format} -o {out}: {err}");
            assert!(
                got.stdout == want,
                "{format} -o {out}: {} bytes on stdout, the file has {}",
                got.stdout.len(),
                want.len()
            );
            // The summary went to standard error, with the size that went through the pipe.
            let v: serde_json::Value = serde_json::from_str(&err).unwrap();
            assert_eq!(v["summary"]["bytes"], want.len() as u64, "{err}");
        }
    }
    // What came through the pipe loads in the readers like the file.
    let piped = d.join("piped.dump");
    let out = export_to_pipe(run, &["--to", "lammps-dump", "-o", "-"]);
    std::fs::write(&piped, &out.stdout).unwrap();
    verify(run, &["--dump", s(&piped)]);
    // A failed export sends nothing; vtk (a folder) is refused; no file named "-" appears.
    let out = export_to_pipe(
        run,
        &[
            "--to", "npz", "-o", "-", "--from", "0.25", "--until", "0.26",
        ],
    );
    assert!(!out.status.success());
    assert!(out.stdout.is_empty(), "{} bytes sent", out.stdout.len());
    let out = Command::new(env!("CARGO_BIN_EXE_granrot-export"))
        .arg(run)
        .args(["--to", "vtk", "-o", "-"])
        .current_dir(&d)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(!d.join("-").exists());
}
