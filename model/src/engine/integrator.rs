//! The leapfrog of the paper (Sec. II), in one place: per step of δt,
//!
//! 1. the opening half kick `v += δt/2 a`, `ω += δt/2 α` and the drift `r += δt v`
//!    ([`half_kick`], [`drift`]; one pass over the particles, `Engine::kick_and_drift`);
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
use crate::chunks::CHUNK;
use crate::error::ModelError;
use crate::params::RunConfig;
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

/// The step's constants in the engine's arithmetic, made once from the configuration: the
/// same values every step (`R::of` of the same f64 each time gave the same bits).
#[derive(Clone, Copy, Debug)]
pub(super) struct Integration<R> {
    pub dt: R,
    /// `δt/2`, the size of each half kick.
    pub half_dt: R,
    /// The neighbour list's skin: a list stays valid while no particle moved half of it.
    pub skin: R,
    /// `1 − max_overlap`: the smallest `r/d_ij` the guard lets through.
    pub overlap_bound: R,
}

impl<R: Real> Integration<R> {
    pub fn new(cfg: &RunConfig) -> Self {
        Integration {
            dt: R::of(cfg.dt),
            half_dt: R::of(0.5 * cfg.dt),
            skin: R::of(cfg.skin),
            overlap_bound: R::of(1.0 - cfg.max_overlap),
        }
    }
}

impl<R: Real> Engine<R> {
    /// Stage 1 of a step: the opening half kick and the drift, one pass over the particles.
    /// Gives the largest squared move of any particle since the last list build; stops at
    /// the first particle (by id) that left the container or became non-finite.
    pub(super) fn kick_and_drift(&mut self) -> Result<R, ModelError> {
        let Integration { dt, half_dt, .. } = self.integration;
        let drum = self.drum;
        let period = drum.period();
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
                half_kick(&mut v[k], &mut w[k], a[k], al[k], half_dt);
                let q = drift(p[k], v[k], dt, period);
                p[k] = q;
                if !(q.is_finite() && drum.container.contains(q) && w[k].is_finite()) {
                    bad = bad.min(id[c * CHUNK + k] as usize);
                }
                let mut d = q - rp[k];
                if let Some((length, half)) = period {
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
        Ok(max_d2)
    }

    /// Stage 2's test: the list must be rebuilt when some particle moved half the skin since
    /// its build (NaN moves too) and the local trigger, if on, finds a pair it may miss.
    pub(super) fn list_is_stale(&mut self, max_d2: R) -> bool {
        let skin = self.integration.skin;
        (max_d2 * R::of(4.0) >= skin * skin || max_d2.is_nan())
            && self
                .trigger
                .as_mut()
                .is_none_or(|t| t.missed(&self.store.pos, &self.store.ref_pos, max_d2, skin))
    }

    /// The guard's overlap test on the last force evaluation.
    pub(super) fn guard_overlap(&self) -> Result<(), ModelError> {
        let bound = self.integration.overlap_bound;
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
