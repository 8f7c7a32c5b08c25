//! Running a sweep as a Slurm job array: the job script, `sbatch --array` over the runs that
//! are neither complete nor queued, and the state of each run read back from its files,
//! `squeue` and `sacct`.
//!
//! Each array task runs `granrot-sweep task <dir>/plan.json <index>`, i.e. the same
//! [`crate::runner::run_one`] as the local runner: the run writes `<stem>.part.mcap`, is
//! renamed on success, and a task stopped by its time limit (Slurm sends SIGTERM, on which
//! `granrot-sim` checkpoints and closes its file) is continued by the next submit. So a
//! second `submit` retries exactly the failed, timed-out and never-run tasks. The binaries
//! and the sweep folder must be visible at the same paths on the compute nodes (a shared
//! filesystem, as on any cluster).
//!
//! Without an accounting database `sacct` has no data; [`status`] then falls back to the
//! job-completion file of `JobCompType=jobcomp/filetxt` when there is one, and says so.

use crate::error::{CampaignError, Result, io};
use crate::runner::{self, RunState};
use crate::sweep::{Plan, duration_text, state_word, write_atomic};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The folder of the job script, the job ids and the tasks' stdout.
pub fn slurm_dir(plan: &Plan) -> PathBuf {
    plan.dir.join("slurm")
}

/// The Slurm job name of a sweep.
pub fn job_name(plan: &Plan) -> String {
    format!("granrot-{}", plan.name)
}

/// `--time` of one task: the description's, else three times the slowest run's estimate,
/// at least ten minutes.
fn time_limit(plan: &Plan) -> String {
    if let Some(t) = &plan.slurm.time {
        return t.clone();
    }
    let worst = plan
        .points
        .iter()
        .map(|p| plan.core_seconds(p) / plan.threads as f64)
        .fold(0.0, f64::max);
    let minutes = (3.0 * worst / 60.0).ceil().max(10.0) as u64;
    format!("{}:{:02}:00", minutes / 60, minutes % 60)
}

/// The batch script of the array: one task per run, index = the run's plan index.
pub fn job_script(plan: &Plan, sweep_exe: &Path, sim_exe: &Path) -> String {
    let mut s = String::from("#!/bin/bash\n");
    let dir = slurm_dir(plan);
    let mut opt = |o: String| {
        s.push_str("#SBATCH ");
        s.push_str(&o);
        s.push('\n');
    };
    opt(format!("--job-name={}", job_name(plan)));
    // The folder has no control characters (checked when the plan is made); quoting keeps
    // one with spaces a single option.
    opt(format!(
        "--output={}",
        shell_quote(&format!("{}/logs/%A_%a.out", dir.display()))
    ));
    opt("--ntasks=1".into());
    opt(format!("--cpus-per-task={}", plan.threads));
    opt(format!("--time={}", time_limit(plan)));
    if let Some(m) = &plan.slurm.mem {
        opt(format!("--mem={m}"));
    }
    if let Some(p) = &plan.slurm.partition {
        opt(format!("--partition={p}"));
    }
    for e in &plan.slurm.extra {
        opt(e.clone());
    }
    s.push_str(&format!(
        "# granrot sweep {}: written by granrot-sweep submit; one task per run of {}/plan.json.\n\
         # A task runs (or resumes) one granrot-sim run; a task that fails or times out is\n\
         # retried by the next `granrot-sweep submit`.\nset -u\n",
        plan.name,
        plan.dir.display()
    ));
    for line in &plan.slurm.setup {
        s.push_str(line);
        s.push('\n');
    }
    s.push_str(&format!(
        "export GRANROT_SIM={}\nexec {} task {} \"$SLURM_ARRAY_TASK_ID\"\n",
        shell_quote(&sim_exe.to_string_lossy()),
        shell_quote(&sweep_exe.to_string_lossy()),
        shell_quote(&plan.dir.join("plan.json").to_string_lossy())
    ));
    s
}

fn shell_quote(s: &str) -> String {
    if s.chars()
        .all(|c| c.is_ascii_alphanumeric() || "/._-+=:,%".contains(c))
    {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', "'\\''"))
    }
}

