//! Collecting a sweep: the band analysis of every finished run in one table (CSV/JSON) and
//! phase-diagram plots (PNG or SVG) over two chosen parameters, with the outcomes of the paper's
//! Table I marked where a run has the parameters of a Table I run.
//!
//! Per run, the slice history (relative small-particle concentration per axial slice, the
//! paper's Sec. IV measure) of all its pieces ([`crate::runner::segments`]: a continued run
//! is several files, each cut where the next one starts) is streamed through
//! `tools::tracking::BandTracker` with its default parameters, the same analysis as
//! `granrot-bands`, up to the sweep's `turns` (a run made for a longer sweep counts up to
//! there). From its report: segregated = bands at the end; initial -> final band
//! counts (Table I style, `BandSummary`); onset = the turn of the first confirmed band
//! pattern; the dominant wavelength at the last sample (`tools::wavelength`).
//!
//! A run matches a Table I run when every parameter of the model (D, ρ, b, Ω, ends, initial
//! state, the four γ_s, γ_n, g, κ, spread, dt) agrees; the seed, the number of turns and
//! the drum length are not compared (a sweep usually runs a shorter drum for fewer turns),
//! and the table says when the length differs.

use crate::error::{CampaignError, Result};
use crate::runner::{self, RunState};
use crate::sweep::{Plan, Point, describe, value_text, write_atomic};
use model::RunConfig;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use tools::chart::plotters::prelude::*;
use tools::chart::plotters::style::text_anchor::{HPos, VPos};
use tools::chart::{self, Axis, Format};
use tools::raster::Rgb;
use tools::recording::Recording;
use tools::tracking::{BandTracker, TrackerParams};

/// One line of the collected table.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Row {
    pub index: usize,
    pub run: String,
    pub grid_point: usize,
    pub seed: u64,
    /// The varied parameters, as text.
    pub values: BTreeMap<String, String>,
    /// complete / resumable / missing.
    pub state: String,
    /// Turns analysed (the end of the history).
    pub last_turn: Option<f64>,
    pub segregated: Option<bool>,
    pub initial_bands: Option<usize>,
    pub final_bands: Option<usize>,
    /// Table I style: "4 -> 2", "2", "-".
    pub bands: Option<String>,
    pub onset_turn: Option<f64>,
    pub wavelength: Option<f64>,
    /// The Table I run with these parameters, its band outcome and its length.
    pub table1: Option<String>,
    pub table1_bands: Option<String>,
    pub table1_length: Option<f64>,
}

/// The physics that must agree for a run to match a Table I run.
fn physics_key(c: &RunConfig) -> RunConfig {
    RunConfig {
        name: String::new(),
        length: 0.0,
        turns: 0.0,
        seed: 0,
        threads: 0,
        record: Default::default(),
        skin: 0.0,
        arithmetic: Default::default(),
        max_overlap: 0.0,
        ..c.clone()
    }
}

/// The Table I run with the physics of `cfg`, if any.
pub fn table1_match(cfg: &RunConfig) -> Option<model::presets::Preset> {
    let key = physics_key(cfg);
    model::presets::all()
        .into_iter()
        .find(|p| physics_key(&p.config) == key)
}

