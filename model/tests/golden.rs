//! Golden trajectories: tiny scenes run for a few hundred steps, their final checkpoint and
//! diagnostics hashed and compared with the values committed in `model/tests/golden.txt`.
//!
//! The parity tests elsewhere compare one path of the engine with another (thread counts,
//! skins, triggers, resumes); a change that alters every path alike passes all of them.
//! These hashes pin the bits themselves. When a change is *meant* to alter the bits (a new
//! force term, a different order of summation), regenerate the file and commit it with the
//! change:
//!
//! ```text
//! GRANROT_BLESS=1 cargo nextest run --release -p granrot-model golden
//! ```
//!
//! The hash is FNV-1a 64 (offset basis 0xcbf29ce484222325, prime 0x100000001b3) over the
//! little-endian bytes of, in order: the step, then positions, velocities, spins,
//! accelerations and angular accelerations (each particle in id order, x y z, as f64 bits),
//! the random state, the list builds and the arithmetic's name; and, separately, over the
//! six diagnostics (five f64 and the contact count).

use model::Kernels;
use model::Real;
use model::{Checkpoint, Diagnostics, Engine};
use model::{Ends, RunConfig};
use std::path::PathBuf;

/// FNV-1a, 64 bits.
struct Fnv(u64);

impl Fnv {
    fn new() -> Self {
        Fnv(0xcbf2_9ce4_8422_2325)
    }
    fn bytes(&mut self, b: &[u8]) {
        for &x in b {
            self.0 ^= x as u64;
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    fn u64(&mut self, x: u64) {
        self.bytes(&x.to_le_bytes());
    }
    fn f64(&mut self, x: f64) {
        self.u64(x.to_bits());
    }
    fn vectors(&mut self, v: &[[f64; 3]]) {
        for p in v {
            for &x in p {
                self.f64(x);
            }
        }
    }
}

fn checkpoint_hash(c: &Checkpoint) -> u64 {
    let mut h = Fnv::new();
    h.u64(c.step);
    h.vectors(&c.positions);
    h.vectors(&c.velocities);
    h.vectors(&c.angular_velocities);
    h.vectors(&c.accelerations);
    h.vectors(&c.angular_accelerations);
    h.u64(c.rng_state);
    h.u64(c.rebuilds);
    h.bytes(c.arithmetic.as_bytes());
    h.0
}

fn diagnostics_hash(d: &Diagnostics) -> u64 {
    let mut h = Fnv::new();
    for x in [
        d.kinetic_translational,
        d.kinetic_rotational,
        d.potential,
        d.max_overlap,
        d.mean_overlap,
    ] {
        h.f64(x);
    }
    h.u64(d.contacts);
    h.0
}

/// A scene: a small turning drum, filled by the standard rule.
struct Scene {
    name: &'static str,
    cfg: RunConfig,
    f32: bool,
    /// Particles per block of the pair pass (`None`: the engine's choice, three sweeps here).
    pair_block: Option<usize>,
    steps: u64,
}

fn scenes() -> Vec<Scene> {
    let drum = |length: f64, ends: Ends, threads: usize| RunConfig {
        diameter: 10.0,
        length,
        ends,
        seed: 11,
        threads,
        omega: 1.0,
        ..RunConfig::default()
    };
    vec![
        // 18 slabs: the pair pass's rounds wrap around the period.
        Scene {
            name: "periodic-f64",
            cfg: drum(30.0, Ends::Periodic, 2),
            f32: false,
            pair_block: None,
            steps: 400,
        },
        // End caps, and the pair pass as a wavefront of small blocks.
        Scene {
            name: "capped-f64-wavefront",
            cfg: drum(16.0, Ends::Capped, 1),
            f32: false,
            pair_block: Some(96),
            steps: 400,
        },
        Scene {
            name: "periodic-f32",
            cfg: drum(12.0, Ends::Periodic, 1),
            f32: true,
            pair_block: None,
            steps: 400,
        },
    ]
}

/// The final checkpoint and diagnostics of a scene.
fn run<R: Real>(s: &Scene, kernels: Kernels) -> (Checkpoint, Diagnostics, usize) {
    let mut e = Engine::<R>::new(&s.cfg).unwrap();
    if let Some(b) = s.pair_block {
        e.set_pair_block(b);
    }
    e.set_kernels(kernels);
    e.run_steps(s.steps).unwrap();
    (e.checkpoint(), e.diagnostics(), e.len())
}

fn hashes(s: &Scene) -> (u64, u64, usize) {
    let (c, d, n) = if s.f32 {
        run::<f32>(s, Kernels::Auto)
    } else {
        run::<f64>(s, Kernels::Auto)
    };
    (checkpoint_hash(&c), diagnostics_hash(&d), n)
}

fn golden_path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/golden.txt")
}

#[test]
fn golden_trajectories_keep_their_bits() {
    let got: Vec<(&str, u64, u64, usize)> = scenes()
        .iter()
        .map(|s| {
            let (c, d, n) = hashes(s);
            (s.name, c, d, n)
        })
        .collect();
    if std::env::var_os("GRANROT_BLESS").is_some_and(|v| v != "0") {
        let mut text = String::from(
            "# scene  checkpoint-fnv1a64  diagnostics-fnv1a64  particles (model/tests/golden.rs)\n\
             # regenerate: GRANROT_BLESS=1 cargo nextest run --release -p granrot-model golden\n",
        );
        for (name, c, d, n) in &got {
            text += &format!("{name} {c:016x} {d:016x} {n}\n");
        }
        std::fs::write(golden_path(), text).unwrap();
        return;
    }
    let text = std::fs::read_to_string(golden_path()).expect("model/tests/golden.txt");
    let want: Vec<Vec<&str>> = text
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .map(|l| l.split_whitespace().collect())
        .collect();
    assert_eq!(want.len(), got.len(), "scenes in golden.txt");
    let mut bad = Vec::new();
    for (w, (name, c, d, n)) in want.iter().zip(&got) {
        assert_eq!(w[0], *name, "scene order in golden.txt");
        let line = format!("{name} {c:016x} {d:016x} {n}");
        if w.join(" ") != line {
            bad.push(format!("want {}\n     got  {line}", w.join(" ")));
        }
    }
    assert!(
        bad.is_empty(),
        "golden trajectories changed (if meant, regenerate with GRANROT_BLESS=1):\n{}",
        bad.join("\n")
    );
}

#[test]
fn the_scalar_kernels_give_the_bits_of_the_vector_kernels() {
    // Engines built here start with the kernels of the environment; the comparison needs
    // the vector copy on one side.
    assert!(
        std::env::var_os(Kernels::ENV).is_none(),
        "unset {} for this test",
        Kernels::ENV
    );
    #[cfg(target_arch = "x86_64")]
    if !Kernels::Auto.avx2() {
        eprintln!("no AVX2 on this CPU: both runs take the baseline copy");
    }
    for s in scenes() {
        let (vector, scalar) = if s.f32 {
            let v = run::<f32>(&s, Kernels::Auto);
            (v, run::<f32>(&s, Kernels::Scalar))
        } else {
            let v = run::<f64>(&s, Kernels::Auto);
            (v, run::<f64>(&s, Kernels::Scalar))
        };
        assert!(vector.0 == scalar.0, "{}: checkpoints differ", s.name);
        assert!(vector.1 == scalar.1, "{}: diagnostics differ", s.name);
    }
}
