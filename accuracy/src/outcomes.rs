//! Segregation outcomes against the speed settings, over seed ensembles (issue 20, items 1-2).
//!
//! The 5-turn study of [`crate::study`] measures bed observables; this one asks what a user
//! of the model asks: *does a cheaper setting give the same segregation?* Each run starts
//! from the model's own initial state (the FCC lattice at ρ with random velocities, Sec. II
//! of Rapaport 2002, `sim::init`) with its own seed, turns for a fixed number of turns, and
//! its slice concentrations (DESIGN §4: small volume over particle volume per axial slice,
//! the same numbers a recorded file's `/granrot/slices` holds) go through the project's band
//! tracker ([`tools::tracking::BandTracker`] with `granrot-bands`' default parameters, as
//! `campaign::reproduce::analyse` uses it). Per run ([`Outcomes`]):
//!
//! - **onset turn**: the first count change to a non-zero band count after which the count
//!   stays non-zero for [`OutcomeOptions::onset_persist`] turns (10); a run without one is
//!   censored at its length (the value used in the ensemble statistics is the run's length);
//! - **band count** at fixed turns ([`OutcomeOptions::count_turns`]);
//! - **wavelength**: the tracker's dominant axial wavelength at its last sample (none
//!   without bands);
//! - **contrast**: the standard deviation across slices of the small-particle fraction,
//!   averaged over the snapshots of the last turn;
//! - **cost**: CPU core-seconds per turn of the run (the process's CPU clock around the
//!   run, the engine on one thread), and its wall time.
//!
//! Scenes: the segregating scene is preset A's cross-section (D = 16, ρ = 0.3, b = 1.3,
//! Ω = 0.5, periodic, mixed start, γ_s^bb = 10, γ_s^ss = 2, γ_s^bw = 10, γ_s^sw = 2) on a
//! shorter axis; the control is preset F (the same geometry with γ_s^bb = 2, γ_s^ss = 10,
//! γ_s^bw = 2, γ_s^sw = 10), which the paper finds does not segregate (Table I: "-").
//!
//! Settings: the dt sweep in f64 at the default skin (the smallest dt is the reference),
//! f32 at the paper's dt, and other skins at the paper's dt (a control: trajectories do not
//! depend on the rebuild schedule, so a skin must change no outcome, only the cost).
//!
//! **The rule** ([`decide`]): per outcome of the segregating scene, the *band of chance* is
//! the pooled seed-to-seed standard deviation `s_p = sqrt((s_ref² + s²)/2)` of the reference
//! ensemble and the setting's: what changing the seed alone moves an outcome by. With few
//! seeds the difference of two ensemble means is itself uncertain by
//! `s_p sqrt(1/n_ref + 1/n)`, so the band is `max(s_p, 2 s_p sqrt(1/n_ref + 1/n))` (at 5
//! seeds each: 1.26 s_p; from 8 seeds each on: s_p): a setting changes an outcome only
//! when the change is both larger than the seed-to-seed spread and resolved by the
//! ensembles. A setting *stays inside* when, for every outcome defined in the reference,
//! the difference of the ensemble means is within that band, none of its runs (in either
//! scene) went unstable, both ensembles of the segregating scene have at least
//! [`MIN_SEEDS`] runs, and the control ensemble (also at least [`MIN_SEEDS`] runs) has no
//! run with an onset. (The control's outcomes are shown against its own reference too, but
//! only its staying unsegregated is required: its contrast and counts are noise about a
//! mixed bed, and judging them as well would reject unchanged settings by chance.) A setting
//! is *acceptable* when it stays inside and so does every setting it builds on: every
//! smaller dt of the sweep (a dt that changes an outcome is not trusted beyond), and for f32
//! or another skin the sweep's setting at the same dt. The cheapest acceptable setting (mean
//! CPU seconds per turn over its runs in both scenes) is the choice; the most expensive
//! setting that does not stay inside is *the first that changes an outcome*.
//!
//! Every finished run is one small JSON file in the output folder ([`RunRecord`]); a rerun
//! skips the runs whose file exists, so the study resumes and can be split into parts
//! (scenes, settings, seeds) that write into the same folder.

use crate::error::{AccuracyError, Result};
use crate::study::{Progress, process_cpu_seconds};
use serde::{Deserialize, Serialize};
use sim::SimError;
use sim::engine::{Checkpoint, Diagnostics, Engine};
use sim::params::{Arithmetic, RunConfig};
use sim::real::Real;
use sim::record::Recorder;
use sim::run::Observer;
use sim::slices::SliceVolumes;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::time::Instant;
use tools::scene::AxialGrid;
use tools::tracking::{BandTracker, CountChange};

