//! The study itself: the settings swept, the shared settled state, the interleaved timing,
//! the errors against the reference, the stability scan, the energy audit and the choice of
//! defaults. [`run`] does everything and returns a [`Report`]; [`crate::output`] writes it.
//!
//! Reference: the smallest δt in f64 (default skin). Noise floor: twins of the default
//! setting whose one grain starts 1e-9, 2e-9, … faster; the flow is chaotic, so a twin's
//! difference from the default run is what two equally good runs differ by over the
//! measured turns, the largest over the twins is the floor, and an error below it cannot be
//! told from chance.

use crate::contact_time::{self, Collision};
use crate::error::{AccuracyError, Result};
use crate::fit::{self, PowerLaw};
use crate::observe::{self, Measured, Observables, Sampling};
use crate::precision::{self, PrecisionRow};
use serde::{Deserialize, Serialize};
use sim::SimError;
use sim::audit;
use sim::bench::Settled;
use sim::engine::Engine;
use sim::params::{Arithmetic, InitialState, RunConfig};
use std::time::Instant;

/// Which knob a setting turns.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Knob {
    Dt,
    Skin,
    Arithmetic,
    Twin,
}

/// One combination of the engine's speed knobs.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Setting {
    pub knob: Knob,
    pub dt: f64,
    pub skin: f64,
    pub arithmetic: Arithmetic,
    /// Which twin (1, 2, …; its grain starts `twin` x 1e-9 faster); 0 for every other knob.
    #[serde(default)]
    pub twin: u32,
}

impl Setting {
    pub fn label(&self) -> String {
        let a = match self.arithmetic {
            Arithmetic::F64 => "f64",
            Arithmetic::F32 => "f32",
        };
        let twin = match (self.knob, self.twin) {
            (Knob::Twin, 0 | 1) => " twin".to_string(),
            (Knob::Twin, k) => format!(" twin {k}"),
            _ => String::new(),
        };
        format!("dt {} skin {} {a}{twin}", self.dt, self.skin)
    }
}

/// Largest acceptable errors (relative to the reference) for choosing defaults.
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
pub struct Tolerances {
    pub temperature: f64,
    pub rotational_energy: f64,
    pub slope: f64,
    pub max_overlap: f64,
    pub mean_overlap: f64,
    pub variance_growth: f64,
    /// An error also passes when it is at most this many times the twin's.
    pub noise_factor: f64,
    /// Frame precision: largest change of a slice concentration.
    pub concentration: f64,
    /// Frame precision: largest change of the slope angle, degrees.
    pub slope_deg: f64,
}

impl Default for Tolerances {
    fn default() -> Self {
        Tolerances {
            temperature: 0.05,
            rotational_energy: 0.05,
            slope: 0.03,
            max_overlap: 0.10,
            mean_overlap: 0.02,
            variance_growth: 0.25,
            noise_factor: 1.5,
            concentration: 0.01,
            slope_deg: 0.1,
        }
    }
}

/// Everything that defines a study.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct StudyOptions {
    /// The scene; its dt, skin and arithmetic are replaced by each setting's.
    pub scene: RunConfig,
    pub settle_turns: f64,
    pub measure_turns: f64,
    pub sample_turns: f64,
    /// Interval of the power-balance samples.
    pub power_turns: f64,
    pub default_dt: f64,
    pub default_skin: f64,
    /// δt values in f64 at the default skin; the smallest is the reference.
    pub dts: Vec<f64>,
    /// Skins at the default δt (the default skin is the δt curve's default point).
    pub skins: Vec<f64>,
    pub include_f32: bool,
    /// Twins of the default setting for the noise floor (at least 1).
    #[serde(default = "one_twin")]
    pub twins: u32,
    pub timing_steps: u64,
    pub repeats: usize,
    /// δt values of the stability scan (driven and undriven beds).
    pub stability_dts: Vec<f64>,
    pub stability_turns: f64,
    /// δt values of the energy audit (dissipation off).
    pub audit_dts: Vec<f64>,
    /// The largest δt the drift exponent is fitted over.
    pub audit_fit_max_dt: f64,
    /// Audit length, in units of the scene's turn time 2π/Ω.
    pub audit_turns: f64,
    /// The chosen δt stays this factor below the first unusable δt of the stability scan
    /// (a few turns show fewer hard impacts than a long run meets).
    pub stability_margin: f64,
    pub precisions: Vec<f64>,
    pub default_precision: f64,
    pub keep_frames: usize,
    pub impact_speeds: Vec<f64>,
    pub tolerances: Tolerances,
}

/// A noise floor at or above this (relative to the reference) marks an observable the study
/// does not resolve ([`Errors::passes`]).
pub const UNRESOLVED: f64 = 1.0;

/// What results.json of a study from before `twins` held.
fn one_twin() -> u32 {
    1
}

impl StudyOptions {
    /// Preset A (D = 16, ρ = 0.3, b = 1.3, Ω = 0.5, periodic, mixed, its γ_s) with the
    /// axis shortened to `length`, one thread.
    pub fn scene(length: f64) -> RunConfig {
        let a = sim::presets::find("A")
            .expect("preset A is in Table I")
            .config;
        RunConfig {
            length,
            threads: 1,
            name: format!("A, L = {length}"),
            ..a
        }
    }

    /// The study behind docs/ACCURACY.md (about 10-20 minutes on one loaded core).
    pub fn full() -> Self {
        StudyOptions {
            scene: Self::scene(32.0),
            settle_turns: 3.0,
            measure_turns: 5.0,
            sample_turns: 0.05,
            power_turns: 0.01,
            default_dt: 0.005,
            default_skin: 0.4,
            dts: vec![
                0.00125, 0.0025, 0.00375, 0.005, 0.0075, 0.01, 0.0125, 0.015, 0.02,
            ],
            skins: vec![0.1, 0.2, 0.3, 0.6, 0.8, 1.2],
            include_f32: true,
            twins: 3,
            timing_steps: 1000,
            repeats: 5,
            stability_dts: vec![
                0.005, 0.01, 0.015, 0.02, 0.0225, 0.025, 0.03, 0.04, 0.05, 0.06,
            ],
            stability_turns: 2.0,
            audit_dts: vec![0.00125, 0.0025, 0.005, 0.01, 0.02, 0.03],
            audit_fit_max_dt: 0.01,
            audit_turns: 1.0,
            stability_margin: 2.0,
            precisions: vec![1e-4, 3e-4, 1e-3, 3e-3, 1e-2, 3e-2, 0.1],
            default_precision: 1e-3,
            keep_frames: 10,
            impact_speeds: vec![0.5, 1.0, 2.0, 4.0, 8.0],
            tolerances: Tolerances::default(),
        }
    }

