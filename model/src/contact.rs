//! The one force law of the model: a soft-sphere contact between a particle and a partner
//! (another particle, or a wall treated as a particle of diameter 1).
//!
//! Implements, per Rapaport (2002), Sec. II:
//! - Eq. (1) the WCA-type repulsion `f_v = (48/r) [(d/r)^12 - (1/2)(d/r)^6] r̂`, acting for
//!   `r < 2^(1/6) d`;
//! - Eq. (2) normal damping `f_d = -γ_n (r̂·v) r̂`;
//! - Eqs. (3)-(4) sliding friction `f_s = -min(γ_s |v_s|, μ |f_n|) v̂_s` with the sliding
//!   velocity `v_s = v - (r̂·v) r̂ - s × r`, where `s` is the diameter-weighted spin
//!   `(d_i ω_i + d_j ω_j)/(d_i + d_j)` for pairs and `ω_i` for walls.
//!
//! The force loop, the diagnostics and the tests all call [`contact`]; nothing else in the
//! crate evaluates these formulas.

use crate::real::Real;
use crate::vec::Vec3;

/// `2^(1/3)`: the squared cutoff in units of the squared contact diameter.
pub const CUTOFF2_FACTOR: f64 = 1.259_921_049_894_873_2;
/// `2^(1/6)`: the interaction range in units of the contact diameter.
pub const CUTOFF_FACTOR: f64 = 1.122_462_048_309_373;

/// Friction and damping coefficients of one kind of contact.
#[derive(Clone, Copy, Debug)]
pub struct Coefficients<R> {
    pub gamma_n: R,
    pub gamma_s: R,
    pub mu: R,
}

/// What a contact does to particle `i`; the partner receives `-force` and the same
/// `spin_torque` (the paper subtracts `r̂ × f_s / κ` from `m d α` of both).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ContactForce<R> {
    /// `f_n + f_s`, acting on `i`.
    pub force: Vec3<R>,
    /// `r̂ × f_s`; the angular acceleration is `α_i = -spin_torque / (κ m_i d_i)`.
    pub spin_torque: Vec3<R>,
}

/// True when two centres `r2 = |r|^2` apart with contact diameter `dij` interact.
#[inline(always)]
pub fn in_range<R: Real>(r2: R, dij: R) -> bool {
    r2 < R::of(CUTOFF2_FACTOR) * dij * dij
}

/// The contact force on `i`, for separation `r = r_i - r_j` (with `r2 = |r|^2`, in range),
/// contact diameter `dij`, relative velocity `v = v_i - v_j` and effective spin `spin`.
#[inline(always)]
pub fn contact<R: Real>(
    r: Vec3<R>,
    r2: R,
    dij: R,
    v: Vec3<R>,
    spin: Vec3<R>,
    c: Coefficients<R>,
) -> ContactForce<R> {
    let inv_r2 = R::one() / r2;
    let s2 = dij * dij * inv_r2;
    let s6 = s2 * s2 * s2;
    let rv = r.dot(v);
    // |r| f_n along r̂, i.e. f_n = fn_r * r / r^2.
    let fn_r = R::of(48.0) * (s6 * s6 - R::of(0.5) * s6) - c.gamma_n * rv;
    let f_n = r * (fn_r * inv_r2);
    let v_s = v - r * (rv * inv_r2) - spin.cross(r);
    let vs2 = v_s.norm2();
    // Written without early returns so that a loop over a batch of contacts compiles to
    // branch-free vector code: both branches are computed and one is selected, which gives
    // the same bits as branching would.
    let vs = vs2.sqrt();
    let inv_r = inv_r2.sqrt();
    // min(γ_s |v_s|, μ |f_n|) / |v_s|.
    let cap = c.mu * fn_r.abs() * inv_r;
    let coef = if c.gamma_s * vs <= cap {
        c.gamma_s
    } else {
        cap / vs
    };
    let f_s = v_s * (-coef);
    // Not `vs2 > 0`: a NaN sliding speed must take the sliding branch, as it always has, so
    // that a blown-up contact stays visible to the stability guard.
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    let sliding = !(vs2 <= R::zero());
    ContactForce {
        force: if sliding { f_n + f_s } else { f_n },
        spin_torque: if sliding {
            r.cross(f_s) * inv_r
        } else {
            Vec3::zero()
        },
    }
}

