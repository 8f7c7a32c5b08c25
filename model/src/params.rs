//! Run parameters: everything that defines a run, as read from a preset, a TOML file and
//! the command line, validated before anything runs.
//!
//! Fixed values of the paper (Sec. III) are the defaults: γ_n = 5, g = 5, κ = 0.2,
//! δt = 0.005, diameters uniform in [d − 0.2, d]. The friction rules of Sec. II
//! (γ_s^bs = min, μ pairs in the ratio of their γ_s with the larger 0.5) are derived in
//! [`RunConfig::friction`].

use crate::error::ModelError;
use serde::{Deserialize, Serialize};

/// How the cylinder ends are treated.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Ends {
    /// Minimum image along the axis, no end walls.
    Periodic,
    /// Flat end walls with the curved wall's friction.
    Capped,
}

/// How the species are placed initially.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum InitialState {
    Mixed,
    Segregated,
}

/// The arithmetic of the force loop and integrator.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Arithmetic {
    #[default]
    F64,
    F32,
}

impl Arithmetic {
    /// The lowercase name, as in run.toml and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Arithmetic::F64 => "f64",
            Arithmetic::F32 => "f32",
        }
    }
}

/// A complete run description. Field names are the TOML keys and the long CLI flags.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RunConfig {
    /// Preset id (A-Y) this run came from, or "custom".
    pub name: String,
    /// Cylinder length L (length unit = small-particle nominal diameter).
    pub length: f64,
    /// Cylinder diameter D.
    pub diameter: f64,
    /// Initial FCC number density ρ.
    pub density: f64,
    /// Nominal big-particle diameter b (small is 1).
    pub big: f64,
    /// Cylinder angular velocity Ω (rad per time unit).
    pub omega: f64,
    pub ends: Ends,
    pub init: InitialState,
    /// Sliding friction γ_s, big-big.
    pub gamma_bb: f64,
    /// Sliding friction γ_s, small-small.
    pub gamma_ss: f64,
    /// Sliding friction γ_s, big-wall.
    pub gamma_bw: f64,
    /// Sliding friction γ_s, small-wall.
    pub gamma_sw: f64,
    /// Normal damping γ_n.
    pub gamma_n: f64,
    /// Gravitational acceleration g (along −z).
    pub gravity: f64,
    /// Moment-of-inertia factor κ (I = κ m d² / 2).
    pub kappa: f64,
    /// Width of the diameter distribution: d uniform in [d − spread, d].
    pub spread: f64,
    /// Speed of the random initial velocities.
    pub init_speed: f64,
    /// Timestep δt.
    pub dt: f64,
    /// Cylinder turns to simulate.
    pub turns: f64,
    /// Seed of the initial state.
    pub seed: u64,
    /// Neighbour-list skin (length units).
    pub skin: f64,
    /// Worker threads (0 = all cores). Never changes the trajectory.
    pub threads: usize,
    pub arithmetic: Arithmetic,
    /// Stability guard: largest tolerated relative overlap 1 − r/d_ij. The default, 0.4, lies
    /// above the transient overlaps of the most violent initial fall in Table I (run T, D = 32:
    /// over 25% at the paper's dt) and below a pass-through (the repulsion at 40% overlap is
    /// ~4e4, a velocity change of ~180 per step for a small grain at dt = 0.005).
    pub max_overlap: f64,
    /// What the run records, and how often.
    pub record: Schedule,
}

impl Default for RunConfig {
    fn default() -> Self {
        Self {
            name: "custom".into(),
            length: 128.0,
            diameter: 16.0,
            density: 0.3,
            big: 1.3,
            omega: 0.5,
            ends: Ends::Periodic,
            init: InitialState::Mixed,
            gamma_bb: 10.0,
            gamma_ss: 2.0,
            gamma_bw: 10.0,
            gamma_sw: 2.0,
            gamma_n: 5.0,
            gravity: 5.0,
            kappa: 0.2,
            spread: 0.2,
            init_speed: 0.5,
            dt: 0.005,
            turns: 1.0,
            seed: 1,
            skin: PAPER_SKIN,
            threads: 0,
            arithmetic: Arithmetic::F64,
            max_overlap: 0.4,
            record: Schedule::default(),
        }
    }
}

