//! The benchmark harness behind `granrot-sim bench`: settle a preset's bed (not timed,
//! `model::settle`), then time production steps from the same settled state on each thread
//! count.

use crate::error::SimError;
use model::{Checkpoint, Engine, Real, Rng, Settled, Tuning};
use serde::Serialize;
use std::time::Instant;

/// One timing of one scene on one thread count.
#[derive(Clone, Debug, Serialize)]
pub struct BenchResult {
    pub scene: String,
    pub arithmetic: &'static str,
    /// List builds between re-sorts of the particle arrays by cell (0: never).
    pub rearrange_every: u64,
    /// Particles per block of the pair pass's wavefront (0: three sweeps over the drum).
    pub pair_block: usize,
    /// Whether the local rebuild trigger ran behind the half-skin test.
    pub local_trigger: bool,
    pub particles: usize,
    pub threads: usize,
    pub steps: u64,
    pub wall_seconds: f64,
    pub particle_steps_per_second: f64,
    pub ns_per_particle_step: f64,
    pub rebuilds_per_1000_steps: f64,
    pub contacts_per_particle: f64,
    pub neighbors_per_particle: f64,
    /// Bytes of engine state and neighbour structures per particle.
    pub engine_bytes_per_particle: f64,
    /// Peak resident memory of the whole process so far, per particle (includes the binary and
    /// any larger scene benchmarked earlier in the same process).
    pub peak_rss_bytes_per_particle: f64,
}

/// Peak resident set size of this process (Linux `VmHWM`), if known.
pub fn peak_rss_bytes() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// The same bed with its particles renumbered at random (a fixed permutation): the memory
/// order of a bed that has tumbled for many turns, whose ids no longer follow space the way
/// the initial lattice's do.
pub fn shuffled(s: &Settled, seed: u64) -> Settled {
    let mut perm: Vec<usize> = (0..s.species.len()).collect();
    Rng::new(seed).shuffle(&mut perm);
    // An empty array (a checkpoint without reference positions) stays empty.
    let p = |v: &[[f64; 3]]| {
        if v.is_empty() {
            Vec::new()
        } else {
            perm.iter().map(|&k| v[k]).collect::<Vec<_>>()
        }
    };
    let c = &s.checkpoint;
    Settled {
        config: s.config.clone(),
        species: perm.iter().map(|&k| s.species[k]).collect(),
        diameters: perm.iter().map(|&k| s.diameters[k]).collect(),
        checkpoint: Checkpoint {
            positions: p(&c.positions),
            velocities: p(&c.velocities),
            angular_velocities: p(&c.angular_velocities),
            accelerations: p(&c.accelerations),
            angular_accelerations: p(&c.angular_accelerations),
            // Renumbered with the rest, so that the list is built where the grains are.
            reference_positions: p(&c.reference_positions),
            ..c.clone()
        },
        settle_seconds: s.settle_seconds,
    }
}

/// Time `steps` steps from the settled state on `threads` threads with the engine set by
/// `tuning`.
pub fn measure<R: Real>(
    s: &Settled,
    threads: usize,
    steps: u64,
    tuning: Tuning,
) -> Result<BenchResult, SimError> {
    let mut e = s.engine::<R>(threads)?;
    e.set_tuning(tuning);
    let builds0 = e.rebuilds();
    let t = Instant::now();
    e.run_steps(steps)?;
    let wall = t.elapsed().as_secs_f64();
    let n = e.len();
    let d = e.diagnostics();
    let ps = steps as f64 * n as f64;
    Ok(BenchResult {
        scene: s.config.name.clone(),
        arithmetic: R::NAME,
        rearrange_every: tuning.rearrange_every,
        pair_block: e.pair_block(),
        local_trigger: tuning.local_trigger,
        particles: n,
        threads,
        steps,
        wall_seconds: wall,
        particle_steps_per_second: ps / wall,
        ns_per_particle_step: 1e9 * wall / ps,
        rebuilds_per_1000_steps: 1000.0 * (e.rebuilds() - builds0) as f64 / steps as f64,
        contacts_per_particle: d.contacts as f64 / n as f64,
        neighbors_per_particle: e.neighbor_entries() as f64 / n as f64,
        engine_bytes_per_particle: e.memory_bytes() as f64 / n as f64,
        peak_rss_bytes_per_particle: peak_rss_bytes().map_or(f64::NAN, |b| b as f64 / n as f64),
    })
}

