//! granrot-merges: events in a run's band pattern (merges, births, drift), optionally
//! marked on the space-time plot.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Parser;
use cmdline::{Align, Table};
use serde_json::json;
use tools::chart::{self, Format, Marker};
use tools::cli::{self, TrackerArgs};
use tools::colormap::Colormap;
use tools::merges::{Event, EventKind, EventParams, detect_events};
use tools::output::{csv_num, write_atomic};
use tools::raster::Rgb;
use tools::spacetime::{Mark, Marks, SpaceTimeAccumulator, SpaceTimeConfig, SpaceTimeStyle};
use tools::tracking;

/// Events in the band pattern of a run.
///
/// Bands are detected and tracked as by granrot-bands (same options and defaults). Events:
/// merge (a band vanishes and its two neighbours of the other species join: position = the
/// vanished band's centre, bands = [vanished], joined = the neighbours, into = the band
/// they became); vanish (a band vanishes without a join, e.g. an end band of a capped run);
/// birth (a new band appears inside a band of the other species, which splits: joined =
/// [host], into = its two parts); formation (a band appears where no pattern was
/// confirmed, e.g. out of the mixed state); reorganisation (any other change); drift (the
/// whole pattern moving: consecutive --drift-window fits of the pattern offset, the median
/// of the bands' own axial travel, at --min-speed or more in one direction, with the mean
/// speed and displacement). Turns are those of the first window showing a change;
/// positions in small-particle diameters; speeds in diameters per turn, positive towards
/// +y. --overlay writes the space-time plot (.svg, .png or .pdf, with axes, colour bar and
/// title) with the events marked and a legend of the markers.
#[derive(Debug, Parser)]
#[command(name = "granrot-merges", version = schemas::VERSION)]
struct Args {
    #[command(flatten)]
    run: cli::RunFiles,
    #[command(flatten)]
    print: cli::PrintArgs,
    #[command(flatten)]
    tracker: TrackerArgs,
    /// Least drift speed reported, small-particle diameters per turn.
    #[arg(value_parser = cli::finite, allow_hyphen_values = true, long, default_value_t = 0.01, value_name = "SPEED")]
    min_speed: f64,
    /// Also write the space-time plot with the events marked to this file (.svg, .png or .pdf).
    #[arg(long, value_name = "FILE")]
    overlay: Option<PathBuf>,
    /// Colour map of the overlay plot.
    #[arg(long, value_enum, default_value_t)]
    colormap: Colormap,
    /// Print the events as JSON.
    #[arg(long, conflicts_with = "csv")]
    json: bool,
    /// Print the events as CSV.
    #[arg(long)]
    csv: bool,
}

fn marker_color(kind: EventKind) -> Rgb {
    match kind {
        EventKind::Merge => [220, 30, 30],
        EventKind::Vanish => [240, 140, 0],
        EventKind::Birth => [20, 170, 60],
        EventKind::Formation => [40, 120, 230],
        EventKind::Reorganisation => [200, 40, 200],
        EventKind::Drift => [0, 190, 200],
    }
}

fn marker(kind: EventKind) -> Option<Marker> {
    match kind {
        EventKind::Merge | EventKind::Vanish | EventKind::Reorganisation => Some(Marker::Cross),
        EventKind::Birth => Some(Marker::Plus),
        EventKind::Formation => Some(Marker::Circle),
        EventKind::Drift => None,
    }
}

/// The events as marks on the space-time plot, with a legend of the kinds.
fn marks(events: &[Event]) -> Marks {
    let legend = [
        ("merge", EventKind::Merge),
        ("vanish", EventKind::Vanish),
        ("birth", EventKind::Birth),
        ("formation", EventKind::Formation),
        ("other change", EventKind::Reorganisation),
        ("drift", EventKind::Drift),
    ];
    Marks {
        legend: legend
            .iter()
            .map(|(l, k)| (l.to_string(), marker(*k), marker_color(*k)))
            .collect(),
        marks: events
            .iter()
            .filter(|e| e.kind == EventKind::Drift || e.position.is_some())
            .map(|e| Mark {
                turn: e.turn,
                end_turn: e.end_turn,
                position: if e.kind == EventKind::Drift {
                    None
                } else {
                    e.position
                },
                marker: marker(e.kind).unwrap_or(Marker::Circle),
                color: marker_color(e.kind),
            })
            .collect(),
    }
}

