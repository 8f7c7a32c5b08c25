//! The sweep description as written (TOML): its keys, the axes of the grid (lists or
//! numeric ranges), seeds, Slurm options and cost settings, and the checks a value must
//! pass before a plan is made of it.

use crate::error::{CampaignError, Result};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// An axis of the grid: a list of values or a numeric range.
#[derive(Clone, Debug, Deserialize)]
#[serde(untagged)]
enum Axis {
    List(Vec<toml::Value>),
    Range {
        from: f64,
        to: f64,
        #[serde(default)]
        step: Option<f64>,
        #[serde(default)]
        count: Option<usize>,
    },
}

fn seeds_default() -> Seeds {
    Seeds::Count(1)
}

fn threads_default() -> usize {
    1
}

#[derive(Clone, Debug, Deserialize)]
#[serde(untagged)]
pub(super) enum Seeds {
    Count(u64),
    List(Vec<u64>),
}

/// Most runs one sweep may plan.
pub const MAX_RUNS: usize = 100_000;

/// A sweep's name: letters, digits, `-` and `_` (it names the runs and the Slurm job).
pub(crate) fn check_name(name: &str) -> std::result::Result<(), String> {
    if name.is_empty()
        || !name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
    {
        return Err(format!("name {name:?}: use letters, digits, - and _ only"));
    }
    Ok(())
}

/// `path` as the job script may name it: refused when it is not UTF-8 (the script would name
/// another path) or holds a control character (a line break ends the script's line, so the
/// rest of the name would run as a command in every task). `what` names the value.
pub(crate) fn script_path<'a>(what: &str, path: &'a Path) -> std::result::Result<&'a str, String> {
    let Some(text) = path.to_str() else {
        return Err(format!(
            "{what} {path:?} is not valid UTF-8; the job script could not name it, use a plain folder name"
        ));
    };
    if text.chars().any(char::is_control) {
        return Err(format!(
            "{what} {text:?} holds a control character (a line break would end a line of the job script); use a plain folder name"
        ));
    }
    Ok(text)
}

/// A sweep's output folder must be a plain path: no control characters (they would end a
/// line of the job script), and a relative path may not leave the current folder, neither
/// by climbing (`../x`) nor through a symlink in it that points elsewhere (the part of the
/// path that exists is resolved before it is compared with the resolved `cwd`); an absolute
/// path says where it goes and is taken as given. A relative `dir` is taken from `cwd`,
/// which must be plain too. Returns the absolute folder (as joined, not resolved).
pub(super) fn check_output_dir(dir: &Path, cwd: &Path) -> std::result::Result<PathBuf, String> {
    let text = dir.to_string_lossy();
    if text.chars().any(char::is_control) {
        return Err(format!(
            "output {text:?} holds a control character; use a plain folder name"
        ));
    }
    if dir.is_absolute() {
        script_path("output", dir)?;
        return Ok(dir.to_path_buf());
    }
    if dir
        .components()
        .any(|c| matches!(c, std::path::Component::ParentDir))
    {
        return Err(format!(
            "output {text:?} leaves the current folder; give a folder inside it, or an absolute path"
        ));
    }
    let abs = cwd.join(dir);
    script_path("the output folder", &abs)?;
    let unresolved = |p: &Path, e: std::io::Error| {
        format!(
            "output {text:?}: cannot resolve {p:?} ({e}); give a folder inside the current one, or an absolute path"
        )
    };
    let here = std::fs::canonicalize(cwd).map_err(|e| unresolved(cwd, e))?;
    let there = resolve_existing(&abs).map_err(|(p, e)| unresolved(&p, e))?;
    if !there.starts_with(&here) {
        return Err(format!(
            "output {text:?} leaves the current folder through a symlink (it resolves to {there:?}); give a folder inside it, or an absolute path"
        ));
    }
    Ok(abs)
}

