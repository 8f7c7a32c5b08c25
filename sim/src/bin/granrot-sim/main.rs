//! `granrot-sim`: run a rotating-drum simulation (a Table I preset or any parameter set).

mod cli;

use anyhow::{Context, Result};
use cli::{BenchArgs, Cli, Command, CompareArg, RunArgs, Trigger};
use model::Engine;
use model::ModelError;
use model::Real;
use model::presets;
use model::{Arithmetic, RunConfig};
use sim::SimError;
use sim::live::{self, LiveServer};
use sim::progress::{Progress, hms};
use sim::record::{self, Recorder, ResumePoint};
use sim::run::{self, Fanout, Observer};
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// Exit codes: 0 done, 1 failed while running, 2 invalid input, 130 interrupted.
enum Failure {
    Input(anyhow::Error),
    Run(anyhow::Error),
}

/// Standard output that cannot be written (a full disk): the run's failure, exit 1.
impl From<std::io::Error> for Failure {
    fn from(e: std::io::Error) -> Self {
        Failure::Run(e.into())
    }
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
    let mut skin_given = a.skin.is_some();
    if let Some(path) = &a.config {
        // Bounded: an endless input (/dev/zero, a FIFO) is refused after 16 MiB, not read
        // until memory runs out; `--config <(...)` still works.
        let text = schemas::limits::read_to_string(path, schemas::limits::MAX_DESCRIPTION_BYTES)
            .with_context(|| format!("cannot read --config {}", path.display()))
            .map_err(input)?;
        cfg = RunConfig::merge_toml(&cfg, &text)
            .map_err(|e| input(anyhow::anyhow!("{}: {e}", path.display())))?;
        // merge_toml has parsed it already: a document it took is a table.
        skin_given |= text
            .parse::<toml::Table>()
            .is_ok_and(|doc| doc.contains_key("skin"));
    }
    let mut cfg = apply_overrides(cfg, a)?;
    // A new run whose skin nobody named gets the one that suits its step (any skin gives the
    // same bits). Not on resuming: the file's configuration stands.
    if !skin_given {
        cfg.skin = RunConfig::skin_for(cfg.dt);
    }
    Ok(cfg)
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
        slice_width,
        keyframe_every
    );
    cfg.validate_run().map_err(input)?;
    Ok(cfg)
}

/// The scenes `bench` times, each checked (parameters, expected particle count) before the
/// first is settled, so that a refusal comes at once and not after minutes of settling.
fn bench_scenes(b: &BenchArgs) -> Result<Vec<RunConfig>, Failure> {
    let mut scenes = Vec::new();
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
        if matches!(b.compare, Some(CompareArg::Skin)) && (b.skin.len() != 2 || b.dt.len() > 1) {
            return Err(input(anyhow::anyhow!(
                "--compare skin needs two --skin values (A,B) and at most one --dt"
            )));
        }
        if b.skin.len() > 1 && b.turns.is_none() && b.compare.is_none() {
            return Err(input(anyhow::anyhow!(
                "several --skin values need --turns; time one skin at a time otherwise"
            )));
        }
        for &skin in &b.skin {
            RunConfig {
                skin,
                ..cfg.clone()
            }
            .validate()
            .map_err(|e| {
                input(anyhow::anyhow!(
                    "bench scene {} at --skin {skin}: {e}",
                    cfg.name
                ))
            })?;
        }
        if let Some(&s) = b.skin.first() {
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
        for &dt in &b.dt {
            RunConfig { dt, ..cfg.clone() }.validate().map_err(|e| {
                input(anyhow::anyhow!(
                    "bench scene {} at --dt {dt}: {e}",
                    cfg.name
                ))
            })?;
        }
        model::check_particle_budget(&cfg, b.max_particles)
            .map_err(|e| input(anyhow::anyhow!("bench scene {}: {e}", cfg.name)))?;
        scenes.push(cfg);
    }
    Ok(scenes)
}