/// The band analysis of one complete run, over all its pieces.
fn analyse(plan: &Plan, p: &Point) -> Result<Row> {
    let spec = plan.spec(p);
    let st = runner::state(&spec);
    let mut row = Row {
        index: p.index,
        run: p.name.clone(),
        grid_point: p.grid_point,
        seed: p.seed,
        values: p
            .values
            .iter()
            .map(|(k, v)| (k.clone(), value_text(v)))
            .collect(),
        state: crate::sweep::state_word(&st).into(),
        last_turn: None,
        segregated: None,
        initial_bands: None,
        final_bands: None,
        bands: None,
        onset_turn: None,
        wavelength: None,
        table1: None,
        table1_bands: None,
        table1_length: None,
    };
    if let Some(t) = table1_match(&p.config) {
        row.table1 = Some(t.id.clone());
        row.table1_bands = Some(t.paper_bands.clone());
        row.table1_length = Some(t.config.length);
    }
    if st != RunState::Complete {
        return Ok(row);
    }
    let files = runner::segments(&spec);
    // The pieces are checked to chain and read as one history (schemas::chain).
    let rec = Recording::open_run(&files, true)?;
    let grid = rec.slice_grid()?.ok_or_else(|| {
        CampaignError::Invalid(format!("{} has no slice snapshots", files[0].display()))
    })?;
    let mut tracker = BandTracker::new(TrackerParams::default(), grid)?;
    // The last step is the rounded turns x steps per turn: up to half a step either side.
    let end = p.turns + 0.5 / p.config.steps_per_turn() + 1e-9;
    rec.stream_slices(&grid, |turn, c| {
        // Runs may be longer than the sweep asks (it was shortened after they ran).
        if turn <= end {
            tracker.push(turn, c)?;
        }
        Ok(())
    })?;
    let report = tracker.finish()?;
    let s = report.summary();
    row.last_turn = Some(report.last_turn);
    row.segregated = Some(s.final_count > 0);
    row.initial_bands = Some(s.initial);
    row.final_bands = Some(s.final_count);
    row.bands = Some(s.table.clone());
    row.onset_turn = report.counts.iter().find(|c| c.count > 0).map(|c| c.turn);
    row.wavelength = s.final_wavelength;
    Ok(row)
}

/// The rows of every run (incomplete runs have only their parameters and state).
pub fn collect(plan: &Plan, progress: bool) -> Result<Vec<Row>> {
    let bar = progress.then(|| indicatif::ProgressBar::new(plan.points.len() as u64));
    let mut rows = Vec::new();
    for p in &plan.points {
        rows.push(analyse(plan, p)?);
        if let Some(b) = &bar {
            b.inc(1);
        }
    }
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    Ok(rows)
}

fn num(v: Option<f64>, decimals: usize) -> String {
    tools::output::csv_num(v, decimals)
}

/// The table as CSV: run, seed, the varied parameters, then the outcome columns.
pub fn to_csv(plan: &Plan, rows: &[Row]) -> String {
    let mut headers = vec!["run".to_string(), "seed".into()];
    headers.extend(plan.axes.iter().map(|(k, _)| k.clone()));
    headers.extend(
        [
            "state",
            "last_turn",
            "segregated",
            "initial_bands",
            "final_bands",
            "bands",
            "onset_turn",
            "wavelength",
            "table1",
            "table1_bands",
            "table1_length",
        ]
        .map(String::from),
    );
    let mut t = cmdline::Table::plain(headers);
    let opt = |v: Option<usize>| v.map_or(String::new(), |v| v.to_string());
    let text = |v: &Option<String>| v.clone().unwrap_or_default();
    for r in rows {
        let mut row = vec![r.run.clone(), r.seed.to_string()];
        row.extend(
            plan.axes
                .iter()
                .map(|(k, _)| r.values.get(k).cloned().unwrap_or_default()),
        );
        row.extend([
            r.state.to_string(),
            num(r.last_turn, 2),
            r.segregated
                .map_or(String::new(), |b| if b { "yes" } else { "no" }.into()),
            opt(r.initial_bands),
            opt(r.final_bands),
            text(&r.bands),
            num(r.onset_turn, 1),
            num(r.wavelength, 2),
            text(&r.table1),
            text(&r.table1_bands),
            num(r.table1_length, 0),
        ]);
        t.row(row);
    }
    t.csv()
}

/// What `collect` wrote.
pub struct Written {
    pub csv: PathBuf,
    pub json: PathBuf,
    pub plots: Vec<PathBuf>,
}