/// `path` with its longest existing part resolved (`fs::canonicalize`: symlinks followed,
/// `.` and `..` gone) and the rest, which does not exist yet, appended as written. An
/// existing part that cannot be resolved (a dangling symlink, a file where a folder should
/// be, no permission) is an error naming it.
fn resolve_existing(path: &Path) -> std::result::Result<PathBuf, (PathBuf, std::io::Error)> {
    // Collecting the components drops the `.`s that `ancestors` would stop at.
    let path: PathBuf = path.components().collect();
    let mut rest = Vec::new();
    for p in path.ancestors() {
        match p.symlink_metadata() {
            Ok(_) => {
                let mut r = std::fs::canonicalize(p).map_err(|e| (p.to_path_buf(), e))?;
                r.extend(rest.iter().rev());
                return Ok(r);
            }
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => rest.extend(p.file_name()),
            Err(e) => return Err((p.to_path_buf(), e)),
        }
    }
    // Only a relative path runs out of ancestors; the caller passes an absolute one.
    Ok(path)
}

/// Whether `s` is a time limit in one of Slurm's forms: `M`, `M:S`, `H:M:S`, `D-H`,
/// `D-H:M`, `D-H:M:S` (digits only in every field).
fn slurm_time(s: &str) -> bool {
    let digits = |x: &str| !x.is_empty() && x.chars().all(|c| c.is_ascii_digit());
    let (days, rest) = match s.split_once('-') {
        Some((d, r)) => (Some(d), r),
        None => (None, s),
    };
    let fields: Vec<&str> = rest.split(':').collect();
    // With or without days, one to three fields follow (M, M:S, H:M:S or H, H:M, H:M:S).
    days.is_none_or(digits) && fields.iter().all(|f| digits(f)) && (1..=3).contains(&fields.len())
}

/// Whether `s` is a memory size as `sbatch --mem` takes it: digits and one optional unit.
fn slurm_mem(s: &str) -> bool {
    let body = s
        .strip_suffix(['K', 'M', 'G', 'T', 'k', 'm', 'g', 't'])
        .unwrap_or(s);
    !body.is_empty() && body.chars().all(|c| c.is_ascii_digit())
}

/// Slurm settings of a sweep (`[slurm]`); every field is optional.
#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SlurmOptions {
    /// `--partition`.
    pub partition: Option<String>,
    /// `--time` of one task (e.g. "02:00:00"); default: 3 x the estimated time, at least 10 min.
    pub time: Option<String>,
    /// `--mem` of one task (e.g. "1G").
    pub mem: Option<String>,
    /// `--array` throttle: at most this many tasks at once (`%N`).
    pub max_running: Option<usize>,
    /// Further `sbatch` options, one per element (e.g. "--account=geo").
    #[serde(default)]
    pub extra: Vec<String>,
    /// Commands run at the start of every task (e.g. "module load ..."). Trusted input:
    /// they are shell lines by design, so running a sweep description runs them.
    #[serde(default)]
    pub setup: Vec<String>,
}

impl SlurmOptions {
    /// Refuses values that are not what their `#SBATCH` line takes: the script is shell, and
    /// a newline in any of them would put a command into every task.
    pub fn check(&self) -> std::result::Result<(), String> {
        if let Some(p) = &self.partition
            && (p.is_empty()
                || !p
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || "_.,-".contains(c)))
        {
            return Err(format!(
                "[slurm] partition {p:?}: use letters, digits, _ . , - only"
            ));
        }
        if let Some(t) = &self.time
            && !slurm_time(t)
        {
            return Err(format!(
                "[slurm] time {t:?}: use Slurm's forms M, M:S, H:M:S, D-H, D-H:M or D-H:M:S"
            ));
        }
        if let Some(m) = &self.mem
            && !slurm_mem(m)
        {
            return Err(format!(
                "[slurm] mem {m:?}: use a number with an optional unit K, M, G or T (e.g. 2G)"
            ));
        }
        for e in &self.extra {
            extra_option(e)?;
        }
        Ok(())
    }
}

