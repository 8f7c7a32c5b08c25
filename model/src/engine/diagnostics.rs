//! Whole-system observables at one instant: kinetic energies (`m = d³`, `I = κ m d²/2`),
//! potential energy (gravity and the WCA potential whose gradient is Eq. (1)), overlaps and
//! contact counts (the contacts of [`crate::reference`]'s loop), summed in id order over fixed chunks so that the values do not depend on
//! the thread count or the arrangement of the arrays.

use super::Engine;
use super::store::Widened;
use crate::chunks::CHUNK;
use crate::chunks::{self, Team};
use crate::contact;
use crate::real::Real;
use crate::reference::Model;

/// Whole-system observables at one instant.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Diagnostics {
    pub kinetic_translational: f64,
    pub kinetic_rotational: f64,
    /// Gravitational plus repulsive (WCA) potential energy.
    pub potential: f64,
    /// Largest relative overlap `1 − r/d_ij` over all contacts (0 if none overlap).
    pub max_overlap: f64,
    /// Mean of `max(0, 1 − r/d_ij)` over all contacts.
    pub mean_overlap: f64,
    /// Pairs and particle-wall contacts within the interaction range.
    pub contacts: u64,
}

impl Diagnostics {
    pub fn total_energy(&self) -> f64 {
        self.kinetic_translational + self.kinetic_rotational + self.potential
    }
}

impl<R: Real> Engine<R> {
    /// Energies, overlaps and contacts now (uses the full-step velocities).
    pub fn diagnostics(&self) -> Diagnostics {
        Team::scope(self.threads, || self.diagnostics_inner())
    }

    fn diagnostics_inner(&self) -> Diagnostics {
        let kappa = self.cfg.kappa;
        let g = self.cfg.gravity;
        // In f64 whatever the engine's arithmetic.
        let model = Model::<f64>::new(&self.cfg);
        let grains = Widened(&self.store);
        #[derive(Default, Clone, Copy)]
        struct Acc {
            kt: f64,
            kr: f64,
            pe: f64,
            max_ov: f64,
            sum_ov: f64,
            contacts: u64,
        }
        // One partial sum per fixed chunk, combined in chunk order: deterministic.
        let tasks: Vec<usize> = (0..self.len().div_ceil(CHUNK)).collect();
        let parts: Vec<Acc> = chunks::run(tasks, |_, c| {
            let mut a = Acc::default();
            // In id order (the sums' order), whatever the arrangement of the arrays.
            for o in c * CHUNK..((c + 1) * CHUNK).min(self.len()) {
                let i = self.store.at[o] as usize;
                let d = self.store.diameters[o];
                let m = d * d * d;
                let (p, v, w) = (
                    self.store.pos[i].to_f64(),
                    self.store.vel[i].to_f64(),
                    self.store.omega[i].to_f64(),
                );
                let v2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
                let w2 = w[0] * w[0] + w[1] * w[1] + w[2] * w[2];
                a.kt += 0.5 * m * v2;
                a.kr += 0.5 * (0.5 * kappa * m * d * d) * w2;
                a.pe += m * g * p[2];
                // The pairs of this particle's row, then its walls.
                model.row_contacts(&grains, &self.nbl, i, |c| {
                    let ov = (1.0 - c.r2.sqrt() / c.d).max(0.0);
                    a.max_ov = a.max_ov.max(ov);
                    a.sum_ov += ov;
                    a.contacts += 1;
                    a.pe += contact::wca_potential(c.r2, c.d);
                });
            }
            a
        });
        let mut t = Acc::default();
        for a in parts {
            t.kt += a.kt;
            t.kr += a.kr;
            t.pe += a.pe;
            t.max_ov = t.max_ov.max(a.max_ov);
            t.sum_ov += a.sum_ov;
            t.contacts += a.contacts;
        }
        Diagnostics {
            kinetic_translational: t.kt,
            kinetic_rotational: t.kr,
            potential: t.pe,
            max_overlap: t.max_ov,
            mean_overlap: if t.contacts > 0 {
                t.sum_ov / t.contacts as f64
            } else {
                0.0
            },
            contacts: t.contacts,
        }
    }
}
