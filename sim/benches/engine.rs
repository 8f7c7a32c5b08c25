//! Criterion benches: the contact kernel alone, and one full step of a settled drum.
//! The whole-scene harness with peers is `granrot-sim bench` (sim/src/bench.rs).

use criterion::{Criterion, criterion_group, criterion_main};
use sim::contact::{Coefficients, contact, pair_spin};
use sim::engine::Engine;
use sim::params::RunConfig;
use sim::vec::Vec3;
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

criterion_group!(benches, kernel, step);
criterion_main!(benches);
