//! The leapfrog of the paper (Sec. II), in one place: per step of δt,
//!
//! 1. the opening half kick `v += δt/2 a`, `ω += δt/2 α` and the drift `r += δt v`
//!    ([`half_kick`], [`drift`]; one pass over the particles, [`Engine::step_inner`]);
//! 2. the forces at the new positions with the half-step `v` and `ω` (damping and friction
//!    see them), turned into `a = F/m − g ẑ` and `α = −(Σ r̂ × f_s)/(κ m d)` with `m = d³`
//!    ([`accelerations`], gravity [`gravity`]);
//! 3. the closing half kick `v += δt/2 a`, `ω += δt/2 α` ([`half_kick`] again, applied by the
//!    wall pass as it computes each particle's accelerations, to save a pass).
//!
//! No rotational coordinates are kept. The stability guard stops the run at the first
//! particle that leaves the container or turns non-finite, and at an overlap beyond
//! `max_overlap` of a contact diameter.

use super::Engine;
use crate::chunks;
use crate::error::ModelError;
use crate::neighbor::CHUNK;
use crate::periodic::{min_image, wrap};
use crate::real::Real;
use crate::vec::Vec3;

/// Half a kick: `v += h a`, `ω += h α` with `h = δt/2`.
#[inline(always)]
pub(super) fn half_kick<R: Real>(
    v: &mut Vec3<R>,
    w: &mut Vec3<R>,
    a: Vec3<R>,
    alpha: Vec3<R>,
    h: R,
) {
    *v += a * h;
    *w += alpha * h;
}

/// The drift `r + δt v`, wrapped into `[-L/2, L/2)` along a periodic axis (`period`: `L`
/// and `L/2`).
#[inline(always)]
pub(super) fn drift<R: Real>(p: Vec3<R>, v: Vec3<R>, dt: R, period: Option<(R, R)>) -> Vec3<R> {
    let mut q = p + v * dt;
    if let Some((length, half)) = period {
        q.y = wrap(q.y, length, half);
    }
    q
}

/// Gravity's acceleration, `−g ẑ`.
pub(super) fn gravity<R: Real>(g: f64) -> Vec3<R> {
    Vec3::new(R::zero(), R::zero(), -R::of(g))
}

/// Newton's laws for one particle: the summed force `f` and spin torque `t` (`Σ r̂ × f_s`)
/// give `a = f/m + g` and `α = −t/(κ m d)`.
#[inline(always)]
pub(super) fn accelerations<R: Real>(
    f: Vec3<R>,
    t: Vec3<R>,
    inv_mass: R,
    inv_kmd: R,
    g: Vec3<R>,
) -> (Vec3<R>, Vec3<R>) {
    (f * inv_mass + g, t * (-inv_kmd))
}

impl<R: Real> Engine<R> {
    /// One step: opening half kick and drift, the list if it must be rebuilt, the forces
    /// with the closing half kick, the guard.
    pub(super) fn step_inner(&mut self) -> Result<(), ModelError> {
        let dt = R::of(self.cfg.dt);
        let hdt = R::of(0.5 * self.cfg.dt);
        let container = self.container;
        let periodic = self.bounds.periodic;
        let (length, half) = (R::of(self.cfg.length), R::of(0.5 * self.cfg.length));
        let period = periodic.then_some((length, half));
        // Kick and drift, tracking the largest move since the last list build and the first
        // particle (by id) that left the container or became non-finite.
        let s = &mut self.store;
        let id = &s.id;
        let tasks: Vec<_> = s
            .pos
            .chunks_mut(CHUNK)
            .zip(s.vel.chunks_mut(CHUNK))
            .zip(s.omega.chunks_mut(CHUNK))
            .zip(s.acc.chunks(CHUNK).zip(s.alpha.chunks(CHUNK)))
            .zip(s.ref_pos.chunks(CHUNK))
            .collect();
        let (max_d2, bad) = chunks::run(tasks, |c, ((((p, v), w), (a, al)), rp)| {
            let mut m = R::zero();
            let mut bad = usize::MAX;
            for k in 0..p.len() {
                half_kick(&mut v[k], &mut w[k], a[k], al[k], hdt);
                let q = drift(p[k], v[k], dt, period);
                p[k] = q;
                if !(q.is_finite() && container.contains(q) && w[k].is_finite()) {
                    bad = bad.min(id[c * CHUNK + k] as usize);
                }
                let mut d = q - rp[k];
                if periodic {
                    d.y = min_image(d.y, length, half);
                }
                m = m.max(d.norm2());
            }
            (m, bad)
        })
        .into_iter()
        .fold((R::zero(), usize::MAX), |a, b| (a.0.max(b.0), a.1.min(b.1)));
        self.step += 1;
        if bad != usize::MAX {
            return Err(self.escaped(bad));
        }
        let skin = R::of(self.cfg.skin);
        // NaN displacements also force a rebuild.
        if (max_d2 * R::of(4.0) >= skin * skin || max_d2.is_nan())
            && self
                .trigger
                .as_mut()
                .is_none_or(|t| t.missed(&self.store.pos, &self.store.ref_pos, max_d2, skin))
        {
            self.rebuild();
        }
        self.compute_forces(Some(hdt));
        self.guard_overlap()
    }

    /// The guard's overlap test on the last force evaluation.
    fn guard_overlap(&self) -> Result<(), ModelError> {
        let bound = R::of(1.0 - self.cfg.max_overlap);
        if self.last.min_ratio2 < bound * bound || self.last.min_ratio2.is_nan() {
            let i = self.last.min_ratio_particle;
            let ov = 100.0 * (1.0 - self.last.min_ratio2.f64().sqrt());
            return Err(self.unstable(format!(
                "particle {i} overlaps a neighbour or wall by {ov:.1}% of the contact diameter (limit {:.0}%)",
                100.0 * self.cfg.max_overlap
            )));
        }
        Ok(())
    }

    fn unstable(&self, what: String) -> ModelError {
        ModelError::Unstable {
            step: self.step,
            time: self.time(),
            what,
            advice: format!(
                "reduce dt (now {}; the paper uses 0.005) or check the parameters",
                self.cfg.dt
            ),
        }
    }

    /// The error for particle (id) `i`.
    fn escaped(&self, i: usize) -> ModelError {
        let place = self.store.at[i] as usize;
        let p = self.store.pos[place].to_f64();
        let what = if !self.store.pos[place].is_finite() || !self.store.omega[place].is_finite() {
            format!("particle {i} has a non-finite position or spin")
        } else {
            let rho = (p[0] * p[0] + p[2] * p[2]).sqrt();
            format!(
                "particle {i} left the container (distance from axis {rho:.3}, D/2 = {}; y = {:.3}, L/2 = {})",
                0.5 * self.cfg.diameter,
                p[1],
                0.5 * self.cfg.length
            )
        };
        self.unstable(what)
    }
}
