//! One member of the outcome study: run (or read back from its MCAP file), its outcomes
//! measured from the recorded slices, and its record saved beside the others so that an
//! interrupted study resumes.

use super::*;
use crate::study::load_average;

/// What one run's slices give.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Outcomes {
    /// None: the band count never stayed non-zero for the persistence (censored).
    pub onset_turn: Option<f64>,
    /// `(turn, band count)` at each of [`OutcomeOptions::count_turns`].
    pub counts_at: Vec<(f64, usize)>,
    pub wavelength: Option<f64>,
    #[serde(deserialize_with = "crate::json::nan_if_null")]
    pub contrast: f64,
    /// The tracker's Table I summary ("8 -> 6", "-", …) and final count.
    pub table: String,
    pub final_count: usize,
    /// The tracker's band-count history, `(turn, count)` from that turn on.
    pub counts: Vec<(f64, usize)>,
    pub first_turn: f64,
    pub last_turn: f64,
    pub snapshots: u64,
}

impl Outcomes {
    /// The numbers the rule compares, in the order of [`OutcomeOptions::outcome_names`]:
    /// a censored onset counts as the run's length, a missing wavelength is NaN.
    pub fn values(&self, turns: f64) -> Vec<f64> {
        let mut v = vec![self.onset_turn.unwrap_or(turns)];
        v.extend(self.counts_at.iter().map(|c| c.1 as f64));
        v.push(self.wavelength.unwrap_or(f64::NAN));
        v.push(self.contrast);
        v
    }
}

/// The record of one finished run (its JSON file).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunRecord {
    pub scene: Scene,
    pub setting: Setting,
    pub seed: u64,
    pub length: f64,
    pub turns: f64,
    pub particles: usize,
    pub steps: u64,
    /// CPU core-seconds of the run (process CPU clock; the engine runs on one thread).
    #[serde(deserialize_with = "crate::json::nan_if_null")]
    pub cpu_seconds: f64,
    pub wall_seconds: f64,
    #[serde(deserialize_with = "crate::json::nan_if_null")]
    pub cpu_seconds_per_turn: f64,
    /// Particle-steps per CPU second.
    #[serde(deserialize_with = "crate::json::nan_if_null")]
    pub particle_steps_per_cpu_second: f64,
    /// The stability guard's message if the run went unstable (then no outcomes).
    pub unstable: Option<String>,
    pub outcomes: Option<Outcomes>,
    /// Unix time the run finished.
    pub finished_unix: u64,
    /// Load average while it ran (`/proc/loadavg` at the end), for reading the cost.
    pub load_average: Option<String>,
}

impl RunRecord {
    pub fn id(&self) -> RunId {
        RunId {
            scene: self.scene,
            setting: self.setting,
            seed: self.seed,
        }
    }
}

/// Band-tracks one run's slice snapshots `(turn, small fraction per slice)` into its
/// outcomes: the same tracker, parameters and arithmetic as for a recorded file
/// ([`outcomes_of_recording`]).
pub fn analyse(
    grid: AxialGrid,
    snapshots: &[(f64, Vec<f64>)],
    opts: &OutcomeOptions,
) -> Result<Outcomes> {
    let (Some(first), Some(last)) = (snapshots.first(), snapshots.last()) else {
        return Err(AccuracyError::Invalid(
            "a run without slice snapshots".into(),
        ));
    };
    let (first_turn, last_turn) = (first.0, last.0);
    let params = tools::cli::TrackerArgs::default().params(last_turn - first_turn);
    let mut tracker = BandTracker::new(params, grid)?;
    for (t, c) in snapshots {
        tracker.push(*t, c)?;
    }
    let report = tracker.finish()?;
    let summary = report.summary();
    let contrast = {
        let from = last_turn - opts.contrast_turns;
        let s: Vec<f64> = snapshots
            .iter()
            .filter(|(t, _)| *t > from + 1e-9)
            .map(|(_, c)| axial_std(c))
            .collect();
        s.iter().sum::<f64>() / s.len().max(1) as f64
    };
    Ok(Outcomes {
        onset_turn: onset_turn(&report.counts, opts.onset_persist, last_turn),
        counts_at: opts
            .count_turns
            .iter()
            .map(|&t| (t, count_at(&report.counts, t)))
            .collect(),
        wavelength: summary.final_wavelength,
        contrast,
        table: summary.table,
        final_count: summary.final_count,
        counts: report.counts.iter().map(|c| (c.turn, c.count)).collect(),
        first_turn,
        last_turn,
        snapshots: snapshots.len() as u64,
    })
}