/// Fewest runs an ensemble needs before [`decide`] judges it (a spread needs two).
pub const MIN_SEEDS: usize = 2;

/// The two scenes of the study.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Scene {
    /// Preset A's coefficients: segregates into bands within tens of turns.
    A,
    /// Preset F's coefficients, same geometry: stays mixed (the control).
    F,
}

impl Scene {
    pub fn id(self) -> &'static str {
        match self {
            Scene::A => "A",
            Scene::F => "F",
        }
    }

    pub fn parse(s: &str) -> Result<Scene> {
        match s.trim().to_ascii_uppercase().as_str() {
            "A" => Ok(Scene::A),
            "F" => Ok(Scene::F),
            other => Err(AccuracyError::Invalid(format!(
                "unknown scene {other:?} (A: segregating, F: control)"
            ))),
        }
    }

    /// Whether the scene is the control that must stay unsegregated.
    pub fn is_control(self) -> bool {
        self == Scene::F
    }

    /// The preset's run with the axis set to `length`, one thread, `turns`, `seed`.
    /// Slices as every recorded run has them (every 0.1 turn, width 1); a recorded copy
    /// ([`run_one`]'s `record`) keeps frames only at the start and the end, and no scenes.
    pub fn config(self, length: f64, turns: f64, seed: u64) -> RunConfig {
        let p = sim::presets::find(self.id())
            .expect("presets A and F are in Table I")
            .config;
        RunConfig {
            length,
            turns,
            seed,
            threads: 1,
            name: format!("{}, L = {length}, seed {seed}", self.id()),
            record: sim::params::Recording {
                frame_every: turns.max(0.1),
                scene_every: 0.0,
                ..p.record.clone()
            },
            ..p
        }
    }
}

/// One combination of the speed knobs.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Setting {
    pub dt: f64,
    pub skin: f64,
    pub arithmetic: Arithmetic,
}

/// The skin of every preset (`RunConfig` default), the dt sweep's skin.
pub const DEFAULT_SKIN: f64 = 0.4;
/// The paper's dt, where f32 and the other skins are measured.
pub const PAPER_DT: f64 = 0.005;

impl Setting {
    pub fn f64(dt: f64) -> Setting {
        Setting {
            dt,
            skin: DEFAULT_SKIN,
            arithmetic: Arithmetic::F64,
        }
    }

    /// Which knob differs from the dt sweep's.
    pub fn knob(&self) -> Knob {
        if self.arithmetic == Arithmetic::F32 {
            Knob::Arithmetic
        } else if self.skin != DEFAULT_SKIN {
            Knob::Skin
        } else {
            Knob::Dt
        }
    }

    /// `dt0.005`, `dt0.005-f32`, `dt0.005-skin0.8`: file names and `--settings`.
    pub fn key(&self) -> String {
        let mut k = format!("dt{}", self.dt);
        if self.arithmetic == Arithmetic::F32 {
            k.push_str("-f32");
        }
        if self.skin != DEFAULT_SKIN {
            k.push_str(&format!("-skin{}", self.skin));
        }
        k
    }

    pub fn label(&self) -> String {
        let a = match self.arithmetic {
            Arithmetic::F64 => "f64",
            Arithmetic::F32 => "f32",
        };
        format!("dt {} skin {} {a}", self.dt, self.skin)
    }
}

/// Which knob a setting turns away from the dt sweep.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Knob {
    Dt,
    Arithmetic,
    Skin,
}

/// Everything that defines an outcome study.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct OutcomeOptions {
    /// Cylinder length L (periodic).
    pub length: f64,
    pub turns: f64,
    pub seeds: Vec<u64>,
    pub scenes: Vec<Scene>,
    /// dt values of the sweep (f64, default skin); the smallest is the reference.
    pub dts: Vec<f64>,
    /// Whether f32 at the paper's dt is measured.
    pub f32: bool,
    /// Other skins at the paper's dt (controls).
    pub skins: Vec<f64>,
    /// Turns at which the band count is read.
    pub count_turns: Vec<f64>,
    /// How long the band count must stay non-zero for an onset, turns.
    pub onset_persist: f64,
    /// Length of the end of the run the contrast is averaged over, turns.
    pub contrast_turns: f64,
}