/// Write `table.csv`, `table.json` and, when the sweep varies at least one parameter, the
/// phase diagram `phase-<x>-<y>` (in each of `figures`' formats) into `out`. `axes` are the
/// plot's x and y keys (default: the first two varied keys; with one varied key the y axis
/// is the seed).
pub fn write(
    plan: &Plan,
    rows: &[Row],
    out: &Path,
    axes: Option<(&str, &str)>,
    figures: &tools::chart::Figures,
) -> Result<Written> {
    let csv = out.join("table.csv");
    write_atomic(&csv, to_csv(plan, rows).as_bytes())?;
    let json = out.join("table.json");
    let text =
        serde_json::to_string_pretty(rows).map_err(|e| CampaignError::Invalid(e.to_string()))?;
    write_atomic(&json, text.as_bytes())?;
    let mut plots = Vec::new();
    let keys: Vec<&str> = plan.axes.iter().map(|(k, _)| k.as_str()).collect();
    let pair = match axes {
        Some((x, y)) => {
            for k in [x, y] {
                if !keys.contains(&k) && k != "seed" {
                    return Err(CampaignError::Invalid(format!(
                        "`{k}` is not a varied parameter of this sweep; choose from {} (or seed)",
                        keys.join(", ")
                    )));
                }
            }
            if x == y {
                return Err(CampaignError::Invalid(
                    "the x and y parameters must differ".into(),
                ));
            }
            Some((x.to_string(), y.to_string()))
        }
        None => match keys[..] {
            [] => None,
            [x] => Some((x.to_string(), "seed".to_string())),
            [x, y, ..] => Some((x.to_string(), y.to_string())),
        },
    };
    if let Some((x, y)) = pair {
        let stem = out.join(format!("phase-{x}-{y}"));
        plots.extend(figures.write(&stem, |f| phase_diagram(plan, rows, &x, &y, f))?);
    }
    Ok(Written { csv, json, plots })
}

/// Values of a key at a row (the seed is an axis too).
fn key_value(r: &Row, key: &str) -> String {
    if key == "seed" {
        r.seed.to_string()
    } else {
        r.values.get(key).cloned().unwrap_or_default()
    }
}

/// The values of an axis in grid order (seeds in plan order).
fn axis_values(plan: &Plan, key: &str) -> Vec<String> {
    if key == "seed" {
        let mut v: Vec<String> = Vec::new();
        for p in &plan.points {
            let s = p.seed.to_string();
            if !v.contains(&s) {
                v.push(s);
            }
        }
        return v;
    }
    plan.axes
        .iter()
        .find(|(k, _)| k == key)
        .map(|(_, vs)| vs.iter().map(value_text).collect())
        .unwrap_or_default()
}

const WHITE: Rgb = [255, 255, 255];
const BLACK: Rgb = [0, 0, 0];
const GREY: Rgb = [110, 110, 110];
const MIXED: Rgb = [190, 205, 225];
const SEGREGATED: Rgb = [235, 140, 60];

fn blend(a: Rgb, b: Rgb, t: f64) -> Rgb {
    let t = t.clamp(0.0, 1.0);
    [0, 1, 2].map(|i| (a[i] as f64 + (b[i] as f64 - a[i] as f64) * t).round() as u8)
}

/// Pixels of one cell of the phase diagram, and of a facet's margins.
const CELL: (u32, u32) = (120, 70);
const FACET_MARGIN: (u32, u32) = (
    chart::PLOT_LEFT + chart::PLOT_RIGHT,
    40 + chart::PLOT_TOP + chart::PLOT_BOTTOM,
);

