//! Running the `granrot-sim` runs of a campaign on this machine: which runs are complete,
//! which can be continued from a checkpoint, and a bounded pool that runs the rest.
//!
//! No physics lives here: every run is a `granrot-sim` process (the model of Rapaport,
//! Phys. Rev. E 65, 061306 (2002), Eqs. (1)-(3), is in `sim`). What this module guarantees is
//! the bookkeeping around those processes:
//!
//! - A run writes into a temporary file, `<stem>.part.mcap` beside its output, and that file
//!   is renamed to the output only when `granrot-sim` exited 0 and the file is complete up to
//!   the requested turn. So a file at the output path is never half written.
//! - A run that was stopped (SIGINT/SIGTERM: `granrot-sim` writes a checkpoint and a complete
//!   file, exit 130) or killed outright (the file is readable up to its last flushed chunk,
//!   which holds the last checkpoint) is continued next time with `granrot-sim --resume`.
//!   `--resume FILE -o NEW` writes a *new* file that starts at FILE's last checkpoint, so the
//!   stopped file is kept as a segment, `<stem>.seg<k>.mcap`, and [`segments`] lists the
//!   pieces of a run's history in order (the resumed trajectory is bit-identical, so the
//!   pieces join without a seam; a piece's messages from the next piece's first step on are
//!   duplicates and are dropped by readers of the history).
//! - Each attempt appends `granrot-sim`'s stderr (its progress lines and summary) to
//!   `<log_dir>/<name>.log`.

use crate::error::{CampaignError, Result, io};
use schemas::RunReader;
use std::fs::OpenOptions;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Instant, SystemTime, UNIX_EPOCH};

/// One granrot-sim run of a campaign.
#[derive(Clone, Debug, PartialEq)]
pub struct RunSpec {
    /// Unique in the campaign, used for log file names.
    pub name: String,
    /// Final .mcap path.
    pub output: PathBuf,
    /// granrot-sim arguments except -o/--output, -q, --threads/-j.
    pub args: Vec<String>,
    /// The turn the run must reach to count as complete.
    pub turns: f64,
}

/// Where a run stands, judged from its files alone.
#[derive(Clone, Debug, PartialEq)]
pub enum RunState {
    /// The output is complete and reaches the requested turn.
    Complete,
    /// A checkpointed partial file exists (`from` is the file the run continues from, `turn`
    /// its last checkpoint).
    Resumable { from: PathBuf, turn: f64 },
    /// Nothing to continue from: the run starts afresh.
    Missing,
}

pub use schemas::chain::{partial_path, segment_path};

/// The existing stopped pieces `<stem>.seg1.mcap`, `<stem>.seg2.mcap`, ... in order.
fn existing_segments(output: &Path) -> Vec<PathBuf> {
    (1..)
        .map(|k| segment_path(output, k))
        .take_while(|p| p.exists())
        .collect()
}

/// The files holding a run's history, oldest first: its stopped pieces, then the output.
/// Empty when the run is not [`RunState::Complete`].
pub fn segments(spec: &RunSpec) -> Vec<PathBuf> {
    if state(spec) != RunState::Complete {
        return Vec::new();
    }
    let mut v = existing_segments(&spec.output);
    v.push(spec.output.clone());
    v
}

/// The files holding a run's history so far, oldest first, whether or not it is complete:
/// its stopped pieces, then the output or the partial file (whichever exists). Empty when the
/// run never started.
pub fn history(spec: &RunSpec) -> Vec<PathBuf> {
    if state(spec) == RunState::Complete {
        return segments(spec);
    }
    let mut v = existing_segments(&spec.output);
    for p in [spec.output.clone(), partial_path(&spec.output)] {
        if reached(&p).is_some_and(|r| r.checkpoint.is_some()) {
            v.push(p);
        }
    }
    v
}

/// What a file says about how far its run got.
struct Reached {
    complete: bool,
    /// Last checkpoint: step and turn.
    checkpoint: Option<(u64, f64)>,
    steps_per_turn: f64,
}

