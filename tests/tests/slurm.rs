//! granrot-sweep against a real Slurm: submit a tiny sweep as a job array, wait for it,
//! collect every run, retry a lost run with a second submit, and check that the same sweep
//! run with `--local` gives the same runs (every deterministic message; see
//! `granrot_e2e::same_run`).
//!
//! Needs a reachable cluster (`.ci/slurm-up` starts a one-node one on localhost). Without
//! one the test fails with the reason when `CI` or `GRANROT_REQUIRE_SLURM` (.ci/run sets it) is
//! set, and otherwise says why it is skipped.

use granrot_e2e::{run, same_end, same_run, scratch, text, tiny_sweep};
use std::path::Path;
use std::process::{Command, Output};
use std::time::{Duration, Instant};

fn sweep(args: &[&str]) -> Output {
    run("granrot-sweep", args)
}

/// Why Slurm cannot be used here, if it cannot.
fn slurm_unavailable() -> Option<String> {
    let o = match Command::new("sinfo")
        .args(["-h", "-N", "-o", "%t"])
        .output()
    {
        Ok(o) => o,
        Err(e) => return Some(format!("sinfo cannot be run ({e}): Slurm is not installed")),
    };
    if !o.status.success() {
        return Some(format!(
            "sinfo failed: {} (is slurmctld running? start it with .ci/slurm-up)",
            String::from_utf8_lossy(&o.stderr).trim()
        ));
    }
    let states = String::from_utf8_lossy(&o.stdout).to_string();
    if !states
        .lines()
        .any(|s| s.starts_with("idle") || s.starts_with("mix") || s.starts_with("alloc"))
    {
        return Some(format!(
            "no usable node (sinfo node states: {:?}); start one with .ci/slurm-up",
            states.trim()
        ));
    }
    None
}

/// The job id in a submit's "submitted job <id>: ..." line.
fn job_id(out: &str) -> String {
    out.split("submitted job ")
        .nth(1)
        .and_then(|r| r.split(':').next())
        .unwrap_or_else(|| panic!("no job id in: {out}"))
        .to_string()
}

fn required() -> Option<&'static str> {
    ["CI", "GRANROT_REQUIRE_SLURM"]
        .into_iter()
        .find(|k| std::env::var_os(k).is_some_and(|v| !v.is_empty() && v != "false" && v != "0"))
}

/// True when the test may go on; panics when Slurm is missing and `CI` or
/// `GRANROT_REQUIRE_SLURM` (set by .ci/run) is set.
fn need_slurm() -> bool {
    match slurm_unavailable() {
        None => true,
        Some(why) if required().is_some() => {
            panic!(
                "{} is set but Slurm is not usable: {why}",
                required().unwrap_or_default()
            )
        }
        Some(why) => {
            eprintln!("SKIPPED: the Slurm test needs a cluster: {why}");
            false
        }
    }
}

/// Polls `granrot-sweep status --json` until `done` holds for it; past `within` it fails
/// with the status and the Slurm task logs.
fn poll(
    s: &Path,
    out: &Path,
    within: Duration,
    done: impl Fn(&serde_json::Value) -> bool,
) -> serde_json::Value {
    let start = Instant::now();
    loop {
        let o = sweep(&[
            "status",
            s.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--json",
        ]);
        assert!(o.status.success(), "{}", text(&o));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("status --json");
        if done(&v) {
            return v;
        }
        if start.elapsed() > within {
            let logs = std::fs::read_dir(out.join("slurm/logs"))
                .map(|d| {
                    d.flatten()
                        .map(|e| std::fs::read_to_string(e.path()).unwrap_or_default())
                        .collect::<Vec<_>>()
                        .join("\n")
                })
                .unwrap_or_default();
            panic!(
                "the sweep did not reach the expected state within {within:?}: {}\ntask logs:\n{logs}",
                serde_json::to_string_pretty(&v).unwrap()
            );
        }
        std::thread::sleep(Duration::from_millis(300));
    }
}

