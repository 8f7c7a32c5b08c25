//! Criterion benches: the contact kernel alone (one call, and its throughput over lanes of
//! in-cache contacts in each arithmetic and instruction set), and one full step of a settled
//! drum. The whole-scene harness with peers is `granrot-sim bench` (sim/src/bench.rs).

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use sim::contact::{Coefficients, contact, pair_spin};
use sim::engine::Engine;
use sim::params::RunConfig;
use sim::real::Real;
use sim::rng::Rng;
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

/// Lanes of the engine's pair pass: eight contacts, structure of arrays.
#[derive(Clone, Copy)]
struct Block<R> {
    r: [[R; LANES]; 3],
    r2: [R; LANES],
    di: [R; LANES],
    dj: [R; LANES],
    v: [[R; LANES]; 3],
    wi: [[R; LANES]; 3],
    wj: [[R; LANES]; 3],
}

const LANES: usize = 8;
/// Contacts per timed call: 256 of them (32 blocks, 30 KB in f64) stay in the L1 cache, so
/// the bench times the arithmetic of the force law and nothing of the memory.
const CONTACTS: usize = 256;

/// Touching pairs as in a settled bed: overlaps up to 4%, speeds and spins up to 0.5, so
/// that both friction branches occur.
fn blocks<R: Real>() -> Vec<Block<R>> {
    let mut rng = Rng::new(7);
    let mut u = |a: f64, b: f64| R::of(a + (b - a) * rng.uniform());
    (0..CONTACTS / LANES)
        .map(|_| {
            let z = [R::zero(); LANES];
            let mut b = Block {
                r: [z; 3],
                r2: z,
                di: z,
                dj: z,
                v: [z; 3],
                wi: [z; 3],
                wj: [z; 3],
            };
            for k in 0..LANES {
                b.di[k] = u(0.8, 1.3);
                b.dj[k] = u(0.8, 1.3);
                let dist = R::of(0.5) * (b.di[k] + b.dj[k]) * u(0.96, 1.1);
                let dir = Vec3::new(u(-1.0, 1.0), u(-1.0, 1.0), u(-1.0, 1.0));
                let dir = dir * (dist / dir.norm2().sqrt());
                (b.r[0][k], b.r[1][k], b.r[2][k]) = (dir.x, dir.y, dir.z);
                b.r2[k] = dir.norm2();
                for c in 0..3 {
                    b.v[c][k] = u(-0.5, 0.5);
                    b.wi[c][k] = u(-0.5, 0.5);
                    b.wj[c][k] = u(-0.5, 0.5);
                }
            }
            b
        })
        .collect()
}

/// The force law over every lane of every block, as the engine's pair pass calls it; the
/// sum keeps the compiler from dropping any lane.
#[inline(always)]
fn lanes<R: Real>(blocks: &[Block<R>]) -> R {
    let c = Coefficients {
        gamma_n: R::of(5.0),
        gamma_s: R::of(10.0),
        mu: R::of(0.5),
    };
    let mut acc = [R::zero(); LANES];
    for b in blocks {
        for k in 0..LANES {
            let lane = |a: &[[R; LANES]; 3]| Vec3::new(a[0][k], a[1][k], a[2][k]);
            let spin = pair_spin(b.di[k], lane(&b.wi), b.dj[k], lane(&b.wj));
            let dij = R::of(0.5) * (b.di[k] + b.dj[k]);
            let f = contact(lane(&b.r), b.r2[k], dij, lane(&b.v), spin, c);
            acc[k] += f.force.x + f.force.y + f.force.z;
            acc[k] += f.spin_torque.x + f.spin_torque.y + f.spin_torque.z;
        }
    }
    acc.into_iter().fold(R::zero(), |a, b| a + b)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn lanes_avx2<R: Real>(blocks: &[Block<R>]) -> R {
    lanes(blocks)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq,avx512vl")]
fn lanes_avx512<R: Real>(blocks: &[Block<R>]) -> R {
    lanes(blocks)
}

/// The floor of the pair pass: what the force law costs per contact when its data are
/// already in lanes in the L1 cache, per arithmetic and instruction set.
fn throughput<R: Real>(c: &mut Criterion) {
    let data = blocks::<R>();
    let mut g = c.benchmark_group(format!("contact law over lanes of 8 ({})", R::NAME));
    g.throughput(Throughput::Elements(CONTACTS as u64));
    g.bench_function("baseline x86-64", |b| b.iter(|| lanes(black_box(&data))));
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2, checked just above.
            g.bench_function("avx2", |b| {
                b.iter(|| unsafe { lanes_avx2(black_box(&data)) })
            });
        }
        if std::arch::is_x86_feature_detected!("avx512f")
            && std::arch::is_x86_feature_detected!("avx512dq")
            && std::arch::is_x86_feature_detected!("avx512vl")
        {
            // SAFETY: the CPU has these AVX-512 subsets, checked just above.
            g.bench_function("avx512", |b| {
                b.iter(|| unsafe { lanes_avx512(black_box(&data)) })
            });
        }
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
