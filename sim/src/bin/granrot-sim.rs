//! `granrot-sim`: run a rotating-drum simulation (a Table I preset or any parameter set).

use anyhow::{Context, Result};
use clap::{Args, Parser, Subcommand};
use sim::engine::Engine;
use sim::live::{self, LiveServer};
use sim::params::{Arithmetic, Ends, InitialState, RunConfig};
use sim::progress::{Progress, hms};
use sim::real::Real;
use sim::record::{self, Recorder, ResumePoint};
use sim::run::{self, Fanout, Observer};
use sim::{SimError, init, presets};
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// Simulate a binary granular mixture tumbling in a horizontal rotating cylinder, with the
/// discrete-particle model of D. C. Rapaport, Phys. Rev. E 65, 061306 (2002).
///
/// Reduced units throughout: length = nominal small-particle diameter, mass = d³, time such
/// that g = 5. A turn is 2π/Ω time units = 2π/(Ω·dt) steps (2,513 steps for Ω = 0.5,
/// dt = 0.005). Parameters come from a preset (--preset), then a TOML file (--config), then
/// the flags below, each overriding the one before.
#[derive(Parser, Debug)]
#[command(
    name = "granrot-sim",
    version = schemas::VERSION,
    about,
    long_about,
    args_conflicts_with_subcommands = true
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    #[command(flatten)]
    run: RunArgs,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// List the 24 presets of Table I with the particle count our filling rule gives.
    Presets {
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Time the engine on presets from a settled bed (settling is not timed) and print
    /// particle-steps per second, ns per particle-step, neighbour rebuilds per 1,000 steps,
    /// contacts per particle and memory per particle.
    Bench(BenchArgs),
}

/// When `bench` rebuilds the neighbour list.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
enum Trigger {
    /// Past the half-skin test, only when a pair missing from the list may reach contact.
    Local,
    /// As soon as some grain moved half the skin.
    Usual,
}

#[derive(Args, Debug)]
struct BenchArgs {
    /// Presets to time, comma separated (or `small`: a 10 x 12 drum for a quick check).
    #[arg(long, default_value = "A,J,T", value_delimiter = ',')]
    preset: Vec<String>,
    /// Thread counts to time, comma separated.
    #[arg(long, default_value = "1,2", value_delimiter = ',')]
    threads: Vec<usize>,
    /// Steps to settle the bed before timing (drum turning) [default 4000 = 1.6 turns].
    #[arg(long, default_value_t = 4000)]
    settle: u64,
    /// Timed steps per measurement.
    #[arg(long, default_value_t = 2000)]
    steps: u64,
    /// Repeat each measurement this many times and report the median.
    #[arg(long, default_value_t = 3)]
    repeat: usize,
    /// Neighbour-list skin override [length units].
    #[arg(long)]
    skin: Option<f64>,
    /// Cylinder length L of every timed scene instead of its preset's [length units]; the
    /// scene is then named e.g. `T@L1280`. With the preset's D this scales N in proportion,
    /// e.g. `--preset T --length 1280` for a drum of about 250,000 grains.
    #[arg(long)]
    length: Option<f64>,
    /// Cylinder diameter D of every timed scene instead of its preset's [length units].
    #[arg(long)]
    diameter: Option<f64>,
    /// Arithmetic of the engine: f64 or f32.
    #[arg(long, default_value = "f64")]
    arithmetic: Arithmetic,
    /// Renumber the settled bed's particles at random before timing (scene `ID+shuffled`):
    /// the memory order of a bed that has tumbled for many turns, unlike a fresh lattice's.
    #[arg(long)]
    shuffle: bool,
    /// Re-sort the particle arrays by cell every K neighbour-list builds; 0 never does.
    #[arg(long, value_name = "K", default_value_t = sim::engine::REARRANGE_EVERY)]
    rearrange_every: u64,
    /// Run the pair pass as a wavefront of blocks of about P particles (0: three sweeps over
    /// the drum). Default: blocks of 8,192 from 131,072 particles on, sweeps below. Results
    /// are the same bits either way; only the speed changes.
    #[arg(long, value_name = "P")]
    pair_block: Option<usize>,
    /// When to rebuild the neighbour list: `local` keeps it past the usual test (some grain
    /// moved half the skin) while no pair it misses can reach contact; `usual` rebuilds at
    /// once. Results are the same bits either way; only the number of builds changes.
    #[arg(long, value_enum, default_value = "local")]
    trigger: Trigger,
    /// Instead of timing each setting alone, compare two settings that give the same bits
    /// on one trajectory, in alternate segments (the host's slow drifts fall on both alike):
    /// `trigger` (usual against local rebuild trigger) or `pair-block` (three sweeps
    /// against a wavefront of --pair-block P particles, 8,192 by default). Prints the
    /// median speed ratio of the pairs of segments and the builds per 1,000 steps.
    #[arg(long, value_enum, value_name = "WHAT")]
    compare: Option<CompareArg>,
    /// Pairs of segments of --compare.
    #[arg(long, default_value_t = 16, value_name = "N")]
    pairs: usize,
    /// Steps per segment of --compare (a second or two of work pairs up the slow drifts).
    #[arg(long, default_value_t = 120, value_name = "STEPS")]
    segment: u64,
    /// Print JSON instead of a table.
    #[arg(long)]
    json: bool,
}

