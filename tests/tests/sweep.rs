//! granrot-sweep on this machine: plan, run --local (skipping complete runs, continuing a
//! killed one bit-identically), collect.

use granrot_e2e::{bin, run, same_end, same_run, scratch, stderr, text, tiny_sweep};
use std::path::Path;
use std::process::{Command, Output};
use std::time::{Duration, Instant};

fn sweep(args: &[&str]) -> Output {
    run("granrot-sweep", args)
}

#[test]
fn plan_lists_every_run_with_its_cost() {
    let d = scratch("sweep-plan");
    let s = tiny_sweep(&d, 0.2);
    let out = d.join("out");
    let o = sweep(&["plan", s.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o));
    let t = text(&o);
    assert_eq!(t.matches("missing").count(), 4, "{t}");
    assert!(t.contains("p003-s1") && t.contains("core-hours"), "{t}");
    // 0.2 turns = 503 steps at Ω = 0.5, dt = 0.005.
    assert!(t.contains(" 503 "), "{t}");
    assert!(!out.exists(), "plan must not write anything");
}

#[test]
fn a_bad_description_is_one_line_and_exit_2() {
    let d = scratch("sweep-bad");
    let s = d.join("bad.toml");
    std::fs::write(&s, "turns = 1\n[vary]\ngamma_xx = [1, 2]\n").unwrap();
    let o = sweep(&["plan", s.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let e = stderr(&o);
    assert_eq!(e.trim().lines().count(), 1, "{e}");
    assert!(e.contains("gamma_xx"), "{e}");
    let o = sweep(&["run", s.to_str().unwrap(), "-j", "1"]);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn local_run_skips_complete_runs_and_collect_finds_them_all() {
    let d = scratch("sweep-local");
    let s = tiny_sweep(&d, 0.2);
    let out = d.join("out");
    let args = |cmd: &'static str| {
        vec![
            cmd.to_string(),
            s.to_string_lossy().into_owned(),
            "--out".into(),
            out.to_string_lossy().into_owned(),
        ]
    };
    let mut run = args("run");
    run.extend(["--local".into(), "-j".into(), "2".into()]);
    let run: Vec<&str> = run.iter().map(String::as_str).collect();
    let o = sweep(&run);
    assert!(o.status.success(), "{}", text(&o));
    for i in 0..4 {
        let f = out.join(format!("runs/p00{i}-s1.mcap"));
        assert!(f.exists(), "{}", f.display());
        assert!(!out.join(format!("runs/p00{i}-s1.part.mcap")).exists());
        assert!(out.join(format!("logs/p00{i}-s1.log")).exists());
        assert!(out.join(format!("points/p00{i}-s1.toml")).exists());
    }
    let o = sweep(&run);
    assert!(o.status.success());
    assert!(
        text(&o).contains("4 complete (4 already were)"),
        "{}",
        text(&o)
    );
    let collect = args("collect");
    let mut collect: Vec<&str> = collect.iter().map(String::as_str).collect();
    collect.push("--require-all");
    let o = sweep(&collect);
    assert!(o.status.success(), "{}", text(&o));
    let csv = std::fs::read_to_string(out.join("collect/table.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().skip(1).collect();
    assert_eq!(rows.len(), 4, "{csv}");
    assert!(rows.iter().all(|r| r.contains(",complete,")), "{csv}");
    assert!(out.join("collect/phase-gamma_bw-gamma_sw.png").exists());
    // --figures svg writes the phase diagram as SVG instead.
    let svg_dir = out.join("collect-svg");
    collect.extend(["--figures", "svg", "-o", svg_dir.to_str().unwrap()]);
    let o = sweep(&collect);
    assert!(o.status.success(), "{}", text(&o));
    let svg = std::fs::read(svg_dir.join("phase-gamma_bw-gamma_sw.svg")).unwrap();
    assert!(svg.starts_with(b"<svg"));
    assert!(!svg_dir.join("phase-gamma_bw-gamma_sw.png").exists());
}

/// Children of `pid` (any thread), from /proc.
fn children(pid: u32) -> Vec<u32> {
    let mut v = Vec::new();
    if let Ok(tasks) = std::fs::read_dir(format!("/proc/{pid}/task")) {
        for t in tasks.flatten() {
            if let Ok(s) = std::fs::read_to_string(t.path().join("children")) {
                v.extend(s.split_whitespace().filter_map(|c| c.parse::<u32>().ok()));
            }
        }
    }
    v
}

fn checkpoint_turn(p: &Path) -> Option<f64> {
    let r = schemas::RunReader::open(p).ok()?;
    r.last_checkpoint().ok().flatten().map(|c| c.turn)
}

#[test]
fn a_killed_run_resumes_and_ends_as_an_uninterrupted_one() {
    let d = scratch("sweep-resume");
    // One point, long enough to be killed in the middle: 3 turns, checkpoints every 0.5.
    let s = d.join("one.toml");
    std::fs::write(
        &s,
        "name = \"one\"\npreset = \"A\"\nturns = 3\n[set]\nlength = 12\ndiameter = 10\n\
         [record]\nframe_every = 0.5\ncheckpoint_every = 0.5\nscene_every = 0\n",
    )
    .unwrap();
    let (killed, clean) = (d.join("killed"), d.join("clean"));
    let mut child = Command::new(bin("granrot-sweep"))
        .args(["run", s.to_str().unwrap(), "--local", "--out"])
        .arg(&killed)
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let part = killed.join("runs/p000-s1.part.mcap");
    let start = Instant::now();
    // Wait for a checkpoint past the first (turn 0.5), then kill granrot-sim outright.
    loop {
        if checkpoint_turn(&part).is_some_and(|t| t >= 0.99) {
            break;
        }
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "no checkpoint within 120 s"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    for c in children(child.id()) {
        let _ = Command::new("kill").args(["-9", &c.to_string()]).status();
    }
    let status = child.wait().unwrap();
    if status.success() {
        // The run finished before the kill landed: nothing to resume, the test says so.
        panic!("the run finished before it could be killed; make it longer");
    }
    assert!(
        !killed.join("runs/p000-s1.mcap").exists(),
        "half a run was renamed to its output"
    );
    let plan = sweep(&[
        "plan",
        s.to_str().unwrap(),
        "--out",
        killed.to_str().unwrap(),
    ]);
    assert!(text(&plan).contains("resumable"), "{}", text(&plan));
    let o = sweep(&[
        "run",
        s.to_str().unwrap(),
        "--local",
        "--out",
        killed.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("resumed from turn"), "{}", text(&o));
    let o = sweep(&[
        "run",
        s.to_str().unwrap(),
        "--local",
        "--out",
        clean.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    // The continued piece starts at the kept piece's checkpoint and ends bit-identical.
    let seg = killed.join("runs/p000-s1.seg1.mcap");
    assert!(seg.exists());
    same_end(
        &killed.join("runs/p000-s1.mcap"),
        &clean.join("runs/p000-s1.mcap"),
    )
    .unwrap();
    // The stitched history has every slice snapshot once: as many as the clean run's.
    let o = sweep(&[
        "collect",
        s.to_str().unwrap(),
        "--out",
        killed.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let o2 = sweep(&[
        "collect",
        s.to_str().unwrap(),
        "--out",
        clean.to_str().unwrap(),
    ]);
    let table = |dir: &Path| std::fs::read_to_string(dir.join("collect/table.csv")).unwrap();
    assert_eq!(table(&killed), table(&clean), "{}", text(&o2));
}

#[test]
fn the_same_sweep_twice_gives_the_same_runs() {
    let d = scratch("sweep-twice");
    let s = tiny_sweep(&d, 0.2);
    for (out, j) in [("a", "1"), ("b", "2")] {
        let o = sweep(&[
            "run",
            s.to_str().unwrap(),
            "--local",
            "-j",
            j,
            "--out",
            d.join(out).to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", text(&o));
    }
    for i in 0..4 {
        let f = format!("runs/p00{i}-s1.mcap");
        same_run(&d.join("a").join(&f), &d.join("b").join(&f)).unwrap();
    }
}

#[test]
fn a_shortened_sweep_keeps_longer_runs_and_analyses_them_up_to_its_turns() {
    let d = scratch("sweep-shortened");
    let long = tiny_sweep(&d, 0.4);
    let out = d.join("out");
    let o = sweep(&[
        "run",
        long.to_str().unwrap(),
        "--local",
        "-j",
        "2",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let short = tiny_sweep(&d, 0.2);
    let o = sweep(&[
        "run",
        short.to_str().unwrap(),
        "--local",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        text(&o).contains("4 complete (4 already were)"),
        "{}",
        text(&o)
    );
    let o = sweep(&[
        "collect",
        short.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let csv = std::fs::read_to_string(out.join("collect/table.csv")).unwrap();
    // last_turn is the last analysed slice snapshot: 0.2, not the files' 0.4.
    assert!(
        csv.lines().skip(1).all(|l| l.contains(",complete,0.20,")),
        "{csv}"
    );
}

/// `granrot-sweep plan` of a small description around A with `text` added (top-level keys
/// before the first table, tables after it), run in `dir`.
fn plan(dir: &Path, file: &str, text: &str) -> std::process::Output {
    let desc = dir.join(file);
    let (top, tables) = if text.starts_with('[') {
        ("", text)
    } else {
        (text, "")
    };
    std::fs::write(
        &desc,
        format!("preset = \"A\"\nturns = 1\n{top}[set]\nlength = 12\ndiameter = 10\n{tables}"),
    )
    .unwrap();
    Command::new(bin("granrot-sweep"))
        .current_dir(dir)
        .args(["plan", desc.to_str().unwrap()])
        .output()
        .unwrap()
}

/// Sweep descriptions: values of #SBATCH lines are validated, so no newline reaches the
/// job script; an output folder above the current one is refused.
#[test]
fn sweep_descriptions_cannot_inject_job_script_lines() {
    let d = scratch("sweep-injection");
    for (what, text, words) in [
        (
            "partition",
            "[slurm]\npartition = \"debug\\ntouch /tmp/pwned\"\n",
            "partition",
        ),
        ("mem", "[slurm]\nmem = \"1G\\nid\"\n", "mem"),
        ("time", "[slurm]\ntime = \"1:00\\nid\"\n", "time"),
        (
            "extra",
            "[slurm]\nextra = [\"--account=x\\nid\"]\n",
            "extra",
        ),
        ("output", "output = \"out\\nid\"\n", "control character"),
        (
            "output above",
            "output = \"../x\"\n",
            "leaves the current folder",
        ),
    ] {
        let o = plan(&d, &format!("{}.toml", what.replace(' ', "-")), text);
        assert_ne!(o.status.code(), Some(0), "{what}: accepted");
        assert!(
            stderr(&o).contains(words),
            "{what}: {:?} lacks {words:?}",
            stderr(&o)
        );
    }
    // Plans whose size would not fit in memory are refused, not allocated.
    for text in [
        "[vary]\ngamma_bw = { from = 1, to = 2, count = 1000000000000 }\n",
        "seeds = 100000000000\n",
    ] {
        let o = plan(&d, "huge.toml", text);
        assert_eq!(o.status.code(), Some(2), "{text}: {}", stderr(&o));
        assert!(stderr(&o).contains("too many") || stderr(&o).contains("more than"));
    }
}

/// `granrot-sweep <args>` run in `dir`.
fn sweep_in(dir: &Path, args: &[&str]) -> Output {
    Command::new(bin("granrot-sweep"))
        .current_dir(dir)
        .args(args)
        .output()
        .unwrap()
}

/// A stand-in for sbatch in `dir` that answers a job id and leaves `sbatch-called` behind.
fn fake_sbatch(dir: &Path) -> std::path::PathBuf {
    use std::os::unix::fs::PermissionsExt;
    let p = dir.join("fake-sbatch");
    std::fs::write(
        &p,
        format!(
            "#!/bin/sh\ntouch '{}'\necho 4242\n",
            dir.join("sbatch-called").display()
        ),
    )
    .unwrap();
    std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o755)).unwrap();
    p
}

/// A sweep in a folder whose name holds line breaks (`x<newline>touch INJECTED<newline>`)
/// would put `touch INJECTED` into the job script through its absolute paths; it is refused
/// in one line with exit 2 before anything is written or submitted.
#[test]
fn sweep_in_a_folder_named_with_a_newline_is_refused() {
    let d = scratch("sweep-newline-folder");
    let sbatch = fake_sbatch(&d);
    let evil = d.join("x\ntouch INJECTED\n");
    std::fs::create_dir(&evil).unwrap();
    tiny_sweep(&evil, 0.2);
    let sbatch = sbatch.to_str().unwrap();
    for args in [
        &["submit", "tiny.toml", "--dry-run"][..],
        &["submit", "tiny.toml", "--sbatch", sbatch],
        &["plan", "tiny.toml"],
    ] {
        let o = sweep_in(&evil, args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", text(&o));
        let e = stderr(&o);
        assert_eq!(e.trim_end().lines().count(), 1, "{args:?}: {e}");
        assert!(
            e.contains("x\\ntouch INJECTED\\n/sweep-tiny\" holds a control character"),
            "{args:?}: {e}"
        );
        assert!(
            !evil.join("sweep-tiny").exists(),
            "{args:?} wrote the sweep"
        );
        assert!(!d.join("sbatch-called").exists(), "{args:?} called sbatch");
    }
    assert!(!evil.join("INJECTED").exists() && !d.join("INJECTED").exists());
    // Any other error naming such a path is one line too.
    let missing = evil.join("missing.toml");
    let o = sweep(&["plan", missing.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let e = stderr(&o);
    assert_eq!(e.trim_end().lines().count(), 1, "{e}");
    assert!(e.contains("x\\ntouch INJECTED\\n/missing.toml"), "{e}");
}

/// A folder with spaces, quotes, `#`, `%` and `$` in its name is legal: the job script
/// quotes it, so that each line stays what it is and the task gets the exact paths.
#[test]
fn sweep_in_a_folder_with_quotes_and_spaces_gets_a_quoted_job_script() {
    let d = scratch("sweep-awkward-folder");
    let odd = d.join("a b'c #d %e $f");
    std::fs::create_dir(&odd).unwrap();
    tiny_sweep(&odd, 0.2);
    let o = sweep_in(&odd, &["submit", "tiny.toml", "--dry-run"]);
    assert!(o.status.success(), "{}", text(&o));
    let script = std::fs::read_to_string(odd.join("sweep-tiny/slurm/job.sh")).unwrap();
    for line in script.lines() {
        assert!(
            line == "#!/bin/bash"
                || line.starts_with("#SBATCH --")
                || line.starts_with("# ")
                || line == "set -u"
                || line.starts_with("export GRANROT_SIM=")
                || line.starts_with("exec "),
            "unexpected line {line:?} in\n{script}"
        );
    }
    // sbatch reads `'...'` with `\'` for a quote; `%%` is Slurm's plain `%`.
    let folder = odd.join("sweep-tiny").display().to_string();
    let want = format!(
        "#SBATCH --output='{}/slurm/logs/%A_%a.out'",
        folder.replace('%', "%%").replace('\'', "\\'")
    );
    assert!(
        script.lines().any(|l| l == want),
        "{want:?} not in\n{script}"
    );
    // The task's command, as bash reads it.
    let exec = script.lines().find(|l| l.starts_with("exec ")).unwrap();
    let o = Command::new("bash")
        .args(["-c", &exec.replacen("exec ", "printf '%s\\n' ", 1)])
        .env("SLURM_ARRAY_TASK_ID", "3")
        .output()
        .unwrap();
    let words = String::from_utf8_lossy(&o.stdout).into_owned();
    let words: Vec<&str> = words.lines().collect();
    assert_eq!(
        words[1..],
        ["task", &format!("{folder}/plan.json"), "3"],
        "{exec}"
    );
}

/// A relative `output` may not leave the current folder, also not through a symlink in it
/// that points outside: the existing part of the path is resolved before it is compared.
#[test]
fn sweep_output_through_a_symlink_out_of_the_folder_is_refused() {
    let d = scratch("sweep-symlink-out");
    let (here, outside) = (d.join("here"), d.join("outside"));
    std::fs::create_dir_all(&here).unwrap();
    std::fs::create_dir_all(&outside).unwrap();
    std::os::unix::fs::symlink("../outside", here.join("link")).unwrap();
    let desc = tiny_sweep(&here, 0.2);
    let body = std::fs::read_to_string(&desc).unwrap();
    std::fs::write(&desc, format!("output = \"link/sweep\"\n{body}")).unwrap();
    for args in [
        &["plan", "tiny.toml"][..],
        &["submit", "tiny.toml", "--dry-run"],
        &["run", "tiny.toml", "--local"],
        &["plan", "tiny.toml", "--out", "link"],
    ] {
        let o = sweep_in(&here, args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", text(&o));
        let e = stderr(&o);
        assert_eq!(e.trim_end().lines().count(), 1, "{args:?}: {e}");
        assert!(
            e.contains("leaves the current folder through a symlink"),
            "{args:?}: {e}"
        );
    }
    assert_eq!(std::fs::read_dir(&outside).unwrap().count(), 0);
    // A symlink that stays inside is fine.
    std::os::unix::fs::symlink(".", here.join("self")).unwrap();
    let o = sweep_in(&here, &["plan", "tiny.toml", "--out", "self/sweep"]);
    assert!(o.status.success(), "{}", text(&o));
}

/// Each `[slurm] extra` entry is exactly one sbatch option: two options in one entry are
/// refused (exit 2, one line naming the entry); a value with spaces stays one argument.
#[test]
fn sweep_extra_entries_are_one_option_each() {
    let d = scratch("sweep-extra");
    for (entry, words) in [
        ("--a --b", "exactly one sbatch option"),
        ("--account=geo --qos=long", "second option \"--qos=long\""),
        ("-A geo", "exactly one sbatch option"),
    ] {
        let o = plan(&d, "extra.toml", &format!("[slurm]\nextra = [{entry:?}]\n"));
        assert_eq!(o.status.code(), Some(2), "{entry:?}: {}", text(&o));
        let e = stderr(&o);
        assert_eq!(e.trim_end().lines().count(), 1, "{entry:?}: {e}");
        assert!(e.contains(&format!("extra {entry:?}")), "{entry:?}: {e}");
        assert!(e.contains(words), "{entry:?}: {e}");
    }
    let o = plan(
        &d,
        "extra.toml",
        "[slurm]\nextra = [\"--account=geo\", \"--comment=two words\"]\n",
    );
    assert!(o.status.success(), "{}", text(&o));
    let o = sweep_in(&d, &["submit", "extra.toml", "--dry-run", "--out", "sub"]);
    assert!(o.status.success(), "{}", text(&o));
    let script = std::fs::read_to_string(d.join("sub/slurm/job.sh")).unwrap();
    for line in ["#SBATCH --account=geo", "#SBATCH --comment='two words'"] {
        assert!(
            script.lines().any(|l| l == line),
            "{line:?} not in\n{script}"
        );
    }
}