fn reached(path: &Path) -> Option<Reached> {
    if !path.exists() {
        return None;
    }
    let r = RunReader::open(path).ok()?;
    let checkpoint = r.last_checkpoint().ok().flatten().map(|c| (c.step, c.turn));
    Some(Reached {
        complete: r.is_complete(),
        checkpoint,
        steps_per_turn: r.metadata().steps_per_turn,
    })
}

/// True when a checkpoint at `turn` is the end of a run of `turns` (granrot-sim rounds the
/// length to the nearest step, so the last step may fall up to half a step short).
fn reaches(turn: f64, turns: f64, steps_per_turn: f64) -> bool {
    let tol = if steps_per_turn > 0.0 {
        0.5 / steps_per_turn
    } else {
        0.0
    };
    turn + tol + 1e-9 >= turns
}

/// Where `spec` stands: [`RunState::Complete`] when its output is complete and its last
/// checkpoint reaches `turns` (granrot-sim always checkpoints the last step); else
/// [`RunState::Resumable`] from the partial file, an output that is too short, or the last
/// stopped piece, whichever has the latest checkpoint; else [`RunState::Missing`].
pub fn state(spec: &RunSpec) -> RunState {
    if finished(&spec.output, spec.turns) {
        return RunState::Complete;
    }
    let out = reached(&spec.output);
    let mut best: Option<(u64, f64, PathBuf)> = None;
    let mut consider = |path: PathBuf, r: Option<Reached>| {
        if let Some((step, turn)) = r.and_then(|r| r.checkpoint)
            && best.as_ref().is_none_or(|b| step > b.0)
        {
            best = Some((step, turn, path));
        }
    };
    if let Some(last) = existing_segments(&spec.output).pop() {
        let r = reached(&last);
        consider(last, r);
    }
    consider(spec.output.clone(), out);
    let part = partial_path(&spec.output);
    let r = reached(&part);
    consider(part, r);
    match best {
        Some((_, turn, from)) => RunState::Resumable { from, turn },
        None => RunState::Missing,
    }
}

/// The `granrot-sim` binary: `$GRANROT_SIM`, else `granrot-sim` beside the running executable
/// (or one folder up, for test executables in `target/<profile>/deps/`), else on `PATH`.
pub fn sim_binary() -> Result<PathBuf> {
    let name = format!("granrot-sim{}", std::env::consts::EXE_SUFFIX);
    if let Some(p) = std::env::var_os("GRANROT_SIM") {
        let p = PathBuf::from(p);
        return if p.is_file() {
            Ok(p)
        } else {
            Err(CampaignError::SimBinary(format!(
                "$GRANROT_SIM = {} is not a file; point it at a built granrot-sim or unset it",
                p.display()
            )))
        };
    }
    if let Ok(exe) = std::env::current_exe() {
        let mut dir = exe.parent();
        for _ in 0..2 {
            if let Some(d) = dir {
                let p = d.join(&name);
                if p.is_file() {
                    return Ok(p);
                }
                dir = d.parent();
            }
        }
    }
    if let Some(path) = std::env::var_os("PATH") {
        for d in std::env::split_paths(&path) {
            let p = d.join(&name);
            if p.is_file() {
                return Ok(p);
            }
        }
    }
    Err(CampaignError::SimBinary(
        "not found beside this program nor on PATH; build it (`cargo build --release`) or set $GRANROT_SIM"
            .into(),
    ))
}

/// What happened to one run.
#[derive(Clone, Debug, PartialEq)]
pub struct Outcome {
    pub name: String,
    /// The run was already complete and did not run.
    pub skipped: bool,
    /// The output is complete now.
    pub ok: bool,
    /// Wall time of this attempt (0 when skipped).
    pub wall_seconds: f64,
    /// One line: what was done, or why it failed.
    pub message: String,
}

/// The granrot-sim arguments of the next attempt at `spec` and what the attempt is.
struct Attempt {
    args: Vec<String>,
    what: String,
}