/// `0-3,7,9-10` for sorted indices.
pub fn array_ranges(indices: &[usize]) -> String {
    let mut parts = Vec::new();
    let mut i = 0;
    while i < indices.len() {
        let start = indices[i];
        let mut end = start;
        while i + 1 < indices.len() && indices[i + 1] == end + 1 {
            i += 1;
            end = indices[i];
        }
        parts.push(if start == end {
            start.to_string()
        } else {
            format!("{start}-{end}")
        });
        i += 1;
    }
    parts.join(",")
}

/// Job ids this sweep submitted, from `slurm/jobs.txt` (one `id indices unix-time` a line).
pub fn job_ids(plan: &Plan) -> Vec<String> {
    std::fs::read_to_string(slurm_dir(plan).join("jobs.txt"))
        .unwrap_or_default()
        .lines()
        .filter_map(|l| l.split_whitespace().next().map(str::to_owned))
        .filter(|id| id.chars().all(|c| c.is_ascii_digit()))
        .collect()
}

fn run(cmd: &str, args: &[&str]) -> Result<String> {
    let out = Command::new(cmd).args(args).output().map_err(|e| {
        CampaignError::Slurm(format!("cannot run {cmd}: {e}; is Slurm installed here?"))
    })?;
    if !out.status.success() {
        return Err(CampaignError::Slurm(format!(
            "{cmd} {} failed: {}",
            args.join(" "),
            String::from_utf8_lossy(&out.stderr).trim()
        )));
    }
    Ok(String::from_utf8_lossy(&out.stdout).into_owned())
}

/// Tasks of this sweep in the queue (pending or running), by plan index, from `squeue`:
/// tasks with the sweep's job name whose array job was submitted from this folder.
pub fn queued(plan: &Plan) -> Result<BTreeMap<usize, String>> {
    let ids = job_ids(plan);
    let mut m = BTreeMap::new();
    if ids.is_empty() {
        return Ok(m);
    }
    let out = run(
        "squeue",
        &["-h", "-r", "-n", &job_name(plan), "-o", "%K %T %F"],
    )?;
    for line in out.lines() {
        let f: Vec<&str> = line.split_whitespace().collect();
        if let [task, state, id] = f[..]
            && ids.iter().any(|i| i == id)
            && let Ok(i) = task.parse::<usize>()
        {
            m.insert(i, format!("{state} ({id})"));
        }
    }
    Ok(m)
}

/// What `submit` did.
#[derive(Clone, Debug, Serialize)]
pub struct Submission {
    /// The job id, or None when nothing needed submitting (or on a dry run).
    pub job_id: Option<String>,
    pub indices: Vec<usize>,
    pub script: PathBuf,
    /// Runs already complete, and runs already queued.
    pub complete: usize,
    pub queued: usize,
}

/// Write the run configs, the plan and the job script, and submit the runs that are neither
/// complete nor queued as one job array with `sbatch` (the program named `sbatch`, e.g. a
/// wrapper). With `dry_run`, writes everything but does not submit.
pub fn submit(
    plan: &Plan,
    sweep_exe: &Path,
    sim_exe: &Path,
    sbatch: &str,
    dry_run: bool,
) -> Result<Submission> {
    plan.write()?;
    let dir = slurm_dir(plan);
    std::fs::create_dir_all(dir.join("logs")).map_err(io(dir.join("logs")))?;
    let script = dir.join("job.sh");
    write_atomic(&script, job_script(plan, sweep_exe, sim_exe).as_bytes())?;
    let q = if dry_run {
        queued(plan).unwrap_or_default()
    } else {
        queued(plan)?
    };
    let mut complete = 0;
    let mut indices = Vec::new();
    for p in &plan.points {
        if runner::state(&plan.spec(p)) == RunState::Complete {
            complete += 1;
        } else if !q.contains_key(&p.index) {
            indices.push(p.index);
        }
    }
    let mut sub = Submission {
        job_id: None,
        indices,
        script: script.clone(),
        complete,
        queued: q.len(),
    };
    if sub.indices.is_empty() || dry_run {
        return Ok(sub);
    }
    let mut array = array_ranges(&sub.indices);
    if let Some(n) = plan.slurm.max_running {
        array.push_str(&format!("%{n}"));
    }
    let out = run(
        sbatch,
        &[
            "--parsable",
            &format!("--array={array}"),
            &script.to_string_lossy(),
        ],
    )?;
    // --parsable prints `id` or `id;cluster`.
    let id = out.trim().split(';').next().unwrap_or("").to_string();
    if id.is_empty() || !id.chars().all(|c| c.is_ascii_digit()) {
        return Err(CampaignError::Slurm(format!(
            "sbatch answered {:?}, expected a job id",
            out.trim()
        )));
    }
    let now = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let jobs = dir.join("jobs.txt");
    let mut text = std::fs::read_to_string(&jobs).unwrap_or_default();
    text.push_str(&format!("{id} {array} {now}\n"));
    write_atomic(&jobs, text.as_bytes())?;
    sub.job_id = Some(id);
    Ok(sub)
}