#[derive(Clone, Copy, Debug, clap::ValueEnum)]
enum CompareArg {
    Trigger,
    PairBlock,
}

#[derive(Args, Debug)]
struct RunArgs {
    /// Start from run ID of the paper's Table I (A-Y; see `granrot-sim presets`).
    #[arg(long, short = 'p', value_name = "ID")]
    preset: Option<String>,
    /// Read parameters from a TOML file (keys as the long flags, with underscores; recording
    /// settings in a [record] table). Unknown keys are refused.
    #[arg(long, short = 'c', value_name = "FILE")]
    config: Option<PathBuf>,
    /// Record the run into this MCAP file (overwritten if it exists).
    #[arg(long, short = 'o', value_name = "FILE.mcap")]
    output: Option<PathBuf>,
    /// Continue the run recorded in FILE from its last checkpoint, bit-identically. Its
    /// parameters are used; --turns sets the turn at which the continued run ends (default:
    /// the original length), and threads and recording settings may be changed.
    #[arg(long, value_name = "FILE.mcap")]
    resume: Option<PathBuf>,
    /// Print the final configuration as TOML and exit without running.
    #[arg(long)]
    print_config: bool,
    /// No progress bar or summary on stderr.
    #[arg(long, short = 'q')]
    quiet: bool,

    /// Cylinder length L [length units; default 128].
    #[arg(long, allow_hyphen_values = true, help_heading = "Container")]
    length: Option<f64>,
    /// Cylinder diameter D [length units; default 16].
    #[arg(long, allow_hyphen_values = true, help_heading = "Container")]
    diameter: Option<f64>,
    /// Cylinder angular velocity Ω [rad per time unit; default 0.5].
    #[arg(long, allow_hyphen_values = true, help_heading = "Container")]
    omega: Option<f64>,
    /// Cylinder ends: periodic or capped [default periodic].
    #[arg(long, allow_hyphen_values = true, help_heading = "Container")]
    ends: Option<Ends>,

    /// Initial FCC number density ρ [particles per unit volume; default 0.3].
    #[arg(long, allow_hyphen_values = true, help_heading = "Particles")]
    density: Option<f64>,
    /// Nominal big-particle diameter b [small = 1; default 1.3].
    #[arg(long, allow_hyphen_values = true, help_heading = "Particles")]
    big: Option<f64>,
    /// Initial state: mixed or segregated [default mixed].
    #[arg(long, allow_hyphen_values = true, help_heading = "Particles")]
    init: Option<InitialState>,
    /// Diameters uniform in [d − spread, d] [default 0.2].
    #[arg(long, allow_hyphen_values = true, help_heading = "Particles")]
    spread: Option<f64>,
    /// Speed of the random initial velocities [default 0.5].
    #[arg(long, allow_hyphen_values = true, help_heading = "Particles")]
    init_speed: Option<f64>,
    /// Seed of the initial state [default 1].
    #[arg(long, allow_hyphen_values = true, help_heading = "Particles")]
    seed: Option<u64>,

    /// Sliding friction γ_s big-big [default 10].
    #[arg(long, allow_hyphen_values = true, help_heading = "Friction")]
    gamma_bb: Option<f64>,
    /// Sliding friction γ_s small-small [default 2].
    #[arg(long, allow_hyphen_values = true, help_heading = "Friction")]
    gamma_ss: Option<f64>,
    /// Sliding friction γ_s big-wall [default 10].
    #[arg(long, allow_hyphen_values = true, help_heading = "Friction")]
    gamma_bw: Option<f64>,
    /// Sliding friction γ_s small-wall [default 2].
    #[arg(long, allow_hyphen_values = true, help_heading = "Friction")]
    gamma_sw: Option<f64>,
    /// Normal damping γ_n [default 5].
    #[arg(long, allow_hyphen_values = true, help_heading = "Friction")]
    gamma_n: Option<f64>,
    /// Gravity g along −z [default 5].
    #[arg(long, allow_hyphen_values = true, help_heading = "Friction")]
    gravity: Option<f64>,
    /// Moment-of-inertia factor κ, I = κ m d²/2 [default 0.2, solid sphere].
    #[arg(long, allow_hyphen_values = true, help_heading = "Friction")]
    kappa: Option<f64>,

