//! The wall pass, per particle: the curved wall and the nearer end cap through the one force
//! law (the wall acts as a particle of diameter 1, [`crate::container`]), added to the
//! particle's pair sums; then Newton's law with gravity, `a = F/m − g ẑ` and
//! `α = −(Σ r̂ × f_s)/(κ m d)` ([`integrator::accelerations`]); and, during a step, the
//! closing half kick of the leapfrog ([`integrator::half_kick`]), fused into this pass so
//! that the particles are swept once fewer per step.

use super::integrator;
use super::lanes::{BATCH, LawLanes};
use super::pair_pass::PairForce;
use crate::chunks::CHUNK;
use crate::contact::{self, Coefficients};
use crate::container::Container;
use crate::dispatch::{Kernels, vector_kernel};
use crate::real::Real;
use crate::vec::Vec3;

/// Inputs of the wall pass.
pub(super) struct WallPass<'a, R> {
    pub(super) id: &'a [u32],
    pub(super) pos: &'a [Vec3<R>],
    pub(super) diam: &'a [R],
    pub(super) species: &'a [u8],
    pub(super) inv_mass: &'a [R],
    pub(super) inv_kmd: &'a [R],
    pub(super) container: Container<R>,
    pub(super) coef_w: [Coefficients<R>; 2],
    pub(super) g: Vec3<R>,
    pub(super) kick: Option<R>,
    pub(super) kernels: Kernels,
}

// The wall pass indexes a chunk's particles with a mask.
const _: () = assert!(CHUNK.is_power_of_two());

/// Wall contacts evaluated together by [`WallPass::walls`], as the pair pass does for pairs.
#[derive(Clone, Copy)]
struct WallLanes<R> {
    law: LawLanes<R>,
    /// The particle of each lane, as an index into the task's chunk.
    k: [usize; BATCH],
    /// Its spin, which the wall's friction sees.
    w: [[R; BATCH]; 3],
}

/// One task's particles in the wall pass: what it reads and writes of them.
pub(super) struct WallChunk<'a, R> {
    pub(super) acc: &'a mut [Vec3<R>],
    pub(super) alpha: &'a mut [Vec3<R>],
    pub(super) vel: &'a mut [Vec3<R>],
    pub(super) omega: &'a mut [Vec3<R>],
    pub(super) load: &'a mut [PairForce<R>],
}

impl<R: Real> WallPass<'_, R> {
    vector_kernel! {
    /// Accelerations of particles `first..`: their pair sums from `load` (left zeroed for the
    /// next step), then the curved wall, then the end cap.
    ///
    /// Two sweeps over the chunk: the first finds the wall contacts and evaluates them in
    /// lanes of [`BATCH`] (vector code, as the pair pass), adding each into its particle's
    /// `load` in the order found; the second turns the sums into accelerations and kicks.
    pub(super) fn particles / particles_avx2 => particles_body(
        &self,
        first: usize,
        chunk: WallChunk<'_, R>,
    ) -> (R, usize);
    }

    #[inline(always)]
    fn particles_body(&self, first: usize, chunk: WallChunk<'_, R>) -> (R, usize) {
        let WallChunk {
            acc,
            alpha,
            vel,
            omega,
            load,
        } = chunk;
        let len = acc.len().min(CHUNK);
        let mut low = [R::infinity(); CHUNK];
        let mut lanes = WallLanes {
            law: LawLanes::new(),
            k: [0; BATCH],
            w: [[R::zero(); BATCH]; 3],
        };
        let mut n = 0usize;
        for k in 0..len {
            let i = first + k;
            let (pi, vi, di) = (self.pos[i], vel[k], self.diam[i]);
            let dw = Container::<R>::contact_diameter(di);
            for w in [
                self.container.curved(pi, vi, di),
                self.container.cap(pi, vi, di),
            ]
            .into_iter()
            .flatten()
            {
                let r2 = w.r.norm2();
                if contact::in_range(r2, dw) {
                    let c = self.coef_w[self.species[i] as usize & 1];
                    let q = n & (BATCH - 1);
                    let wi = omega[k];
                    lanes.k[q] = k;
                    lanes.law.set(q, [w.r.x, w.r.y, w.r.z], r2, dw, w.v, c);
                    (lanes.w[0][q], lanes.w[1][q], lanes.w[2][q]) = (wi.x, wi.y, wi.z);
                    n += 1;
                    if n == BATCH {
                        Self::walls(&lanes, BATCH, load, &mut low);
                        n = 0;
                    }
                }
            }
        }
        Self::walls(&lanes, n, load, &mut low);
        let mut best = (R::infinity(), usize::MAX);
        for k in 0..len {
            let i = first + k;
            let PairForce { f, t } = std::mem::take(&mut load[k]);
            (acc[k], alpha[k]) =
                integrator::accelerations(f, t, self.inv_mass[i], self.inv_kmd[i], self.g);
            if let Some(h) = self.kick {
                integrator::half_kick(&mut vel[k], &mut omega[k], acc[k], alpha[k], h);
            }
            let (id, low) = (self.id[i] as usize, low[k]);
            if low < best.0 || (low == best.0 && low < R::infinity() && id < best.1) || low.is_nan()
            {
                best = (low, id);
            }
        }
        best
    }

    /// The contact law on every lane, added for the first `n` in lane order into their
    /// particles' `load`; `low` keeps each particle's smallest `r²/d_iw²`.
    #[inline(always)]
    fn walls(l: &WallLanes<R>, n: usize, load: &mut [PairForce<R>], low: &mut [R; CHUNK]) {
        let (out, ratio) = l.law.eval(|q| Vec3::new(l.w[0][q], l.w[1][q], l.w[2][q]));
        for q in 0..n.min(BATCH) {
            let k = l.k[q] & (CHUNK - 1);
            let p = &mut load[k];
            p.f += Vec3::new(out[0][q], out[1][q], out[2][q]);
            p.t += Vec3::new(out[3][q], out[4][q], out[5][q]);
            low[k] = low[k].min(ratio[q]);
        }
    }
}
