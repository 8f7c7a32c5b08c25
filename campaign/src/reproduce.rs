//! The Table I reproduction suite: runs a tier of the paper's presets, analyses every file
//! with the band tracker, and writes `docs/REPRODUCTION.md` beside the paper's entries.
//!
//! The model is the paper's (Rapaport, Phys. Rev. E 65, 061306, 2002); nothing here tunes
//! it. What is judged is the paper's outcome column of Table I and the friction rules of
//! its Sec. IV, restated in [`Rule`]:
//!
//! - γ_bw > γ_sw: bands form whatever γ_bb and γ_ss are (runs A-D, L, M);
//! - γ_bw = γ_sw: bands form only if γ_bb > γ_ss (E, N form; W, all equal, mixes);
//! - γ_bw < γ_sw: no bands (F, G, H);
//! - a segregated start keeps its band with A's coefficients (V) and mixes with identical
//!   coefficients (W).
//!
//! A run is judged segregated when the tracker ends with bands; its count is compared with
//! the paper's range (the count the paper saw first and last, widened by the tolerance of
//! [`COUNT_TOLERANCE`]), because a run shorter than the paper's has had less time to
//! coarsen. The tier quick runs the 128 × 16 drums, which the paper ran for 500-11,100
//! turns, for [`QUICK_TURNS`] turns each unless told otherwise.

pub mod cluster;
pub mod dtcheck;
pub mod long;
pub mod overview;
mod report;
pub mod seeds;
pub mod step;

pub use report::{
    ReportContext, ReportRow, block_body, cost_table, keep_blocks, report, splice, splice_top,
};
use report::{gammas, hours_minutes, turns_text};

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use model::presets::{self, Preset};
use serde::Serialize;
use tools::chart::Figures;
use tools::recording::Recording;
use tools::scene::AxialGrid;
use tools::spacetime::{
    Marks, SpaceTimeAccumulator, SpaceTimeConfig, SpaceTimeMatrix, SpaceTimeStyle,
};
use tools::tracking::{BandSummary, BandTracker, TrackingReport};

use crate::error::{CampaignError, Result};
use crate::runner::{RunSpec, RunState};

/// Runs of the quick tier: every 128 × 16 drum of Table I with mixed or segregated start
/// that tests a friction rule (P and Q, the denser fills, and the capped ones are left to
/// the full tier).
pub const QUICK_RUNS: [&str; 13] = [
    "A", "B", "C", "D", "E", "F", "G", "H", "L", "M", "N", "V", "W",
];

/// Turns per run of the quick tier (the floor; the paper's runs are longer).
pub const QUICK_TURNS: f64 = 300.0;

/// How far a band count may stray outside the paper's range and still agree.
pub const COUNT_TOLERANCE: usize = 2;

/// Columns × rows of the space-time pictures of the quick and full tiers, the seed study
/// and the dt check (small enough to commit).
pub const QUICK_PICTURE: (usize, usize) = (400, 128);

/// Runs of the long tier, at the paper's lengths: the coarsening runs A (8 -> 6 over 4,300
/// turns) and L (8 -> 6 over 1,600), the late segregators M and N, and W, whose segregated
/// start the paper sees mix. These are the quick tier's outcomes that 300 turns cannot show.
/// With `--runs`, the long tier takes any run of Table I at its paper length (B coarsens
/// 10 -> 6 over 5,800 turns, the wide drums cost days), each named run's summary kept as
/// theirs are.
pub const LONG_RUNS: [&str; 5] = ["A", "L", "M", "N", "W"];

/// Which runs the suite covers.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum Tier {
    /// The 128 × 16 runs A-H, L-N, V and W, [`QUICK_TURNS`] turns each.
    Quick,
    /// [`LONG_RUNS`] at the paper's lengths (any other run of Table I when named).
    Long,
    /// Every run of Table I at the paper's length.
    Full,
}

impl Tier {
    pub fn name(self) -> &'static str {
        match self {
            Tier::Quick => "quick",
            Tier::Long => "long",
            Tier::Full => "full",
        }
    }
}

/// One run of a tier.
#[derive(Clone, Debug)]
pub struct PlannedRun {
    pub preset: Preset,
    pub turns: f64,
    pub seed: u64,
    /// Particles our filling rule gives.
    pub particles: u64,
    pub spec: RunSpec,
}

impl PlannedRun {
    /// Particle-steps the run costs.
    pub fn particle_steps(&self) -> f64 {
        self.particles as f64 * self.turns * self.preset.config.steps_per_turn()
    }
}

