//! granrot-render: a picture of one recorded configuration.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Result, bail};
use clap::Parser;
use serde_json::json;
use tools::chart::{self, Format};
use tools::cli;
use tools::output::write_atomic;
use tools::render::{RenderParams, SpeciesFilter, View, figure, printed, render, surface_tilt};
use tools::scene::FrameView;

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum ViewArg {
    /// Orthographic, from above along the normal of the sloping free surface.
    Above,
    /// Orthographic, from straight below.
    Below,
    /// Perspective, from the low (-x) side, raised and turned.
    Oblique,
}

/// Render one frame of a run: shaded spheres at their true diameters, small particles blue,
/// big ones sand-coloured, the container as an open wire cage (rings and lines along the
/// axis, hidden behind particles).
///
/// Views: "above" looks down along the normal of the free surface (its tilt is fitted to
/// the frame's surface unless --tilt is given; the cylinder axis runs left to right);
/// "below" looks straight up; "oblique" is a perspective from the low side of the surface,
/// raised by --elevation and turned towards +y by --azimuth (degrees). --species shows one
/// species only, as the paper's views of the interior. Image --width pixels wide; the
/// height follows the view's aspect ratio unless --height is given. The picture (.svg, .pdf or
/// .png by the output's extension) carries, in a strip under the image, the run and turn at
/// the left and a scale bar in small-grain diameters at the right (at the axis' depth in the
/// oblique view); --bare leaves the strip out.
#[derive(Debug, Parser)]
#[command(name = "granrot-render", version = schemas::VERSION)]
struct Args {
    #[command(flatten)]
    run: cli::RunFiles,
    #[command(flatten)]
    print: cli::PrintArgs,
    /// Output file: .png, .svg or .pdf (the image embedded, label and scale bar as vector).
    #[arg(short, long, value_name = "FILE")]
    output: PathBuf,
    /// Turn of the frame drawn (the nearest frame is used; default: the last one).
    #[arg(value_parser = cli::finite, allow_hyphen_values = true, long, value_name = "TURN")]
    turn: Option<f64>,
    #[arg(long, value_enum, default_value_t = ViewArg::Above)]
    view: ViewArg,
    /// Which particles are drawn.
    #[arg(long, value_enum, default_value_t)]
    species: SpeciesFilter,
    /// Image width in pixels.
    #[arg(long, default_value_t = 1024)]
    width: usize,
    /// Image height in pixels (default: from the view's aspect ratio).
    #[arg(long)]
    height: Option<usize>,
    /// Surface angle for the view from above, degrees (default: fitted to the frame).
    #[arg(value_parser = cli::finite, allow_hyphen_values = true, long, value_name = "DEG")]
    tilt: Option<f64>,
    /// Elevation of the oblique camera above the horizontal, degrees.
    #[arg(value_parser = cli::finite, allow_hyphen_values = true, long, default_value_t = 35.0, value_name = "DEG")]
    elevation: f64,
    /// Turn of the oblique camera towards +y, degrees.
    #[arg(value_parser = cli::finite, allow_hyphen_values = true, long, default_value_t = 25.0, value_name = "DEG")]
    azimuth: f64,
    /// Leave out the container cage.
    #[arg(long)]
    no_cage: bool,
    /// The image alone: no label and no scale bar.
    #[arg(long)]
    bare: bool,
    /// Print what was drawn as JSON.
    #[arg(long)]
    json: bool,
}

fn run(args: Args) -> Result<()> {
    args.print.install()?;
    // An image size out of bounds is refused before the run is read.
    RenderParams {
        width: args.width,
        height: args.height,
        ..RenderParams::default()
    }
    .check_size()?;
    let rec = args.run.open("granrot-render", &[Some(&args.output)])?;
    let format = Format::of_path(&args.output)?;
    let container = rec.container()?;
    let particles = rec.particles()?;
    if rec.frame_count() == 0 {
        bail!("the run has no frames (/granrot/frame)");
    }
    let frame = rec.frame_near(args.turn)?;
    if frame.positions.len() != particles.species.len() {
        bail!(
            "frame has {} particles, the run {}",
            frame.positions.len(),
            particles.species.len()
        );
    }
    let view_frame = FrameView {
        positions: &frame.positions,
        diameters: &particles.diameters,
        species: &particles.species,
    };
    let view = match args.view {
        ViewArg::Above => View::Above {
            tilt_deg: match args.tilt {
                Some(t) => t,
                None => surface_tilt(&container, &view_frame)?.unwrap_or(0.0),
            },
        },
        ViewArg::Below => View::Below,
        ViewArg::Oblique => View::Oblique {
            elevation_deg: args.elevation,
            azimuth_deg: args.azimuth,
        },
    };
    let params = RenderParams {
        width: args.width,
        height: args.height,
        view,
        species: args.species,
        cage: !args.no_cage,
    };
    // A printed figure is rendered at the PNG's resolution of its page.
    let (params, layout) = printed(&container, &params, &args.print.print(), !args.bare)?;
    let started = Instant::now();
    let (img, cam) = render(&container, &view_frame, &params)?;
    let render_ms = started.elapsed().as_secs_f64() * 1e3;
    let which = match args.species {
        SpeciesFilter::All => String::new(),
        SpeciesFilter::Small => ", small grains".into(),
        SpeciesFilter::Big => ", big grains".into(),
    };
    let label = format!(
        "run {}, turn {}{which}",
        rec.metadata().name,
        chart::turns(frame.turn)
    );
    let png = match (args.bare, format) {
        (true, Format::Png) => img.to_png(layout.dpi)?,
        _ if args.bare => {
            chart::draw_layout(format, &layout, |a| img.blit_over(a, (0, 0), layout.canvas))?
        }
        _ => figure(&img, &cam, &label, format, &layout)?,
    };
    write_atomic(&args.output, &png)?;
    let drawn = particles
        .species
        .iter()
        .filter(|&&s| args.species.admits(s))
        .count();
    let text = if args.json {
        let v = json!({
            "run": args.run.named(),
            "pieces": rec.paths(),
            "turn": frame.turn,
            "step": frame.step,
            "view": view,
            "species": args.species,
            "particles": drawn,
            "width": img.width(),
            "height": img.height(),
            "render_ms": render_ms,
            "png": args.output,
            "format": format.extension(),
            "bytes": png.len(),
        });
        serde_json::to_string_pretty(&v)? + "\n"
    } else {
        let v = match view {
            View::Above { tilt_deg } => {
                format!("above, along the surface normal (tilt {tilt_deg:.1} deg)")
            }
            View::Below => "below".into(),
            View::Oblique {
                elevation_deg,
                azimuth_deg,
            } => format!("oblique (elevation {elevation_deg} deg, azimuth {azimuth_deg} deg)"),
        };
        format!(
            "turn {:.2} (step {}), view {}, {} particles, {} x {} px in {:.0} ms -> {} ({} bytes)\n",
            frame.turn,
            frame.step,
            v,
            drawn,
            img.width(),
            img.height(),
            render_ms,
            args.output.display(),
            png.len()
        )
    };
    cli::print(&text)?;
    rec.warn_damage("granrot-render");
    Ok(())
}

fn main() -> std::process::ExitCode {
    cli::finish("granrot-render", run(cli::parse()))
}
