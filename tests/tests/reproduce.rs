//! granrot-reproduce as a user runs it: a tiny tier, its report, and the skipping of
//! complete runs on a second invocation.

use granrot_e2e::{run, scratch, stderr};

#[test]
fn a_short_tier_writes_its_report_and_skips_complete_runs_when_rerun() {
    let d = scratch("reproduce");
    let data = d.join("data");
    let report = d.join("docs/REPRODUCTION.md");
    let images = d.join("docs/repro");
    let args = [
        "--runs",
        "A,W",
        "--turns",
        "0.2",
        "--threads",
        "2",
        "-q",
        "-o",
        data.to_str().unwrap(),
        "--report",
        report.to_str().unwrap(),
        "--images",
        images.to_str().unwrap(),
    ];
    let o = run("granrot-reproduce", &args);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(&report).unwrap();
    // Both runs are in the table beside the paper's entries, with their pictures linked
    // relative to the report.
    assert!(text.contains("| A | γ_bw > γ_sw"), "{text}");
    assert!(text.contains("| 4664 (4664) |"), "{text}");
    assert!(text.contains("| W | γ_bw = γ_sw, γ_bb ≤ γ_ss"), "{text}");
    assert!(text.contains("](repro/A-spacetime.png)"), "{text}");
    assert!(text.contains("2 of 2 runs complete"), "{text}");
    for id in ["A", "W"] {
        let png = std::fs::read(images.join(format!("{id}-spacetime.png"))).unwrap();
        assert_eq!(&png[1..4], b"PNG");
    }
    // A second invocation finds both files complete and does not touch them.
    let stamp = |id: &str| {
        std::fs::metadata(data.join(format!("{id}.mcap")))
            .unwrap()
            .modified()
            .unwrap()
    };
    let before = (stamp("A"), stamp("W"));
    let o = run("granrot-reproduce", &args);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(before, (stamp("A"), stamp("W")));
    // Asked about a longer tier without running it, the report keeps both runs, marked as
    // stopped short, and counts only the particle-steps they simulated.
    let mut longer = args.to_vec();
    longer[3] = "0.5";
    longer.push("--report-only");
    let o = run("granrot-reproduce", &longer);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(&report).unwrap();
    assert!(
        text.contains("0 of 2 runs complete (2 more stopped short of 0.5 turns"),
        "{text}"
    );
    assert!(text.contains("| 0.2 of 0.5, stopped (4300) |"), "{text}");
    assert_eq!(before, (stamp("A"), stamp("W")));
}

#[test]
fn bad_requests_are_refused_in_one_line_and_write_nothing() {
    let d = scratch("reproduce-bad");
    let report = d.join("R.md");
    for bad in [
        &["--runs", "T"][..],
        &["--turns", "-1"][..],
        &["--jobs", "0"][..],
    ] {
        let mut args = bad.to_vec();
        args.extend([
            "-o",
            d.to_str().unwrap(),
            "--report",
            report.to_str().unwrap(),
        ]);
        let o = run("granrot-reproduce", &args);
        assert!(!o.status.success(), "{bad:?} was accepted");
        let err = stderr(&o);
        assert_eq!(err.trim().lines().count(), 1, "{bad:?}: {err}");
        assert!(!report.exists(), "{bad:?} wrote a report");
    }
}

#[test]
fn the_plan_prices_the_full_tier() {
    let o = run("granrot-reproduce", &["--tier", "full", "--plan"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    assert_eq!(
        text.lines().filter(|l| l.starts_with("| ")).count(),
        25,
        "{text}"
    );
    // Table I adds up to about 5.0e12 particle-steps.
    let total: f64 = text
        .lines()
        .find_map(|l| l.strip_prefix("Total "))
        .and_then(|l| l.split_whitespace().next())
        .and_then(|v| v.parse().ok())
        .unwrap();
    assert!((4.5e12..5.5e12).contains(&total), "{total}");
}