/// Standard deviation across the non-empty slices (population form).
pub fn axial_std(c: &[f64]) -> f64 {
    let v: Vec<f64> = c.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return f64::NAN;
    }
    let m = v.iter().sum::<f64>() / v.len() as f64;
    (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / v.len() as f64).sqrt()
}

/// The band count in force at `turn` (0 before the first change).
pub fn count_at(history: &[CountChange], turn: f64) -> usize {
    history
        .iter()
        .take_while(|c| c.turn <= turn + 1e-9)
        .last()
        .map_or(0, |c| c.count)
}

/// The first turn from which the count stays non-zero for `persist` turns, within a record
/// that ends at `last_turn`.
pub fn onset_turn(history: &[CountChange], persist: f64, last_turn: f64) -> Option<f64> {
    let mut start: Option<f64> = None;
    for c in history {
        match (c.count > 0, start) {
            (true, None) => start = Some(c.turn),
            (false, Some(s)) => {
                if c.turn - s >= persist {
                    return Some(s);
                }
                start = None;
            }
            _ => {}
        }
    }
    start.filter(|s| last_turn - s >= persist)
}

/// The outcomes of a recorded run file, from its `/granrot/slices` alone.
pub fn outcomes_of_recording(path: &Path, opts: &OutcomeOptions) -> Result<Outcomes> {
    let rec = tools::recording::Recording::open(path)?;
    let grid = rec.slice_grid()?.ok_or_else(|| AccuracyError::Read {
        path: path.display().to_string(),
        why: "no slice snapshots".into(),
    })?;
    let mut snaps = Vec::new();
    rec.stream_slices(&grid, |t, c| {
        snaps.push((t, c.to_vec()));
        Ok(())
    })?;
    analyse(grid, &snaps, opts)
}

/// Keeps the slice snapshots of a run (and optionally records it to a file).
struct Collect<'a> {
    snapshots: Vec<(f64, Vec<f64>)>,
    grid: Option<(f64, f64, usize)>,
    recorder: Option<Recorder>,
    progress: &'a mut dyn Progress,
    reported: u64,
}

impl<R: Real> Observer<R> for Collect<'_> {
    fn particles(&mut self, e: &Engine<R>) -> std::result::Result<(), SimError> {
        match &mut self.recorder {
            Some(r) => Observer::<R>::particles(r, e),
            None => Ok(()),
        }
    }
    fn frame(&mut self, e: &Engine<R>) -> std::result::Result<(), SimError> {
        match &mut self.recorder {
            Some(r) => Observer::<R>::frame(r, e),
            None => Ok(()),
        }
    }
    fn slices(&mut self, e: &Engine<R>, v: &SliceVolumes) -> std::result::Result<(), SimError> {
        self.grid
            .get_or_insert((v.y_min, v.slice_width, v.small_volume.len()));
        self.snapshots.push((e.turn(), v.small_fraction()));
        match &mut self.recorder {
            Some(r) => Observer::<R>::slices(r, e, v),
            None => Ok(()),
        }
    }
    fn diagnostics(
        &mut self,
        e: &Engine<R>,
        d: &Diagnostics,
        rate: f64,
        wall: f64,
    ) -> std::result::Result<(), SimError> {
        match &mut self.recorder {
            Some(r) => Observer::<R>::diagnostics(r, e, d, rate, wall),
            None => Ok(()),
        }
    }
    fn checkpoint(&mut self, e: &Engine<R>, c: &Checkpoint) -> std::result::Result<(), SimError> {
        match &mut self.recorder {
            Some(r) => Observer::<R>::checkpoint(r, e, c),
            None => Ok(()),
        }
    }
    fn progress(&mut self, step: u64, _total: u64, _wall: f64) {
        self.progress.advance(step - self.reported);
        self.reported = step;
    }
}

/// Runs one member of the study in this process and measures it; `record` also writes the
/// run's MCAP file there. A run the stability guard stops is a record with `unstable`.
pub fn run_one(
    opts: &OutcomeOptions,
    id: &RunId,
    record: Option<&Path>,
    progress: &mut dyn Progress,
) -> Result<RunRecord> {
    let cfg = opts.config(id.scene, &id.setting, id.seed);
    cfg.validate()?;
    match cfg.arithmetic {
        Arithmetic::F64 => run_typed::<f64>(opts, id, &cfg, record, progress),
        Arithmetic::F32 => run_typed::<f32>(opts, id, &cfg, record, progress),
    }
}

