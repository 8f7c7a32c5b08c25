//! granrot-accuracy: run the speed-against-accuracy study and write its table and charts;
//! `granrot-accuracy outcomes`: the segregation outcomes over seed ensembles.

use accuracy::outcomes::{OutcomeOptions, RunId, Scene};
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
/// docs/ACCURACY.md) and accuracy-{error-vs-cost,skin,precision,stability,energy}.png
/// (--figures svg or png,svg for SVG).
/// Reduced units: length = small diameter, time with g = 5. The full study takes about
/// 10-20 minutes on one core; --quick under a minute.
///
/// `granrot-accuracy outcomes --help`: the outcome ensembles (onset, band count, wavelength,
/// contrast over seeds, against dt, f32 and skin).
#[derive(Parser, Debug)]
#[command(
    name = "granrot-accuracy",
    version = schemas::VERSION,
    about,
    long_about,
    args_conflicts_with_subcommands = true
)]
struct Args {
    #[command(subcommand)]
    command: Option<Command>,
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
    #[command(flatten)]
    figures: tools::cli::FigureArgs,
    /// No progress bar
    #[arg(short, long)]
    quiet: bool,
}

#[derive(clap::Subcommand, Debug)]
enum Command {
    Outcomes(OutcomeArgs),
}

/// Segregation outcomes against the speed settings over seed ensembles.
///
/// Runs a segregating scene (A: preset A's cross-section, D = 16, periodic, L = --length)
/// and a control that stays mixed (F: preset F's friction coefficients, same geometry) from
/// each seed's own initial state, for each setting: the dt sweep in f64 at skin 0.4 (the
/// smallest dt is the reference), f32 at dt 0.005 (--f32-dts for others) and other skins at dt 0.005 (a control:
/// it must change nothing). Per run, from its slice concentrations (every 0.1 turn) and the
/// band tracker of granrot-bands: onset turn (the band count stays non-zero for 10 turns
/// from it; censored at the run's length), band count at fixed turns, wavelength (length
/// units = small diameters), contrast (std. dev. of the slice small fraction over the last
/// turn) and cost (CPU core-seconds per turn, the engine on one thread). Per setting: mean
/// and seed-to-seed standard deviation; the rule (docs/ACCURACY.md) names the cheapest
/// setting that keeps every outcome within the pooled seed spread of the reference.
///
/// Each finished run is written as --out/runs/<scene>-L<L>-T<turns>-<setting>-seed<k>.json;
/// a rerun skips runs whose file exists, so it resumes, and parts (--scenes, --settings,
/// --seeds) can run one after another or in separate processes into the same folder.
/// After every run --out/table.md, summary.json and outcomes.png (--figures) are rewritten from all the
/// records there. The full study (2 scenes x 9 settings x 5 seeds x 150 turns, 2,288
/// grains) is 6.2e10 particle-steps (--plan): about 2.6 core-hours at the 6.5 M
/// particle-steps per CPU second measured on one thread.
#[derive(clap::Args, Debug)]
struct OutcomeArgs {
    /// Output folder (runs/ inside holds one JSON per finished run)
    #[arg(short, long, default_value = "accuracy-outcomes")]
    out: PathBuf,
    /// Cylinder length L, periodic [small diameters; L = 64 gives 2,330 grains]
    #[arg(long, default_value_t = 64.0)]
    length: f64,
    /// Turns per run (a turn is 2 pi / Omega = 12.57 time units)
    #[arg(long, default_value_t = 150.0)]
    turns: f64,
    /// Seeds: N (1..=N), A-B, or a list A,B,C
    #[arg(long, default_value = "5")]
    seeds: String,
    /// Scenes: runs of Table I, comma separated (A segregates, F is the control that stays
    /// mixed; L, R, P, Q, J, U, V: one kind of scene each, judged against its own reference)
    #[arg(long, default_value = "A,F")]
    scenes: String,
    /// dt values of the sweep (f64, skin 0.4; the smallest is the reference) [time units]
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "0.0025,0.005,0.0075,0.01,0.0125,0.015,0.02"
    )]
    dts: Vec<f64>,
    /// Skins measured at dt 0.005 besides 0.4 [length units; none: --skins ""]
    #[arg(long, value_delimiter = ',', default_value = "0.8")]
    skins: Vec<String>,
    /// dts at which f32 is measured beside the f64 sweep (each must be one of --dts)
    /// [time units]
    #[arg(long, value_delimiter = ',', default_value = "0.005")]
    f32_dts: Vec<f64>,
    /// Leave out f32 (as --f32-dts "")
    #[arg(long)]
    no_f32: bool,
    /// Turns the band count is read at [default: turns/3, 2 turns/3, turns]
    #[arg(long, value_delimiter = ',')]
    count_turns: Option<Vec<f64>>,
    /// Run only these settings (keys as in the file names: dt0.005, dt0.005-f32,
    /// dt0.005-skin0.8; comma separated); the report still uses every record in --out
    #[arg(long, value_delimiter = ',')]
    settings: Option<Vec<String>>,
    /// Start no new run after this many minutes of wall time (the one running finishes)
    #[arg(long, value_name = "MINUTES", value_parser = tools::cli::positive_finite)]
    budget: Option<f64>,
    /// Also record each run's MCAP file into this folder (for granrot-bands & co.)
    #[arg(long, value_name = "DIR")]
    record: Option<PathBuf>,
    /// Run nothing: print the plan (runs not recorded yet, particle-steps)
    #[arg(long)]
    plan: bool,
    /// Run nothing: rewrite table.md, summary.json and the outcomes chart from --out/runs
    #[arg(long)]
    report_only: bool,
    #[command(flatten)]
    figures: tools::cli::FigureArgs,
    /// No progress bar
    #[arg(short, long)]
    quiet: bool,
}

