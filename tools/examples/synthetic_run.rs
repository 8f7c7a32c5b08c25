//! Writes a synthetic run file (run A in miniature: eight bands of which one vanishes, and a
//! tilted bed) through the real file format, to try the tools on:
//!
//! `cargo run -p granrot-tools --example synthetic_run -- out.mcap [turns] [vanish_turn]`

#[path = "../tests/common/mod.rs"]
mod common;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let Some(path) = args.get(1) else {
        eprintln!("usage: synthetic_run OUT.mcap [TURNS] [VANISH_TURN]");
        std::process::exit(2);
    };
    let turns: f64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(400.0);
    let vanish: f64 = args
        .get(3)
        .and_then(|s| s.parse().ok())
        .unwrap_or(turns * 0.6);
    common::write_run(std::path::Path::new(path), turns, vanish, 20.0);
    println!("wrote {path}: {turns} turns, band vanishing at turn {vanish}");
}
