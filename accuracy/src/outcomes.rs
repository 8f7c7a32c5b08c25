//! Segregation outcomes against the speed settings, over seed ensembles.
//!
//! The 5-turn study of [`crate::study`] measures bed observables; this one asks what a user
//! of the model asks: *does a cheaper setting give the same segregation?* Each run starts
//! from the model's own initial state (the FCC lattice at ρ with random velocities, Sec. II
//! of Rapaport 2002, `model::initial_state`) with its own seed, turns for a fixed number of turns, and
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
//! f32 at the paper's dt (and at any dt of the sweep asked for), and other skins at the paper's dt (a control: trajectories do not
//! depend on the rebuild schedule, so a skin must change no outcome, only the cost).
//!
//! **The rule** ([`decide`]): per outcome of the segregating scene, the *band of chance* is
//! the pooled seed-to-seed standard deviation `s_p = sqrt((s_ref² + s²)/2)` of the reference
//! ensemble and the setting's: what changing the seed alone moves an outcome by. With few
//! seeds the difference of two ensemble means is itself uncertain by
//! `s_p sqrt(1/n_ref + 1/n)`, so the band is `max(s_p, 2 s_p sqrt(1/n_ref + 1/n))` (at 5
//! seeds each: 1.26 s_p; from 8 seeds each on: s_p): a setting changes an outcome only
//! when the change is both larger than the seed-to-seed spread and resolved by the
//! ensembles. The onset's band is at least [`ONSET_RESOLUTION_TURNS`] (the slices' interval:
//! a shift finer than one snapshot is not resolved). A setting *stays inside* when, for every
//! outcome defined in the reference,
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

pub mod chart;
mod member;
mod verdict;

pub use member::{
    Outcomes, RunRecord, analyse, axial_std, count_at, load, onset_turn, outcomes_of_recording,
    pending, run_one, runs_dir, save,
};
pub use verdict::{
    Decision, Deviation, Ensemble, ONSET_RESOLUTION_TURNS, SceneVerdict, Verdict, band_of_chance,
    decide, ensembles, mean_sd,
};

use crate::error::{AccuracyError, Result};
use crate::study::{Progress, process_cpu_seconds};
use model::ModelError;
use model::Real;
use model::slices::SliceVolumes;
use model::{Arithmetic, RunConfig};
use model::{Checkpoint, Diagnostics, Engine};
use serde::{Deserialize, Serialize};
use sim::SimError;
use sim::record::Recorder;
use sim::run::Observer;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::time::Instant;
use tools::scene::AxialGrid;
use tools::tracking::{BandTracker, CountChange};

/// Fewest runs an ensemble needs before [`decide`] judges it (a spread needs two).
pub const MIN_SEEDS: usize = 2;

/// A scene of the study: a run of Table I (its coefficients, cross-section, ends, density,
/// drum speed and start) on an axis of the study's length. `A` (segregating) and `F` (the
/// control that stays mixed) are the study of docs/ACCURACY.md; the other kinds of scene
/// Table I holds each have a run that differs from A in that one respect: `L` (b = 1),
/// `R` (capped ends), `P` and `Q` (ρ = 0.4, 0.5), `J` (D = 24), `V` (segregated start),
/// `U` (Ω = 0.1, capped).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Scene(u8);

impl Scene {
    pub const A: Scene = Scene(b'A');
    pub const F: Scene = Scene(b'F');

    pub fn id(self) -> &'static str {
        const IDS: &str = "ABCDEFGHIJKLMNOPQRSTUVWXYZ";
        let i = (self.0 - b'A') as usize;
        &IDS[i..i + 1]
    }

    /// A Table I id (one letter, either case).
    pub fn parse(s: &str) -> Result<Scene> {
        let t = s.trim().to_ascii_uppercase();
        match t.as_bytes() {
            [c] if model::presets::find(&t).is_some() => Ok(Scene(*c)),
            _ => Err(AccuracyError::Invalid(format!(
                "unknown scene {t:?}: a run of Table I (A-Y; A segregates, F is the control)"
            ))),
        }
    }

    fn preset(self) -> model::presets::Preset {
        model::presets::find(self.id()).expect("a Scene is always a Table I id")
    }

    /// Whether the scene is a control that must stay unsegregated: a mixed start whose
    /// Table I outcome is "-" (F, G, H).
    pub fn is_control(self) -> bool {
        let p = self.preset();
        p.paper_bands.trim() == "-" && p.config.init == model::InitialState::Mixed
    }

    /// What the scene is, for tables: `preset R (capped, D = 16, ρ = 0.3, b = 1.3, Ω = 0.5,
    /// mixed start; γ_s 10/2/10/2)`.
    pub fn describe(self) -> String {
        let c = self.preset().config;
        format!(
            "preset {}: {}, D = {}, ρ = {}, b = {}, Ω = {}, {} start; γ_s^bb/ss/bw/sw = {}/{}/{}/{}",
            self.id(),
            match c.ends {
                model::Ends::Periodic => "periodic",
                model::Ends::Capped => "capped",
            },
            c.diameter,
            c.density,
            c.big,
            c.omega,
            match c.init {
                model::InitialState::Mixed => "mixed",
                model::InitialState::Segregated => "segregated",
            },
            c.gamma_bb,
            c.gamma_ss,
            c.gamma_bw,
            c.gamma_sw
        )
    }

    /// The preset's run with the axis set to `length`, one thread, `turns`, `seed`.
    /// Slices as every recorded run has them (every 0.1 turn, width 1); a recorded copy
    /// ([`run_one`]'s `record`) keeps frames only at the start and the end, and no scenes.
    pub fn config(self, length: f64, turns: f64, seed: u64) -> RunConfig {
        let p = self.preset().config;
        RunConfig {
            length,
            turns,
            seed,
            threads: 1,
            name: format!("{}, L = {length}, seed {seed}", self.id()),
            record: model::Schedule {
                frame_every: turns.max(0.1),
                scene_every: 0.0,
                ..p.record.clone()
            },
            ..p
        }
    }
}