fn prepare(spec: &RunSpec, threads: usize) -> Result<Option<Attempt>> {
    let part = partial_path(&spec.output);
    let common = [
        "-o".to_string(),
        part.to_string_lossy().into_owned(),
        "--threads".into(),
        threads.to_string(),
    ];
    match state(spec) {
        RunState::Complete => Ok(None),
        RunState::Missing => {
            remove_if_exists(&part)?;
            let mut args = spec.args.clone();
            args.extend(common);
            Ok(Some(Attempt {
                args,
                what: "fresh run".into(),
            }))
        }
        RunState::Resumable { from, .. } if from == part && finished(&part, spec.turns) => {
            // An earlier attempt got there but was not renamed (its runner died first, or
            // the sweep was shortened).
            std::fs::rename(&part, &spec.output).map_err(io(&part))?;
            Ok(None)
        }
        RunState::Resumable { from, turn } => {
            let segs = existing_segments(&spec.output);
            // Resume from a stopped piece as is; a partial or too-short output first becomes
            // the next piece, so the history before its checkpoint is kept.
            let source = if segs.last() == Some(&from) {
                from
            } else {
                let next = segment_path(&spec.output, segs.len() + 1);
                std::fs::rename(&from, &next).map_err(io(&from))?;
                next
            };
            remove_if_exists(&part)?;
            let mut args = vec![
                "--resume".to_string(),
                source.to_string_lossy().into_owned(),
                "--turns".into(),
                spec.turns.to_string(),
            ];
            args.extend(common);
            Ok(Some(Attempt {
                args,
                what: format!("resumed from turn {turn:.2} of {}", source.display()),
            }))
        }
    }
}

/// The first of the run's files (partial, output, stopped pieces) that a writer holds locked.
fn being_written(spec: &RunSpec) -> Option<PathBuf> {
    [partial_path(&spec.output), spec.output.clone()]
        .into_iter()
        .chain(existing_segments(&spec.output))
        .find(|p| schemas::writer::being_written(p))
}

/// The file is complete (closed by its writer) and its last checkpoint reaches `turns`.
fn finished(path: &Path, turns: f64) -> bool {
    reached(path).is_some_and(|r| {
        r.complete
            && r.checkpoint
                .is_some_and(|(_, t)| reaches(t, turns, r.steps_per_turn))
    })
}

fn remove_if_exists(p: &Path) -> Result<()> {
    match std::fs::remove_file(p) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(io(p)(e)),
        _ => Ok(()),
    }
}

/// The last non-empty line of a log, for a one-line failure message.
fn last_line(log: &Path) -> String {
    std::fs::read_to_string(log)
        .ok()
        .and_then(|s| {
            s.lines()
                .rev()
                .find(|l| !l.trim().is_empty())
                .map(str::to_owned)
        })
        .unwrap_or_default()
}

