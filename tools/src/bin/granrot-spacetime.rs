//! granrot-spacetime: the paper's space-time plot of a run's slice history.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Parser;
use serde_json::json;
use tools::chart::{self, Format};
use tools::cli;
use tools::colormap::Colormap;
use tools::output::write_atomic;
use tools::spacetime::{
    DEFAULT_COLUMNS, DEFAULT_ROWS, Marks, SpaceTimeAccumulator, SpaceTimeConfig, SpaceTimeStyle,
};

/// Space-time plot of a run: axial concentration profile against time.
///
/// Every slice snapshot (small-particle volume / total particle volume in each axial slice)
/// is averaged into a fixed grid of COLUMNS x ROWS cells, so every plot has the same size
/// whatever the run's length or the cylinder's: time in turns left to right over
/// [--from, --to] (default: the whole run), axial position y in small-particle diameters
/// bottom (y = -L/2) to top (y = +L/2). Each snapshot is first resampled axially, weighting
/// slices by their overlap with a row, then averaged with the other snapshots falling in
/// the same column; columns no snapshot falls in repeat the previous column. Shading: dark =
/// pure small, light = pure big, grey = mixed; cells without particles are red. Snapshots are
/// streamed, so memory does not grow with the run. The picture (-o, .svg, .png or .pdf by its
/// extension) has axes in turns and small-grain diameters, a colour bar of the small-grain
/// fraction 0-1 and a title naming the run and turn span; the cells are drawn one pixel each
/// (--no-axes: the cells alone, COLUMNS x ROWS pixels).
#[derive(Debug, Parser)]
#[command(name = "granrot-spacetime", version = schemas::VERSION)]
struct Args {
    #[command(flatten)]
    run: cli::RunFiles,
    #[command(flatten)]
    print: cli::PrintArgs,
    /// Write the plot to this file: .svg, .png or .pdf.
    #[arg(short, long, value_name = "FILE")]
    output: Option<PathBuf>,
    /// Write the plot's matrix to this CSV file (one line per axial row, lowest y first, one
    /// column per time column; empty where there is no data).
    #[arg(long, value_name = "FILE")]
    csv: Option<PathBuf>,
    /// First turn shown (default: the start of the run).
    #[arg(value_parser = cli::finite, allow_hyphen_values = true, long, value_name = "TURN")]
    from: Option<f64>,
    /// Last turn shown (default: the end of the run).
    #[arg(value_parser = cli::finite, allow_hyphen_values = true, long, value_name = "TURN")]
    to: Option<f64>,
    /// Time columns (pixels) of the plot.
    #[arg(long, default_value_t = DEFAULT_COLUMNS)]
    columns: usize,
    /// Axial rows (pixels) of the plot.
    #[arg(long, default_value_t = DEFAULT_ROWS)]
    rows: usize,
    /// Axes, colour bar and title (the default; kept for older scripts).
    #[arg(long, hide = true, conflicts_with = "no_axes")]
    axes: bool,
    /// The cells alone, one pixel each: no axes, colour bar or title.
    #[arg(long)]
    no_axes: bool,
    /// Colour map (gray as in the paper; viridis and cividis are perceptually uniform).
    #[arg(long, value_enum, default_value_t)]
    colormap: Colormap,
    /// Print the summary as JSON.
    #[arg(long)]
    json: bool,
}