/// The potential energy of the repulsion, `4[(d/r)^12 - (d/r)^6] + 1` inside the cutoff,
/// shifted so that it vanishes there; `-dU/dr` is Eq. (1).
#[inline]
pub fn wca_potential<R: Real>(r2: R, dij: R) -> R {
    if !in_range(r2, dij) {
        return R::zero();
    }
    let s2 = dij * dij / r2;
    let s6 = s2 * s2 * s2;
    R::of(4.0) * (s6 * s6 - s6) + R::one()
}

/// The effective spin of a pair for the sliding velocity: `(d_i ω_i + d_j ω_j)/(d_i + d_j)`.
#[inline(always)]
pub fn pair_spin<R: Real>(di: R, wi: Vec3<R>, dj: R, wj: Vec3<R>) -> Vec3<R> {
    (wi * di + wj * dj) * (R::one() / (di + dj))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn coef(gamma_n: f64, gamma_s: f64, mu: f64) -> Coefficients<f64> {
        Coefficients {
            gamma_n,
            gamma_s,
            mu,
        }
    }

    fn v(x: f64, y: f64, z: f64) -> Vec3<f64> {
        Vec3::new(x, y, z)
    }

    #[test]
    fn repulsion_matches_eq1_and_vanishes_at_cutoff() {
        let dij = 1.15;
        for &r in &[0.9, 1.0, 1.1, 1.2, 1.25] {
            let sep = v(0.0, 0.0, r);
            let f = contact(
                sep,
                r * r,
                dij,
                Vec3::zero(),
                Vec3::zero(),
                coef(5.0, 10.0, 0.5),
            );
            let expect = 48.0 / r * ((dij / r).powi(12) - 0.5 * (dij / r).powi(6));
            assert!(
                (f.force.z - expect).abs() <= 1e-12 * expect.abs().max(1.0),
                "r={r}"
            );
            assert_eq!(f.force.x, 0.0);
            assert_eq!(f.spin_torque, Vec3::zero());
        }
        let rc = CUTOFF_FACTOR * dij;
        let f = contact(
            v(rc, 0.0, 0.0),
            rc * rc,
            dij,
            Vec3::zero(),
            Vec3::zero(),
            coef(5.0, 2.0, 0.5),
        );
        assert!(f.force.x.abs() < 1e-12, "force at cutoff {}", f.force.x);
        assert!(in_range(0.999 * rc * rc, dij));
        assert!(!in_range(rc * rc * 1.000001, dij));
        assert!((CUTOFF_FACTOR * CUTOFF_FACTOR - CUTOFF2_FACTOR).abs() < 1e-15);
        assert!((CUTOFF_FACTOR - 2f64.powf(1.0 / 6.0)).abs() < 1e-15);
    }

    #[test]
    fn potential_is_the_antiderivative_of_the_force() {
        let dij = 1.0;
        for &r in &[0.92, 0.97, 1.03, 1.1] {
            let h = 1e-6;
            let du = (wca_potential((r + h) * (r + h), dij)
                - wca_potential((r - h) * (r - h), dij))
                / (2.0 * h);
            let f = contact(
                v(r, 0.0, 0.0),
                r * r,
                dij,
                Vec3::zero(),
                Vec3::zero(),
                coef(0.0, 0.0, 0.0),
            );
            assert!(
                (f.force.x + du).abs() < 1e-5 * f.force.x.abs().max(1.0),
                "r={r}: {} vs {}",
                f.force.x,
                -du
            );
        }
        let rc2 = CUTOFF2_FACTOR * dij * dij;
        assert!(wca_potential(rc2 * 0.999_999, dij).abs() < 1e-5);
        assert_eq!(wca_potential(rc2 * 1.01, dij), 0.0);
    }

    #[test]
    fn normal_damping_opposes_approach() {
        // i above j, moving down onto it: damping pushes i back up (adds to repulsion).
        let r = 1.05;
        let still = contact(
            v(0.0, 0.0, r),
            r * r,
            1.0,
            Vec3::zero(),
            Vec3::zero(),
            coef(5.0, 0.0, 0.0),
        );
        let closing = contact(
            v(0.0, 0.0, r),
            r * r,
            1.0,
            v(0.0, 0.0, -0.4),
            Vec3::zero(),
            coef(5.0, 0.0, 0.0),
        );
        assert!((closing.force.z - still.force.z - 5.0 * 0.4).abs() < 1e-12);
        let opening = contact(
            v(0.0, 0.0, r),
            r * r,
            1.0,
            v(0.0, 0.0, 0.4),
            Vec3::zero(),
            coef(5.0, 0.0, 0.0),
        );
        assert!((opening.force.z - still.force.z + 5.0 * 0.4).abs() < 1e-12);
    }

    #[test]
    fn friction_is_viscous_below_the_coulomb_cap_and_capped_above() {
        let r = 1.0;
        let sep = v(0.0, 0.0, r);
        // Sliding along +x with a small speed: viscous branch, f_s = -γ_s v_s.
        let slow = contact(
            sep,
            r * r,
            1.0,
            v(0.01, 0.0, 0.0),
            Vec3::zero(),
            coef(5.0, 10.0, 0.5),
        );
        assert!((slow.force.x + 10.0 * 0.01).abs() < 1e-12);
        // Fast sliding: capped at μ|f_n| = 0.5 * 24.
        let fast = contact(
            sep,
            r * r,
            1.0,
            v(3.0, 0.0, 0.0),
            Vec3::zero(),
            coef(5.0, 10.0, 0.5),
        );
        assert!(
            (fast.force.x + 0.5 * 24.0).abs() < 1e-12,
            "{}",
            fast.force.x
        );
        // Torque term r̂ × f_s = ẑ × (-12 x̂) = -12 ŷ.
        assert!((fast.spin_torque.y + 12.0).abs() < 1e-12);
    }

    #[test]
    fn spin_enters_sliding_velocity_with_the_papers_sign() {
        // Pure rotation about y of the pair with no translation: v_s = -s × r.
        let r = 1.0;
        let sep = v(0.0, 0.0, r);
        let spin = v(0.0, 0.1, 0.0);
        let f = contact(sep, r * r, 1.0, Vec3::zero(), spin, coef(5.0, 10.0, 0.5));
        // s × r = 0.1 ŷ × ẑ = 0.1 x̂, so v_s = -0.1 x̂ and f_s = +γ_s 0.1 x̂.
        assert!((f.force.x - 1.0).abs() < 1e-12);
    }

    #[test]
    fn swapping_the_pair_negates_force_exactly_and_keeps_torque() {
        let ri = v(0.1, 0.3, -0.2);
        let rj = v(0.9, 0.1, 0.4);
        let (vi, vj) = (v(0.3, -0.1, 0.2), v(-0.5, 0.4, 0.1));
        let (wi, wj) = (v(0.7, 0.1, -0.3), v(-0.2, 0.5, 0.9));
        let (di, dj) = (0.93, 1.21);
        let dij = 0.5 * (di + dj);
        let c = coef(5.0, 2.0, 0.1);
        let rij = ri - rj;
        let a = contact(rij, rij.norm2(), dij, vi - vj, pair_spin(di, wi, dj, wj), c);
        let rji = rj - ri;
        let b = contact(rji, rji.norm2(), dij, vj - vi, pair_spin(dj, wj, di, wi), c);
        assert_eq!(a.force, -b.force);
        assert_eq!(a.spin_torque, b.spin_torque);
    }
}
