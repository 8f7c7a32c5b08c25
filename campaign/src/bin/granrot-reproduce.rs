//! granrot-reproduce: runs a tier of Table I, analyses each file and writes the report.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use campaign::reproduce::cluster;
use campaign::reproduce::long::{self, LongContext, LongEntry, Source};
use campaign::reproduce::seeds::{self, SeedEntry, SeedSummary};
use campaign::reproduce::{self, Picture, PlannedRun, ReportContext, ReportRow, Tier};
use campaign::reproduce::{dtcheck, overview};
use campaign::runner::{self, RunState};
use campaign::slurm;
use campaign::sweep::{Plan, SlurmOptions};
use clap::{Parser, ValueEnum};
use tools::chart::Figures;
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
/// on 2 cores at 4 M particle-steps/s; --turns sets another length). long: A (4,300 turns), L
/// (1,600), M (3,500), N (3,800) and W (3,900) at the paper's lengths, and any other run of
/// Table I named in --runs, each with its summary kept (the five: 1.9e11 particle-steps,
/// about 5 h with two one-thread jobs on 2 cores; --plan). full: all 24 runs of Table I at the paper's lengths (5.0e12 particle-steps).
///
/// Reports. quick and full write the whole report (keeping the long tier's and the seed
/// study's sections of the file they replace); long writes only its own section into the
/// report (in place, or appended), with per run the space-time plot, the band count over
/// time, every merge of bands and the verdict once complete ("in progress: N of M turns"
/// before), and keeps each run's summary (<ID>-bands.json, <ID>-merges.json, PNGs) in
/// <images>/long/ so that the section can be rendered again without the run files.
///
/// Seed study. --seeds 1-5 runs the chosen runs once per seed, seed K's into <data>/s<K>/,
/// and writes only the seed-study section (per seed: onset turn, final band count, verdict;
/// their mean and min-max over the complete seeds), with summaries in <images>/seeds/.
#[derive(Debug, Parser)]
#[command(name = "granrot-reproduce", version = schemas::VERSION)]
struct Args {
    /// Which runs: quick, long or full.
    #[arg(long, value_enum, default_value_t = TierArg::Quick)]
    tier: TierArg,
    /// Turns per run, overriding the tier's (quick: 300; long and full: the paper's).
    #[arg(long, value_name = "TURNS")]
    turns: Option<f64>,
    /// Only these runs of the tier (comma separated ids), run and reported in this order.
    #[arg(long, value_delimiter = ',', value_name = "IDS")]
    runs: Option<Vec<String>>,
    /// Seed of every run's initial state.
    #[arg(long, default_value_t = 1, conflicts_with = "seeds")]
    seed: u64,
    /// Seed study: run every chosen run once per seed (e.g. 1-5, or 1,3,7), seed K's files in
    /// <data>/s<K>/, and write the seed-study section of the report.
    #[arg(long, value_name = "SEEDS")]
    seeds: Option<String>,
    /// Time step of the runs this invocation simulates [time units; default: the paper's
    /// 0.005], or `kind`: each run at the step its kind of scene allows by the outcome
    /// ensembles of docs/ACCURACY.md (--ensembles; the strictest of a run's ensembles, one dt
    /// of their sweep lower while fewer than 10 seeds decide a step next to one that changes
    /// an outcome, the paper's where an ensemble is missing). The reports give each run's dt
    /// from its files (a resumed run keeps the dt it started with).
    #[arg(long, value_name = "DT|kind")]
    dt: Option<DtArg>,
    /// Folder of the outcome ensembles that --dt kind and the report's table of all 24 runs
    /// read [default: accuracy-outcomes beside --report, i.e. docs/accuracy-outcomes].
    #[arg(long, value_name = "DIR")]
    ensembles: Option<PathBuf>,
    /// Long tier: also run each preset ID (comma separated) for --check-turns turns at
    /// --check-dt into <data>/dt-check/, and compare them with the same first turns of ID's
    /// long run in <data> (the "dt checks" of the report, each stored as
    /// <images>/long/dt-check-<ID>.json and shown again by later reports).
    #[arg(long, value_name = "IDS", value_delimiter = ',')]
    dt_check: Vec<String>,
    /// Time step of the dt check's run [time units; default: --dt, else the paper's 0.005]:
    /// with the long runs at --dt 0.01, --check-dt 0.005 sets the paper's step beside them.
    #[arg(long, value_name = "DT", requires = "dt_check")]
    check_dt: Option<f64>,
    /// Turns of each dt check [default: 300; at most the long run's length]: the check's run
    /// is that long and the long run is compared over the same turns (a check of 300 turns
    /// is continued from its checkpoint when this grows).
    #[arg(long, value_name = "TURNS", requires = "dt_check")]
    check_turns: Option<f64>,
    /// Folder of the run files (created if missing) [default: repro; repro-long for the long
    /// tier; repro-seeds for a seed study].
    #[arg(short = 'o', long = "data", value_name = "DIR")]
    data: Option<PathBuf>,
    /// Where the report is written.
    #[arg(long, default_value = "docs/REPRODUCTION.md", value_name = "FILE")]
    report: PathBuf,
    /// Folder of the report's pictures and the long tier's and seed study's summaries;
    /// the report links the pictures by paths relative to itself.
    #[arg(long, default_value = "docs/repro", value_name = "DIR")]
    images: PathBuf,
    #[command(flatten)]
    figures: tools::cli::FigureArgs,
    /// Runs at a time.
    #[arg(short = 'j', long, default_value_t = 1)]
    jobs: usize,
    /// Worker threads per run; 0 = the machine's cores divided by --jobs (with --slurm: one
    /// per 2,500 grains of the run, 1-16).
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// Print the runs and their cost and exit.
    #[arg(long)]
    plan: bool,
    /// Do not simulate; write the report from the files already there.
    #[arg(long)]
    report_only: bool,
    /// Speed the cost estimates of --plan and of the report assume [particle-steps per second
    /// per core] [default: 4.0e6; 5.3e6 for the long tier]. 4.0e6 suits the full tier's mix
    /// of drums (with two one-thread jobs on 2 cores, J runs at 5.5e6 and T at 4.8e6 each);
    /// the long tier's 128 x 16 drums ran at 5.3e6 per one-thread job with two jobs on 2
    /// cores (2026-12-17).
    #[arg(long, value_name = "RATE")]
    speed: Option<f64>,
    /// No progress output.
    #[arg(short, long)]
    quiet: bool,
    /// Submit the runs that are neither complete nor queued to Slurm as job arrays (one task
    /// per run, with --threads threads or, by default, one thread per 2,500 grains of the
    /// run (1-16; one array per thread count), each resumed from its checkpoint by the next
    /// submit after a time limit),
    /// instead of running them here; the run files go to <data>/runs/. Then `--status`, and
    /// the report with `--report-only` once they are done. Not with --seeds or --dt-check.
    #[arg(long, conflicts_with_all = ["report_only", "plan", "seeds", "dt_check"])]
    slurm: bool,
    /// The state of every run submitted from <data> (from its files, squeue and sacct).
    #[arg(long, conflicts_with_all = ["slurm", "report_only", "plan"])]
    status: bool,
    /// Slurm partition of the tasks.
    #[arg(long, requires = "slurm")]
    partition: Option<String>,
    /// Time limit of each task (Slurm's forms, e.g. 02:00:00) [default: three times the
    /// slowest run's estimate, at least 10 min]; a run cut by it resumes on the next submit.
    #[arg(long, requires = "slurm")]
    time: Option<String>,
    /// Memory of each task (e.g. 2G).
    #[arg(long, requires = "slurm")]
    mem: Option<String>,
    /// The sbatch program to call.
    #[arg(long, default_value = "sbatch", requires = "slurm")]
    sbatch: String,
    /// With --slurm: write the plan and the job script and print what would be submitted.
    #[arg(long, requires = "slurm")]
    dry_run: bool,
}

