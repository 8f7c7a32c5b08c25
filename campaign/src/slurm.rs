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
use crate::sweep::{
    Plan, Point, check_name, duration_text, extra_option, script_path, state_word, write_atomic,
};
use cmdline::{Align, Table};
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

/// `--time` of the tasks of `points`: the description's, else three times the slowest one's
/// estimate on its threads, at least ten minutes.
fn time_limit<'a>(plan: &Plan, points: impl IntoIterator<Item = &'a Point>) -> String {
    if let Some(t) = &plan.slurm.time {
        return t.clone();
    }
    let worst = points
        .into_iter()
        .map(|p| plan.core_seconds(p) / plan.threads_of(p) as f64)
        .fold(0.0, f64::max);
    let minutes = (3.0 * worst / 60.0).ceil().max(10.0) as u64;
    format!("{}:{:02}:00", minutes / 60, minutes % 60)
}

/// The batch script of the array: one task per run, index = the run's plan index.
///
/// Every value that reaches the script is checked or quoted here, whatever made the plan:
/// the folder and both binaries must be plain paths (UTF-8, no control characters: a line
/// break would end a line of the script and run the rest as a command), the name is
/// letters, digits, `-` and `_`, and the `[slurm]` values pass [`SlurmOptions::check`]
/// (partition, time, memory, one option per `extra` entry). Values of `#SBATCH` lines are
/// quoted for sbatch's own parser ([`sbatch_quote`]), the paths of the commands for the
/// shell ([`shell_quote`]). Only the `setup` lines go in as written: they are shell by
/// design (a sweep description is trusted code).
///
/// [`SlurmOptions::check`]: crate::sweep::SlurmOptions::check
pub fn job_script(plan: &Plan, sweep_exe: &Path, sim_exe: &Path) -> Result<String> {
    let refuse = |e: String| CampaignError::Invalid(format!("cannot write the job script: {e}"));
    check_name(&plan.name).map_err(refuse)?;
    plan.slurm.check().map_err(refuse)?;
    let folder = script_path("the sweep folder", &plan.dir).map_err(refuse)?;
    let sweep = script_path("the granrot-sweep binary", sweep_exe).map_err(refuse)?;
    let sim = script_path("the granrot-sim binary", sim_exe).map_err(refuse)?;
    // In a file name pattern `%` starts a replacement (`%%` is a plain `%`) and a backslash
    // anywhere turns every replacement off, which would send all tasks to one file.
    if folder.contains('\\') {
        return Err(refuse(format!(
            "the sweep folder {folder:?} holds a backslash, which turns off the %A_%a of Slurm's --output file name; use a folder without one"
        )));
    }
    // Both lie in the checked folder, under plain names: lossless.
    let logs = format!(
        "{}/%A_%a.out",
        slurm_dir(plan)
            .join("logs")
            .to_string_lossy()
            .replace('%', "%%")
    );
    let plan_json = plan.dir.join("plan.json").to_string_lossy().into_owned();

    let mut s = String::from("#!/bin/bash\n");
    let mut opt = |o: String| {
        s.push_str("#SBATCH ");
        s.push_str(&o);
        s.push('\n');
    };
    opt(format!("--job-name={}", job_name(plan)));
    opt(format!("--output={}", sbatch_quote(&logs)));
    opt("--ntasks=1".into());
    opt(format!("--cpus-per-task={}", plan.threads));
    opt(format!("--time={}", time_limit(plan, &plan.points)));
    if let Some(m) = &plan.slurm.mem {
        opt(format!("--mem={m}"));
    }
    if let Some(p) = &plan.slurm.partition {
        opt(format!("--partition={p}"));
    }
    for e in &plan.slurm.extra {
        // Checked above; the value is quoted so that sbatch takes the entry as one argument.
        let (option, value) = extra_option(e).map_err(refuse)?;
        opt(if value.is_empty() {
            option.to_string()
        } else {
            format!("{option}{}", sbatch_quote(value))
        });
    }
    s.push_str(&format!(
        "# granrot sweep {}: written by granrot-sweep submit; one task per run of {plan_json}.\n\
         # A task runs (or resumes) one granrot-sim run; a task that fails or times out is\n\
         # retried by the next `granrot-sweep submit`.\nset -u\n",
        plan.name,
    ));
    for line in &plan.slurm.setup {
        s.push_str(line);
        s.push('\n');
    }
    s.push_str(&format!(
        "export GRANROT_SIM={}\nexec {} task {} \"$SLURM_ARRAY_TASK_ID\"\n",
        shell_quote(sim),
        shell_quote(sweep),
        shell_quote(&plan_json)
    ));
    Ok(s)
}

