//! granrot-bands: bands in a run's slice history, tracked through time.

use anyhow::Result;
use clap::Parser;
use cmdline::Table;
use serde_json::json;
use tools::cli::{self, TrackerArgs};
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
        report.text(&rec)
    };
    cli::print(&text)?;
    rec.warn_damage("granrot-bands");
    Ok(())
}

fn csv(r: &TrackingReport) -> String {
    let mut t = Table::plain(["turn", "id", "species", "centre", "width", "purity"]);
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
        t.row([
            format!("{turn:.3}"),
            id.to_string(),
            sp.to_string(),
            format!("{c:.3}"),
            format!("{w:.3}"),
            format!("{p:.4}"),
        ]);
    }
    t.csv()
}

fn main() -> std::process::ExitCode {
    cli::finish("granrot-bands", run(cli::parse()))
}
