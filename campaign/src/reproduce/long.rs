//! The long tier's part of `docs/REPRODUCTION.md`: the runs whose outcome the paper reports
//! only after thousands of turns (A and L coarsening 8 -> 6, M and N segregating late, W
//! mixing), at the paper's lengths, with the band count over time and every merge of bands.
//!
//! A long run takes hours and its files stay outside the repository, so each run's analysis
//! is also written as a small summary beside the report's pictures (`<ID>-bands.json`,
//! `<ID>-merges.json`, the space-time plot and the band-count chart): the section is
//! rendered from those summaries, and a later session without the `.mcap` files renders it
//! again from them. A run still going is shown as far as it got ("in progress: N of M
//! turns"), never with a verdict.

use std::fmt::Write as _;
use std::path::Path;

use serde::{Deserialize, Serialize};
use tools::chart::{self, Axis, Figures, Format, Legend, Plot, Series};
use tools::merges::{EventKind, EventParams, detect_events};
use tools::scene::Species;
use tools::tracking::TrackingReport;

use super::{PlannedRun, RunAnalysis, Verdict, gammas, turns_text};
use crate::error::{CampaignError, Result, io};

/// Columns × rows of a long run's space-time plot (about 5 turns per column at 4,300 turns).
pub const PICTURE: (usize, usize) = (800, 128);

/// Pixels of the band-count chart.
const CHART: (u32, u32) = (760, 300);

/// Name of the report block the long tier owns (see [`super::splice`]).
pub const BLOCK: &str = "long tier";

/// One event of the band pattern, as `granrot-merges` reports it (drift left out: it is not
/// a change of the pattern).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EventRow {
    /// merge, vanish, birth, formation or reorganisation.
    pub kind: String,
    pub turn: f64,
    /// Axial position of the band that vanished or appeared, small-particle diameters.
    pub position: Option<f64>,
    /// Species of that band: small or big.
    pub species: Option<String>,
    /// Track ids: the band that vanished or appeared (merge, vanish, birth, formation).
    pub bands: Vec<u32>,
    /// The neighbours that joined (merge), or the band split by a birth.
    pub joined: Vec<u32>,
    /// What they became.
    pub into: Vec<u32>,
}

/// A confirmed band count from `turn` on.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CountPoint {
    pub turn: f64,
    pub count: usize,
}

/// What a long run's files show, as far as they go (`<ID>-bands.json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LongSummary {
    pub id: String,
    pub seed: u64,
    pub particles: u64,
    /// Time step of the run (summaries written before runs could take another dt are at
    /// the paper's).
    #[serde(default = "paper_dt")]
    pub dt: f64,
    /// The paper's length, which the run must reach to be complete.
    pub planned_turns: f64,
    pub first_turn: f64,
    /// How far the files reach.
    pub last_turn: f64,
    pub complete: bool,
    /// Files the history is stored in (stopped pieces and the last one).
    pub pieces: usize,
    /// Simulation wall time summed over the pieces, seconds.
    pub wall_seconds: f64,
    /// Table I's band column ("8->6", "2", "-").
    pub paper_bands: String,
    /// The tracker's "initial -> final" over the history so far.
    pub bands: String,
    pub final_count: usize,
    /// First turn the tracker confirmed bands.
    pub onset_turn: Option<f64>,
    /// Turn from which the count did not change again.
    pub stable_from_turn: Option<f64>,
    /// Dominant wavelength at the last sample, small-particle diameters.
    pub final_wavelength: Option<f64>,
    /// Every confirmed count, from its turn on.
    pub counts: Vec<CountPoint>,
    /// The verdict against Table I; only for a complete run.
    pub verdict: Option<String>,
}

/// The paper's time step.
fn paper_dt() -> f64 {
    model::RunConfig::default().dt
}

/// The events of a run (`<ID>-merges.json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MergesFile {
    pub id: String,
    pub last_turn: f64,
    pub complete: bool,
    pub events: Vec<EventRow>,
}

/// Where a run's section comes from.
#[derive(Clone, Debug, PartialEq)]
pub enum Source {
    /// Analysed now from its run files.
    Files,
    /// Read back from the summaries an earlier invocation wrote (no run files here).
    Stored,
}