    /// A small, fast version of every part (under a minute): L = 8, fractions of a turn.
    pub fn quick() -> Self {
        StudyOptions {
            scene: Self::scene(8.0),
            settle_turns: 0.5,
            measure_turns: 0.4,
            sample_turns: 0.05,
            dts: vec![0.0025, 0.005, 0.01],
            skins: vec![0.8],
            timing_steps: 200,
            repeats: 1,
            stability_dts: vec![0.005, 0.04],
            stability_turns: 0.3,
            audit_dts: vec![0.0025, 0.005, 0.01],
            audit_turns: 0.1,
            precisions: vec![1e-3, 1e-2],
            keep_frames: 3,
            impact_speeds: vec![1.0, 4.0],
            ..Self::full()
        }
    }

    pub fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(AccuracyError::Invalid(m));
        self.scene.validate()?;
        for (k, x) in [
            ("settle turns", self.settle_turns),
            ("measure turns", self.measure_turns),
            ("sample turns", self.sample_turns),
            ("stability turns", self.stability_turns),
            ("audit turns", self.audit_turns),
        ] {
            if !(x.is_finite() && x > 0.0) {
                return bad(format!("{k} must be positive, got {x}"));
            }
        }
        if self.sample_turns > self.measure_turns {
            return bad("the sampling interval is longer than the measurement".into());
        }
        if self.dts.is_empty() || !self.dts.contains(&self.default_dt) {
            return bad(format!(
                "the dt sweep must include the default dt {}",
                self.default_dt
            ));
        }
        if self.twins == 0 {
            return bad("the noise floor needs at least one twin".into());
        }
        if self.repeats == 0 || self.timing_steps == 0 {
            return bad("timing needs at least one repeat of one step".into());
        }
        if !self.precisions.contains(&self.default_precision) {
            return bad("the precisions must include the default precision".into());
        }
        Ok(())
    }

    pub fn reference_dt(&self) -> f64 {
        self.dts.iter().copied().fold(f64::INFINITY, f64::min)
    }

    /// Every setting of the accuracy runs: the δt sweep (reference first), the skins, f32,
    /// the twin.
    pub fn settings(&self) -> Vec<Setting> {
        let mut dts = self.dts.clone();
        dts.sort_by(f64::total_cmp);
        let at = |knob, dt, skin, arithmetic| Setting {
            knob,
            dt,
            skin,
            arithmetic,
            twin: 0,
        };
        let mut s: Vec<Setting> = dts
            .iter()
            .map(|&dt| at(Knob::Dt, dt, self.default_skin, Arithmetic::F64))
            .collect();
        for &skin in &self.skins {
            s.push(at(Knob::Skin, self.default_dt, skin, Arithmetic::F64));
        }
        if self.include_f32 {
            s.push(at(
                Knob::Arithmetic,
                self.default_dt,
                self.default_skin,
                Arithmetic::F32,
            ));
        }
        for k in 1..=self.twins {
            s.push(Setting {
                twin: k,
                ..at(
                    Knob::Twin,
                    self.default_dt,
                    self.default_skin,
                    Arithmetic::F64,
                )
            });
        }
        s
    }

    fn config(&self, s: &Setting) -> RunConfig {
        RunConfig {
            dt: s.dt,
            skin: s.skin,
            arithmetic: s.arithmetic,
            ..self.scene.clone()
        }
    }

    /// Steps the whole study advances (for the progress bar).
    pub fn planned_steps(&self) -> u64 {
        let turn_steps = |dt: f64, turns: f64| {
            let c = RunConfig {
                dt,
                ..self.scene.clone()
            };
            (turns * c.steps_per_turn()).round() as u64
        };
        let settle = turn_steps(self.default_dt, self.settle_turns);
        let runs: u64 = self
            .settings()
            .iter()
            .map(|s| turn_steps(s.dt, self.measure_turns))
            .sum();
        let timing = self.settings().len() as u64 * self.repeats as u64 * self.timing_steps;
        let stab: u64 = self
            .stability_dts
            .iter()
            .map(|&dt| turn_steps(dt, self.stability_turns) + turn_steps(dt, self.audit_turns))
            .sum();
        let audit: u64 = self
            .audit_dts
            .iter()
            .map(|&dt| turn_steps(dt, self.audit_turns))
            .sum();
        settle + runs + timing + stab + audit
    }
}

/// Relative errors of one setting against the reference.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Errors {
    #[serde(deserialize_with = "crate::json::nan_if_null")]
    pub temperature: f64,
    #[serde(deserialize_with = "crate::json::nan_if_null")]
    pub rotational_energy: f64,
    #[serde(deserialize_with = "crate::json::nan_if_null")]
    pub slope: f64,
    #[serde(deserialize_with = "crate::json::nan_if_null")]
    pub max_overlap: f64,
    #[serde(deserialize_with = "crate::json::nan_if_null")]
    pub mean_overlap: f64,
    #[serde(deserialize_with = "crate::json::nan_if_null")]
    pub variance_growth: f64,
}

impl Errors {
    pub fn of(o: &Observables, r: &Observables) -> Errors {
        Errors::between(o, r, r)
    }