/// The same sweep run here instead of through Slurm, into `out`.
fn run_locally(sweep_file: &str, out: &Path) {
    let o = sweep(&[
        "run",
        sweep_file,
        "--local",
        "-j",
        "2",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
}

fn none_queued(v: &serde_json::Value) -> bool {
    v["tasks"]
        .as_array()
        .expect("tasks")
        .iter()
        .all(|t| t["queue"].is_null())
}

/// Waits until no task of the sweep is queued and every run is complete (or the time is up).
fn wait_for(s: &Path, out: &Path, within: Duration) -> serde_json::Value {
    poll(s, out, within, |v| {
        none_queued(v)
            && v["tasks"]
                .as_array()
                .unwrap()
                .iter()
                .all(|t| t["file"] == "complete")
    })
}

#[test]
fn a_tiny_sweep_through_slurm_collects_every_run_and_matches_local() {
    if !need_slurm() {
        return;
    }
    let d = scratch("slurm-sweep");
    let s = tiny_sweep(&d, 0.2);
    let (viaslurm, local) = (d.join("slurm"), d.join("local"));
    let sp = s.to_str().unwrap();
    let so = viaslurm.to_str().unwrap();

    let o = sweep(&["submit", sp, "--out", so]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("submitted job"), "{}", text(&o));
    assert!(text(&o).contains("4 tasks (array 0-3)"), "{}", text(&o));
    let status = wait_for(&s, &viaslurm, Duration::from_secs(300));
    // Accounting: either sacct answered, or the status says where it looked instead.
    let notes = status["notes"].to_string();
    assert!(notes.contains("sacct"), "{notes}");
    for i in 0..4 {
        assert!(viaslurm.join(format!("logs/p00{i}-s1.log")).exists());
    }
    assert_eq!(
        std::fs::read_dir(viaslurm.join("slurm/logs"))
            .unwrap()
            .count(),
        4,
        "one Slurm output file per task"
    );

    let o = sweep(&["collect", sp, "--out", so, "--require-all"]);
    assert!(
        o.status.success(),
        "collect did not find every run: {}",
        text(&o)
    );
    let csv = std::fs::read_to_string(viaslurm.join("collect/table.csv")).unwrap();
    assert_eq!(csv.lines().count(), 5, "{csv}");
    assert_eq!(csv.matches(",complete,").count(), 4, "{csv}");

    // A second submit has nothing to do; after losing a run it submits only that one.
    let o = sweep(&["submit", sp, "--out", so]);
    assert!(text(&o).contains("nothing to submit"), "{}", text(&o));
    std::fs::remove_file(viaslurm.join("runs/p002-s1.mcap")).unwrap();
    let o = sweep(&["submit", sp, "--out", so]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("1 task (array 2)"), "{}", text(&o));
    wait_for(&s, &viaslurm, Duration::from_secs(300));

    // The same sweep here gives the same runs.
    run_locally(sp, &local);
    for i in 0..4 {
        let f = format!("runs/p00{i}-s1.mcap");
        same_run(&viaslurm.join(&f), &local.join(&f)).unwrap();
    }
}

#[test]
fn a_task_stopped_as_at_its_time_limit_is_resumed_by_the_next_submit_bit_identically() {
    // At its time limit Slurm sends SIGTERM to every process of the job (and SIGKILL only
    // after KillWait, 30 s here). `scancel --signal=TERM --full` delivers the same signal
    // now, without waiting a minute for the smallest limit Slurm accepts.
    if !need_slurm() {
        return;
    }
    let d = scratch("slurm-time-limit");
    // About 3 s per run on one core: long enough to be stopped mid-run.
    let s = tiny_sweep(&d, 30.0);
    let (viaslurm, local) = (d.join("slurm"), d.join("local"));
    let (sp, so) = (s.to_str().unwrap(), viaslurm.to_str().unwrap());
    let o = sweep(&["submit", sp, "--out", so]);
    assert!(o.status.success(), "{}", text(&o));
    let out = text(&o);
    let job = job_id(&out);
    // Wait until a run has simulated a while (its log reports progress), then stop the job.
    let started = Instant::now();
    while !(0..4).any(|i| {
        std::fs::read_to_string(viaslurm.join(format!("logs/p00{i}-s1.log")))
            .is_ok_and(|l| l.contains("turn "))
    }) {
        assert!(
            started.elapsed() < Duration::from_secs(120),
            "no task started"
        );
        std::thread::sleep(Duration::from_millis(200));
    }
    std::thread::sleep(Duration::from_millis(500));
    // Its exit status is not checked: scancel fails for the array's pending tasks, which
    // cannot be signalled, while it signals the running ones.
    let signalled = Command::new("scancel")
        .args(["--signal=TERM", "--full", &job])
        .output()
        .expect("scancel");
    // The stopped tasks end; the tasks not yet started run to the end.
    let after = poll(&s, &viaslurm, Duration::from_secs(300), none_queued);
    let stopped: Vec<usize> = after["tasks"]
        .as_array()
        .unwrap()
        .iter()
        .enumerate()
        .filter(|(_, t)| t["file"] == "resumable")
        .map(|(i, _)| i)
        .collect();
    assert!(
        !stopped.is_empty(),
        "no run was left resumable (scancel: {}): {}",
        text(&signalled),
        serde_json::to_string_pretty(&after).unwrap()
    );
    // The next submit sends exactly the stopped runs, which continue from their checkpoints.
    let o = sweep(&["submit", sp, "--out", so]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        text(&o).contains(&format!("{} tasks", stopped.len())),
        "{}",
        text(&o)
    );
    wait_for(&s, &viaslurm, Duration::from_secs(300));
    run_locally(sp, &local);
    // Runs never stopped are the same files; a stopped one kept its first piece and its
    // continuation ends in the uninterrupted run's state.
    for i in 0..4 {
        let f = format!("runs/p00{i}-s1.mcap");
        if stopped.contains(&i) {
            assert!(viaslurm.join(format!("runs/p00{i}-s1.seg1.mcap")).exists());
            same_end(&viaslurm.join(&f), &local.join(&f)).unwrap();
        } else {
            same_run(&viaslurm.join(&f), &local.join(&f)).unwrap();
        }
    }
}

/// `granrot-reproduce --slurm`: a tiny tier (C and F, 3 turns) goes to Slurm as a job array,
/// a task stopped as at its time limit is resumed by the next submit, and `--report-only`
/// writes the report from the files the tasks left (a stopped run as its two pieces).
#[test]
fn a_tiny_tier_of_table_one_goes_through_slurm_and_resumes_after_a_time_limit() {
    if !need_slurm() {
        return;
    }
    let d = scratch("slurm-reproduce");
    let data = d.join("data");
    let ds = data.to_str().unwrap();
    let tier = ["--runs", "C,F", "--turns", "3", "-o", ds];
    let reproduce = |extra: &[&str]| {
        let mut args: Vec<&str> = tier.to_vec();
        args.extend(extra);
        run("granrot-reproduce", &args)
    };
    let status = || text(&reproduce(&["--status"]));
    // Without --threads each run gets one thread per 2,500 grains: C and F have 4,664.
    let o = reproduce(&["--slurm", "--dry-run"]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        text(&o).contains("2 tasks (array 0-1) with 2 threads each"),
        "{}",
        text(&o)
    );
    let o = reproduce(&["--slurm"]);
    assert!(o.status.success(), "{}", text(&o));
    let out = text(&o);
    assert!(
        out.contains("2 tasks") && out.contains("granrot-reproduce --status"),
        "{out}"
    );
    let job = job_id(&out);
    let started = Instant::now();
    while !["C", "F"].iter().any(|id| {
        std::fs::read_to_string(data.join(format!("logs/{id}.log")))
            .is_ok_and(|l| l.contains("turn "))
    }) {
        assert!(
            started.elapsed() < Duration::from_secs(120),
            "no task started: {}",
            status()
        );
        std::thread::sleep(Duration::from_millis(200));
    }
    // The task runs granrot-sim with the run's own thread count.
    let started_log = ["C", "F"]
        .iter()
        .filter_map(|id| std::fs::read_to_string(data.join(format!("logs/{id}.log"))).ok())
        .find(|l| l.contains("turn "))
        .unwrap();
    assert!(started_log.contains(", 2 threads,"), "{started_log}");
    std::thread::sleep(Duration::from_millis(500));
    let _ = Command::new("scancel")
        .args(["--signal=TERM", "--full", &job])
        .output()
        .expect("scancel");
    let settled = |want: &dyn Fn(&str) -> bool| {
        let t0 = Instant::now();
        loop {
            let s = status();
            if want(&s) {
                return s;
            }
            assert!(t0.elapsed() < Duration::from_secs(300), "{s}");
            std::thread::sleep(Duration::from_millis(500));
        }
    };
    let after = settled(&|s| s.contains("0 queued") && !s.contains("running"));
    let stopped: Vec<&str> = ["C", "F"]
        .into_iter()
        .filter(|id| {
            after
                .lines()
                .any(|l| l.split_whitespace().nth(1) == Some(id) && l.contains("resumable"))
        })
        .collect();
    assert!(!stopped.is_empty(), "no run was left resumable: {after}");
    // The next submit sends exactly the stopped runs, which continue from their checkpoints.
    let o = reproduce(&["--slurm"]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        text(&o).contains(&format!("{} task", stopped.len())),
        "{}",
        text(&o)
    );
    settled(&|s| s.lines().filter(|l| l.contains(" complete ")).count() == 2);
    for id in &stopped {
        assert!(data.join(format!("runs/{id}.seg1.mcap")).exists(), "{id}");
    }
    let report = d.join("R.md");
    let rs = report.to_str().unwrap();
    let images = d.join("img");
    let o = reproduce(&[
        "--report-only",
        "-q",
        "--report",
        rs,
        "--images",
        images.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let md = std::fs::read_to_string(&report).unwrap();
    for id in ["C", "F"] {
        assert!(md.contains(&format!("| {id} | γ_bw")), "{md}");
    }
    assert!(md.contains("2 of 2 runs complete"), "{md}");
}