fn run_typed<R: Real>(
    opts: &OutcomeOptions,
    id: &RunId,
    cfg: &RunConfig,
    record: Option<&Path>,
    progress: &mut dyn Progress,
) -> Result<RunRecord> {
    let mut e = Engine::<R>::new(cfg)?;
    let n = e.len();
    let recorder = match record {
        Some(p) => Some(Recorder::create(p, cfg, n)?),
        None => None,
    };
    let mut obs = Collect {
        snapshots: Vec::new(),
        grid: None,
        recorder,
        progress,
        reported: 0,
    };
    let total = cfg.total_steps();
    let stop = AtomicBool::new(false);
    // The clocks start after the initial state is built, as a recorded run's speed does.
    let (cpu0, wall0) = (process_cpu_seconds(), Instant::now());
    let ran = sim::run::run(&mut e, &cfg.record, total, &mut obs, &stop);
    let (cpu1, wall) = (process_cpu_seconds(), wall0.elapsed().as_secs_f64());
    obs.progress.advance(total.saturating_sub(obs.reported));
    let cpu = match (cpu0, cpu1) {
        (Some(a), Some(b)) => b - a,
        _ => f64::NAN,
    };
    if let Some(r) = obs.recorder.take() {
        r.finish()?;
    }
    let steps = e.step_count();
    let turns_done = steps as f64 / cfg.steps_per_turn();
    let (unstable, outcomes) = match ran {
        Ok(_) => {
            let (y_min, w, k) = obs
                .grid
                .ok_or_else(|| AccuracyError::Invalid("the run gave no slices".into()))?;
            let grid = AxialGrid::new(y_min, w, k, cfg.periodic())?;
            (None, Some(analyse(grid, &obs.snapshots, opts)?))
        }
        Err(err @ SimError::Model(ModelError::Unstable { .. })) => (Some(err.to_string()), None),
        Err(err) => return Err(err.into()),
    };
    Ok(RunRecord {
        scene: id.scene,
        setting: id.setting,
        seed: id.seed,
        length: opts.length,
        turns: opts.turns,
        particles: n,
        steps,
        cpu_seconds: cpu,
        wall_seconds: wall,
        cpu_seconds_per_turn: cpu / turns_done,
        particle_steps_per_cpu_second: steps as f64 * n as f64 / cpu,
        unstable,
        outcomes,
        finished_unix: std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_secs()),
        load_average: load_average(),
    })
}

/// The folder of per-run records.
pub fn runs_dir(out: &Path) -> PathBuf {
    out.join("runs")
}

/// Writes a run's record into `out/runs/` (atomically: a temporary name, then renamed).
pub fn save(out: &Path, opts: &OutcomeOptions, r: &RunRecord) -> Result<PathBuf> {
    let dir = runs_dir(out);
    std::fs::create_dir_all(&dir).map_err(|e| AccuracyError::Write {
        path: dir.display().to_string(),
        why: e.to_string(),
    })?;
    let p = dir.join(r.id().file_name(opts));
    let mut json = serde_json::to_vec_pretty(r).map_err(|e| AccuracyError::Write {
        path: p.display().to_string(),
        why: e.to_string(),
    })?;
    json.push(b'\n');
    tools::output::write_atomic(&p, &json)?;
    Ok(p)
}

/// Every record in `out/runs/` that belongs to `opts` (its length, turns, scenes,
/// settings and seeds); others (another length, say) are left alone.
pub fn load(out: &Path, opts: &OutcomeOptions) -> Result<Vec<RunRecord>> {
    let dir = runs_dir(out);
    let Ok(rd) = std::fs::read_dir(&dir) else {
        return Ok(Vec::new());
    };
    let wanted: Vec<String> = opts.plan().iter().map(|r| r.file_name(opts)).collect();
    let mut names: Vec<PathBuf> = rd
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| wanted.iter().any(|w| w == n))
        })
        .collect();
    names.sort();
    let mut v = Vec::new();
    for p in names {
        let err = |why: String| AccuracyError::Read {
            path: p.display().to_string(),
            why,
        };
        let bytes = std::fs::read(&p).map_err(|e| err(e.to_string()))?;
        v.push(serde_json::from_slice(&bytes).map_err(|e| err(e.to_string()))?);
    }
    Ok(v)
}

/// The runs of the plan (restricted by `only`) whose record is not in `out` yet, in order.
pub fn pending(out: &Path, opts: &OutcomeOptions, only: &dyn Fn(&RunId) -> bool) -> Vec<RunId> {
    let dir = runs_dir(out);
    opts.plan()
        .into_iter()
        .filter(|r| only(r) && !dir.join(r.file_name(opts)).exists())
        .collect()
}