fn bench(b: &BenchArgs) -> Result<(), Failure> {
    use sim::bench;
    let mut rows = Vec::new();
    for cfg in bench_scenes(b)? {
        if !b.json {
            cmdline::note!(
                "granrot-sim bench: settling {} ({} steps, not timed)...",
                cfg.name,
                b.settle
            );
        }
        let settled = match b.arithmetic {
            Arithmetic::F64 => model::settle::<f64>(&cfg, b.settle),
            Arithmetic::F32 => model::settle::<f32>(&cfg, b.settle),
        }
        .map_err(|e| Failure::Run(e.into()))?;
        let settled = if b.shuffle {
            let mut s = bench::shuffled(&settled, 1);
            s.config.name = format!("{}+shuffled", s.config.name);
            s
        } else {
            settled
        };
        if let Some(turns) = b.turns {
            let dts = if b.dt.is_empty() {
                vec![cfg.dt]
            } else {
                b.dt.clone()
            };
            // Without --skin, each step at the skin a run at that step gets.
            let skins: Vec<Option<f64>> = if b.skin.is_empty() {
                vec![None]
            } else {
                b.skin.iter().copied().map(Some).collect()
            };
            let settings: Vec<bench::TurnSetting> = b
                .threads
                .iter()
                .flat_map(|&t| {
                    let skins = &skins;
                    dts.iter().flat_map(move |&dt| {
                        skins.iter().map(move |&skin| bench::TurnSetting {
                            dt,
                            skin: skin.unwrap_or_else(|| RunConfig::skin_for(dt)),
                            threads: worker_threads(t),
                        })
                    })
                })
                .collect();
            let paper = b
                .paper_turns
                .or_else(|| presets::find(&cfg.name).map(|p| p.config.turns));
            let scratch = std::env::temp_dir();
            let record = !b.no_record;
            let rows = match b.arithmetic {
                Arithmetic::F64 => bench::time_to_result::<f64>(
                    &settled, &settings, turns, b.repeat, record, &scratch, paper,
                ),
                Arithmetic::F32 => bench::time_to_result::<f32>(
                    &settled, &settings, turns, b.repeat, record, &scratch, paper,
                ),
            }
            .map_err(|e| Failure::Run(e.into()))?;
            if b.json {
                cmdline::out!(
                    "{}",
                    serde_json::to_string_pretty(&rows).map_err(|e| Failure::Run(e.into()))?
                )?;
            } else {
                cmdline::print(&bench::turns_table(&rows))?;
            }
            continue;
        }
        if let Some(what) = b.compare {
            let comparison = match what {
                CompareArg::Trigger => bench::Comparison::Trigger,
                CompareArg::PairBlock => bench::Comparison::PairBlock {
                    block: b.pair_block.unwrap_or(8192).max(1),
                },
                CompareArg::Skin => bench::Comparison::Skin {
                    a: b.skin[0],
                    b: b.skin[1],
                },
            };
            // The settled bed resumed at another step, if asked.
            let mut settled = settled;
            if let Some(&dt) = b.dt.first() {
                settled.config.dt = dt;
            }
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
                    cmdline::out!(
                        "{}",
                        serde_json::to_string(&c).map_err(|e| Failure::Run(e.into()))?
                    )?;
                } else {
                    cmdline::out!("{c}")?;
                }
            }
            continue;
        }
        let tuning = model::Tuning {
            rearrange_every: b.rearrange_every,
            pair_block: b.pair_block,
            local_trigger: matches!(b.trigger, Trigger::Local),
        };
        for &t in &b.threads {
            let mut runs: Vec<bench::BenchResult> = (0..b.repeat.max(1))
                .map(|_| match b.arithmetic {
                    Arithmetic::F64 => bench::measure::<f64>(&settled, t, b.steps, tuning),
                    Arithmetic::F32 => bench::measure::<f32>(&settled, t, b.steps, tuning),
                })
                .collect::<Result<_, _>>()
                .map_err(|e| Failure::Run(e.into()))?;
            runs.sort_by(|x, y| x.wall_seconds.total_cmp(&y.wall_seconds));
            let median = runs[runs.len() / 2].clone();
            if !b.json {
                cmdline::note!(
                    "granrot-sim bench: {} on {} threads: {:.2} M particle-steps/s",
                    median.scene,
                    t,
                    median.particle_steps_per_second / 1e6
                );
            }
            rows.push(median);
        }
    }
    if b.compare.is_some() || b.turns.is_some() {
        return Ok(());
    }
    if b.json {
        cmdline::out!(
            "{}",
            serde_json::to_string_pretty(&rows).map_err(|e| Failure::Run(e.into()))?
        )?;
        return Ok(());
    }
    cmdline::print(&bench::table(&rows))?;
    Ok(())
}

