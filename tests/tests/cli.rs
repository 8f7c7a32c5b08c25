//! Command-line behaviour without surprises: closed pipes, named missing arguments,
//! versions that name the binary, a run that says what it will cost and whether it is kept,
//! and numbers rounded for people (exact in --json).

use std::process::Command;

use granrot_e2e::{SMALL_DRUM, bin, run, scratch, stderr};

const BINARIES: [&str; 12] = [
    "granrot-sim",
    "granrot-info",
    "granrot-spacetime",
    "granrot-bands",
    "granrot-merges",
    "granrot-profile",
    "granrot-render",
    "granrot-export",
    "granrot-scaling",
    "granrot-sweep",
    "granrot-reproduce",
    "granrot-accuracy",
];

fn small_run(name: &str) -> std::path::PathBuf {
    let d = scratch(name);
    let f = d.join("run.mcap");
    let mut args: Vec<&str> = SMALL_DRUM.to_vec();
    args.extend_from_slice(&["--turns", "0.2", "-o", f.to_str().unwrap()]);
    let o = run("granrot-sim", &args);
    assert!(o.status.success(), "{}", stderr(&o));
    f
}

/// `tool args | true`: the reader is gone before the tool prints.
fn into_closed_pipe(tool: &str, args: &[&str]) -> std::process::Output {
    let line = format!(
        "set -o pipefail; '{}' {} | true",
        bin(tool).display(),
        args.iter()
            .map(|a| format!("'{a}'"))
            .collect::<Vec<_>>()
            .join(" ")
    );
    Command::new("bash").args(["-c", &line]).output().unwrap()
}

#[test]
fn a_closed_pipe_ends_a_listing_quietly() {
    let f = small_run("cli-pipe");
    let f = f.to_str().unwrap();
    for (tool, args) in [
        ("granrot-sim", vec!["presets"]),
        ("granrot-sim", vec!["presets", "--json"]),
        ("granrot-info", vec![f]),
        ("granrot-bands", vec![f, "--csv"]),
        ("granrot-sweep", vec!["--help"]),
    ] {
        let o = into_closed_pipe(tool, &args);
        let err = stderr(&o);
        assert!(
            !err.contains("panicked") && !err.contains("Broken pipe"),
            "{tool} {args:?}: {err}"
        );
        // 0 when the output fit the pipe before the reader left, 141 (SIGPIPE) otherwise.
        assert!(
            matches!(o.status.code(), Some(0 | 141)),
            "{tool} {args:?}: {:?} {err}",
            o.status
        );
    }
}

#[test]
fn missing_arguments_are_named() {
    let f = small_run("cli-missing");
    let f = f.to_str().unwrap();
    for (tool, args, name) in [
        ("granrot-render", vec![f], "--output"),
        ("granrot-export", vec![f, "--to", "xyz"], "--output"),
        ("granrot-export", vec![f, "-o", "x.xyz"], "--to"),
        ("granrot-bands", vec![], "<RUN>"),
    ] {
        let o = run(tool, &args);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{tool} {args:?}: {err}");
        assert!(
            err.contains(name),
            "{tool} {args:?}: {name} not named in {err}"
        );
        assert_eq!(err.trim_end().lines().count(), 1, "{tool}: one line: {err}");
    }
}

#[test]
fn version_names_the_binary() {
    for tool in BINARIES {
        let o = run(tool, &["--version"]);
        assert!(o.status.success(), "{tool}: {}", stderr(&o));
        let out = String::from_utf8_lossy(&o.stdout);
        assert!(out.starts_with(&format!("{tool} ")), "{tool}: {out}");
        // ... and the commit it was built from (12 hex digits, or "unknown" outside git).
        let commit = out
            .trim_end()
            .rsplit_once(" (")
            .map(|(_, c)| c.trim_end_matches(')'));
        assert!(
            commit
                .is_some_and(|c| c == "unknown"
                    || (c.len() == 12 && c.chars().all(|h| h.is_ascii_hexdigit()))),
            "{tool}: {out}"
        );
    }
}

#[test]
fn a_run_says_what_it_costs_and_whether_it_is_kept() {
    let mut args: Vec<&str> = SMALL_DRUM.iter().copied().filter(|a| *a != "-q").collect();
    args.extend_from_slice(&["--turns", "0.05"]);
    let o = run("granrot-sim", &args);
    assert!(o.status.success(), "{}", stderr(&o));
    let err = stderr(&o);
    let first = err.lines().next().unwrap_or_default();
    assert!(first.contains("nothing will be recorded"), "{err}");
    assert!(
        err.contains("turns to go") && err.contains("particle-steps: about"),
        "{err}"
    );
}

#[test]
fn info_rounds_for_people_and_is_exact_in_json() {
    let f = small_run("cli-info");
    let f = f.to_str().unwrap();
    let o = run("granrot-info", &[f]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("2513.27 steps/turn"), "{text}");
    assert!(!text.contains("2513.2741"), "{text}");
    let o = run("granrot-info", &[f, "--json"]);
    let json = String::from_utf8_lossy(&o.stdout);
    assert!(
        json.contains("\"steps_per_turn\": 2513.274122871"),
        "{json}"
    );
}

