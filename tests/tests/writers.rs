//! One writer per file and an interruptible setup, as granrot-sim is run: a second writer
//! (or a resume) of a file being written is refused, and SIGTERM during setup writes nothing.

use granrot_e2e::{SMALL_DRUM, bin, run, scratch, stderr};
use std::process::Command;
use std::time::{Duration, Instant};

const SIM: &str = "granrot-sim";

/// One writer per file (audit item 5): a second writer of the same file, and a resume of a file that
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

/// Setup is interruptible (audit item 1): SIGTERM while the lattice and first forces are prepared ends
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
