//! `granrot-sweep`: plan, run (here or on Slurm), follow and collect a phase-diagram sweep.

use anyhow::{Context, Result, bail};
use campaign::sweep::Plan;
use campaign::{collect, runner, slurm};
use clap::{Args, Parser, Subcommand};
use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;

/// Phase-diagram sweeps of granrot-sim: many runs from one TOML description (a base preset
/// or config, parameters to vary over lists or ranges, seeds per point, turns, what to
/// record), run on this machine or as a Slurm job array, and collected into one table and
/// phase-diagram plots. See docs/SWEEP.md for the description's keys.
///
/// Everything a sweep writes goes into its output folder (the description's `output`, or
/// --out, relative to the current directory; default sweep-<name>): points/<run>.toml (the
/// resolved granrot-sim config of each run), runs/<run>.mcap, logs/<run>.log, plan.json,
/// slurm/ (job script, job ids, task logs) and collect/ (table and plots).
#[derive(Parser, Debug)]
#[command(name = "granrot-sweep", version = schemas::VERSION, about, long_about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Args, Debug, Clone)]
struct Common {
    /// The sweep description (TOML).
    sweep: PathBuf,
    /// Output folder; overrides the description's `output` key.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Speed of one core for cost estimates [particle-steps per second; default: the
    /// description's [cost] speed, else 4e6: one core of two both running jobs, docs/PERFORMANCE.md].
    #[arg(long, value_name = "PS/S")]
    speed: Option<f64>,
}

