//! granrot-reproduce: runs a tier of Table I, analyses each file and writes the report.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use campaign::reproduce::{self, ReportContext, ReportRow, Tier};
use campaign::runner;
use clap::{Parser, ValueEnum};
use tools::cli;

/// Reproduce the paper's Table I: run a tier of its presets with granrot-sim, analyse every
/// file with the band tracker, and write a markdown report with the paper's entry beside
/// each run, the friction rules checked run by run, and a space-time plot per run.
///
/// Runs whose file in --data is already complete (to the requested turns) are not run again,
/// and a run interrupted after a checkpoint is resumed, so the command can be stopped and
/// restarted. With --report-only nothing is simulated: the report covers the files there.
///
/// Tiers. quick: the 128 × 16 drums A-H, L-N, V and W, 300 turns each by default (about 1.5 h
/// on 2 cores at 4 M particle-steps/s; --turns sets another length). full: all 24 runs of
/// Table I at the paper's lengths (5.0e12 particle-steps; see --plan for the cost).
#[derive(Debug, Parser)]
#[command(version)]
struct Args {
    /// Which runs: quick or full.
    #[arg(long, value_enum, default_value_t = TierArg::Quick)]
    tier: TierArg,
    /// Turns per run, overriding the tier's (quick: 300; full: the paper's).
    #[arg(long, value_name = "TURNS")]
    turns: Option<f64>,
    /// Only these runs of the tier (comma separated ids), run and reported in this order.
    #[arg(long, value_delimiter = ',', value_name = "IDS")]
    runs: Option<Vec<String>>,
    /// Seed of every run's initial state.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Folder of the run files (created if missing).
    #[arg(
        short = 'o',
        long = "data",
        default_value = "repro",
        value_name = "DIR"
    )]
    data: PathBuf,
    /// Where the report is written.
    #[arg(long, default_value = "docs/REPRODUCTION.md", value_name = "FILE")]
    report: PathBuf,
    /// Folder of the report's space-time pictures (PNG), relative paths written into it.
    #[arg(long, default_value = "docs/repro", value_name = "DIR")]
    images: PathBuf,
    /// Runs at a time.
    #[arg(short = 'j', long, default_value_t = 1)]
    jobs: usize,
    /// Worker threads per run; 0 = the machine's cores divided by --jobs.
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// Print the runs and their cost and exit.
    #[arg(long)]
    plan: bool,
    /// Do not simulate; write the report from the files already there.
    #[arg(long)]
    report_only: bool,
    /// Speed the cost estimates of --plan and of the report assume [particle-steps per second
    /// per core]. The default suits the full tier's mix of drums (with two one-thread jobs on
    /// 2 cores, J runs at 5.5e6 and T at 4.8e6 each); the quick tier's 128 x 16 drums run at
    /// about 7.5e6.
    #[arg(long, default_value_t = 4.0e6, value_name = "RATE")]
    speed: f64,
    /// No progress output.
    #[arg(short, long)]
    quiet: bool,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum TierArg {
    Quick,
    Full,
}

fn run(a: Args) -> Result<()> {
    if a.jobs == 0 {
        bail!("--jobs must be at least 1");
    }
    if !(a.speed.is_finite() && a.speed > 0.0) {
        bail!("--speed must be a positive rate in particle-steps per second");
    }
    let tier = match a.tier {
        TierArg::Quick => Tier::Quick,
        TierArg::Full => Tier::Full,
    };
    let runs = reproduce::plan(tier, a.turns, a.seed, a.runs.as_deref(), &a.data)?;
    if a.plan {
        cli::print(&reproduce::cost_table(&runs, a.speed))?;
        return Ok(());
    }
    std::fs::create_dir_all(&a.data)
        .with_context(|| format!("cannot create the data folder {}", a.data.display()))?;
    let mut suite_wall = None;
    if !a.report_only {
        let threads = if a.threads == 0 {
            std::thread::available_parallelism().map_or(1, |n| n.get() / a.jobs)
        } else {
            a.threads
        }
        .max(1);
        let specs: Vec<_> = runs.iter().map(|r| r.spec.clone()).collect();
        let start = Instant::now();
        let outcomes = runner::run_local(&specs, a.jobs, threads, &a.data, !a.quiet)?;
        suite_wall = Some(start.elapsed().as_secs_f64());
        let failed: Vec<String> = outcomes
            .iter()
            .filter(|o| !o.ok)
            .map(|o| format!("{} ({})", o.name, o.message))
            .collect();
        if !failed.is_empty() {
            eprintln!(
                "granrot-reproduce: {} run(s) failed, the report lists them as not run: {}",
                failed.len(),
                failed.join("; ")
            );
        }
    }
    std::fs::create_dir_all(&a.images)
        .with_context(|| format!("cannot create the image folder {}", a.images.display()))?;
    let report_dir = a
        .report
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("."));
    let mut rows = Vec::new();
    for r in runs {
        let state = runner::state(&r.spec);
        // A stopped run is reported too, as far as it got (the report says it is partial).
        let history = runner::history(&r.spec);
        let (analysis, picture) = if history.is_empty() {
            (None, None)
        } else {
            let png = a.images.join(format!("{}-spacetime.png", r.preset.id));
            let analysis = reproduce::analyse(&history, Some(&png))
                .with_context(|| format!("analysing {}", r.spec.output.display()))?;
            (Some(analysis), Some(relative(&png, &report_dir)))
        };
        rows.push(ReportRow {
            run: r,
            state,
            analysis,
            picture,
        });
    }
    let ctx = ReportContext {
        tier,
        // The program by its name, not the path it was started by (e.g. ./target/release/...).
        command: std::env::args()
            .enumerate()
            .map(|(k, s)| {
                if k == 0 {
                    "granrot-reproduce".to_string()
                } else if s.contains(' ') {
                    format!("'{s}'")
                } else {
                    s
                }
            })
            .collect::<Vec<_>>()
            .join(" "),
        data_dir: a.data.clone(),
        commit: git_commit(),
        suite_wall_seconds: suite_wall,
        speed: a.speed,
    };
    let text = reproduce::report(&ctx, &rows);
    if let Some(dir) = a.report.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("cannot create the report folder {}", dir.display()))?;
    }
    tools::output::write_atomic(&a.report, text.as_bytes())?;
    if !a.quiet {
        let done = rows.iter().filter(|r| r.analysis.is_some()).count();
        eprintln!(
            "granrot-reproduce: {done} of {} runs analysed; report written to {}",
            rows.len(),
            a.report.display()
        );
    }
    Ok(())
}

/// `path` relative to `base` when it lies under it (the report links its pictures).
fn relative(path: &std::path::Path, base: &std::path::Path) -> String {
    path.strip_prefix(base)
        .unwrap_or(path)
        .to_string_lossy()
        .into_owned()
}

fn git_commit() -> Option<String> {
    let out = std::process::Command::new("git")
        .args(["rev-parse", "--short", "HEAD"])
        .output()
        .ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

fn main() -> std::process::ExitCode {
    cli::finish("granrot-reproduce", run(cli::parse()))
}