impl OutcomeOptions {
    /// The study of docs/ACCURACY.md: L = 64 (about 2,330 grains), 150 turns, seeds 1-5,
    /// dt 0.0025-0.0125 and beyond (0.015, 0.02: the stability scan's usable range ends
    /// at 0.0225), f32, skin 0.8.
    pub fn full() -> OutcomeOptions {
        OutcomeOptions {
            length: 64.0,
            turns: 150.0,
            seeds: (1..=5).collect(),
            scenes: vec![Scene::A, Scene::F],
            dts: vec![0.0025, 0.005, 0.0075, 0.01, 0.0125, 0.015, 0.02],
            f32: true,
            skins: vec![0.8],
            count_turns: vec![50.0, 100.0, 150.0],
            onset_persist: 10.0,
            contrast_turns: 1.0,
        }
    }

    pub fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(AccuracyError::Invalid(m));
        if !(self.length.is_finite() && self.length >= 4.0) {
            return bad(format!("length must be at least 4, got {}", self.length));
        }
        if !(self.turns.is_finite() && self.turns > 0.0) {
            return bad(format!("turns must be positive, got {}", self.turns));
        }
        if self.seeds.is_empty() || self.scenes.is_empty() || self.dts.is_empty() {
            return bad("needs at least one seed, scene and dt".into());
        }
        if self.dts.iter().any(|&d| !(d.is_finite() && d > 0.0)) {
            return bad("every dt must be positive".into());
        }
        if (self.f32 || !self.skins.is_empty()) && !self.dts.contains(&PAPER_DT) {
            return bad(format!(
                "f32 and the skins are measured at dt {PAPER_DT}; the sweep must include it"
            ));
        }
        if self
            .count_turns
            .iter()
            .any(|&t| !(t > 0.0 && t <= self.turns))
        {
            return bad(format!(
                "band-count turns must lie in (0, {}], got {:?}",
                self.turns, self.count_turns
            ));
        }
        if !(self.onset_persist >= 0.0 && self.contrast_turns > 0.0) {
            return bad("onset persistence >= 0 and contrast turns > 0".into());
        }
        for s in self.settings() {
            let cfg = RunConfig {
                dt: s.dt,
                skin: s.skin,
                arithmetic: s.arithmetic,
                ..self.scenes[0].config(self.length, self.turns, self.seeds[0])
            };
            cfg.validate()?;
        }
        Ok(())
    }

    pub fn reference(&self) -> Setting {
        Setting::f64(self.dts.iter().copied().fold(f64::INFINITY, f64::min))
    }

    /// Every setting: the dt sweep in increasing dt, f32, the skins.
    pub fn settings(&self) -> Vec<Setting> {
        let mut dts = self.dts.clone();
        dts.sort_by(f64::total_cmp);
        dts.dedup();
        let mut s: Vec<Setting> = dts.into_iter().map(Setting::f64).collect();
        if self.f32 {
            s.push(Setting {
                arithmetic: Arithmetic::F32,
                ..Setting::f64(PAPER_DT)
            });
        }
        for &skin in &self.skins {
            if skin != DEFAULT_SKIN {
                s.push(Setting {
                    skin,
                    ..Setting::f64(PAPER_DT)
                });
            }
        }
        s
    }

    /// The run's configuration.
    pub fn config(&self, scene: Scene, s: &Setting, seed: u64) -> RunConfig {
        RunConfig {
            dt: s.dt,
            skin: s.skin,
            arithmetic: s.arithmetic,
            ..scene.config(self.length, self.turns, seed)
        }
    }

    /// How informative a run is, lower first: the segregating scene at the reference and
    /// the paper's dt, then its other dts up to 0.0125, then the control at those dts,
    /// then f32 and the skins, then the dts beyond 0.0125.
    fn tier(&self, scene: Scene, s: &Setting) -> u32 {
        let sweep = s.knob() == Knob::Dt;
        match (scene, sweep) {
            _ if sweep && s.dt > 0.0125 => 4,
            (_, false) => 3,
            (Scene::A, true) if *s == self.reference() || s.dt == PAPER_DT => 0,
            (Scene::A, true) => 1,
            (Scene::F, true) => 2,
        }
    }

    /// Every run in the order it is done: by [`Self::tier`], then scene, setting, seed.
    pub fn plan(&self) -> Vec<RunId> {
        let mut runs = Vec::new();
        for &scene in &self.scenes {
            for s in self.settings() {
                for &seed in &self.seeds {
                    runs.push(RunId {
                        scene,
                        setting: s,
                        seed,
                    });
                }
            }
        }
        runs.sort_by_key(|r| {
            (
                self.tier(r.scene, &r.setting),
                r.scene as u8,
                r.setting.dt.to_bits(),
            )
        });
        runs
    }

    /// Steps of one run.
    pub fn steps(&self, r: &RunId) -> u64 {
        self.config(r.scene, &r.setting, r.seed).total_steps()
    }

    /// The names of the outcomes, in the order of [`Outcomes::values`].
    pub fn outcome_names(&self) -> Vec<String> {
        let mut v = vec!["onset turn".to_string()];
        v.extend(
            self.count_turns
                .iter()
                .map(|t| format!("bands at turn {t}")),
        );
        v.push("wavelength".into());
        v.push("contrast".into());
        v
    }
}

