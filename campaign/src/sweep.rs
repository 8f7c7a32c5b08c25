//! Sweep descriptions: a base (preset and/or config file), parameters to vary over lists or
//! ranges, seeds per point, turns and recording settings, expanded into one resolved
//! `granrot-sim` config per run with its estimated cost.
//!
//! The varied keys are `granrot-sim` config keys (`model::RunConfig`: the friction
//! coefficients γ_s of Eq. (3), b, ρ, Ω, L, D, ...); each run's config is checked by
//! `RunConfig::validate` before anything is written, so a sweep that cannot run is refused
//! whole. Cost: particle-steps = N × steps (N from the filling rule, `model::initial_state`), core-hours
//! = particle-steps / [`DEFAULT_SPEED`] / 3600 unless the description or the command line
//! gives a measured speed.
//!
//! A description (keys and defaults in `docs/SWEEP.md`):
//!
//! ```toml
//! name = "gamma"                 # used in run names and the Slurm job name
//! output = "sweep-gamma"         # folder for everything the sweep writes (relative to the cwd)
//! preset = "A"                   # base parameters (optional), then `config` (optional)
//! turns = 200
//! seeds = 1                      # a count (seeds 1..=n) or a list [1, 7, 9]
//! threads = 1                    # worker threads per run
//! [set]                          # fixed overrides for every run
//! length = 32
//! [vary]                         # the grid: every combination of these
//! gamma_bw = [2, 10]
//! gamma_sw = { from = 2, to = 10, step = 4 }   # or { from, to, count }
//! [record]                       # what each run records
//! frame_every = 10
//! ```

mod description;

use description::{Description, RESERVED, Seeds, axis_values, bad, check_output_dir};
pub use description::{MAX_RUNS, SlurmOptions, value_number, value_text};
pub(crate) use description::{check_name, extra_option, script_path};

use crate::error::{CampaignError, Result, io};
use crate::runner::RunSpec;
use cmdline::{Align, Table};
use model::RunConfig;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Particle-steps per second of one core ([`sim::run::NOMINAL_SPEED_PER_CORE`]). Override
/// with `[cost] speed` or `--speed`.
pub const DEFAULT_SPEED: f64 = sim::run::NOMINAL_SPEED_PER_CORE;

/// One run of a sweep.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Point {
    /// Position in the plan (the Slurm array index).
    pub index: usize,
    /// `p<grid point>-s<seed>`, unique in the sweep.
    pub name: String,
    /// Index of the grid point (runs with the same parameters and other seeds share it).
    pub grid_point: usize,
    pub seed: u64,
    /// The varied parameters at this point, as written in the description.
    pub values: BTreeMap<String, toml::Value>,
    pub particles: usize,
    pub steps: u64,
    pub turns: f64,
    /// The resolved configuration.
    pub config: RunConfig,
    /// Worker threads of this run, where they differ from the plan's (`granrot-reproduce
    /// --slurm` picks them from the run's size); absent in plans written before.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub threads: Option<usize>,
}

impl Point {
    pub fn particle_steps(&self) -> f64 {
        self.particles as f64 * self.steps as f64
    }
}

/// A sweep expanded into its runs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Plan {
    pub name: String,
    /// The sweep's folder (absolute).
    pub dir: PathBuf,
    /// The varied keys and their values, in grid order.
    pub axes: Vec<(String, Vec<toml::Value>)>,
    pub threads: usize,
    /// Particle-steps per second of one core used for the estimates.
    pub speed: f64,
    pub slurm: SlurmOptions,
    pub points: Vec<Point>,
}

