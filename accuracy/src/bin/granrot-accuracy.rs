//! granrot-accuracy: run the speed-against-accuracy study and write its table and charts.

use accuracy::study::{Progress, StudyOptions};
use anyhow::Context;
use clap::Parser;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;

/// Speed against accuracy: sweep dt, the neighbour skin, f32/f64 arithmetic and
/// the frame precision on preset A's cross-section with a shorter axis (L = 32 periodic,
/// about 1,170 grains; --quick: L = 8), settled once and then run from the same state for each
/// setting. Measures cost (particle-steps per second and simulated turns per hour, timed
/// interleaved on one thread, median of the repeats) and the error against the reference
/// (smallest dt, f64) of the granular temperature, rotational energy, surface slope, max and
/// mean overlap and axial variance growth; scans dt for the stability limit; audits energy
/// with dissipation off (fitted dt exponent) and the wall-power/dissipation balance.
///
/// Writes into --out: results.json, settings.csv, table.md (the tables of
/// docs/ACCURACY.md) and accuracy-{error-vs-cost,skin,precision,stability,energy}.png.
/// Reduced units: length = small diameter, time with g = 5. The full study takes about
/// 10-20 minutes on one core; --quick under a minute.
#[derive(Parser, Debug)]
#[command(version, about, long_about)]
struct Args {
    /// Output folder (created if missing; its files are overwritten)
    #[arg(short, long, default_value = "accuracy-out")]
    out: PathBuf,
    /// The small, fast study (L = 8, fractions of a turn; for tests and trying it out)
    #[arg(long)]
    quick: bool,
    /// Turns each setting is measured over [default 5; quick 0.4]
    #[arg(long)]
    measure_turns: Option<f64>,
    /// Interleaved timing repeats per setting [default 3; quick 1]
    #[arg(long)]
    repeat: Option<usize>,
    /// Cylinder length L of the scene [length units; default 32; quick 8]
    #[arg(long)]
    length: Option<f64>,
    /// Run nothing: redraw the tables and charts into --out from the results.json of an
    /// earlier study (e.g. after a change to the charts)
    #[arg(long, value_name = "RESULTS.json")]
    redraw: Option<PathBuf>,
    /// No progress bar
    #[arg(short, long)]
    quiet: bool,
}

struct Bar(Option<ProgressBar>);

impl Progress for Bar {
    fn start(&mut self, total: u64) {
        if let Some(b) = &self.0 {
            b.set_length(total);
        }
    }
    fn stage(&mut self, what: &str) {
        if let Some(b) = &self.0 {
            b.set_message(what.to_string());
        }
    }
    fn advance(&mut self, steps: u64) {
        if let Some(b) = &self.0 {
            b.inc(steps);
        }
    }
}

fn main() {
    if let Err(e) = run() {
        eprintln!("granrot-accuracy: {e:#}");
        std::process::exit(2);
    }
}

fn run() -> anyhow::Result<()> {
    let a = Args::parse();
    if let Some(src) = &a.redraw {
        let report = accuracy::output::read_results(src)?;
        // Read fully before writing: --out may be the folder it came from.
        let files = accuracy::output::write_all(&report, &a.out)?;
        if !a.quiet {
            eprintln!("redrew from {}:", src.display());
            for f in files {
                eprintln!("  {}", f.display());
            }
        }
        return Ok(());
    }
    let mut opts = if a.quick {
        StudyOptions::quick()
    } else {
        StudyOptions::full()
    };
    if let Some(t) = a.measure_turns {
        opts.measure_turns = t;
    }
    if let Some(r) = a.repeat {
        opts.repeats = r;
    }
    if let Some(l) = a.length {
        opts.scene = StudyOptions::scene(l);
    }
    opts.validate()
        .context("check --measure-turns, --repeat and --length")?;
    let bar = (!a.quiet).then(|| {
        let b = ProgressBar::new(0);
        b.set_style(
            ProgressStyle::with_template(
                "{elapsed_precise} [{bar:40}] {percent}% steps, eta {eta} {msg}",
            )
            .expect("valid template")
            .progress_chars("=> "),
        );
        b
    });
    let mut progress = Bar(bar);
    let report = accuracy::study::run(&opts, &mut progress)?;
    if let Some(b) = &progress.0 {
        b.finish_and_clear();
    }
    let files = accuracy::output::write_all(&report, &a.out)?;
    if !a.quiet {
        eprintln!(
            "{} grains, {} settings, {:.0} s; wrote:",
            report.particles,
            report.rows.len(),
            report.wall_seconds
        );
        for f in files {
            eprintln!("  {}", f.display());
        }
    }
    let c = &report.choice;
    println!(
        "chosen: dt {:?}, skin {}, arithmetic {:?}, precision {:?}; stability limit {:?} (first unusable {:?}); drift exponent {:?}",
        c.dt,
        c.skin,
        c.arithmetic,
        c.precision,
        c.stability_limit,
        c.first_unusable,
        report.drift_fit.map(|f| f.exponent)
    );
    Ok(())
}
