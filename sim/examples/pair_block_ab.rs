//! Paired timing of the pair pass's two orders on one engine: alternate segments of steps in
//! three sweeps and as a wavefront of blocks, on the same trajectory (both orders give the same
//! bits, so the state evolves identically), and print the median ratio of their speeds.
//! Segments a second or two long pair up the host's slow drifts, which separate runs do not.
//!
//! cargo run --release -p granrot-sim --example pair_block_ab -- T 1280 2 8192 20 25
//! (preset, length, threads, particles per block, pairs, steps per segment)

use sim::{bench, presets};

fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let arg = |k: usize, d: &str| a.get(k).cloned().unwrap_or_else(|| d.to_string());
    let mut cfg = presets::find(&arg(0, "T")).expect("a preset A-Y").config;
    cfg.length = arg(1, "1280").parse().expect("length");
    let threads: usize = arg(2, "2").parse().expect("threads");
    let block: usize = arg(3, "8192").parse().expect("particles per block");
    let pairs: usize = arg(4, "20").parse().expect("pairs");
    let steps: u64 = arg(5, "25").parse().expect("steps per segment");
    let settled = bench::shuffled(&bench::settle::<f64>(&cfg, 500).expect("settle"), 1);
    let mut e = settled.engine::<f64>(threads).expect("engine");
    e.run_steps(steps).expect("warm up");
    let p = bench::alternate(&mut e, pairs, steps, |e, b| {
        e.set_pair_block(if b { block } else { 0 })
    })
    .expect("steps");
    let (q1, q3) = p.quartiles();
    println!(
        "{} N {} threads {threads} block {block}: wavefront / sweeps speed, median of {pairs} pairs {:.3} (quartiles {q1:.3}-{q3:.3}); sweeps {:.2} M, wavefront {:.2} M particle-steps/s overall",
        cfg.name,
        e.len(),
        p.median(),
        p.speed_a / 1e6,
        p.speed_b / 1e6
    );
}
