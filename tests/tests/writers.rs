//! One writer per file and an interruptible setup, as granrot-sim is run: a second writer
//! (or a resume) of a file being written is refused, and SIGTERM during setup writes nothing;
//! no writer of any tool replaces a file being recorded, a run file or a piece of the run
//! being continued; devices and FIFOs made in a scratch folder (never the system's) are left
//! in place; a full disk (a small tmpfs, where this user may mount one) is named.

use granrot_e2e::{SMALL_DRUM, bin, run, scratch, stderr};
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

const SIM: &str = "granrot-sim";

/// One writer per file: a second writer of the same file, and a resume of a file that
/// is being written, are refused while the first runs; the first is unharmed.
#[test]
fn a_second_writer_is_refused_and_the_first_finishes() {
    let d = scratch("one-writer");
    let f = d.join("same.mcap");
    let fs = f.to_str().unwrap();
    let mut first_args: Vec<&str> = SMALL_DRUM.to_vec();
    first_args.extend(["--turns", "40", "-o", fs]);
    let mut first = Command::new(bin(SIM)).args(&first_args).spawn().unwrap();
    // Wait until the first has the file open (its header is written).
    let t0 = Instant::now();
    while std::fs::metadata(&f).map(|m| m.len()).unwrap_or(0) == 0 {
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "first writer never started"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let dotted = d.join(".").join("same.mcap");
    let mut second_args: Vec<&str> = SMALL_DRUM.to_vec();
    second_args.extend(["--turns", "1", "-o", dotted.to_str().unwrap()]);
    let second = run(SIM, &second_args);
    let resumed = run(
        SIM,
        &[
            "--resume",
            fs,
            "--turns",
            "50",
            "-q",
            "-o",
            d.join("next.mcap").to_str().unwrap(),
        ],
    );
    let status = first.wait().unwrap();
    assert!(status.success());
    assert_eq!(second.status.code(), Some(2), "{}", stderr(&second));
    assert!(stderr(&second).contains("another process is writing"));
    assert_eq!(resumed.status.code(), Some(2), "{}", stderr(&resumed));
    assert!(stderr(&resumed).contains("still writing"));
    assert!(!d.join("next.mcap").exists());
    let r = schemas::RunReader::open(&f).unwrap();
    assert!(r.is_complete() && r.damage().is_empty());
}

/// Setup is interruptible: SIGTERM while the lattice and first forces are prepared ends
/// the process at once, with nothing written.
#[test]
fn setup_is_interruptible() {
    let d = scratch("setup-signal");
    let f = d.join("big.mcap");
    // ~1.1 million grains: about a second of setup before the first step (0.5 s for half
    // as many on a quiet 2-core machine), so the signal lands in it.
    let mut child = Command::new(bin(SIM))
        .args([
            "--preset",
            "A",
            "--length",
            "800",
            "--diameter",
            "80",
            "--turns",
            "1",
            "-q",
            "-o",
            f.to_str().unwrap(),
        ])
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(300));
    let t0 = Instant::now();
    let _ = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status();
    let status = child.wait().unwrap();
    assert!(
        t0.elapsed() < Duration::from_secs(2),
        "took {:?}",
        t0.elapsed()
    );
    assert_eq!(status.code(), Some(130));
    assert!(!f.exists(), "an interrupted setup wrote {}", f.display());
}

fn small_run(out: &Path, turns: &str) -> std::process::Output {
    let mut args: Vec<&str> = SMALL_DRUM.to_vec();
    args.extend(["--turns", turns, "--checkpoint-every", "0.1", "-o"]);
    args.push(out.to_str().unwrap());
    run(SIM, &args)
}

/// `mknod` of the kernel's character device 1:`minor` (3 null, 7 "disk always full") at `p`
/// in the scratch folder; false where this user may not make device nodes.
fn make_device(p: &Path, minor: &str) -> bool {
    Command::new("mknod")
        .arg(p)
        .args(["c", "1", minor])
        .status()
        .is_ok_and(|s| s.success())
}

#[test]
fn a_device_node_is_written_into_and_left_in_place() {
    use std::os::unix::fs::FileTypeExt;
    let d = scratch("device-node");
    let node = d.join("null");
    if !make_device(&node, "3") {
        eprintln!("skipped: cannot make a device node here (not root)");
        return;
    }
    let o = small_run(&node, "0.2");
    assert!(o.status.success(), "{}", stderr(&o));
    let m = std::fs::symlink_metadata(&node).expect("the device node is gone");
    assert!(m.file_type().is_char_device());
    // Two runs into one device at once do not exclude each other (a device has no lock).
    let mut args: Vec<&str> = SMALL_DRUM.to_vec();
    args.extend(["--turns", "3", "-o", node.to_str().unwrap()]);
    let mut first = Command::new(bin(SIM)).args(&args).spawn().unwrap();
    let second = small_run(&node, "0.2");
    assert!(second.status.success(), "{}", stderr(&second));
    assert!(first.wait().unwrap().success());
    assert!(
        std::fs::symlink_metadata(&node)
            .unwrap()
            .file_type()
            .is_char_device()
    );
}