/// One run of the section.
#[derive(Clone, Debug)]
pub struct LongEntry {
    pub run: PlannedRun,
    /// None: never started (no files, no summary).
    pub result: Option<(LongSummary, MergesFile, Source)>,
    /// Space-time plot and band-count chart, relative to the report.
    pub pictures: Option<(String, String)>,
}

/// The summary and events of a run from its tracker report.
pub fn summarise(
    run: &PlannedRun,
    analysis: &RunAnalysis,
    report: &TrackingReport,
    complete: bool,
    pieces: usize,
) -> Result<(LongSummary, MergesFile)> {
    let events = detect_events(report, &EventParams::default())?
        .into_iter()
        .filter(|e| e.kind != EventKind::Drift)
        .map(|e| EventRow {
            kind: e.kind.name().to_string(),
            turn: e.turn,
            position: e.position,
            species: e.species.map(|s| match s {
                Species::Small => "small".to_string(),
                Species::Big => "big".to_string(),
            }),
            bands: e.bands,
            joined: e.joined,
            into: e.into,
        })
        .collect();
    let summary = LongSummary {
        id: run.preset.id.clone(),
        seed: analysis.seed,
        particles: analysis.particles,
        dt: analysis.dt,
        planned_turns: run.turns,
        first_turn: analysis.first_turn,
        last_turn: analysis.last_turn,
        complete,
        pieces,
        wall_seconds: analysis.wall_seconds,
        paper_bands: run.preset.paper_bands.clone(),
        bands: analysis.summary.table.clone(),
        final_count: analysis.summary.final_count,
        onset_turn: analysis.onset_turn,
        stable_from_turn: analysis.summary.stable_from_turn,
        final_wavelength: analysis.summary.final_wavelength,
        counts: report
            .counts
            .iter()
            .map(|c| CountPoint {
                turn: c.turn,
                count: c.count,
            })
            .collect(),
        verdict: complete.then(|| verdict_text(run, analysis)),
    };
    let merges = MergesFile {
        id: summary.id.clone(),
        last_turn: summary.last_turn,
        complete,
        events,
    };
    Ok((summary, merges))
}

/// The verdict of a complete run. At the paper's length "not yet" is no longer an answer: a
/// run without the paper's bands, or still segregated where the paper mixes, disagrees; an
/// agreeing count other than the paper's final one says so.
fn verdict_text(run: &PlannedRun, a: &RunAnalysis) -> String {
    let v = Verdict::judge(&run.preset, a);
    if run.turns < run.preset.config.turns {
        return v.text().to_string();
    }
    let paper_final = super::paper_counts(&run.preset.paper_bands).map(|c| c.1);
    match (v, paper_final) {
        (Verdict::NoBands, _) => "disagrees: no bands (paper: bands)".into(),
        (Verdict::NotMixedYet, _) => "disagrees: still segregated (paper: mixes)".into(),
        (Verdict::Agrees, Some(f)) if f != a.summary.final_count => format!(
            "agrees within the tolerance (final count {}, the paper's {f})",
            a.summary.final_count
        ),
        (v, _) => v.text().to_string(),
    }
}

/// The band count over time as a step chart in `format`, from the first to the last turn
/// reached, beside the paper's final count.
pub fn count_chart(s: &LongSummary, format: Format) -> Result<Vec<u8>> {
    let mut points = Vec::new();
    let mut current: Option<usize> = None;
    for c in &s.counts {
        if let Some(prev) = current {
            points.push((c.turn, prev as f64));
        }
        points.push((c.turn, c.count as f64));
        current = Some(c.count);
    }
    if let Some(last) = current {
        points.push((s.last_turn, last as f64));
    }
    let title = if s.complete {
        format!(
            "run {}: bands against turns ({} turns)",
            s.id,
            turns_text(s.last_turn)
        )
    } else {
        format!(
            "run {}: bands against turns (in progress: {} of {} turns)",
            s.id,
            turns_text(s.last_turn),
            turns_text(s.planned_turns)
        )
    };
    // The paper's final count as a dashed reference line, drawn over granrot's count
    // (thinner, in its gaps granrot's line shows) so that both stay visible where they
    // coincide.
    let (label, paper) = match super::paper_counts(&s.paper_bands) {
        Some((_, last)) => (format!("paper's final count ({last})"), last as f64),
        None => ("paper: no bands".to_string(), 0.0),
    };
    let plot = Plot {
        title,
        x: Axis::linear("time (turns)").range(s.first_turn, s.planned_turns.max(s.last_turn)),
        y: Axis::linear("bands").from_zero(),
        series: vec![
            Series::line("granrot", [30, 90, 200], 4).with(points),
            Series::line(label, [220, 60, 40], 2)
                .dashed()
                .with(vec![(s.first_turn, paper), (s.planned_turns, paper)]),
        ],
        legend: Legend::LowerRight,
        headroom: 0.15,
        ..Plot::default()
    };
    Ok(chart::draw(format, CHART, |root| {
        chart::draw_plot(root, &plot)
    })?)
}