/// Run (or continue) one spec to completion with `granrot-sim` at `sim`, appending its stderr
/// to `log_dir/<name>.log`. A complete spec is skipped. Errors are only for bookkeeping that
/// failed (cannot create the log, rename a file); a failed simulation is an [`Outcome`] with
/// `ok = false`.
pub fn run_one(spec: &RunSpec, threads: usize, log_dir: &Path, sim: &Path) -> Result<Outcome> {
    let mut outcome = Outcome {
        name: spec.name.clone(),
        skipped: false,
        ok: false,
        wall_seconds: 0.0,
        message: String::new(),
    };
    // Another process (a second runner of the same campaign) writing one of the run's files:
    // moving or removing it would take the file from under its writer. Nothing is touched,
    // the log included.
    if let Some(busy) = being_written(spec) {
        outcome.message = format!(
            "{} is being written by another process (another runner of this campaign?); \
             left alone, run again once it has stopped",
            busy.display()
        );
        return Ok(outcome);
    }
    let Some(attempt) = prepare(spec, threads)? else {
        outcome.skipped = true;
        outcome.ok = true;
        outcome.message = "already complete".into();
        return Ok(outcome);
    };
    if let Some(dir) = spec.output.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(io(dir))?;
    }
    std::fs::create_dir_all(log_dir).map_err(io(log_dir))?;
    let log_path = log_dir.join(format!("{}.log", spec.name));
    let mut log = OpenOptions::new()
        .create(true)
        .append(true)
        .open(&log_path)
        .map_err(io(&log_path))?;
    let now = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    writeln!(
        log,
        "== granrot-campaign: {} at unix time {now}: {} {}",
        attempt.what,
        sim.display(),
        attempt.args.join(" ")
    )
    .map_err(io(&log_path))?;
    let err_log = log.try_clone().map_err(io(&log_path))?;
    let start = Instant::now();
    let status = Command::new(sim)
        .args(&attempt.args)
        .stdin(Stdio::null())
        .stdout(Stdio::from(log.try_clone().map_err(io(&log_path))?))
        .stderr(Stdio::from(err_log))
        .status()
        .map_err(|e| CampaignError::SimBinary(format!("cannot start {}: {e}", sim.display())))?;
    outcome.wall_seconds = start.elapsed().as_secs_f64();
    let part = partial_path(&spec.output);
    match status.code() {
        Some(0) => {
            std::fs::rename(&part, &spec.output).map_err(io(&part))?;
            if state(spec) == RunState::Complete {
                outcome.ok = true;
                outcome.message = format!("done ({})", attempt.what);
            } else {
                outcome.message = format!(
                    "granrot-sim exited 0 but {} does not reach turn {}; see {}",
                    spec.output.display(),
                    spec.turns,
                    log_path.display()
                );
            }
        }
        Some(130) => {
            outcome.message = format!(
                "interrupted; run again to resume from its checkpoint (log {})",
                log_path.display()
            );
        }
        code => {
            let how = code.map_or_else(|| "was killed".to_string(), |c| format!("exited {c}"));
            outcome.message = format!(
                "granrot-sim {how}: {} (log {})",
                last_line(&log_path),
                log_path.display()
            );
        }
    }
    let _ = writeln!(
        log,
        "== granrot-campaign: {} after {:.1} s: {}",
        if outcome.ok { "ok" } else { "FAILED" },
        outcome.wall_seconds,
        outcome.message
    );
    Ok(outcome)
}

/// Runs the missing/resumable specs with at most `jobs` at a time, each with `threads` worker
/// threads, logging each run's stderr to log_dir/<name>.log; complete ones are skipped. A run
/// writes into a temporary name and is renamed to `output` only when it succeeded, so a
/// complete-looking file is never half written; a killed run is continued with
/// `granrot-sim --resume` next time. Outcomes are in the order of `specs`. With `progress`,
/// a bar on a terminal stderr, else one line on stderr per finished run.
pub fn run_local(
    specs: &[RunSpec],
    jobs: usize,
    threads: usize,
    log_dir: &Path,
    progress: bool,
) -> Result<Vec<Outcome>> {
    check_unique(specs)?;
    let sim = sim_binary()?;
    let jobs = jobs.clamp(1, specs.len().max(1));
    let bar = progress.then(|| {
        let b = indicatif::ProgressBar::new(specs.len() as u64);
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "{bar:30.cyan/blue} {pos}/{len} runs  {elapsed_precise}  {msg}",
            )
            .expect("valid template"),
        );
        b
    });
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<Result<Outcome>>>> =
        Mutex::new((0..specs.len()).map(|_| None).collect());
    std::thread::scope(|s| {
        for _ in 0..jobs {
            s.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::SeqCst);
                    let Some(spec) = specs.get(i) else { break };
                    let r = run_one(spec, threads, log_dir, &sim);
                    if let Some(b) = &bar {
                        b.inc(1);
                        if let Ok(o) = &r {
                            // A bar on a terminal; one line per run in a log file.
                            if b.is_hidden() && !o.skipped {
                                cmdline::note!(
                                    "[{}/{}] {} {} in {:.0} s: {}",
                                    b.position(),
                                    specs.len(),
                                    o.name,
                                    short(o),
                                    o.wall_seconds,
                                    o.message
                                );
                            } else if !o.ok {
                                b.println(format!("{}: {}", o.name, o.message));
                            }
                            b.set_message(format!("last: {} {}", o.name, short(o)));
                        }
                    }
                    results.lock().expect("no panics while holding the lock")[i] = Some(r);
                }
            });
        }
    });
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    results
        .into_inner()
        .expect("no panics while holding the lock")
        .into_iter()
        .map(|r| r.expect("every spec was taken by a worker"))
        .collect()
}