impl Plan {
    /// Read and expand the description at `path`. `output` overrides its `output` key;
    /// `speed` its `[cost] speed`.
    pub fn load(path: &Path, output: Option<&Path>, speed: Option<f64>) -> Result<Plan> {
        let text = std::fs::read_to_string(path).map_err(io(path))?;
        let d: Description = toml::from_str(&text)
            .map_err(|e: toml::de::Error| bad(path, e.message().trim().to_string()))?;
        let name = d.name.clone().unwrap_or_else(|| {
            path.file_stem()
                .map_or("sweep".into(), |s| s.to_string_lossy().into_owned())
        });
        check_name(&name).map_err(|e| bad(path, e))?;
        if !(d.turns.is_finite() && d.turns > 0.0) {
            return Err(bad(path, "turns must be a positive number"));
        }
        d.slurm.check().map_err(|e| bad(path, e))?;
        if d.threads == 0 {
            return Err(bad(
                path,
                "threads must be at least 1 (it is the per-run thread count)",
            ));
        }
        let speed = speed.or(d.cost.speed).unwrap_or(DEFAULT_SPEED);
        if !(speed.is_finite() && speed > 0.0) {
            return Err(bad(
                path,
                "the speed must be a positive number of particle-steps/s",
            ));
        }
        let seeds: Vec<u64> = match &d.seeds {
            Seeds::Count(0) => return Err(bad(path, "seeds must be at least 1")),
            Seeds::Count(n) if *n > MAX_RUNS as u64 => {
                return Err(bad(
                    path,
                    format!("seeds = {n} is more than {MAX_RUNS} runs; narrow it"),
                ));
            }
            Seeds::Count(n) => (1..=*n).collect(),
            Seeds::List(v) if v.is_empty() => return Err(bad(path, "the seed list is empty")),
            Seeds::List(v) => v.clone(),
        };
        for key in d.set.keys().chain(d.vary.keys()) {
            if RESERVED.contains(&key.as_str()) {
                return Err(bad(
                    path,
                    format!(
                        "`{key}` cannot be set or varied; use the top-level turns/seeds/threads keys and the [record] table"
                    ),
                ));
            }
        }
        if let Some(k) = d.set.keys().find(|k| d.vary.contains_key(*k)) {
            return Err(bad(path, format!("`{k}` is both in [set] and [vary]")));
        }
        let mut axes = Vec::new();
        for (k, v) in d.vary.clone() {
            let values = axis_values(path, &k, v)?;
            axes.push((k, values));
        }

        // The base: preset, then config file, then [set] and [record].
        let mut base =
            match &d.preset {
                Some(id) => model::presets::find(id)
                    .ok_or_else(|| {
                        bad(
                            path,
                            format!(
                                "unknown preset `{id}`: use one of A-Y (see `granrot-sim presets`)"
                            ),
                        )
                    })?
                    .config,
                None => RunConfig::default(),
            };
        // A skin nobody names is the one that suits each run's step (`RunConfig::skin_for`),
        // as for `granrot-sim`; any skin gives the same bits.
        let mut skin_given = d.set.contains_key("skin") || d.vary.contains_key("skin");
        if let Some(c) = &d.config {
            let c = path.parent().unwrap_or(Path::new(".")).join(c);
            let t = std::fs::read_to_string(&c).map_err(io(&c))?;
            base = RunConfig::merge_toml(&base, &t).map_err(|e| bad(&c, e.to_string()))?;
            skin_given |= t
                .parse::<toml::Table>()
                .is_ok_and(|doc| doc.contains_key("skin"));
        }
        let mut fixed = d.set.clone();
        fixed.insert("record".into(), toml::Value::Table(d.record.clone()));
        fixed.insert("turns".into(), toml::Value::Float(d.turns));
        fixed.insert("threads".into(), toml::Value::Integer(d.threads as i64));
        base = RunConfig::merge_toml(
            &base,
            &toml::to_string(&fixed).map_err(|e| bad(path, e.to_string()))?,
        )
        .map_err(|e| bad(path, format!("[set]/[record]: {e}")))?;

        let dir = match output.map(Path::to_path_buf).or(d.output.clone()) {
            Some(p) => p,
            None => PathBuf::from(format!("sweep-{name}")),
        };
        let cwd = if dir.is_absolute() {
            PathBuf::new()
        } else {
            std::env::current_dir().map_err(io("."))?
        };
        let dir = check_output_dir(&dir, &cwd).map_err(|e| bad(path, e))?;

        // The size is checked before anything is built, so that a huge grid is refused
        // rather than allocated.
        let runs = axes
            .iter()
            .try_fold(seeds.len(), |n, (_, v)| n.checked_mul(v.len()))
            .filter(|&n| n <= MAX_RUNS);
        if runs.is_none() {
            return Err(bad(
                path,
                format!("the grid has more than {MAX_RUNS} runs; narrow it"),
            ));
        }
        // Every combination of the axes (the last axis varies fastest), times the seeds.
        let mut combos: Vec<BTreeMap<String, toml::Value>> = vec![BTreeMap::new()];
        for (k, values) in &axes {
            combos = combos
                .into_iter()
                .flat_map(|c| {
                    values.iter().map(move |v| {
                        let mut c = c.clone();
                        c.insert(k.clone(), v.clone());
                        c
                    })
                })
                .collect();
        }
        let mut points = Vec::new();
        for (g, values) in combos.iter().enumerate() {
            for &seed in &seeds {
                let mut over: toml::Table = values.clone().into_iter().collect();
                over.insert("seed".into(), toml::Value::Integer(seed as i64));
                let pname = format!("p{g:03}-s{seed}");
                over.insert(
                    "name".into(),
                    toml::Value::String(format!("{name}-{pname}")),
                );
                let text = toml::to_string(&over).map_err(|e| bad(path, e.to_string()))?;
                let mut config = RunConfig::merge_toml(&base, &text)
                    .map_err(|e| bad(path, format!("run {pname} ({}): {e}", describe(values))))?;
                if !skin_given {
                    config.skin = RunConfig::skin_for(config.dt);
                }
                config
                    .validate()
                    .map_err(|e| bad(path, format!("run {pname} ({}): {e}", describe(values))))?;
                points.push(Point {
                    index: points.len(),
                    name: pname,
                    grid_point: g,
                    seed,
                    values: values.clone(),
                    particles: model::particle_count(&config),
                    steps: config.total_steps(),
                    turns: config.turns,
                    config,
                    threads: None,
                });
            }
        }
        Ok(Plan {
            name,
            dir,
            axes,
            threads: d.threads,
            speed,
            slurm: d.slurm,
            points,
        })
    }