/// Writes a run's summary, events and chart into `dir` as `<ID>-bands.json`,
/// `<ID>-merges.json` and `<ID>-bands.<ext>` (one per format of `figures`).
pub fn store(dir: &Path, s: &LongSummary, m: &MergesFile, figures: &Figures) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    tools::output::write_atomic(
        &dir.join(format!("{}-bands.json", s.id)),
        pretty(s)?.as_bytes(),
    )?;
    tools::output::write_atomic(
        &dir.join(format!("{}-merges.json", s.id)),
        pretty(m)?.as_bytes(),
    )?;
    figures.write(&dir.join(format!("{}-bands", s.id)), |f| count_chart(s, f))?;
    Ok(())
}

/// The summary and events an earlier invocation stored in `dir` for `run`; None when there
/// are none. A summary stored for a shorter target than `run`'s counts as in progress.
pub fn load_for(dir: &Path, run: &PlannedRun) -> Result<Option<(LongSummary, MergesFile)>> {
    let mut found = load(dir, &run.preset.id)?;
    if let Some((s, m)) = found.as_mut()
        && s.last_turn + 1e-3 < run.turns
    {
        s.complete = false;
        s.verdict = None;
        s.planned_turns = run.turns;
        m.complete = false;
    }
    Ok(found)
}

/// The summary and events an earlier invocation stored in `dir` for run `id`; None when
/// there are none.
pub fn load(dir: &Path, id: &str) -> Result<Option<(LongSummary, MergesFile)>> {
    let bands = dir.join(format!("{id}-bands.json"));
    let merges = dir.join(format!("{id}-merges.json"));
    if !bands.exists() || !merges.exists() {
        return Ok(None);
    }
    let read = |p: &Path| std::fs::read_to_string(p).map_err(io(p));
    let bad = |p: &Path, e: serde_json::Error| {
        CampaignError::Invalid(format!("{}: not a run summary: {e}", p.display()))
    };
    let s: LongSummary = serde_json::from_str(&read(&bands)?).map_err(|e| bad(&bands, e))?;
    let m: MergesFile = serde_json::from_str(&read(&merges)?).map_err(|e| bad(&merges, e))?;
    Ok(Some((s, m)))
}

/// Pretty JSON with a final newline.
pub(crate) fn pretty<T: Serialize>(v: &T) -> Result<String> {
    serde_json::to_string_pretty(v)
        .map(|s| s + "\n")
        .map_err(|e| CampaignError::Invalid(format!("cannot write JSON: {e}")))
}

/// How a run stands, in words: "complete (4300 turns)" or "in progress: 1234 of 4300 turns".
fn state_text(s: &LongSummary) -> String {
    if s.complete {
        format!("complete ({} turns)", turns_text(s.last_turn))
    } else {
        format!(
            "in progress: {} of {} turns",
            turns_text(s.last_turn),
            turns_text(s.planned_turns)
        )
    }
}

fn ids(v: &[u32]) -> String {
    v.iter()
        .map(|i| i.to_string())
        .collect::<Vec<_>>()
        .join(", ")
}

/// Settings the section states so a reader can rerun it.
#[derive(Clone, Debug)]
pub struct LongContext {
    pub command: String,
    pub data_dir: std::path::PathBuf,
    /// Where the summaries are kept (the report's picture folder for the tier).
    pub summary_dir: String,
    pub commit: Option<String>,
    /// Speed the cost assumes [particle-steps per second per one-thread job].
    pub speed: f64,
    /// The dt checks' markdown ([`super::dtcheck::DtCheck::markdown`], one after another), when
    /// there are any.
    pub dt_check: Option<String>,
}