/// One run of the study.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RunId {
    pub scene: Scene,
    pub setting: Setting,
    pub seed: u64,
}

impl RunId {
    /// The file name of its record: scene, length, turns, setting, seed.
    pub fn file_name(&self, opts: &OutcomeOptions) -> String {
        format!(
            "{}-L{}-T{}-{}-seed{}.json",
            self.scene.id(),
            opts.length,
            opts.turns,
            self.setting.key(),
            self.seed
        )
    }
}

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

fn load_average() -> Option<String> {
    std::fs::read_to_string("/proc/loadavg")
        .ok()
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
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
        Err(err @ SimError::Unstable { .. }) => (Some(err.to_string()), None),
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

/// Mean and sample standard deviation of the finite values (NaN when none; spread NaN
/// below two).
pub fn mean_sd(v: &[f64]) -> (f64, f64, usize) {
    let f: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    let n = f.len();
    if n == 0 {
        return (f64::NAN, f64::NAN, 0);
    }
    let m = f.iter().sum::<f64>() / n as f64;
    let sd = if n < 2 {
        f64::NAN
    } else {
        (f.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n as f64 - 1.0)).sqrt()
    };
    (m, sd, n)
}

/// One scene at one setting over its seeds.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Ensemble {
    pub scene: Scene,
    pub setting: Setting,
    pub seeds: Vec<u64>,
    /// Runs the stability guard stopped.
    pub unstable: Vec<u64>,
    /// Per outcome: mean, seed-to-seed standard deviation, number of finite values.
    pub mean: Vec<f64>,
    pub spread: Vec<f64>,
    pub defined: Vec<usize>,
    /// Seeds whose band count stayed non-zero for the persistence (an onset).
    pub segregated: Vec<u64>,
    pub cpu_seconds_per_turn: f64,
    pub cpu_spread: f64,
    pub particles: usize,
    /// Outcomes identical seed by seed to the sweep's run at the same dt (skins only).
    pub identical_to_sweep: Option<bool>,
}

/// Groups records into ensembles, in the order of the settings, per scene.
pub fn ensembles(opts: &OutcomeOptions, records: &[RunRecord]) -> Vec<Ensemble> {
    let mut out = Vec::new();
    for &scene in &opts.scenes {
        for s in opts.settings() {
            let rs: Vec<&RunRecord> = records
                .iter()
                .filter(|r| r.scene == scene && r.setting == s)
                .collect();
            if rs.is_empty() {
                continue;
            }
            let vals: Vec<Vec<f64>> = rs
                .iter()
                .filter_map(|r| r.outcomes.as_ref().map(|o| o.values(opts.turns)))
                .collect();
            let k = opts.outcome_names().len();
            let (mut mean, mut spread, mut defined) = (vec![], vec![], vec![]);
            for j in 0..k {
                let col: Vec<f64> = vals.iter().map(|v| v[j]).collect();
                let (m, sd, n) = mean_sd(&col);
                mean.push(m);
                spread.push(sd);
                defined.push(n);
            }
            let cost: Vec<f64> = rs.iter().map(|r| r.cpu_seconds_per_turn).collect();
            let (c, cs, _) = mean_sd(&cost);
            let identical_to_sweep = (s.knob() == Knob::Skin).then(|| {
                rs.iter().all(|r| {
                    records
                        .iter()
                        .find(|q| {
                            q.scene == scene && q.seed == r.seed && q.setting == Setting::f64(s.dt)
                        })
                        .is_none_or(|q| q.outcomes == r.outcomes)
                })
            });
            out.push(Ensemble {
                scene,
                setting: s,
                seeds: rs
                    .iter()
                    .filter(|r| r.outcomes.is_some())
                    .map(|r| r.seed)
                    .collect(),
                unstable: rs
                    .iter()
                    .filter(|r| r.unstable.is_some())
                    .map(|r| r.seed)
                    .collect(),
                mean,
                spread,
                defined,
                segregated: rs
                    .iter()
                    .filter(|r| r.outcomes.as_ref().is_some_and(|o| o.onset_turn.is_some()))
                    .map(|r| r.seed)
                    .collect(),
                cpu_seconds_per_turn: c,
                cpu_spread: cs,
                particles: rs[0].particles,
                identical_to_sweep,
            });
        }
    }
    out
}