/// An `extra` entry split into its option and its value: `--name=value` gives (`--name=`,
/// `value`), `--name` gives (`--name`, ``) and `-Xvalue` gives (`-X`, `value`). Each entry
/// is exactly one sbatch option, passed to sbatch whole (the job script quotes the value),
/// so anything else is refused naming the entry: a control character, a malformed option
/// (`--a --b`, `account=geo`), a value not joined to its option (`-A geo`), or a value in
/// which a second option follows (`--account=geo --qos=long`). A value may hold spaces
/// (`--comment=two words`).
pub(crate) fn extra_option(e: &str) -> std::result::Result<(&str, &str), String> {
    if e.chars().any(char::is_control) {
        return Err(format!(
            "[slurm] extra {e:?} holds a control character; each entry is one sbatch option on one line"
        ));
    }
    let one = || {
        format!(
            "[slurm] extra {e:?}: each entry is exactly one sbatch option, --name, --name=value or -Xvalue; \
             give each option its own entry (extra = [\"--account=geo\", \"--qos=long\"])"
        )
    };
    let split = if let Some(long) = e.strip_prefix("--") {
        let (name, eq) = long.split_once('=').map_or((long, 0), |(n, _)| (n, 1));
        let plain = name.starts_with(|c: char| c.is_ascii_alphanumeric())
            && name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_');
        plain.then(|| e.split_at(2 + name.len() + eq))
    } else {
        let letter = e
            .strip_prefix('-')
            .is_some_and(|s| s.starts_with(|c: char| c.is_ascii_alphabetic()));
        letter.then(|| e.split_at(2))
    };
    let (option, value) = split.ok_or_else(one)?;
    if value.starts_with(char::is_whitespace) {
        return Err(one());
    }
    let looks_like_option = |w: &&str| {
        w.strip_prefix("--")
            .map_or(w.strip_prefix('-'), Some)
            .is_some_and(|r| r.starts_with(|c: char| c.is_ascii_alphabetic()))
    };
    if let Some(w) = value.split_whitespace().skip(1).find(looks_like_option) {
        return Err(format!(
            "[slurm] extra {e:?} holds a second option {w:?}; give each option its own entry (extra = [\"--account=geo\", \"--qos=long\"])"
        ));
    }
    Ok((option, value))
}

#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct Cost {
    /// Particle-steps per second of one core.
    pub(super) speed: Option<f64>,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct Description {
    pub(super) name: Option<String>,
    pub(super) output: Option<PathBuf>,
    pub(super) preset: Option<String>,
    pub(super) config: Option<PathBuf>,
    pub(super) turns: f64,
    #[serde(default = "seeds_default")]
    pub(super) seeds: Seeds,
    #[serde(default = "threads_default")]
    pub(super) threads: usize,
    #[serde(default)]
    pub(super) set: toml::Table,
    #[serde(default)]
    pub(super) vary: toml::Table,
    #[serde(default)]
    pub(super) record: toml::Table,
    #[serde(default)]
    pub(super) slurm: SlurmOptions,
    #[serde(default)]
    pub(super) cost: Cost,
}

pub(super) fn bad(path: &Path, reason: impl Into<String>) -> CampaignError {
    CampaignError::Description {
        path: path.to_owned(),
        reason: reason.into(),
    }
}

/// Keys a description may not set through `[set]` or `[vary]`: they have their own keys or
/// belong to the runner.
pub(super) const RESERVED: &[&str] = &["seed", "turns", "threads", "record", "name"];