// Written as the one-letter id, as the enum of scenes A and F was, so that the records of
// the original study still read.
impl Serialize for Scene {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        s.serialize_str(self.id())
    }
}

impl<'de> Deserialize<'de> for Scene {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Scene, D::Error> {
        let t = String::deserialize(d)?;
        Scene::parse(&t).map_err(serde::de::Error::custom)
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
/// The paper's dt, where the other skins (and by default f32) are measured.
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
        let a = self.arithmetic.name();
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
    /// The dts at which f32 (default skin) is measured besides the f64 sweep; each must be
    /// in the sweep (an f32 setting is judged with the f64 sweep at its dt).
    pub f32_dts: Vec<f64>,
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
            f32_dts: vec![PAPER_DT],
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
        if !self.skins.is_empty() && !self.dts.contains(&PAPER_DT) {
            return bad(format!(
                "the skins are measured at dt {PAPER_DT}; the sweep must include it"
            ));
        }
        if let Some(d) = self.f32_dts.iter().find(|d| !self.dts.contains(d)) {
            return bad(format!(
                "f32 at dt {d} is judged with the f64 sweep at that dt; add {d} to the dts"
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

    /// Every setting: the dt sweep in increasing dt, f32 in increasing dt, the skins.
    pub fn settings(&self) -> Vec<Setting> {
        let sorted = |v: &[f64]| {
            let mut v = v.to_vec();
            v.sort_by(f64::total_cmp);
            v.dedup();
            v
        };
        let mut s: Vec<Setting> = sorted(&self.dts).into_iter().map(Setting::f64).collect();
        for dt in sorted(&self.f32_dts) {
            s.push(Setting {
                arithmetic: Arithmetic::F32,
                ..Setting::f64(dt)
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
        match (scene.is_control(), sweep) {
            _ if sweep && s.dt > 0.0125 => 4,
            (_, false) => 3,
            (false, true) if *s == self.reference() || s.dt == PAPER_DT => 0,
            (false, true) => 1,
            (true, true) => 2,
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
                r.scene.is_control(),
                r.scene,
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
                format!("control, {}", scene.describe())
            } else {
                scene.describe()
            }
        ));
        if !ens.iter().any(|e| e.scene == scene) {
            s.push_str("No run yet.\n\n");
            continue;
        }
        let mut headers = vec!["setting".to_string(), "seeds".into(), "CPU s/turn".into()];
        headers.extend(names.iter().map(|n| n.to_string()));
        headers.extend(["segregated seeds".into(), "verdict".into()]);
        let mut table = cmdline::Table::plain(headers);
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
            let mut row = vec![
                e.setting.label(),
                seeds,
                pm(e.cpu_seconds_per_turn, e.cpu_spread, 2),
            ];
            for j in 0..names.len() {
                let digits = if j + 1 == names.len() { 3 } else { 1 };
                row.push(pm(e.mean[j], e.spread[j], digits));
            }
            row.extend([
                format!("{} of {}", e.segregated.len(), e.seeds.len()),
                verdict,
            ]);
            table.row(row);
        }
        s.push_str(&table.markdown());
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
/// the chart `outcomes` in each of `figures`' formats into `out` from the records there;
/// returns the paths written.
pub fn write_report(
    out: &Path,
    opts: &OutcomeOptions,
    figures: &tools::chart::Figures,
) -> Result<Vec<PathBuf>> {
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
        (
            "table.md".to_string(),
            markdown(opts, &records).into_bytes(),
        ),
        ("summary.json".to_string(), json),
    ];
    for &f in figures.formats() {
        if let Some(chart) = chart::chart_of(opts, &ens, f)? {
            files.push((format!("outcomes.{}", f.extension()), chart));
        }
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
mod tests;