/// `--dt`: one step for every run, or each run's kind's.
#[derive(Clone, Copy, Debug)]
enum DtArg {
    Fixed(f64),
    Kind,
}

impl std::str::FromStr for DtArg {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        if s == "kind" {
            return Ok(DtArg::Kind);
        }
        s.parse().map(DtArg::Fixed).map_err(|_| {
            format!("expected a time step such as 0.01, or `kind` for each run's kind's, got `{s}`")
        })
    }
}

impl Args {
    /// Where the outcome ensembles are: --ensembles, or beside the report (as
    /// docs/accuracy-outcomes is beside docs/REPRODUCTION.md).
    fn ensembles_dir(&self) -> PathBuf {
        self.ensembles.clone().unwrap_or_else(|| {
            self.report
                .parent()
                .unwrap_or(Path::new(""))
                .join("accuracy-outcomes")
        })
    }
}

/// Sets the runs' dt as --dt asks; for `kind`, says each run's step and why on stderr
/// unless quiet (and in the plan).
fn apply_dt(runs: &mut [PlannedRun], dt: DtArg, a: &Args) -> Result<()> {
    match dt {
        DtArg::Fixed(dt) => reproduce::set_dt(runs, dt)?,
        DtArg::Kind => {
            let steps = reproduce::set_kind_dt(runs, &a.ensembles_dir())?;
            if !a.quiet || a.plan {
                for (r, k) in runs.iter().zip(&steps) {
                    eprintln!(
                        "granrot-reproduce: {} at dt {}: {}",
                        r.spec.name,
                        k.dt,
                        k.why()
                    );
                }
            }
        }
    }
    Ok(())
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum TierArg {
    Quick,
    Long,
    Full,
}

/// What a request asks for, checked before any work.
struct Request {
    tier: Tier,
    speed: f64,
    seed_study: Option<Vec<u64>>,
    data: PathBuf,
    runs: Vec<PlannedRun>,
    /// Each dt check: the long run it compares with, and the check's own run.
    dt_check: Vec<(PlannedRun, PlannedRun)>,
}

/// Longest run a request may ask for: 25x Table I's longest (Y, 38,000 turns), so that a
/// typo such as 1e300 is refused rather than planned for ever.
const MAX_TURNS: f64 = 1e6;

/// Checks the request and plans its runs; every error here is a refusal before any work.
fn request(a: &Args) -> Result<Request> {
    if a.jobs == 0 {
        bail!("--jobs must be at least 1");
    }
    let tier = match a.tier {
        TierArg::Quick => Tier::Quick,
        TierArg::Long => Tier::Long,
        TierArg::Full => Tier::Full,
    };
    let speed = a
        .speed
        .unwrap_or(if tier == Tier::Long { 5.3e6 } else { 4.0e6 });
    if !(speed.is_finite() && speed > 0.0) {
        bail!("--speed must be a positive rate in particle-steps per second");
    }
    let seed_study = match &a.seeds {
        Some(text) => Some(seeds::parse_seeds(text)?),
        None => None,
    };
    let data = a.data.clone().unwrap_or_else(|| {
        PathBuf::from(match (&seed_study, tier) {
            (Some(_), _) => "repro-seeds",
            (None, Tier::Long) => "repro-long",
            _ => "repro",
        })
    });
    // A tier sent to Slurm keeps its runs in <data>/runs/, beside its plan.
    let run_dir = if a.slurm || a.status || cluster::is_submitted(&data) {
        cluster::runs_dir(&data)
    } else {
        data.clone()
    };
    // Seed K's runs in their own folder, named <ID>-s<K> in logs and the plan.
    let mut runs = Vec::new();
    match &seed_study {
        Some(list) => {
            for &seed in list {
                let dir = seeds::seed_dir(&data, seed);
                for mut r in reproduce::plan(tier, a.turns, seed, a.runs.as_deref(), &dir)? {
                    r.spec.name = format!("{}-s{seed}", r.preset.id);
                    runs.push(r);
                }
            }
        }
        None => runs = reproduce::plan(tier, a.turns, a.seed, a.runs.as_deref(), &run_dir)?,
    }
    if let Some(t) = a.turns
        && t > MAX_TURNS
    {
        bail!("--turns {t:e} is longer than any run this tool plans (at most {MAX_TURNS:e})");
    }
    if let Some(dt) = a.dt {
        apply_dt(&mut runs, dt, a)?;
    }
    // The dt checks: each preset's first turns at --check-dt beside its long run's (in <data>).
    if !a.dt_check.is_empty() && (tier != Tier::Long || seed_study.is_some()) {
        bail!("--dt-check belongs to the long tier (--tier long, without --seeds)");
    }
    let check_turns = a.check_turns.unwrap_or(dtcheck::DT_CHECK_TURNS);
    if !(check_turns.is_finite() && check_turns > 0.0) {
        bail!("--check-turns must be a positive number of turns (got {check_turns})");
    }
    let mut dt_check = Vec::new();
    for id in &a.dt_check {
        let only = [id.clone()];
        let long_run = reproduce::plan(tier, a.turns, a.seed, Some(&only), &data)?.remove(0);
        let mut check = reproduce::plan(
            tier,
            // Never longer than the long run it is compared with (a shorter --turns, a trial
            // of the tier, shortens the check too).
            Some(check_turns.min(long_run.turns)),
            a.seed,
            Some(&only),
            &data.join("dt-check"),
        )?;
        for c in &mut check {
            c.spec.name = format!("{}-dt-check", c.preset.id);
        }
        if let Some(dt) = a.check_dt.map(DtArg::Fixed).or(a.dt) {
            apply_dt(&mut check, dt, a)?;
        }
        dt_check.push((long_run, check.remove(0)));
    }
    Ok(Request {
        tier,
        speed,
        seed_study,
        data,
        runs,
        dt_check,
    })
}

fn run(a: Args) -> Result<()> {
    // Anything wrong with the request is refused (exit 2) before a file is touched.
    let Request {
        tier,
        speed,
        seed_study,
        data,
        runs,
        dt_check,
    } = request(&a).map_err(|e| cli::refused(format!("{e:#}")))?;
    if a.status {
        let plan = Plan::read(&data.join("plan.json"))
            .map_err(|e| anyhow::anyhow!("{e} (nothing was submitted from {})", data.display()))?;
        cli::print(&slurm::status(&plan).table())?;
        return Ok(());
    }
    if a.slurm {
        let options = SlurmOptions {
            partition: a.partition.clone(),
            time: a.time.clone(),
            mem: a.mem.clone(),
            ..SlurmOptions::default()
        };
        let name = format!("reproduce-{:?}", a.tier).to_lowercase();
        // --threads per task; 0 (the local default: the machine's cores) picks each run's
        // from its size on a node.
        let plan = cluster::plan(&name, &data, &runs, a.threads, speed, options)?;
        let me = std::env::current_exe().context("locating granrot-reproduce itself")?;
        let sweep = me.with_file_name(format!("granrot-sweep{}", std::env::consts::EXE_SUFFIX));
        let sim = runner::sim_binary()?;
        let sub = slurm::submit(&plan, &sweep, &sim, &a.sbatch, a.dry_run)?;
        // The sweep's words, but the follow-up command is this tool's.
        let follow = format!("granrot-reproduce --status -o {}", data.display());
        let text = slurm::describe_submission(&plan, &sub, a.dry_run)
            .replace("granrot-sweep status", &follow);
        cli::print(&format!("{text}\n"))?;
        return Ok(());
    }
    if a.plan {
        // The checks are runs too: first, as they are run first.
        let all: Vec<PlannedRun> = dt_check
            .iter()
            .map(|c| c.1.clone())
            .chain(runs.iter().cloned())
            .collect();
        cli::print(&reproduce::cost_table(&all, speed))?;
        return Ok(());
    }
    std::fs::create_dir_all(&data)
        .with_context(|| format!("cannot create the data folder {}", data.display()))?;
    let mut suite_wall = None;
    if !a.report_only {
        let threads = if a.threads == 0 {
            std::thread::available_parallelism().map_or(1, |n| n.get() / a.jobs)
        } else {
            a.threads
        }
        .max(1);
        // The check first: it is short, and its section needs it.
        let specs: Vec<_> = dt_check
            .iter()
            .map(|c| &c.1)
            .chain(&runs)
            .map(|r| r.spec.clone())
            .collect();
        let start = Instant::now();
        let outcomes = runner::run_local(&specs, a.jobs, threads, &data, !a.quiet)?;
        suite_wall = Some(start.elapsed().as_secs_f64());
        let failed: Vec<String> = outcomes
            .iter()
            .filter(|o| !o.ok)
            .map(|o| format!("{} ({})", o.name, o.message))
            .collect();
        if !failed.is_empty() {
            cmdline::note!(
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
    let command = command_line();
    let old = match std::fs::read_to_string(&a.report) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => String::new(),
        Err(e) => return Err(e).with_context(|| format!("cannot read {}", a.report.display())),
    };
    let figures = a.figures.figures();
    let pictures = Pictures {
        images: &a.images,
        report_dir: &report_dir,
        figures: &figures,
    };
    let (text, analysed) = if seed_study.is_some() {
        seed_report(&runs, &data, &pictures, &command, &old)?
    } else if tier == Tier::Long {
        long_report(&runs, &dt_check, &data, &pictures, &command, speed, &old)?
    } else {
        let mut rows = Vec::new();
        for r in runs {
            let state = runner::state(&r.spec);
            // A stopped run is reported too, as far as it got (the report says it is partial).
            let history = runner::history(&r.spec);
            let (analysis, picture) = if history.is_empty() {
                (None, None)
            } else {
                let stem = a.images.join(format!("{}-spacetime", r.preset.id));
                let analysis = reproduce::analyse(&history, Some(Picture::quick(&stem, &figures)))
                    .with_context(|| format!("analysing {}", r.spec.output.display()))?;
                (Some(analysis), Some(pictures.link(&stem)))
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
            command,
            data_dir: data.clone(),
            commit: git_commit(),
            suite_wall_seconds: suite_wall,
            speed,
        };
        let analysed = rows.iter().filter(|r| r.analysis.is_some()).count();
        let text = reproduce::keep_blocks(&old, &reproduce::report(&ctx, &rows));
        (text, (analysed, rows.len()))
    };
    // Every report opens with the table of all 24 runs, from the long tier's summaries.
    // Beside the report, as docs/accuracy-outcomes is beside docs/REPRODUCTION.md.
    let ensembles = a.ensembles_dir();
    let overview = overview::table(&overview::rows(&a.images.join("long"))?, speed, &ensembles);
    let text = reproduce::splice_top(&text, overview::BLOCK, &overview);
    if let Some(dir) = a.report.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("cannot create the report folder {}", dir.display()))?;
    }
    tools::output::write_atomic(&a.report, text.as_bytes())?;
    if !a.quiet {
        cmdline::note!(
            "granrot-reproduce: {} of {} runs analysed; report written to {}",
            analysed.0,
            analysed.1,
            a.report.display()
        );
    }
    Ok(())
}

/// Where a report's pictures go, in which formats, and how the report links them.
struct Pictures<'a> {
    images: &'a Path,
    report_dir: &'a Path,
    figures: &'a Figures,
}

impl Pictures<'_> {
    /// The report's link to the figure `stem` (its first format's file).
    fn link(&self, stem: &Path) -> String {
        relative(&self.figures.linked(stem), self.report_dir)
    }
    fn exists(&self, stem: &Path) -> bool {
        self.figures.linked(stem).exists()
    }
}