/// One outcome of one scene at one setting against the reference ensemble.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Deviation {
    pub outcome: String,
    /// Setting's mean minus the reference's.
    pub deviation: f64,
    /// The band of chance: the pooled seed-to-seed standard deviation.
    pub band: f64,
    pub inside: bool,
}

/// One scene at one setting, judged.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SceneVerdict {
    pub scene: Scene,
    pub deviations: Vec<Deviation>,
    /// None: not judged (too few seeds, or the ensemble is missing); why in `note`.
    pub inside: Option<bool>,
    pub note: String,
}

/// A setting against the rule.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Verdict {
    pub setting: Setting,
    pub is_reference: bool,
    /// Mean CPU seconds per turn over its runs in every scene.
    pub cost: f64,
    pub scenes: Vec<SceneVerdict>,
    /// Stays inside in every scene and the control stays unsegregated (None: not judged).
    pub inside: Option<bool>,
    /// Inside, and so is every setting it builds on.
    pub acceptable: bool,
}

/// The rule's result.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Decision {
    pub verdicts: Vec<Verdict>,
    /// The cheapest acceptable setting.
    pub chosen: Option<Setting>,
    /// The most expensive setting that does not stay inside, and why.
    pub first_change: Option<(Setting, String)>,
}

/// The band of chance of outcome `j` between the reference ensemble `r` and `e`: the pooled
/// seed-to-seed standard deviation, at least twice the standard error of the difference of
/// the two means (module documentation).
pub fn band_of_chance(r: &Ensemble, e: &Ensemble, j: usize) -> f64 {
    // A spread of one defined value is unknown; it counts as no spread.
    let sd = |x: f64| if x.is_finite() { x } else { 0.0 };
    let pooled = ((sd(r.spread[j]).powi(2) + sd(e.spread[j]).powi(2)) / 2.0).sqrt();
    let (nr, ne) = (r.defined[j].max(1) as f64, e.defined[j].max(1) as f64);
    pooled.max(2.0 * pooled * (1.0 / nr + 1.0 / ne).sqrt())
}

fn judge_scene(
    names: &[String],
    reference: Option<&Ensemble>,
    e: Option<&Ensemble>,
    control: bool,
    scene: Scene,
) -> SceneVerdict {
    let not = |note: String| SceneVerdict {
        scene,
        deviations: vec![],
        inside: None,
        note,
    };
    let (Some(r), Some(e)) = (reference, e) else {
        return not("not run".into());
    };
    if !e.unstable.is_empty() {
        return SceneVerdict {
            scene,
            deviations: vec![],
            inside: Some(false),
            note: format!("unstable (seeds {:?})", e.unstable),
        };
    }
    if r.seeds.len() < MIN_SEEDS || e.seeds.len() < MIN_SEEDS {
        return not(format!(
            "{} and {} seeds; at least {MIN_SEEDS} each are needed",
            r.seeds.len(),
            e.seeds.len()
        ));
    }
    let mut devs = Vec::new();
    let mut notes = Vec::new();
    for (j, name) in names.iter().enumerate() {
        if !r.mean[j].is_finite() {
            // Not defined in the reference (the control's wavelength): nothing to keep.
            continue;
        }
        let d = e.mean[j] - r.mean[j];
        let band = band_of_chance(r, e, j);
        let inside = d.abs() <= band;
        if !inside && !control {
            notes.push(format!(
                "{name} {:+.3} beyond ±{:.3}",
                if d.is_finite() { d } else { f64::NAN },
                band
            ));
        }
        devs.push(Deviation {
            outcome: name.clone(),
            deviation: d,
            band,
            inside,
        });
    }
    if control && !e.segregated.is_empty() {
        notes.push(format!("control segregated (seeds {:?})", e.segregated));
    }
    SceneVerdict {
        scene,
        inside: Some(notes.is_empty()),
        deviations: devs,
        note: notes.join("; "),
    }
}

