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

pub mod long;
pub mod seeds;

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde::Serialize;
use sim::presets::{self, Preset};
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

/// Turns per run of the quick tier (the issue's floor; the paper's runs are longer).
pub const QUICK_TURNS: f64 = 300.0;

/// How far a band count may stray outside the paper's range and still agree.
pub const COUNT_TOLERANCE: usize = 2;

/// Columns × rows of the space-time pictures in the report (small enough to commit).
const PICTURE: (usize, usize) = (400, 128);

/// Runs of the long tier, at the paper's lengths: the coarsening runs A (8 -> 6 over 4,300
/// turns) and L (8 -> 6 over 1,600), the late segregators M and N, and W, whose segregated
/// start the paper sees mix. These are the quick tier's outcomes that 300 turns cannot show.
pub const LONG_RUNS: [&str; 5] = ["A", "L", "M", "N", "W"];

/// Runs the long tier also accepts with `--runs` (B coarsens 10 -> 6 over 5,800 turns, the
/// longest of the 128 × 16 drums, so it is left out unless asked for).
pub const LONG_OPTIONAL: [&str; 1] = ["B"];

/// Which runs the suite covers.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum Tier {
    /// The 128 × 16 runs A-H, L-N, V and W, [`QUICK_TURNS`] turns each.
    Quick,
    /// [`LONG_RUNS`] (and [`LONG_OPTIONAL`] on request) at the paper's lengths.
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
        Tier::Long if only.is_some() => LONG_RUNS.iter().chain(&LONG_OPTIONAL).map(find).collect(),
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
            let particles = sim::init::particle_count(&cfg) as u64;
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
    /// Wall-clock seconds of the simulation, summed over resumed segments.
    pub wall_seconds: f64,
    pub summary: BandSummary,
    /// First turn at which the tracker confirmed bands.
    pub onset_turn: Option<f64>,
    pub segregated: bool,
}

/// Analyses a finished run from its files, oldest first (one file, or the pieces of a run
/// that was stopped and continued, as [`crate::runner::segments`] lists them); writes its
/// space-time picture to `picture` when given.
pub fn analyse(files: &[PathBuf], picture: Option<&Path>) -> Result<RunAnalysis> {
    Ok(analyse_run(files, picture.map(|p| (p, PICTURE)))?.0)
}

