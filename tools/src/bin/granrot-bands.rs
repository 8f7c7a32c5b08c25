//! granrot-bands: bands in a run's slice history, tracked through time.

use std::fmt::Write as _;

use anyhow::Result;
use clap::Parser;
use serde_json::json;
use tools::cli::{self, TrackerArgs};
use tools::recording::Recording;
use tools::tracking::{self, TrackingReport};

/// Bands of a run: detection, tracking, Table I summary, wavelength.
///
/// Method. Slice snapshots are averaged over time windows of --window turns. In each
/// window's profile the small-particle volume fraction is smoothed over --smoothing
/// small-particle diameters (wrapping round periodic ends) and compared with the profile's
/// own mean: slices above it lean small, below it big, and runs of slices leaning the same
/// way are candidate bands (joined across the ends of periodic runs). A run is a band if it
/// is at least --min-width long and its mean smoothed fraction differs from each
/// neighbour's by at least --threshold; the weakest failing run is absorbed into its
/// neighbours until all pass (a mixed bed ends with none). Capped runs keep their end
/// bands. Bands continue from window to window when old and new bands of a species overlap
/// one to one; once windows have failed to do so for --persistence turns in a row, the
/// latest window's bands are accepted, the change dated at the first of those windows.
///
/// Output. "bands A -> B": the count once the pattern had formed (just before it first
/// fell) and the final count, as in Table I ("N" if it never changed, "min-max" if it rose
/// again after falling, "-" if no bands formed); the turn from which the count was stable;
/// the dominant axial wavelength (length of a small+big pair, from the spectrum of the
/// profile: L / strongest mode); the final bands; every track (id, species, life, centre,
/// width, purity = mean fraction of its own species). --csv prints the tracks' sampled
/// states instead; --json everything. Lengths in small-particle diameters, times in turns.
#[derive(Debug, Parser)]
#[command(name = "granrot-bands", version = schemas::VERSION)]
struct Args {
    #[command(flatten)]
    run: cli::RunFiles,
    #[command(flatten)]
    tracker: TrackerArgs,
    /// Print the full report as JSON.
    #[arg(long, conflicts_with = "csv")]
    json: bool,
    /// Print the tracks' sampled states as CSV (turn,id,species,centre,width,purity).
    #[arg(long)]
    csv: bool,
}

fn run(args: Args) -> Result<()> {
    let rec = args.run.open("granrot-bands", &[])?;
    let report = tracking::track(&rec, |span| args.tracker.params(span))?;
    let text = if args.json {
        let v = json!({
            "run": args.run.named(),
            "pieces": rec.paths(),
            "name": rec.metadata().name,
            "complete": rec.is_complete(),
            "summary": report.summary(),
            "report": report,
        });
        serde_json::to_string_pretty(&v)? + "\n"
    } else if args.csv {
        csv(&report)
    } else {
        human(&rec, &report)
    };
    cli::print(&text)?;
    rec.warn_damage("granrot-bands");
    Ok(())
}

fn csv(r: &TrackingReport) -> String {
    let mut s = String::from("turn,id,species,centre,width,purity\n");
    let mut rows: Vec<(f64, u32, &str, f64, f64, f64)> = r
        .tracks
        .iter()
        .flat_map(|t| {
            t.samples
                .iter()
                .map(move |b| (b.turn, t.id, t.species.name(), b.centre, b.width, b.purity))
        })
        .collect();
    rows.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    for (turn, id, sp, c, w, p) in rows {
        let _ = writeln!(s, "{turn:.3},{id},{sp},{c:.3},{w:.3},{p:.4}");
    }
    s
}

