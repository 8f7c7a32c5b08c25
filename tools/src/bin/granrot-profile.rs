//! granrot-profile: the free-surface profile across the cylinder, per species.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::{Result, bail};
use clap::Parser;
use cmdline::{Align, Table};
use serde_json::json;
use tools::chart::{self, Axis, Format, Marker, Note, Plot, Series};
use tools::cli;
use tools::output::write_atomic;
use tools::profile::{ProfileParams, SlopeFit, SurfaceAccumulator, SurfaceProfile};
use tools::render::{BIG_COLOR, SMALL_COLOR};
use tools::scene::FrameView;

/// Free-surface height across the cylinder (x), per species, and its slope.
///
/// Method. The bed is cut into vertical columns --bin-width wide across the cylinder and
/// --axial-cell long along the axis (small-particle diameters). In each frame a column's
/// surface is the top (z + d/2) of its highest particle, and that particle's species owns
/// the column. A species' height at x is the mean over the axis and over the frames of the
/// columns it owns there; "all" averages every column. The frames are the last --frames of
/// the run (default 10), or those ending at the frame nearest --at. Each curve's slope is a
/// least-squares line over the central --fit-fraction of the bed's x extent (away from the
/// wall), given as an angle in degrees, positive when the surface rises towards +x (the
/// rising wall). The chart (-o, .svg, .png or .pdf by its extension) shows both curves (marker
/// size = particle size) and the fitted lines with their angles; --csv writes the curves
/// (x, small, big, all, columns behind each).
#[derive(Debug, Parser)]
#[command(name = "granrot-profile", version = schemas::VERSION)]
struct Args {
    #[command(flatten)]
    run: cli::RunFiles,
    #[command(flatten)]
    print: cli::PrintArgs,
    /// Write the chart to this file: .svg, .png or .pdf.
    #[arg(short, long, value_name = "FILE")]
    output: Option<PathBuf>,
    /// Write the curves to this CSV file.
    #[arg(long, value_name = "FILE")]
    csv: Option<PathBuf>,
    /// Number of frames averaged.
    #[arg(long, default_value_t = 10)]
    frames: usize,
    /// Take the frames ending at the one nearest this turn (default: the last frame).
    #[arg(value_parser = cli::finite, allow_hyphen_values = true, long, value_name = "TURN")]
    at: Option<f64>,
    /// Column width across the cylinder, small-particle diameters.
    #[arg(value_parser = cli::finite, allow_hyphen_values = true, long, default_value_t = 1.0)]
    bin_width: f64,
    /// Column length along the axis, small-particle diameters.
    #[arg(value_parser = cli::finite, allow_hyphen_values = true, long, default_value_t = 1.0)]
    axial_cell: f64,
    /// Central share of the bed's width used for the slope fits.
    #[arg(value_parser = cli::finite, allow_hyphen_values = true, long, default_value_t = 0.6)]
    fit_fraction: f64,
    /// Print the result as JSON.
    #[arg(long)]
    json: bool,
}

fn angle(f: &Option<SlopeFit>) -> String {
    f.map_or_else(|| "-".into(), |f| format!("{:.2} deg", f.angle_deg))
}

/// Darker shades of the species colours for the fitted lines and their angles.
const SMALL_FIT: [u8; 3] = [20, 40, 120];
const BIG_FIT: [u8; 3] = [170, 110, 20];

fn chart(p: &SurfaceProfile, title: &str, radius: f64, format: Format) -> Result<Vec<u8>> {
    let pts = |h: &[f64]| p.x.iter().copied().zip(h.iter().copied()).collect();
    let mut series = vec![
        Series::points("small grains", SMALL_COLOR, Marker::Circle, 4).with(pts(&p.small)),
        Series::points("big grains", BIG_COLOR, Marker::Circle, 5).with(pts(&p.big)),
    ];
    let mut notes = Vec::new();
    // The angles at the lines' low ends: the small one above its line, the big one below.
    for (name, fit, c, offset) in [
        ("small", p.fit_small, SMALL_FIT, (-30, -34)),
        ("big", p.fit_big, BIG_FIT, (4, 10)),
    ] {
        let Some(f) = fit else { continue };
        let y = |x: f64| f.intercept + f.slope * x;
        series.push(
            Series::line(format!("fit {name}: {:.1}\u{b0}", f.angle_deg), c, 3)
                .with(vec![(f.x_from, y(f.x_from)), (f.x_to, y(f.x_to))]),
        );
        let mut note = Note::new(
            (f.x_from, y(f.x_from)),
            offset,
            format!("{name} {:.1}\u{b0}", f.angle_deg),
        );
        note.color = c;
        note.size = chart::LABEL_SIZE;
        notes.push(note);
    }
    let plot = Plot {
        title: title.to_string(),
        x: Axis::linear("x across the drum (small diameters)").range(-radius, radius),
        y: Axis::linear("surface height z (small diameters)"),
        series,
        notes,
        headroom: 0.3,
        ..Plot::default()
    };
    Ok(chart::draw(format, (760, 520), |root| {
        chart::draw_plot(root, &plot)
    })?)
}

