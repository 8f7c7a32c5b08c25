//! granrot-sim as a user runs it: recording, interruption, resumption and refusals.

use granrot_e2e::{SMALL_DRUM, bin, run, scratch, stderr};
use schemas::reader::RunReader;
use std::process::Command;
use std::time::{Duration, Instant};

fn sim(args: &[&str]) -> std::process::Output {
    let mut all: Vec<&str> = SMALL_DRUM.to_vec();
    all.extend_from_slice(args);
    run("granrot-sim", &all)
}

#[test]
fn a_recorded_run_has_every_topic_and_a_summary() {
    let d = scratch("recorded");
    let f = d.join("run.mcap");
    let o = sim(&[
        "--turns",
        "0.3",
        "--frame-every",
        "0.1",
        "--scene-every",
        "0.1",
        "-o",
        f.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let r = RunReader::open(&f).unwrap();
    assert!(r.is_complete());
    let counts = r.message_counts();
    for (topic, at_least) in [
        ("/granrot/particles", 1),
        ("/granrot/frame", 4),
        ("/granrot/slices", 4),
        ("/granrot/diagnostics", 4),
        ("/granrot/checkpoint", 1),
        ("/scene", 4),
    ] {
        let got = counts.get(topic).copied().unwrap_or(0);
        assert!(
            got >= at_least,
            "{topic}: {got} messages, wanted at least {at_least}"
        );
    }
    let m = r.metadata();
    assert_eq!((m.length, m.diameter, m.periodic), (12.0, 10.0, true));
    let n = m.n_particles as usize;
    assert!(n > 100);
    // Slices hold the whole particle volume, split exactly.
    let p = r.particles().unwrap().unwrap();
    let vol: f64 = p
        .diameters
        .iter()
        .map(|d| std::f64::consts::PI * d * d * d / 6.0)
        .sum();
    for s in r.slices() {
        let s = s.unwrap();
        assert_eq!(s.small_fraction.len(), 12);
        let total: f64 = s.small_volume.iter().chain(&s.big_volume).sum();
        assert!(
            (total - vol).abs() < 1e-9 * vol,
            "slice volumes {total} vs particles {vol}"
        );
    }
    // The last frame agrees with the last checkpoint within half the precision.
    let ck = r.last_checkpoint().unwrap().unwrap();
    let last = r.frames().last().unwrap().unwrap();
    assert_eq!(last.step, ck.step);
    for (i, p) in last.positions.iter().enumerate() {
        for (k, x) in p.iter().enumerate() {
            assert!((x - ck.positions[3 * i + k]).abs() <= 0.0005 + 1e-12);
        }
    }
}

#[test]
fn resuming_from_a_checkpoint_continues_bit_identically() {
    let d = scratch("resume");
    let (whole, first, second) = (
        d.join("whole.mcap"),
        d.join("first.mcap"),
        d.join("second.mcap"),
    );
    let o = sim(&[
        "--turns",
        "0.4",
        "--checkpoint-every",
        "0.1",
        "-o",
        whole.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = sim(&["--turns", "0.17", "-o", first.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = run(
        "granrot-sim",
        &[
            "--resume",
            first.to_str().unwrap(),
            "--turns",
            "0.4",
            "-q",
            "-o",
            second.to_str().unwrap(),
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let a = RunReader::open(&whole)
        .unwrap()
        .last_checkpoint()
        .unwrap()
        .unwrap();
    let b = RunReader::open(&second)
        .unwrap()
        .last_checkpoint()
        .unwrap()
        .unwrap();
    assert_eq!(a.step, b.step);
    assert!(a.positions == b.positions, "positions differ after resume");
    assert!(a.velocities == b.velocities && a.angular_velocities == b.angular_velocities);
    assert!(a.accelerations == b.accelerations);
    // The continuation records the same slices at the same steps as the whole run.
    let sa: Vec<_> = RunReader::open(&whole)
        .unwrap()
        .slices()
        .map(|s| s.unwrap())
        .collect();
    let sb: Vec<_> = RunReader::open(&second)
        .unwrap()
        .slices()
        .map(|s| s.unwrap())
        .collect();
    assert!(!sb.is_empty());
    for s in &sb {
        let m = sa
            .iter()
            .find(|x| x.step == s.step)
            .expect("slice step missing from the whole run");
        assert!(m.small_volume == s.small_volume);
    }
    // Physics changes on resume are refused.
    let o = run(
        "granrot-sim",
        &[
            "--resume",
            first.to_str().unwrap(),
            "--dt",
            "0.004",
            "-o",
            d.join("x.mcap").to_str().unwrap(),
        ],
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
}

#[test]
fn sigint_writes_a_checkpoint_and_a_complete_file_and_exits_non_zero() {
    let d = scratch("sigint");
    let f = d.join("run.mcap");
    let mut child = start_long_run(&f, &[], 700);
    unsafe_kill(child.id(), 2);
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(130));
    let r = RunReader::open(&f).unwrap();
    assert!(r.is_complete(), "interrupted file lacks its summary");
    let ck = r
        .last_checkpoint()
        .unwrap()
        .expect("no checkpoint after SIGINT");
    assert!(ck.step > 0);
}

#[test]
fn a_killed_run_is_readable_up_to_its_last_flushed_chunk() {
    let d = scratch("sigkill");
    let f = d.join("run.mcap");
    // Checkpoints flush the chunk: one every 0.05 turn bounds what a kill loses.
    let mut child = start_long_run(&f, &["--checkpoint-every", "0.05"], 1500);
    unsafe_kill(child.id(), 9);
    child.wait().unwrap();
    let r = RunReader::open(&f).unwrap();
    assert!(!r.is_complete());
    assert!(r.particles().unwrap().is_some());
    let ck = r
        .last_checkpoint()
        .unwrap()
        .expect("a flushed checkpoint survives the kill");
    assert!(ck.step > 0);
    // And the run resumes from it.
    let more = d.join("more.mcap");
    let target = format!("{}", ck.turn + 0.05);
    let o = run(
        "granrot-sim",
        &[
            "--resume",
            f.to_str().unwrap(),
            "--turns",
            &target,
            "-q",
            "-o",
            more.to_str().unwrap(),
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
}

/// Start a 200-turn run recording into `f` and return once it has run `ms` milliseconds past
/// creating its file.
fn start_long_run(f: &std::path::Path, extra: &[&str], ms: u64) -> std::process::Child {
    let mut args: Vec<&str> = SMALL_DRUM.to_vec();
    args.extend_from_slice(&["--turns", "200", "-o", f.to_str().unwrap()]);
    args.extend_from_slice(extra);
    let child = Command::new(bin("granrot-sim"))
        .args(&args)
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while !f.exists() && t0.elapsed() < Duration::from_secs(20) {
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(ms));
    child
}

fn unsafe_kill(pid: u32, sig: i32) {
    let ok = Command::new("kill")
        .arg(format!("-{sig}"))
        .arg(pid.to_string())
        .status()
        .unwrap();
    assert!(ok.success());
}

#[test]
fn bad_input_is_refused_with_exit_2_and_nothing_written() {
    let d = scratch("refusals");
    let out = d.join("never.mcap");
    let o_s = out.to_str().unwrap();
    let toml = d.join("bad.toml");
    std::fs::write(&toml, "dt = 0.004\nwibble = 3\n").unwrap();
    let toml_s = toml.to_str().unwrap();
    for (args, needle) in [
        (vec!["--preset", "Z", "-o", o_s], "unknown preset"),
        (vec!["--dt", "0", "-o", o_s], "dt"),
        (vec!["--dt", "-0.01", "-o", o_s], "dt"),
        (vec!["--diameter", "-4", "-o", o_s], "diameter"),
        (vec!["--density", "5", "-o", o_s], "density"),
        (vec!["--config", toml_s, "-o", o_s], "wibble"),
        (
            vec!["--config", "/nonexistent.toml", "-o", o_s],
            "cannot read",
        ),
        (
            vec!["--resume", "/nonexistent.mcap", "-o", o_s],
            "nonexistent",
        ),
    ] {
        let o = run("granrot-sim", &args);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(
            err.contains(needle),
            "{args:?}: message lacks {needle:?}: {err}"
        );
        assert_eq!(
            err.trim().lines().count(),
            1,
            "{args:?}: not one line: {err}"
        );
        assert!(!out.exists(), "{args:?} wrote a file");
    }
}

#[test]
fn an_unstable_run_stops_with_a_clear_error_and_a_readable_file() {
    let d = scratch("unstable");
    let f = d.join("run.mcap");
    let o = sim(&[
        "--dt",
        "0.08",
        "--init-speed",
        "3",
        "--turns",
        "5",
        "-o",
        f.to_str().unwrap(),
    ]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("unstable at step") && err.contains("reduce dt"),
        "{err}"
    );
    let r = RunReader::open(&f).unwrap();
    assert!(r.particles().unwrap().is_some());
}

#[test]
fn presets_list_all_of_table_i_with_counts() {
    let o = run("granrot-sim", &["presets"]);
    assert!(o.status.success());
    let text = String::from_utf8_lossy(&o.stdout);
    assert_eq!(text.lines().count(), 25);
    let a = text.lines().find(|l| l.starts_with("A ")).unwrap();
    assert!(a.contains("4664"));
    let o = run("granrot-sim", &["presets", "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v.as_array().unwrap().len(), 24);
}

#[test]
fn help_states_units_and_defaults() {
    let o = run("granrot-sim", &["--help"]);
    let h = String::from_utf8_lossy(&o.stdout);
    for needle in [
        "--preset",
        "--dt",
        "default 0.005",
        "--turns",
        "--seed",
        "--threads",
        "length units",
        "--resume",
    ] {
        assert!(h.contains(needle), "--help lacks {needle}");
    }
}

/// A step given without a skin gets the skin that suits it (0.4 x sqrt(dt / 0.005)); a skin
/// given, on the command line or in --config, is kept; the paper's step keeps 0.4. Printed
/// and recorded alike (the run's TOML), and a resumed run keeps its file's.
#[test]
fn a_larger_step_gets_a_longer_skin_unless_one_is_given() {
    let skin = |args: &[&str]| -> f64 {
        let mut all = vec!["--preset", "A", "--print-config"];
        all.extend_from_slice(args);
        let o = run("granrot-sim", &all);
        assert!(o.status.success(), "{}", stderr(&o));
        let text = String::from_utf8(o.stdout).unwrap();
        let line = text.lines().find(|l| l.starts_with("skin = ")).unwrap();
        line["skin = ".len()..].parse().unwrap()
    };
    assert_eq!(skin(&[]), 0.4);
    assert_eq!(skin(&["--dt", "0.005"]), 0.4);
    assert!((skin(&["--dt", "0.0125"]) - 0.4 * 2.5f64.sqrt()).abs() < 1e-12);
    assert_eq!(skin(&["--dt", "0.0125", "--skin", "0.3"]), 0.3);
    let d = scratch("skin_for_dt");
    let with_skin = d.join("with-skin.toml");
    std::fs::write(&with_skin, "skin = 0.3\n").unwrap();
    assert_eq!(
        skin(&["--config", with_skin.to_str().unwrap(), "--dt", "0.0125"]),
        0.3
    );
    let with_dt = d.join("with-dt.toml");
    std::fs::write(&with_dt, "dt = 0.0125\n").unwrap();
    assert!((skin(&["--config", with_dt.to_str().unwrap()]) - 0.4 * 2.5f64.sqrt()).abs() < 1e-12);
    let f = d.join("run.mcap");
    let o = sim(&["--dt", "0.01", "--turns", "0.01", "-o", f.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let r = RunReader::open(&f).unwrap();
    let toml = r.run_toml().unwrap();
    assert!(
        toml.lines()
            .any(|l| l == format!("skin = {}", 0.4 * 2f64.sqrt())),
        "{toml}"
    );
    // Resuming with the file's step named again is not a change of its physics, whatever
    // skin the file was recorded with.
    let h = d.join("skin-0.3.mcap");
    let o = sim(&[
        "--dt",
        "0.01",
        "--skin",
        "0.3",
        "--turns",
        "0.01",
        "-o",
        h.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let g = d.join("resumed.mcap");
    let o = run(
        "granrot-sim",
        &[
            "--resume",
            h.to_str().unwrap(),
            "--dt",
            "0.01",
            "--turns",
            "0.02",
            "-o",
            g.to_str().unwrap(),
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
}