/// One run's state as `status` shows it.
#[derive(Clone, Debug, Serialize)]
pub struct TaskStatus {
    pub index: usize,
    pub name: String,
    /// complete / resumable / missing, from the files.
    pub file: String,
    /// From squeue: PENDING/RUNNING (job id), if queued.
    pub queue: Option<String>,
    /// The last finished attempt from accounting: COMPLETED/FAILED/TIMEOUT/... (job id).
    pub last_job: Option<String>,
}

/// Where the accounting data came from.
#[derive(Clone, Debug, Serialize)]
pub struct Status {
    pub tasks: Vec<TaskStatus>,
    /// One line on each source: squeue, sacct (or its fallback).
    pub notes: Vec<String>,
}

/// The state of every run: its files, the queue, and the finished attempts from `sacct`
/// (or the `jobcomp/filetxt` file when `sacct` has no data). Slurm being unreachable is a
/// note, not an error: the files alone still say what is complete.
pub fn status(plan: &Plan) -> Status {
    let mut notes = Vec::new();
    let q = match queued(plan) {
        Ok(q) => {
            notes.push(format!(
                "squeue: {} tasks of {} queued",
                q.len(),
                job_name(plan)
            ));
            q
        }
        Err(e) => {
            notes.push(format!("squeue unavailable ({e}); queue state unknown"));
            BTreeMap::new()
        }
    };
    let ids = job_ids(plan);
    let finished = if ids.is_empty() {
        notes.push("no jobs submitted from this folder (slurm/jobs.txt is empty)".into());
        BTreeMap::new()
    } else {
        match sacct(&ids) {
            Ok(m) if !m.is_empty() => {
                notes.push(format!("sacct: {} finished or running tasks", m.len()));
                m
            }
            other => {
                let why = match other {
                    Err(e) => e.to_string(),
                    Ok(_) => "no records".into(),
                };
                match jobcomp(&ids) {
                    Some((path, m)) => {
                        notes.push(format!(
                            "sacct has no data ({why}); finished tasks read from the job-completion file {}",
                            path.display()
                        ));
                        m
                    }
                    None => {
                        notes.push(format!(
                            "sacct has no data ({why}) and there is no jobcomp/filetxt file; finished attempts unknown, states from the files only"
                        ));
                        BTreeMap::new()
                    }
                }
            }
        }
    };
    let tasks = plan
        .points
        .iter()
        .map(|p| TaskStatus {
            index: p.index,
            name: p.name.clone(),
            file: state_word(&runner::state(&plan.spec(p))).into(),
            queue: q.get(&p.index).cloned(),
            last_job: finished.get(&p.index).cloned(),
        })
        .collect();
    Status { tasks, notes }
}

/// Finished attempts per array index from `sacct`, the latest job id winning.
fn sacct(ids: &[String]) -> Result<BTreeMap<usize, String>> {
    let out = run(
        "sacct",
        &[
            "-n",
            "-P",
            "-X",
            "-j",
            &ids.join(","),
            "-o",
            "JobID,State,ExitCode",
        ],
    )?;
    let mut m = BTreeMap::new();
    for line in out.lines() {
        let f: Vec<&str> = line.split('|').collect();
        if let [jobid, state, exit] = f[..]
            && let Some((job, task)) = jobid.split_once('_')
            && let Ok(i) = task.parse::<usize>()
        {
            m.insert(i, format!("{state} exit {exit} ({job})"));
        }
    }
    Ok(m)
}