/// Where notes and reports go can fill up without the run's file: a run whose standard
/// error cannot be written records its whole file (it did not, exit 101, when its log's
/// disk filled up); a report (or `--help`) that cannot be written to standard output fails
/// in one line with exit 1, also with standard error full too (exit 1, not a panic's 101).
#[test]
fn a_full_disk_under_the_log_costs_the_run_nothing_and_a_report_fails_cleanly() {
    use std::process::Stdio;
    let d = scratch("full-log");
    let full = d.join("full");
    if !make_device(&full, "7") {
        eprintln!("skipped: cannot make a device node here (not root)");
        return;
    }
    let sink = || Stdio::from(std::fs::OpenOptions::new().write(true).open(&full).unwrap());
    let f = d.join("run.mcap");
    let mut args: Vec<&str> = SMALL_DRUM.to_vec();
    args.extend(["--turns", "0.3", "--checkpoint-every", "0.1", "-o"]);
    args.push(f.to_str().unwrap());
    let o = Command::new(bin(SIM))
        .args(&args)
        .stderr(sink())
        .output()
        .unwrap();
    assert!(o.status.success(), "exit {:?}", o.status.code());
    let r = schemas::RunReader::open(&f).unwrap();
    assert!(r.is_complete() && r.damage().is_empty());
    assert!(r.last_checkpoint().unwrap().is_some());

    for (tool, args) in [
        (SIM, vec!["presets"]),
        (SIM, vec!["--help"]),
        ("granrot-info", vec![f.to_str().unwrap()]),
    ] {
        let o = Command::new(bin(tool))
            .args(&args)
            .stdout(sink())
            .output()
            .unwrap();
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{tool}: {err}");
        assert_eq!(err.lines().count(), 1, "{tool}: {err}");
        assert!(
            err.contains("cannot write standard output: No space left on device"),
            "{tool}: {err}"
        );
        let o = Command::new(bin(tool))
            .args(&args)
            .stdout(sink())
            .stderr(sink())
            .status()
            .unwrap();
        assert_eq!(o.code(), Some(1), "{tool} with both outputs full");
    }
}

#[test]
fn a_fifo_output_is_refused_before_any_work_and_kept() {
    use std::os::unix::fs::FileTypeExt;
    let d = scratch("fifo-output");
    let fifo = d.join("pipe");
    assert!(
        Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .unwrap()
            .success()
    );
    let o = small_run(&fifo, "0.2");
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("FIFO"), "{}", stderr(&o));
    assert!(
        std::fs::symlink_metadata(&fifo)
            .unwrap()
            .file_type()
            .is_fifo()
    );
}

#[test]
fn a_resume_never_overwrites_a_piece_of_its_own_run() {
    let d = scratch("resume-piece");
    let (p1, p2, p3) = (d.join("p1.mcap"), d.join("p2.mcap"), d.join("p3.mcap"));
    assert!(small_run(&p1, "0.3").status.success());
    let resume = |from: &Path, to: &Path, turns: &str| {
        run(
            SIM,
            &[
                "--resume",
                from.to_str().unwrap(),
                "--turns",
                turns,
                "-q",
                "-o",
                to.to_str().unwrap(),
            ],
        )
    };
    assert!(resume(&p1, &p2, "0.6").status.success());
    let before = std::fs::read(&p1).unwrap();
    let hard = d.join("hard.mcap");
    std::fs::hard_link(&p1, &hard).unwrap();
    for target in [p1.clone(), d.join(".").join("p1.mcap"), hard, p2.clone()] {
        let o = resume(&p2, &target, "0.9");
        assert_eq!(
            o.status.code(),
            Some(2),
            "{}: {}",
            target.display(),
            stderr(&o)
        );
        assert!(stderr(&o).contains("a piece of the run"), "{}", stderr(&o));
    }
    assert_eq!(std::fs::read(&p1).unwrap(), before, "p1 was changed");
    // The chain is whole, and continues into a new file.
    assert!(resume(&p2, &p3, "0.9").status.success());
    let chain = schemas::RunChain::open_discovering(&p3).unwrap();
    assert_eq!(chain.pieces().len(), 3);
}