/// `s` as one word of a shell command: as it is when it is plain, else in single quotes
/// (each `'` written `'\''`).
fn shell_quote(s: &str) -> String {
    if !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || "/._-+=:,%".contains(c))
    {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', "'\\''"))
    }
}

/// `s` as one argument of an `#SBATCH` line, as sbatch reads those lines (not as the shell
/// does: to the shell they are comments): whitespace separates arguments, `'` and `"`
/// group, a backslash makes the next character plain (inside quotes too) and an unquoted
/// `#` starts a comment. A plain value is written as it is; any other goes in single
/// quotes with each `\` and `'` escaped by a backslash. `s` holds no control characters
/// (sbatch reads the script line by line).
fn sbatch_quote(s: &str) -> String {
    if !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || "/._-+=:,%@".contains(c))
    {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\\', "\\\\").replace('\'', "\\'"))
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

/// One job array of a submission: the runs that share a thread count.
#[derive(Clone, Debug, Serialize)]
pub struct ArrayJob {
    /// The job id; None on a dry run.
    pub id: Option<String>,
    /// `--cpus-per-task` and each run's worker threads.
    pub threads: usize,
    /// `--time` of its tasks.
    pub time: String,
    pub indices: Vec<usize>,
}

/// The runs of `indices` grouped by their thread count (fewest threads first), one job array
/// each: Slurm gives every task of an array the same `--cpus-per-task`.
pub fn arrays(plan: &Plan, indices: &[usize]) -> Vec<ArrayJob> {
    let mut groups: BTreeMap<usize, Vec<usize>> = BTreeMap::new();
    for &i in indices {
        groups
            .entry(plan.threads_of(&plan.points[i]))
            .or_default()
            .push(i);
    }
    groups
        .into_iter()
        .map(|(threads, indices)| ArrayJob {
            id: None,
            threads,
            time: time_limit(plan, indices.iter().map(|&i| &plan.points[i])),
            indices,
        })
        .collect()
}

/// What `submit` did.
#[derive(Clone, Debug, Serialize)]
pub struct Submission {
    /// One job array per thread count; empty when nothing needed submitting.
    pub jobs: Vec<ArrayJob>,
    pub indices: Vec<usize>,
    pub script: PathBuf,
    /// Runs already complete, and runs already queued.
    pub complete: usize,
    pub queued: usize,
}

