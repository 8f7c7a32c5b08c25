//! Paired timing of the rebuild trigger on one engine: alternate segments of steps with the
//! usual half-skin test alone and with the local test behind it (`Engine::set_local_trigger`),
//! on the same trajectory (the trigger changes when lists are built, not the bits), and print
//! the median ratio of their speeds and the builds per 1,000 steps of each.
//!
//! cargo run --release -p granrot-sim --example trigger_ab -- A 2 16 120 3000
//! (preset, threads, pairs, steps per segment, settling steps)

use sim::{bench, presets};

fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let arg = |k: usize, d: &str| a.get(k).cloned().unwrap_or_else(|| d.to_string());
    let cfg = presets::find(&arg(0, "A")).expect("a preset A-Y").config;
    let threads: usize = arg(1, "2").parse().expect("threads");
    let pairs: usize = arg(2, "16").parse().expect("pairs");
    let steps: u64 = arg(3, "120").parse().expect("steps per segment");
    let settle: u64 = arg(4, "3000").parse().expect("settling steps");
    let settled = bench::settle::<f64>(&cfg, settle).expect("settle");
    let mut e = settled.engine::<f64>(threads).expect("engine");
    e.run_steps(steps).expect("warm up");
    let mut builds = [0u64; 2];
    let mut last = (false, e.rebuilds());
    let p = bench::alternate(&mut e, pairs, steps, |e, local| {
        builds[last.0 as usize] += e.rebuilds() - last.1;
        e.set_local_trigger(local);
        last = (local, e.rebuilds());
    })
    .expect("steps");
    builds[last.0 as usize] += e.rebuilds() - last.1;
    let per_k = |b: u64| 1000.0 * b as f64 / (pairs as f64 * steps as f64);
    let (q1, q3) = p.quartiles();
    println!(
        "{} N {} threads {threads}: local / usual trigger speed, median of {pairs} pairs {:.3} (quartiles {q1:.3}-{q3:.3}); usual {:.2} M ({:.1} builds per 1,000 steps), local {:.2} M ({:.1})",
        cfg.name,
        e.len(),
        p.median(),
        p.speed_a / 1e6,
        per_k(builds[0]),
        p.speed_b / 1e6,
        per_k(builds[1]),
    );
}