/// `5` = 1..=5, `3-7`, `1,4,9`.
fn parse_seeds(s: &str) -> anyhow::Result<Vec<u64>> {
    let s = s.trim();
    let v: Vec<u64> = if let Some((a, b)) = s.split_once('-') {
        (a.trim().parse()?..=b.trim().parse()?).collect()
    } else if s.contains(',') {
        s.split(',')
            .map(|x| x.trim().parse())
            .collect::<Result<_, _>>()?
    } else {
        (1..=s.parse::<u64>()?).collect()
    };
    anyhow::ensure!(!v.is_empty(), "no seeds in {s:?}");
    Ok(v)
}

fn outcome_options(a: &OutcomeArgs) -> anyhow::Result<OutcomeOptions> {
    let skins = a
        .skins
        .iter()
        .filter(|s| !s.trim().is_empty())
        .map(|s| s.trim().parse::<f64>())
        .collect::<Result<Vec<_>, _>>()
        .context("--skins")?;
    let o = OutcomeOptions {
        length: a.length,
        turns: a.turns,
        seeds: parse_seeds(&a.seeds).context("--seeds")?,
        scenes: a
            .scenes
            .split(',')
            .map(Scene::parse)
            .collect::<Result<_, _>>()?,
        dts: a.dts.clone(),
        f32_dts: if a.no_f32 {
            Vec::new()
        } else {
            a.f32_dts.clone()
        },
        skins,
        count_turns: a.count_turns.clone().unwrap_or_else(|| {
            [1.0, 2.0, 3.0]
                .iter()
                .map(|k| (k * a.turns / 3.0 * 1e6).round() / 1e6)
                .collect()
        }),
        ..OutcomeOptions::full()
    };
    o.validate()?;
    if let Some(keys) = &a.settings {
        let known: Vec<String> = o.settings().iter().map(|s| s.key()).collect();
        for k in keys {
            anyhow::ensure!(
                known.contains(k),
                "--settings: {k:?} is none of {}",
                known.join(", ")
            );
        }
    }
    Ok(o)
}