/// Speeds of two settings of one engine timed in alternate segments of `steps` steps on the
/// same trajectory, for settings that change the work but not the bits (the pair pass's
/// order, the rebuild trigger): the host's slow drifts, which separate runs do not cancel,
/// fall on both alike.
#[derive(Clone, Debug)]
pub struct Paired {
    /// `a`'s time over `b`'s for each pair of segments, ascending.
    pub ratios: Vec<f64>,
    /// Particle-steps per second over all of `a`'s and all of `b`'s segments.
    pub speed_a: f64,
    pub speed_b: f64,
}

impl Paired {
    /// The median ratio `b` speed / `a` speed.
    pub fn median(&self) -> f64 {
        self.ratios[self.ratios.len() / 2]
    }
    /// The quartiles of the same.
    pub fn quartiles(&self) -> (f64, f64) {
        let n = self.ratios.len();
        (self.ratios[n / 4], self.ratios[3 * n / 4])
    }
}

/// Runs `pairs` pairs of segments, `set(engine, false)` before each of `a`'s and
/// `set(engine, true)` before each of `b`'s, alternating which goes first.
pub fn alternate<R: Real>(
    e: &mut Engine<R>,
    pairs: usize,
    steps: u64,
    mut set: impl FnMut(&mut Engine<R>, bool),
) -> Result<Paired, SimError> {
    let mut ratios = Vec::with_capacity(pairs);
    let (mut ta, mut tb) = (0.0, 0.0);
    for k in 0..pairs.max(1) {
        let mut time = |e: &mut Engine<R>, b: bool| -> Result<f64, SimError> {
            set(e, b);
            let t = Instant::now();
            e.run_steps(steps)?;
            Ok(t.elapsed().as_secs_f64())
        };
        let (a, b) = if k % 2 == 0 {
            let a = time(e, false)?;
            (a, time(e, true)?)
        } else {
            let b = time(e, true)?;
            (time(e, false)?, b)
        };
        ta += a;
        tb += b;
        ratios.push(a / b);
    }
    ratios.sort_by(f64::total_cmp);
    let work = e.len() as f64 * steps as f64 * ratios.len() as f64;
    Ok(Paired {
        ratios,
        speed_a: work / ta,
        speed_b: work / tb,
    })
}

/// Two settings of the engine that give the same bits, compared by [`compare`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub enum Comparison {
    /// The usual half-skin rebuild test alone (`a`) against the local trigger behind it
    /// (`b`): docs/decisions/0007.
    Trigger,
    /// The pair pass in three sweeps (`a`) against a wavefront of blocks of about `block`
    /// particles (`b`): docs/decisions/0006.
    PairBlock { block: usize },
    /// The list's skin `a` against `b` (the list is built again at each switch).
    Skin { a: f64, b: f64 },
}

/// What [`compare`] measured.
#[derive(Clone, Debug, Serialize)]
pub struct Compared {
    pub scene: String,
    pub comparison: Comparison,
    pub particles: usize,
    pub threads: usize,
    pub steps_per_segment: u64,
    /// `b`'s speed over `a`'s, per pair of segments, ascending.
    pub ratios: Vec<f64>,
    pub median_ratio: f64,
    pub quartiles: (f64, f64),
    pub speed_a: f64,
    pub speed_b: f64,
    /// Neighbour-list builds per 1,000 steps under `a` and under `b`.
    pub builds_per_1000_steps: (f64, f64),
}