/// Finished attempts from the jobcomp/filetxt file named in `scontrol show config`.
fn jobcomp(ids: &[String]) -> Option<(PathBuf, BTreeMap<usize, String>)> {
    let config = run("scontrol", &["show", "config"]).ok()?;
    let value = |key: &str| {
        config.lines().find_map(|l| {
            let (k, v) = l.split_once('=')?;
            (k.trim() == key).then(|| v.trim().to_string())
        })
    };
    if value("JobCompType")? != "jobcomp/filetxt" {
        return None;
    }
    let path = PathBuf::from(value("JobCompLoc")?);
    let text = std::fs::read_to_string(&path).ok()?;
    let mut m = BTreeMap::new();
    for line in text.lines() {
        let kv: BTreeMap<&str, &str> = line
            .split_whitespace()
            .filter_map(|w| w.split_once('='))
            .collect();
        let (Some(job), Some(task), Some(state)) = (
            kv.get("ArrayJobId"),
            kv.get("ArrayTaskId"),
            kv.get("JobState"),
        ) else {
            continue;
        };
        if !ids.iter().any(|i| i == job) {
            continue;
        }
        if let Ok(i) = task.parse::<usize>() {
            let exit = kv.get("ExitCode").copied().unwrap_or("?");
            m.insert(i, format!("{state} exit {exit} ({job})"));
        }
    }
    Some((path, m))
}

impl Status {
    /// The table `granrot-sweep status` prints.
    pub fn table(&self) -> String {
        use std::fmt::Write;
        let mut s = String::new();
        let _ = writeln!(
            s,
            "{:<6} {:<12} {:<10} {:<24} last finished attempt",
            "index", "run", "file", "queue"
        );
        let mut counts: BTreeMap<&str, usize> = BTreeMap::new();
        for t in &self.tasks {
            *counts.entry(t.file.as_str()).or_default() += 1;
            let _ = writeln!(
                s,
                "{:<6} {:<12} {:<10} {:<24} {}",
                t.index,
                t.name,
                t.file,
                t.queue.as_deref().unwrap_or("-"),
                t.last_job.as_deref().unwrap_or("-")
            );
        }
        let queued = self.tasks.iter().filter(|t| t.queue.is_some()).count();
        let _ = writeln!(
            s,
            "{} runs: {}; {} queued",
            self.tasks.len(),
            counts
                .iter()
                .map(|(k, n)| format!("{n} {k}"))
                .collect::<Vec<_>>()
                .join(", "),
            queued
        );
        for n in &self.notes {
            let _ = writeln!(s, "note: {n}");
        }
        s
    }
}

/// Human summary of a submission.
pub fn describe_submission(plan: &Plan, s: &Submission, dry_run: bool) -> String {
    let est: f64 = s
        .indices
        .iter()
        .map(|&i| plan.core_seconds(&plan.points[i]))
        .sum();
    match (&s.job_id, dry_run) {
        (_, true) => format!(
            "dry run: would submit {} tasks (array {}) of {}; {} complete, {} queued; script {}",
            s.indices.len(),
            array_ranges(&s.indices),
            plan.name,
            s.complete,
            s.queued,
            s.script.display()
        ),
        (None, _) => format!(
            "nothing to submit: {} runs complete, {} queued",
            s.complete, s.queued
        ),
        (Some(id), _) => format!(
            "submitted job {id}: {} tasks (array {}), about {:.2} core-hours ({} on one core); {} complete, {} already queued; follow with `granrot-sweep status`",
            s.indices.len(),
            array_ranges(&s.indices),
            est / 3600.0,
            duration_text(est),
            s.complete,
            s.queued
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn array_ranges_compress_runs_of_indices() {
        assert_eq!(array_ranges(&[0, 1, 2, 3, 7, 9, 10]), "0-3,7,9-10");
        assert_eq!(array_ranges(&[5]), "5");
        assert_eq!(array_ranges(&[]), "");
    }

    #[test]
    fn paths_with_spaces_are_quoted() {
        assert_eq!(shell_quote("/a/b-c.toml"), "/a/b-c.toml");
        assert_eq!(shell_quote("/a b/it's"), "'/a b/it'\\''s'");
    }
}
