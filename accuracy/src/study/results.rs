//! What the study reports: errors against the reference, costs, the stability scan, the
//! leapfrog estimate, the energy audit, and the choice of defaults made of them ([`choose`]).

use super::*;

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
    pub(super) fn passes(&self, tol: &Tolerances, noise: &Errors) -> bool {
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

/// A setting is only called faster when it beats the default by more than this factor (the
/// spread of repeated timings on the shared machine).
pub const SPEED_NOISE: f64 = 1.05;

pub(super) fn choose(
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