impl Common {
    fn plan(&self) -> Result<Plan> {
        if let Some(s) = self.speed
            && !(s.is_finite() && s > 0.0)
        {
            bail!("--speed {s}: give a positive number of particle-steps per second");
        }
        Ok(Plan::load(&self.sweep, self.out.as_deref(), self.speed)?)
    }
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Print the runs, their particle counts and their estimated cost in particle-steps and
    /// core-hours (from the speed of one core), with each run's current state.
    Plan {
        #[command(flatten)]
        common: Common,
        /// Runs at a time, for the wall-time estimate.
        #[arg(short = 'j', long, default_value_t = 1)]
        jobs: usize,
        /// Print the plan as JSON instead.
        #[arg(long)]
        json: bool,
    },
    /// Run the sweep on this machine (skipping complete runs, resuming stopped ones).
    Run {
        #[command(flatten)]
        common: Common,
        /// Run here (the only runner of this command; `submit` sends the sweep to Slurm).
        #[arg(long)]
        local: bool,
        /// Runs at a time.
        #[arg(short = 'j', long, default_value_t = 1)]
        jobs: usize,
        /// Worker threads per run [default: the description's `threads`, else 1].
        #[arg(long)]
        threads: Option<usize>,
    },
    /// Submit the runs that are neither complete nor queued to Slurm as one job array
    /// (`sbatch --array`), one task per run; a second submit retries failed and timed-out
    /// runs (a timed-out run resumes from its checkpoint). Task logs: slurm/logs/ and logs/.
    Submit {
        #[command(flatten)]
        common: Common,
        /// Write the configs and the job script, print what would be submitted, submit nothing.
        #[arg(long)]
        dry_run: bool,
        /// The sbatch program to call.
        #[arg(long, default_value = "sbatch")]
        sbatch: String,
    },
    /// The state of every run, from its files, `squeue` and `sacct` (or the job-completion
    /// file when sacct has no data).
    Status {
        #[command(flatten)]
        common: Common,
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Run the band analysis on every finished run and write one table (table.csv,
    /// table.json: parameters, seed, segregated yes/no, initial -> final bands, onset turn,
    /// wavelength [length units], matching Table I run) and a phase diagram (--figures) over two
    /// varied parameters, with Table I outcomes marked. Unfinished runs are listed as such.
    Collect {
        #[command(flatten)]
        common: Common,
        /// Folder for the table and plots [default: <sweep folder>/collect].
        #[arg(short = 'o', long = "output", value_name = "DIR")]
        output: Option<PathBuf>,
        /// Parameter on the plot's x axis [default: the first varied one].
        #[arg(long, requires = "y")]
        x: Option<String>,
        /// Parameter on the plot's y axis [default: the second varied one, or seed].
        #[arg(long, requires = "x")]
        y: Option<String>,
        /// Exit with status 1 unless every run is complete.
        #[arg(long)]
        require_all: bool,
        #[command(flatten)]
        figures: tools::cli::FigureArgs,
    },
    /// Run one run of a written plan (what each Slurm array task calls).
    #[command(hide = true)]
    Task {
        /// plan.json in the sweep folder.
        plan: PathBuf,
        /// The run's index in the plan ($SLURM_ARRAY_TASK_ID).
        index: usize,
    },
}

fn main() -> ExitCode {
    let cli: Cli = tools::cli::parse();
    match real_main(cli) {
        Ok(code) => code,
        Err(e) => {
            cmdline::note!("granrot-sweep: error: {}", one_line(&format!("{e:#}")));
            ExitCode::from(2)
        }
    }
}

/// `text` with its control characters escaped (`\n`, `\u{1b}`), so that an error naming a
/// path with a line break in it still prints as one line.
fn one_line(text: &str) -> String {
    text.chars()
        .map(|c| {
            if c.is_control() {
                c.escape_default().to_string()
            } else {
                c.to_string()
            }
        })
        .collect()
}

fn real_main(cli: Cli) -> Result<ExitCode> {
    match cli.command {
        Command::Plan { common, jobs, json } => {
            let plan = common.plan()?;
            if json {
                cmdline::out!("{}", serde_json::to_string_pretty(&plan)?)?;
            } else {
                cmdline::print(&plan.table(jobs))?;
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Run {
            common,
            local,
            jobs,
            threads,
        } => {
            if !local {
                bail!(
                    "say where to run: `granrot-sweep run SWEEP --local -j N` runs here; `granrot-sweep submit SWEEP` sends it to Slurm"
                );
            }
            if jobs == 0 {
                bail!("-j 0: give at least 1 run at a time");
            }
            let plan = common.plan()?;
            let threads = threads.unwrap_or(plan.threads);
            if threads == 0 {
                bail!("--threads 0: give at least 1 thread per run");
            }
            plan.write().context("writing the run configs")?;
            let specs = plan.specs();
            let todo = specs
                .iter()
                .filter(|s| runner::state(s) != runner::RunState::Complete)
                .count();
            cmdline::note!(
                "granrot-sweep: {}: {} runs, {} to run, {} at a time with {} threads each; logs in {}",
                plan.name,
                specs.len(),
                todo,
                jobs,
                threads,
                plan.log_dir().display()
            );
            let outcomes = runner::run_local(&specs, jobs, threads, &plan.log_dir(), true)?;
            let mut failed = 0;
            for o in &outcomes {
                if !o.ok {
                    cmdline::note!("granrot-sweep: {} FAILED: {}", o.name, o.message);
                }
                failed += usize::from(!o.ok);
            }
            let skipped = outcomes.iter().filter(|o| o.skipped).count();
            cmdline::note!(
                "granrot-sweep: {} complete ({} already were), {} not complete",
                outcomes.len() - failed,
                skipped,
                failed
            );
            Ok(if failed == 0 {
                ExitCode::SUCCESS
            } else {
                ExitCode::FAILURE
            })
        }
        Command::Submit {
            common,
            dry_run,
            sbatch,
        } => {
            let plan = common.plan()?;
            let me = std::env::current_exe().context("locating granrot-sweep itself")?;
            let sim = runner::sim_binary()?;
            let sub = slurm::submit(&plan, &me, &sim, &sbatch, dry_run)?;
            cmdline::out!("{}", slurm::describe_submission(&plan, &sub, dry_run))?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Status { common, json } => {
            let plan = common.plan()?;
            let st = slurm::status(&plan);
            if json {
                cmdline::out!("{}", serde_json::to_string_pretty(&st)?)?;
            } else {
                cmdline::print(&st.table())?;
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Collect {
            common,
            output,
            x,
            y,
            require_all,
            figures,
        } => {
            let plan = common.plan()?;
            let rows = collect::collect(&plan, std::io::stderr().is_terminal())?;
            let out = output.unwrap_or_else(|| plan.dir.join("collect"));
            let axes = x.as_deref().zip(y.as_deref());
            let w = collect::write(&plan, &rows, &out, axes, &figures.figures())?;
            for r in &rows {
                cmdline::out!("{}", collect::row_line(r))?;
            }
            let done = rows.iter().filter(|r| r.bands.is_some()).count();
            let seg = rows.iter().filter(|r| r.segregated == Some(true)).count();
            cmdline::out!(
                "{done} of {} runs complete, {seg} segregated; wrote {} and {}{}",
                rows.len(),
                w.csv.display(),
                w.json.display(),
                w.plots
                    .iter()
                    .map(|p| format!(", {}", p.display()))
                    .collect::<String>()
            )?;
            Ok(if require_all && done < rows.len() {
                ExitCode::FAILURE
            } else {
                ExitCode::SUCCESS
            })
        }
        Command::Task { plan, index } => {
            let plan = Plan::read(&plan)?;
            let point = plan.points.get(index).with_context(|| {
                format!(
                    "index {index} is not in the plan ({} runs, 0-{})",
                    plan.points.len(),
                    plan.points.len().saturating_sub(1)
                )
            })?;
            let sim = runner::sim_binary()?;
            let o = runner::run_one(
                &plan.spec(point),
                plan.threads_of(point),
                &plan.log_dir(),
                &sim,
            )?;
            cmdline::note!(
                "granrot-sweep task {index} ({}): {} in {:.0} s: {}",
                o.name,
                if o.ok { "ok" } else { "FAILED" },
                o.wall_seconds,
                o.message
            );
            Ok(if o.ok {
                ExitCode::SUCCESS
            } else {
                ExitCode::FAILURE
            })
        }
    }
}