/// The report with the long tier's section: each run analysed from its files (and its
/// summary stored under `<images>/long/`), or read back from a stored summary when its files
/// are not here.
fn long_report(
    runs: &[PlannedRun],
    dt_check: &[(PlannedRun, PlannedRun)],
    data: &Path,
    pictures: &Pictures,
    command: &str,
    speed: f64,
    old: &str,
) -> Result<(String, (usize, usize))> {
    let dir = pictures.images.join("long");
    let figures = pictures.figures;
    let mut entries = Vec::new();
    let mut analysed = 0;
    for r in runs {
        let id = &r.preset.id;
        let history = runner::history(&r.spec);
        let st = dir.join(format!("{id}-spacetime"));
        let chart = dir.join(format!("{id}-bands"));
        let result = if history.is_empty() {
            let stored = long::load_for(&dir, r)?;
            // The band-count chart is redrawn from the stored summary (charts change; the
            // summary is what the run files said).
            if let Some((s, _)) = &stored {
                figures.write(&chart, |f| long::count_chart(s, f))?;
            }
            stored.map(|(s, m)| (s, m, Source::Stored))
        } else {
            std::fs::create_dir_all(&dir)
                .with_context(|| format!("cannot create {}", dir.display()))?;
            let (analysis, report) = reproduce::analyse_run(
                &history,
                Some(Picture {
                    stem: &st,
                    figures,
                    size: long::PICTURE,
                }),
            )
            .with_context(|| format!("analysing {}", r.spec.output.display()))?;
            let complete = runner::state(&r.spec) == RunState::Complete;
            let (s, m) = long::summarise(r, &analysis, &report, complete, history.len())?;
            long::store(&dir, &s, &m, figures)?;
            analysed += 1;
            Some((s, m, Source::Files))
        };
        let links = (result.is_some() && pictures.exists(&st) && pictures.exists(&chart))
            .then(|| (pictures.link(&st), pictures.link(&chart)));
        entries.push(LongEntry {
            run: r.clone(),
            result,
            pictures: links,
        });
    }
    // The checks run now replace their stored summaries; the others are shown as stored.
    let mut checks = dtcheck::DtCheck::load_all(&dir)?;
    for (long_run, check) in dt_check {
        let c = run_dt_check(long_run, check, &dir, figures)?;
        checks.retain(|k| k.id != c.id);
        checks.push(c);
    }
    // In the tier's order (A, L, M, N, W), like the runs.
    let order = |id: &str| {
        runs.iter()
            .position(|r| r.preset.id == id)
            .unwrap_or(usize::MAX)
    };
    checks.sort_by(|a, b| order(&a.id).cmp(&order(&b.id)).then(a.id.cmp(&b.id)));
    let ctx = LongContext {
        command: command.to_string(),
        data_dir: data.to_path_buf(),
        summary_dir: dir.to_string_lossy().into_owned(),
        commit: git_commit(),
        speed,
        dt_check: (!checks.is_empty()).then(|| {
            checks
                .iter()
                .map(|c| c.markdown(|name| relative(&dir.join(name), pictures.report_dir)))
                .collect::<Vec<_>>()
                .join("\n")
        }),
    };
    let body = long::section(&ctx, &entries);
    Ok((
        reproduce::splice(old, long::BLOCK, &body),
        (analysed, runs.len()),
    ))
}