/// `granrot-sim bench --compare` times two settings with the same bits on one trajectory.
#[test]
fn bench_compares_two_settings_on_one_trajectory() {
    for what in ["trigger", "pair-block", "skin"] {
        let mut args = vec![
            "bench",
            "--preset",
            "small",
            "--threads",
            "1",
            "--settle",
            "200",
            "--compare",
            what,
            "--pairs",
            "2",
            "--segment",
            "20",
            "--json",
        ];
        if what == "skin" {
            args.extend(["--skin", "0.4,0.6", "--dt", "0.01"]);
        }
        let o = run("granrot-sim", &args);
        assert!(o.status.success(), "{what}: {}", stderr(&o));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("one JSON line");
        assert_eq!(v["particles"], 160, "{v}");
        assert_eq!(v["ratios"].as_array().map(Vec::len), Some(2), "{v}");
        assert!(v["median_ratio"].as_f64().is_some_and(|r| r > 0.0), "{v}");
    }
    // Skins are compared two at a time.
    let o = run(
        "granrot-sim",
        &[
            "bench",
            "--preset",
            "small",
            "--compare",
            "skin",
            "--skin",
            "0.4",
        ],
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
}

/// `granrot-sim bench --turns` times turns through the run loop with the recorder on, per
/// dt, paired round by round, and refuses a step of zero before any work.
#[test]
fn bench_times_turns_to_result_per_dt() {
    let o = run(
        "granrot-sim",
        &[
            "bench",
            "--preset",
            "small",
            "--threads",
            "1",
            "--settle",
            "200",
            "--turns",
            "0.2",
            "--dt",
            "0.005,0.01",
            "--repeat",
            "2",
            "--json",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON rows");
    let rows = v.as_array().expect("a list of rows");
    assert_eq!(rows.len(), 2, "{v}");
    // 0.2 turn = 0.2 x 2 pi / (0.5 dt) steps.
    for (row, (dt, steps)) in rows.iter().zip([(0.005, 503), (0.01, 251)]) {
        let m = &row["median"];
        assert_eq!(m["dt"], dt, "{row}");
        assert_eq!(m["steps"], steps, "{row}");
        assert_eq!(m["recording"], true, "{row}");
        assert_eq!(row["rounds"].as_array().map(Vec::len), Some(2), "{row}");
        assert!(
            m["seconds_per_turn"].as_f64().is_some_and(|s| s > 0.0),
            "{row}"
        );
        assert!(
            row["paper_turns"].is_null(),
            "small has no length in Table I: {row}"
        );
    }
    assert_eq!(rows[0]["speedup"], 1.0, "{v}");
    let o = run(
        "granrot-sim",
        &["bench", "--preset", "small", "--turns", "1", "--dt", "0"],
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
}

/// Every binary prints its shell completions and man page from its clap definition.
#[test]
fn completions_and_man_pages_come_from_the_binaries() {
    for tool in BINARIES {
        let o = run(tool, &["--generate", "bash"]);
        assert!(o.status.success(), "{tool}: {}", stderr(&o));
        let script = String::from_utf8_lossy(&o.stdout);
        assert!(
            script.contains("complete -F") && script.contains(tool),
            "{tool}"
        );
        let o = run(tool, &["--generate", "man"]);
        assert!(o.status.success(), "{tool}: {}", stderr(&o));
        let page = String::from_utf8_lossy(&o.stdout);
        assert!(page.contains(&format!(".TH {tool} 1")), "{tool}: {page}");
        assert!(
            page.contains(".SH OPTIONS") || page.contains(".SH COMMANDS"),
            "{tool}"
        );
        // One page per binary: it names no other page that nothing would install.
        assert!(
            !page.contains(&format!("{tool}-")) || !page.contains("(1)"),
            "{tool}: the man page points to other pages"
        );
        let o = run(tool, &["--help"]);
        assert!(
            String::from_utf8_lossy(&o.stdout).contains("--generate <KIND>"),
            "{tool}: --generate is not in --help"
        );
    }
    // A command with subcommands documents them all in its one page.
    let page =
        String::from_utf8_lossy(&run("granrot-sweep", &["--generate", "man"]).stdout).into_owned();
    for sub in ["plan", "run", "submit", "status", "collect"] {
        assert!(
            page.contains(&format!(".SS \"granrot-sweep {sub}\"")),
            "granrot-sweep {sub} missing from its man page"
        );
    }
    // A completion script cut short by its reader ends quietly.
    let o = into_closed_pipe("granrot-sim", &["--generate", "bash"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).is_empty(), "{}", stderr(&o));
}

/// `-o -` is standard output for charts and CSVs too, never a file named `-`; a chart sent to
/// a file the shell opened is written into it, not renamed over it.
#[test]
fn a_dash_is_standard_output_for_charts() {
    let f = small_run("cli-dash");
    let dir = f.parent().unwrap();
    let line = format!(
        "cd '{}' && '{}' run.mcap -o - > st.png && '{}' run.mcap --csv - > st.csv",
        dir.display(),
        bin("granrot-spacetime").display(),
        bin("granrot-spacetime").display(),
    );
    let o = Command::new("bash").args(["-c", &line]).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!dir.join("-").exists(), "a file named - was written");
    let png = std::fs::read(dir.join("st.png")).unwrap();
    assert!(png.starts_with(b"\x89PNG\r\n\x1a\n"), "not a PNG");
    let csv = std::fs::read_to_string(dir.join("st.csv")).unwrap();
    assert!(csv.lines().count() > 1, "{csv}");
}
