//! granrot-reproduce as a user runs it: a tiny tier, its report, and the skipping of
//! complete runs on a second invocation.

use std::path::PathBuf;

use granrot_e2e::{run, scratch, stderr};

/// A scratch folder laid out as a checkout has it: the run files, the report and its
/// pictures.
struct Suite {
    data: PathBuf,
    report: PathBuf,
    images: PathBuf,
}

impl Suite {
    fn new(name: &str, data: &str, report: &str, images: &str) -> Suite {
        let d = scratch(name);
        Suite {
            data: d.join(data),
            report: d.join(report),
            images: d.join(images),
        }
    }

    /// `args` followed by the suite's folders.
    fn args<'a>(&'a self, args: &[&'a str]) -> Vec<&'a str> {
        let mut v = args.to_vec();
        v.extend([
            "-o",
            self.data.to_str().unwrap(),
            "--report",
            self.report.to_str().unwrap(),
            "--images",
            self.images.to_str().unwrap(),
        ]);
        v
    }

    /// Runs granrot-reproduce with `args` (and the folders), which must succeed, and returns
    /// the report.
    fn go(&self, args: &[&str]) -> String {
        let o = run("granrot-reproduce", &self.args(args));
        assert!(o.status.success(), "{}", stderr(&o));
        std::fs::read_to_string(&self.report).unwrap()
    }
}

#[test]
fn a_short_tier_writes_its_report_and_skips_complete_runs_when_rerun() {
    let suite = Suite::new("reproduce", "data", "docs/REPRODUCTION.md", "docs/repro");
    let (data, report, images) = (&suite.data, &suite.report, &suite.images);
    let args = suite.args(&["--runs", "A,W", "--turns", "0.2", "--threads", "2", "-q"]);
    let o = run("granrot-reproduce", &args);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(report).unwrap();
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
    let text = std::fs::read_to_string(report).unwrap();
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
        &["--dt", "0"][..],
        &["--dt", "fast"][..],
        // --dt kind where no outcome ensemble is.
        &["--dt", "kind", "--ensembles", "/nonexistent", "--plan"][..],
        &["--dt-check", "A"][..],
        // Every Table I run has a long run (and so a dt check); O is not in Table I.
        &["--tier", "long", "--dt-check", "O"][..],
        &["--tier", "long", "--runs", "O"][..],
        &["--turns", "NaN"][..],
        &["--turns", "1e300", "--plan"][..],
        &["--seeds", "1-999,1000-1999", "--plan"][..],
    ] {
        let mut args = bad.to_vec();
        args.extend([
            "-o",
            d.to_str().unwrap(),
            "--report",
            report.to_str().unwrap(),
        ]);
        let o = run("granrot-reproduce", &args);
        // Refused before any work: exit 2, as for every tool.
        assert_eq!(o.status.code(), Some(2), "{bad:?}: {}", stderr(&o));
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

#[test]
fn dt_kind_plans_each_run_at_the_step_its_ensembles_allow_and_says_why() {
    let ensembles = concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/accuracy-outcomes");
    let o = run(
        "granrot-reproduce",
        &[
            "--tier",
            "full",
            "--runs",
            "J,C",
            "--dt",
            "kind",
            "--ensembles",
            ensembles,
            "--plan",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    let dt = |id: &str| -> f64 {
        let row = text
            .lines()
            .find(|l| l.starts_with(&format!("| {id} |")))
            .unwrap();
        row.split('|')
            .map(str::trim)
            .nth(4)
            .unwrap()
            .parse()
            .unwrap()
    };
    // J's ten seeds reject dt 0.01 (docs/ACCURACY.md); C is A's kind, which allows more.
    assert_eq!(dt("J"), 0.005, "{text}");
    assert!(dt("C") > 0.005, "{text}");
    let err = stderr(&o);
    assert!(
        err.contains("J at dt 0.005: J's ensemble accepts no step above the paper's 0.005"),
        "{err}"
    );
    // The cost follows the step: C's particle-steps shrink by the ratio of the steps.
    let at_paper = run(
        "granrot-reproduce",
        &["--tier", "full", "--runs", "J,C", "--plan"],
    );
    let steps = |t: &str| -> f64 {
        let row = t.lines().find(|l| l.starts_with("| C |")).unwrap();
        row.split('|')
            .map(str::trim)
            .nth(5)
            .unwrap()
            .parse()
            .unwrap()
    };
    let ratio = steps(&String::from_utf8_lossy(&at_paper.stdout)) / steps(&text);
    assert!((ratio - dt("C") / 0.005).abs() < 1e-3, "{ratio}");
}

#[test]
fn the_plan_of_the_long_tier_is_five_runs_at_the_papers_lengths() {
    let o = run("granrot-reproduce", &["--tier", "long", "--plan"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    let rows: Vec<(String, String)> = text
        .lines()
        .filter(|l| l.starts_with("| ") && !l.starts_with("| run"))
        .map(|l| {
            let f: Vec<&str> = l.split('|').map(str::trim).collect();
            (f[1].to_string(), f[3].to_string())
        })
        .collect();
    let want = [
        ("A", "4300"),
        ("L", "1600"),
        ("M", "3500"),
        ("N", "3800"),
        ("W", "3900"),
    ];
    assert_eq!(
        rows,
        want.map(|(a, b)| (a.to_string(), b.to_string())),
        "{text}"
    );
    // Priced at the long tier's measured speed.
    assert!(text.contains("at 5.30e6 particle-steps/s"), "{text}");
    // B only when asked for.
    let o = run(
        "granrot-reproduce",
        &["--tier", "long", "--runs", "B", "--plan"],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("| B | 4664 | 5800 |"));
}

#[test]
fn the_long_section_reads_a_run_in_two_pieces_and_survives_its_files() {
    let d = scratch("reproduce-long");
    let data = d.join("data");
    let report = d.join("docs/REPRODUCTION.md");
    let images = d.join("docs/repro");
    std::fs::create_dir_all(d.join("docs")).unwrap();
    // The long tier writes its own section into an existing report and leaves the rest.
    std::fs::write(&report, "# Quick tier\n\nearlier text\n").unwrap();
    let args = |turns: &str, runs: &str| {
        vec![
            "--tier".to_string(),
            "long".into(),
            "--runs".into(),
            runs.into(),
            "--turns".into(),
            turns.into(),
            "--threads".into(),
            "2".into(),
            "-q".into(),
            "-o".into(),
            data.to_str().unwrap().into(),
            "--report".into(),
            report.to_str().unwrap().into(),
            "--images".into(),
            images.to_str().unwrap().into(),
        ]
    };
    let go = |v: Vec<String>| {
        let v: Vec<&str> = v.iter().map(String::as_str).collect();
        let o = run("granrot-reproduce", &v);
        assert!(o.status.success(), "{}", stderr(&o));
    };
    // 0.2 turns, then continued to 0.4: the history is in two files.
    go(args("0.2", "A"));
    go(args("0.4", "A"));
    assert!(data.join("A.seg1.mcap").exists());
    assert!(data.join("A.mcap").exists());
    // Reported against a longer target without running: in progress, no verdict; W never
    // started.
    let mut v = args("0.6", "A,W");
    v.push("--report-only".into());
    go(v.clone());
    let text = std::fs::read_to_string(&report).unwrap();
    // The table of all 24 opens the report, after its title; the rest is left as it was.
    assert!(
        text.starts_with(
            "# Quick tier\n\n<!-- granrot-reproduce: all of Table I -->\n## All of Table I\n"
        ),
        "{text}"
    );
    assert!(text.contains("\nearlier text\n"), "{text}");
    assert!(
        text.contains(
            "| A | b 1.3, D 16 | first 0.4 turns (of 4300) | 0.005 (A not judged yet) | 1 |"
        ),
        "{text}"
    );
    assert!(
        text.contains("| W | b 1.3, D 16, segregated start | not run here ("),
        "{text}"
    );
    assert!(text.contains("## Tier long: A, W"), "{text}");
    assert!(
        text.contains("| A | in progress: 0.4 of 0.6 turns | 4664 | 1 |"),
        "{text}"
    );
    assert!(text.contains("none yet (in progress)"), "{text}");
    assert!(text.contains("from 2 files"), "{text}");
    assert!(text.contains("Merges: none found so far."), "{text}");
    assert!(
        text.contains("| W | not started (0 of 0.6 turns) |"),
        "{text}"
    );
    assert!(!text.contains("Verdict: "), "{text}");
    assert!(text.contains("](repro/long/A-bands.png)"), "{text}");
    assert!(text.contains("](repro/long/A-spacetime.png)"), "{text}");
    let long = images.join("long");
    for f in ["A-bands.png", "A-spacetime.png"] {
        let png = std::fs::read(long.join(f)).unwrap();
        assert_eq!(&png[1..4], b"PNG", "{f}");
        assert!(png.len() < 300_000, "{f}: {} bytes", png.len());
    }
    let bands: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(long.join("A-bands.json")).unwrap()).unwrap();
    assert_eq!(bands["pieces"], 2);
    assert_eq!(bands["complete"], false);
    // granrot-sim rounds a run's length to whole steps (1/2513 turn).
    assert!(
        (bands["last_turn"].as_f64().unwrap() - 0.4).abs() < 1e-3,
        "{bands}"
    );
    let merges: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(long.join("A-merges.json")).unwrap())
            .unwrap();
    assert!(merges["events"].is_array());
    // Complete at 0.4 turns, the run gets its verdict (no bands after 0.4 turns).
    let mut v4 = args("0.4", "A");
    v4.push("--report-only".into());
    go(v4.clone());
    let text = std::fs::read_to_string(&report).unwrap();
    assert!(text.contains("| A | complete (0.4 turns) |"), "{text}");
    assert!(text.contains("Verdict: no bands yet"), "{text}");
    assert_eq!(text.matches("## Tier long").count(), 1, "{text}");
    // Without the run files the section is rendered from the stored summaries.
    std::fs::remove_dir_all(&data).unwrap();
    go(v);
    let text = std::fs::read_to_string(&report).unwrap();
    assert!(text.contains("from the stored summary"), "{text}");
    // Stored at 0.4 turns, asked for 0.6: in progress again, without the verdict.
    assert!(
        text.contains("| A | in progress: 0.4 of 0.6 turns | 4664 | 1 |"),
        "{text}"
    );
    assert!(!text.contains("Verdict: "), "{text}");
    go(v4);
    let text = std::fs::read_to_string(&report).unwrap();
    assert!(text.contains("from the stored summary"), "{text}");
    assert!(text.contains("| A | complete (0.4 turns) |"), "{text}");
}

/// A 0.3-turn long tier of run A alone.
const LONG_A: [&str; 9] = [
    "--tier",
    "long",
    "--runs",
    "A",
    "--turns",
    "0.3",
    "--threads",
    "2",
    "-q",
];

#[test]
fn the_dt_check_compares_a_long_run_with_the_same_turns_at_another_dt() {
    let suite = Suite::new("reproduce-dt", "data", "R.md", "img");
    let (data, images) = (&suite.data, &suite.images);
    let go = |extra: &[&str]| suite.go(&[&LONG_A[..], extra].concat());
    // The long run at the paper's dt, then the check at twice it: the long run, complete,
    // is not run again.
    go(&[]);
    let text = go(&["--dt", "0.01", "--dt-check", "A"]);
    assert!(data.join("dt-check/A.mcap").exists());
    assert!(
        text.contains("| A | complete (0.3 turns) | 4664 | 1 | 0.005 |"),
        "{text}"
    );
    assert!(
        text.contains("### dt check: A's first 0.3 turns at dt 0.005 and 0.01"),
        "{text}"
    );
    assert!(text.contains("| 0.005 | long run |"), "{text}");
    assert!(text.contains("| 0.01 | dt check |"), "{text}");
    assert!(
        text.contains("](img/long/dt-check-A-dt-check.png)"),
        "{text}"
    );
    let check: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(images.join("long/dt-check-A.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(check["runs"][1]["dt"], 0.01);
    // Without the run files, the check is rendered from its stored summary.
    std::fs::remove_dir_all(data).unwrap();
    let again = go(&["--report-only"]);
    assert!(again.contains("| 0.01 | dt check |"), "{again}");
}

#[test]
fn a_seed_study_runs_each_seed_into_its_folder_and_reports_the_spread() {
    let suite = Suite::new(
        "reproduce-seeds",
        "seeds",
        "docs/REPRODUCTION.md",
        "docs/repro",
    );
    let (data, report, images) = (&suite.data, &suite.report, &suite.images);
    let args = suite.args(&[
        "--runs",
        "A",
        "--turns",
        "0.2",
        "--seeds",
        "1-2",
        "--threads",
        "2",
        "-q",
    ]);
    let mut plan = args.to_vec();
    plan.push("--plan");
    let o = run("granrot-reproduce", &plan);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("| A-s1 |") && text.contains("| A-s2 |"),
        "{text}"
    );
    let o = run("granrot-reproduce", &args);
    assert!(o.status.success(), "{}", stderr(&o));
    for k in [1, 2] {
        assert!(data.join(format!("s{k}/A.mcap")).exists());
        assert!(images.join(format!("seeds/A-s{k}.json")).exists());
    }
    let text = std::fs::read_to_string(report).unwrap();
    assert!(text.contains("## Seed study: A at 0.2 turns"), "{text}");
    assert!(text.contains("| 1 | complete (0.2 turns) |"), "{text}");
    assert!(text.contains("| 2 | complete (0.2 turns) |"), "{text}");
    assert!(
        text.contains("over 2 complete seeds (1, 2): agrees with Table I in 0 of 2"),
        "{text}"
    );
    assert!(
        text.contains("Final band count mean 0.00, min-max 0-0"),
        "{text}"
    );
    // The two seeds start from different states: their files differ.
    let a = std::fs::read(data.join("s1/A.mcap")).unwrap();
    let b = std::fs::read(data.join("s2/A.mcap")).unwrap();
    assert_ne!(a, b);
}

#[test]
fn figures_are_written_in_each_asked_format_and_the_report_links_the_first() {
    let suite = Suite::new("reproduce-svg", "data", "R.md", "img");
    let text = suite.go(&[
        "--runs",
        "W",
        "--turns",
        "0.2",
        "--threads",
        "2",
        "-q",
        "--figures",
        "svg,png",
    ]);
    assert!(text.contains("](img/W-spacetime.svg)"), "{text}");
    let svg = std::fs::read_to_string(suite.images.join("W-spacetime.svg")).unwrap();
    assert!(
        svg.starts_with("<svg") || svg.starts_with("<?xml"),
        "{svg:.80}"
    );
    let png = std::fs::read(suite.images.join("W-spacetime.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
}

#[test]
fn check_dt_sets_the_papers_step_beside_long_runs_at_another() {
    let suite = Suite::new("reproduce-check-dt", "data", "R.md", "img");
    let mut base = LONG_A.to_vec();
    base[3] = "A,W";
    base.extend(["--dt", "0.01"]);
    let go = |extra: &[&str]| suite.go(&[&base[..], extra].concat());
    go(&[]);
    // Two checks in one invocation, each with its own section, stored summary and files.
    let text = go(&["--dt-check", "A,W", "--check-dt", "0.005"]);
    assert!(
        text.contains("| A | complete (0.3 turns) | 4664 | 1 | 0.01 |"),
        "{text}"
    );
    let a = text.find("### dt check: A's first 0.3 turns at dt 0.01 and 0.005");
    let w = text.find("### dt check: W's first 0.3 turns at dt 0.01 and 0.005");
    assert!(a.is_some_and(|a| w.is_some_and(|w| a < w)), "{text}");
    assert!(text.contains("| 0.01 | long run |"), "{text}");
    assert!(text.contains("| 0.005 | dt check |"), "{text}");
    assert!(
        text.contains("](img/long/dt-check-W-dt-check.png)"),
        "{text}"
    );
    for id in ["A", "W"] {
        assert!(suite.data.join(format!("dt-check/{id}.mcap")).exists());
        assert!(
            suite
                .images
                .join(format!("long/dt-check-{id}.json"))
                .exists()
        );
    }
    // A later check of one run keeps the other's stored check in the section.
    let again = go(&["--dt-check", "W", "--check-dt", "0.005", "--report-only"]);
    assert!(again.contains("### dt check: A's first"), "{again}");
    assert!(again.contains("### dt check: W's first"), "{again}");
    // Without --dt-check the step of the check means nothing: refused.
    let o = run(
        "granrot-reproduce",
        &suite.args(&[&base[..], &["--check-dt", "0.005"]].concat()),
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
}

#[test]
fn check_turns_sets_the_checks_length_and_a_longer_check_continues_the_shorter() {
    let suite = Suite::new("reproduce-check-turns", "data", "R.md", "img");
    let base = [&LONG_A[..], &["--dt", "0.01"]].concat();
    let go = |extra: &[&str]| suite.go(&[&base[..], extra].concat());
    go(&[]);
    let check = ["--dt-check", "A", "--check-dt", "0.005", "--check-turns"];
    let short = go(&[&check[..], &["0.1"]].concat());
    assert!(
        short.contains("### dt check: A's first 0.1 turns at dt 0.01 and 0.005"),
        "{short}"
    );
    // Longer than the long run: capped at its length, and the 0.1-turn check is continued.
    let long = go(&[&check[..], &["5"]].concat());
    assert!(
        long.contains("### dt check: A's first 0.3 turns at dt 0.01 and 0.005"),
        "{long}"
    );
    assert!(suite.data.join("dt-check/A.seg1.mcap").exists());
    // --plan counts the check's run beside the tier's.
    let o = run(
        "granrot-reproduce",
        &suite.args(&[&base[..], &check[..], &["0.2", "--plan"]].concat()),
    );
    let plan = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success() && plan.contains("| A-dt-check | 4664 | 0.2 |"),
        "{plan}"
    );
    let o = run(
        "granrot-reproduce",
        &suite.args(&[&base[..], &check[..], &["0"]].concat()),
    );
    assert!(!o.status.success());
    assert!(stderr(&o).contains("--check-turns"), "{}", stderr(&o));
}