/// The dt check from the files of `check` and the first turns of `long_run`'s, stored
/// (summary and both space-time pictures) in `dir`.
fn run_dt_check(
    long_run: &PlannedRun,
    check: &PlannedRun,
    dir: &Path,
    figures: &Figures,
) -> Result<dtcheck::DtCheck> {
    let id = &check.preset.id;
    let mut runs = Vec::new();
    for (run, source) in [(long_run, "long run"), (check, "dt check")] {
        let history = runner::history(&run.spec);
        if history.is_empty() {
            bail!(
                "the dt check needs {}'s files ({}); run it first (without --report-only)",
                source,
                run.spec.output.display()
            );
        }
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
        let stem = format!("dt-check-{id}-{}", source.replace(' ', "-"));
        let (analysis, _) = reproduce::analyse_until(
            &history,
            check.turns,
            Some(Picture::quick(&dir.join(&stem), figures)),
        )
        .with_context(|| format!("analysing {}", run.spec.output.display()))?;
        let name = figures.linked(Path::new(&stem));
        runs.push(dtcheck::DtCheck::run_of(
            &analysis,
            source,
            &name.to_string_lossy(),
        ));
    }
    let c = dtcheck::DtCheck {
        id: id.clone(),
        seed: check.seed,
        turns: check.turns,
        runs,
    };
    c.store(dir)?;
    Ok(c)
}