/// Particle-steps of an entry at the dt its files record (the planned one before it starts).
fn entry_cost(e: &LongEntry) -> f64 {
    let planned = e.run.particle_steps();
    match &e.result {
        Some((r, _, _)) if r.dt > 0.0 => planned * e.run.preset.config.dt / r.dt,
        _ => planned,
    }
}

/// "dt 0.01 (the paper's: 0.005)" for a run at another step than the paper's, else "".
fn dt_note(dt: f64) -> String {
    let paper = paper_dt();
    if (dt - paper).abs() > 1e-12 {
        format!(
            " at dt = {dt}, {}x the paper's {paper} (the step the outcome ensembles of its kind \
             of scene allow is beside it in the table of all 24 runs, by the rule of \
             docs/ACCURACY.md; the dt checks at the end of the section compare first turns)",
            (dt / paper * 1000.0).round() / 1000.0
        )
    } else {
        String::new()
    }
}

/// The markdown of the long tier's section (without the block markers).
pub fn section(ctx: &LongContext, entries: &[LongEntry]) -> String {
    let mut s = String::new();
    let names: Vec<&str> = entries.iter().map(|e| e.run.preset.id.as_str()).collect();
    let _ = writeln!(
        s,
        "## Tier long: {} at the paper's lengths\n",
        names.join(", ")
    );
    let _ = writeln!(
        s,
        "Written by `granrot-reproduce` from the run files in `{}` and the summaries in `{}` \
         (kept in the repository so that the section survives the run files); do not edit \
         by hand. Rerun with:\n\n```sh\n{}\n```\n",
        ctx.data_dir.display(),
        ctx.summary_dir,
        ctx.command
    );
    if let Some(c) = &ctx.commit {
        let _ = writeln!(s, "Source: commit `{c}`.\n");
    }
    let complete = entries
        .iter()
        .filter(|e| e.result.as_ref().is_some_and(|r| r.0.complete))
        .count();
    let total: f64 = entries.iter().map(entry_cost).sum();
    let core_hours = total / ctx.speed / 3600.0;
    let _ = writeln!(
        s,
        "{complete} of {} runs complete. The tier is {total:.3e} particle-steps: {core_hours:.1} \
         core-hours at {:.2e} particle-steps/s per one-thread job (`--speed`), {:.1} h with two \
         jobs on 2 cores if the runs pack perfectly (the longest run alone takes {:.1} h). \
         Runs still going are shown as far as their files reach, marked \"in progress\", \
         without a verdict.\n",
        entries.len(),
        ctx.speed,
        core_hours / 2.0,
        entries.iter().map(entry_cost).fold(0.0, f64::max) / ctx.speed / 3600.0
    );
    let mut table = cmdline::Table::plain([
        "run",
        "state",
        "N",
        "seed",
        "dt",
        "bands: paper",
        "bands: granrot",
        "final count (paper's)",
        "onset turn",
        "merges",
        "verdict",
    ]);
    for e in entries {
        let p = &e.run.preset;
        let paper_final = super::paper_counts(&p.paper_bands).map_or(0, |c| c.1);
        match &e.result {
            Some((r, m, _)) => {
                let merges = m.events.iter().filter(|e| e.kind == "merge").count();
                table.row([
                    p.id.to_string(),
                    state_text(r),
                    r.particles.to_string(),
                    r.seed.to_string(),
                    r.dt.to_string(),
                    p.paper_bands.to_string(),
                    format!("{}{}", r.bands, if r.complete { "" } else { " so far" }),
                    format!("{} ({paper_final})", r.final_count),
                    r.onset_turn.map_or("-".into(), |t| format!("{t:.1}")),
                    merges.to_string(),
                    r.verdict
                        .clone()
                        .unwrap_or_else(|| "none yet (in progress)".into()),
                ]);
            }
            None => {
                table.row([
                    p.id.to_string(),
                    format!("not started (0 of {} turns)", turns_text(e.run.turns)),
                    e.run.particles.to_string(),
                    e.run.seed.to_string(),
                    e.run.preset.config.dt.to_string(),
                    p.paper_bands.to_string(),
                    "-".into(),
                    format!("- ({paper_final})"),
                    "-".into(),
                    "-".into(),
                    "-".into(),
                ]);
            }
        }
    }
    s += &table.markdown();
    s += "\nVerdict (complete runs only), as for the quick tier: bands agree when both end \
          segregated with granrot's final count inside the paper's first-to-last range widened \
          by 2, or when neither has bands. \"merges\" counts the merges `granrot-merges` finds \
          (a band vanishes and its two neighbours join).\n\n";
    for e in entries {
        let p = &e.run.preset;
        let _ = writeln!(
            s,
            "### {} ({}, paper: {} turns, bands {})\n",
            p.id,
            gammas(p),
            turns_text(p.config.turns),
            p.paper_bands
        );
        let Some((r, m, source)) = &e.result else {
            s += "Not started: no run files and no stored summary.\n\n";
            continue;
        };
        let from = match source {
            Source::Files => format!(
                "from {} file{}",
                r.pieces,
                if r.pieces == 1 {
                    ""
                } else {
                    "s (a run stopped and continued)"
                }
            ),
            Source::Stored => "from the stored summary (the run files are not here)".into(),
        };
        let _ = writeln!(
            s,
            "**{}**, {from}{}; simulation wall time {}. Bands{}{}: {}; final count {} (paper \
             {}); onset turn {}; count stable from turn {}; final wavelength {}.\n",
            if r.complete {
                format!("Complete: {} turns", turns_text(r.last_turn))
            } else {
                format!(
                    "In progress: {} of {} turns",
                    turns_text(r.last_turn),
                    turns_text(r.planned_turns)
                )
            },
            dt_note(r.dt),
            super::hours_minutes(r.wall_seconds),
            if r.complete { "" } else { " so far" },
            if r.complete {
                ""
            } else {
                " (not a result yet)"
            },
            r.bands,
            r.final_count,
            p.paper_bands,
            r.onset_turn.map_or("-".into(), |t| format!("{t:.1}")),
            r.stable_from_turn.map_or("-".into(), |t| format!("{t:.1}")),
            r.final_wavelength.map_or("-".into(), |w| format!("{w:.1}")),
        );
        if let Some(v) = &r.verdict {
            let _ = writeln!(s, "Verdict: {v}.\n");
        }
        if let Some((st, chart)) = &e.pictures {
            let _ = writeln!(
                s,
                "![run {} space-time, turns {}-{}]({st})\n\n![run {} band count]({chart})\n",
                p.id,
                turns_text(r.first_turn),
                turns_text(r.last_turn),
                p.id
            );
        }
        let merges: Vec<&EventRow> = m.events.iter().filter(|e| e.kind == "merge").collect();
        if merges.is_empty() {
            let _ = writeln!(
                s,
                "Merges: none found{}.\n",
                if r.complete { "" } else { " so far" }
            );
        } else {
            s += "Merges (`granrot-merges`: turn of the first window showing it, centre of the \
                  band that vanished, track ids):\n\n";
            let mut table = cmdline::Table::plain([
                "turn",
                "position",
                "vanished band",
                "neighbours joined",
                "into",
            ]);
            for e in merges {
                table.row([
                    format!("{:.1}", e.turn),
                    e.position.map_or("-".into(), |y| format!("{y:.1}")),
                    format!("{} {}", ids(&e.bands), e.species.as_deref().unwrap_or("")),
                    ids(&e.joined),
                    ids(&e.into),
                ]);
            }
            s += &table.markdown();
            s.push('\n');
        }
        let mut others: Vec<String> = Vec::new();
        for kind in ["vanish", "birth", "formation", "reorganisation"] {
            let turns: Vec<String> = m
                .events
                .iter()
                .filter(|e| e.kind == kind)
                .map(|e| format!("{:.1}", e.turn))
                .collect();
            if !turns.is_empty() {
                let shown = if turns.len() > 12 {
                    format!("{}, ...", turns[..12].join(", "))
                } else {
                    turns.join(", ")
                };
                others.push(format!("{} {kind} (turns {shown})", turns.len()));
            }
        }
        if !others.is_empty() {
            let _ = writeln!(s, "Other pattern events: {}.\n", others.join("; "));
        }
    }
    if let Some(check) = &ctx.dt_check {
        s += check;
    }
    s
}

#[cfg(test)]
mod tests;
