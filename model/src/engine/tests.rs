//! Tests of the engine's parts together: the lists it keeps, and its vector kernels against
//! the reference contact loop.

use super::*;
use crate::contact::CUTOFF2_FACTOR;
use crate::params::Ends;
use crate::periodic::min_image;

fn drum(length: f64, ends: Ends) -> RunConfig {
    RunConfig {
        length,
        ends,
        ..RunConfig::default()
    }
}

#[test]
fn a_list_kept_past_half_the_skin_still_holds_every_touching_pair() {
    // A tumbling bed, periodic and capped, a thin skin so that lists are often kept past
    // the usual test: at every step, every pair in contact range must be in the list.
    for ends in [Ends::Periodic, Ends::Capped] {
        let cfg = RunConfig {
            diameter: 10.0,
            length: 12.0,
            skin: 0.2,
            omega: 1.0,
            ..drum(12.0, ends)
        };
        let mut e = Engine::<f64>::new(&cfg).unwrap();
        let (period, half) = (cfg.length, 0.5 * cfg.length);
        let skin2 = cfg.skin * cfg.skin;
        let mut kept = 0;
        for _ in 0..1500 {
            e.step().unwrap();
            let moved2 = (0..e.len())
                .map(|i| {
                    let mut d = e.store.pos[i] - e.store.ref_pos[i];
                    if cfg.periodic() {
                        d.y = min_image(d.y, period, half);
                    }
                    d.norm2()
                })
                .fold(0.0, f64::max);
            kept += (4.0 * moved2 >= skin2) as usize;
            for i in 0..e.len() {
                for j in 0..e.len() {
                    if e.store.id[j] <= e.store.id[i] {
                        continue;
                    }
                    let mut r = e.store.pos[i] - e.store.pos[j];
                    if cfg.periodic() {
                        r.y = min_image(r.y, period, half);
                    }
                    let dij = 0.5 * (e.store.diam[i] + e.store.diam[j]);
                    if r.norm2() < CUTOFF2_FACTOR * dij * dij {
                        assert!(
                            e.nbl.of(i).contains(&(j as u32)),
                            "{ends:?}, step {}: ids {} and {} touch but are not listed",
                            e.step_count(),
                            e.store.id[i],
                            e.store.id[j]
                        );
                    }
                }
            }
        }
        // The check above must have met lists past the usual test, often.
        assert!(kept > 150, "{ends:?}: only {kept} steps past half the skin");
    }
}

/// The forces of the pair and wall passes (vector or scalar copy) against the reference
/// contact loop, bit for bit: the loop visits the rows in the order of the pair pass's
/// slabs (the groups one after the other), so every particle's pair forces are summed in
/// the same order, and each particle's walls are added after all pairs, as the wall pass
/// does.
fn kernels_match_the_reference<R: Real>(ends: Ends, block: Option<usize>, kernels: Kernels) {
    use crate::reference::Partner;
    let cfg = RunConfig {
        diameter: 10.0,
        omega: 1.0,
        seed: 3,
        threads: 2,
        ..drum(16.0, ends)
    };
    let mut e = Engine::<R>::new(&cfg).unwrap();
    e.set_kernels(kernels);
    if let Some(b) = block {
        e.set_pair_block(b);
    }
    e.run_steps(300).unwrap();
    e.compute_forces();
    assert!(e.slabs.count > 6 && e.slabs.groups.len() >= 3);
    let n = e.len();
    let rows: Vec<u32> = e
        .slabs
        .groups
        .iter()
        .flatten()
        .flat_map(|&s| e.slabs.places(s as usize).iter().copied())
        .collect();
    assert_eq!(rows.len(), n);
    let mut load = vec![PairForce::<R>::default(); n];
    let mut walls = vec![Vec::new(); n];
    let model = Model::<R>::new(&cfg);
    model.for_each_contact(&store::Placed(&e.store, rows), &e.nbl, |c| {
        let cf = c.force();
        if let Partner::Particle(j) = c.partner {
            load[c.i].f += cf.force;
            load[c.i].t += cf.spin_torque;
            load[j].f -= cf.force;
            load[j].t += cf.spin_torque;
        } else {
            walls[c.i].push(cf);
        }
    });
    let g = integrator::gravity::<R>(cfg.gravity);
    let s = &e.store;
    for i in 0..n {
        for w in &walls[i] {
            load[i].f += w.force;
            load[i].t += w.spin_torque;
        }
        let (a, alpha) =
            integrator::accelerations(load[i].f, load[i].t, s.inv_mass[i], s.inv_kmd[i], g);
        assert!(
            a == s.acc[i] && alpha == s.alpha[i],
            "{} {ends:?} {kernels:?}: particle {}: {:?} {:?} against the reference {a:?} {alpha:?}",
            R::NAME,
            s.id[i],
            s.acc[i],
            s.alpha[i]
        );
    }
    let touching = walls.iter().filter(|w| !w.is_empty()).count();
    assert!(
        touching > n / 10,
        "{ends:?}: {touching} particles at a wall"
    );
}

#[test]
fn the_vector_kernels_give_the_reference_contact_loops_forces() {
    for kernels in [Kernels::Auto, Kernels::Scalar] {
        for (ends, block) in [(Ends::Periodic, None), (Ends::Capped, Some(64))] {
            kernels_match_the_reference::<f64>(ends, block, kernels);
            kernels_match_the_reference::<f32>(ends, block, kernels);
        }
    }
}