/// The runs of `tier` into `dir`, `turns` overriding the tier's length when given, and
/// `only` restricting them to some preset ids, in that order.
pub fn plan(
    tier: Tier,
    turns: Option<f64>,
    seed: u64,
    only: Option<&[String]>,
    dir: &Path,
) -> Result<Vec<PlannedRun>> {
    if let Some(t) = turns
        && !(t.is_finite() && t > 0.0)
    {
        return Err(CampaignError::Invalid(format!(
            "--turns must be a positive number of turns, got {t}"
        )));
    }
    let find = |id: &&str| presets::find(id).expect("tier ids are Table I ids");
    let mut runs: Vec<Preset> = match tier {
        Tier::Quick => QUICK_RUNS.iter().map(find).collect(),
        // The optional runs are in the tier only when named.
        Tier::Long if only.is_some() => presets::all(),
        Tier::Long => LONG_RUNS.iter().map(find).collect(),
        Tier::Full => presets::all(),
    };
    if let Some(only) = only {
        for id in only {
            if !runs.iter().any(|p| p.id.eq_ignore_ascii_case(id)) {
                let ids: Vec<&str> = runs.iter().map(|p| p.id.as_str()).collect();
                return Err(CampaignError::Invalid(format!(
                    "run {id:?} is not in this tier (it has {})",
                    ids.join(", ")
                )));
            }
        }
        // In the order asked for, so that a user can run the most telling runs first.
        runs = only
            .iter()
            .filter_map(|id| runs.iter().find(|p| p.id.eq_ignore_ascii_case(id)).cloned())
            .collect();
        runs.dedup_by(|a, b| a.id == b.id);
    }
    Ok(runs
        .into_iter()
        .map(|preset| {
            let turns = turns.unwrap_or(match tier {
                Tier::Quick => QUICK_TURNS,
                Tier::Long | Tier::Full => preset.config.turns,
            });
            let mut cfg = preset.config.clone();
            cfg.seed = seed;
            let particles = model::particle_count(&cfg) as u64;
            let spec = RunSpec {
                name: preset.id.clone(),
                output: dir.join(format!("{}.mcap", preset.id)),
                args: vec![
                    "--preset".into(),
                    preset.id.clone(),
                    "--turns".into(),
                    format!("{turns}"),
                    "--seed".into(),
                    format!("{seed}"),
                ],
                turns,
            };
            PlannedRun {
                preset,
                turns,
                seed,
                particles,
                spec,
            }
        })
        .collect())
}

/// Runs `runs` at time step `dt` instead of the paper's (`granrot-sim --dt`); their cost
/// follows. The reports state each run's dt as its files record it.
pub fn set_dt(runs: &mut [PlannedRun], dt: f64) -> Result<()> {
    if !(dt.is_finite() && dt > 0.0) {
        return Err(CampaignError::Invalid(format!(
            "--dt must be a positive time step, got {dt}"
        )));
    }
    for r in runs {
        r.preset.config.dt = dt;
        r.spec.args.extend(["--dt".to_string(), format!("{dt}")]);
    }
    Ok(())
}

/// Runs each of `runs` at the step of its kind of scene by the outcome ensembles under
/// `ensembles` (docs/accuracy-outcomes; [`step::kind_step`]), and gives each run's step with
/// its reason. Refused when `ensembles` holds no ensemble at all (A's `summary.json`), which
/// is a wrong folder rather than a verdict.
pub fn set_kind_dt(runs: &mut [PlannedRun], ensembles: &Path) -> Result<Vec<step::KindStep>> {
    if !ensembles.join("summary.json").is_file() {
        return Err(CampaignError::Invalid(format!(
            "--dt kind reads the outcome ensembles of docs/ACCURACY.md, and {} holds none \
             (no summary.json): run from the repository, or give --ensembles DIR",
            ensembles.display()
        )));
    }
    let mut out = Vec::with_capacity(runs.len());
    for r in runs.iter_mut() {
        let k = step::kind_step(&r.preset, ensembles);
        set_dt(std::slice::from_mut(r), k.dt)?;
        out.push(k);
    }
    Ok(out)
}

/// The paper's friction rule a run tests.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum Rule {
    /// γ_bw > γ_sw: bands whatever the particle-particle coefficients.
    WallFavoursBig,
    /// γ_bw = γ_sw and γ_bb > γ_ss: bands.
    EqualWallsBigRougher,
    /// γ_bw = γ_sw and γ_bb ≤ γ_ss: no bands (W, identical coefficients, mixes).
    EqualWallsBigNotRougher,
    /// γ_bw < γ_sw: no bands.
    WallFavoursSmall,
}

impl Rule {
    pub fn of(p: &Preset) -> Rule {
        let c = &p.config;
        if c.gamma_bw > c.gamma_sw {
            Rule::WallFavoursBig
        } else if c.gamma_bw < c.gamma_sw {
            Rule::WallFavoursSmall
        } else if c.gamma_bb > c.gamma_ss {
            Rule::EqualWallsBigRougher
        } else {
            Rule::EqualWallsBigNotRougher
        }
    }