fn human(rec: &Recording, r: &TrackingReport) -> String {
    let m = rec.metadata();
    let s = r.summary();
    let p = &r.params;
    let mut o = String::new();
    let _ = writeln!(
        o,
        "run {} ({}, L = {}, {} slices of {}){}",
        m.name,
        if m.periodic { "periodic" } else { "capped" },
        m.length,
        r.grid.n_slices,
        r.grid.slice_width,
        if rec.is_complete() {
            ""
        } else {
            ", file truncated"
        }
    );
    let _ = writeln!(
        o,
        "{} snapshots, turns {:.2} .. {:.2}, {} windows of {} turn(s); smoothing {}, threshold {}, min width {}, persistence {} turns",
        r.snapshots,
        r.first_turn,
        r.last_turn,
        r.windows,
        p.window,
        p.bands.smoothing,
        p.bands.threshold,
        p.bands.min_width,
        p.persistence
    );
    let _ = writeln!(
        o,
        "bands        {}   (initial {}, final {}, min {}, max {})",
        s.table, s.initial, s.final_count, s.min, s.max
    );
    match s.stable_from_turn {
        Some(t) => {
            let _ = writeln!(o, "stable from  turn {t:.1}");
        }
        None => {
            let _ = writeln!(o, "stable from  - (no bands at the end)");
        }
    }
    match r.timeline.last().and_then(|t| t.wavelength) {
        Some(w) => {
            let _ = writeln!(
                o,
                "wavelength   {:.2} (L / {:.2}), at the end: the strongest mode of the profile's spectrum",
                w.wavelength, w.mode
            );
            // A small band and a big band make one wavelength.
            let pairs = s.final_count as f64 / 2.0;
            if s.final_count > 0 && (w.mode - pairs).abs() > 0.5 {
                let _ = writeln!(
                    o,
                    "             the {} bands make L / {} = {:.2}; the spectrum also weighs ripples below the band threshold",
                    s.final_count,
                    pairs,
                    m.length / pairs
                );
            }
        }
        None => {
            let _ = writeln!(o, "wavelength   -");
        }
    }
    let _ = writeln!(
        o,
        "over time (sampled; all samples in --json): bands = the accepted count, as in the changes below; seen = bands confirmed at the sample, before the {} turn(s) of persistence date a change back",
        p.persistence
    );
    let n = r.timeline.len();
    let shown = n.min(12);
    for k in 0..shown {
        let t = &r.timeline[if shown > 1 {
            k * (n - 1) / (shown - 1)
        } else {
            0
        }];
        let w = t
            .wavelength
            .map_or_else(|| "-".to_string(), |w| format!("{:.2}", w.wavelength));
        let accepted = r
            .counts
            .iter()
            .take_while(|c| c.turn <= t.turn)
            .last()
            .map_or(0, |c| c.count);
        let _ = writeln!(
            o,
            "  turn {:>10.1}  {:>3} bands  seen {:>3}  wavelength {:>7}  offset {:+.2}",
            t.turn, accepted, t.count, w, t.offset
        );
    }
    let _ = writeln!(o, "band count changes:");
    for c in &r.counts {
        let _ = writeln!(o, "  turn {:>10.1}  {:>3}", c.turn, c.count);
    }
    let _ = writeln!(o, "final bands:");
    let _ = writeln!(
        o,
        "  {:>4}  {:<7} {:>9} {:>8} {:>7}",
        "id", "species", "centre", "width", "purity"
    );
    for b in &r.final_bands {
        let _ = writeln!(
            o,
            "  {:>4}  {:<7} {:>9.2} {:>8.2} {:>7.3}{}",
            b.id,
            b.band.species.name(),
            b.band.centre,
            b.band.width,
            b.band.purity,
            if b.band.at_end { "  (end)" } else { "" }
        );
    }
    let _ = writeln!(o, "tracks: {}", r.tracks.len());
    let _ = writeln!(
        o,
        "  {:>4}  {:<7} {:>9} {:>9} {:>8} {:>8} {:>7} {:>8}  lineage",
        "id", "species", "from", "to", "centre", "width", "purity", "travel"
    );
    const MAX_TRACKS: usize = 200;
    for t in r.tracks.iter().take(MAX_TRACKS) {
        let to = t
            .end_turn
            .map_or_else(|| "end".to_string(), |v| format!("{v:.1}"));
        let mut lineage = String::new();
        if !t.parents.is_empty() {
            let _ = write!(lineage, "from {:?} ", t.parents);
        }
        if !t.children.is_empty() {
            let _ = write!(lineage, "into {:?}", t.children);
        }
        let _ = writeln!(
            o,
            "  {:>4}  {:<7} {:>9.1} {:>9} {:>8.2} {:>8.2} {:>7.3} {:>8.2}  {}",
            t.id,
            t.species.name(),
            t.start_turn,
            to,
            t.last.centre,
            t.mean_width,
            t.mean_purity,
            t.travel,
            lineage.trim_end()
        );
    }
    if r.tracks.len() > MAX_TRACKS {
        let _ = writeln!(o, "  ... {} more (see --json)", r.tracks.len() - MAX_TRACKS);
    }
    o
}

fn main() -> std::process::ExitCode {
    cli::finish("granrot-bands", run(cli::parse()))
}