    /// Timestep dt [time units; default 0.005, as the paper].
    #[arg(long, allow_hyphen_values = true, help_heading = "Numerics")]
    dt: Option<f64>,
    /// Cylinder turns to simulate [default: the preset's, else 1].
    #[arg(long, allow_hyphen_values = true, help_heading = "Numerics")]
    turns: Option<f64>,
    /// Neighbour-list skin [length units; default 0.4].
    #[arg(long, allow_hyphen_values = true, help_heading = "Numerics")]
    skin: Option<f64>,
    /// Worker threads; 0 = all cores. Never changes results [default 0].
    #[arg(long, short = 'j', help_heading = "Numerics")]
    threads: Option<usize>,
    /// Arithmetic of the force loop and state: f64 or f32 [default f64].
    #[arg(long, allow_hyphen_values = true, help_heading = "Numerics")]
    arithmetic: Option<Arithmetic>,
    /// Stability guard: stop when any contact overlaps by more than this fraction of its
    /// contact diameter [default 0.4].
    #[arg(long, allow_hyphen_values = true, help_heading = "Numerics")]
    max_overlap: Option<f64>,
    /// Refuse runs expected to place more particles than this (each needs ~1.8 kB of memory
    /// at most; the file format's limit is 16,777,216). Raise it for a larger drum on a
    /// machine with the memory.
    #[arg(
        long,
        value_name = "N",
        default_value_t = 10_000_000,
        help_heading = "Numerics"
    )]
    max_particles: u64,

    /// Particle frames every this many turns [default 1].
    #[arg(long, allow_hyphen_values = true, help_heading = "Recording")]
    frame_every: Option<f64>,
    /// Slice concentrations every this many turns [default 0.1].
    #[arg(long, allow_hyphen_values = true, help_heading = "Recording")]
    slice_every: Option<f64>,
    /// Diagnostics every this many turns [default 0.1].
    #[arg(long, allow_hyphen_values = true, help_heading = "Recording")]
    diag_every: Option<f64>,
    /// Checkpoints every this many turns, and at the end [default 100].
    #[arg(long, allow_hyphen_values = true, help_heading = "Recording")]
    checkpoint_every: Option<f64>,
    /// Foxglove /scene updates every this many turns; 0 = none [default 10].
    #[arg(long, allow_hyphen_values = true, help_heading = "Recording")]
    scene_every: Option<f64>,
    /// Foxglove /particles point clouds (13 B per grain) every this many turns, for playback
    /// frame by frame in Foxglove's 3D panel; 0 = none, the channel is then absent [default 0].
    #[arg(
        long,
        value_name = "TURNS",
        allow_hyphen_values = true,
        help_heading = "Recording"
    )]
    point_cloud_every: Option<f64>,
    /// Frame position precision [length units; default 0.001].
    #[arg(long, allow_hyphen_values = true, help_heading = "Recording")]
    precision: Option<f64>,
    /// Axial slice width [length units; default 1].
    #[arg(long, allow_hyphen_values = true, help_heading = "Recording")]
    slice_width: Option<f64>,

    /// Serve the run live over the Foxglove WebSocket protocol at ADDR (HOST:PORT; without a
    /// value 127.0.0.1:8765, this machine only), and open ws://ADDR in Foxglove (Open
    /// connection -> Foxglove WebSocket). Topics and schemas are the file's, plus
    /// /granrot/run (the configuration) and /particles point clouds every --live-every turns;
    /// the file is written as without it. The engine never waits for a viewer: what a slow
    /// one cannot take is dropped and counted. Any other address than 127.0.0.1 or [::1]
    /// lets everyone who reaches it watch the run, without password or encryption.
    #[arg(
        long,
        value_name = "ADDR",
        num_args = 0..=1,
        default_missing_value = live::DEFAULT_ADDR,
        value_parser = live::parse_addr,
        help_heading = "Live view"
    )]
    live: Option<std::net::SocketAddr>,
    /// Turns between the live /particles point clouds (13 B per grain each).
    #[arg(
        long,
        value_name = "TURNS",
        default_value_t = 0.1,
        help_heading = "Live view"
    )]
    live_every: f64,
    /// Wait for a viewer to connect and subscribe before the first step (Ctrl-C gives up).
    #[arg(long, requires = "live", help_heading = "Live view")]
    live_wait: bool,
}