/// Applies the rule of the module documentation to the ensembles.
pub fn decide(opts: &OutcomeOptions, ens: &[Ensemble]) -> Decision {
    let names = opts.outcome_names();
    let reference = opts.reference();
    let find = |scene: Scene, s: &Setting| ens.iter().find(|e| e.scene == scene && e.setting == *s);
    let mut verdicts: Vec<Verdict> = Vec::new();
    for s in opts.settings() {
        let scenes: Vec<SceneVerdict> = opts
            .scenes
            .iter()
            .map(|&sc| {
                judge_scene(
                    &names,
                    find(sc, &reference),
                    find(sc, &s),
                    sc.is_control(),
                    sc,
                )
            })
            .collect();
        let inside = if scenes.iter().any(|v| v.inside == Some(false)) {
            Some(false)
        } else if scenes.iter().all(|v| v.inside == Some(true)) {
            Some(true)
        } else {
            None
        };
        let costs: Vec<f64> = opts
            .scenes
            .iter()
            .filter_map(|&sc| find(sc, &s))
            .flat_map(|e| std::iter::repeat_n(e.cpu_seconds_per_turn, e.seeds.len().max(1)))
            .collect();
        verdicts.push(Verdict {
            setting: s,
            is_reference: s == reference,
            cost: mean_sd(&costs).0,
            scenes,
            inside,
            acceptable: false,
        });
    }
    // Acceptable: inside, and every setting it builds on inside too.
    let inside_of = |v: &[Verdict], s: &Setting| {
        v.iter()
            .find(|x| x.setting == *s)
            .is_some_and(|x| x.inside == Some(true))
    };
    let snapshot = verdicts.clone();
    for v in &mut verdicts {
        let s = v.setting;
        let base_ok = match s.knob() {
            Knob::Dt => snapshot
                .iter()
                .filter(|x| x.setting.knob() == Knob::Dt && x.setting.dt < s.dt)
                .all(|x| x.inside == Some(true)),
            _ => {
                inside_of(&snapshot, &Setting::f64(s.dt))
                    && snapshot
                        .iter()
                        .filter(|x| x.setting.knob() == Knob::Dt && x.setting.dt < s.dt)
                        .all(|x| x.inside == Some(true))
            }
        };
        v.acceptable = v.inside == Some(true) && base_ok;
    }
    let chosen = verdicts
        .iter()
        .filter(|v| v.acceptable && v.cost.is_finite())
        .min_by(|a, b| a.cost.total_cmp(&b.cost))
        .map(|v| v.setting);
    let first_change = verdicts
        .iter()
        .filter(|v| v.inside == Some(false))
        .max_by(|a, b| a.cost.total_cmp(&b.cost))
        .map(|v| {
            let why = v
                .scenes
                .iter()
                .filter(|s| s.inside == Some(false))
                .map(|s| format!("{}: {}", s.scene.id(), s.note))
                .collect::<Vec<_>>()
                .join("; ");
            (v.setting, why)
        });
    Decision {
        verdicts,
        chosen,
        first_change,
    }
}

/// `12.3 ± 4.5` with NaN as `-`.
fn pm(m: f64, sd: f64, digits: usize) -> String {
    match (m.is_finite(), sd.is_finite()) {
        (false, _) => "-".into(),
        (true, false) => format!("{m:.digits$}"),
        (true, true) => format!("{m:.digits$} ± {sd:.digits$}"),
    }
}

