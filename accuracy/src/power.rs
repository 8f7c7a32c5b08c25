//! The energy balance of the model in steady rotation: the power the turning wall puts into
//! the grains and the power the contacts dissipate, evaluated with the one force law
//! [`model::contact::contact`] on the contacts of the reference loop
//! ([`model::reference::Model::for_each_contact`]) of a snapshot (positions, full-step
//! velocities and spins).
//!
//! With `E = K_t + K_r + U` (U: gravity plus the WCA potential of Eq. (1)), every contact's
//! power on its grains, `F·v_rel + τ_i·ω_i + τ_j·ω_j` with the torques `τ = I α =
//! −(d/2) r̂ × f_s` of the paper's `m d α = −r̂ × f_s / κ`, splits into the conservative
//! part `f_v·v_rel` (it changes U), and, for a wall contact, the work of the moving wall
//! `F·(Ω s)` (Sec. II: wall velocity Ω s); what remains is dissipation by normal damping
//! (Eq. (2)) and sliding friction (Eq. (3)). So `dE/dt = P_wall + P_diss` exactly in
//! continuous time; the time average of `dE/dt` is 0 in steady rotation, and what is left
//! of `P_wall + P_diss` measures the integrator's error and the sampling noise.

use model::BIG;
use model::RunConfig;
use model::Vec3;
use model::reference::{Grains, Model, Partner};
use model::{Bounds, NeighborList};

/// Power input by the wall and power of the dissipative forces (negative), in energy per
/// time unit, at one instant.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Power {
    #[serde(deserialize_with = "crate::json::nan_if_null")]
    pub wall_input: f64,
    #[serde(deserialize_with = "crate::json::nan_if_null")]
    pub dissipation: f64,
}

/// One snapshot of a run, in f64 and particle-id order.
pub struct Snapshot<'a> {
    pub species: &'a [u8],
    pub diameters: &'a [f64],
    pub positions: &'a [[f64; 3]],
    pub velocities: &'a [[f64; 3]],
    pub spins: &'a [[f64; 3]],
}

fn v3(a: [f64; 3]) -> Vec3<f64> {
    Vec3::new(a[0], a[1], a[2])
}

/// Indices are ids: the snapshot is in id order.
impl Grains<f64> for Snapshot<'_> {
    fn len(&self) -> usize {
        self.positions.len()
    }
    fn position(&self, i: usize) -> Vec3<f64> {
        v3(self.positions[i])
    }
    fn velocity(&self, i: usize) -> Vec3<f64> {
        v3(self.velocities[i])
    }
    fn spin(&self, i: usize) -> Vec3<f64> {
        v3(self.spins[i])
    }
    fn diameter(&self, i: usize) -> f64 {
        self.diameters[i]
    }
    fn species(&self, i: usize) -> usize {
        self.species[i].min(BIG) as usize
    }
}

/// `P_wall` and `P_diss` of a snapshot of a run of `cfg`.
pub fn power(cfg: &RunConfig, s: &Snapshot) -> Power {
    let n = s.positions.len();
    let pos: Vec<Vec3<f64>> = s.positions.iter().map(|&p| v3(p)).collect();
    let mut nbl = NeighborList::default();
    let bounds = Bounds {
        diameter: cfg.diameter,
        length: cfg.length,
        periodic: cfg.periodic(),
    };
    // Places are ids here: the snapshot is in id order.
    let ids: Vec<u32> = (0..n as u32).collect();
    nbl.build(&pos, s.diameters, &ids, bounds, 0.0);
    let mut p = Power::default();
    Model::<f64>::new(cfg).for_each_contact(s, &nbl, |c| {
        let cf = c.force();
        // With no relative motion only the repulsion f_v remains.
        let fv = model::contact::contact(c.r, c.r2, c.d, Vec3::zero(), Vec3::zero(), c.coef).force;
        let (vi, wi, di) = (s.velocity(c.i), s.spin(c.i), s.diameters[c.i]);
        match c.partner {
            Partner::Particle(j) => {
                let (wj, dj) = (s.spin(j), s.diameters[j]);
                let spin_power = -(cf.spin_torque.dot(wi * di + wj * dj)) * 0.5;
                p.dissipation += cf.force.dot(c.v) + spin_power - fv.dot(c.v);
            }
            Partner::Curved | Partner::Cap => {
                let total = cf.force.dot(vi) - 0.5 * di * cf.spin_torque.dot(wi);
                // v_i − v_iw = Ω s, the wall's velocity at the contact.
                let input = cf.force.dot(vi - c.v);
                p.wall_input += input;
                p.dissipation += total - input - fv.dot(vi);
            }
        }
    });
    p
}

#[cfg(test)]
mod tests {
    use super::*;
    use model::Engine;

    fn snapshot_power(e: &Engine<f64>) -> Power {
        let (x, v, w) = (
            e.positions_f64(),
            e.velocities_f64(),
            e.angular_velocities_f64(),
        );
        power(
            e.config(),
            &Snapshot {
                species: e.species(),
                diameters: e.diameters(),
                positions: &x,
                velocities: &v,
                spins: &w,
            },
        )
    }

    #[test]
    fn power_balance_matches_the_energy_change_of_a_short_interval() {
        let cfg = RunConfig {
            diameter: 10.0,
            length: 6.0,
            threads: 1,
            dt: 0.001,
            ..RunConfig::default()
        };
        let mut e = Engine::<f64>::new(&cfg).unwrap();
        e.run_steps(3000).unwrap();
        // dE/dt over 20 steps against the mean of P at the ends (trapezoid).
        let e0 = e.diagnostics().total_energy();
        let p0 = snapshot_power(&e);
        let mut sum = 0.5 * (p0.wall_input + p0.dissipation);
        for k in 0..20 {
            e.run_steps(1).unwrap();
            let p = snapshot_power(&e);
            let w = if k == 19 { 0.5 } else { 1.0 };
            sum += w * (p.wall_input + p.dissipation);
        }
        let de = e.diagnostics().total_energy() - e0;
        let predicted = sum * cfg.dt;
        assert!(
            p0.dissipation < 0.0,
            "dissipation must remove energy: {p0:?}"
        );
        assert!(
            (de - predicted).abs() < 0.05 * predicted.abs().max(1e-3),
            "dE {de} vs integrated power {predicted}"
        );
    }

    #[test]
    fn a_still_drum_puts_no_power_in() {
        let cfg = RunConfig {
            diameter: 10.0,
            length: 6.0,
            threads: 1,
            omega: 1e-12,
            ..RunConfig::default()
        };
        let mut e = Engine::<f64>::new(&cfg).unwrap();
        e.run_steps(400).unwrap();
        let p = snapshot_power(&e);
        assert!(p.wall_input.abs() < 1e-6, "{p:?}");
        assert!(p.dissipation < 0.0);
    }
}