/// Exit codes: 0 done, 1 failed while running, 2 invalid input, 130 interrupted.
enum Failure {
    Input(anyhow::Error),
    Run(anyhow::Error),
}

fn input<E: Into<anyhow::Error>>(e: E) -> Failure {
    Failure::Input(e.into())
}

fn build_config(a: &RunArgs) -> Result<RunConfig, Failure> {
    let mut cfg = match &a.preset {
        Some(id) => {
            presets::find(id)
                .ok_or_else(|| {
                    input(anyhow::anyhow!(
                        "unknown preset `{id}`: use one of A-Y (see `granrot-sim presets`)"
                    ))
                })?
                .config
        }
        None => RunConfig::default(),
    };
    if let Some(path) = &a.config {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read {}", path.display()))
            .map_err(input)?;
        cfg = RunConfig::merge_toml(&cfg, &text)
            .map_err(|e| input(anyhow::anyhow!("{}: {e}", path.display())))?;
    }
    apply_overrides(cfg, a)
}

/// Lay the command-line flags over `cfg` and validate the result.
fn apply_overrides(mut cfg: RunConfig, a: &RunArgs) -> Result<RunConfig, Failure> {
    macro_rules! set {
        ($($f:ident),*) => { $( if let Some(v) = a.$f.clone() { cfg.$f = v; } )* };
    }
    set!(
        length, diameter, omega, ends, density, big, init, spread, init_speed, seed
    );
    set!(
        gamma_bb, gamma_ss, gamma_bw, gamma_sw, gamma_n, gravity, kappa
    );
    set!(dt, turns, skin, threads, arithmetic, max_overlap);
    macro_rules! rec {
        ($($f:ident),*) => { $( if let Some(v) = a.$f { cfg.record.$f = v; } )* };
    }
    rec!(
        frame_every,
        slice_every,
        diag_every,
        checkpoint_every,
        scene_every,
        point_cloud_every,
        precision,
        slice_width
    );
    cfg.validate().map_err(input)?;
    Ok(cfg)
}