/// [`analyse`] with the tracker's full report (count history, transitions for the merge
/// events) and a picture of the given columns × rows.
pub fn analyse_run(
    files: &[PathBuf],
    picture: Option<(&Path, (usize, usize))>,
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
    let (report, matrix) = track_stream(
        grid,
        (first_turn, last_turn),
        picture.map(|p| p.1),
        |push| {
            rec.stream_slices(&grid, push)?;
            Ok(())
        },
    )?;
    if let (Some((path, _)), Some(matrix)) = (picture, matrix) {
        let style = SpaceTimeStyle {
            axes: true,
            title: format!(
                "run {}: small-grain fraction, {}",
                rec.metadata().name,
                tools::chart::turn_span(matrix.from_turn, matrix.to_turn)
            ),
            ..SpaceTimeStyle::default()
        };
        let format = tools::chart::Format::of_path(path)?;
        tools::output::write_atomic(path, &matrix.draw(format, &style, &Marks::default())?)?;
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
    p.config.init == sim::params::InitialState::Segregated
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

/// One line of the report: the plan, and the analysis of what the run's files hold (complete
/// or stopped short).
#[derive(Clone, Debug)]
pub struct ReportRow {
    pub run: PlannedRun,
    pub state: RunState,
    pub analysis: Option<RunAnalysis>,
    /// The space-time picture, relative to the report.
    pub picture: Option<String>,
}

/// Settings the report states so a reader can rerun it.
#[derive(Clone, Debug)]
pub struct ReportContext {
    pub tier: Tier,
    pub command: String,
    pub data_dir: PathBuf,
    pub commit: Option<String>,
    /// Wall-clock seconds this invocation spent running simulations.
    pub suite_wall_seconds: Option<f64>,
    /// Speed the cost estimates assume [particle-steps per second per core].
    pub speed: f64,
}

/// The cost of a set of runs: particle-steps and hours on 2, 16 and 64 cores at `speed`
/// particle-steps per second per core, assuming runs are spread over the cores perfectly.
pub fn cost_table(runs: &[PlannedRun], speed: f64) -> String {
    let mut s = String::from(
        "| run | particles | turns | particle-steps | core-hours |\n|---|---|---|---|---|\n",
    );
    let mut total = 0.0;
    for r in runs {
        let ps = r.particle_steps();
        total += ps;
        let _ = writeln!(
            s,
            "| {} | {} | {} | {:.3e} | {:.1} |",
            r.spec.name,
            r.particles,
            turns_text(r.turns),
            ps,
            ps / speed / 3600.0
        );
    }
    let hours = total / speed / 3600.0;
    let _ = writeln!(
        s,
        "\nTotal {total:.3e} particle-steps = {hours:.1} core-hours at {speed:.2e} particle-steps/s \
         per core: {:.1} h on 2 cores, {:.2} h on 16, {:.2} h on 64.",
        hours / 2.0,
        hours / 16.0,
        hours / 64.0
    );
    s
}

/// The markdown of `docs/REPRODUCTION.md`.
pub fn report(ctx: &ReportContext, rows: &[ReportRow]) -> String {
    let mut s = String::new();
    let tier = ctx.tier.name();
    let _ = writeln!(s, "# Reproduction of Table I (tier {tier})\n");
    let _ = writeln!(
        s,
        "Written by `granrot-reproduce` from the run files in `{}`; do not edit by hand. \
         Rerun with:\n\n```sh\n{}\n```\n",
        ctx.data_dir.display(),
        ctx.command
    );
    if let Some(c) = &ctx.commit {
        let _ = writeln!(s, "Source: commit `{c}`.\n");
    }
    let done: Vec<&ReportRow> = rows.iter().filter(|r| r.analysis.is_some()).collect();
    let complete = rows
        .iter()
        .filter(|r| r.state == RunState::Complete)
        .count();
    let partial = done.len() - complete.min(done.len());
    let wall: f64 = done
        .iter()
        .map(|r| r.analysis.as_ref().map_or(0.0, |a| a.wall_seconds))
        .sum();
    // Particle-steps actually simulated: a partial run counts as far as it got.
    let psteps: f64 = done
        .iter()
        .map(|r| {
            let reached = r.analysis.as_ref().map_or(0.0, |a| a.last_turn);
            r.run.particle_steps() * (reached / r.run.turns).min(1.0)
        })
        .sum();
    let partial_text = if partial > 0 {
        format!(
            " ({partial} more stopped short of {} turns and reported as far as they got)",
            rows.first().map_or(0.0, |r| r.run.turns)
        )
    } else {
        String::new()
    };
    let _ = writeln!(
        s,
        "{} of {} runs complete{}; {:.3e} particle-steps; simulation wall time {:.2} h summed \
         over runs (runs may have shared the machine, so this is not elapsed time).\n",
        complete,
        rows.len(),
        partial_text,
        psteps,
        wall / 3600.0
    );
    // What the tier costs on a machine to itself, at the stated speed: the summed wall time
    // above mixes quiet and loaded hours.
    let tier_psteps: f64 = rows.iter().map(|r| r.run.particle_steps()).sum();
    let core_hours = tier_psteps / ctx.speed / 3600.0;
    let _ = writeln!(
        s,
        "The whole tier is {:.3e} particle-steps: at {:.2e} particle-steps/s per core \
         (`--speed`), {:.1} core-hours, i.e. {:.1} h on 2 cores running two runs at a time.\n",
        tier_psteps,
        ctx.speed,
        core_hours,
        core_hours / 2.0
    );
    if let Some(w) = ctx.suite_wall_seconds {
        let _ = writeln!(
            s,
            "The invocation that wrote this report spent {} (elapsed) running simulations.\n",
            hours_minutes(w)
        );
    }
    s += "## Free choices\n\n\
          The model and every Table I parameter are the paper's. The choices the paper leaves \
          open are ours: the FCC lattice filling rule (`sim/src/init.rs`; exact N for the \
          mixed runs, 3,340 for the segregated ones), initial velocities of speed 0.5 in \
          random directions, diameters uniform in [d − 0.2, d], the seed (given per run below), \
          and the band tracker's settings (`granrot-bands` defaults for the run's length).\n\n";
    s += "## Runs against Table I\n\n\
          | run | rule | N (paper) | turns (paper) | seed | wall | bands: paper | bands: granrot | onset turn | verdict |\n\
          |---|---|---|---|---|---|---|---|---|---|\n";
    for r in rows {
        let p = &r.run.preset;
        let paper_n = p.paper_n;
        match &r.analysis {
            Some(a) => {
                let _ = writeln!(
                    s,
                    "| {} | {} | {} ({}) | {} ({:.0}) | {} | {} | {} | {} | {} | {} |",
                    p.id,
                    Rule::of(p).text(),
                    a.particles,
                    paper_n,
                    if r.state == RunState::Complete {
                        turns_text(a.last_turn)
                    } else {
                        format!("{} of {}, stopped", turns_text(a.last_turn), r.run.turns)
                    },
                    p.config.turns,
                    a.seed,
                    hours_minutes(a.wall_seconds),
                    p.paper_bands,
                    a.summary.table,
                    a.onset_turn.map_or("-".into(), |t| format!("{t:.1}")),
                    Verdict::judge(p, a).text()
                );
            }
            None => {
                let _ = writeln!(
                    s,
                    "| {} | {} | {} ({}) | - ({:.0}) | {} | - | {} | not run ({}) | - | - |",
                    p.id,
                    Rule::of(p).text(),
                    r.run.particles,
                    paper_n,
                    p.config.turns,
                    r.run.seed,
                    p.paper_bands,
                    match r.state {
                        RunState::Resumable { .. } => "partial",
                        _ => "missing",
                    }
                );
            }
        }
    }
    s += "\nVerdict: bands agree when both end segregated with granrot's final count inside the \
          paper's first-to-last range widened by 2, or when neither has bands. The paper's runs \
          are longer than ours; a count above the paper's final one can still coarsen.\n\n";
    s += &rules_section(rows);
    if ctx.tier == Tier::Quick
        && let Ok(full) = plan(Tier::Full, None, 1, None, &ctx.data_dir)
    {
        let _ = writeln!(
            s,
            "## Tier full\n\nEvery run of Table I at the paper's length \
             (`granrot-reproduce --tier full`; not run here). Its cost at the speed assumed \
             here (`--speed`; see docs/PERFORMANCE.md for the measured figures). The wider \
             drums (J and K, D = 24; T, D = 32) cost 30-60% more per particle-step on one \
             core than the D = 16 ones, so at a 128 x 16 drum's speed these hours are a lower \
             bound:\n"
        );
        s += &cost_table(&full, ctx.speed);
        s.push('\n');
    }
    s += "## Space-time plots\n\n\
          Composition of each axial slice (vertical, length units) against turns (horizontal), \
          as in the paper's space-time figures: dark = pure small, light = pure big.\n\n";
    for r in rows {
        if let (Some(a), Some(pic)) = (&r.analysis, &r.picture) {
            let _ = writeln!(
                s,
                "**{}** ({}, {} turns, bands {}): ![run {} space-time]({})\n",
                r.run.preset.id,
                gammas(&r.run.preset),
                turns_text(a.last_turn),
                a.summary.table,
                r.run.preset.id,
                pic
            );
        }
    }
    s
}

/// The line that opens the report block `name`.
fn block_start(name: &str) -> String {
    format!("<!-- granrot-reproduce: {name} -->")
}

fn block_end(name: &str) -> String {
    format!("<!-- granrot-reproduce: end of {name} -->")
}

/// Where block `name` lies in `text` (start of its opening line to the end of its closing
/// line), if it is there.
fn block_span(text: &str, name: &str) -> Option<(usize, usize)> {
    let (start, end) = (block_start(name), block_end(name));
    let a = text.find(&start)?;
    let b = a + text[a..].find(&end)? + end.len();
    let b = if text[b..].starts_with('\n') {
        b + 1
    } else {
        b
    };
    Some((a, b))
}

/// `text` with block `name` set to `body` (wrapped in the block's marker comments): in place
/// when the block is there, else appended. The tiers and the seed study each own a block of
/// one report, so that writing one leaves the others as they were.
pub fn splice(text: &str, name: &str, body: &str) -> String {
    let block = format!(
        "{}\n{}\n{}\n",
        block_start(name),
        body.trim_end(),
        block_end(name)
    );
    match block_span(text, name) {
        Some((a, b)) => format!("{}{block}{}", &text[..a], &text[b..]),
        None if text.is_empty() => block,
        None if text.ends_with("\n\n") => format!("{text}{block}"),
        None if text.ends_with('\n') => format!("{text}\n{block}"),
        None => format!("{text}\n\n{block}"),
    }
}

/// The body of block `name` in `text`, if it is there.
pub fn block_body<'a>(text: &'a str, name: &str) -> Option<&'a str> {
    let (a, b) = block_span(text, name)?;
    let inner = &text[a + block_start(name).len()..b];
    let inner = inner.trim_end_matches('\n');
    Some(
        inner
            .strip_suffix(&block_end(name))
            .unwrap_or(inner)
            .trim_matches('\n'),
    )
}

