//! The pair pass: every touching pair of the neighbour list once, through the one force law
//! ([`contact::contact`], Eqs. (1)-(4) of the paper), its force added into both particles'
//! sums (`+f` on the row's particle, `−f` on its partner) and its spin torque `r̂ × f_s`
//! into both. Rows come in the order the slabs give ([`super::slabs`]), partners in ascending
//! id, and the sums are taken in that order.

use super::lanes::{BATCH, LawLanes};
use crate::contact::{self, CUTOFF2_FACTOR, Coefficients};
use crate::dispatch::{Kernels, vector_kernel};
use crate::neighbor::NeighborList;
use crate::periodic::min_image;
use crate::real::Real;
use crate::vec::Vec3;

/// A force and a spin torque side by side: what the pairs do to one particle, summed.
#[derive(Clone, Copy, Debug, Default)]
#[repr(C)]
pub(super) struct PairForce<R> {
    pub(super) f: Vec3<R>,
    pub(super) t: Vec3<R>,
}

/// Where the pair pass adds its forces: the engine's `load`, one slot per place.
#[derive(Clone, Copy)]
pub(super) struct LoadPtr<R>(pub(super) *mut PairForce<R>);
// SAFETY: the pair pass's tasks write disjoint slots (see `Slabs`), and the slots outlive it.
unsafe impl<R: Send> Send for LoadPtr<R> {}
unsafe impl<R: Sync> Sync for LoadPtr<R> {}

/// Inputs of the pair pass.
pub(super) struct PairPass<'a, R> {
    pub(super) id: &'a [u32],
    pub(super) pos: &'a [Vec3<R>],
    pub(super) vel: &'a [Vec3<R>],
    pub(super) omega: &'a [Vec3<R>],
    pub(super) diam: &'a [R],
    pub(super) species: &'a [u8],
    pub(super) nbl: &'a NeighborList,
    pub(super) coef_pp: [[Coefficients<R>; 2]; 2],
    pub(super) periodic: bool,
    pub(super) period: R,
    pub(super) half: R,
    pub(super) load: LoadPtr<R>,
    pub(super) kernels: Kernels,
}

/// Partners of one row tested together by the scan of [`PairPass::rows`] (a power of two).
const PIECE: usize = 32;

/// The in-range pairs of a batch, gathered into lanes (structure of arrays).
#[derive(Clone, Copy)]
struct Lanes<R> {
    law: LawLanes<R>,
    /// The places of each lane's two particles.
    pi: [usize; BATCH],
    pj: [usize; BATCH],
    /// The id of each lane's row particle.
    row: [usize; BATCH],
    wi: [[R; BATCH]; 3],
    wj: [[R; BATCH]; 3],
    di: [R; BATCH],
    dj: [R; BATCH],
}

impl<R: Real> Lanes<R> {
    fn new() -> Self {
        let zero = [R::zero(); BATCH];
        Lanes {
            law: LawLanes::new(),
            pi: [0; BATCH],
            pj: [0; BATCH],
            row: [0; BATCH],
            wi: [zero; 3],
            wj: [zero; 3],
            di: [R::one(); BATCH],
            dj: [R::one(); BATCH],
        }
    }
}