pub(super) fn axis_values(path: &Path, key: &str, axis: toml::Value) -> Result<Vec<toml::Value>> {
    let axis: Axis = axis.try_into().map_err(|e: toml::de::Error| {
        bad(
            path,
            format!(
                "[vary] {key}: {}; give a list [a, b, ...] or {{ from, to, step }} / {{ from, to, count }}",
                e.message().trim()
            ),
        )
    })?;
    let values = match axis {
        Axis::List(v) => v,
        Axis::Range {
            from,
            to,
            step,
            count,
        } => {
            if !(from.is_finite() && to.is_finite()) {
                return Err(bad(path, format!("[vary] {key}: from/to must be numbers")));
            }
            let xs: Vec<f64> = match (step, count) {
                (Some(s), None) => {
                    if !(s.is_finite() && s > 0.0) || to < from {
                        return Err(bad(
                            path,
                            format!("[vary] {key}: need from <= to and step > 0"),
                        ));
                    }
                    let n = ((to - from) / s + 1e-9).floor().min(1e9) as usize + 1;
                    if n > 100_000 {
                        return Err(bad(path, format!("[vary] {key}: {n} values is too many")));
                    }
                    (0..n).map(|i| from + i as f64 * s).collect()
                }
                (None, Some(n)) if n > 100_000 => {
                    return Err(bad(path, format!("[vary] {key}: {n} values is too many")));
                }
                (None, Some(n)) if n >= 1 => {
                    if n == 1 {
                        vec![from]
                    } else {
                        (0..n)
                            .map(|i| from + (to - from) * i as f64 / (n - 1) as f64)
                            .collect()
                    }
                }
                _ => {
                    return Err(bad(
                        path,
                        format!("[vary] {key}: give exactly one of step (> 0) or count (>= 1)"),
                    ));
                }
            };
            // Round away the binary noise of from + i * step (0.30000000000000004).
            xs.into_iter()
                .map(|x| toml::Value::Float((x * 1e9).round() / 1e9))
                .collect()
        }
    };
    if values.is_empty() {
        return Err(bad(path, format!("[vary] {key}: the list is empty")));
    }
    Ok(values)
}

/// Short text of a TOML value for names, tables and plots (`10`, `2.5`, `capped`).
pub fn value_text(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        toml::Value::Float(f) => {
            let s = format!("{f}");
            s.strip_suffix(".0").map(str::to_owned).unwrap_or(s)
        }
        other => other.to_string(),
    }
}

