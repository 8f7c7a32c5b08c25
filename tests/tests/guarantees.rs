//! The README's guarantees, one row per case: what a user types, the exit code, the words
//! the one-line message must hold, and the files that must be left exactly as they were.
//! The cases come from an audit of bad inputs, destroyed inputs, devices, symlinks, two
//! writers, Slurm job scripts, corrupt files and non-finite numbers.

use granrot_e2e::{SMALL_DRUM, bin, run, scratch, stderr};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

/// One case of the table.
struct Case {
    name: &'static str,
    program: &'static str,
    /// Arguments; `{run}` is the fixture run file, `{dir}` the case's folder.
    args: &'static str,
    exit: i32,
    /// Words the error message must contain (case-insensitive).
    words: &'static [&'static str],
    /// Files (relative to the case's folder) whose bytes must not change; `{run}` too.
    untouched: &'static [&'static str],
    /// Most seconds the command may take (runs that never start are a failure here).
    within: f64,
}

const SIM: &str = "granrot-sim";
const SMALL: &str = "--preset A --length 12 --diameter 10 --turns 0.05 --threads 1";

fn cases() -> Vec<Case> {
    let c = |name, program, args, exit, words, untouched: &'static [&'static str]| Case {
        name,
        program,
        args,
        exit,
        words,
        untouched,
        within: 20.0,
    };
    vec![
        // 1. Runs that never start: refused from the parameters, at once.
        c(
            "density 1e300",
            SIM,
            "SMALL --density 1e300 -o {dir}/x.mcap",
            2,
            &["would place"],
            &[],
        ),
        c(
            "density 1e20",
            SIM,
            "SMALL --density 1e20 -o {dir}/x.mcap",
            2,
            &["would place"],
            &[],
        ),
        c(
            "density 1e3",
            SIM,
            "SMALL --density 1e3 -o {dir}/x.mcap",
            2,
            &["cannot be placed"],
            &[],
        ),
        c(
            "diameter 1e300",
            SIM,
            "--preset A --length 12 --diameter 1e300 -o {dir}/x.mcap",
            2,
            &["would place"],
            &[],
        ),
        // 2. Particle counts and sizes refused up front, with the count.
        c(
            "diameter 1e5",
            SIM,
            "--preset A --length 12 --diameter 1e5 -o {dir}/x.mcap",
            2,
            &["particles"],
            &[],
        ),
        c(
            "length 1e9",
            SIM,
            "--preset A --diameter 10 --length 1e9 -o {dir}/x.mcap",
            2,
            &["particles"],
            &[],
        ),
        c(
            "length 1e5 diameter 1e3",
            SIM,
            "--preset A --length 1e5 --diameter 1e3 -o {dir}/x.mcap",
            2,
            &["particles"],
            &[],
        ),
        c(
            "density 1e6",
            SIM,
            "SMALL --density 1e6 -o {dir}/x.mcap",
            2,
            &["particles"],
            &[],
        ),
        c(
            "length 1e300",
            SIM,
            "--preset A --diameter 10 --length 1e300 -o {dir}/x.mcap",
            2,
            &["particles"],
            &[],
        ),
        c(
            "max particles",
            SIM,
            "--preset A --turns 0.05 --max-particles 1000 -o {dir}/x.mcap",
            2,
            &["--max-particles 1000", "particles"],
            &[],
        ),
        c(
            "threads 100000",
            SIM,
            "--preset A --length 12 --diameter 10 --turns 0.05 --threads 100000 -o {dir}/x.mcap",
            2,
            &["threads", "1024"],
            &[],
        ),
        c(
            "slice width 1e-6",
            SIM,
            "SMALL --slice-width 1e-6 -o {dir}/x.mcap",
            2,
            &["slice_width", "slices"],
            &[],
        ),
        c(
            "precision 1e-300",
            SIM,
            "SMALL --precision 1e-300 -o {dir}/keep.mcap",
            2,
            &["precision"],
            &["keep.mcap"],
        ),
        // 3. Outputs that are inputs, by any path.
        c(
            "resume onto itself",
            SIM,
            "--resume {run} -o {dir}/../run.mcap --turns 0.5",
            2,
            &["resume"],
            &["{run}"],
        ),
        c(
            "resume onto a symlink of itself",
            SIM,
            "--resume {run} -o {dir}/link.mcap --turns 0.5",
            2,
            &["resume"],
            &["{run}"],
        ),
        c(
            "resume onto a hard link of itself",
            SIM,
            "--resume {run} -o {dir}/hard.mcap --turns 0.5",
            2,
            &["resume"],
            &["{run}"],
        ),
        c(
            "render onto its input",
            "granrot-render",
            "{run} -o {run}",
            2,
            &["is the input"],
            &["{run}"],
        ),
        c(
            "spacetime onto its input",
            "granrot-spacetime",
            "{run} -o {dir}/../run.mcap",
            2,
            &["is the input"],
            &["{run}"],
        ),
        c(
            "spacetime csv onto its input",
            "granrot-spacetime",
            "{run} --csv {dir}/link.mcap",
            2,
            &["is the input"],
            &["{run}"],
        ),
        c(
            "export xyz onto its input",
            "granrot-export",
            "{run} --to xyz -o {dir}/hard.mcap",
            2,
            &["is the input"],
            &["{run}"],
        ),
        c(
            "export npz onto its input",
            "granrot-export",
            "{run} --to npz -o {dir}/../run.mcap",
            2,
            &["is the input"],
            &["{run}"],
        ),
        c(
            "profile csv onto its input",
            "granrot-profile",
            "{run} --csv {run}",
            2,
            &["is the input"],
            &["{run}"],
        ),
        c(
            "merges overlay onto its input",
            "granrot-merges",
            "{run} --overlay {run}",
            2,
            &["is the input"],
            &["{run}"],
        ),
        // 4. Write through symlinks and into devices; failures leave nothing behind.
        c(
            "export to /dev/full",
            "granrot-export",
            "{run} --to xyz -o /dev/full",
            1,
            &["/dev/full", "no space left"],
            &[],
        ),
        c(
            "render to /dev/full",
            "granrot-render",
            "{run} -o /dev/full",
            1,
            &["/dev/full", "no space left"],
            &[],
        ),
        c(
            "export into a missing folder",
            "granrot-export",
            "{run} --to xyz -o {dir}/missing/a.xyz",
            2,
            &["missing", "no such file"],
            &[],
        ),
        c(
            "vtk into a file",
            "granrot-export",
            "{run} --to vtk -o {dir}/keep.mcap",
            2,
            &["not a folder"],
            &["keep.mcap"],
        ),
        // No tool replaces a run file (the corrupt copy is one, and not an input).
        c(
            "export over a run file",
            "granrot-export",
            "{run} --to xyz -o {dir}/corrupt.mcap",
            2,
            &["is a run file"],
            &["corrupt.mcap"],
        ),
        c(
            "space-time CSV over a run file",
            "granrot-spacetime",
            "{run} --csv {dir}/corrupt.mcap",
            2,
            &["is a run file"],
            &["corrupt.mcap"],
        ),
        c(
            "layout over a run file",
            "granrot-info",
            "{run} --foxglove-layout -o {dir}/corrupt.mcap",
            2,
            &["is a run file"],
            &["corrupt.mcap"],
        ),
        // 7. Corruption is reported as corruption and the rest is read.
        c(
            "info on a corrupt chunk",
            "granrot-info",
            "{dir}/corrupt.mcap",
            0,
            &["corrupt chunk"],
            &["corrupt.mcap"],
        ),
        c(
            "bands on a corrupt chunk",
            "granrot-bands",
            "{dir}/corrupt.mcap",
            0,
            &["corrupt chunk"],
            &["corrupt.mcap"],
        ),
        c(
            "a directory as input",
            "granrot-info",
            "{dir}",
            2,
            &["is a directory"],
            &[],
        ),
        c(
            "a missing input, said once",
            "granrot-info",
            "{dir}/nothere.mcap",
            2,
            &["no such file"],
            &[],
        ),
        c(
            "not an MCAP file",
            "granrot-bands",
            "{dir}/keep.mcap",
            1,
            &["not an mcap file"],
            &["keep.mcap"],
        ),
        // 8. Non-finite numbers are refused, and -inf is a value, not a flag.
        c(
            "outcome budget NaN",
            "granrot-accuracy",
            "outcomes --plan --budget NaN -o {dir}/o",
            2,
            &["not a finite number"],
            &[],
        ),
        c(
            "reproduce turns 1e300",
            "granrot-reproduce",
            "--plan --turns 1e300",
            2,
            &["longer than any run"],
            &[],
        ),
        c(
            "render turn inf",
            "granrot-render",
            "{run} --turn inf -o {dir}/a.png",
            2,
            &["not a finite number"],
            &[],
        ),
        c(
            "render turn NaN",
            "granrot-render",
            "{run} --turn NaN -o {dir}/a.png",
            2,
            &["not a finite number"],
            &[],
        ),
        c(
            "render turn -inf",
            "granrot-render",
            "{run} --turn -inf -o {dir}/a.png",
            2,
            &["not a finite number"],
            &[],
        ),
        c(
            "profile at NaN",
            "granrot-profile",
            "{run} --at NaN -o {dir}/a.png",
            2,
            &["not a finite number"],
            &[],
        ),
        c(
            "export from -inf",
            "granrot-export",
            "{run} --to xyz --from -inf -o {dir}/a.xyz",
            2,
            &["not a finite number"],
            &[],
        ),
        c(
            "sim length -inf",
            SIM,
            "--preset A --length -inf -o {dir}/x.mcap",
            2,
            &["length"],
            &[],
        ),
    ]
}