impl<R: Real> PairPass<'_, R> {
    vector_kernel! {
    /// Forces of the touching pairs in the rows of `places`, in that order, added into both
    /// particles' slots of `load`; returns the smallest `r²/d_ij²` met and its particle.
    ///
    /// Two stages: a scan of the list that collects the pairs in range into lanes, and
    /// [`PairPass::batch`], which evaluates the contact law on full lanes and adds the
    /// results in lane order. Vector and scalar code give the same bits (IEEE operations in
    /// the same order, no fused multiply-add), so the choice made at run time does not change
    /// trajectories.
    ///
    /// # Safety
    /// No other call may run at the same time on rows that share a particle with these
    /// (the rows of one slab's particles touch only that slab and its two neighbours).
    pub(super) unsafe fn rows / rows_avx2 => rows_body(&self, places: &[u32]) -> (R, usize);
    }

    #[inline(always)]
    fn rows_body(&self, places: &[u32]) -> (R, usize) {
        if self.periodic {
            self.scan::<true>(places)
        } else {
            self.scan::<false>(places)
        }
    }

    /// The scan of [`PairPass::rows`], compiled once for periodic and once for capped ends.
    ///
    /// Each row is read in pieces of [`PIECE`] partners, twice. The first sweep computes every
    /// separation and keeps the in-range ones without branching (the index advances by the
    /// test's outcome), so the third of the pairs that are not touching costs no mispredicted
    /// branch; the second sweep loads the touching pairs' velocities into lanes. (Writing all
    /// of a pair's lane data without branching measured slower: it stores three times as much
    /// per pair.) The touching pairs reach [`PairPass::batch`] in list order.
    #[inline(always)]
    fn scan<const PERIODIC: bool>(&self, places: &[u32]) -> (R, usize) {
        let cut2 = R::of(CUTOFF2_FACTOR);
        let h = R::of(0.5);
        let mut best = (R::infinity(), usize::MAX);
        let mut lanes = Lanes::new();
        // Always below BATCH; masking it says so to the compiler (no bounds checks).
        let mut n = 0usize;
        const MASK: usize = BATCH - 1;
        let mut hit_m = [0usize; PIECE];
        let mut hit_r = [[R::zero(); PIECE]; 4];
        let mut hit_d = [[R::zero(); PIECE]; 2];
        for &i in places {
            let i = i as usize;
            let (pi, vi, wi, di) = (self.pos[i], self.vel[i], self.omega[i], self.diam[i]);
            let ci = self.species[i] as usize;
            let id_i = self.id[i] as usize;
            for piece in self.nbl.of(i).chunks(PIECE) {
                let mut hits = 0usize;
                for (m, &j) in piece.iter().enumerate() {
                    let j = j as usize;
                    let mut r = pi - self.pos[j];
                    if PERIODIC {
                        r.y = min_image(r.y, self.period, self.half);
                    }
                    let r2 = r.norm2();
                    let dj = self.diam[j];
                    let dij = h * (di + dj);
                    // `hits <= m < PIECE` here; the mask only tells the compiler so.
                    let k = hits & (PIECE - 1);
                    hit_m[k] = m;
                    (hit_r[0][k], hit_r[1][k], hit_r[2][k], hit_r[3][k]) = (r.x, r.y, r.z, r2);
                    (hit_d[0][k], hit_d[1][k]) = (dj, dij);
                    hits += (r2 < cut2 * (dij * dij)) as usize;
                }
                for q in 0..hits.min(PIECE) {
                    let m = hit_m[q] & (PIECE - 1);
                    let j = piece[m] as usize;
                    let (v, wj) = (vi - self.vel[j], self.omega[j]);
                    let c = self.coef_pp[ci][self.species[j] as usize & 1];
                    let k = n & MASK;
                    (lanes.pi[k], lanes.pj[k], lanes.row[k]) = (i, j, id_i);
                    let r = [hit_r[0][q], hit_r[1][q], hit_r[2][q]];
                    lanes.law.set(k, r, hit_r[3][q], hit_d[1][q], v, c);
                    (lanes.wi[0][k], lanes.wi[1][k], lanes.wi[2][k]) = (wi.x, wi.y, wi.z);
                    (lanes.wj[0][k], lanes.wj[1][k], lanes.wj[2][k]) = (wj.x, wj.y, wj.z);
                    (lanes.di[k], lanes.dj[k]) = (di, hit_d[0][q]);
                    n += 1;
                    if n == BATCH {
                        self.batch(&lanes, BATCH, &mut best);
                        n = 0;
                    }
                }
            }
        }
        self.batch(&lanes, n, &mut best);
        best
    }

    /// The contact law on every lane (a fixed trip count the compiler vectorises), added for
    /// the first `n` in lane order (`+f` on the row's particle, `−f` on its partner, the spin
    /// torque on both); `best` becomes the smallest `r²/d_ij²` so far and its row's id (the
    /// lowest id among equals).
    #[inline(always)]
    fn batch(&self, l: &Lanes<R>, n: usize, best: &mut (R, usize)) {
        let lane = |a: &[[R; BATCH]; 3], k: usize| Vec3::new(a[0][k], a[1][k], a[2][k]);
        let (out, ratio) = l
            .law
            .eval(|k| contact::pair_spin(l.di[k], lane(&l.wi, k), l.dj[k], lane(&l.wj, k)));
        for k in 0..n.min(BATCH) {
            if ratio[k] < best.0 || (ratio[k] == best.0 && l.row[k] < best.1) {
                *best = (ratio[k], l.row[k]);
            }
            let f = Vec3::new(out[0][k], out[1][k], out[2][k]);
            let t = Vec3::new(out[3][k], out[4][k], out[5][k]);
            // SAFETY: both are places of the engine's arrays, which `load` covers, and no
            // other task adds into them now (the caller of `rows` guarantees it).
            unsafe {
                let a = &mut *self.load.0.add(l.pi[k]);
                a.f += f;
                a.t += t;
                let b = &mut *self.load.0.add(l.pj[k]);
                b.f -= f;
                b.t += t;
            }
        }
    }
}