    /// The folder of the resolved per-run configs.
    pub fn config_dir(&self) -> PathBuf {
        self.dir.join("points")
    }

    /// The folder of the run files.
    pub fn run_dir(&self) -> PathBuf {
        self.dir.join("runs")
    }

    /// The folder of the per-run logs.
    pub fn log_dir(&self) -> PathBuf {
        self.dir.join("logs")
    }

    pub fn config_path(&self, p: &Point) -> PathBuf {
        self.config_dir().join(format!("{}.toml", p.name))
    }

    pub fn output_path(&self, p: &Point) -> PathBuf {
        self.run_dir().join(format!("{}.mcap", p.name))
    }

    /// The runner's view of one point: `granrot-sim --config points/<name>.toml`.
    pub fn spec(&self, p: &Point) -> RunSpec {
        RunSpec {
            name: p.name.clone(),
            output: self.output_path(p),
            args: vec![
                "--config".into(),
                self.config_path(p).to_string_lossy().into_owned(),
            ],
            turns: p.turns,
        }
    }

    pub fn specs(&self) -> Vec<RunSpec> {
        self.points.iter().map(|p| self.spec(p)).collect()
    }

    /// Estimated core-seconds of one point at the plan's speed.
    pub fn core_seconds(&self, p: &Point) -> f64 {
        p.particle_steps() / self.speed
    }

    /// Worker threads of one point: its own, else the plan's (at least 1).
    pub fn threads_of(&self, p: &Point) -> usize {
        p.threads.unwrap_or(self.threads).max(1)
    }

    /// Write every point's resolved config (`points/<name>.toml`) and the plan
    /// (`plan.json`, read by Slurm tasks). A config that exists with other contents is
    /// refused: the sweep description changed under existing runs.
    pub fn write(&self) -> Result<()> {
        let cdir = self.config_dir();
        std::fs::create_dir_all(&cdir).map_err(io(&cdir))?;
        for p in &self.points {
            let path = self.config_path(p);
            let text = format!(
                "# granrot sweep {} run {}: {}\n{}",
                self.name,
                p.name,
                describe(&p.values),
                toml::to_string(&p.config).map_err(|e| CampaignError::Invalid(e.to_string()))?
            );
            match std::fs::read_to_string(&path) {
                Ok(old) if old == text => continue,
                // Only the length changed (the runner continues the run to the new turn), or
                // the skin (which changes no result; a resumed run keeps its file's).
                Ok(old) if only_turns_or_skin_differ(&old, &p.config) => {
                    write_atomic(&path, text.as_bytes())?
                }
                Ok(_)
                    if self.output_path(p).exists()
                        || crate::runner::partial_path(&self.output_path(p)).exists() =>
                {
                    return Err(CampaignError::Invalid(format!(
                        "{} differs from what the description now gives, and run {} has files; \
                         use another output folder for a changed sweep (or delete {})",
                        path.display(),
                        p.name,
                        self.output_path(p).display()
                    )));
                }
                _ => write_atomic(&path, text.as_bytes())?,
            }
        }
        let json = serde_json::to_string_pretty(self)
            .map_err(|e| CampaignError::Invalid(e.to_string()))?;
        write_atomic(&self.dir.join("plan.json"), json.as_bytes())
    }