/// `new` (a tier's report) with the blocks of the other parts ([`long::BLOCK`],
/// [`seeds::BLOCK`]) that `old` (the report it replaces) had, so that rewriting the quick
/// tier keeps the long tier's and the seed study's sections.
pub fn keep_blocks(old: &str, new: &str) -> String {
    let mut out = new.to_string();
    for name in [seeds::BLOCK, long::BLOCK] {
        if let Some(body) = block_body(old, name) {
            out = splice(&out, name, body);
        }
    }
    out
}

fn rules_section(rows: &[ReportRow]) -> String {
    let mut s = String::from("## The paper's friction rules\n\n");
    for rule in [
        Rule::WallFavoursBig,
        Rule::EqualWallsBigRougher,
        Rule::EqualWallsBigNotRougher,
        Rule::WallFavoursSmall,
    ] {
        let members: Vec<&ReportRow> = rows
            .iter()
            .filter(|r| Rule::of(&r.run.preset) == rule)
            .collect();
        if members.is_empty() {
            continue;
        }
        let _ = writeln!(s, "- **{}**:", rule.text());
        for r in members {
            let p = &r.run.preset;
            let start = if segregated_start(p) {
                ", segregated start"
            } else {
                ""
            };
            let line = match &r.analysis {
                Some(a) => {
                    let judgement = match (rule.predicts_bands(), a.segregated) {
                        (p, s) if p == s => "rule holds".to_string(),
                        // Bands take time: absence in a run shorter than the paper's is
                        // not evidence against the rule.
                        (true, false) => format!(
                            "not confirmed: no bands yet (the paper ran {:.0} turns)",
                            p.config.turns
                        ),
                        (false, true) if segregated_start(p) => format!(
                            "not confirmed: not mixed yet (the paper ran {:.0} turns)",
                            p.config.turns
                        ),
                        _ => "rule violated".to_string(),
                    };
                    format!(
                        "{} ({}{}): {} after {} turns: {}",
                        p.id,
                        gammas(p),
                        start,
                        if a.segregated {
                            format!("{} bands", a.summary.final_count)
                        } else {
                            "no bands".into()
                        },
                        turns_text(a.last_turn),
                        judgement
                    )
                }
                None => format!("{} ({}{}): not run", p.id, gammas(p), start),
            };
            let _ = writeln!(s, "  - {line}");
        }
    }
    s.push('\n');
    s
}