fn short(o: &Outcome) -> &'static str {
    match (o.skipped, o.ok) {
        (true, _) => "skipped",
        (false, true) => "ok",
        (false, false) => "FAILED",
    }
}

/// Names are log file names and outputs are files: both must be unique in a campaign.
fn check_unique(specs: &[RunSpec]) -> Result<()> {
    let mut names = std::collections::BTreeSet::new();
    let mut outputs = std::collections::BTreeSet::new();
    for s in specs {
        if s.name.is_empty() || s.name.contains(['/', '\\']) {
            return Err(CampaignError::Invalid(format!(
                "run name {:?} cannot be a log file name; use letters, digits, - and _",
                s.name
            )));
        }
        if !names.insert(&s.name) {
            return Err(CampaignError::Invalid(format!(
                "two runs are named {:?}; names must be unique",
                s.name
            )));
        }
        if !outputs.insert(&s.output) {
            return Err(CampaignError::Invalid(format!(
                "two runs write {}; outputs must be unique",
                s.output.display()
            )));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(dir: &Path) -> RunSpec {
        RunSpec {
            name: "p".into(),
            output: dir.join("p.mcap"),
            args: vec![],
            turns: 1.0,
        }
    }

    #[test]
    fn temporary_names_sit_beside_the_output() {
        let o = Path::new("/x/sweep/p0007.mcap");
        assert_eq!(partial_path(o), Path::new("/x/sweep/p0007.part.mcap"));
        assert_eq!(segment_path(o, 2), Path::new("/x/sweep/p0007.seg2.mcap"));
    }

    #[test]
    fn no_files_is_missing_and_garbage_is_not_complete() {
        let dir = std::env::temp_dir().join(format!("granrot-runner-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let s = spec(&dir);
        assert_eq!(state(&s), RunState::Missing);
        std::fs::write(&s.output, b"not an mcap file").unwrap();
        std::fs::write(partial_path(&s.output), b"nor this").unwrap();
        assert_eq!(state(&s), RunState::Missing);
        assert!(segments(&s).is_empty());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn files_being_written_by_another_process_are_left_alone() {
        let dir = std::env::temp_dir().join(format!("granrot-runner-busy-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let s = spec(&dir);
        let part = partial_path(&s.output);
        std::fs::write(&part, b"a run's first bytes").unwrap();
        // The writer's lock, held as a running granrot-sim holds it (flock conflicts between
        // two opens of the file, in one process as in two).
        let lock = schemas::writer::lock_output(&part).unwrap();
        let o = run_one(
            &s,
            1,
            &dir.join("logs"),
            Path::new("/nonexistent/granrot-sim"),
        )
        .unwrap();
        assert!(!o.ok && !o.skipped, "{o:?}");
        assert!(
            o.message.contains("being written by another process"),
            "{}",
            o.message
        );
        assert_eq!(std::fs::read(&part).unwrap(), b"a run's first bytes");
        assert!(!dir.join("logs").exists(), "the log was touched");
        assert!(!segment_path(&s.output, 1).exists());
        drop(lock);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn the_last_step_may_fall_half_a_step_short() {
        let spt = 2513.274;
        assert!(reaches(2513.0 / spt, 1.0, spt));
        assert!(!reaches(2512.0 / spt, 1.0, spt));
        assert!(reaches(3.0, 2.5, spt));
    }

    #[test]
    fn duplicate_names_are_refused() {
        let a = spec(Path::new("/tmp"));
        let mut b = a.clone();
        b.output = "/tmp/q.mcap".into();
        assert!(check_unique(&[a.clone(), b]).is_err());
        let mut c = a.clone();
        c.name = "q".into();
        assert!(check_unique(&[a.clone(), c]).is_err());
    }
}
