//! Criterion benches: the contact kernel alone (one call, and the engine's lane kernel over
//! in-cache contacts in each arithmetic, scalar and vector copy), and one full step of a
//! settled drum. The whole-scene harness with peers is `granrot-sim bench` (sim/src/bench.rs).

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use model::Engine;
use model::Kernels;
use model::Real;
use model::Rng;
use model::RunConfig;
use model::Vec3;
use model::contact::{Coefficients, contact, pair_spin};
use model::lanes_bench::{LaneContact, LawOverLanes};
use std::hint::black_box;

fn kernel(c: &mut Criterion) {
    let coef = Coefficients {
        gamma_n: 5.0,
        gamma_s: 10.0,
        mu: 0.5,
    };
    let r = Vec3::new(0.61, 0.2, -0.8);
    let v = Vec3::new(0.3, -0.1, 0.2);
    let spin = pair_spin(
        0.95,
        Vec3::new(0.1, 0.4, -0.2),
        1.2,
        Vec3::new(-0.3, 0.1, 0.5),
    );
    c.bench_function("contact kernel (f64)", |b| {
        b.iter(|| {
            contact(
                black_box(r),
                black_box(r.norm2()),
                black_box(1.07),
                black_box(v),
                black_box(spin),
                coef,
            )
        })
    });
}

/// Contacts per timed call: 256 of them (30 KB in f64) stay in the L1 cache, so the bench
/// times the arithmetic of the force law and nothing of the memory.
const CONTACTS: usize = 256;

/// Touching pairs as in a settled bed: overlaps up to 4%, speeds and spins up to 0.5, so
/// that both friction branches occur.
fn contacts<R: Real>() -> Vec<LaneContact<R>> {
    let mut rng = Rng::new(7);
    let mut u = |a: f64, b: f64| R::of(a + (b - a) * rng.uniform());
    let coef = Coefficients {
        gamma_n: R::of(5.0),
        gamma_s: R::of(10.0),
        mu: R::of(0.5),
    };
    (0..CONTACTS)
        .map(|_| {
            let (di, dj) = (u(0.8, 1.3), u(0.8, 1.3));
            let dist = R::of(0.5) * (di + dj) * u(0.96, 1.1);
            let dir = Vec3::new(u(-1.0, 1.0), u(-1.0, 1.0), u(-1.0, 1.0));
            let mut v3 = || Vec3::new(u(-0.5, 0.5), u(-0.5, 0.5), u(-0.5, 0.5));
            LaneContact {
                r: dir * (dist / dir.norm2().sqrt()),
                di,
                dj,
                v: v3(),
                wi: v3(),
                wj: v3(),
                coef,
            }
        })
        .collect()
}

/// The floor of the pair pass: what the force law costs per contact when its data are
/// already in the engine's lanes in the L1 cache (the engine's own lane kernel), per
/// arithmetic, in the baseline copy and in the copy the CPU gets.
fn throughput<R: Real>(c: &mut Criterion) {
    let data = contacts::<R>();
    let mut g = c.benchmark_group(format!("contact law over lanes ({})", R::NAME));
    g.throughput(Throughput::Elements(CONTACTS as u64));
    for (name, kernels) in [("scalar", Kernels::Scalar), ("vector", Kernels::Auto)] {
        let lanes = LawOverLanes::new(&data, kernels);
        g.bench_function(name, |b| b.iter(|| black_box(&lanes).eval()));
    }
    g.finish();
}

fn step(c: &mut Criterion) {
    let cfg = RunConfig {
        length: 32.0,
        diameter: 16.0,
        threads: 1,
        ..RunConfig::default()
    };
    let mut e = Engine::<f64>::new(&cfg).unwrap();
    e.run_steps(3000).unwrap();
    let n = e.len();
    c.bench_function(
        &format!("one step, 16x32 drum, {n} grains, 1 thread"),
        |b| b.iter(|| e.step().unwrap()),
    );
}

criterion_group!(benches, kernel, throughput::<f64>, throughput::<f32>, step);
criterion_main!(benches);
