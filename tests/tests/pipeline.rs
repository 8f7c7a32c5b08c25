//! A small real simulation through every analysis tool, as a user would chain them.

use granrot_e2e::{SMALL_DRUM, run, scratch, stderr};

fn is_png(path: &std::path::Path) -> bool {
    std::fs::read(path)
        .map(|b| b.starts_with(b"\x89PNG\r\n\x1a\n"))
        .unwrap_or(false)
}

#[test]
fn a_real_run_goes_through_every_tool() {
    let d = scratch("pipeline");
    let f = d.join("run.mcap");
    let fs = f.to_str().unwrap();
    let mut args: Vec<&str> = SMALL_DRUM.to_vec();
    args.extend_from_slice(&["--turns", "1", "--frame-every", "0.1", "-o", fs]);
    let o = run("granrot-sim", &args);
    assert!(o.status.success(), "{}", stderr(&o));

    let o = run("granrot-info", &[fs]);
    assert!(o.status.success(), "{}", stderr(&o));
    let info = String::from_utf8_lossy(&o.stdout);
    assert!(
        info.contains("complete") && info.contains("/granrot/frame"),
        "{info}"
    );

    let st = d.join("st.png");
    let o = run("granrot-spacetime", &[fs, "-o", st.to_str().unwrap()]);
    assert!(o.status.success() && is_png(&st), "{}", stderr(&o));

    let o = run("granrot-bands", &[fs, "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("bands --json is JSON");
    assert!(v.is_object());

    let ov = d.join("events.png");
    let o = run("granrot-merges", &[fs, "--overlay", ov.to_str().unwrap()]);
    assert!(o.status.success() && is_png(&ov), "{}", stderr(&o));

    let pr = d.join("profile.png");
    let o = run("granrot-profile", &[fs, "-o", pr.to_str().unwrap()]);
    assert!(o.status.success() && is_png(&pr), "{}", stderr(&o));
    // The drum turns so that the surface rises towards +x: a positive slope for all grains.
    let o = run("granrot-profile", &[fs, "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("profile --json is JSON");
    let angle = v["profile"]["fit_all"]["angle_deg"]
        .as_f64()
        .expect("fitted angle");
    assert!(
        angle > 3.0,
        "surface should rise towards the rising wall, got {angle} degrees"
    );

    for view in ["above", "below", "oblique"] {
        let img = d.join(format!("{view}.png"));
        let o = run(
            "granrot-render",
            &[
                fs,
                "--turn",
                "1",
                "--view",
                view,
                "-o",
                img.to_str().unwrap(),
            ],
        );
        assert!(o.status.success() && is_png(&img), "{view}: {}", stderr(&o));
    }
}

/// `--keyframe-every` stores frames as differences to a keyframe: the file is smaller and
/// every frame reads back exactly as the keyframe-only file's (both are the same quantised
/// positions), through the export that any user reads them with.
#[test]
fn delta_frames_read_back_as_the_keyframes_do() {
    let d = scratch("pipeline-delta");
    let mut xyz = Vec::new();
    let mut sizes = Vec::new();
    for (name, every) in [("key", "1"), ("delta", "4")] {
        let f = d.join(format!("{name}.mcap"));
        let mut args: Vec<&str> = SMALL_DRUM.to_vec();
        args.extend_from_slice(&[
            "--turns",
            "0.2",
            "--frame-every",
            "0.01",
            "--keyframe-every",
            every,
            "-o",
            f.to_str().unwrap(),
        ]);
        let o = run("granrot-sim", &args);
        assert!(o.status.success(), "{}", stderr(&o));
        let o = run(
            "granrot-export",
            &[f.to_str().unwrap(), "--to", "xyz", "-o", "-"],
        );
        assert!(o.status.success(), "{}", stderr(&o));
        xyz.push(o.stdout);
        sizes.push(std::fs::metadata(&f).unwrap().len());
    }
    assert!(xyz[0].len() > 10_000, "too few frames exported");
    assert!(xyz[0] == xyz[1], "delta frames decode to other positions");
    assert!(
        sizes[1] < sizes[0],
        "delta frames made no smaller file: {sizes:?}"
    );
    let bad = d.join("bad.mcap");
    let mut args: Vec<&str> = SMALL_DRUM.to_vec();
    args.extend_from_slice(&["--keyframe-every", "0", "-o", bad.to_str().unwrap()]);
    let o = run("granrot-sim", &args);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(!bad.exists(), "a refused run left a file");
}
