//! The stability guard on the small drum (tests/lib.rs `SMALL_DRUM`: L = 12, D = 10,
//! ρ = 0.3, 160 grains, from the lattice start) as a user meets it in granrot-sim.
//!
//! The accuracy study (`granrot-accuracy`, docs/ACCURACY.md) finds where leapfrog stops
//! being usable; the dt used here, 0.04, is 8x the paper's 0.005 and beyond that limit (the
//! initial fall drives contacts past the guard's bound of 40% overlap within the first tenth
//! of a turn). The paper's dt on the same scene passes the guard for 3 turns.

use granrot_e2e::{SMALL_DRUM, root, run, scratch, stderr};
use schemas::reader::RunReader;

fn sim(args: &[&str]) -> std::process::Output {
    let mut all: Vec<&str> = SMALL_DRUM.to_vec();
    all.extend_from_slice(args);
    run("granrot-sim", &all)
}

#[test]
fn a_dt_beyond_the_limit_is_stopped_by_the_guard_and_its_file_stays_readable() {
    let d = scratch("stability-too-large-dt");
    let f = d.join("run.mcap");
    let o = sim(&[
        "--dt",
        "0.04",
        "--turns",
        "3",
        "--frame-every",
        "0.01",
        "-o",
        f.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let err = stderr(&o);
    let line = err.trim_end();
    assert!(!line.contains('\n'), "more than one line: {line}");
    assert!(
        line.contains("unstable at step")
            && line.contains("overlaps")
            && line.contains("limit 40%")
            && line.contains("reduce dt (now 0.04"),
        "{line}"
    );
    // What was recorded before the failure opens and decodes.
    let r = RunReader::open(&f).unwrap();
    let counts = r.message_counts();
    assert_eq!(counts.get("/granrot/particles").copied(), Some(1));
    let frames: Vec<_> = r.frames().collect::<Result<_, _>>().unwrap();
    assert!(
        frames.len() >= 2,
        "{} frames before the failure",
        frames.len()
    );
    assert!(r.run_toml().is_some_and(|t| t.contains("dt = 0.04")));
    let info = run("granrot-info", &[f.to_str().unwrap()]);
    assert!(info.status.success(), "{}", stderr(&info));
}

#[test]
fn the_papers_dt_passes_the_guard_for_three_turns_on_the_same_scene() {
    let d = scratch("stability-default-dt");
    let f = d.join("run.mcap");
    let o = sim(&["--turns", "3", "-o", f.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let r = RunReader::open(&f).unwrap();
    assert!(r.is_complete());
    let (_, t1) = r.time_range().unwrap();
    // 3 turns of 2π/Ω at Ω = 0.5 are 12π time units.
    assert!(
        (t1 - 12.0 * std::f64::consts::PI).abs() < 0.01,
        "ended at t = {t1}"
    );
    // The guard's bound is never approached: the largest overlap recorded stays far below 40%.
    let worst = r
        .diagnostics()
        .map(|d| d.unwrap().max_overlap)
        .fold(0.0f64, f64::max);
    assert!(worst > 0.0 && worst < 0.2, "largest overlap {worst}");
}

#[test]
fn the_accuracy_study_runs_quick_and_writes_its_table_and_charts() {
    let d = scratch("accuracy-quick");
    let o = run(
        "granrot-accuracy",
        &["--quick", "-q", "-o", d.to_str().unwrap()],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    for f in [
        "results.json",
        "settings.csv",
        "table.md",
        "accuracy-error-vs-cost.png",
        "accuracy-skin.png",
        "accuracy-precision.png",
        "accuracy-stability.png",
        "accuracy-energy.png",
    ] {
        let p = d.join(f);
        assert!(
            p.metadata().is_ok_and(|m| m.len() > 100),
            "{f} missing or empty"
        );
    }
    let v: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("results.json")).unwrap()).unwrap();
    // Leapfrog's energy error with dissipation off scales as dt².
    let p = v["drift_fit"]["exponent"].as_f64().unwrap();
    assert!((1.7..2.3).contains(&p), "drift exponent {p}");
    // A larger skin changes the cost, never the trajectory.
    let rows = v["rows"].as_array().unwrap();
    let skins: Vec<_> = rows
        .iter()
        .filter(|r| r["setting"]["knob"] == "skin")
        .collect();
    assert!(!skins.is_empty());
    assert!(skins.iter().all(|r| r["identical_to_default"] == true));
    // dt = 0.04 is beyond the limit on this scene too.
    let st = v["stability"].as_array().unwrap();
    let far = st.iter().find(|r| r["dt"] == 0.04).unwrap();
    assert_eq!(far["usable"], false);
    let paper = st.iter().find(|r| r["dt"] == 0.005).unwrap();
    assert_eq!(paper["usable"], true);
    // --redraw rewrites the tables and charts from results.json alone, byte for byte.
    let again = scratch("accuracy-redraw");
    let src = d.join("results.json");
    let o = run(
        "granrot-accuracy",
        &[
            "--redraw",
            src.to_str().unwrap(),
            "-q",
            "--figures",
            "png,svg",
            "-o",
            again.to_str().unwrap(),
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    // --figures png,svg adds each chart as SVG beside the same PNG.
    for f in ["accuracy-error-vs-cost.svg", "accuracy-energy.svg"] {
        let svg = std::fs::read(again.join(f)).unwrap();
        assert!(svg.starts_with(b"<svg"), "{f} is not an SVG");
    }
    for f in [
        "results.json",
        "settings.csv",
        "table.md",
        "accuracy-energy.png",
    ] {
        assert!(
            std::fs::read(d.join(f)).unwrap() == std::fs::read(again.join(f)).unwrap(),
            "{f} differs after --redraw"
        );
    }
    // A file that is not a study's results: one line, non-zero exit, nothing written.
    let bad = scratch("accuracy-redraw-bad");
    let junk = bad.join("junk.json");
    std::fs::write(&junk, b"{\"rows\": 3}").unwrap();
    let out = bad.join("out");
    let o = run(
        "granrot-accuracy",
        &[
            "--redraw",
            junk.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
        ],
    );
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(e.contains("junk.json") && e.lines().count() == 1, "{e}");
    assert!(!out.exists());
}

/// docs/ACCURACY.md's 5-turn study is drawn from the committed results.json: redrawing it
/// gives the committed table.md and settings.csv byte for byte, and the page quotes that
/// table verbatim, so the page cannot drift from the numbers it claims.
#[test]
fn the_committed_accuracy_study_redraws_to_the_tables_on_its_page() {
    let root = root();
    let study = root.join("docs/accuracy-study");
    let again = scratch("accuracy-committed-redraw");
    let o = run(
        "granrot-accuracy",
        &[
            "--redraw",
            study.join("results.json").to_str().unwrap(),
            "-q",
            "--figures",
            "svg",
            "-o",
            again.to_str().unwrap(),
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    for f in ["table.md", "settings.csv"] {
        assert!(
            std::fs::read(study.join(f)).unwrap() == std::fs::read(again.join(f)).unwrap(),
            "docs/accuracy-study/{f} is not what its results.json redraws to"
        );
    }
    let table = std::fs::read_to_string(study.join("table.md")).unwrap();
    let page = std::fs::read_to_string(root.join("docs/ACCURACY.md")).unwrap();
    assert!(
        page.contains(table.trim_end()),
        "docs/ACCURACY.md does not quote docs/accuracy-study/table.md verbatim"
    );
}