/// table.md: per scene and setting the outcomes (mean ± seed-to-seed standard deviation),
/// the cost, the verdict; then the rule's choice and what has been run.
pub fn markdown(opts: &OutcomeOptions, records: &[RunRecord]) -> String {
    let ens = ensembles(opts, records);
    let dec = decide(opts, &ens);
    let names = opts.outcome_names();
    let mut s = String::new();
    let planned = opts.plan().len();
    s.push_str(&format!(
        "Outcome ensembles: L = {}, {} turns, seeds {:?}, {} of {} planned runs recorded.\n\n",
        opts.length,
        opts.turns,
        opts.seeds,
        records.len(),
        planned
    ));
    for &scene in &opts.scenes {
        s.push_str(&format!(
            "**Scene {}** ({}), mean ± seed-to-seed standard deviation:\n\n",
            scene.id(),
            if scene.is_control() {
                "control, preset F's coefficients"
            } else {
                "segregating, preset A's coefficients"
            }
        ));
        if !ens.iter().any(|e| e.scene == scene) {
            s.push_str("No run yet.\n\n");
            continue;
        }
        s.push_str("| setting | seeds | CPU s/turn |");
        for n in &names {
            s.push_str(&format!(" {n} |"));
        }
        s.push_str(" segregated seeds | verdict |\n|---|---|---|");
        for _ in &names {
            s.push_str("---|");
        }
        s.push_str("---|---|\n");
        for e in ens.iter().filter(|e| e.scene == scene) {
            let v = dec
                .verdicts
                .iter()
                .find(|v| v.setting == e.setting)
                .and_then(|v| v.scenes.iter().find(|x| x.scene == scene));
            let verdict = if e.setting == opts.reference() {
                "reference".to_string()
            } else {
                match v {
                    Some(v) => match v.inside {
                        Some(true) if scene.is_control() => {
                            "unsegregated (only that is judged)".into()
                        }
                        Some(true) => "inside".into(),
                        Some(false) => format!("**changes**: {}", v.note),
                        None => format!("not judged: {}", v.note),
                    },
                    None => "-".into(),
                }
            };
            let mut seeds = format!("{}", e.seeds.len());
            if !e.unstable.is_empty() {
                seeds.push_str(&format!(" (+{} unstable)", e.unstable.len()));
            }
            if e.identical_to_sweep == Some(true) {
                seeds.push_str(", identical to the sweep");
            } else if e.identical_to_sweep == Some(false) {
                seeds.push_str(", **differs from the sweep**");
            }
            s.push_str(&format!(
                "| {} | {} | {} |",
                e.setting.label(),
                seeds,
                pm(e.cpu_seconds_per_turn, e.cpu_spread, 2)
            ));
            for j in 0..names.len() {
                let digits = if j + 1 == names.len() { 3 } else { 1 };
                s.push_str(&format!(" {} |", pm(e.mean[j], e.spread[j], digits)));
            }
            s.push_str(&format!(
                " {} of {} | {} |\n",
                e.segregated.len(),
                e.seeds.len(),
                verdict
            ));
        }
        s.push('\n');
    }
    s.push_str(&format!(
        "Rule: an outcome of the segregating scene stays inside when |mean − mean_ref| ≤ \
         max(s_p, 2 s_p sqrt(1/n_ref + 1/n)), s_p = sqrt((sd_ref² + sd²)/2) the pooled \
         seed-to-seed spread; a setting stays inside when every such outcome does, none of \
         its runs went unstable, each ensemble has at least {MIN_SEEDS} seeds and no run of \
         the control has an onset (the control's other outcomes are shown, not judged); it \
         is acceptable when it and every smaller dt of the sweep (and, for f32 or a skin, \
         the sweep at its dt) stay inside. Onset censored at {} turns when the bands never \
         persist {} turns.\n\n",
        opts.turns, opts.onset_persist
    ));
    match dec.chosen {
        Some(c) => s.push_str(&format!(
            "**Cheapest acceptable setting**: {} ({:.2} CPU s/turn).\n\n",
            c.label(),
            dec.verdicts
                .iter()
                .find(|v| v.setting == c)
                .map_or(f64::NAN, |v| v.cost)
        )),
        None => s.push_str("**Cheapest acceptable setting**: none judged yet.\n\n"),
    }
    match &dec.first_change {
        Some((c, why)) => s.push_str(&format!(
            "**First setting that changes an outcome** (most expensive outside): {} ({why}).\n\n",
            c.label()
        )),
        None => s.push_str(
            "**First setting that changes an outcome**: none among the settings judged.\n\n",
        ),
    }
    let missing: Vec<String> = opts
        .plan()
        .iter()
        .filter(|r| !records.iter().any(|x| x.id() == **r))
        .map(|r| format!("{} {} seed {}", r.scene.id(), r.setting.key(), r.seed))
        .collect();
    if missing.is_empty() {
        s.push_str("Every planned run is recorded.\n");
    } else {
        s.push_str(&format!(
            "Not run yet ({} of {planned}): {}.\n",
            missing.len(),
            missing.join(", ")
        ));
    }
    s
}

/// Everything [`decide`] needs and found, for `summary.json`.
#[derive(Serialize)]
struct Summary<'a> {
    options: &'a OutcomeOptions,
    outcome_names: Vec<String>,
    ensembles: &'a [Ensemble],
    decision: &'a Decision,
}