    /// `|a − b|` in units of the reference `r`'s values: how chance (two twins) is compared
    /// with the errors of [`Errors::of`], whose denominators are the reference's too. (Over
    /// the default's own values, a quantity whose reference sits near zero, such as the
    /// variance growth over a few turns, got a noise floor in other units than its errors.)
    pub fn between(a: &Observables, b: &Observables, r: &Observables) -> Errors {
        let rel = |a: f64, b: f64, r: f64| (a - b).abs() / r.abs();
        Errors {
            temperature: rel(a.temperature, b.temperature, r.temperature),
            rotational_energy: rel(
                a.rotational_energy,
                b.rotational_energy,
                r.rotational_energy,
            ),
            slope: rel(a.slope_deg, b.slope_deg, r.slope_deg),
            max_overlap: rel(a.max_overlap, b.max_overlap, r.max_overlap),
            mean_overlap: rel(a.mean_overlap, b.mean_overlap, r.mean_overlap),
            variance_growth: rel(a.variance_growth, b.variance_growth, r.variance_growth),
        }
    }

    /// Each error the larger of the two.
    pub fn max(self, o: Errors) -> Errors {
        Errors {
            temperature: self.temperature.max(o.temperature),
            rotational_energy: self.rotational_energy.max(o.rotational_energy),
            slope: self.slope.max(o.slope),
            max_overlap: self.max_overlap.max(o.max_overlap),
            mean_overlap: self.mean_overlap.max(o.mean_overlap),
            variance_growth: self.variance_growth.max(o.variance_growth),
        }
    }

    pub fn values(&self) -> [f64; 6] {
        [
            self.temperature,
            self.rotational_energy,
            self.slope,
            self.max_overlap,
            self.mean_overlap,
            self.variance_growth,
        ]
    }

    /// Names of the observables, in the order of [`Errors::values`].
    pub const NAMES: [&'static str; 6] = [
        "granular temperature",
        "rotational energy",
        "slope angle",
        "max overlap",
        "mean overlap",
        "axial variance growth",
    ];

    /// Every error within its tolerance or within `noise_factor` times its noise floor. An
    /// observable whose noise floor is 100% or more (chance alone moves it by as much as the
    /// reference's own value, as the variance growth over a few turns) is not resolved by the
    /// study and does not judge: a relative error against a reference that chance could have
    /// put at zero says nothing about the setting.
    fn passes(&self, tol: &Tolerances, noise: &Errors) -> bool {
        let t = [
            tol.temperature,
            tol.rotational_energy,
            tol.slope,
            tol.max_overlap,
            tol.mean_overlap,
            tol.variance_growth,
        ];
        self.values()
            .iter()
            .zip(t)
            .zip(noise.values())
            .all(|((&e, t), n)| e <= t.max(tol.noise_factor * n) || n >= UNRESOLVED)
    }
}

/// Cost of one setting, medians over the interleaved repeats, by wall time and by the
/// process's CPU time.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Cost {
    #[serde(deserialize_with = "crate::json::nan_if_null")]
    pub particle_steps_per_second: f64,
    #[serde(deserialize_with = "crate::json::nan_if_null")]
    pub turns_per_hour: f64,
    /// Wall seconds per simulated turn.
    #[serde(deserialize_with = "crate::json::nan_if_null")]
    pub seconds_per_turn: f64,
    /// NaN when the timed segment took no CPU time the clock resolves (or there is no clock).
    #[serde(deserialize_with = "crate::json::nan_if_null")]
    pub cpu_particle_steps_per_second: f64,
    #[serde(deserialize_with = "crate::json::nan_if_null")]
    pub cpu_turns_per_hour: f64,
    #[serde(deserialize_with = "crate::json::nan_if_null")]
    pub cpu_seconds_per_turn: f64,
    #[serde(deserialize_with = "crate::json::nans_if_null")]
    pub samples: Vec<f64>,
    #[serde(deserialize_with = "crate::json::nans_if_null")]
    pub cpu_samples: Vec<f64>,
}

/// One row of the table.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Row {
    pub setting: Setting,
    pub label: String,
    pub is_default: bool,
    pub is_reference: bool,
    pub cost: Cost,
    /// Observables, or None if the guard stopped the run.
    pub observables: Option<Observables>,
    pub failure: Option<String>,
    pub errors: Option<Errors>,
    /// Final state bit-identical to the default setting's (skin runs).
    pub identical_to_default: Option<bool>,
    pub passes: Option<bool>,
}

/// One δt of the stability scan.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct StabilityRow {
    #[serde(deserialize_with = "crate::json::nan_if_null")]
    pub dt: f64,
    /// `t_c / δt` at the fastest impact speed listed.
    #[serde(deserialize_with = "crate::json::nan_if_null")]
    pub steps_per_contact: f64,
    /// Overlap beyond which leapfrog at this δt is unstable for two d = 1 grains (`ω δt = 2`).
    #[serde(deserialize_with = "crate::json::nan_if_null")]
    pub critical_overlap: f64,
    /// Driven bed (guard loosened to 0.99 to see the overlaps): largest overlap, or the
    /// error that stopped it.
    #[serde(deserialize_with = "crate::json::nan_if_null")]
    pub driven_max_overlap: f64,
    pub driven_failure: Option<String>,
    /// Undriven, damped bed: net energy change and largest rise between samples, in units
    /// of the bed's kinetic energy at the start.
    #[serde(deserialize_with = "crate::json::nan_if_null")]
    pub undriven_net: f64,
    #[serde(deserialize_with = "crate::json::nan_if_null")]
    pub undriven_largest_rise: f64,
    pub undriven_failure: Option<String>,
    pub guard_passes: bool,
    pub energy_grows: bool,
    pub usable: bool,
}

/// The stability bound of leapfrog for the stiffest contact seen.
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
pub struct LeapfrogEstimate {
    #[serde(deserialize_with = "crate::json::nan_if_null")]
    pub overlap: f64,
    /// `−df/dr` of the WCA repulsion there.
    #[serde(deserialize_with = "crate::json::nan_if_null")]
    pub stiffness: f64,
    /// `2 / ω` with `ω = √(k/μ)`, μ = 1/2.
    #[serde(deserialize_with = "crate::json::nan_if_null")]
    pub dt_limit: f64,
}

/// One δt of the energy audit (dissipation off, drum still, from the settled bed).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct AuditRow {
    #[serde(deserialize_with = "crate::json::nan_if_null")]
    pub dt: f64,
    /// Largest `|E(t) − E(0)|` per grain over the audit.
    #[serde(deserialize_with = "crate::json::nan_if_null")]
    pub worst_per_grain: f64,
    /// `(E(end) − E(0))` per grain per turn time.
    #[serde(deserialize_with = "crate::json::nan_if_null")]
    pub drift_per_grain_per_turn: f64,
    pub failure: Option<String>,
}

