//! granrot-scaling: cost against particle count from `granrot-sim bench --json` outputs.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::{Result, bail};
use clap::Parser;
use cmdline::{Align, Table};
use tools::cli;
use tools::output::write_atomic;
use tools::scaling::{self, BenchRow};

/// Time per step against particle count N, from one or more files written by
/// `granrot-sim bench --json` (e.g. one per scene, such as presets A, I, J, T and
/// `--preset T --length 1280`). Prints a table (N, threads, ms per step, ns per
/// particle-step, memory per particle) and, per thread count, the least-squares fit
/// t = c N through the origin (set by the largest scenes) with its worst relative residual:
/// a cost that grows linearly with N has small residuals. --output draws the time per step with the fitted lines
/// beside the cost per particle-step (flat when linear).
#[derive(Debug, Parser)]
#[command(name = "granrot-scaling", version = schemas::VERSION)]
struct Args {
    /// Files holding `granrot-sim bench --json` output (JSON arrays of timing rows).
    #[arg(required = true)]
    bench: Vec<PathBuf>,
    /// Write the chart to this file: .svg, .png or .pdf.
    #[arg(short, long, value_name = "FILE")]
    output: Option<PathBuf>,
    /// Title of the chart.
    #[arg(long, default_value = "wall time per step against N")]
    title: String,
    #[command(flatten)]
    print: cli::PrintArgs,
}

fn run(a: Args) -> Result<()> {
    a.print.install()?;
    let inputs: Vec<&std::path::Path> = a.bench.iter().map(|p| p.as_path()).collect();
    let outputs: Vec<&std::path::Path> = a.output.iter().map(|p| p.as_path()).collect();
    tools::output::check_outputs(&inputs, &outputs)?;
    tools::chart::check_formats(outputs.iter().copied())?;
    let mut rows: Vec<BenchRow> = Vec::new();
    for p in &a.bench {
        // Bounded: an endless input (/dev/zero, a FIFO) is refused, not read into memory.
        let text = schemas::limits::read_to_string(p, schemas::limits::MAX_DESCRIPTION_BYTES)
            .map_err(|e| cli::usage(format!("{}: {e}", p.display())))?;
        rows.extend(scaling::parse(&text, &p.display().to_string())?);
    }
    if rows.is_empty() {
        bail!("the bench files hold no timing rows");
    }
    rows.sort_by_key(|r| (r.threads, r.particles));
    let mut out = String::new();
    let mut table = Table::new([
        ("scene", Align::Left),
        ("N", Align::Right),
        ("threads", Align::Right),
        ("ms/step", Align::Right),
        ("ns/particle-step", Align::Right),
        ("rebuilds/1k", Align::Right),
        ("engine B/p", Align::Right),
        ("peak RSS B/p", Align::Right),
    ]);
    for r in &rows {
        table.row([
            r.scene.clone(),
            r.particles.to_string(),
            r.threads.to_string(),
            format!("{:.3}", r.ms_per_step()),
            format!("{:.1}", r.ns_per_particle_step),
            format!("{:.1}", r.rebuilds_per_1000_steps),
            format!("{:.0}", r.engine_bytes_per_particle),
            format!("{:.0}", r.peak_rss_bytes_per_particle),
        ]);
    }
    out.push_str(&table.text());
    for f in scaling::fits(&rows) {
        writeln!(
            out,
            "fit, {} thread(s), {} scenes: t = {:.1} ns x N per step; worst relative residual {:.1}%",
            f.threads,
            f.rows,
            f.slope * 1e6,
            100.0 * f.worst_relative_residual
        )?;
    }
    if let Some(path) = &a.output {
        let format = tools::chart::Format::of_path(path)?;
        write_atomic(path, &scaling::chart(&rows, &a.title, format)?)?;
    }
    cli::print(&out)?;
    Ok(())
}

fn main() -> std::process::ExitCode {
    let args: Args = cli::parse();
    cli::finish("granrot-scaling", run(args))
}