impl std::fmt::Display for Compared {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let (a, b) = match self.comparison {
            Comparison::Trigger => ("usual trigger".to_string(), "local trigger".to_string()),
            Comparison::PairBlock { block } => {
                ("sweeps".to_string(), format!("wavefront of {block}"))
            }
            Comparison::Skin { a, b } => (format!("skin {a}"), format!("skin {b}")),
        };
        let (q1, q3) = self.quartiles;
        write!(
            f,
            "{} N {} threads {}: {b} / {a} speed, median of {} pairs of {}-step segments {:.3} (quartiles {q1:.3}-{q3:.3}); {a} {:.2} M ({:.1} builds per 1,000 steps), {b} {:.2} M ({:.1})",
            self.scene,
            self.particles,
            self.threads,
            self.ratios.len(),
            self.steps_per_segment,
            self.median_ratio,
            self.speed_a / 1e6,
            self.builds_per_1000_steps.0,
            self.speed_b / 1e6,
            self.builds_per_1000_steps.1,
        )
    }
}

/// Times two settings that change the work but not the bits on one trajectory from the
/// settled bed, in `pairs` pairs of alternate segments of `steps` steps ([`alternate`]).
pub fn compare<R: Real>(
    s: &Settled,
    threads: usize,
    comparison: Comparison,
    pairs: usize,
    steps: u64,
) -> Result<Compared, SimError> {
    let mut e = s.engine::<R>(threads)?;
    e.run_steps(steps)?;
    let mut builds = [0u64; 2];
    let mut failed = None;
    let mut last = (false, e.rebuilds());
    let paired = alternate(&mut e, pairs, steps, |e, b| {
        builds[last.0 as usize] += e.rebuilds() - last.1;
        match comparison {
            Comparison::Trigger => e.set_local_trigger(b),
            Comparison::PairBlock { block } => e.set_pair_block(if b { block } else { 0 }),
            Comparison::Skin { a, b: skin_b } => {
                if let Err(err) = e.set_skin(if b { skin_b } else { a }) {
                    failed.get_or_insert(err);
                }
            }
        }
        last = (b, e.rebuilds());
    })?;
    if let Some(err) = failed {
        return Err(err.into());
    }
    builds[last.0 as usize] += e.rebuilds() - last.1;
    let per_k = |n: u64| 1000.0 * n as f64 / (paired.ratios.len() as f64 * steps as f64);
    Ok(Compared {
        scene: s.config.name.clone(),
        comparison,
        particles: e.len(),
        threads,
        steps_per_segment: steps,
        median_ratio: paired.median(),
        quartiles: paired.quartiles(),
        speed_a: paired.speed_a,
        speed_b: paired.speed_b,
        builds_per_1000_steps: (per_k(builds[0]), per_k(builds[1])),
        ratios: paired.ratios,
    })
}

/// The table `granrot-sim bench` prints: one row per timing ([`cmdline::Table`]).
pub fn table(rows: &[BenchResult]) -> String {
    use cmdline::{Align, Table};
    let mut t = Table::new([
        ("scene", Align::Left),
        ("arith", Align::Left),
        ("N", Align::Right),
        ("threads", Align::Right),
        ("re-sort", Align::Right),
        ("Mpart-steps/s", Align::Right),
        ("ns/part-step", Align::Right),
        ("rebuilds/1k", Align::Right),
        ("contacts/p", Align::Right),
        ("neighbours/p", Align::Right),
        ("engine B/p", Align::Right),
        ("peak RSS B/p", Align::Right),
        ("trigger", Align::Left),
        ("pair pass", Align::Left),
    ]);
    for r in rows {
        t.row([
            r.scene.clone(),
            r.arithmetic.to_string(),
            r.particles.to_string(),
            r.threads.to_string(),
            match r.rearrange_every {
                0 => "never".to_string(),
                k => format!("/{k}"),
            },
            format!("{:.2}", r.particle_steps_per_second / 1e6),
            format!("{:.1}", r.ns_per_particle_step),
            format!("{:.1}", r.rebuilds_per_1000_steps),
            format!("{:.2}", r.contacts_per_particle),
            format!("{:.1}", r.neighbors_per_particle),
            format!("{:.0}", r.engine_bytes_per_particle),
            format!("{:.0}", r.peak_rss_bytes_per_particle),
            if r.local_trigger { "local" } else { "usual" }.to_string(),
            match r.pair_block {
                0 => "sweeps".to_string(),
                p => format!("blocks of {p}"),
            },
        ]);
    }
    t.text()
}