/// The defaults the chart supports.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Choice {
    /// The largest δt whose errors, and those of every smaller δt, pass the tolerances, and
    /// that stays `stability_margin` below the first unusable δt.
    pub dt: Option<f64>,
    /// The skin with the highest turns per hour (all skins give bit-identical runs).
    #[serde(deserialize_with = "crate::json::nan_if_null")]
    pub skin: f64,
    /// f32 when it passes and is faster.
    pub arithmetic: Arithmetic,
    pub f32_passes: Option<bool>,
    pub f32_speedup: Option<f64>,
    /// The coarsest precision within the concentration and slope tolerances, with no band
    /// count change.
    pub precision: Option<f64>,
    /// Largest usable δt of the stability scan and the first unusable one.
    pub stability_limit: Option<f64>,
    pub first_unusable: Option<f64>,
}

/// Everything the study measured.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Report {
    pub options: StudyOptions,
    pub particles: usize,
    #[serde(deserialize_with = "crate::json::nan_if_null")]
    pub steps_per_turn_default: f64,
    #[serde(deserialize_with = "crate::json::nan_if_null")]
    pub settle_seconds: f64,
    pub rows: Vec<Row>,
    /// The noise floor of each error: the larger of the twin's difference and two standard
    /// errors of the reference's time average (relative).
    pub noise: Option<Errors>,
    /// The default setting against its twins: each error the largest over them, in units of
    /// the reference's values.
    pub twin: Option<Errors>,
    /// Two standard errors of the reference's time averages, relative to them.
    pub reference_stderr: Option<Errors>,
    /// Largest coordinate difference between a twin and the default at the end, the least
    /// over the twins (a difference of order one means the trajectories have decorrelated).
    pub twin_divergence: Option<f64>,
    pub stability: Vec<StabilityRow>,
    pub collisions: Vec<Collision>,
    /// Leapfrog's bound ω δt < 2 for two d = 1 grains at the reference run's largest overlap.
    pub leapfrog_estimate: Option<LeapfrogEstimate>,
    pub audit: Vec<AuditRow>,
    pub drift_fit: Option<PowerLaw>,
    pub precision: Vec<PrecisionRow>,
    /// Band count of each frame the precision study used (exact positions).
    pub precision_band_counts: Vec<usize>,
    pub choice: Choice,
    #[serde(deserialize_with = "crate::json::nan_if_null")]
    pub wall_seconds: f64,
    pub load_average: Option<String>,
}

/// Receives the study's progress.
pub trait Progress {
    fn start(&mut self, _total_steps: u64) {}
    fn stage(&mut self, _what: &str) {}
    fn advance(&mut self, _steps: u64) {}
}

/// A progress sink that shows nothing.
pub struct Silent;
impl Progress for Silent {}

fn measure_setting(
    opts: &StudyOptions,
    settled: &Settled,
    s: &Setting,
    progress: &mut dyn Progress,
) -> Result<std::result::Result<Measured, String>> {
    let cfg = opts.config(s);
    let sampling = Sampling {
        turns: opts.measure_turns,
        sample_turns: opts.sample_turns,
        keep_frames: opts.keep_frames,
        perturb: if s.knob == Knob::Twin {
            1e-9 * f64::from(s.twin.max(1))
        } else {
            0.0
        },
        power_turns: opts.power_turns,
    };
    let mut tick = |k| progress.advance(k);
    let r = match s.arithmetic {
        Arithmetic::F64 => observe::measure::<f64>(settled, &cfg, sampling, &mut tick),
        Arithmetic::F32 => observe::measure::<f32>(settled, &cfg, sampling, &mut tick),
    };
    match r {
        Ok(m) => Ok(Ok(m?)),
        Err(e @ SimError::Unstable { .. }) => Ok(Err(e.to_string())),
        Err(e) => Err(e.into()),
    }
}

/// CPU time of this process so far (user + system), if known: `CLOCK_PROCESS_CPUTIME_ID`
/// (nanoseconds) on Unix. The study's engine runs on one thread and nothing else works
/// meanwhile, so CPU time measures the cost on a loaded machine better than wall time.
///
/// (It read `/proc/self/stat` before, in ticks of 1/100 s: the quick study's timed segments
/// sometimes took less than one tick, and their rates could not be measured.)
pub fn process_cpu_seconds() -> Option<f64> {
    #[cfg(unix)]
    {
        let mut ts = libc::timespec {
            tv_sec: 0,
            tv_nsec: 0,
        };
        // SAFETY: `ts` is a valid, writable timespec; the call writes nothing else.
        if unsafe { libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut ts) } == 0 {
            return Some(ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9);
        }
    }
    None
}

/// Particle-steps per second of wall time and of CPU time.
fn time_setting(opts: &StudyOptions, settled: &Settled, s: &Setting) -> Result<(f64, f64)> {
    let cfg = opts.config(s);
    let mut ck = settled.checkpoint.clone();
    fn go<R: sim::real::Real>(
        cfg: &RunConfig,
        st: &Settled,
        ck: &mut sim::Checkpoint,
        steps: u64,
    ) -> Result<(f64, f64)> {
        ck.arithmetic = R::NAME;
        ck.step = 0;
        let mut e = Engine::<R>::from_checkpoint(cfg, &st.species, &st.diameters, ck)?;
        let (t, cpu) = (Instant::now(), process_cpu_seconds());
        let ps = steps as f64 * e.len() as f64;
        match e.run_steps(steps) {
            Ok(()) => Ok((
                ps / t.elapsed().as_secs_f64(),
                // With no CPU time resolved the rate is unknown, not infinite.
                match (process_cpu_seconds(), cpu) {
                    (Some(c), Some(c0)) if c > c0 => ps / (c - c0),
                    _ => f64::NAN,
                },
            )),
            Err(SimError::Unstable { .. }) => Ok((f64::NAN, f64::NAN)),
            Err(err) => Err(err.into()),
        }
    }
    match s.arithmetic {
        Arithmetic::F64 => go::<f64>(&cfg, settled, &mut ck, opts.timing_steps),
        Arithmetic::F32 => go::<f32>(&cfg, settled, &mut ck, opts.timing_steps),
    }
}