/// The derived friction coefficients, indexed by species (0 small, 1 big).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Friction {
    /// γ_s for particle pairs, `[ci][cj]`.
    pub gamma_pp: [[f64; 2]; 2],
    /// μ for particle pairs, `[ci][cj]`.
    pub mu_pp: [[f64; 2]; 2],
    /// γ_s against the walls, per species.
    pub gamma_w: [f64; 2],
    /// μ against the walls, per species.
    pub mu_w: [f64; 2],
}

/// A number as people write it: plain for ordinary magnitudes, with an exponent for the
/// absurd ones (so that `1e300` is not printed with 300 digits).
pub fn num(x: f64) -> String {
    if x == 0.0 || (1e-4..1e7).contains(&x.abs()) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

/// Most worker threads a run accepts (more only costs memory and start-up time).
pub const MAX_THREADS: usize = 1024;
/// Most particles a run may hold: 2^24, the run file's frame codec limit (granrot-sim checks
/// at compile time that the two agree).
pub const MAX_PARTICLES: u32 = 1 << 24;
/// Most axial slices a run records (`length / slice_width`).
pub const MAX_SLICES: f64 = 100_000.0;
/// Finest frame precision accepted: below it frames record f64 rounding noise.
pub const MIN_PRECISION: f64 = 1e-9;
/// Most steps a run may take (`turns` x steps per turn): 1e12, 70,000 times the paper's
/// longest run (B, 5,800 turns = 1.5e7 steps). Below it the step counter, the steps of the
/// recording schedules and the time `step x dt` stay exact; past it a run is a typo (e.g.
/// `--turns 1e300`, whose step count would saturate to `u64::MAX`).
pub const MAX_STEPS: f64 = 1e12;
/// Most simulated time a run may span, in time units: the run file's log times are
/// nanoseconds in a `u64`, which saturate past 1.8e10 (every later message would carry the
/// same time).
pub const MAX_TIME: f64 = 1e10;
/// Default of `--max-particles`: runs expected to place more particles are refused unless
/// the bound is raised (each needs ~1.8 kB of memory at most).
pub const DEFAULT_MAX_PARTICLES: u64 = 10_000_000;

/// The larger of a pair of static-friction coefficients (Sec. II).
pub const MU_MAX: f64 = 0.5;

/// The skin at the paper's step (the default configuration's).
const PAPER_SKIN: f64 = 0.4;

impl RunConfig {
    /// The neighbour-list skin for a step `dt` when none is given: 0.4 (the fastest at the
    /// paper's dt 0.005) up to dt 0.005, then growing as `sqrt(dt / 0.005)`, at most 0.8. A
    /// larger step makes fewer steps per turn but as many rebuilds (the list lives for a
    /// distance moved), so a longer list pays sooner (docs/decisions/0016). Any skin gives the
    /// same trajectory; only the speed depends on it.
    pub fn skin_for(dt: f64) -> f64 {
        const PAPER_DT: f64 = 0.005;
        if dt.is_finite() && dt > PAPER_DT {
            (PAPER_SKIN * (dt / PAPER_DT).sqrt()).min(2.0 * PAPER_SKIN)
        } else {
            PAPER_SKIN
        }
    }

    /// Simulation steps in one cylinder turn, `2π / (Ω δt)`.
    pub fn steps_per_turn(&self) -> f64 {
        std::f64::consts::TAU / (self.omega.abs() * self.dt)
    }

    /// Total steps of the run, rounded to the nearest step.
    pub fn total_steps(&self) -> u64 {
        (self.turns * self.steps_per_turn()).round() as u64
    }

    pub fn periodic(&self) -> bool {
        self.ends == Ends::Periodic
    }

    /// The paper's friction rules: γ_s^bs = min(γ_s^bb, γ_s^ss); each μ pair in the ratio
    /// of its γ_s pair with the larger equal to 0.5; μ^bs = min(μ^bb, μ^ss).
    pub fn friction(&self) -> Friction {
        let (s, b) = (0, 1);
        let pair = |gs: f64, gb: f64| {
            let m = gs.max(gb);
            if m > 0.0 {
                (MU_MAX * gs / m, MU_MAX * gb / m)
            } else {
                (0.0, 0.0)
            }
        };
        let (mu_ss, mu_bb) = pair(self.gamma_ss, self.gamma_bb);
        let (mu_sw, mu_bw) = pair(self.gamma_sw, self.gamma_bw);
        let g_bs = self.gamma_bb.min(self.gamma_ss);
        let mu_bs = mu_bb.min(mu_ss);
        let mut gamma_pp = [[0.0; 2]; 2];
        let mut mu_pp = [[0.0; 2]; 2];
        gamma_pp[s][s] = self.gamma_ss;
        gamma_pp[b][b] = self.gamma_bb;
        gamma_pp[s][b] = g_bs;
        gamma_pp[b][s] = g_bs;
        mu_pp[s][s] = mu_ss;
        mu_pp[b][b] = mu_bb;
        mu_pp[s][b] = mu_bs;
        mu_pp[b][s] = mu_bs;
        Friction {
            gamma_pp,
            mu_pp,
            gamma_w: [self.gamma_sw, self.gamma_bw],
            mu_w: [mu_sw, mu_bw],
        }
    }

    /// Refuse parameters that cannot describe a run, with a message naming the key and
    /// what to do.
    pub fn validate(&self) -> Result<(), ModelError> {
        let bad = |key: &str, why: &str| Err(ModelError::Config(format!("`{key}` {why}")));
        let pos = [
            ("length", self.length),
            ("diameter", self.diameter),
            ("density", self.density),
            ("big", self.big),
            ("dt", self.dt),
            ("turns", self.turns),
            ("kappa", self.kappa),
            ("skin", self.skin),
            ("max_overlap", self.max_overlap),
        ];
        for (k, x) in pos {
            if !(x.is_finite() && x > 0.0) {
                return bad(k, &format!("must be a positive number, got {}", num(x)));
            }
        }
        let nonneg = [
            ("gamma_bb", self.gamma_bb),
            ("gamma_ss", self.gamma_ss),
            ("gamma_bw", self.gamma_bw),
            ("gamma_sw", self.gamma_sw),
            ("gamma_n", self.gamma_n),
            ("gravity", self.gravity),
            ("spread", self.spread),
            ("init_speed", self.init_speed),
        ];
        for (k, x) in nonneg {
            if !(x.is_finite() && x >= 0.0) {
                return bad(k, &format!("must be zero or positive, got {}", num(x)));
            }
        }
        if !self.omega.is_finite() {
            return bad("omega", "must be a finite number");
        }
        if self.omega == 0.0 {
            return bad(
                "omega",
                "must be non-zero: a turn is 2π/Ω (use a tiny Ω for a still drum)",
            );
        }
        if self.spread >= 1.0 {
            return bad("spread", "must be below 1 (the small diameter)");
        }
        if self.big < 1.0 - self.spread {
            return bad(
                "big",
                "must not be smaller than the smallest small diameter",
            );
        }
        if self.diameter < 2.0 + 2.0 * self.big {
            return bad(
                "diameter",
                &format!(
                    "{} is too narrow: the cylinder must hold at least one big particle across (D >= {})",
                    self.diameter,
                    2.0 + 2.0 * self.big
                ),
            );
        }
        if self.max_overlap >= 1.0 {
            return bad("max_overlap", "must be below 1");
        }
        if self.skin > 2.0 {
            return bad("skin", "above 2 only slows the run; use 0.2-0.6");
        }
        if self.threads > MAX_THREADS {
            return bad(
                "threads",
                &format!(
                    "{} is more than {MAX_THREADS}; use 0 for all cores",
                    self.threads
                ),
            );
        }
        let sites = crate::init::site_bound(self);
        if sites > MAX_PARTICLES as f64 {
            let about = match crate::init::estimated_count(self) {
                n if n.is_finite() => format!("about {n:.3e}"),
                _ => "more than 1e308".to_string(),
            };
            return Err(ModelError::Config(format!(
                "length {}, diameter {} and density {} would place {about} particles, more than a run file holds ({MAX_PARTICLES}); lower them",
                num(self.length),
                num(self.diameter),
                num(self.density),
            )));
        }
        if let Some((nn, dmin)) = crate::init::lattice_overlap(self) {
            return bad(
                "density",
                &format!(
                    "{} cannot be placed: lattice neighbours start {nn:.3} apart, closer than the smallest diameter {dmin}; lower `density` (or `big`)",
                    num(self.density)
                ),
            );
        }
        self.record.validate(self)?;
        if self.steps_per_turn() < 10.0 {
            return bad("dt", "gives fewer than 10 steps per turn; reduce dt or Ω");
        }
        Ok(())
    }

    /// [`RunConfig::validate`], and the run's length within [`MAX_STEPS`] and [`MAX_TIME`]:
    /// what a run driven for `turns` turns (`granrot-sim`, a sweep, a tier of Table I)
    /// must satisfy. An engine stepped by hand (`Engine::run_steps`) does not use `turns`,
    /// so [`RunConfig::validate`] alone does not bound it (the energy audits run a drum
    /// made still by a tiny Ω, whose "turn" is 1e12 steps and more).
    pub fn validate_run(&self) -> Result<(), ModelError> {
        self.validate()?;
        let bad = |why: String| Err(ModelError::Config(format!("`turns` {why}")));
        // In floating point: the product may be far past any integer (1e300 turns).
        let steps = self.turns * self.steps_per_turn();
        if !(steps.is_finite() && steps <= MAX_STEPS) {
            return bad(format!(
                "{} at dt {} is {:.3e} steps, more than the {MAX_STEPS:e} a run may take; lower `turns` (or raise `dt`)",
                num(self.turns),
                num(self.dt),
                steps
            ));
        }
        let time = self.turns * std::f64::consts::TAU / self.omega.abs();
        if !(time.is_finite() && time <= MAX_TIME) {
            return bad(format!(
                "{} at Ω = {} spans {:.3e} time units, more than the {MAX_TIME:e} a run file's time stamps hold; lower `turns` (or raise `omega`)",
                num(self.turns),
                num(self.omega),
                time
            ));
        }
        Ok(())
    }
}

/// The longest run of frames one keyframe may carry: a damaged keyframe costs its followers.
pub const MAX_KEYFRAME_EVERY: u32 = 1000;

/// What is recorded and how often; intervals in cylinder turns.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Schedule {
    /// Particle frames, every this many turns.
    pub frame_every: f64,
    /// Axial slice concentrations, every this many turns.
    pub slice_every: f64,
    /// Diagnostics, every this many turns.
    pub diag_every: f64,
    /// Full-precision checkpoints, every this many turns (and always at the end).
    pub checkpoint_every: f64,
    /// Foxglove scene updates, every this many turns (0 = never).
    pub scene_every: f64,
    /// Foxglove `/particles` point clouds (13 B per grain), every this many turns (0 = never,
    /// the default; the channel is then not registered). Set to `frame_every` to play a file
    /// back in Foxglove frame by frame.
    pub point_cloud_every: f64,
    /// Frame position precision (length units).
    pub precision: f64,
    /// Axial slice width (length units).
    pub slice_width: f64,
    /// One keyframe every this many frames, the frames between stored as differences to it
    /// (schemas/FORMAT.md, "Frame codec"). 1, the default, stores only keyframes: at frames a
    /// turn apart a delta saves 4%; at 0.01 turn apart 4 saves 25% of the frames' bytes
    /// (docs/decisions/0008), and a damaged keyframe then costs the frames that follow it.
    pub keyframe_every: u32,
}

