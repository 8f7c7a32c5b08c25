//! The study itself: the settings swept, the shared settled state, the interleaved timing,
//! the errors against the reference, the stability scan, the energy audit and the choice of
//! defaults. [`run`] does everything and returns a [`Report`]; [`output`] writes it.
//!
//! Reference: the smallest δt in f64 (default skin). Noise floor: twins of the default
//! setting whose one grain starts 1e-9, 2e-9, … faster; the flow is chaotic, so a twin's
//! difference from the default run is what two equally good runs differ by over the
//! measured turns, the largest over the twins is the floor, and an error below it cannot be
//! told from chance.

pub mod charts;
mod measure;
pub mod output;
mod results;

pub(crate) use measure::load_average;
pub use measure::{process_cpu_seconds, run};
use results::choose;
pub use results::{
    AuditRow, Choice, Cost, Errors, LeapfrogEstimate, Progress, Report, Row, SPEED_NOISE, Silent,
    StabilityRow,
};

use crate::contact_time::{self, Collision};
use crate::error::{AccuracyError, Result};
use crate::fit::{self, PowerLaw};
use crate::observe::{self, Measured, Observables, Sampling};
use crate::precision::{self, PrecisionRow};
use model::Engine;
use model::ModelError;
use model::Settled;
use model::audit;
use model::{Arithmetic, InitialState, RunConfig};
use serde::{Deserialize, Serialize};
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
        let a = self.arithmetic.name();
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
        let a = model::presets::find("A")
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

    pub(crate) fn config(&self, s: &Setting) -> RunConfig {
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

#[cfg(test)]
mod tests;