    /// Read back a plan written by [`Plan::write`].
    pub fn read(path: &Path) -> Result<Plan> {
        let text = std::fs::read_to_string(path).map_err(io(path))?;
        serde_json::from_str(&text).map_err(|e| bad(path, format!("not a sweep plan: {e}")))
    }
}

/// The config text `old` describes `new` but for its number of turns and its skin.
fn only_turns_or_skin_differ(old: &str, new: &RunConfig) -> bool {
    RunConfig::merge_toml(&RunConfig::default(), old).is_ok_and(|o| {
        RunConfig {
            turns: new.turns,
            skin: new.skin,
            ..o
        } == *new
    })
}

/// `gamma_bb=2 gamma_ss=10`.
pub fn describe(values: &BTreeMap<String, toml::Value>) -> String {
    if values.is_empty() {
        return "base parameters".into();
    }
    values
        .iter()
        .map(|(k, v)| format!("{k}={}", value_text(v)))
        .collect::<Vec<_>>()
        .join(" ")
}

/// Short word for a run's state.
pub fn state_word(s: &crate::runner::RunState) -> &'static str {
    match s {
        crate::runner::RunState::Complete => "complete",
        crate::runner::RunState::Resumable { .. } => "resumable",
        crate::runner::RunState::Missing => "missing",
    }
}

/// Hours and minutes, `3 h 05 min`, or seconds under a minute.
pub fn duration_text(seconds: f64) -> String {
    if seconds < 60.0 {
        return format!("{seconds:.0} s");
    }
    let m = (seconds / 60.0).round() as u64;
    if m < 60 {
        format!("{m} min")
    } else {
        format!("{} h {:02} min", m / 60, m % 60)
    }
}

impl Plan {
    /// The table `granrot-sweep plan` prints: one line per run with its varied values, N,
    /// steps, particle-steps, estimated core-hours and current state, then the totals and
    /// the wall time on `jobs` cores.
    pub fn table(&self, jobs: usize) -> String {
        use std::fmt::Write;
        let mut s = String::new();
        let grid = self
            .points
            .iter()
            .map(|p| p.grid_point)
            .max()
            .map_or(0, |g| g + 1);
        let _ = writeln!(
            s,
            "sweep {}: {} runs ({} grid points x {} seeds), {} threads each, in {}",
            self.name,
            self.points.len(),
            grid,
            self.points.len() / grid.max(1),
            self.threads,
            self.dir.display()
        );
        let mut columns = vec![
            ("run".to_string(), Align::Left),
            ("seed".into(), Align::Right),
        ];
        columns.extend(self.axes.iter().map(|(k, _)| (k.clone(), Align::Right)));
        for h in ["N", "turns", "steps", "particle-steps", "core-h"] {
            columns.push((h.into(), Align::Right));
        }
        columns.push(("state".into(), Align::Left));
        let mut table = Table::new(columns);
        let mut total = 0.0;
        let mut todo = 0.0;
        for p in &self.points {
            let st = crate::runner::state(&self.spec(p));
            let mut row = vec![p.name.clone(), p.seed.to_string()];
            row.extend(
                self.axes
                    .iter()
                    .map(|(k, _)| p.values.get(k).map_or(String::new(), value_text)),
            );
            let cs = self.core_seconds(p);
            total += cs;
            if st != crate::runner::RunState::Complete {
                todo += cs;
            }
            row.extend([
                p.particles.to_string(),
                p.turns.to_string(),
                p.steps.to_string(),
                format!("{:.3e}", p.particle_steps()),
                format!("{:.3}", cs / 3600.0),
                state_word(&st).to_string(),
            ]);
            table.row(row);
        }
        s.push_str(&table.text());
        let ps: f64 = self.points.iter().map(Point::particle_steps).sum();
        let jobs = jobs.max(1);
        let _ = writeln!(
            s,
            "total: {:.3e} particle-steps, {:.2} core-hours at {:.2} M particle-steps/s per core \
             (still to run: {:.2} core-hours, about {} of wall time with {} runs at a time of {} \
             threads, if the threads scale and the cores are free)",
            ps,
            total / 3600.0,
            self.speed / 1e6,
            todo / 3600.0,
            duration_text(todo / (jobs.min(self.points.len().max(1)) * self.threads.max(1)) as f64),
            jobs,
            self.threads
        );
        s
    }
}