impl Default for Schedule {
    fn default() -> Self {
        Self {
            frame_every: 1.0,
            slice_every: 0.1,
            diag_every: 0.1,
            checkpoint_every: 100.0,
            scene_every: 10.0,
            point_cloud_every: 0.0,
            precision: 0.001,
            slice_width: 1.0,
            keyframe_every: 1,
        }
    }
}

impl Schedule {
    pub fn validate(&self, cfg: &RunConfig) -> Result<(), ModelError> {
        for (k, x) in [
            ("frame_every", self.frame_every),
            ("slice_every", self.slice_every),
            ("diag_every", self.diag_every),
            ("checkpoint_every", self.checkpoint_every),
            ("precision", self.precision),
            ("slice_width", self.slice_width),
        ] {
            if !(x.is_finite() && x > 0.0) {
                return Err(ModelError::Config(format!(
                    "`{k}` must be a positive number, got {x}"
                )));
            }
        }
        for (k, x) in [
            ("scene_every", self.scene_every),
            ("point_cloud_every", self.point_cloud_every),
        ] {
            if !(x.is_finite() && x >= 0.0) {
                return Err(ModelError::Config(format!(
                    "`{k}` must be zero or positive, got {x}"
                )));
            }
        }
        if !(1..=MAX_KEYFRAME_EVERY).contains(&self.keyframe_every) {
            return Err(ModelError::Config(format!(
                "`keyframe_every` must be 1 to {MAX_KEYFRAME_EVERY} frames, got {}",
                self.keyframe_every
            )));
        }
        if self.slice_width > cfg.length {
            return Err(ModelError::Config(format!(
                "`slice_width` {} exceeds the cylinder length {}",
                self.slice_width, cfg.length
            )));
        }
        if cfg.length / self.slice_width > MAX_SLICES {
            return Err(ModelError::Config(format!(
                "`slice_width` {} cuts the cylinder into {:.3e} slices, more than {MAX_SLICES}; use a width of at least {}",
                num(self.slice_width),
                cfg.length / self.slice_width,
                num(cfg.length / MAX_SLICES)
            )));
        }
        if self.precision < MIN_PRECISION {
            return Err(ModelError::Config(format!(
                "`precision` {} is finer than {} length units; frames would record rounding noise",
                num(self.precision),
                num(MIN_PRECISION)
            )));
        }
        if self.precision > 0.1 {
            return Err(ModelError::Config(format!(
                "`precision` {} is coarser than 0.1 length units; frames would be useless",
                self.precision
            )));
        }
        Ok(())
    }
}