fn bench(b: &BenchArgs) -> Result<(), Failure> {
    use sim::bench;
    let mut rows = Vec::new();
    for id in &b.preset {
        let mut cfg = if id.eq_ignore_ascii_case("small") {
            RunConfig {
                name: "small".into(),
                length: 12.0,
                diameter: 10.0,
                ..RunConfig::default()
            }
        } else {
            presets::find(id)
                .ok_or_else(|| {
                    input(anyhow::anyhow!(
                        "unknown preset `{id}`: use one of A-Y or `small`"
                    ))
                })?
                .config
        };
        if let Some(s) = b.skin {
            cfg.skin = s;
        }
        if let Some(l) = b.length {
            cfg.length = l;
            cfg.name = format!("{}@L{l}", cfg.name);
        }
        if let Some(d) = b.diameter {
            cfg.diameter = d;
            cfg.name = format!("{}@D{d}", cfg.name);
        }
        cfg.validate().map_err(input)?;
        if !b.json {
            eprintln!(
                "granrot-sim bench: settling {} ({} steps, not timed)...",
                cfg.name, b.settle
            );
        }
        let settled = match b.arithmetic {
            Arithmetic::F64 => bench::settle::<f64>(&cfg, b.settle),
            Arithmetic::F32 => bench::settle::<f32>(&cfg, b.settle),
        }
        .map_err(|e| Failure::Run(e.into()))?;
        let settled = if b.shuffle {
            let mut s = bench::shuffled(&settled, 1);
            s.config.name = format!("{}+shuffled", s.config.name);
            s
        } else {
            settled
        };
        if let Some(what) = b.compare {
            let comparison = match what {
                CompareArg::Trigger => bench::Comparison::Trigger,
                CompareArg::PairBlock => bench::Comparison::PairBlock {
                    block: b.pair_block.unwrap_or(8192).max(1),
                },
            };
            for &t in &b.threads {
                let c = match b.arithmetic {
                    Arithmetic::F64 => {
                        bench::compare::<f64>(&settled, t, comparison, b.pairs, b.segment)
                    }
                    Arithmetic::F32 => {
                        bench::compare::<f32>(&settled, t, comparison, b.pairs, b.segment)
                    }
                }
                .map_err(|e| Failure::Run(e.into()))?;
                if b.json {
                    println!(
                        "{}",
                        serde_json::to_string(&c).map_err(|e| Failure::Run(e.into()))?
                    );
                } else {
                    println!("{c}");
                }
            }
            continue;
        }
        let knobs = bench::Knobs {
            rearrange_every: b.rearrange_every,
            pair_block: b.pair_block,
            local_trigger: matches!(b.trigger, Trigger::Local),
        };
        for &t in &b.threads {
            let mut runs: Vec<bench::BenchResult> = (0..b.repeat.max(1))
                .map(|_| match b.arithmetic {
                    Arithmetic::F64 => bench::measure::<f64>(&settled, t, b.steps, knobs),
                    Arithmetic::F32 => bench::measure::<f32>(&settled, t, b.steps, knobs),
                })
                .collect::<Result<_, _>>()
                .map_err(|e| Failure::Run(e.into()))?;
            runs.sort_by(|x, y| x.wall_seconds.total_cmp(&y.wall_seconds));
            let median = runs[runs.len() / 2].clone();
            if !b.json {
                eprintln!(
                    "granrot-sim bench: {} on {} threads: {:.2} M particle-steps/s",
                    median.scene,
                    t,
                    median.particle_steps_per_second / 1e6
                );
            }
            rows.push(median);
        }
    }
    if b.compare.is_some() {
        return Ok(());
    }
    if b.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&rows).map_err(|e| Failure::Run(e.into()))?
        );
        return Ok(());
    }
    // Scene names such as `T@L1280+shuffled` set the first column's width.
    let w = rows.iter().map(|r| r.scene.len()).max().unwrap_or(0).max(5);
    println!(
        "{:<w$} arith  N       threads  re-sort  Mpart-steps/s  ns/part-step  rebuilds/1k  contacts/p  neighbours/p  engine B/p  peak RSS B/p  trigger  pair pass",
        "scene"
    );
    for r in rows {
        let resort = match r.rearrange_every {
            0 => "never".to_string(),
            k => format!("/{k}"),
        };
        let pass = match r.pair_block {
            0 => "sweeps".to_string(),
            p => format!("blocks of {p}"),
        };
        println!(
            "{:<w$} {:<6} {:<7} {:>7} {:>8} {:>14.2} {:>13.1} {:>12.1} {:>11.2} {:>13.1} {:>11.0} {:>13.0}  {:<7}  {}",
            r.scene,
            r.arithmetic,
            r.particles,
            r.threads,
            resort,
            r.particle_steps_per_second / 1e6,
            r.ns_per_particle_step,
            r.rebuilds_per_1000_steps,
            r.contacts_per_particle,
            r.neighbors_per_particle,
            r.engine_bytes_per_particle,
            r.peak_rss_bytes_per_particle,
            if r.local_trigger { "local" } else { "usual" },
            pass
        );
    }
    Ok(())
}