fn presets_table(json: bool) -> Result<()> {
    if json {
        cmdline::out!("{}", serde_json::to_string_pretty(&presets_json())?)?;
    } else {
        cmdline::print(&presets::table())?;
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
        SimError::Model(ModelError::Config(_) | ModelError::Resume(_)) => input(e),
        other => Failure::Run(other.into()),
    };
    let mut engine = match resume {
        Some(rp) => Engine::<R>::from_checkpoint(cfg, &rp.species, &rp.diameters, &rp.checkpoint),
        None => Engine::<R>::new(cfg),
    }
    .map_err(|e| classify(e.into()))?;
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
        cmdline::note!(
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
        cmdline::note!(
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
                schemas::Error::Locked { .. } | schemas::Error::Refused { .. } => input(e),
                other => Failure::Run(other.into()),
            })?;
            Some(
                Recorder::create_locked(lock, cfg, n, resume.map(|rp| &rp.link))
                    .map_err(|e| Failure::Run(e.into()))?,
            )
        }
        None => None,
    };
    if let (Some(r), Some(l)) = (recorder.as_mut(), live.as_ref()) {
        r.count_live_losses(l.losses());
    }
    let mut progress = Progress::new(a.quiet, n, cfg.steps_per_turn(), engine.step_count(), total);
    let mut feed = live.as_mut().and_then(LiveServer::feed);
    // The viewers' pause, step, checkpoint and stop; a signal also ends a batch in flight.
    let control = live.as_ref().map(LiveServer::control);
    if let Some(c) = &control {
        for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
            signal_hook::flag::register(sig, Arc::clone(&c.halt))
                .map_err(|e| Failure::Run(e.into()))?;
        }
    }
    let result = {
        let mut all: Vec<&mut dyn Observer<R>> = Vec::new();
        if let Some(r) = recorder.as_mut() {
            all.push(r);
        }
        if let Some(f) = feed.as_mut() {
            all.push(f);
        }
        all.push(&mut progress);
        run::run_with(
            &mut engine,
            &cfg.record,
            total,
            &mut Fanout(all),
            stop,
            control.as_deref(),
        )
    };
    progress.finish();
    let report = live.map(|l| l.finish(feed));
    // How the view ended, in the file as in the closing line (events only: the trajectory
    // and the checkpoints are those of a run nobody watched).
    let noted = match (&report, recorder.as_mut()) {
        (Some(rep), Some(rec)) => rec.write_events(&rep.events(&engine)),
        _ => Ok(()),
    };
    // Close the file whatever happened, so what was written so far stays readable.
    let (frames, frame_bytes) = recorder
        .as_ref()
        .map_or((0, 0), |r| (r.frames, r.frame_bytes));
    let closed = recorder.map(Recorder::finish).transpose();
    let outcome = result.map_err(|e| Failure::Run(e.into()))?;
    noted.map_err(|e| Failure::Run(e.into()))?;
    closed.map_err(|e| Failure::Run(e.into()))?;
    if !a.quiet {
        cmdline::note!(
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
            cmdline::note!("granrot-sim: live: {}", r.summary());
        }
        if let (Some(path), true) = (&a.output, frames > 0) {
            cmdline::note!(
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
    if let Some(path) = &a.layout {
        let text = live::layout_text(cfg, engine.len()).map_err(input)?;
        std::fs::write(path, text).map_err(|e| {
            input(anyhow::anyhow!(
                "cannot write the layout to {}: {e}; pass a writable path to --layout",
                path.display()
            ))
        })?;
    }
    if !a.quiet {
        cmdline::note!(
            "granrot-sim: live at {} (Foxglove: Open connection -> Foxglove WebSocket)",
            server.url()
        );
        if let Some(note) = live::exposure(server.addr()) {
            cmdline::note!("granrot-sim: warning: {note}");
        }
    }
    if a.live_wait {
        if !a.quiet {
            cmdline::note!("granrot-sim: waiting for a viewer (Ctrl-C to give up)");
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

fn main() -> ExitCode {
    // The shared conventions (`cmdline`):
    // one-line usage errors (exit 2), `--generate KIND`.
    let cli: Cli = cmdline::parse();
    let r = match &cli.command {
        Some(Command::Presets { json }) => {
            cmdline::quiet_broken_pipe();
            presets_table(*json).map_err(Failure::Run).map(|_| false)
        }
        Some(Command::Bench(b)) => bench(b).map(|_| false),
        None => real_main(&cli.run),
    };
    match r {
        Ok(false) => ExitCode::SUCCESS,
        Ok(true) => ExitCode::from(130),
        Err(Failure::Input(e)) => {
            cmdline::note!("granrot-sim: error: {e:#}");
            ExitCode::from(2)
        }
        Err(Failure::Run(e)) => {
            cmdline::note!("granrot-sim: error: {e:#}");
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
    if let Some(src) = resume {
        // Every piece the continued run needs: the file resumed from and those it continues.
        let chain = schemas::RunChain::open_discovering(src)
            .map(|c| c.paths().iter().map(|p| p.to_path_buf()).collect())
            .unwrap_or_else(|_| vec![src.to_path_buf()]);
        for piece in chain.iter().rev() {
            if schemas::writer::same_file(path, piece) {
                return Err(input(anyhow::anyhow!(
                    "--output {} is {}, a piece of the run being continued; write the continued run to a new file",
                    path.display(),
                    piece.display()
                )));
            }
        }
    }
    schemas::writer::check_replaceable(path).map_err(input)?;
    // A name the file system cannot hold would fail only once the run is set up.
    if !std::fs::metadata(path).is_ok_and(|m| !m.is_file()) {
        schemas::limits::check_output_name(path).map_err(|e| {
            input(anyhow::anyhow!(
                "cannot write --output {}: {e}",
                path.display()
            ))
        })?;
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
    model::check_particle_budget(cfg, max).map_err(input)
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
            if let Some(out) = &a.output {
                check_output(out, Some(path))?;
            }
            // The file is memory-mapped: a device or FIFO is refused with what it is.
            schemas::limits::check_run_file(path)
                .with_context(|| format!("cannot resume {}", path.display()))
                .map_err(input)?;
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
        cmdline::quiet_broken_pipe();
        cmdline::print(&toml::to_string(&cfg).map_err(input)?)?;
        return Ok(false);
    }
    if resume.is_none() {
        check_size(&cfg, a.max_particles)?;
    }
    match &a.output {
        Some(out) => check_output(out, a.resume.as_deref())?,
        None if !a.quiet => cmdline::note!(
            "granrot-sim: no --output given: nothing will be recorded (pass -o FILE.mcap to keep the run)"
        ),
        None => {}
    }
    match cfg.arithmetic {
        Arithmetic::F64 => run_typed::<f64>(a, &cfg, &signals, resume.as_ref()),
        Arithmetic::F32 => run_typed::<f32>(a, &cfg, &signals, resume.as_ref()),
    }
}

/// Every preset with the particle count our filling rule gives, for `granrot-sim presets
/// --json`.
fn presets_json() -> serde_json::Value {
    let v: Vec<_> = presets::all()
        .into_iter()
        .map(|p| {
            let n = model::particle_count(&p.config);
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
    serde_json::Value::Array(v)
}