/// The fixture: a finished small run, a symlink and a hard link to it, a non-MCAP file and
/// a copy with one chunk's bytes flipped in the middle of the file.
fn fixture(dir: &Path) -> PathBuf {
    let run_file = dir.join("run.mcap");
    let mut args: Vec<&str> = SMALL_DRUM.to_vec();
    let f = run_file.to_str().unwrap().to_string();
    // A checkpoint (and so a chunk) every half turn: a corrupt chunk in the middle leaves
    // chunks on both sides.
    args.extend(["--turns", "3", "--checkpoint-every", "0.5", "-o", &f]);
    let o = run(SIM, &args);
    assert!(o.status.success(), "{}", stderr(&o));
    run_file
}

fn corrupt_copy(run_file: &Path, out: &Path) {
    let r = schemas::RunReader::open(run_file).unwrap();
    assert!(r.is_complete());
    drop(r);
    let mut bytes = std::fs::read(run_file).unwrap();
    // The chunk records (opcode 0x06) of the data section, after the 8-byte magic.
    let mut chunks = Vec::new();
    let mut pos = 8;
    while pos + 9 <= bytes.len() {
        let len = u64::from_le_bytes(bytes[pos + 1..pos + 9].try_into().unwrap()) as usize;
        match bytes[pos] {
            0x06 => chunks.push((pos, len)),
            0x0f => break,
            _ => {}
        }
        pos += 9 + len;
    }
    assert!(chunks.len() >= 3, "only {} chunks", chunks.len());
    // Flip bytes in the compressed data at the end of the middle chunk's body.
    let (at, len) = chunks[chunks.len() / 2];
    let end = at + 9 + len;
    for b in &mut bytes[end - 40..end - 8] {
        *b ^= 0x5a;
    }
    std::fs::write(out, bytes).unwrap();
}