impl RunConfig {
    /// `base` with the keys of a TOML document laid over it; unknown keys are refused.
    pub fn merge_toml(base: &RunConfig, text: &str) -> Result<RunConfig, ModelError> {
        let mut doc = toml::Table::try_from(base).map_err(|e| ModelError::Config(e.to_string()))?;
        let over: toml::Table = text
            .parse()
            .map_err(|e: toml::de::Error| ModelError::Config(e.message().to_string()))?;
        for (k, v) in over {
            match (doc.get_mut(&k), v) {
                (Some(toml::Value::Table(t)), toml::Value::Table(o)) => t.extend(o),
                (_, v) => {
                    doc.insert(k, v);
                }
            }
        }
        doc.try_into()
            .map_err(|e: toml::de::Error| ModelError::Config(e.message().trim().to_string()))
    }
}

macro_rules! parse_enum {
    ($t:ty, $($s:literal => $v:expr),*) => {
        impl std::str::FromStr for $t {
            type Err = String;
            fn from_str(s: &str) -> Result<Self, String> {
                match s.to_ascii_lowercase().as_str() {
                    $($s => Ok($v),)*
                    _ => Err(format!("`{s}` is not one of: {}", [$($s),*].join(", "))),
                }
            }
        }
    };
}
parse_enum!(Ends, "periodic" => Ends::Periodic, "capped" => Ends::Capped);
parse_enum!(InitialState, "mixed" => InitialState::Mixed, "segregated" => InitialState::Segregated);
parse_enum!(Arithmetic, "f64" => Arithmetic::F64, "f32" => Arithmetic::F32);

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn the_skin_for_a_step_is_the_papers_up_to_its_step_then_grows_as_its_root() {
        assert_eq!(RunConfig::skin_for(0.005), RunConfig::default().skin);
        assert_eq!(RunConfig::skin_for(0.001), 0.4);
        assert!((RunConfig::skin_for(0.0125) - 0.4 * 2.5f64.sqrt()).abs() < 1e-12);
        assert!((RunConfig::skin_for(0.01) - 0.4 * 2f64.sqrt()).abs() < 1e-12);
        assert_eq!(RunConfig::skin_for(0.1), 0.8);
        assert_eq!(RunConfig::skin_for(f64::NAN), 0.4);
        for dt in [0.006, 0.01, 0.0125, 0.015, 0.05] {
            let cfg = RunConfig {
                dt,
                skin: RunConfig::skin_for(dt),
                ..RunConfig::default()
            };
            assert!(cfg.validate().is_ok(), "dt {dt}");
        }
    }

    /// The small drum of the tests, `turns` long at `dt`.
    fn run(turns: f64, dt: f64) -> RunConfig {
        RunConfig {
            length: 12.0,
            diameter: 10.0,
            turns,
            dt,
            ..RunConfig::default()
        }
    }

    #[test]
    fn a_run_of_max_steps_is_accepted_and_one_past_it_refused() {
        let c = run(1.0, 0.005);
        let at = MAX_STEPS / c.steps_per_turn();
        run(at * (1.0 - 1e-12), 0.005).validate_run().unwrap();
        let e = run(at * (1.0 + 1e-9), 0.005).validate_run().unwrap_err();
        assert!(e.to_string().contains("`turns`"), "{e}");
        assert!(e.to_string().contains("1e12"), "{e}");
        // The step count that used to saturate to u64::MAX.
        assert!(run(1e300, 0.005).validate_run().is_err());
        assert!(run(300.0, 1e-300).validate_run().is_err());
        // The engine's own check does not bound `turns` (a still drum's "turn").
        run(1e300, 0.005).validate().unwrap();
    }

    #[test]
    fn a_run_past_the_file_s_time_stamps_is_refused() {
        let c = RunConfig {
            omega: 1e-6,
            dt: 0.5,
            ..run(1.0, 0.005)
        };
        // 2π/1e-6 = 6.3e6 time units a turn, 1.26e7 steps: the time, not the steps, binds.
        c.validate_run().unwrap();
        let long = RunConfig { turns: 2000.0, ..c };
        let e = long.validate_run().unwrap_err();
        assert!(e.to_string().contains("time units"), "{e}");
    }

    proptest! {
        /// Whatever turns and dt, a run is accepted exactly when its step count and time,
        /// computed in floating point, are within the bounds; `total_steps` of an accepted
        /// run never saturates.
        #[test]
        fn validate_run_bounds_the_steps(turns_exp in -3.0f64..310.0, dt_exp in -300.0f64..-1.0) {
            let c = run(10f64.powf(turns_exp), 10f64.powf(dt_exp));
            let steps = c.turns * c.steps_per_turn();
            let time = c.turns * std::f64::consts::TAU / c.omega;
            match c.validate_run() {
                Ok(()) => {
                    prop_assert!(steps <= MAX_STEPS && time <= MAX_TIME);
                    prop_assert!(c.total_steps() <= MAX_STEPS as u64 + 1);
                }
                Err(_) => prop_assert!(
                    !(steps <= MAX_STEPS && time <= MAX_TIME) || c.validate().is_err()
                ),
            }
        }

        /// The particle budget refuses from the parameters alone, for lengths up to 1e300,
        /// and accepts just below it.
        #[test]
        fn the_particle_budget_is_checked_before_placing(length_exp in 0.7f64..300.0, max in 1u64..u64::MAX) {
            let c = RunConfig { length: 10f64.powf(length_exp), ..run(1.0, 0.005) };
            let expected = crate::init::estimated_count(&c);
            let r = crate::init::check_particle_budget(&c, max);
            prop_assert_eq!(r.is_ok(), expected <= max as f64);
            if let Err(e) = r {
                let named = format!("--max-particles {max}");
                prop_assert!(e.to_string().contains(&named), "{}", e);
            }
        }
    }
}