fn run(args: Args) -> Result<()> {
    args.print.install()?;
    if args.output.is_none() && args.csv.is_none() {
        return Err(cli::usage(
            "nothing to write: give -o FILE.svg (or .png) and/or --csv FILE.csv",
        )
        .into());
    }
    // Refused before the run is opened: a plot size past its bounds, an empty time range.
    SpaceTimeConfig {
        columns: args.columns,
        rows: args.rows,
        ..SpaceTimeConfig::new(0.0, 1.0)
    }
    .cells()?;
    if let (Some(from), Some(to)) = (args.from, args.to)
        && to <= from
    {
        return Err(cli::usage(format!(
            "--to {to} is not after --from {from}: give a later --to"
        ))
        .into());
    }
    let rec = args.run.open(
        "granrot-spacetime",
        &[args.output.as_ref(), args.csv.as_ref()],
    )?;
    let format = args.output.as_deref().map(Format::of_path).transpose()?;
    let grid = rec
        .slice_grid()?
        .context("the run has no slice snapshots (/granrot/slices)")?;
    let (start, end) = rec.turn_span().context("the run has no messages")?;
    let from = args.from.unwrap_or(start);
    let to = args.to.unwrap_or(end);
    let config = SpaceTimeConfig {
        columns: args.columns,
        rows: args.rows,
        from_turn: from,
        to_turn: if to > from { to } else { from + 1.0 },
    };
    if args.to.is_some() && to <= from {
        return Err(cli::usage(format!(
            "--to {to} is not after the first turn shown, {from}: give a later --to"
        ))
        .into());
    }
    let mut acc = SpaceTimeAccumulator::new(config, grid)?;
    rec.stream_slices(&grid, |turn, c| acc.push(turn, c))?;
    let matrix = acc.finish();
    if matrix.snapshots_used == 0 {
        bail!("no slice snapshot between turns {from} and {to}");
    }
    let m = rec.metadata();
    let style = SpaceTimeStyle {
        colormap: args.colormap,
        axes: !args.no_axes,
        title: format!(
            "run {}: small-grain fraction, {}",
            m.name,
            chart::turn_span(matrix.from_turn, matrix.to_turn)
        ),
    };
    let (width, height) = matrix.figure_size(&style, &Marks::default());
    let mut bytes = 0;
    if let (Some(path), Some(format)) = (&args.output, format) {
        let picture = matrix.draw(format, &style, &Marks::default())?;
        bytes = picture.len();
        write_atomic(path, &picture)?;
    }
    if let Some(path) = &args.csv {
        write_atomic(path, matrix.to_csv().as_bytes())?;
    }
    let text = if args.json {
        let mut v = json!({
            "run": args.run.named(),
            "pieces": rec.paths(),
            "name": m.name,
            "snapshots": matrix.snapshots_pushed,
            "snapshots_used": matrix.snapshots_used,
            "from_turn": matrix.from_turn,
            "to_turn": matrix.to_turn,
            "columns": matrix.columns,
            "rows": matrix.rows,
            "y_min": matrix.y_min,
            "length": matrix.length,
            "turns_per_column": (matrix.to_turn - matrix.from_turn) / matrix.columns as f64,
            "length_per_row": matrix.length / matrix.rows as f64,
            "csv": args.csv,
        });
        // Keyed by the format, "png" or "svg".
        v[format.map_or("png", Format::extension)] = json!(args.output.as_ref().map(|p| json!({
            "path": p,
            "width": width,
            "height": height,
            "bytes": bytes,
        })));
        serde_json::to_string_pretty(&v)? + "\n"
    } else {
        let mut s = format!(
            "run {} ({}, L = {}, {} slices of {})\n",
            m.name,
            if m.periodic { "periodic" } else { "capped" },
            m.length,
            grid.n_slices,
            grid.slice_width
        );
        s += &format!(
            "{} of {} snapshots in turns {:.2} .. {:.2} -> {} x {} cells ({:.3} turns x {:.3} lengths each)\n",
            matrix.snapshots_used,
            matrix.snapshots_pushed,
            matrix.from_turn,
            matrix.to_turn,
            matrix.columns,
            matrix.rows,
            (matrix.to_turn - matrix.from_turn) / matrix.columns as f64,
            matrix.length / matrix.rows as f64
        );
        if let Some(p) = &args.output {
            s += &format!(
                "{}  {} ({width} x {height} px, {bytes} bytes)\n",
                format.map_or("png", Format::extension),
                p.display(),
            );
        }
        if let Some(p) = &args.csv {
            s += &format!("csv  {}\n", p.display());
        }
        s
    };
    cli::print(&text)?;
    rec.warn_damage("granrot-spacetime");
    Ok(())
}

fn main() -> std::process::ExitCode {
    cli::finish("granrot-spacetime", run(cli::parse()))
}