/// The phase diagram over `x` and `y` in `format`: one panel per combination of the other
/// varied parameters; in each cell the colour is the fraction of the cell's complete runs
/// that segregated (blue-grey none, orange all), the text is the band outcome ("4 -> 2", or
/// "k/n seg." over several seeds) and a black frame with the run id marks a Table I run with
/// the paper's outcome. Cells without a complete run are white with "not done".
pub fn phase_diagram(
    plan: &Plan,
    rows: &[Row],
    x: &str,
    y: &str,
    format: Format,
) -> Result<Vec<u8>> {
    let xs = axis_values(plan, x);
    let ys = axis_values(plan, y);
    let others: Vec<&str> = plan
        .axes
        .iter()
        .map(|(k, _)| k.as_str())
        .filter(|k| *k != x && *k != y)
        .collect();
    // Facets: the combinations of the other axes present in the rows, in plan order.
    let mut facets: Vec<BTreeMap<String, String>> = Vec::new();
    for r in rows {
        let f: BTreeMap<String, String> = others
            .iter()
            .map(|k| (k.to_string(), key_value(r, k)))
            .collect();
        if !facets.contains(&f) {
            facets.push(f);
        }
    }
    if facets.is_empty() {
        facets.push(BTreeMap::new());
    }
    let cols = (facets.len() as f64).sqrt().ceil() as usize;
    let nrows = facets.len().div_ceil(cols);
    let pw = FACET_MARGIN.0 + CELL.0 * xs.len() as u32;
    let ph = FACET_MARGIN.1 + CELL.1 * ys.len() as u32;
    let (header, footer) = (62u32, 56u32);
    let width = (cols as u32 * pw).max(900);
    let height = header + nrows as u32 * ph + footer;
    let fixed_turns = plan.points.first().map_or(0.0, |p| p.turns);
    let title = format!(
        "granrot sweep {}: band formation over {x} and {y}",
        plan.name
    );
    let subtitle = format!(
        "{} runs, {} turns each; colour = fraction of seeds with bands at the end",
        plan.points.len(),
        fixed_turns
    );
    Ok(chart::draw(format, (width, height), |root| {
        let (head, rest) = root.split_vertically(header);
        let below = chart::title(&head, &title)?;
        below.draw(&Text::new(
            subtitle.clone(),
            (width as i32 / 2, 10),
            chart::text_at(chart::TICK_SIZE, GREY, HPos::Center, VPos::Center),
        ))?;
        let (grid, foot) = rest.split_vertically(nrows as u32 * ph);
        for (fi, facet) in facets.iter().enumerate() {
            let (c, r) = ((fi % cols) as i32, (fi / cols) as i32);
            let area = grid
                .clone()
                .shrink(((c as u32) * pw, (r as u32) * ph), (pw, ph));
            let ftitle: String = facet
                .iter()
                .map(|(k, v)| format!("{k} = {v}"))
                .collect::<Vec<_>>()
                .join(", ");
            let (top, area) = area.split_vertically(40);
            top.draw(&Text::new(
                ftitle,
                (chart::PLOT_LEFT as i32, 20),
                chart::text_at(chart::LABEL_SIZE, BLACK, HPos::Left, VPos::Center),
            ))?;
            let xa = Axis::categories(x, xs.clone());
            let ya = Axis::categories(y, ys.clone());
            let nx = xs.len().max(1) as f64;
            let ny = ys.len().max(1) as f64;
            let chart = chart::axes(
                &area,
                (&xa, (-0.5, nx - 0.5)),
                (&ya, (-0.5, ny - 0.5)),
                false,
                None,
            )?;
            let plotting = chart.plotting_area();
            let screen = plotting.use_screen_coord();
            for (iy, yv) in ys.iter().enumerate() {
                for (ix, xv) in xs.iter().enumerate() {
                    let cell: Vec<&Row> = rows
                        .iter()
                        .filter(|r| {
                            key_value(r, x) == *xv
                                && key_value(r, y) == *yv
                                && others
                                    .iter()
                                    .all(|k| facet.get(*k).is_some_and(|v| *v == key_value(r, k)))
                        })
                        .collect();
                    let done: Vec<&&Row> = cell.iter().filter(|r| r.segregated.is_some()).collect();
                    let seg = done.iter().filter(|r| r.segregated == Some(true)).count();
                    let (fill, text) = if done.is_empty() {
                        (
                            WHITE,
                            if cell.is_empty() {
                                String::new()
                            } else {
                                "not done".into()
                            },
                        )
                    } else if done.len() == 1 {
                        (
                            blend(MIXED, SEGREGATED, seg as f64),
                            done[0].bands.clone().unwrap_or_default(),
                        )
                    } else {
                        (
                            blend(MIXED, SEGREGATED, seg as f64 / done.len() as f64),
                            format!("{seg}/{} seg.", done.len()),
                        )
                    };
                    let (cx, cy) = (ix as f64, iy as f64);
                    let a = plotting.map_coordinate(&(cx - 0.5, cy + 0.5));
                    let b = plotting.map_coordinate(&(cx + 0.5, cy - 0.5));
                    let (a, b) = ((a.0 + 3, a.1 + 3), (b.0 - 3, b.1 - 3));
                    screen.draw(&Rectangle::new([a, b], chart::color(fill).filled()))?;
                    let t1 = cell.iter().find_map(|r| r.table1.clone());
                    let frame = if t1.is_some() {
                        chart::color(BLACK).stroke_width(3)
                    } else {
                        chart::color(GREY).stroke_width(1)
                    };
                    screen.draw(&Rectangle::new([a, b], frame))?;
                    let mid = ((a.0 + b.0) / 2, (a.1 + b.1) / 2);
                    screen.draw(&Text::new(
                        text,
                        (mid.0, mid.1 - if t1.is_some() { 9 } else { 0 }),
                        chart::text_at(chart::LABEL_SIZE, BLACK, HPos::Center, VPos::Center),
                    ))?;
                    if let Some(t1) = t1 {
                        let paper = cell
                            .iter()
                            .find_map(|r| r.table1_bands.clone())
                            .unwrap_or_default();
                        screen.draw(&Text::new(
                            format!("{t1}: {paper}"),
                            (mid.0, mid.1 + 14),
                            chart::text_at(chart::TICK_SIZE, BLACK, HPos::Center, VPos::Center),
                        ))?;
                    }
                }
            }
        }
        let note = "framed: parameters of a Table I run (\"A: 8 -> 6\" = the paper's bands there, on its own drum length)";
        let row = |k: i32| 14 + 22 * k;
        foot.draw(&Text::new(
            note,
            (10, row(0)),
            chart::text_at(chart::TICK_SIZE, GREY, HPos::Left, VPos::Center),
        ))?;
        let mut xk = 10;
        for (label, c) in [("no bands", MIXED), ("bands at the end", SEGREGATED)] {
            foot.draw(&Rectangle::new(
                [(xk, row(1) - 7), (xk + 18, row(1) + 7)],
                chart::color(c).filled(),
            ))?;
            foot.draw(&Text::new(
                label,
                (xk + 24, row(1)),
                chart::text_at(chart::TICK_SIZE, GREY, HPos::Left, VPos::Center),
            ))?;
            xk += 24
                + foot
                    .estimate_text_size(label, &chart::text(chart::TICK_SIZE, GREY))?
                    .0 as i32
                + 24;
        }
        Ok(())
    })?)
}