fn gammas(p: &Preset) -> String {
    let c = &p.config;
    format!(
        "γ_bb {} γ_ss {} γ_bw {} γ_sw {}, b = {}",
        c.gamma_bb, c.gamma_ss, c.gamma_bw, c.gamma_sw, c.big
    )
}

fn hours_minutes(seconds: f64) -> String {
    if seconds < 600.0 {
        return format!("{seconds:.0} s");
    }
    let m = (seconds / 60.0).round() as u64;
    format!("{}h{:02}", m / 60, m % 60)
}

/// Turns as a table shows them: whole turns for long runs, tenths for short ones.
fn turns_text(t: f64) -> String {
    if t >= 10.0 {
        format!("{t:.0}")
    } else {
        format!("{t:.1}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_band_column_parses() {
        assert_eq!(paper_counts("8->6"), Some((8, 6)));
        assert_eq!(paper_counts("2-6"), Some((2, 6)));
        assert_eq!(paper_counts("8"), Some((8, 8)));
        assert_eq!(paper_counts("-"), None);
    }

    #[test]
    fn rules_classify_table_one_as_the_paper_does() {
        let rule = |id: &str| Rule::of(&presets::find(id).unwrap());
        for id in ["A", "B", "C", "D", "L", "M"] {
            assert_eq!(rule(id), Rule::WallFavoursBig, "{id}");
        }
        for id in ["E", "N"] {
            assert_eq!(rule(id), Rule::EqualWallsBigRougher, "{id}");
        }
        assert_eq!(rule("W"), Rule::EqualWallsBigNotRougher);
        for id in ["F", "G", "H"] {
            assert_eq!(rule(id), Rule::WallFavoursSmall, "{id}");
        }
        // The paper's outcome column agrees with the rule for every quick-tier run.
        for id in QUICK_RUNS {
            let p = presets::find(id).unwrap();
            assert_eq!(
                paper_counts(&p.paper_bands).is_some(),
                Rule::of(&p).predicts_bands(),
                "{id}"
            );
        }
    }

    fn analysis(id: &str, bands: usize) -> RunAnalysis {
        RunAnalysis {
            id: id.into(),
            particles: 0,
            first_turn: 0.0,
            last_turn: 40.0,
            seed: 1,
            wall_seconds: 0.0,
            summary: BandSummary {
                initial: bands,
                final_count: bands,
                min: bands,
                max: bands,
                table: bands.to_string(),
                stable_from_turn: None,
                final_wavelength: None,
            },
            onset_turn: None,
            segregated: bands > 0,
        }
    }

    #[test]
    fn verdicts_follow_the_papers_outcome_column() {
        let judge = |id: &str, bands: usize| {
            Verdict::judge(&presets::find(id).unwrap(), &analysis(id, bands))
        };
        // A: 8 -> 6 in the paper; 4 to 10 agree.
        assert_eq!(judge("A", 8), Verdict::Agrees);
        assert_eq!(judge("A", 4), Verdict::Agrees);
        assert_eq!(judge("A", 10), Verdict::Agrees);
        assert_eq!(judge("A", 12), Verdict::CountDiffers);
        assert_eq!(judge("A", 2), Verdict::CountDiffers);
        assert_eq!(judge("A", 0), Verdict::NoBands);
        assert_eq!(judge("F", 0), Verdict::Agrees);
        assert_eq!(judge("F", 2), Verdict::SpuriousBands);
        // W starts segregated and the paper sees it mix.
        assert_eq!(judge("W", 2), Verdict::NotMixedYet);
        assert_eq!(judge("W", 0), Verdict::Agrees);
        assert_eq!(judge("V", 2), Verdict::Agrees);
    }

    #[test]
    fn blocks_are_replaced_in_place_and_kept_across_a_rewrite() {
        let one = splice(
            "# Report\n\ntext\n",
            long::BLOCK,
            "## Long\n\nA in progress\n",
        );
        assert!(
            one.starts_with("# Report\n\ntext\n\n<!-- granrot-reproduce: long tier -->\n## Long")
        );
        let two = splice(&one, seeds::BLOCK, "## Seeds");
        let three = splice(&two, long::BLOCK, "## Long\n\nA complete");
        assert!(!three.contains("in progress"), "{three}");
        assert_eq!(
            three.matches(&block_start(long::BLOCK)).count(),
            1,
            "{three}"
        );
        // The long block stays before the seed block it preceded.
        assert!(three.find("## Long").unwrap() < three.find("## Seeds").unwrap());
        assert_eq!(
            block_body(&three, long::BLOCK),
            Some("## Long\n\nA complete")
        );
        assert_eq!(block_body(&three, "other"), None);
        // A tier's report rewritten from scratch keeps both blocks.
        let rewritten = keep_blocks(&three, "# New report\n");
        assert!(rewritten.starts_with("# New report\n"));
        assert_eq!(block_body(&rewritten, seeds::BLOCK), Some("## Seeds"));
        assert_eq!(
            block_body(&rewritten, long::BLOCK),
            Some("## Long\n\nA complete")
        );
    }

    #[test]
    fn the_long_tier_is_five_runs_at_the_papers_lengths_and_b_on_request() {
        let dir = Path::new("/nonexistent");
        let runs = plan(Tier::Long, None, 1, None, dir).unwrap();
        let got: Vec<(String, f64)> = runs
            .iter()
            .map(|r| (r.preset.id.clone(), r.turns))
            .collect();
        let want = [
            ("A", 4300.0),
            ("L", 1600.0),
            ("M", 3500.0),
            ("N", 3800.0),
            ("W", 3900.0),
        ];
        assert_eq!(got, want.map(|(i, t)| (i.to_string(), t)));
        let b = plan(Tier::Long, None, 1, Some(&["B".to_string()]), dir).unwrap();
        assert_eq!(b[0].turns, 5800.0);
        assert!(plan(Tier::Long, None, 1, Some(&["C".to_string()]), dir).is_err());
    }

    #[test]
    fn plan_refuses_unknown_runs_and_bad_turns() {
        let dir = Path::new("/nonexistent");
        assert!(plan(Tier::Quick, Some(0.0), 1, None, dir).is_err());
        assert!(plan(Tier::Quick, None, 1, Some(&["T".to_string()]), dir).is_err());
        let ids = |v: &[PlannedRun]| v.iter().map(|r| r.preset.id.clone()).collect::<String>();
        let only: Vec<String> = ["W", "a", "F"].iter().map(|s| s.to_string()).collect();
        assert_eq!(
            ids(&plan(Tier::Quick, None, 1, Some(&only), dir).unwrap()),
            "WAF"
        );
        let runs = plan(Tier::Quick, Some(2.0), 7, Some(&["a".to_string()]), dir).unwrap();
        assert_eq!(runs.len(), 1);
        assert_eq!(runs[0].particles, 4664);
        assert_eq!(runs[0].spec.output, dir.join("A.mcap"));
        assert!(runs[0].spec.args.contains(&"7".to_string()));
        assert_eq!(plan(Tier::Full, None, 1, None, dir).unwrap().len(), 24);
    }
}