fn outcomes(a: &OutcomeArgs) -> anyhow::Result<()> {
    use accuracy::outcomes as oc;
    let opts = outcome_options(a)?;
    let only = |r: &RunId| {
        a.settings
            .as_ref()
            .is_none_or(|k| k.contains(&r.setting.key()))
    };
    let todo = oc::pending(&a.out, &opts, &only);
    let steps: u64 = todo.iter().map(|r| opts.steps(r)).sum();
    if a.plan || a.report_only {
        if a.plan {
            let n = opts
                .scenes
                .first()
                .map(|s| model::Engine::<f64>::new(&s.config(opts.length, 0.1, 1)))
                .transpose()?
                .map_or(0, |e| e.len());
            let mut text = format!(
                "{} runs to do of {} planned; {} grains; {} steps, {:.2e} particle-steps\n",
                todo.len(),
                opts.plan().len(),
                n,
                steps,
                steps as f64 * n as f64
            );
            for r in &todo {
                text.push_str(&format!("  {}\n", r.file_name(&opts)));
            }
            tools::cli::print(&text)?;
        }
        if a.report_only {
            for f in oc::write_report(&a.out, &opts, &a.figures.figures())? {
                cmdline::note!("  {}", f.display());
            }
        }
        return Ok(());
    }
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    if let Some(d) = &a.record {
        std::fs::create_dir_all(d).with_context(|| format!("creating {}", d.display()))?;
    }
    let mut progress = Bar::new(steps, a.quiet);
    let start = std::time::Instant::now();
    for (k, r) in todo.iter().enumerate() {
        if a.budget
            .is_some_and(|m| start.elapsed().as_secs_f64() > 60.0 * m)
        {
            cmdline::note!(
                "granrot-accuracy outcomes: budget of {} min used; {} runs left (rerun to continue)",
                a.budget.unwrap_or_default(),
                todo.len() - k
            );
            break;
        }
        let name = r.file_name(&opts);
        progress.stage(&format!("{}/{} {name}", k + 1, todo.len()));
        let mcap = a
            .record
            .as_ref()
            .map(|d| d.join(name.replace(".json", ".mcap")));
        let rec = oc::run_one(&opts, r, mcap.as_deref(), &mut progress)?;
        let p = oc::save(&a.out, &opts, &rec)?;
        oc::write_report(&a.out, &opts, &a.figures.figures())?;
        let line = match &rec.outcomes {
            Some(o) => format!(
                "{}: onset {:?}, bands {:?}, wavelength {:?}, contrast {:.3}; {:.2} CPU s/turn ({:.2} M particle-steps/CPU s)",
                p.display(),
                o.onset_turn,
                o.counts_at.iter().map(|c| c.1).collect::<Vec<_>>(),
                o.wavelength.map(|w| (w * 100.0).round() / 100.0),
                o.contrast,
                rec.cpu_seconds_per_turn,
                rec.particle_steps_per_cpu_second / 1e6
            ),
            None => format!(
                "{}: unstable: {}",
                p.display(),
                rec.unstable.as_deref().unwrap_or("")
            ),
        };
        match &progress.0 {
            Some(b) => b.println(line),
            None => cmdline::note!("{line}"),
        }
    }
    if let Some(b) = &progress.0 {
        b.finish_and_clear();
    }
    for f in oc::write_report(&a.out, &opts, &a.figures.figures())? {
        cmdline::note!("  {}", f.display());
    }
    Ok(())
}

struct Bar(Option<ProgressBar>);

impl Bar {
    /// The bar of the study and of the ensembles, over `steps` (none when `quiet`).
    fn new(steps: u64, quiet: bool) -> Self {
        Bar((!quiet).then(|| {
            let b = ProgressBar::new(steps);
            b.set_style(
                ProgressStyle::with_template(
                    "{elapsed_precise} [{bar:40}] {percent}% steps, eta {eta} {msg}",
                )
                .expect("valid template")
                .progress_chars("=> "),
            );
            b
        }))
    }
}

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
        cmdline::note!("granrot-accuracy: {e:#}");
        std::process::exit(2);
    }
}

fn run() -> anyhow::Result<()> {
    let a: Args = tools::cli::parse();
    if let Some(Command::Outcomes(o)) = &a.command {
        return outcomes(o);
    }
    if let Some(src) = &a.redraw {
        let report = accuracy::study::output::read_results(src)?;
        // Read fully before writing: --out may be the folder it came from.
        let files = accuracy::study::output::write_all(&report, &a.out, &a.figures.figures())?;
        if !a.quiet {
            cmdline::note!("redrew from {}:", src.display());
            for f in files {
                cmdline::note!("  {}", f.display());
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
    let mut progress = Bar::new(0, a.quiet);
    let report = accuracy::study::run(&opts, &mut progress)?;
    if let Some(b) = &progress.0 {
        b.finish_and_clear();
    }
    let files = accuracy::study::output::write_all(&report, &a.out, &a.figures.figures())?;
    if !a.quiet {
        cmdline::note!(
            "{} grains, {} settings, {:.0} s; wrote:",
            report.particles,
            report.rows.len(),
            report.wall_seconds
        );
        for f in files {
            cmdline::note!("  {}", f.display());
        }
    }
    let c = &report.choice;
    cmdline::out!(
        "chosen: dt {:?}, skin {}, arithmetic {:?}, precision {:?}; stability limit {:?} (first unusable {:?}); drift exponent {:?}",
        c.dt,
        c.skin,
        c.arithmetic,
        c.precision,
        c.stability_limit,
        c.first_unusable,
        report.drift_fit.map(|f| f.exponent)
    )?;
    Ok(())
}
