//! Physics tests of the engine as a whole: conservation laws where they hold, the signs and
//! sizes of torques and wall drag, the free surface, and reproducibility.

use model::Engine;
use model::Rng;
use model::audit::{conservative, energy_trace};
use model::{BIG, SMALL};
use model::{Checkpoint, ModelError};
use model::{Ends, RunConfig};

/// A small drum of `d` x `l` filled by the standard rule.
fn drum(d: f64, l: f64, ends: Ends) -> RunConfig {
    RunConfig {
        diameter: d,
        length: l,
        ends,
        seed: 11,
        threads: 1,
        ..RunConfig::default()
    }
}

fn momentum(e: &Engine<f64>) -> [f64; 3] {
    let mut p = [0.0; 3];
    for (v, d) in e.velocities_f64().iter().zip(e.diameters()) {
        for k in 0..3 {
            p[k] += d * d * d * v[k];
        }
    }
    p
}

/// A cloud of grains far from every wall, no gravity, periodic along the axis.
fn free_cloud(n: usize, gamma: f64) -> Engine<f64> {
    // Wide enough that no grain reaches the wall in the 2,000 steps simulated.
    let mut cfg = drum(80.0, 12.0, Ends::Periodic);
    cfg.gravity = 0.0;
    cfg.gamma_bb = gamma;
    cfg.gamma_ss = gamma;
    let mut rng = Rng::new(5);
    let mut pos: Vec<[f64; 3]> = Vec::new();
    while pos.len() < n {
        let p = [
            12.0 * rng.uniform() - 6.0,
            12.0 * rng.uniform() - 6.0,
            12.0 * rng.uniform() - 6.0,
        ];
        let clear = pos.iter().all(|q| {
            let mut dy = (p[1] - q[1]).abs();
            dy = dy.min(12.0 - dy);
            (p[0] - q[0]).powi(2) + dy * dy + (p[2] - q[2]).powi(2) > 1.35f64.powi(2)
        });
        if clear {
            pos.push(p);
        }
    }
    let species: Vec<u8> = (0..n)
        .map(|i| if i % 2 == 0 { SMALL } else { BIG })
        .collect();
    let diam: Vec<f64> = species
        .iter()
        .map(|&s| {
            if s == BIG {
                1.3 - 0.2 * rng.uniform()
            } else {
                1.0 - 0.2 * rng.uniform()
            }
        })
        .collect();
    let vel: Vec<[f64; 3]> = (0..n).map(|_| rng.unit_vector().map(|x| 1.5 * x)).collect();
    let spin: Vec<[f64; 3]> = (0..n).map(|_| rng.unit_vector()).collect();
    Engine::with_particles(&cfg, &species, &diam, &pos, &vel, &spin).unwrap()
}