/// What a time-to-result measurement runs: a scene from its settled bed at these settings.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct TurnSetting {
    pub dt: f64,
    pub skin: f64,
    pub threads: usize,
}

/// One time-to-result measurement ([`time_turns`]).
#[derive(Clone, Debug, Serialize)]
pub struct TurnsResult {
    pub scene: String,
    pub arithmetic: &'static str,
    pub particles: usize,
    pub threads: usize,
    pub dt: f64,
    pub skin: f64,
    pub turns: f64,
    pub steps: u64,
    /// Whether the run recorded its file at the default schedule (frames every turn, slices
    /// and diagnostics every 0.1 turn, scenes every 10, checkpoints every 100 and at the end).
    pub recording: bool,
    pub wall_seconds: f64,
    pub seconds_per_turn: f64,
    pub rebuilds_per_turn: f64,
    pub steps_per_rebuild: f64,
}

/// Wall time of `turns` turns of the settled bed's scene at `set` (the bed was settled at the
/// scene's own dt; the run resumes from it at `set.dt`), through the same run loop as
/// `granrot-sim` with its recorder writing `record` (a scratch file, removed by the caller)
/// at the scene's schedule, or no file when `record` is `None`. The file's closing (summary,
/// footer) is timed too: it is part of the result.
pub fn time_turns<R: Real>(
    s: &Settled,
    set: TurnSetting,
    turns: f64,
    record: Option<&std::path::Path>,
) -> Result<TurnsResult, SimError> {
    use crate::run::{Nothing, run};
    let cfg = model::RunConfig {
        dt: set.dt,
        skin: set.skin,
        threads: set.threads,
        ..s.config.clone()
    };
    let mut e = Engine::<R>::from_checkpoint(&cfg, &s.species, &s.diameters, &s.checkpoint)?;
    let steps = ((turns * cfg.steps_per_turn()).round() as u64).max(1);
    let end = e.step_count() + steps;
    let builds0 = e.rebuilds();
    let stop = std::sync::atomic::AtomicBool::new(false);
    let t = Instant::now();
    match record {
        Some(path) => {
            let mut rec = crate::record::Recorder::create(path, &cfg, e.len())?;
            run(&mut e, &cfg.record, end, &mut rec, &stop)?;
            rec.finish()?;
        }
        None => {
            run(&mut e, &cfg.record, end, &mut Nothing, &stop)?;
        }
    }
    let wall = t.elapsed().as_secs_f64();
    let builds = (e.rebuilds() - builds0).max(1) as f64;
    let turns = steps as f64 / cfg.steps_per_turn();
    Ok(TurnsResult {
        scene: s.config.name.clone(),
        arithmetic: R::NAME,
        particles: e.len(),
        threads: set.threads,
        dt: set.dt,
        skin: set.skin,
        turns,
        steps,
        recording: record.is_some(),
        wall_seconds: wall,
        seconds_per_turn: wall / turns,
        rebuilds_per_turn: builds / turns,
        steps_per_rebuild: steps as f64 / builds,
    })
}

/// The time-to-result of one setting over the rounds of [`time_to_result`].
#[derive(Clone, Debug, Serialize)]
pub struct TurnsRow {
    /// The round with the median wall time.
    pub median: TurnsResult,
    /// Seconds per turn of every round, in round order.
    pub rounds: Vec<f64>,
    /// Against the first setting of the same thread count: its time over this one's, per
    /// round (paired: both ran in the same round), and their median. 1 for that setting.
    pub speedup_rounds: Vec<f64>,
    pub speedup: f64,
    /// The paper's length of the run (Table I), and the hours it takes at the median speed.
    pub paper_turns: Option<f64>,
    pub paper_hours: Option<f64>,
}