fn expand(args: &str, run_file: &Path, dir: &Path) -> Vec<String> {
    args.replace("SMALL", SMALL)
        .split_whitespace()
        .map(|a| {
            a.replace("{run}", run_file.to_str().unwrap())
                .replace("{dir}", dir.to_str().unwrap())
        })
        .collect()
}

#[test]
fn every_guarantee_of_the_table_holds() {
    let root = scratch("guarantees");
    let run_file = fixture(&root);
    let mut failures = Vec::new();
    for case in cases() {
        let dir = root.join(case.name.replace(' ', "-"));
        std::fs::create_dir_all(&dir).unwrap();
        std::os::unix::fs::symlink(&run_file, dir.join("link.mcap")).unwrap();
        std::fs::hard_link(&run_file, dir.join("hard.mcap")).unwrap();
        std::fs::write(dir.join("keep.mcap"), b"a user's file, not a run\n").unwrap();
        corrupt_copy(&run_file, &dir.join("corrupt.mcap"));
        let watched: Vec<(PathBuf, Vec<u8>)> = case
            .untouched
            .iter()
            .map(|f| {
                let p = if *f == "{run}" {
                    run_file.clone()
                } else {
                    dir.join(f)
                };
                let bytes = std::fs::read(&p).unwrap();
                (p, bytes)
            })
            .collect();
        let args = expand(case.args, &run_file, &dir);
        let started = Instant::now();
        let o = Command::new(bin(case.program))
            .args(&args)
            .output()
            .unwrap();
        let took = started.elapsed();
        let err = stderr(&o).to_lowercase();
        let code = o.status.code().unwrap_or(-1);
        let mut wrong = Vec::new();
        if code != case.exit {
            wrong.push(format!("exit {code}, expected {}", case.exit));
        }
        for w in case.words {
            if !err.contains(&w.to_lowercase()) {
                wrong.push(format!("no {w:?} in the message"));
            }
        }
        if case.exit != 0 && err.lines().filter(|l| l.contains("error")).count() != 1 {
            wrong.push("not exactly one error line".into());
        }
        if err.contains("panicked") {
            wrong.push("panicked".into());
        }
        if took > Duration::from_secs_f64(case.within) {
            wrong.push(format!("took {took:?}"));
        }
        for (p, before) in &watched {
            if std::fs::read(p).ok().as_ref() != Some(before) {
                wrong.push(format!("{} changed", p.display()));
            }
        }
        // Nothing half-written: no temporary files and no empty outputs of refused cases.
        for e in std::fs::read_dir(&dir).unwrap().flatten() {
            let n = e.file_name().to_string_lossy().into_owned();
            if n.contains(".tmp-") || n.starts_with(".granrot-probe") {
                wrong.push(format!("left {n} behind"));
            }
            if case.exit == 2 && (n == "x.mcap" || n == "a.png" || n == "a.xyz") {
                wrong.push(format!("a refused command wrote {n}"));
            }
        }
        if !wrong.is_empty() {
            failures.push(format!(
                "{}: {} (args {:?}; stderr {:?})",
                case.name,
                wrong.join("; "),
                args,
                err.trim()
            ));
        }
    }
    assert!(failures.is_empty(), "\n{}", failures.join("\n"));
}