/// A TOML value as a number, for axes of plots (strings and booleans are not numbers).
pub fn value_number(v: &toml::Value) -> Option<f64> {
    match v {
        toml::Value::Float(f) => Some(*f),
        toml::Value::Integer(i) => Some(*i as f64),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn output_folders_must_be_plain_wherever_they_come_from() {
        let cwd = Path::new("/home/u/work");
        assert_eq!(
            check_output_dir(Path::new("/abs/out"), cwd),
            Ok(PathBuf::from("/abs/out"))
        );
        for (dir, cwd, needle) in [
            (
                "out\nid",
                "/home/u",
                "output \"out\\nid\" holds a control character",
            ),
            ("../x", "/home/u", "leaves the current folder"),
            ("a/../../x", "/home/u", "leaves the current folder"),
            // The current folder is part of the script's paths too.
            (
                "sweep-tiny",
                "/tmp/x\ntouch INJECTED\n",
                "the output folder \"/tmp/x\\ntouch INJECTED\\n/sweep-tiny\" holds a control character",
            ),
            ("/abs/\u{1b}[2J", "/home/u", "control character"),
        ] {
            let e = check_output_dir(Path::new(dir), Path::new(cwd))
                .expect_err(&format!("{dir:?} in {cwd:?} accepted"));
            assert!(e.contains(needle), "{dir:?} in {cwd:?}: {e:?}");
            assert!(!e.contains('\n'), "{e:?} is more than one line");
        }
        use std::os::unix::ffi::OsStrExt;
        let e = check_output_dir(
            Path::new("out"),
            Path::new(std::ffi::OsStr::from_bytes(b"/tmp/\xff")),
        )
        .unwrap_err();
        assert!(e.contains("not valid UTF-8"), "{e}");
    }

    #[test]
    fn a_relative_output_may_not_leave_through_a_symlink() {
        use std::os::unix::fs::symlink;
        let root = std::env::temp_dir().join(format!("granrot-outdir-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let here = root.join("here");
        std::fs::create_dir_all(here.join("inner")).unwrap();
        std::fs::create_dir_all(root.join("elsewhere")).unwrap();
        symlink("inner", here.join("in-link")).unwrap();
        symlink("../elsewhere", here.join("out-link")).unwrap();
        symlink(root.join("elsewhere"), here.join("abs-out-link")).unwrap();
        symlink("..", here.join("inner/up")).unwrap();
        symlink("../..", here.join("inner/upup")).unwrap();
        symlink("../missing", here.join("dangling")).unwrap();
        std::fs::write(here.join("file"), "").unwrap();
        for ok in [
            ".",
            "new",
            "./new/deeper",
            "inner/x",
            "in-link",
            "in-link/x/y",
            "inner/up/x",
        ] {
            assert_eq!(
                check_output_dir(Path::new(ok), &here),
                Ok(here.join(ok)),
                "{ok:?}"
            );
        }
        for (bad, needle) in [
            ("out-link", "leaves the current folder through a symlink"),
            (
                "out-link/sweep",
                "leaves the current folder through a symlink",
            ),
            (
                "abs-out-link/a/b",
                "leaves the current folder through a symlink",
            ),
            (
                "inner/upup/x",
                "leaves the current folder through a symlink",
            ),
            ("in-link/../../x", "leaves the current folder"),
            ("dangling/x", "cannot resolve"),
            ("file/x", "cannot resolve"),
        ] {
            let e =
                check_output_dir(Path::new(bad), &here).expect_err(&format!("{bad:?} accepted"));
            assert!(e.contains(needle), "{bad:?}: {e}");
            assert!(e.contains(&format!("{bad:?}")), "{bad:?} not named: {e}");
        }
        // An absolute path is taken as given, symlinks and all.
        let abs = here.join("out-link");
        assert_eq!(check_output_dir(&abs, &here), Ok(abs.clone()));
        let _ = std::fs::remove_dir_all(&root);
    }

    #[test]
    fn each_extra_entry_is_exactly_one_option() {
        for (e, option, value) in [
            ("--account=geo", "--account=", "geo"),
            ("--hold", "--hold", ""),
            (
                "--comment=two words #1 'q'",
                "--comment=",
                "two words #1 'q'",
            ),
            ("--comment=range -5 to 5", "--comment=", "range -5 to 5"),
            ("--exclusive=user", "--exclusive=", "user"),
            ("--comment=", "--comment=", ""),
            ("-Ageo", "-A", "geo"),
            ("-H", "-H", ""),
        ] {
            assert_eq!(extra_option(e), Ok((option, value)), "{e:?}");
        }
        for (e, needle) in [
            ("--a --b", "exactly one sbatch option"),
            ("--account=geo --qos=long", "second option \"--qos=long\""),
            ("--comment=x -p debug", "second option \"-p\""),
            ("-A geo", "exactly one sbatch option"),
            ("--account geo", "exactly one sbatch option"),
            ("account=geo", "exactly one sbatch option"),
            ("--=x", "exactly one sbatch option"),
            ("-", "exactly one sbatch option"),
            ("", "exactly one sbatch option"),
            ("--account=x\nid", "control character"),
            ("--account=x\tid", "control character"),
        ] {
            let err = extra_option(e).expect_err(&format!("{e:?} accepted"));
            assert!(err.contains(needle), "{e:?}: {err}");
            assert!(err.contains(&format!("{e:?}")), "{e:?} not named: {err}");
        }
        let opts = SlurmOptions {
            extra: vec!["--account=geo".into(), "--a --b".into()],
            ..SlurmOptions::default()
        };
        assert!(opts.check().unwrap_err().contains("\"--a --b\""));
    }
}