fn ids(v: &[u32]) -> String {
    v.iter()
        .map(|i| i.to_string())
        .collect::<Vec<_>>()
        .join(";")
}

fn run(args: Args) -> Result<()> {
    args.print.install()?;
    let rec = args.run.open("granrot-merges", &[args.overlay.as_ref()])?;
    let format = args.overlay.as_deref().map(Format::of_path).transpose()?;
    let grid = rec
        .slice_grid()?
        .context("the run has no slice snapshots (/granrot/slices)")?;
    let (start, end) = rec.turn_span().context("the run has no messages")?;
    let mut plot = match args.overlay {
        Some(_) => Some(SpaceTimeAccumulator::new(
            SpaceTimeConfig::new(start, if end > start { end } else { start + 1.0 }),
            grid,
        )?),
        None => None,
    };
    let report = tracking::track_with(
        &rec,
        |span| args.tracker.params(span),
        |turn, c| match plot.as_mut() {
            Some(p) => p.push(turn, c),
            None => Ok(()),
        },
    )?;
    let params = EventParams {
        min_speed: args.min_speed,
    };
    let events = detect_events(&report, &params)?;
    if let (Some(path), Some(acc), Some(format)) = (&args.overlay, plot, format) {
        let matrix = acc.finish();
        let style = SpaceTimeStyle {
            colormap: args.colormap,
            axes: true,
            title: format!(
                "run {}: band events, {}",
                rec.metadata().name,
                chart::turn_span(matrix.from_turn, matrix.to_turn)
            ),
        };
        write_atomic(path, &matrix.draw(format, &style, &marks(&events))?)?;
    }
    let text = if args.json {
        let v = json!({
            "run": args.run.named(),
            "pieces": rec.paths(),
            "name": rec.metadata().name,
            "summary": report.summary(),
            "params": { "tracker": report.params, "events": params },
            "events": events,
            "drift_windows": report.drift,
        });
        serde_json::to_string_pretty(&v)? + "\n"
    } else if args.csv {
        let mut t = Table::plain([
            "kind",
            "turn",
            "end_turn",
            "position",
            "species",
            "bands",
            "joined",
            "into",
            "speed",
            "displacement",
        ]);
        for e in &events {
            t.row([
                e.kind.name().to_string(),
                format!("{:.3}", e.turn),
                csv_num(e.end_turn, 3),
                csv_num(e.position, 3),
                e.species.map_or("", |s| s.name()).to_string(),
                ids(&e.bands),
                ids(&e.joined),
                ids(&e.into),
                csv_num(e.speed, 5),
                csv_num(e.displacement, 3),
            ]);
        }
        t.csv()
    } else {
        let m = rec.metadata();
        let s = report.summary();
        let mut o = format!(
            "run {} ({}): bands {}, {} events\n",
            m.name,
            if m.periodic { "periodic" } else { "capped" },
            s.table,
            events.len()
        );
        let mut table = Table::new([
            ("turn", Align::Right),
            ("kind", Align::Left),
            ("position", Align::Right),
            ("species", Align::Left),
            ("bands", Align::Left),
            ("joined", Align::Left),
            ("into", Align::Left),
            ("speed", Align::Left),
        ])
        .indent("  ");
        let list = |v: &[u32]| {
            if v.is_empty() {
                String::new()
            } else {
                format!("{v:?}")
            }
        };
        for e in &events {
            let speed = match (e.speed, e.end_turn) {
                (Some(v), Some(t1)) => format!(
                    "{v:+.4}/turn until {t1:.1} ({:+.2})",
                    e.displacement.unwrap_or(0.0)
                ),
                _ => String::new(),
            };
            table.row([
                format!("{:.1}", e.turn),
                e.kind.name().to_string(),
                e.position.map_or_else(String::new, |p| format!("{p:.2}")),
                e.species.map_or("", |s| s.name()).to_string(),
                format!("{:?}", e.bands),
                list(&e.joined),
                list(&e.into),
                speed,
            ]);
        }
        o.push_str(&table.text());
        if let Some(p) = &args.overlay {
            let _ = writeln!(o, "overlay {}", p.display());
        }
        o
    };
    cli::print(&text)?;
    rec.warn_damage("granrot-merges");
    Ok(())
}

fn main() -> std::process::ExitCode {
    cli::finish("granrot-merges", run(cli::parse()))
}