fn presets_table(json: bool) -> Result<()> {
    let rows: Vec<_> = presets::all()
        .into_iter()
        .map(|p| {
            let n = init::particle_count(&p.config);
            (p, n)
        })
        .collect();
    if json {
        let v: Vec<_> = rows
            .iter()
            .map(|(p, n)| {
                serde_json::json!({
                    "id": p.id, "length": p.config.length, "diameter": p.config.diameter,
                    "density": p.config.density, "big": p.config.big, "omega": p.config.omega,
                    "ends": p.config.ends, "init": p.config.init,
                    "gamma_bb": p.config.gamma_bb, "gamma_ss": p.config.gamma_ss,
                    "gamma_bw": p.config.gamma_bw, "gamma_sw": p.config.gamma_sw,
                    "turns": p.config.turns, "paper_n": p.paper_n, "n": n, "paper_bands": p.paper_bands,
                })
            })
            .collect();
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    println!(
        "id     L    D  rho     b  omega  ends      init        bb  ss  bw  sw    turns  paper N       N   diff  bands"
    );
    for (p, n) in rows {
        let c = &p.config;
        let diff = 100.0 * (n as f64 - p.paper_n as f64) / p.paper_n as f64;
        println!(
            "{:<3} {:>4} {:>4} {:>4} {:>5} {:>6}  {:<9} {:<10} {:>3} {:>3} {:>3} {:>3} {:>8} {:>8} {:>7} {:>5.1}%  {}",
            p.id,
            c.length,
            c.diameter,
            c.density,
            c.big,
            c.omega,
            format!("{:?}", c.ends).to_lowercase(),
            format!("{:?}", c.init).to_lowercase(),
            c.gamma_bb,
            c.gamma_ss,
            c.gamma_bw,
            c.gamma_sw,
            c.turns,
            p.paper_n,
            n,
            diff,
            p.paper_bands
        );
    }
    Ok(())
}

fn run_typed<R: Real>(
    a: &RunArgs,
    cfg: &RunConfig,
    signals: &Signals,
    resume: Option<&ResumePoint>,
) -> Result<bool, Failure> {
    let stop = signals.stop.as_ref();
    let classify = |e: SimError| match e {
        SimError::Config(_) | SimError::Resume(_) => input(e),
        other => Failure::Run(other.into()),
    };
    let mut engine = match resume {
        Some(rp) => Engine::<R>::from_checkpoint(cfg, &rp.species, &rp.diameters, &rp.checkpoint),
        None => Engine::<R>::new(cfg),
    }
    .map_err(classify)?;
    let total = cfg.total_steps();
    let n = engine.len();
    if engine.step_count() >= total {
        return Err(input(anyhow::anyhow!(
            "the checkpoint is at turn {:.2}, already at or past --turns {}; pass a larger --turns",
            engine.turn(),
            cfg.turns
        )));
    }
    if !a.quiet {
        let threads = worker_threads(cfg.threads);
        let remaining = (total - engine.step_count()) as f64 * n as f64;
        eprintln!(
            "granrot-sim: run {}: {} particles, L = {}, D = {}, {} ends, {} turns = {} steps of dt = {}, {} threads, {}",
            cfg.name,
            n,
            cfg.length,
            cfg.diameter,
            format!("{:?}", cfg.ends).to_lowercase(),
            cfg.turns,
            total,
            cfg.dt,
            threads,
            R::NAME
        );
        let to_go = (total - engine.step_count()) as f64 / cfg.steps_per_turn();
        eprintln!(
            "granrot-sim: {to_go:.2} turns to go, {remaining:.2e} particle-steps: about {} at {} M particle-steps/s per thread (--turns N for a shorter run)",
            sim::run::estimated_time(remaining, threads),
            sim::run::NOMINAL_SPEED_PER_CORE / 1e6
        );
    }
    // Before the file: a taken address leaves nothing behind, and Ctrl-C while waiting for
    // a viewer ends the process at once.
    let mut live = match a.live {
        Some(addr) => Some(start_live(a, addr, cfg, &engine, signals)?),
        None => None,
    };
    // From here a signal stops the run at a step boundary with a complete file.
    signals.setup.store(false, Ordering::SeqCst);
    let mut recorder = match &a.output {
        Some(path) => {
            let lock = schemas::writer::lock_output(path).map_err(|e| match e {
                schemas::Error::Locked { .. } => input(e),
                other => Failure::Run(other.into()),
            })?;
            Some(
                Recorder::create_locked(lock, cfg, n, resume.map(|rp| &rp.link))
                    .map_err(|e| Failure::Run(e.into()))?,
            )
        }
        None => None,
    };
    let mut progress = Progress::new(a.quiet, n, cfg.steps_per_turn(), engine.step_count(), total);
    let mut feed = live.as_mut().and_then(LiveServer::feed);
    let result = {
        let mut all: Vec<&mut dyn Observer<R>> = Vec::new();
        if let Some(r) = recorder.as_mut() {
            all.push(r);
        }
        if let Some(f) = feed.as_mut() {
            all.push(f);
        }
        all.push(&mut progress);
        run::run(&mut engine, &cfg.record, total, &mut Fanout(all), stop)
    };
    progress.finish();
    let report = live.map(|l| l.finish(feed));
    // Close the file whatever happened, so what was written so far stays readable.
    let (frames, frame_bytes) = recorder
        .as_ref()
        .map_or((0, 0), |r| (r.frames, r.frame_bytes));
    let closed = recorder.map(Recorder::finish).transpose();
    let outcome = result.map_err(|e| Failure::Run(e.into()))?;
    closed.map_err(|e| Failure::Run(e.into()))?;
    if !a.quiet {
        eprintln!(
            "granrot-sim: {} {} particles, {} steps ({:.2} turns) in {} wall, {:.2} M particle-steps/s, {} neighbour-list builds",
            if outcome.interrupted {
                "interrupted:"
            } else {
                "done:"
            },
            n,
            outcome.steps,
            outcome.steps as f64 / cfg.steps_per_turn(),
            hms(outcome.wall_seconds),
            outcome.particle_steps_per_second(n) / 1e6,
            engine.rebuilds()
        );
        if let Some(r) = report {
            eprintln!("granrot-sim: live: {}", r.summary());
        }
        if let (Some(path), true) = (&a.output, frames > 0) {
            eprintln!(
                "granrot-sim: wrote {} ({} frames, {:.2} bytes per particle per frame)",
                path.display(),
                frames,
                frame_bytes as f64 / (frames as f64 * n as f64)
            );
        }
    }
    Ok(outcome.interrupted)
}

/// Starts the live view (exit 2 if its address is taken) and, with --live-wait, waits for
/// a viewer.
fn start_live<R: Real>(
    a: &RunArgs,
    addr: std::net::SocketAddr,
    cfg: &RunConfig,
    engine: &Engine<R>,
    signals: &Signals,
) -> Result<LiveServer, Failure> {
    let options = live::LiveOptions {
        addr,
        every: a.live_every,
    };
    let server = LiveServer::for_run(&options, cfg, engine).map_err(input)?;
    if !a.quiet {
        eprintln!(
            "granrot-sim: live at {} (Foxglove: Open connection -> Foxglove WebSocket)",
            server.url()
        );
        if let Some(note) = live::exposure(server.addr()) {
            eprintln!("granrot-sim: warning: {note}");
        }
    }
    if a.live_wait {
        if !a.quiet {
            eprintln!("granrot-sim: waiting for a viewer (Ctrl-C to give up)");
        }
        // SIGINT ends the process here (the setup flag is still set); `stop` stays clear.
        server.wait_for_viewer(&signals.stop);
    }
    Ok(server)
}

fn worker_threads(t: usize) -> usize {
    if t == 0 {
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
    } else {
        t
    }
}

/// Lets a listing piped into `head` end quietly (the default action of SIGPIPE, which Rust
/// ignores so that `println!` would panic). Only for the commands that print and exit: a
/// simulation keeps running, and recording, whatever happens to its terminal.
fn quiet_broken_pipe() {
    // SAFETY: single-threaded at this point; resets one signal's disposition to the default.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

/// Parses the command line, answering the hidden `--generate KIND` first: a shell
/// completion script (bash, zsh, fish, elvish, powershell) or the man page (`man`), from the
/// clap definition (the tools' `tools::cli::with_generate`; the model crate does not link
/// the tools).
fn parse_cli() -> Cli {
    use clap::{CommandFactory, FromArgMatches};
    let mut cmd = Cli::command().arg(
        clap::Arg::new("generate")
            .long("generate")
            .value_name("KIND")
            .value_parser(["bash", "zsh", "fish", "elvish", "powershell", "man"])
            .exclusive(true)
            .hide(true),
    );
    let m = cmd.get_matches_mut();
    if let Some(kind) = m.get_one::<String>("generate") {
        let mut out = std::io::stdout().lock();
        let shell = match kind.as_str() {
            "man" => {
                let _ = clap_mangen::Man::new(cmd).render(&mut out);
                std::process::exit(0);
            }
            "bash" => clap_complete::Shell::Bash,
            "zsh" => clap_complete::Shell::Zsh,
            "fish" => clap_complete::Shell::Fish,
            "elvish" => clap_complete::Shell::Elvish,
            _ => clap_complete::Shell::PowerShell,
        };
        clap_complete::generate(shell, &mut cmd, "granrot-sim", &mut out);
        std::process::exit(0);
    }
    Cli::from_arg_matches(&m).unwrap_or_else(|e| e.format(&mut cmd).exit())
}

fn main() -> ExitCode {
    let cli = parse_cli();
    let r = match &cli.command {
        Some(Command::Presets { json }) => {
            quiet_broken_pipe();
            presets_table(*json).map_err(Failure::Run).map(|_| false)
        }
        Some(Command::Bench(b)) => bench(b).map(|_| false),
        None => real_main(&cli.run),
    };
    match r {
        Ok(false) => ExitCode::SUCCESS,
        Ok(true) => ExitCode::from(130),
        Err(Failure::Input(e)) => {
            eprintln!("granrot-sim: error: {e:#}");
            ExitCode::from(2)
        }
        Err(Failure::Run(e)) => {
            eprintln!("granrot-sim: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// The physics of `a` and `b` agree (everything but length, threads and recording).
fn same_physics(a: &RunConfig, b: &RunConfig) -> bool {
    let strip = |c: &RunConfig| RunConfig {
        turns: 0.0,
        threads: 0,
        record: Default::default(),
        ..c.clone()
    };
    strip(a) == strip(b)
}

/// The run's signal flags. While `setup` is set (reading a resumed file, placing the
/// lattice, first forces: nothing written yet), SIGINT or SIGTERM ends the process at once
/// with status 130; after it, they set `stop`, which the run loop sees at the next step.
struct Signals {
    stop: Arc<AtomicBool>,
    setup: Arc<AtomicBool>,
}

impl Signals {
    fn install() -> Result<Signals, Failure> {
        let s = Signals {
            stop: Arc::new(AtomicBool::new(false)),
            setup: Arc::new(AtomicBool::new(true)),
        };
        for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
            signal_hook::flag::register_conditional_shutdown(sig, 130, Arc::clone(&s.setup))
                .map_err(|e| Failure::Run(e.into()))?;
            signal_hook::flag::register(sig, Arc::clone(&s.stop))
                .map_err(|e| Failure::Run(e.into()))?;
        }
        Ok(s)
    }
}

/// Checks before any work that the output can be written and belongs to no other writer
/// (without creating it: a refused or interrupted setup leaves nothing behind).
fn check_output(path: &std::path::Path, resume: Option<&std::path::Path>) -> Result<(), Failure> {
    if let Some(src) = resume
        && schemas::writer::same_file(path, src)
    {
        return Err(input(anyhow::anyhow!(
            "--output {} is the --resume file {} (by another path); write the continued run to a new file",
            path.display(),
            src.display()
        )));
    }
    match std::fs::metadata(path) {
        Ok(m) if m.is_dir() => {
            return Err(input(anyhow::anyhow!(
                "--output {} is a directory; give a file path",
                path.display()
            )));
        }
        Ok(_) => {
            if schemas::writer::being_written(path) {
                return Err(input(anyhow::anyhow!(
                    "{}: another process is writing this file; wait for it to end or choose another output",
                    path.display()
                )));
            }
        }
        Err(_) => {
            let dir = match path.parent() {
                Some(d) if !d.as_os_str().is_empty() => d,
                _ => std::path::Path::new("."),
            };
            if let Err(e) = schemas::writer::probe_dir(dir) {
                return Err(input(anyhow::anyhow!(
                    "cannot write {} in folder {}: {e}",
                    path.display(),
                    dir.display()
                )));
            }
        }
    }
    Ok(())
}

/// Refuses, from the parameters alone, a run expected to exceed `--max-particles`.
fn check_size(cfg: &RunConfig, max: u64) -> Result<(), Failure> {
    let expected = init::estimated_count(cfg);
    if expected > max as f64 {
        return Err(input(anyhow::anyhow!(
            "this run would place about {:.0} particles (up to {:.0} MB of memory), more than --max-particles {max}; lower the length, diameter or density, or raise --max-particles",
            expected,
            expected * 1.8e3 / 1e6
        )));
    }
    Ok(())
}

fn real_main(a: &RunArgs) -> Result<bool, Failure> {
    let signals = Signals::install()?;
    let (cfg, resume) = match &a.resume {
        None => (build_config(a)?, None),
        Some(path) => {
            if a.preset.is_some() || a.config.is_some() {
                return Err(input(anyhow::anyhow!(
                    "--resume takes the run's parameters from the file; drop --preset/--config"
                )));
            }
            if a.output.as_deref() == Some(path.as_path()) {
                return Err(input(anyhow::anyhow!(
                    "--output must differ from the --resume file"
                )));
            }
            if let Some(out) = &a.output {
                check_output(out, Some(path))?;
            }
            let rp = record::resume_point(path).map_err(input)?;
            let cfg = apply_overrides(rp.config.clone(), a)?;
            if !same_physics(&cfg, &rp.config) {
                return Err(input(anyhow::anyhow!(
                    "a resumed run keeps the file's physics; only --turns, --threads and recording settings may change"
                )));
            }
            (cfg, Some(rp))
        }
    };
    if a.print_config {
        quiet_broken_pipe();
        print!("{}", toml::to_string(&cfg).map_err(input)?);
        return Ok(false);
    }
    if resume.is_none() {
        check_size(&cfg, a.max_particles)?;
    }
    match &a.output {
        Some(out) => check_output(out, a.resume.as_deref())?,
        None if !a.quiet => eprintln!(
            "granrot-sim: no --output given: nothing will be recorded (pass -o FILE.mcap to keep the run)"
        ),
        None => {}
    }
    match cfg.arithmetic {
        Arithmetic::F64 => run_typed::<f64>(a, &cfg, &signals, resume.as_ref()),
        Arithmetic::F32 => run_typed::<f32>(a, &cfg, &signals, resume.as_ref()),
    }
}