#[test]
fn momentum_of_an_isolated_colliding_cloud_is_conserved() {
    for gamma in [0.0, 10.0] {
        let mut e = free_cloud(300, gamma);
        let p0 = momentum(&e);
        let scale: f64 = e
            .velocities_f64()
            .iter()
            .zip(e.diameters())
            .map(|(v, d)| d.powi(3) * (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt())
            .sum();
        let d0 = e.diagnostics();
        e.run_steps(2000).unwrap();
        let rmax = e
            .positions_f64()
            .iter()
            .map(|q| (q[0] * q[0] + q[2] * q[2]).sqrt())
            .fold(0.0, f64::max);
        assert!(rmax < 40.0 - 1.2, "a grain reached the wall");
        let d1 = e.diagnostics();
        assert!(d1.contacts > 0 || d0.contacts > 0, "no collisions happened");
        // Energy must actually have been exchanged in collisions for the test to mean anything.
        let p1 = momentum(&e);
        for k in 0..3 {
            assert!(
                (p1[k] - p0[k]).abs() < 1e-12 * scale,
                "gamma {gamma} component {k}: {} -> {}",
                p0[k],
                p1[k]
            );
        }
        if gamma > 0.0 {
            assert!(d1.total_energy() < d0.total_energy());
        }
    }
}

/// Largest |E(t) − E(0)| over a run of `time` with timestep `dt`, dissipation off.
fn energy_drift(dt: f64, time: f64) -> (f64, f64) {
    let mut cfg = conservative(drum(8.0, 8.0, Ends::Periodic));
    cfg.dt = dt;
    cfg.init_speed = 0.5;
    let mut e = Engine::<f64>::new(&cfg).unwrap();
    let kinetic0 = e.diagnostics().kinetic_translational;
    let steps = (time / dt).round() as u64;
    let sample = (0.02 / dt).round() as u64;
    let worst = energy_trace(&mut e, steps, sample).unwrap().worst;
    (worst, kinetic0)
}

#[test]
fn energy_is_conserved_without_dissipation_and_error_shrinks_as_dt_squared() {
    let (coarse, k0) = energy_drift(0.004, 6.0);
    let (fine, _) = energy_drift(0.002, 6.0);
    let (finer, _) = energy_drift(0.001, 6.0);
    // The bed falls about 2 length units: E has ~40 kinetic units per grain to exchange.
    eprintln!(
        "energy error: dt 0.004 {coarse:.3e}, 0.002 {fine:.3e}, 0.001 {finer:.3e} (initial KE {k0:.3})"
    );
    // At dt = 0.001 the worst error stays below 1% of the initial kinetic energy.
    assert!(finer < 0.01 * k0, "error {finer} too large");
    let r1 = coarse / fine;
    let r2 = fine / finer;
    assert!(
        (3.0..5.5).contains(&r1) && (3.0..5.5).contains(&r2),
        "ratios {r1} {r2}: not second order"
    );
}

#[test]
fn dissipation_only_removes_energy_in_a_still_drum() {
    let mut cfg = drum(8.0, 8.0, Ends::Capped);
    cfg.omega = 1e-9;
    let mut e = Engine::<f64>::new(&cfg).unwrap();
    let mut last = e.diagnostics().total_energy();
    let start = last;
    for _ in 0..100 {
        e.run_steps(20).unwrap();
        let now = e.diagnostics().total_energy();
        assert!(
            now <= last + 1e-9 * start.abs(),
            "energy rose from {last} to {now}"
        );
        last = now;
    }
    assert!(last < start - 1.0);
}

#[test]
fn friction_torque_has_the_papers_size_for_a_sliding_contact() {
    let cfg = RunConfig {
        gravity: 0.0,
        diameter: 40.0,
        length: 20.0,
        ..drum(40.0, 20.0, Ends::Periodic)
    };
    // i below-left of j, overlapping slightly, sliding past it along +x.
    let d = [1.0, 1.2];
    let pos = [[0.0, 0.0, 0.0], [0.9, 0.0, 0.45]];
    let vel = [[0.3, 0.0, 0.0], [0.0, 0.0, 0.0]];
    let spin = [[0.0; 3]; 2];
    let e = Engine::<f64>::with_particles(&cfg, &[SMALL, BIG], &d, &pos, &vel, &spin).unwrap();
    let acc = e.accelerations_f64();
    let alpha = e.angular_accelerations_f64();
    let m = [1.0f64, 1.2f64.powi(3)];
    // Force on i, split into normal and friction parts.
    let f: Vec<f64> = (0..3).map(|k| acc[0][k] * m[0]).collect();
    let r: [f64; 3] = [-0.9, 0.0, -0.45];
    let rn = (r[0] * r[0] + r[2] * r[2]).sqrt();
    let u = [r[0] / rn, 0.0, r[2] / rn];
    let fu = f[0] * u[0] + f[2] * u[2];
    let fs = [f[0] - fu * u[0], 0.0, f[2] - fu * u[2]];
    // u × f_s has only a y component here.
    let uxfs_y = u[2] * fs[0] - u[0] * fs[2];
    let kappa = 0.2;
    let want_i = -uxfs_y / (kappa * m[0] * d[0]);
    let want_j = -uxfs_y / (kappa * m[1] * d[1]);
    assert!(uxfs_y.abs() > 1e-3, "no friction in the test contact");
    assert!(
        (alpha[0][1] - want_i).abs() < 1e-12 * want_i.abs(),
        "{} vs {want_i}",
        alpha[0][1]
    );
    assert!((alpha[1][1] - want_j).abs() < 1e-12 * want_j.abs());
    // i's surface slides down-right relative to j: the friction spins both about −y.
    assert!(alpha[0][1] < 0.0 && alpha[1][1] < 0.0);
    assert_eq!(alpha[0][0], 0.0);
}

#[test]
fn oblique_collision_spins_both_grains_the_same_way_with_equal_m_d_omega() {
    let cfg = RunConfig {
        gravity: 0.0,
        ..drum(40.0, 20.0, Ends::Periodic)
    };
    let d = [1.0, 1.0];
    let pos = [[-1.0, 0.0, 0.0], [0.3, 0.0, 0.5]];
    let vel = [[1.0, 0.0, 0.0], [0.0, 0.0, 0.0]];
    let spin = [[0.0; 3]; 2];
    let mut e =
        Engine::<f64>::with_particles(&cfg, &[SMALL, SMALL], &d, &pos, &vel, &spin).unwrap();
    e.run_steps(1000).unwrap();
    let w = e.angular_velocities_f64();
    let v = e.velocities_f64();
    assert!(v[1][0] > 0.1, "no collision: {:?}", v);
    assert!(w[0][1] < -1e-3 && w[1][1] < -1e-3, "spins {:?}", w);
    assert!((w[0][1] - w[1][1]).abs() < 1e-12);
    assert!(w[0][0].abs() < 1e-15 && w[0][2].abs() < 1e-15);
}

#[test]
fn a_grain_on_the_turning_wall_is_dragged_up_the_rising_side_and_spun() {
    let mut cfg = drum(10.0, 10.0, Ends::Periodic);
    cfg.omega = 0.5;
    // The wall acts as a grain of diameter 1 centred on its surface: rest at ~1 from it.
    let pos = [[0.0, 0.0, -4.0]];
    let e0 = Engine::<f64>::with_particles(&cfg, &[SMALL], &[1.0], &pos, &[[0.0; 3]], &[[0.0; 3]])
        .unwrap();
    let mut e = e0;
    e.run_steps(100).unwrap();
    let (p, v, w) = (
        e.positions_f64()[0],
        e.velocities_f64()[0],
        e.angular_velocities_f64()[0],
    );
    assert!(
        v[0] > 0.01 && p[0] > 0.0,
        "not dragged towards +x: x {} vx {}",
        p[0],
        v[0]
    );
    assert!(w[1] < -0.01, "not spun about −y: {:?}", w);
    // Reversing the drum reverses both.
    cfg.omega = -0.5;
    let mut r =
        Engine::<f64>::with_particles(&cfg, &[SMALL], &[1.0], &pos, &[[0.0; 3]], &[[0.0; 3]])
            .unwrap();
    r.run_steps(100).unwrap();
    assert!(r.velocities_f64()[0][0] < -0.01 && r.angular_velocities_f64()[0][1] > 0.01);
}

/// Mean height of the highest grains in the outer thirds of the drum's width.
fn surface_sides(e: &Engine<f64>, d: f64) -> (f64, f64) {
    let mut bins = [f64::NEG_INFINITY; 12];
    for p in e.positions_f64() {
        let b = (((p[0] + 0.5 * d) / d) * 12.0).floor().clamp(0.0, 11.0) as usize;
        bins[b] = bins[b].max(p[2]);
    }
    let minus = (bins[2] + bins[3]) / 2.0;
    let plus = (bins[8] + bins[9]) / 2.0;
    (minus, plus)
}

#[test]
fn a_turning_drum_develops_a_free_surface_higher_on_the_rising_side() {
    let mut cfg = drum(12.0, 6.0, Ends::Periodic);
    cfg.density = 0.35;
    let mut e = Engine::<f64>::new(&cfg).unwrap();
    let spt = cfg.steps_per_turn();
    e.run_steps((0.6 * spt) as u64).unwrap();
    let (minus, plus) = surface_sides(&e, cfg.diameter);
    eprintln!(
        "{} grains; surface height at x<0: {minus:.2}, at x>0: {plus:.2}",
        e.len()
    );
    assert!(
        plus > minus + 1.0,
        "surface not sloped towards the rising side: {minus} vs {plus}"
    );
    // Same drum turning the other way slopes the other way.
    cfg.omega = -cfg.omega;
    let mut r = Engine::<f64>::new(&cfg).unwrap();
    r.run_steps((0.6 * spt) as u64).unwrap();
    let (m2, p2) = surface_sides(&r, cfg.diameter);
    assert!(m2 > p2 + 1.0, "reverse drum: {m2} vs {p2}");
}

fn run_with_threads(
    ends: Ends,
    length: f64,
    threads: usize,
    pair_block: Option<usize>,
    steps: u64,
) -> Checkpoint {
    let mut cfg = drum(12.0, length, ends);
    cfg.threads = threads;
    let mut e = Engine::<f64>::new(&cfg).unwrap();
    if let Some(b) = pair_block {
        e.set_pair_block(b);
    }
    e.run_steps(steps).unwrap();
    e.checkpoint()
}

#[test]
fn trajectories_are_bit_identical_for_any_thread_count_and_order_of_the_pair_pass() {
    // Capped, and periodic, where the pair pass's slabs wrap around the period (a 30-long
    // drum has 18 slabs, 6 to a round). The pair pass in three sweeps, and as a wavefront of
    // blocks of a few slabs (what drums of 131,072 grains and more get): blocks of n/8 and n/6
    // particles make 14-18 groups of slabs on both drums, n/5 on the periodic one is too big
    // for 4 blocks and runs the sweeps.
    for (ends, length, steps) in [(Ends::Capped, 40.0, 1500), (Ends::Periodic, 30.0, 800)] {
        let one = run_with_threads(ends, length, 1, Some(0), steps);
        let n = one.positions.len();
        assert!(n > 256 * 2, "scene too small to split into several chunks");
        for (t, block) in [
            (2, None),
            (3, None),
            (4, None),
            (1, Some(n / 8)),
            (2, Some(n / 8)),
            (3, Some(n / 5)),
            (3, Some(n / 6)),
        ] {
            assert!(
                run_with_threads(ends, length, t, block, steps) == one,
                "{ends:?}: {t} threads, pair blocks {block:?}, differ from 1 thread in sweeps"
            );
        }
    }
}

#[test]
fn zero_threads_means_every_core() {
    let mut cfg = drum(10.0, 12.0, Ends::Periodic);
    cfg.threads = 0;
    let e = Engine::<f64>::new(&cfg).unwrap();
    let cores = std::thread::available_parallelism().unwrap().get();
    assert_eq!(e.threads(), cores);
    cfg.threads = 3;
    assert_eq!(Engine::<f64>::new(&cfg).unwrap().threads(), 3);
}

#[test]
fn the_skin_changes_the_work_but_not_the_trajectory() {
    // Pairs beyond the interaction range contribute nothing, whichever list holds them, and
    // the arrays' arrangement (re-sorted at different builds) never enters a sum. A 1.8 skin
    // makes rows longer than the pair pass's pieces of 32 partners.
    let run = |skin: f64| {
        let mut cfg = drum(10.0, 12.0, Ends::Periodic);
        cfg.skin = skin;
        let mut e = Engine::<f64>::new(&cfg).unwrap();
        e.run_steps(800).unwrap();
        (e.checkpoint(), e.rebuilds(), e.longest_neighbor_row())
    };
    let (thin, thin_builds, _) = run(0.2);
    let (thick, thick_builds, longest) = run(1.8);
    assert!(longest > 32, "rows too short to span pieces: {longest}");
    assert!(
        thin_builds > 2 * thick_builds,
        "{thin_builds} vs {thick_builds} builds"
    );
    assert!(thin.positions == thick.positions);
    assert!(thin.velocities == thick.velocities);
    assert!(thin.angular_velocities == thick.angular_velocities);
}

#[test]
fn a_skin_changed_mid_run_changes_the_work_but_not_the_trajectory() {
    // `Engine::set_skin` (what `granrot-sim bench --compare skin` alternates) builds the list
    // again at once with the new skin; the trajectory is the one of a constant skin.
    let cfg = drum(10.0, 12.0, Ends::Periodic);
    let mut steady = Engine::<f64>::new(&cfg).unwrap();
    steady.run_steps(900).unwrap();
    let mut switched = Engine::<f64>::new(&cfg).unwrap();
    for skin in [0.7, 0.25, 0.4] {
        switched.set_skin(skin).unwrap();
        switched.run_steps(300).unwrap();
    }
    assert_eq!(switched.config().skin, 0.4);
    assert_ne!(switched.rebuilds(), steady.rebuilds());
    let (a, b) = (steady.checkpoint(), switched.checkpoint());
    assert!(a.positions == b.positions);
    assert!(a.velocities == b.velocities);
    assert!(a.angular_velocities == b.angular_velocities);
    assert!(switched.set_skin(2.5).is_err(), "a skin above 2 is refused");
}

#[test]
fn the_local_rebuild_trigger_builds_fewer_lists_and_changes_nothing() {
    // A list kept past half the skin while no missing pair can touch gives the forces a
    // fresh one would; the turning bed needs fewer builds for it.
    for ends in [Ends::Periodic, Ends::Capped] {
        let run = |local: bool| {
            let mut cfg = drum(10.0, 12.0, ends);
            cfg.omega = 1.0;
            cfg.threads = 2;
            let mut e = Engine::<f64>::new(&cfg).unwrap();
            e.set_local_trigger(local);
            e.run_steps(1500).unwrap();
            (e.checkpoint(), e.rebuilds())
        };
        let ((usual, usual_builds), (local, local_builds)) = (run(false), run(true));
        assert!(local.positions == usual.positions, "{ends:?}");
        assert!(local.velocities == usual.velocities, "{ends:?}");
        assert!(
            local.angular_velocities == usual.angular_velocities,
            "{ends:?}"
        );
        assert!(
            10 * local_builds < 9 * usual_builds,
            "{ends:?}: {local_builds} builds against {usual_builds}"
        );
    }
}

#[test]
fn a_run_continued_from_a_checkpoint_is_bit_identical() {
    let mut cfg = drum(10.0, 12.0, Ends::Periodic);
    cfg.threads = 2;
    let mut whole = Engine::<f64>::new(&cfg).unwrap();
    whole.run_steps(1200).unwrap();
    let mut first = Engine::<f64>::new(&cfg).unwrap();
    first.run_steps(500).unwrap();
    let ck = first.checkpoint();
    let mut second =
        Engine::<f64>::from_checkpoint(&cfg, first.species(), first.diameters(), &ck).unwrap();
    second.run_steps(700).unwrap();
    assert!(second.checkpoint().positions == whole.checkpoint().positions);
    assert!(second.checkpoint().velocities == whole.checkpoint().velocities);
    assert!(second.checkpoint().angular_velocities == whole.checkpoint().angular_velocities);
    // f32 state round-trips through the f64 checkpoint exactly as well.
    let mut whole32 = Engine::<f32>::new(&cfg).unwrap();
    whole32.run_steps(600).unwrap();
    let mut a32 = Engine::<f32>::new(&cfg).unwrap();
    a32.run_steps(250).unwrap();
    let mut b32 =
        Engine::<f32>::from_checkpoint(&cfg, a32.species(), a32.diameters(), &a32.checkpoint())
            .unwrap();
    b32.run_steps(350).unwrap();
    assert!(b32.checkpoint().positions == whole32.checkpoint().positions);
    // A checkpoint of the other arithmetic is refused.
    assert!(matches!(
        Engine::<f64>::from_checkpoint(&cfg, a32.species(), a32.diameters(), &a32.checkpoint()),
        Err(ModelError::Resume(_))
    ));
}

#[test]
fn f32_arithmetic_follows_f64_closely_over_a_short_run() {
    let cfg = drum(10.0, 8.0, Ends::Periodic);
    let mut a = Engine::<f64>::new(&cfg).unwrap();
    let mut b = Engine::<f32>::new(&cfg).unwrap();
    a.run_steps(300).unwrap();
    b.run_steps(300).unwrap();
    let worst = a
        .positions_f64()
        .iter()
        .zip(b.positions_f64())
        .map(|(p, q)| (0..3).map(|k| (p[k] - q[k]).abs()).fold(0.0, f64::max))
        .fold(0.0, f64::max);
    assert!(worst < 1e-2, "f32 drifted {worst} from f64 in 300 steps");
}

#[test]
fn the_guard_stops_a_run_whose_timestep_is_far_too_large() {
    let mut cfg = drum(10.0, 8.0, Ends::Capped);
    cfg.dt = 0.08;
    cfg.init_speed = 3.0;
    let mut e = Engine::<f64>::new(&cfg).unwrap();
    let err = e.run_steps(5000).unwrap_err();
    match err {
        ModelError::Unstable {
            step, ref advice, ..
        } => {
            assert!(step > 0 && step < 5000);
            assert!(advice.contains("reduce dt"));
        }
        other => panic!("unexpected {other}"),
    }
    let msg = err.to_string();
    assert!(msg.contains("step") && !msg.contains('\n'), "{msg}");
    // The paper's timestep passes the guard on the same scene.
    cfg.dt = 0.005;
    let mut ok = Engine::<f64>::new(&cfg).unwrap();
    ok.run_steps(3000).unwrap();
}

#[test]
fn invalid_parameters_are_refused_before_running() {
    let base = drum(10.0, 8.0, Ends::Periodic);
    for bad in [
        RunConfig {
            dt: 0.0,
            ..base.clone()
        },
        RunConfig {
            dt: -1.0,
            ..base.clone()
        },
        RunConfig {
            diameter: -3.0,
            ..base.clone()
        },
        RunConfig {
            length: f64::NAN,
            ..base.clone()
        },
        RunConfig {
            density: 0.0,
            ..base.clone()
        },
        RunConfig {
            gamma_ss: -1.0,
            ..base.clone()
        },
    ] {
        assert!(
            matches!(Engine::<f64>::new(&bad), Err(ModelError::Config(_))),
            "{bad:?} accepted"
        );
    }
    // A density whose lattice overlaps cannot be placed.
    let dense = RunConfig {
        density: 3.0,
        ..base.clone()
    };
    let e = Engine::<f64>::new(&dense);
    assert!(
        matches!(e, Err(ModelError::Config(ref m)) if m.contains("density")),
        "{:?}",
        e.err()
    );
    // A density too low to place anything.
    let sparse = RunConfig {
        density: 0.001,
        ..base
    };
    assert!(matches!(
        Engine::<f64>::new(&sparse),
        Err(ModelError::Config(_))
    ));
}
