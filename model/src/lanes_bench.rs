//! The force law over the pair pass's lanes, outside the pair pass: for the criterion bench
//! of the law's throughput per arithmetic and instruction set (`benches/engine.rs`). Built
//! only with the `bench` feature; not part of the model's API.

use crate::contact::{self, Coefficients};
pub use crate::dispatch::Kernels;
use crate::dispatch::vector_kernel;
use crate::engine::lanes::{BATCH, LawLanes};
use crate::real::Real;
use crate::vec::Vec3;

/// One pair contact's inputs, for timing the force law alone.
#[derive(Clone, Copy, Debug)]
pub struct LaneContact<R> {
    /// `r_i − r_j`.
    pub r: Vec3<R>,
    pub di: R,
    pub dj: R,
    /// `v_i − v_j`.
    pub v: Vec3<R>,
    pub wi: Vec3<R>,
    pub wj: Vec3<R>,
    pub coef: Coefficients<R>,
}

/// Contacts loaded into the pair pass's lanes, to time the engine's lane kernel
/// (`LawLanes::eval` with the pair spin, as the pair pass calls it) without the list scan
/// and the sums (the criterion bench).
pub struct LawOverLanes<R> {
    batches: Vec<PairLanes<R>>,
    kernels: Kernels,
}

/// A batch of pair contacts: the law's inputs and the two spins and diameters of each lane,
/// structure of arrays as in the pair pass.
#[derive(Clone, Copy)]
struct PairLanes<R> {
    law: LawLanes<R>,
    di: [R; BATCH],
    dj: [R; BATCH],
    wi: [[R; BATCH]; 3],
    wj: [[R; BATCH]; 3],
}

impl<R: Real> LawOverLanes<R> {
    /// `contacts` in batches of the engine's lane count (the last one padded with idle lanes),
    /// evaluated by the `kernels` copy of the code.
    pub fn new(contacts: &[LaneContact<R>], kernels: Kernels) -> Self {
        let batches = contacts
            .chunks(BATCH)
            .map(|cs| {
                let mut b = PairLanes {
                    law: LawLanes::new(),
                    di: [R::one(); BATCH],
                    dj: [R::one(); BATCH],
                    wi: [[R::zero(); BATCH]; 3],
                    wj: [[R::zero(); BATCH]; 3],
                };
                for (k, c) in cs.iter().enumerate() {
                    let d = R::of(0.5) * (c.di + c.dj);
                    b.law
                        .set(k, [c.r.x, c.r.y, c.r.z], c.r.norm2(), d, c.v, c.coef);
                    (b.di[k], b.dj[k]) = (c.di, c.dj);
                    (b.wi[0][k], b.wi[1][k], b.wi[2][k]) = (c.wi.x, c.wi.y, c.wi.z);
                    (b.wj[0][k], b.wj[1][k], b.wj[2][k]) = (c.wj.x, c.wj.y, c.wj.z);
                }
                b
            })
            .collect();
        LawOverLanes { batches, kernels }
    }

    /// Lanes evaluated per call of [`LawOverLanes::eval`].
    pub fn lanes(&self) -> usize {
        self.batches.len() * BATCH
    }

    vector_kernel! {
    /// The law on every lane, summed (so that no lane's work can be dropped).
    pub fn eval / eval_avx2 => eval_body(&self) -> R;
    }

    #[inline(always)]
    fn eval_body(&self) -> R {
        let mut acc = [[R::zero(); BATCH]; 7];
        let lane = |a: &[[R; BATCH]; 3], k: usize| Vec3::new(a[0][k], a[1][k], a[2][k]);
        for b in &self.batches {
            // A copy on the stack, as the pair pass's lanes are (it lets the compiler keep
            // the lanes in vector registers).
            let b = *b;
            let (out, ratio) = b
                .law
                .eval(|k| contact::pair_spin(b.di[k], lane(&b.wi, k), b.dj[k], lane(&b.wj, k)));
            for k in 0..BATCH {
                for (a, o) in acc.iter_mut().zip(&out) {
                    a[k] += o[k];
                }
                acc[6][k] += ratio[k];
            }
        }
        acc.iter().flatten().fold(R::zero(), |a, &b| a + b)
    }
}