#[test]
fn no_tool_replaces_a_file_being_recorded_or_a_run_file() {
    let d = scratch("replace-recording");
    let (src, rec) = (d.join("src.mcap"), d.join("rec.mcap"));
    assert!(small_run(&src, "0.3").status.success());
    let mut args: Vec<&str> = SMALL_DRUM.to_vec();
    args.extend(["--turns", "200", "-o", rec.to_str().unwrap()]);
    let mut recording = Command::new(bin(SIM)).args(&args).spawn().unwrap();
    let t0 = Instant::now();
    while std::fs::metadata(&rec).map(|m| m.len()).unwrap_or(0) == 0 {
        assert!(t0.elapsed() < Duration::from_secs(30), "never started");
        std::thread::sleep(Duration::from_millis(20));
    }
    let (s, r) = (src.to_str().unwrap(), rec.to_str().unwrap());
    let attempts: [(&str, Vec<&str>); 3] = [
        ("granrot-export", vec![s, "--to", "xyz", "-o", r]),
        ("granrot-spacetime", vec![s, "--csv", r]),
        ("granrot-info", vec![s, "--foxglove-layout", "-o", r]),
    ];
    for (tool, a) in &attempts {
        let o = run(tool, a);
        assert_eq!(o.status.code(), Some(2), "{tool}: {}", stderr(&o));
        assert!(
            stderr(&o).contains("recording this file"),
            "{tool}: {}",
            stderr(&o)
        );
    }
    let _ = Command::new("kill")
        .args(["-INT", &recording.id().to_string()])
        .status();
    assert_eq!(recording.wait().unwrap().code(), Some(130));
    let r2 = schemas::RunReader::open(&rec).unwrap();
    assert!(r2.is_complete() && r2.damage().is_empty());
    drop(r2);
    // Finished, it is still a run file, which no tool replaces either.
    let before = std::fs::read(&rec).unwrap();
    for (tool, a) in &attempts {
        let o = run(tool, a);
        assert_eq!(o.status.code(), Some(2), "{tool}: {}", stderr(&o));
        assert!(
            stderr(&o).contains("is a run file"),
            "{tool}: {}",
            stderr(&o)
        );
    }
    assert_eq!(std::fs::read(&rec).unwrap(), before);
}

#[test]
fn a_full_disk_at_the_start_names_the_path_and_the_reason() {
    let d = scratch("full-disk");
    let mnt = d.join("tmpfs");
    std::fs::create_dir_all(&mnt).unwrap();
    let mounted = Command::new("mount")
        .args(["-t", "tmpfs", "-o", "size=16k", "tmpfs"])
        .arg(&mnt)
        .status()
        .is_ok_and(|s| s.success());
    if !mounted {
        eprintln!("skipped: cannot mount a small tmpfs here (not root)");
        return;
    }
    // Fill it, so that the run file's first records meet a full disk.
    let _ = std::fs::write(mnt.join("fill"), vec![0u8; 16 * 1024]);
    let out = mnt.join("r.mcap");
    let o = small_run(&out, "0.2");
    let _ = Command::new("umount").arg(&mnt).status();
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(
        e.contains("r.mcap") && e.contains("No space left on device"),
        "{e}"
    );
    assert_eq!(e.lines().filter(|l| l.contains("error")).count(), 1, "{e}");
}

/// A run killed (SIGKILL) before its first checkpoint has nothing to resume, and `--resume`
/// says so, rather than naming a missing message.
#[test]
fn a_run_killed_before_its_first_checkpoint_says_there_is_nothing_to_resume() {
    let d = scratch("killed-early");
    let f = d.join("early.mcap");
    let mut args: Vec<&str> = SMALL_DRUM.to_vec();
    args.extend([
        "--turns",
        "40",
        "--checkpoint-every",
        "20",
        "-o",
        f.to_str().unwrap(),
    ]);
    let mut sim = Command::new(bin(SIM)).args(&args).spawn().unwrap();
    let t0 = Instant::now();
    while std::fs::metadata(&f).map(|m| m.len()).unwrap_or(0) == 0 {
        assert!(t0.elapsed() < Duration::from_secs(30), "never started");
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(300));
    sim.kill().unwrap();
    sim.wait().unwrap();
    let o = run(
        SIM,
        &[
            "--resume",
            f.to_str().unwrap(),
            "-o",
            d.join("next.mcap").to_str().unwrap(),
        ],
    );
    let err = stderr(&o);
    assert!(!o.status.success());
    assert!(err.contains("nothing to resume"), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(!d.join("next.mcap").exists());
}