/// A one-line description of a row for the terminal.
pub fn row_line(r: &Row) -> String {
    let vals = describe(
        &r.values
            .iter()
            .map(|(k, v)| (k.clone(), toml::Value::String(v.clone())))
            .collect(),
    );
    match &r.bands {
        Some(b) => format!(
            "{} seed {} ({vals}): {} bands {b}{}",
            r.run,
            r.seed,
            if r.segregated == Some(true) {
                "segregated,"
            } else {
                "mixed,"
            },
            r.table1.as_ref().map_or(String::new(), |t| format!(
                "  [Table I {t}: {}]",
                r.table1_bands.clone().unwrap_or_default()
            ))
        ),
        None => format!("{} seed {} ({vals}): {}", r.run, r.seed, r.state),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_one_runs_match_themselves_on_any_length_seed_and_turns() {
        let a = model::presets::find("A").unwrap().config;
        let short = RunConfig {
            length: 32.0,
            turns: 50.0,
            seed: 7,
            ..a.clone()
        };
        assert_eq!(table1_match(&short).map(|p| p.id), Some("A".into()));
        let c = RunConfig {
            gamma_bb: 2.0,
            ..short.clone()
        };
        assert_eq!(table1_match(&c).map(|p| p.id), Some("C".into()));
        let none = RunConfig {
            gamma_bb: 5.0,
            ..short
        };
        assert!(table1_match(&none).is_none());
    }
}
