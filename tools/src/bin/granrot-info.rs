//! granrot-info: what a run file holds, and which tools apply to it.

use anyhow::Result;
use clap::Parser;
use schemas::info::{FileInfo, summarize_chain};
use schemas::topics;
use serde_json::json;
use tools::cli;

/// Summary of a run file, or of the pieces of a resumed run (each piece's span, then the whole
/// run's): run parameters, particle count, simulated span in turns, messages
/// per topic, file size, bytes per particle per frame, whether the file is complete or was
/// cut short (then readable up to its last complete chunk), how a live view of the run
/// ended (`granrot-sim --live`: messages sent to the viewers and lost by slow ones, per
/// viewer), and the analysis tools that apply (space-time plot, bands and merges need slice snapshots; profile and render need
/// frames).
///
/// --diagnostics prints instead the thermo table, as in a LAMMPS log: per diagnostics
/// message (every --diag-every turns of the run) Step, Turn, Time, the kinetic energies of
/// translation and rotation, the potential (gravity + repulsion) and total energy, largest
/// and mean overlap, contacts, neighbour-list rebuilds, speed, wall time and (with --live)
/// the data messages slow viewers had lost so far, each column with its unit. --diagnostics-csv prints the same columns as CSV in full precision.
///
/// --foxglove-layout prints (or with -o writes) a layout for Foxglove's *Layouts -> Import
/// from file*: the grains in 3D (the /particles point cloud if the run has one, else /scene)
/// beside the small-particle fraction at three slices spread over this run's axis and the
/// kinetic energy, plotted against turns.
#[derive(Debug, Parser)]
#[command(name = "granrot-info", version = schemas::VERSION)]
struct Args {
    #[command(flatten)]
    run: cli::RunFiles,
    /// Print as JSON.
    #[arg(long, conflicts_with_all = ["diagnostics", "diagnostics_csv"])]
    json: bool,
    /// Print the diagnostics as an aligned thermo table (columns with units).
    #[arg(long, conflicts_with = "diagnostics_csv")]
    diagnostics: bool,
    /// Print the diagnostics as CSV (header with units, full precision).
    #[arg(long)]
    diagnostics_csv: bool,
    /// Print a Foxglove layout made for this run (JSON).
    #[arg(long, conflicts_with_all = ["json", "diagnostics", "diagnostics_csv"])]
    foxglove_layout: bool,
    /// With --foxglove-layout: write the layout to this file instead.
    #[arg(short, long, value_name = "FILE", requires = "foxglove_layout")]
    output: Option<std::path::PathBuf>,
}

fn applicable(info: &FileInfo) -> Vec<(&'static str, &'static str)> {
    let n = |t: &str| info.message_counts.get(t).copied().unwrap_or(0);
    let mut tools = Vec::new();
    if n(topics::SLICES) > 0 {
        tools.push(("granrot-spacetime", "space-time plot of the slice history"));
        tools.push(("granrot-bands", "bands, Table I counts, wavelength"));
        tools.push(("granrot-merges", "merges, births, drift"));
    }
    if n(topics::FRAME) > 0 {
        tools.push(("granrot-profile", "free-surface profile per species"));
        tools.push(("granrot-render", "pictures of a frame"));
    }
    tools
}

fn run(args: Args) -> Result<()> {
    let rec = args.run.open("granrot-info", &[args.output.as_ref()])?;
    if args.foxglove_layout {
        let chain = rec.chain();
        let present: Vec<&str> = chain
            .message_counts()
            .iter()
            .filter(|(_, n)| **n > 0)
            .map(|(t, _)| t.as_str())
            .collect();
        let text = tools::layout::layout_text(chain.metadata(), &present)?;
        match &args.output {
            Some(path) => tools::output::write_atomic(path, text.as_bytes())?,
            None => cli::print(&text)?,
        }
        return Ok(());
    }
    if args.diagnostics || args.diagnostics_csv {
        return thermo(&args, &rec);
    }
    let info = summarize_chain(rec.chain())?;
    let tools = applicable(&info);
    let text = if args.json {
        let v = json!({
            "path": info.path,
            "file_size": info.file_size,
            "complete": info.complete,
            "readable_bytes": info.readable_bytes,
            "metadata": info.metadata,
            "particle_count": info.particle_count,
            "time_range": info.time_range,
            "span_turns": info.span_turns,
            "message_counts": info.message_counts,
            "mean_frame_bytes": info.mean_frame_bytes,
            "bytes_per_particle_per_frame": info.bytes_per_particle_per_frame,
            "target_turns": info.target_turns,
            "damage": info.damage.iter().map(|d| json!({"offset": d.offset, "reason": d.reason, "lost": d.lost})).collect::<Vec<_>>(),
            "pieces": info.pieces.iter().map(|p| json!({"path": p.path, "file_size": p.file_size, "complete": p.complete, "time_range": p.span, "read_whole": p.read_whole})).collect::<Vec<_>>(),
            "live": info.live.iter().map(|e| json!({"kind": e.kind, "step": e.step, "turn": e.turn, "viewer": e.viewer, "sent": e.sent, "lost": e.lost, "queue_dropped": e.queue_dropped, "detail": e.detail})).collect::<Vec<_>>(),
            "tools": tools.iter().map(|(t, _)| *t).collect::<Vec<_>>(),
        });
        serde_json::to_string_pretty(&v)? + "\n"
    } else {
        let mut s = info.to_string();
        if tools.is_empty() {
            s += "tools       none apply (no slice snapshots and no frames)\n";
        } else {
            s += "tools\n";
            for (t, what) in &tools {
                s += &format!("  {t:<22} {what}\n");
            }
        }
        s
    };
    cli::print(&text)?;
    rec.warn_damage("granrot-info");
    Ok(())
}

/// The thermo table or CSV of the run's diagnostics.
fn thermo(args: &Args, rec: &tools::recording::Recording) -> Result<()> {
    let rows = rec.diagnostics()?;
    let text = if args.diagnostics_csv {
        tools::thermo::csv(&rows)
    } else {
        tools::thermo::table(&rows)
    };
    cli::print(&text)?;
    if !rec.is_complete() {
        cmdline::note!(
            "granrot-info: note: {} is truncated: diagnostics up to its last complete chunk",
            args.run.named().display()
        );
    }
    rec.warn_damage("granrot-info");
    Ok(())
}

fn main() -> std::process::ExitCode {
    cli::finish("granrot-info", run(cli::parse()))
}
