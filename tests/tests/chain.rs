//! A run in pieces is one run: the same scene run uninterrupted and in three pieces (the
//! second killed with SIGKILL, the third resumed from what the kill left) gives every tool
//! the same answer, and files that do not chain are refused with the files named.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use granrot_e2e::{bin, run, scratch, stderr};
use schemas::{RunChain, RunReader};

/// Preset A's mixture in a short drum (about 580 grains): dense enough that a resume which
/// rebuilt its neighbour list at the checkpoint would count one rebuild less than the
/// unbroken run from the next rebuild on.
const SCENE: &[&str] = &["--preset", "A", "--length", "16", "--threads", "2", "-q"];
const TURNS: &str = "6";

fn sim(extra: &[&str]) -> std::process::Output {
    let mut args: Vec<&str> = SCENE.to_vec();
    args.extend_from_slice(&["--checkpoint-every", "0.5", "--frame-every", "0.25"]);
    args.extend_from_slice(extra);
    run("granrot-sim", &args)
}

/// `granrot-sim --resume from --turns turns -o to` (two threads, quiet).
fn resume_args(from: &Path, to: &Path, turns: &str) -> Vec<String> {
    let s = |p: &Path| p.to_str().unwrap().to_string();
    [
        "--resume",
        &s(from),
        "--turns",
        turns,
        "--threads",
        "2",
        "-q",
        "-o",
        &s(to),
    ]
    .map(String::from)
    .to_vec()
}

fn resume_to(from: &Path, to: &Path, turns: &str) -> std::process::Output {
    let args = resume_args(from, to, turns);
    run(
        "granrot-sim",
        &args.iter().map(String::as_str).collect::<Vec<_>>(),
    )
}