/// Writes `table.md`, `summary.json` and (once a setting besides the reference has runs)
/// `outcomes.png` into `out` from the records there; returns the paths written.
pub fn write_report(out: &Path, opts: &OutcomeOptions) -> Result<Vec<PathBuf>> {
    let records = load(out, opts)?;
    let ens = ensembles(opts, &records);
    let dec = decide(opts, &ens);
    let json = serde_json::to_vec_pretty(&Summary {
        options: opts,
        outcome_names: opts.outcome_names(),
        ensembles: &ens,
        decision: &dec,
    })
    .map_err(|e| AccuracyError::Write {
        path: "summary.json".into(),
        why: e.to_string(),
    })?;
    let mut files = vec![
        ("table.md", markdown(opts, &records).into_bytes()),
        ("summary.json", json),
    ];
    if let Some(png) = crate::outcome_chart::chart_of(opts, &ens, tools::chart::Format::Png)? {
        files.push(("outcomes.png", png));
    }
    let mut paths = Vec::new();
    for (name, bytes) in files {
        let p = out.join(name);
        tools::output::write_atomic(&p, &bytes)?;
        paths.push(p);
    }
    Ok(paths)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cc(v: &[(f64, usize)]) -> Vec<CountChange> {
        v.iter()
            .map(|&(turn, count)| CountChange { turn, count })
            .collect()
    }

    #[test]
    fn onset_needs_the_count_to_persist_and_the_record_to_last() {
        // A flicker at 5 (3 turns), bands from 20 on.
        let h = cc(&[(0.0, 0), (5.0, 2), (8.0, 0), (20.0, 3), (40.0, 4)]);
        assert_eq!(onset_turn(&h, 10.0, 150.0), Some(20.0));
        // Bands at 145 of a 150-turn record have not persisted 10 turns.
        assert_eq!(onset_turn(&cc(&[(0.0, 0), (145.0, 2)]), 10.0, 150.0), None);
        assert_eq!(onset_turn(&cc(&[(0.0, 0)]), 10.0, 150.0), None);
        // A change between two non-zero counts does not restart the clock.
        let h = cc(&[(0.0, 0), (30.0, 2), (35.0, 4), (38.0, 0)]);
        assert_eq!(onset_turn(&h, 10.0, 150.0), None);
        assert_eq!(onset_turn(&h, 8.0, 150.0), Some(30.0));
        assert_eq!(count_at(&h, 36.0), 4);
        assert_eq!(count_at(&h, 35.0), 4);
        assert_eq!(count_at(&h, 10.0), 0);
        assert_eq!(count_at(&[], 10.0), 0);
    }

    #[test]
    fn the_contrast_is_the_spread_across_slices() {
        assert!((axial_std(&[0.2, 0.4, f64::NAN, 0.2, 0.4]) - 0.1).abs() < 1e-15);
        assert_eq!(axial_std(&[0.3; 8]), 0.0);
    }

    #[test]
    fn settings_keys_and_the_plan_order() {
        let o = OutcomeOptions::full();
        let keys: Vec<String> = o.settings().iter().map(Setting::key).collect();
        assert_eq!(
            keys,
            [
                "dt0.0025",
                "dt0.005",
                "dt0.0075",
                "dt0.01",
                "dt0.0125",
                "dt0.015",
                "dt0.02",
                "dt0.005-f32",
                "dt0.005-skin0.8"
            ]
        );
        let plan = o.plan();
        assert_eq!(plan.len(), 2 * 9 * 5);
        // The reference and the paper's dt of the segregating scene come first, seed by seed.
        let head: Vec<(Scene, String, u64)> = plan[..10]
            .iter()
            .map(|r| (r.scene, r.setting.key(), r.seed))
            .collect();
        assert_eq!(head[0], (Scene::A, "dt0.0025".into(), 1));
        assert_eq!(head[4], (Scene::A, "dt0.0025".into(), 5));
        assert_eq!(head[5], (Scene::A, "dt0.005".into(), 1));
        // Then A's other dts up to 0.0125, then the control.
        assert!(plan[10..25].iter().all(|r| r.scene == Scene::A));
        assert_eq!(plan[25].scene, Scene::F);
        assert_eq!(plan[25].setting, o.reference());
        assert!(plan.last().unwrap().setting.dt > 0.0125);
        assert_eq!(
            plan[0].file_name(&o),
            "A-L64-T150-dt0.0025-seed1.json".to_string()
        );
        o.validate().unwrap();
    }
}
