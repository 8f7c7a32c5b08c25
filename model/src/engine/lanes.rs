//! The contact law on lanes: the inputs of [`BATCH`] contacts side by side (structure of
//! arrays) and [`contact::contact`] evaluated on all of them with a fixed trip count, which
//! the compiler turns into vector code. The pair pass and the wall pass both fill lanes and
//! call [`LawLanes::eval`]; the law itself is only in `contact.rs`.

use crate::contact::{self, Coefficients};
use crate::real::Real;
use crate::vec::Vec3;

/// Contacts evaluated together: enough independent lanes for the
/// compiler to turn the contact law into vector code (4 f64 lanes with AVX2, twice over).
pub(crate) const BATCH: usize = 8;

/// The contact law's inputs for [`BATCH`] contacts, structure of arrays: what a batch of
/// pairs and a batch of wall contacts share.
#[derive(Clone, Copy)]
pub(crate) struct LawLanes<R> {
    r: [[R; BATCH]; 3],
    r2: [R; BATCH],
    d: [R; BATCH],
    v: [[R; BATCH]; 3],
    gamma_n: [R; BATCH],
    gamma_s: [R; BATCH],
    mu: [R; BATCH],
}

impl<R: Real> LawLanes<R> {
    pub(crate) fn new() -> Self {
        // Idle lanes hold a harmless contact (unit separation, no motion), so the law never
        // meets 0/0 in lanes whose results are discarded.
        let one = [R::one(); BATCH];
        let zero = [R::zero(); BATCH];
        LawLanes {
            r: [one, zero, zero],
            r2: one,
            d: one,
            v: [zero; 3],
            gamma_n: zero,
            gamma_s: zero,
            mu: zero,
        }
    }

    /// Lane `k`: separation `r` (`r2 = |r|²`), contact diameter `d`, relative velocity `v`.
    #[inline(always)]
    pub(crate) fn set(&mut self, k: usize, r: [R; 3], r2: R, d: R, v: Vec3<R>, c: Coefficients<R>) {
        (self.r[0][k], self.r[1][k], self.r[2][k]) = (r[0], r[1], r[2]);
        (self.r2[k], self.d[k]) = (r2, d);
        (self.v[0][k], self.v[1][k], self.v[2][k]) = (v.x, v.y, v.z);
        (self.gamma_n[k], self.gamma_s[k], self.mu[k]) = (c.gamma_n, c.gamma_s, c.mu);
    }

    /// [`contact::contact`] on every lane (a fixed trip count the compiler vectorises), with
    /// lane `k`'s effective spin `spin(k)`: force and spin torque (x, y, z each), and `r²/d²`.
    #[inline(always)]
    pub(crate) fn eval(&self, spin: impl Fn(usize) -> Vec3<R>) -> ([[R; BATCH]; 6], [R; BATCH]) {
        let mut out = [[R::zero(); BATCH]; 6];
        let mut ratio = [R::zero(); BATCH];
        for k in 0..BATCH {
            ratio[k] = self.r2[k] / (self.d[k] * self.d[k]);
            let lane = |a: &[[R; BATCH]; 3]| Vec3::new(a[0][k], a[1][k], a[2][k]);
            let cf = contact::contact(
                lane(&self.r),
                self.r2[k],
                self.d[k],
                lane(&self.v),
                spin(k),
                Coefficients {
                    gamma_n: self.gamma_n[k],
                    gamma_s: self.gamma_s[k],
                    mu: self.mu[k],
                },
            );
            (out[0][k], out[1][k], out[2][k]) = (cf.force.x, cf.force.y, cf.force.z);
            (out[3][k], out[4][k], out[5][k]) =
                (cf.spin_torque.x, cf.spin_torque.y, cf.spin_torque.z);
        }
        (out, ratio)
    }
}
