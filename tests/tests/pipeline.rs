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