    /// Whether the rule says bands form (or, from a segregated start, persist).
    pub fn predicts_bands(self) -> bool {
        matches!(self, Rule::WallFavoursBig | Rule::EqualWallsBigRougher)
    }

    pub fn text(self) -> &'static str {
        match self {
            Rule::WallFavoursBig => "γ_bw > γ_sw: bands whatever γ_bb, γ_ss",
            Rule::EqualWallsBigRougher => "γ_bw = γ_sw, γ_bb > γ_ss: bands",
            Rule::EqualWallsBigNotRougher => "γ_bw = γ_sw, γ_bb ≤ γ_ss: no bands",
            Rule::WallFavoursSmall => "γ_bw < γ_sw: no bands",
        }
    }
}

/// The paper's band column parsed: `None` for "-", else (first, last) counts.
pub fn paper_counts(bands: &str) -> Option<(usize, usize)> {
    let nums: Vec<usize> = bands
        .split(|c: char| !c.is_ascii_digit())
        .filter_map(|s| s.parse().ok())
        .collect();
    match nums.as_slice() {
        [] => None,
        [n] => Some((*n, *n)),
        [a, .., b] => Some((*a, *b)),
    }
}

/// What the band tracker found in one run file.
#[derive(Clone, Debug, Serialize)]
pub struct RunAnalysis {
    pub id: String,
    pub particles: u64,
    pub first_turn: f64,
    pub last_turn: f64,
    pub seed: u64,
    /// Time step the run was simulated at (the paper's 0.005 unless `--dt` said otherwise).
    pub dt: f64,
    /// Wall-clock seconds of the simulation, summed over resumed segments.
    pub wall_seconds: f64,
    pub summary: BandSummary,
    /// First turn at which the tracker confirmed bands.
    pub onset_turn: Option<f64>,
    pub segregated: bool,
}

/// A run's space-time picture: where (a path without extension), in which formats, and how
/// many columns × rows.
#[derive(Clone, Copy, Debug)]
pub struct Picture<'a> {
    pub stem: &'a Path,
    pub figures: &'a Figures,
    pub size: (usize, usize),
}

impl<'a> Picture<'a> {
    /// The quick tier's size ([`QUICK_PICTURE`]).
    pub fn quick(stem: &'a Path, figures: &'a Figures) -> Picture<'a> {
        Picture {
            stem,
            figures,
            size: QUICK_PICTURE,
        }
    }
}

/// Analyses a finished run from its files, oldest first (one file, or the pieces of a run
/// that was stopped and continued, as [`crate::runner::segments`] lists them); writes its
/// space-time picture when given.
pub fn analyse(files: &[PathBuf], picture: Option<Picture>) -> Result<RunAnalysis> {
    Ok(analyse_run(files, picture)?.0)
}

/// [`analyse`] with the tracker's full report (count history, transitions for the merge
/// events).
pub fn analyse_run(
    files: &[PathBuf],
    picture: Option<Picture>,
) -> Result<(RunAnalysis, TrackingReport)> {
    analyse_until(files, f64::INFINITY, picture)
}

/// [`analyse_run`] over the turns up to `until` only (the band tracker's settings are those
/// for that shorter span, as `granrot-bands` on a file of that length would choose).
pub fn analyse_until(
    files: &[PathBuf],
    until: f64,
    picture: Option<Picture>,
) -> Result<(RunAnalysis, TrackingReport)> {
    let Some(first) = files.first() else {
        return Err(CampaignError::Invalid("no run file to analyse".into()));
    };
    // The pieces are checked to chain and read as one history (schemas::chain).
    let rec = Recording::open_run(files, true)?;
    let grid = rec.slice_grid()?.ok_or_else(|| {
        CampaignError::Invalid(format!("{} has no slice snapshots", first.display()))
    })?;
    let (first_turn, last_turn) = rec
        .turn_span()
        .ok_or_else(|| CampaignError::Invalid(format!("{} has no messages", first.display())))?;
    let last_turn = last_turn.min(until);
    let (report, matrix) = track_stream(
        grid,
        (first_turn, last_turn),
        picture.map(|p| p.size),
        |push| {
            rec.stream_slices(
                &grid,
                |turn, c| {
                    if turn <= until { push(turn, c) } else { Ok(()) }
                },
            )?;
            Ok(())
        },
    )?;
    if let (Some(picture), Some(matrix)) = (picture, matrix) {
        let style = SpaceTimeStyle {
            axes: true,
            title: format!(
                "run {}: small-grain fraction, {}",
                rec.metadata().name,
                tools::chart::turn_span(matrix.from_turn, matrix.to_turn)
            ),
            ..SpaceTimeStyle::default()
        };
        picture
            .figures
            .write(picture.stem, |f| matrix.draw(f, &style, &Marks::default()))?;
    }
    let mut wall = 0.0;
    for piece in rec.chain().pieces() {
        wall += wall_seconds(piece.reader())?;
    }
    let meta = rec.metadata();
    let mut analysis = analysis_of(
        &report,
        meta.name.clone(),
        rec.particles()?.species.len() as u64,
        meta.seed,
        wall,
    );
    analysis.dt = meta.dt;
    // The files' span (a run's last diagnostics may come after its last slice snapshot).
    (analysis.first_turn, analysis.last_turn) = (first_turn, last_turn);
    Ok((analysis, report))
}