fn run(args: Args) -> Result<()> {
    args.print.install()?;
    if args.frames == 0 {
        return Err(cli::usage("--frames must be at least 1").into());
    }
    let params = ProfileParams {
        bin_width: args.bin_width,
        axial_cell: args.axial_cell,
        fit_fraction: args.fit_fraction,
    };
    // Refused before the run is read (the column count, which needs the drum's size, is
    // checked when the accumulator is made, before any frame is read).
    params.validate()?;
    let rec = args.run.open(
        "granrot-profile",
        &[args.output.as_ref(), args.csv.as_ref()],
    )?;
    let format = args.output.as_deref().map(Format::of_path).transpose()?;
    let container = rec.container()?;
    let particles = rec.particles()?;
    if rec.frame_count() == 0 {
        bail!("the run has no frames (/granrot/frame)");
    }
    let mut acc = SurfaceAccumulator::new(container, params)?;
    let frames = rec.frames_ending_at(args.at, args.frames)?;
    let (mut t_first, mut t_last) = (f64::NAN, f64::NAN);
    for frame in &frames {
        if frame.positions.len() != particles.species.len() {
            bail!(
                "frame at turn {:.2} has {} particles, the run {}",
                frame.turn,
                frame.positions.len(),
                particles.species.len()
            );
        }
        acc.add_frame(&FrameView {
            positions: &frame.positions,
            diameters: &particles.diameters,
            species: &particles.species,
        })?;
        if t_first.is_nan() {
            t_first = frame.turn;
        }
        t_last = frame.turn;
    }
    let profile = acc.finish();
    let m = rec.metadata();
    let title = format!(
        "run {}: free surface, {} frames, {}",
        m.name,
        profile.frames,
        chart::turn_span(t_first, t_last)
    );
    if let (Some(path), Some(format)) = (&args.output, format) {
        write_atomic(path, &chart(&profile, &title, container.radius(), format)?)?;
    }
    if let Some(path) = &args.csv {
        write_atomic(path, profile.to_csv().as_bytes())?;
    }
    let text = if args.json {
        let v = json!({
            "run": args.run.named(),
            "pieces": rec.paths(),
            "name": m.name,
            "from_turn": t_first,
            "to_turn": t_last,
            "params": params,
            "profile": profile,
        });
        serde_json::to_string_pretty(&v)? + "\n"
    } else {
        let mut o = format!(
            "run {}: {} frames, turns {:.2} .. {:.2}, D = {}\n",
            m.name, profile.frames, t_first, t_last, container.diameter
        );
        let range = profile.fit_all.map_or_else(String::new, |f| {
            format!(" (fitted over x in [{:.2}, {:.2}])", f.x_from, f.x_to)
        });
        let _ = writeln!(o, "surface slope{range}:");
        let _ = writeln!(o, "  small  {}", angle(&profile.fit_small));
        let _ = writeln!(o, "  big    {}", angle(&profile.fit_big));
        let _ = writeln!(o, "  all    {}", angle(&profile.fit_all));
        let f = |v: f64| {
            if v.is_finite() {
                format!("{v:.3}")
            } else {
                "-".into()
            }
        };
        let mut table = Table::new([
            ("x", Align::Right),
            ("small", Align::Right),
            ("big", Align::Right),
            ("all", Align::Right),
        ])
        .indent("  ");
        for i in 0..profile.x.len() {
            table.row([
                format!("{:.2}", profile.x[i]),
                f(profile.small[i]),
                f(profile.big[i]),
                f(profile.all[i]),
            ]);
        }
        o.push_str(&table.text());
        if let Some(p) = &args.output {
            let _ = writeln!(o, "chart {}", p.display());
        }
        if let Some(p) = &args.csv {
            let _ = writeln!(o, "csv  {}", p.display());
        }
        o
    };
    cli::print(&text)?;
    rec.warn_damage("granrot-profile");
    Ok(())
}

fn main() -> std::process::ExitCode {
    cli::finish("granrot-profile", run(cli::parse()))
}