/// Times every setting `rounds` times, round by round, the order rotated from round to round
/// so that the host's drift falls on all alike; each measurement records to a scratch file
/// in `scratch` (removed after) unless `record` is false.
pub fn time_to_result<R: Real>(
    s: &Settled,
    settings: &[TurnSetting],
    turns: f64,
    rounds: usize,
    record: bool,
    scratch: &std::path::Path,
    paper_turns: Option<f64>,
) -> Result<Vec<TurnsRow>, SimError> {
    let rounds = rounds.max(1);
    let mut runs: Vec<Vec<TurnsResult>> = vec![Vec::with_capacity(rounds); settings.len()];
    for r in 0..rounds {
        for k in 0..settings.len() {
            let j = (k + r) % settings.len();
            let file = scratch.join(format!("granrot-bench-{}-{r}-{j}.mcap", std::process::id()));
            let out = time_turns::<R>(s, settings[j], turns, record.then_some(file.as_path()));
            let _ = std::fs::remove_file(&file);
            runs[j].push(out?);
        }
    }
    let first_of = |threads: usize| {
        settings
            .iter()
            .position(|t| t.threads == threads)
            .expect("a setting of this thread count")
    };
    Ok((0..settings.len())
        .map(|j| {
            let base = &runs[first_of(settings[j].threads)];
            let speedup_rounds: Vec<f64> = runs[j]
                .iter()
                .zip(base)
                .map(|(x, b)| b.wall_seconds / x.wall_seconds)
                .collect();
            let mut sorted = speedup_rounds.clone();
            sorted.sort_by(f64::total_cmp);
            let mut by_time = runs[j].clone();
            by_time.sort_by(|x, y| x.wall_seconds.total_cmp(&y.wall_seconds));
            let median = by_time[by_time.len() / 2].clone();
            let paper_hours = paper_turns.map(|t| t * median.seconds_per_turn / 3600.0);
            TurnsRow {
                rounds: runs[j].iter().map(|x| x.seconds_per_turn).collect(),
                speedup: sorted[sorted.len() / 2],
                speedup_rounds,
                paper_turns,
                paper_hours,
                median,
            }
        })
        .collect())
}

/// The table of `granrot-sim bench --turns` ([`cmdline::Table`]).
pub fn turns_table(rows: &[TurnsRow]) -> String {
    use cmdline::{Align, Table};
    let mut t = Table::new([
        ("scene", Align::Left),
        ("arith", Align::Left),
        ("N", Align::Right),
        ("threads", Align::Right),
        ("dt", Align::Right),
        ("skin", Align::Right),
        ("record", Align::Left),
        ("turns", Align::Right),
        ("steps/rebuild", Align::Right),
        ("rebuilds/turn", Align::Right),
        ("s/turn (rounds)", Align::Left),
        ("paired speed-up", Align::Right),
        ("paper turns", Align::Right),
        ("paper hours", Align::Right),
    ]);
    for r in rows {
        let m = &r.median;
        let rounds: Vec<String> = r.rounds.iter().map(|x| format!("{x:.3}")).collect();
        t.row([
            m.scene.clone(),
            m.arithmetic.to_string(),
            m.particles.to_string(),
            m.threads.to_string(),
            m.dt.to_string(),
            format!("{:.3}", m.skin),
            if m.recording { "on" } else { "off" }.to_string(),
            format!("{:.1}", m.turns),
            format!("{:.1}", m.steps_per_rebuild),
            format!("{:.1}", m.rebuilds_per_turn),
            format!("{:.3} ({})", m.seconds_per_turn, rounds.join(" ")),
            format!("{:.3}", r.speedup),
            r.paper_turns.map_or("-".into(), |t| format!("{t:.0}")),
            r.paper_hours.map_or("-".into(), |h| format!("{h:.2}")),
        ]);
    }
    t.text()
}