/// Write through a temporary file and rename (`tools::output::write_atomic`), creating the
/// folder, so readers never see half a file.
pub(crate) fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(io(dir))?;
    }
    Ok(tools::output::write_atomic(path, bytes)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plan(text: &str) -> Result<Plan> {
        let dir = std::env::temp_dir().join(format!(
            "granrot-sweep-test-{}-{}",
            std::process::id(),
            text.len()
        ));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("s.toml");
        std::fs::write(&p, text).unwrap();
        let r = Plan::load(&p, Some(&dir.join("out")), None);
        let _ = std::fs::remove_dir_all(&dir);
        r
    }

    #[test]
    fn grid_points_seeds_and_values() {
        let p = plan(
            "preset = \"A\"\nturns = 2\nseeds = 2\n[set]\nlength = 12\ndiameter = 10\n[vary]\ngamma_bw = [2, 10]\ngamma_sw = { from = 2, to = 10, count = 3 }\n",
        )
        .unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(p.points.len(), 2 * 3 * 2);
        let last = p.points.last().unwrap();
        assert_eq!(last.name, "p005-s2");
        assert_eq!(last.config.gamma_bw, 10.0);
        assert_eq!(last.config.gamma_sw, 10.0);
        assert_eq!(last.config.seed, 2);
        assert_eq!(last.config.length, 12.0);
        assert_eq!(p.points[2].config.gamma_sw, 6.0);
        // A's other parameters are kept.
        assert_eq!(last.config.gamma_bb, 10.0);
        assert_eq!(
            last.steps,
            (2.0 * last.config.steps_per_turn()).round() as u64
        );
        assert!(last.particles > 100);
    }

    #[test]
    fn bad_descriptions_are_refused_with_the_reason() {
        for (text, needle) in [
            ("turns = 2\n[vary]\ngama_bw = [1]\n", "gama_bw"),
            ("turns = 2\n[vary]\ngamma_bw = []\n", "empty"),
            (
                "turns = 2\n[vary]\ngamma_bw = { from = 1, to = 3 }\n",
                "exactly one",
            ),
            ("turns = 2\n[set]\nseed = 3\n", "cannot be set"),
            ("turns = -1\n", "positive"),
            ("turns = 2\nseeds = 0\n", "at least 1"),
            ("preset = \"Z\"\nturns = 2\n", "unknown preset"),
            ("turns = 2\n[vary]\nlength = [12, -4]\n", "p001-s1"),
            ("turns = 2\nbogus = 1\n", "bogus"),
        ] {
            let e = plan(text)
                .err()
                .unwrap_or_else(|| panic!("{text:?} accepted"));
            assert!(e.to_string().contains(needle), "{text:?}: {e}");
        }
    }

    #[test]
    fn a_skin_nobody_names_follows_each_runs_step_and_a_named_one_stays() {
        let base = "preset = \"A\"\nturns = 2\n[set]\nlength = 12\ndiameter = 10\n";
        let p = plan(&format!("{base}[vary]\ndt = [0.005, 0.01]\n")).unwrap();
        let skins: Vec<f64> = p.points.iter().map(|q| q.config.skin).collect();
        assert_eq!(skins, [0.4, RunConfig::skin_for(0.01)]);
        assert!(skins[1] > 0.4);
        let p = plan(&format!("{base}skin = 0.5\n[vary]\ndt = [0.005, 0.01]\n")).unwrap();
        assert!(p.points.iter().all(|q| q.config.skin == 0.5));
        let p = plan(&format!("{base}[vary]\nskin = [0.3, 0.6]\n")).unwrap();
        let skins: Vec<f64> = p.points.iter().map(|q| q.config.skin).collect();
        assert_eq!(skins, [0.3, 0.6]);
    }

    #[test]
    fn values_print_as_written() {
        assert_eq!(value_text(&toml::Value::Float(10.0)), "10");
        assert_eq!(value_text(&toml::Value::Float(2.5)), "2.5");
        assert_eq!(value_text(&toml::Value::String("capped".into())), "capped");
    }
}