/// The report with the seed study's section: each seed's run analysed from its files (its
/// summary stored under `<images>/seeds/`), or read back from a stored summary.
fn seed_report(
    runs: &[PlannedRun],
    data: &Path,
    pictures: &Pictures,
    command: &str,
    old: &str,
) -> Result<(String, (usize, usize))> {
    let dir = pictures.images.join("seeds");
    let mut entries = Vec::new();
    let mut analysed = 0;
    for r in runs {
        let history = runner::history(&r.spec);
        let stem = dir.join(format!("{}-s{}-spacetime", r.preset.id, r.seed));
        let (summary, stored) = if history.is_empty() {
            (SeedSummary::load(&dir, &r.preset.id, r.seed)?, true)
        } else {
            std::fs::create_dir_all(&dir)
                .with_context(|| format!("cannot create {}", dir.display()))?;
            let analysis =
                reproduce::analyse(&history, Some(Picture::quick(&stem, pictures.figures)))
                    .with_context(|| format!("analysing {}", r.spec.output.display()))?;
            let complete = runner::state(&r.spec) == RunState::Complete;
            let s = SeedSummary::of(r, &analysis, complete);
            s.store(&dir)?;
            analysed += 1;
            (Some(s), false)
        };
        let picture = (summary.is_some() && pictures.exists(&stem)).then(|| pictures.link(&stem));
        entries.push(SeedEntry {
            run: r.clone(),
            summary,
            stored,
            picture,
        });
    }
    let body = seeds::section(command, data, &entries);
    Ok((
        reproduce::splice(old, seeds::BLOCK, &body),
        (analysed, runs.len()),
    ))
}

/// The command line as a user would type it again: the program by its name, not the path
/// it was started by (e.g. ./target/release/...).
fn command_line() -> String {
    std::env::args()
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
        .join(" ")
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