/// The engine from the settled bed's positions and velocities under `cfg` (forces
/// evaluated afresh, so a changed force law starts consistent).
fn from_settled(cfg: &RunConfig, st: &Settled) -> Result<Engine<f64>> {
    Ok(Engine::<f64>::with_particles(
        cfg,
        &st.species,
        &st.diameters,
        &st.checkpoint.positions,
        &st.checkpoint.velocities,
        &st.checkpoint.angular_velocities,
    )?)
}

fn stability_row(
    opts: &StudyOptions,
    st: &Settled,
    dt: f64,
    t_c: f64,
    progress: &mut dyn Progress,
) -> Result<StabilityRow> {
    let driven = RunConfig {
        dt,
        max_overlap: 0.99,
        ..opts.scene.clone()
    };
    let steps = (opts.stability_turns * driven.steps_per_turn()).round() as u64;
    // Steps (and the time in the guard's message) counted from the settled state.
    let mut ck = st.checkpoint.clone();
    ck.step = 0;
    let mut e = Engine::<f64>::from_checkpoint(&driven, &st.species, &st.diameters, &ck)?;
    let (mut ov, mut failure) = (0.0f64, None);
    let mut done = 0;
    for _ in 0..steps {
        match e.run_steps(1) {
            Ok(()) => ov = ov.max(e.last_max_overlap()),
            Err(err @ SimError::Unstable { .. }) => {
                failure = Some(err.to_string());
                break;
            }
            Err(err) => return Err(err.into()),
        }
        done += 1;
        if done % 500 == 0 {
            progress.advance(500);
        }
    }
    progress.advance(steps - steps.min(done / 500 * 500));
    let undriven = RunConfig {
        dt,
        omega: 1e-9,
        max_overlap: 0.99,
        ..opts.scene.clone()
    };
    let turn_time = std::f64::consts::TAU / opts.scene.omega.abs();
    let usteps = (opts.audit_turns * turn_time / dt).round() as u64;
    let mut u = from_settled(&undriven, st)?;
    let k0 = u.diagnostics().kinetic_translational + u.diagnostics().kinetic_rotational;
    let (mut net, mut rise, mut ufail) = (f64::NAN, f64::NAN, None);
    match audit::energy_trace(&mut u, usteps, ((0.05 / dt).round() as u64).max(1)) {
        Ok(t) => {
            net = t.net / k0;
            rise = t.largest_rise / k0;
        }
        Err(err @ SimError::Unstable { .. }) => ufail = Some(err.to_string()),
        Err(err) => return Err(err.into()),
    }
    progress.advance(usteps);
    let guard_passes = failure.is_none() && ov <= opts.scene.max_overlap;
    let energy_grows = ufail.is_some() || !(net <= 0.0 && rise <= 0.01);
    Ok(StabilityRow {
        dt,
        steps_per_contact: t_c / dt,
        critical_overlap: contact_time::critical_overlap(1.0, 0.5, dt),
        driven_max_overlap: ov,
        driven_failure: failure,
        undriven_net: net,
        undriven_largest_rise: rise,
        undriven_failure: ufail,
        guard_passes,
        energy_grows,
        usable: guard_passes && !energy_grows,
    })
}

fn audit_row(
    opts: &StudyOptions,
    st: &Settled,
    dt: f64,
    progress: &mut dyn Progress,
) -> Result<AuditRow> {
    let cfg = audit::conservative(RunConfig {
        dt,
        max_overlap: 0.99,
        ..opts.scene.clone()
    });
    let turn_time = std::f64::consts::TAU / opts.scene.omega.abs();
    let steps = (opts.audit_turns * turn_time / dt).round() as u64;
    let mut e = from_settled(&cfg, st)?;
    let n = e.len() as f64;
    let r = audit::energy_trace(&mut e, steps, ((0.02 / dt).round() as u64).max(1));
    progress.advance(steps);
    Ok(match r {
        Ok(t) => AuditRow {
            dt,
            worst_per_grain: t.worst / n,
            drift_per_grain_per_turn: t.net / n / opts.audit_turns,
            failure: None,
        },
        Err(err @ SimError::Unstable { .. }) => AuditRow {
            dt,
            worst_per_grain: f64::NAN,
            drift_per_grain_per_turn: f64::NAN,
            failure: Some(err.to_string()),
        },
        Err(err) => return Err(err.into()),
    })
}