/// Write the run configs, the plan and the job script, and submit the runs that are neither
/// complete nor queued with `sbatch` (the program named `sbatch`, e.g. a wrapper): one job
/// array per thread count ([`arrays`]), each with its `--cpus-per-task` and `--time` given
/// on the command line (over the script's defaults). With `dry_run`, writes everything but
/// does not submit.
pub fn submit(
    plan: &Plan,
    sweep_exe: &Path,
    sim_exe: &Path,
    sbatch: &str,
    dry_run: bool,
) -> Result<Submission> {
    // The script first: a value it cannot hold is refused before anything is written.
    let text = job_script(plan, sweep_exe, sim_exe)?;
    plan.write()?;
    let dir = slurm_dir(plan);
    std::fs::create_dir_all(dir.join("logs")).map_err(io(dir.join("logs")))?;
    let script = dir.join("job.sh");
    write_atomic(&script, text.as_bytes())?;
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
        jobs: arrays(plan, &indices),
        indices,
        script: script.clone(),
        complete,
        queued: q.len(),
    };
    if dry_run {
        return Ok(sub);
    }
    let jobs = dir.join("jobs.txt");
    for job in &mut sub.jobs {
        let mut array = array_ranges(&job.indices);
        if let Some(n) = plan.slurm.max_running {
            array.push_str(&format!("%{n}"));
        }
        let out = run(
            sbatch,
            &[
                "--parsable",
                &format!("--array={array}"),
                &format!("--cpus-per-task={}", job.threads),
                &format!("--time={}", job.time),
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
        // Each job as soon as it is queued: a later sbatch that fails leaves the earlier
        // ones known to `status` and to the next submit.
        let mut text = std::fs::read_to_string(&jobs).unwrap_or_default();
        text.push_str(&format!("{id} {array} {now}\n"));
        write_atomic(&jobs, text.as_bytes())?;
        job.id = Some(id);
    }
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
        let mut table = Table::new([
            ("index", Align::Right),
            ("run", Align::Left),
            ("file", Align::Left),
            ("queue", Align::Left),
            ("last finished attempt", Align::Left),
        ]);
        let mut counts: BTreeMap<&str, usize> = BTreeMap::new();
        for t in &self.tasks {
            *counts.entry(t.file.as_str()).or_default() += 1;
            table.row([
                t.index.to_string(),
                t.name.clone(),
                t.file.clone(),
                t.queue.clone().unwrap_or_else(|| "-".into()),
                t.last_job.clone().unwrap_or_else(|| "-".into()),
            ]);
        }
        s.push_str(&table.text());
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
    let tasks = |n: usize| format!("{n} task{}", if n == 1 { "" } else { "s" });
    let arrays = s
        .jobs
        .iter()
        .map(|j| {
            format!(
                "{}{} (array {}) with {} thread{}{}, --time {}",
                j.id.as_ref()
                    .map_or(String::new(), |id| format!("job {id}: ")),
                tasks(j.indices.len()),
                array_ranges(&j.indices),
                j.threads,
                if j.threads == 1 { "" } else { "s" },
                if j.indices.len() == 1 { "" } else { " each" },
                j.time
            )
        })
        .collect::<Vec<_>>()
        .join("; ");
    if s.jobs.is_empty() {
        format!(
            "nothing to submit: {} runs complete, {} queued",
            s.complete, s.queued
        )
    } else if dry_run {
        format!(
            "dry run: would submit {} of {}: {arrays}; {} complete, {} queued; script {}",
            tasks(s.indices.len()),
            plan.name,
            s.complete,
            s.queued,
            s.script.display()
        )
    } else {
        format!(
            "submitted {arrays}; about {:.2} core-hours ({} on one core); {} complete, {} already queued; follow with `granrot-sweep status`",
            est / 3600.0,
            duration_text(est),
            s.complete,
            s.queued
        )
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

    use crate::sweep::SlurmOptions;

    #[test]
    fn paths_with_spaces_are_quoted() {
        assert_eq!(shell_quote("/a/b-c.toml"), "/a/b-c.toml");
        assert_eq!(shell_quote("/a b/it's"), "'/a b/it'\\''s'");
        assert_eq!(shell_quote(""), "''");
    }

    /// Awkward but legal names: spaces, both quotes, `#`, `%`, `$`, a backtick, a backslash.
    const AWKWARD: &[&str] = &[
        "/a b/it's",
        "/x#y/z",
        "/say \"hi\" 'there'",
        "/100%/%A_%a",
        "/$HOME/`id`/$(id)",
        "/back\\slash/\\ end\\",
        "",
    ];

    /// The arguments sbatch takes from the rest of an `#SBATCH` line (a model of
    /// `get_argument` in Slurm's src/sbatch/opt.c): whitespace separates, `'` and `"`
    /// group, a backslash makes the next character plain (a space too, inside quotes too),
    /// an unquoted `#` ends the line.
    fn sbatch_words(line: &str) -> Vec<String> {
        let mut words = Vec::new();
        let mut chars = line.chars().peekable();
        loop {
            while chars.next_if(|c| c.is_whitespace()).is_some() {}
            let Some(&first) = chars.peek() else {
                return words;
            };
            if first == '#' {
                return words;
            }
            let (mut word, mut quote) = (String::new(), None);
            while let Some(c) = chars.next() {
                match (c, quote) {
                    ('\\', _) => word.extend(chars.next()),
                    (c, Some(q)) if c == q => quote = None,
                    (c, Some(_)) => word.push(c),
                    ('\'' | '"', None) => quote = Some(c),
                    ('#', None) => {
                        words.push(word);
                        return words;
                    }
                    (c, None) if c.is_whitespace() => break,
                    (c, None) => word.push(c),
                }
            }
            assert!(quote.is_none(), "unmatched quote in {line:?}");
            words.push(word);
        }
    }

    #[test]
    fn sbatch_values_reach_sbatch_as_one_argument_as_written() {
        for v in AWKWARD
            .iter()
            .copied()
            .chain(["plain/path-1.out", "a=b:c,d@e"])
        {
            let line = format!(" --comment={}", sbatch_quote(v));
            assert_eq!(
                sbatch_words(&line),
                [format!("--comment={v}")],
                "{v:?} as {line:?}"
            );
        }
        assert_eq!(sbatch_quote("plain/path-1.out"), "plain/path-1.out");
    }

    #[test]
    fn shell_words_reach_the_command_as_written() {
        for v in AWKWARD.iter().copied().chain(["plain/path-1.out"]) {
            let o = Command::new("bash")
                .args(["-c", &format!("printf %s {}", shell_quote(v))])
                .output()
                .expect("bash");
            assert_eq!(String::from_utf8_lossy(&o.stdout), *v, "{v:?}");
        }
    }

    fn plan_in(dir: &str) -> Plan {
        Plan {
            name: "t".into(),
            dir: PathBuf::from(dir),
            axes: Vec::new(),
            threads: 1,
            speed: 1e6,
            slurm: SlurmOptions::default(),
            points: Vec::new(),
        }
    }

    /// Every line of a job script is the shebang, a directive, a comment, or one of the
    /// three commands it runs.
    fn assert_only_expected_lines(script: &str) {
        for line in script.lines() {
            assert!(
                line == "#!/bin/bash"
                    || line.starts_with("#SBATCH -")
                    || line.starts_with("# ")
                    || line == "set -u"
                    || line.starts_with("export GRANROT_SIM=")
                    || line.starts_with("exec "),
                "unexpected line {line:?} in\n{script}"
            );
        }
    }

    #[test]
    fn awkward_folders_are_quoted_for_sbatch_and_for_the_shell() {
        for dir in [
            "/a b/it's",
            "/x#y/z",
            "/say \"hi\"",
            "/100%/%A_%a",
            "/$HOME/`id`/$(id)",
        ] {
            let plan = plan_in(dir);
            let script = job_script(
                &plan,
                Path::new("/bin dir/granrot-sweep"),
                Path::new("/s'im"),
            )
            .unwrap_or_else(|e| panic!("{dir:?}: {e}"));
            assert_only_expected_lines(&script);
            let output = script
                .lines()
                .find_map(|l| l.strip_prefix("#SBATCH --output="))
                .unwrap();
            assert_eq!(
                sbatch_words(&format!("--output={output}")),
                [format!(
                    "--output={}/slurm/logs/%A_%a.out",
                    dir.replace('%', "%%")
                )],
                "{dir:?}"
            );
            // The commands' words, as bash reads them.
            let exec = script
                .lines()
                .filter(|l| l.starts_with("export ") || l.starts_with("exec "))
                .map(|l| l.replacen("exec ", "printf '%s\\n' ", 1))
                .collect::<Vec<_>>()
                .join("\n");
            let o = Command::new("bash")
                .args(["-c", &format!("{exec}\nprintf '%s\\n' \"$GRANROT_SIM\"")])
                .env("SLURM_ARRAY_TASK_ID", "7")
                .output()
                .expect("bash");
            assert_eq!(
                String::from_utf8_lossy(&o.stdout),
                format!("/bin dir/granrot-sweep\ntask\n{dir}/plan.json\n7\n/s'im\n"),
                "{dir:?}"
            );
        }
    }

    #[test]
    fn each_extra_entry_reaches_sbatch_as_one_argument() {
        let extra = [
            "--account=geo",
            "--hold",
            "--comment=two words #1 'it''s' \"q\" \\",
            "-Ageo",
        ];
        let mut plan = plan_in("/tmp/a");
        plan.slurm.extra = extra.iter().map(|e| e.to_string()).collect();
        let script = job_script(&plan, Path::new("/bin/x"), Path::new("/bin/y")).unwrap();
        assert_only_expected_lines(&script);
        let directives: Vec<Vec<String>> = script
            .lines()
            .filter_map(|l| l.strip_prefix("#SBATCH"))
            .map(sbatch_words)
            .collect();
        assert!(directives.iter().all(|w| w.len() == 1), "{directives:?}");
        let last: Vec<&str> = directives[directives.len() - extra.len()..]
            .iter()
            .map(|w| w[0].as_str())
            .collect();
        assert_eq!(last, extra);
        assert!(script.contains("#SBATCH --account=geo\n"), "{script}");
        // A hand-made plan cannot slip two options past the description's check.
        plan.slurm.extra = vec!["--a --b".into()];
        let e = job_script(&plan, Path::new("/bin/x"), Path::new("/bin/y")).unwrap_err();
        assert!(e.to_string().contains("\"--a --b\""), "{e}");
    }

    #[test]
    fn values_the_script_cannot_hold_are_refused_with_the_value() {
        let ok = Path::new("/bin/x");
        let refused = |plan: &Plan, sweep: &Path, sim: &Path, needle: &str| {
            let e = job_script(plan, sweep, sim)
                .err()
                .unwrap_or_else(|| panic!("accepted: {plan:?} {sweep:?} {sim:?}"))
                .to_string();
            assert!(e.contains(needle), "{e:?} lacks {needle:?}");
            assert!(!e.contains('\n'), "{e:?} is more than one line");
        };
        refused(
            &plan_in("/tmp/x\ntouch INJECTED\n"),
            ok,
            ok,
            "the sweep folder \"/tmp/x\\ntouch INJECTED\\n\" holds a control character",
        );
        refused(&plan_in("/tmp/a\\b"), ok, ok, "backslash");
        refused(
            &plan_in("/tmp/a"),
            Path::new("/b\rin/x"),
            ok,
            "granrot-sweep binary",
        );
        refused(
            &plan_in("/tmp/a"),
            ok,
            Path::new("/b\nin/x"),
            "granrot-sim binary",
        );
        {
            use std::os::unix::ffi::OsStrExt;
            let mut plan = plan_in("/tmp");
            plan.dir = PathBuf::from(std::ffi::OsStr::from_bytes(b"/tmp/\xff"));
            refused(&plan, ok, ok, "not valid UTF-8");
        }
        let mut plan = plan_in("/tmp/a");
        plan.name = "t\nid".into();
        refused(&plan, ok, ok, "name");
        let mut plan = plan_in("/tmp/a");
        plan.slurm.partition = Some("debug\nid".into());
        refused(&plan, ok, ok, "partition");
    }
}