/// The uninterrupted run and the three pieces of the same run, in `d`.
fn whole_and_pieces(d: &Path) -> (PathBuf, [PathBuf; 3]) {
    let whole = d.join("whole.mcap");
    let o = sim(&["--turns", TURNS, "-o", whole.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let p = [d.join("a.mcap"), d.join("b.mcap"), d.join("c.mcap")];
    let o = sim(&["--turns", "2.3", "-o", p[0].to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    // The second piece is killed outright once it has flushed a checkpoint of its own.
    let mut child = Command::new(bin("granrot-sim"))
        .args(resume_args(&p[0], &p[1], TURNS))
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    loop {
        let turn = RunReader::open(&p[1])
            .ok()
            .and_then(|r| r.last_checkpoint().ok().flatten())
            .map_or(0.0, |c| c.turn);
        if turn >= 3.0 || t0.elapsed() > Duration::from_secs(60) {
            break;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    let ok = Command::new("kill")
        .args(["-9", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(ok.success());
    let status = child.wait().unwrap();
    assert_eq!(
        status.code(),
        None,
        "the second piece ended before the kill"
    );
    let cut = RunReader::open(&p[1]).unwrap();
    assert!(!cut.is_complete(), "a killed piece has no summary");
    let o = resume_to(&p[1], &p[2], TURNS);
    assert!(o.status.success(), "{}", stderr(&o));
    (whole, p)
}

/// Tool output as JSON with the fields that name files removed.
fn json_of(tool: &str, args: &[&str]) -> serde_json::Value {
    let o = run(tool, args);
    assert!(o.status.success(), "{tool} {args:?}: {}", stderr(&o));
    let mut v: serde_json::Value =
        serde_json::from_slice(&o.stdout).unwrap_or_else(|e| panic!("{tool} --json: {e}"));
    if let Some(m) = v.as_object_mut() {
        for k in ["run", "pieces", "path", "file_size", "readable_bytes"] {
            m.remove(k);
        }
    }
    v
}

fn bytes_of(tool: &str, args: &[&str], out: &Path) -> Vec<u8> {
    let o = run(tool, args);
    assert!(o.status.success(), "{tool} {args:?}: {}", stderr(&o));
    std::fs::read(out).unwrap()
}

#[test]
fn every_tool_reads_a_resumed_run_as_the_uninterrupted_one() {
    let d = scratch("chain");
    let (whole, p) = whole_and_pieces(&d);
    let w = whole.to_str().unwrap();
    let last = p[2].to_str().unwrap();
    let listed: Vec<&str> = p.iter().map(|x| x.to_str().unwrap()).collect();

    // Found from the last piece alone (and said so), and given as a list: the same run.
    let o = run("granrot-info", &[last]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("reading the run as 3 pieces"),
        "{}",
        stderr(&o)
    );
    let info = String::from_utf8_lossy(&o.stdout);
    assert!(info.contains("pieces      3 files"), "{info}");
    let mut whole_info = json_of("granrot-info", &["--json", w]);
    let mut chain_info = json_of("granrot-info", &["--json", last]);
    for v in [&mut whole_info, &mut chain_info] {
        v.as_object_mut().unwrap().remove("complete");
    }
    assert_eq!(whole_info, chain_info, "granrot-info");

    for tool in ["granrot-bands", "granrot-merges"] {
        let a = json_of(tool, &[w, "--json"]);
        let b = json_of(tool, &[last, "--json"]);
        let mut list = listed.clone();
        list.push("--json");
        let c = json_of(tool, &list);
        assert_eq!(a, b, "{tool}: chain found from the last piece");
        assert_eq!(a, c, "{tool}: chain given as a list");
    }

    let images: [(&str, &[&str]); 5] = [
        ("granrot-spacetime", &["--axes"]),
        ("granrot-merges", &["--overlay"]),
        ("granrot-profile", &["--at", "4"]),
        ("granrot-render", &["--turn", "2.75"]),
        ("granrot-render", &[]),
    ];
    for (k, (tool, opts)) in images.iter().enumerate() {
        let out = |which: &str| d.join(format!("{which}{k}.png"));
        let args = |input: &str, o: &Path| -> Vec<String> {
            let mut v = vec![input.to_string()];
            let o = o.to_str().unwrap().to_string();
            match *opts {
                ["--overlay"] => v.extend(["--overlay".into(), o]),
                _ => {
                    v.extend(opts.iter().map(|s| s.to_string()));
                    v.extend(["-o".into(), o]);
                }
            }
            v
        };
        let run_args = |input: &str, o: &Path| {
            let a = args(input, o);
            let r: Vec<&str> = a.iter().map(String::as_str).collect();
            bytes_of(tool, &r, o)
        };
        let a = run_args(w, &out("whole"));
        let b = run_args(last, &out("chain"));
        assert!(a == b, "{tool} {opts:?}: the chain's image differs");
    }

    for format in ["npz", "xyz", "lammps-dump"] {
        let a = d.join(format!("whole.{format}"));
        let b = d.join(format!("chain.{format}"));
        let ea = bytes_of(
            "granrot-export",
            &[w, "--to", format, "-o", a.to_str().unwrap()],
            &a,
        );
        let eb = bytes_of(
            "granrot-export",
            &[last, "--to", format, "-o", b.to_str().unwrap()],
            &b,
        );
        assert!(
            ea == eb,
            "granrot-export --to {format}: the chain's file differs"
        );
    }

    // The diagnostics are those of the unbroken run but for the wall-clock fields; the
    // neighbour-rebuild counter included.
    let strip = |mut d: schemas::pb::Diagnostics| {
        d.particle_steps_per_second = 0.0;
        d.wall_seconds = 0.0;
        d
    };
    let a: Vec<_> = RunReader::open(&whole)
        .unwrap()
        .diagnostics()
        .map(|x| strip(x.unwrap()))
        .collect();
    let b: Vec<_> = RunChain::open(&p)
        .unwrap()
        .diagnostics()
        .map(|x| strip(x.unwrap()))
        .collect();
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(x, y, "diagnostics at step {}", x.step);
    }
    assert!(
        a.last().unwrap().rebuilds > 10,
        "the scene rebuilds its list"
    );
}

#[test]
fn files_that_do_not_chain_are_refused_with_their_names() {
    let d = scratch("chain-broken");
    let first = d.join("a.mcap");
    let o = sim(&["--turns", "0.6", "-o", first.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let second = d.join("b.mcap");
    let o = resume_to(&first, &second, "1.2");
    assert!(o.status.success(), "{}", stderr(&o));
    let third = d.join("c.mcap");
    let o = resume_to(&second, &third, "1.8");
    assert!(o.status.success(), "{}", stderr(&o));
    // Another run: the same scene with another seed, continued.
    let other = d.join("other.mcap");
    let o = sim(&[
        "--turns",
        "0.6",
        "--seed",
        "7",
        "-o",
        other.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let other2 = d.join("other2.mcap");
    let o = resume_to(&other, &other2, "1.2");
    assert!(o.status.success(), "{}", stderr(&o));

    let s = |p: &Path| p.to_str().unwrap().to_string();
    let cases: [(&str, Vec<String>, &[&str]); 4] = [
        (
            "a missing middle piece",
            vec![s(&first), s(&third)],
            &["a.mcap then", "c.mcap", "does not hold"],
        ),
        (
            "a piece of another run",
            vec![s(&first), s(&other2)],
            &["a.mcap then", "other2.mcap", "seed"],
        ),
        (
            "pieces out of order",
            vec![s(&second), s(&first)],
            &["b.mcap then", "a.mcap"],
        ),
        (
            "a fresh run as a continuation",
            vec![s(&first), s(&other)],
            &["a.mcap then", "other.mcap"],
        ),
    ];
    for (what, files, expect) in &cases {
        for tool in ["granrot-info", "granrot-bands"] {
            let args: Vec<&str> = files.iter().map(String::as_str).collect();
            let o = run(tool, &args);
            let err = stderr(&o);
            assert_eq!(o.status.code(), Some(2), "{what} ({tool}): {err}");
            assert_eq!(err.trim_end().lines().count(), 1, "{what}: one line: {err}");
            for e in *expect {
                assert!(err.contains(e), "{what} ({tool}): {e:?} missing from {err}");
            }
        }
    }
    // A resumed piece whose predecessor is gone is read alone, with a warning.
    std::fs::remove_file(&second).unwrap();
    let o = run("granrot-info", &[&s(&third)]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("continues b.mcap, which is not beside it"),
        "{}",
        stderr(&o)
    );
}
