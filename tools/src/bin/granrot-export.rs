//! granrot-export: a run's frames in the formats of OVITO, ParaView, LAMMPS and numpy.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Result;
use clap::Parser;
use serde_json::json;
use tools::cli;
use tools::export::{Format, Selection, export};
use tools::render::SpeciesFilter;

/// Export the frames of a run for other particle tools, streaming (one frame in memory at a
/// time; outputs replace their targets only when complete).
///
/// Formats (--to): "xyz" is extended XYZ for OVITO, ASE and MDAnalysis (one file; type
/// "small" or "big", radius, masses = d^3, id; the container as Lattice/Origin, periodic
/// along the axis for periodic runs; Time, Turn and Step in each comment line).
/// "lammps-dump" is a LAMMPS text dump for OVITO, MDAnalysis and LAMMPS (ITEM: ATOMS id
/// type mass radius x y z; type is a LAMMPS type label, "small" or "big", mass = d^3, id =
/// run id + 1; box bounds with pp along y for periodic runs, ff for walls; time = step x dt,
/// e.g. MDAnalysis's dt=). "vtk" writes a directory -o DIR with one PolyData file per frame
/// (point arrays id, species, diameter, radius, mass) and DIR/run.pvd with the frames'
/// times, for ParaView. "npz" writes compressed numpy arrays: positions (frames x N x 3),
/// ids, species, diameters, masses, times, turns, steps, the slice history
/// slice_small_fraction (snapshots x slices) with slice_turns and slice_centres, and the
/// checkpoints' positions, velocities and angular velocities.
/// Frames carry positions only; velocities exist only in the checkpoints (every 100 turns
/// by default and at the end).
///
/// Coordinates are the simulation's: axis along y, centred on the origin, in small-particle
/// diameters, printed at the run's frame precision. --from/--until choose frames by turn
/// (inclusive; also the slice snapshots of npz), --every keeps every n-th frame of those,
/// --species keeps one species.
#[derive(Debug, Parser)]
#[command(name = "granrot-export", version = schemas::VERSION)]
struct Args {
    #[command(flatten)]
    run: cli::RunFiles,
    /// Output format.
    #[arg(long = "to", value_enum, value_name = "FORMAT")]
    format: Format,
    /// Output file (directory for vtk); `-` (or /dev/stdout) is standard output, for every
    /// format but vtk, and then the summary goes to standard error.
    #[arg(short, long, value_name = "OUT", allow_hyphen_values = true)]
    output: PathBuf,
    /// First turn exported (default: the first frame).
    #[arg(value_parser = cli::finite, allow_hyphen_values = true, long = "from", value_name = "TURN")]
    from_turn: Option<f64>,
    /// Last turn exported (default: the last frame).
    #[arg(value_parser = cli::finite, allow_hyphen_values = true, long = "until", value_name = "TURN")]
    until_turn: Option<f64>,
    /// Keep every n-th frame of the turn range.
    #[arg(long, default_value_t = 1, value_name = "N")]
    every: usize,
    /// Which particles are exported.
    #[arg(long, value_enum, default_value_t)]
    species: SpeciesFilter,
    /// Print what was written as JSON.
    #[arg(long)]
    json: bool,
}

fn run(mut args: Args) -> Result<()> {
    let to_stdout = tools::output::is_stdout(&args.output);
    if args.output == Path::new("-") {
        if args.format == Format::Vtk {
            return Err(cli::usage(
                "vtk writes a folder of files, not standard output: give -o DIR",
            )
            .into());
        }
        args.output = PathBuf::from("/dev/stdout");
    }
    // SAFETY: isatty has no preconditions.
    if to_stdout && args.format == Format::Npz && unsafe { libc::isatty(1) } == 1 {
        return Err(cli::usage(
            "npz is binary and standard output is a terminal: redirect it (> run.npz, | ...) or give -o FILE",
        )
        .into());
    }
    let rec = if args.format == Format::Vtk {
        // A folder of frame files: the folder's own folder must take it, and no input may be
        // the folder or one of the files it will hold.
        let rec = args.run.open("granrot-export", &[])?;
        for piece in rec.paths() {
            tools::export::check_vtk_output(piece, &args.output)?;
        }
        rec
    } else {
        args.run.open("granrot-export", &[Some(&args.output)])?
    };
    let selection = Selection {
        from_turn: args.from_turn,
        until_turn: args.until_turn,
        every: args.every,
        species: args.species,
    };
    let started = Instant::now();
    let summary = export(&rec, args.format, &selection, &args.output)?;
    let seconds = started.elapsed().as_secs_f64();
    let text = if args.json {
        let v = json!({
            "run": args.run.named(),
            "pieces": rec.paths(),
            "output": args.output,
            "summary": summary,
            "selection": selection,
            "seconds": seconds,
        });
        serde_json::to_string_pretty(&v)? + "\n"
    } else {
        format!(
            "{} frames (turns {:.2} .. {:.2}) x {} particles{} -> {} ({} file{}, {} bytes) in {:.2} s\n",
            summary.frames,
            summary.turns.0,
            summary.turns.1,
            summary.particles,
            if summary.slice_snapshots > 0 {
                format!(", {} slice snapshots", summary.slice_snapshots)
            } else {
                String::new()
            },
            args.output.display(),
            summary.files.len(),
            if summary.files.len() == 1 { "" } else { "s" },
            summary.bytes,
            seconds
        )
    };
    if to_stdout {
        // Standard output holds the export.
        cmdline::note!("{}", text.trim_end_matches('\n'));
    } else {
        cli::print(&text)?;
    }
    rec.warn_damage("granrot-export");
    Ok(())
}

fn main() -> std::process::ExitCode {
    cli::finish("granrot-export", run(cli::parse()))
}