/// Tracks bands over a slice history spanning `span` (first and last turn) that `feed`
/// pushes snapshot by snapshot, with the band tracker's defaults for that span (as
/// `granrot-bands` with no options); accumulates the space-time matrix of `picture` columns ×
/// rows alongside when asked.
pub fn track_stream(
    grid: AxialGrid,
    span: (f64, f64),
    picture: Option<(usize, usize)>,
    feed: impl FnOnce(&mut dyn FnMut(f64, &[f64]) -> tools::Result<()>) -> Result<()>,
) -> Result<(TrackingReport, Option<SpaceTimeMatrix>)> {
    let (first_turn, last_turn) = span;
    let params = tools::cli::TrackerArgs::default().params(last_turn - first_turn);
    let mut tracker = BandTracker::new(params, grid)?;
    let mut picture_acc = match picture {
        Some((columns, rows)) => Some(SpaceTimeAccumulator::new(
            SpaceTimeConfig {
                columns,
                rows,
                ..SpaceTimeConfig::new(first_turn, last_turn.max(first_turn + 1.0))
            },
            grid,
        )?),
        None => None,
    };
    feed(&mut |turn, c| {
        tracker.push(turn, c)?;
        if let Some(acc) = picture_acc.as_mut() {
            acc.push(turn, c)?;
        }
        Ok(())
    })?;
    let report = tracker.finish()?;
    Ok((report, picture_acc.map(|acc| acc.finish())))
}

/// The Table I view of a tracking report.
pub fn analysis_of(
    report: &TrackingReport,
    id: String,
    particles: u64,
    seed: u64,
    wall_seconds: f64,
) -> RunAnalysis {
    let summary = report.summary();
    let onset_turn = report.counts.iter().find(|c| c.count > 0).map(|c| c.turn);
    RunAnalysis {
        id,
        particles,
        first_turn: report.first_turn,
        last_turn: report.last_turn,
        seed,
        dt: model::RunConfig::default().dt,
        wall_seconds,
        segregated: summary.final_count > 0,
        summary,
        onset_turn,
    }
}

/// Wall time of one run file from its diagnostics (the last reading; a file's clock
/// starts with the process that wrote it).
fn wall_seconds(reader: &schemas::RunReader) -> Result<f64> {
    let mut last = 0.0;
    for d in reader.diagnostics() {
        last = d?.wall_seconds;
    }
    Ok(last)
}

/// Agreement of one run with the paper.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub enum Verdict {
    /// Same outcome, count (if any) within the paper's range ± tolerance.
    Agrees,
    /// Bands in both, count outside the paper's range ± tolerance.
    CountDiffers,
    /// The paper has bands, granrot none within the turns simulated.
    NoBands,
    /// The paper has none, granrot has bands.
    SpuriousBands,
    /// A segregated start the paper sees mix is still segregated (in a shorter run).
    NotMixedYet,
}

fn segregated_start(p: &Preset) -> bool {
    p.config.init == model::InitialState::Segregated
}

impl Verdict {
    pub fn judge(preset: &Preset, a: &RunAnalysis) -> Verdict {
        match (paper_counts(&preset.paper_bands), a.segregated) {
            (None, false) => Verdict::Agrees,
            (None, true) if segregated_start(preset) => Verdict::NotMixedYet,
            (None, true) => Verdict::SpuriousBands,
            (Some(_), false) => Verdict::NoBands,
            (Some((first, last)), true) => {
                let (lo, hi) = (first.min(last), first.max(last));
                let n = a.summary.final_count;
                if n + COUNT_TOLERANCE >= lo && n <= hi + COUNT_TOLERANCE {
                    Verdict::Agrees
                } else {
                    Verdict::CountDiffers
                }
            }
        }
    }

    pub fn text(&self) -> &'static str {
        match self {
            Verdict::Agrees => "agrees",
            Verdict::CountDiffers => "count differs",
            Verdict::NoBands => "no bands yet (paper: bands, in a longer run)",
            Verdict::SpuriousBands => "bands (paper: none)",
            Verdict::NotMixedYet => "not mixed yet (paper: mixes, in a longer run)",
        }
    }
}

#[cfg(test)]
mod tests;