pub(crate) fn load_average() -> Option<String> {
    let s = std::fs::read_to_string("/proc/loadavg").ok()?;
    Some(s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
}

/// Run the whole study.
pub fn run(opts: &StudyOptions, progress: &mut dyn Progress) -> Result<Report> {
    opts.validate()?;
    let t0 = Instant::now();
    let load_before = load_average();
    progress.start(opts.planned_steps());
    progress.stage("settling");
    let settle_cfg = RunConfig {
        dt: opts.default_dt,
        skin: opts.default_skin,
        ..opts.scene.clone()
    };
    let settle_steps = (opts.settle_turns * settle_cfg.steps_per_turn()).round() as u64;
    let settled = sim::bench::settle::<f64>(&settle_cfg, settle_steps)?;
    progress.advance(settle_steps);
    let particles = settled.species.len();

    let settings = opts.settings();
    let ref_dt = opts.reference_dt();
    let mut measured = Vec::new();
    for s in &settings {
        progress.stage(&format!("measuring {}", s.label()));
        measured.push(measure_setting(opts, &settled, s, progress)?);
    }

    progress.stage("timing (interleaved)");
    let mut samples = vec![Vec::new(); settings.len()];
    let mut cpu_samples = vec![Vec::new(); settings.len()];
    for r in 0..opts.repeats {
        // Forward, then backward: a drift of the machine's load does not favour one end.
        let order: Vec<usize> = if r % 2 == 0 {
            (0..settings.len()).collect()
        } else {
            (0..settings.len()).rev().collect()
        };
        for k in order {
            let (wall, cpu) = time_setting(opts, &settled, &settings[k])?;
            samples[k].push(wall);
            cpu_samples[k].push(cpu);
            progress.advance(opts.timing_steps);
        }
    }

    let is_ref = |s: &Setting| s.knob == Knob::Dt && s.dt == ref_dt;
    let is_default =
        |s: &Setting| s.knob == Knob::Dt && s.dt == opts.default_dt && s.skin == opts.default_skin;
    let reference = settings
        .iter()
        .zip(&measured)
        .find(|(s, _)| is_ref(s))
        .and_then(|(_, m)| m.as_ref().ok())
        .map(|m| m.observables);
    let default_run = settings
        .iter()
        .zip(&measured)
        .find(|(s, _)| is_default(s))
        .and_then(|(_, m)| m.as_ref().ok());
    let twins: Vec<&Measured> = settings
        .iter()
        .zip(&measured)
        .filter(|(s, _)| s.knob == Knob::Twin)
        .filter_map(|(_, m)| m.as_ref().ok())
        .collect();
    // The largest difference any twin shows: one twin alone can land close to the default
    // by chance and understate the noise.
    let twin_errors = default_run.zip(reference).and_then(|(d, r)| {
        twins
            .iter()
            .map(|t| Errors::between(&t.observables, &d.observables, &r))
            .reduce(Errors::max)
    });
    // The least decorrelated twin says whether all of them measure chance.
    let twin_divergence = default_run.and_then(|d| {
        let n = particles;
        twins
            .iter()
            .map(|t| {
                t.final_state[..n]
                    .iter()
                    .zip(&d.final_state[..n])
                    .flat_map(|(a, b)| {
                        let mut dy = (a[1] - b[1]).abs();
                        if opts.scene.periodic() {
                            dy = dy.min((dy - opts.scene.length).abs());
                        }
                        [(a[0] - b[0]).abs(), dy, (a[2] - b[2]).abs()]
                    })
                    .fold(0.0, f64::max)
            })
            .reduce(f64::min)
    });
    let reference_stderr = reference.map(|r| {
        let e = &r.stderr;
        let rel = |se: f64, x: f64| 2.0 * se / x.abs();
        Errors {
            temperature: rel(e.temperature, r.temperature),
            rotational_energy: rel(e.rotational_energy, r.rotational_energy),
            slope: rel(e.slope_deg, r.slope_deg),
            max_overlap: f64::NAN,
            mean_overlap: rel(e.mean_overlap, r.mean_overlap),
            variance_growth: rel(e.variance_growth, r.variance_growth),
        }
    });
    let noise = twin_errors.map(|t| {
        let se = reference_stderr.map_or([f64::NAN; 6], |e| e.values());
        let v = t.values();
        let m = |k: usize| {
            if se[k].is_finite() {
                v[k].max(se[k])
            } else {
                v[k]
            }
        };
        Errors {
            temperature: m(0),
            rotational_energy: m(1),
            slope: m(2),
            max_overlap: m(3),
            mean_overlap: m(4),
            variance_growth: m(5),
        }
    });
    let mut rows = Vec::new();
    for (((s, m), samp), cpu) in settings.iter().zip(&measured).zip(samples).zip(cpu_samples) {
        let ps = fit::median(&samp);
        let cps = fit::median(&cpu);
        let spt = opts.config(s).steps_per_turn();
        let cost = Cost {
            particle_steps_per_second: ps,
            turns_per_hour: 3600.0 * ps / (particles as f64 * spt),
            seconds_per_turn: particles as f64 * spt / ps,
            cpu_particle_steps_per_second: cps,
            cpu_turns_per_hour: 3600.0 * cps / (particles as f64 * spt),
            cpu_seconds_per_turn: particles as f64 * spt / cps,
            samples: samp,
            cpu_samples: cpu,
        };
        let (observables, failure) = match m {
            Ok(m) => (Some(m.observables), None),
            Err(f) => (None, Some(f.clone())),
        };
        let errors = match (observables, reference) {
            (Some(o), Some(r)) if !is_ref(s) => Some(Errors::of(&o, &r)),
            (Some(_), Some(_)) => Some(Errors::default()),
            _ => None,
        };
        let identical_to_default = match (s.knob, m, default_run) {
            (Knob::Skin, Ok(m), Some(d)) => Some(m.final_state == d.final_state),
            _ => None,
        };
        let passes = match (errors, noise) {
            (Some(e), Some(n)) => Some(e.passes(&opts.tolerances, &n)),
            (None, _) => Some(false),
            _ => None,
        };
        rows.push(Row {
            setting: *s,
            label: s.label(),
            is_default: is_default(s),
            is_reference: is_ref(s),
            cost,
            observables,
            failure,
            errors,
            identical_to_default,
            passes,
        });
    }

    progress.stage("contact time");
    let collisions: Vec<Collision> = opts
        .impact_speeds
        .iter()
        .map(|&v| contact_time::collision(1.0, opts.scene.gamma_n, v))
        .collect();
    let t_c_fast = collisions
        .iter()
        .map(|c| c.contact_time)
        .fold(f64::INFINITY, f64::min);

    let leapfrog_estimate = reference.map(|r| {
        let k = contact_time::stiffness(1.0, 1.0 - r.max_overlap);
        LeapfrogEstimate {
            overlap: r.max_overlap,
            stiffness: k,
            dt_limit: contact_time::leapfrog_limit(k, 0.5),
        }
    });
    let mut stability = Vec::new();
    for &dt in &opts.stability_dts {
        progress.stage(&format!("stability dt {dt}"));
        stability.push(stability_row(opts, &settled, dt, t_c_fast, progress)?);
    }
    let mut audit_rows = Vec::new();
    for &dt in &opts.audit_dts {
        progress.stage(&format!("energy audit dt {dt}"));
        audit_rows.push(audit_row(opts, &settled, dt, progress)?);
    }
    let (fx, fy): (Vec<f64>, Vec<f64>) = audit_rows
        .iter()
        .filter(|a| a.failure.is_none() && a.dt <= opts.audit_fit_max_dt)
        .map(|a| (a.dt, a.worst_per_grain))
        .unzip();
    let drift_fit = fit::power_law(&fx, &fy);

    progress.stage("frame precision");
    let mut frames = default_run.map(|m| m.frames.clone()).unwrap_or_default();
    // A segregated start of the same scene: a profile that has bands to count.
    let seg = sim::init::initial_state(&RunConfig {
        init: InitialState::Segregated,
        ..opts.scene.clone()
    });
    let (pspecies, pdiam) = if frames.is_empty() {
        (seg.species.clone(), seg.diameters.clone())
    } else {
        (settled.species.clone(), settled.diameters.clone())
    };
    let mut precision_rows =
        precision::study(&opts.scene, &pspecies, &pdiam, &frames, &opts.precisions)?;
    let seg_rows = precision::study(
        &opts.scene,
        &seg.species,
        &seg.diameters,
        std::slice::from_ref(&seg.positions),
        &opts.precisions,
    )?;
    // Merge: concentrations and bands over both sets of frames, bytes and slope from the run.
    for (r, g) in precision_rows.iter_mut().zip(&seg_rows) {
        if r.frames == 0 {
            *r = *g;
            continue;
        }
        let nr = r.frames as f64;
        r.max_concentration_change = r.max_concentration_change.max(g.max_concentration_change);
        r.rms_concentration_change = ((r.rms_concentration_change.powi(2) * nr
            + g.rms_concentration_change.powi(2))
            / (nr + 1.0))
            .sqrt();
        r.band_count_mismatches += g.band_count_mismatches;
        r.max_position_error = r.max_position_error.max(g.max_position_error);
        r.frames += 1;
    }
    let mut band_counts = Vec::new();
    for f in &frames {
        band_counts.push(precision::band_count(&opts.scene, &pspecies, &pdiam, f)?);
    }
    frames.clear();
    band_counts.push(precision::band_count(
        &opts.scene,
        &seg.species,
        &seg.diameters,
        &seg.positions,
    )?);

    let choice = choose(opts, &rows, &stability, &precision_rows);
    Ok(Report {
        options: opts.clone(),
        particles,
        steps_per_turn_default: settle_cfg.steps_per_turn(),
        settle_seconds: settled.settle_seconds,
        rows,
        noise,
        twin: twin_errors,
        reference_stderr,
        twin_divergence,
        stability,
        collisions,
        leapfrog_estimate,
        audit: audit_rows,
        drift_fit,
        precision: precision_rows,
        precision_band_counts: band_counts,
        choice,
        wall_seconds: t0.elapsed().as_secs_f64(),
        load_average: match (load_before, load_average()) {
            (Some(a), Some(b)) => Some(format!("{a} at the start, {b} at the end")),
            _ => None,
        },
    })
}

/// A setting is only called faster when it beats the default by more than this factor (the
/// spread of repeated timings on the shared machine).
pub const SPEED_NOISE: f64 = 1.05;

fn choose(
    opts: &StudyOptions,
    rows: &[Row],
    stability: &[StabilityRow],
    precision: &[PrecisionRow],
) -> Choice {
    let default_row = rows.iter().find(|r| r.is_default);
    let skin_rows: Vec<&Row> = rows
        .iter()
        .filter(|r| {
            (r.setting.knob == Knob::Skin && r.identical_to_default == Some(true)) || r.is_default
        })
        .collect();
    let skin = skin_rows
        .iter()
        .max_by(|a, b| {
            a.cost
                .cpu_turns_per_hour
                .total_cmp(&b.cost.cpu_turns_per_hour)
        })
        .filter(|r| {
            default_row.is_some_and(|d| {
                r.cost.cpu_turns_per_hour > SPEED_NOISE * d.cost.cpu_turns_per_hour
            })
        })
        .map_or(opts.default_skin, |r| r.setting.skin);
    let f32_row = rows.iter().find(|r| r.setting.knob == Knob::Arithmetic);
    // Not measured when either CPU rate is not (a timing the clock did not resolve is NaN):
    // None, not Some(NaN), which JSON would bring back as None and redraw differently.
    let f32_speedup = match (f32_row, default_row) {
        (Some(a), Some(b)) => {
            Some(a.cost.cpu_particle_steps_per_second / b.cost.cpu_particle_steps_per_second)
                .filter(|s| s.is_finite())
        }
        _ => None,
    };
    let f32_passes = f32_row.and_then(|r| r.passes);
    let arithmetic = if f32_passes == Some(true) && f32_speedup.is_some_and(|s| s > SPEED_NOISE) {
        Arithmetic::F32
    } else {
        Arithmetic::F64
    };
    let tol = &opts.tolerances;
    let precision = precision
        .iter()
        .filter(|p| {
            p.max_concentration_change <= tol.concentration
                && p.slope_change_deg <= tol.slope_deg
                && p.band_count_mismatches == 0
        })
        .map(|p| p.precision)
        .fold(None, |m: Option<f64>, p| Some(m.map_or(p, |m| m.max(p))));
    let mut dt_rows: Vec<&Row> = rows.iter().filter(|r| r.setting.knob == Knob::Dt).collect();
    dt_rows.sort_by(|a, b| a.setting.dt.total_cmp(&b.setting.dt));
    let mut st: Vec<&StabilityRow> = stability.iter().collect();
    st.sort_by(|a, b| a.dt.total_cmp(&b.dt));
    let mut stability_limit = None;
    let mut first_unusable = None;
    for r in st {
        if r.usable && first_unusable.is_none() {
            stability_limit = Some(r.dt);
        } else if !r.usable && first_unusable.is_none() {
            first_unusable = Some(r.dt);
        }
    }
    let safe = first_unusable.map_or(f64::INFINITY, |u| u / opts.stability_margin);
    let mut dt = None;
    for r in &dt_rows {
        if r.passes == Some(true) && r.setting.dt <= safe {
            dt = Some(r.setting.dt);
        } else if r.passes != Some(true) {
            break;
        }
    }
    Choice {
        dt,
        skin,
        arithmetic,
        f32_passes,
        f32_speedup,
        precision,
        stability_limit,
        first_unusable,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cost_that_could_not_be_measured_reads_back_as_nan() {
        let cost = Cost {
            particle_steps_per_second: 1e6,
            cpu_particle_steps_per_second: f64::NAN,
            cpu_seconds_per_turn: f64::INFINITY,
            samples: vec![1e6, f64::NAN],
            cpu_samples: vec![f64::NAN],
            ..Cost::default()
        };
        let json = serde_json::to_string(&cost).unwrap();
        assert!(json.contains("null"), "{json}");
        let back: Cost = serde_json::from_str(&json).unwrap();
        assert_eq!(back.particle_steps_per_second, 1e6);
        assert!(back.cpu_particle_steps_per_second.is_nan());
        assert!(back.cpu_seconds_per_turn.is_nan());
        assert_eq!(back.samples[0], 1e6);
        assert!(back.samples[1].is_nan() && back.cpu_samples[0].is_nan());
    }

    #[test]
    fn the_cpu_clock_resolves_far_less_than_a_tick_of_the_old_one() {
        // Spin until the process CPU time changes: its first step is the clock's
        // resolution, which must be well under the 10 ms tick of /proc/self/stat (whose
        // coarseness made short timings unmeasurable). CPU time does not advance while the
        // thread is descheduled, so the step does not depend on the machine's load.
        let c0 = process_cpu_seconds().expect("a CPU clock on this platform");
        let start = std::time::Instant::now();
        let mut c = c0;
        while c == c0 && start.elapsed() < std::time::Duration::from_secs(2) {
            c = process_cpu_seconds().unwrap();
        }
        assert!(c > c0, "CPU time never advanced");
        assert!(c - c0 < 1e-3, "CPU clock step {} s", c - c0);
    }

    #[test]
    fn an_f32_speedup_that_could_not_be_measured_is_none_and_redraws_alike() {
        let opts = StudyOptions::quick();
        let row = |setting: Setting, is_default: bool, cpu_rate: f64| Row {
            setting,
            label: setting.label(),
            is_default,
            is_reference: false,
            cost: Cost {
                cpu_particle_steps_per_second: cpu_rate,
                ..Cost::default()
            },
            observables: None,
            failure: None,
            errors: None,
            identical_to_default: None,
            passes: Some(true),
        };
        let at = |knob, arithmetic| Setting {
            knob,
            dt: opts.default_dt,
            skin: opts.default_skin,
            arithmetic,
            twin: 0,
        };
        let f64_row = row(at(Knob::Dt, Arithmetic::F64), true, 2e5);
        for f32_rate in [f64::NAN, f64::INFINITY] {
            let rows = [
                f64_row.clone(),
                row(at(Knob::Arithmetic, Arithmetic::F32), false, f32_rate),
            ];
            let c = choose(&opts, &rows, &[], &[]);
            assert_eq!(c.f32_speedup, None, "f32 rate {f32_rate}");
            let back: Choice = serde_json::from_str(&serde_json::to_string(&c).unwrap()).unwrap();
            assert_eq!(back.f32_speedup, c.f32_speedup);
        }
        let rows = [
            f64_row.clone(),
            row(at(Knob::Arithmetic, Arithmetic::F32), false, 3e5),
        ];
        assert_eq!(choose(&opts, &rows, &[], &[]).f32_speedup, Some(1.5));
    }

    #[test]
    fn the_noise_floor_takes_each_error_from_the_twin_that_differs_most() {
        let e = |t: f64, s: f64| Errors {
            temperature: t,
            slope: s,
            ..Default::default()
        };
        let m = [e(0.01, 0.05), e(0.03, 0.02), e(0.02, 0.01)]
            .into_iter()
            .reduce(Errors::max)
            .unwrap();
        assert_eq!((m.temperature, m.slope), (0.03, 0.05));
        // Settings and options written before there were several twins read back as twin 1.
        let mut v = serde_json::to_value(StudyOptions::quick()).unwrap();
        v.as_object_mut().unwrap().remove("twins");
        let back: StudyOptions = serde_json::from_value(v).unwrap();
        assert_eq!(back.twins, 1);
        let twins: Vec<String> = StudyOptions::quick()
            .settings()
            .iter()
            .filter(|s| s.knob == Knob::Twin)
            .map(Setting::label)
            .collect();
        assert_eq!(twins.len() as u32, StudyOptions::quick().twins);
        assert!(twins.len() > 1 && twins[1].ends_with("twin 2"), "{twins:?}");
    }

    #[test]
    fn an_observable_that_chance_moves_by_its_own_size_does_not_judge() {
        let tol = Tolerances::default();
        let noise = Errors {
            temperature: 0.02,
            variance_growth: 1.2,
            ..Default::default()
        };
        let e = |t: f64, v: f64| Errors {
            temperature: t,
            variance_growth: v,
            ..Default::default()
        };
        // A variance-growth error of 360% against a reference chance could have put at zero.
        assert!(e(0.01, 3.6).passes(&tol, &noise));
        // The resolved observables still judge.
        assert!(!e(0.06, 0.0).passes(&tol, &noise));
        // Below the mark, the tolerance and the noise factor apply as before.
        let resolved = Errors {
            variance_growth: 0.9,
            ..noise
        };
        assert!(!e(0.01, 3.6).passes(&tol, &resolved));
        assert!(e(0.01, 1.3).passes(&tol, &resolved));
    }

    #[test]
    fn observables_and_errors_that_could_not_be_measured_read_back_as_nan() {
        let o = crate::observe::Observables {
            temperature: 0.25,
            balance_residual: f64::NAN,
            stderr: crate::observe::StdErrors {
                slope_deg: f64::NAN,
                ..Default::default()
            },
            ..Default::default()
        };
        let back: crate::observe::Observables =
            serde_json::from_str(&serde_json::to_string(&o).unwrap()).unwrap();
        assert_eq!(back.temperature, 0.25);
        assert!(back.balance_residual.is_nan() && back.stderr.slope_deg.is_nan());
        let e = Errors {
            max_overlap: f64::NAN,
            ..Default::default()
        };
        let back: Errors = serde_json::from_str(&serde_json::to_string(&e).unwrap()).unwrap();
        assert!(back.max_overlap.is_nan());
    }
}
