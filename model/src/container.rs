//! The container: the curved cylinder wall (diameter D, axis along y, turning at Ω) and,
//! for capped runs, the two flat end walls at y = ±L/2 (paper Sec. II).
//!
//! A wall acts as a particle of diameter 1 (`d_iw = (d_i + 1)/2`). This module turns a
//! particle's position and velocity into the separation `r'_iw` and relative velocity
//! `v_iw` that the one force law, [`crate::contact::contact`], takes; the wall's friction
//! sees the particle's own spin `ω_i`, as the paper writes `ω_i × r'_iw`.
//!
//! Sign convention: the wall velocity at the contact is `Ω s` with
//! `s = (D/2) r̂_iw × ŷ` (curved wall) or `s = r_i × ŷ` (end caps), i.e. the drum turns
//! about −y for Ω > 0, so the wall moves +x at the bottom and rises on the +x side.

use crate::contact::CUTOFF_FACTOR;
use crate::real::Real;
use crate::vec::Vec3;

/// Separation and relative velocity of a particle-wall contact, as inputs to the force law.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WallContact<R> {
    /// `r'_iw`, pointing from the wall to the particle centre.
    pub r: Vec3<R>,
    /// `v_iw = v_i − Ω s`.
    pub v: Vec3<R>,
}

/// The container's geometry in the engine's arithmetic.
#[derive(Clone, Copy, Debug)]
pub struct Container<R> {
    pub half_diameter: R,
    pub half_length: R,
    pub capped: bool,
    pub omega: R,
}

impl<R: Real> Container<R> {
    /// The wall's contact diameter with a particle of diameter `d`.
    #[inline(always)]
    pub fn contact_diameter(d: R) -> R {
        R::of(0.5) * (d + R::one())
    }

    /// The curved wall, if particle (`p`, `v`, diameter `d`) is within its range.
    #[inline(always)]
    pub fn curved(&self, p: Vec3<R>, v: Vec3<R>, d: R) -> Option<WallContact<R>> {
        let rho2 = p.x * p.x + p.z * p.z;
        let reach = self.half_diameter - R::of(CUTOFF_FACTOR) * Self::contact_diameter(d);
        if reach > R::zero() && rho2 <= reach * reach {
            return None;
        }
        let rho = rho2.sqrt();
        if rho <= R::zero() {
            return None;
        }
        let k = R::one() - self.half_diameter / rho;
        let r = Vec3::new(k * p.x, R::zero(), k * p.z);
        // s = (D/2) r̂ × ŷ = (D/2) (−z, 0, x)/ρ.
        let s = Vec3::new(-p.z, R::zero(), p.x) * (self.half_diameter / rho);
        Some(WallContact {
            r,
            v: v - s * self.omega,
        })
    }

    /// The end wall nearer to the particle, if the run is capped and it is within range.
    #[inline(always)]
    pub fn cap(&self, p: Vec3<R>, v: Vec3<R>, d: R) -> Option<WallContact<R>> {
        if !self.capped {
            return None;
        }
        let h = p.y.abs() - self.half_length;
        if h <= -R::of(CUTOFF_FACTOR) * Self::contact_diameter(d) {
            return None;
        }
        // r'_iw = ±(|y| − L/2) ŷ, whichever points towards the origin.
        let ry = if p.y >= R::zero() { h } else { -h };
        let s = Vec3::new(-p.z, R::zero(), p.x);
        Some(WallContact {
            r: Vec3::new(R::zero(), ry, R::zero()),
            v: v - s * self.omega,
        })
    }

    /// True when the particle centre is inside the container.
    #[inline(always)]
    pub fn contains(&self, p: Vec3<R>) -> bool {
        let inside_radially = p.x * p.x + p.z * p.z < self.half_diameter * self.half_diameter;
        inside_radially && (!self.capped || p.y.abs() < self.half_length)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn drum(capped: bool) -> Container<f64> {
        Container {
            half_diameter: 8.0,
            half_length: 10.0,
            capped,
            omega: 0.5,
        }
    }

    #[test]
    fn curved_wall_separation_points_inwards_with_gap_length() {
        let c = drum(false);
        let w = c
            .curved(Vec3::new(0.0, 3.0, -7.4), Vec3::zero(), 1.0)
            .unwrap();
        assert!((w.r.z - 0.6).abs() < 1e-12 && w.r.x == 0.0 && w.r.y == 0.0);
        // Bottom of the drum: the wall moves +x at speed Ω D/2, so v_iw = −4 x̂ for a still grain.
        assert!((w.v.x + 4.0).abs() < 1e-12);
        // Wall rises on the +x side.
        let side = c
            .curved(Vec3::new(7.5, 0.0, 0.0), Vec3::zero(), 1.0)
            .unwrap();
        assert!((side.v.z + 4.0).abs() < 1e-12, "{:?}", side.v);
        assert!(
            c.curved(Vec3::new(0.0, 0.0, -5.0), Vec3::zero(), 1.0)
                .is_none()
        );
        // Just inside range: d_iw = 1, reach 8 − 2^(1/6).
        let edge = 8.0 - CUTOFF_FACTOR;
        assert!(
            c.curved(Vec3::new(edge - 1e-9, 0.0, 0.0), Vec3::zero(), 1.0)
                .is_none()
        );
        assert!(
            c.curved(Vec3::new(edge + 1e-9, 0.0, 0.0), Vec3::zero(), 1.0)
                .is_some()
        );
    }

    #[test]
    fn caps_point_towards_the_origin_and_only_when_capped() {
        let c = drum(true);
        let top = c.cap(Vec3::new(1.0, 9.5, 0.0), Vec3::zero(), 1.0).unwrap();
        assert!((top.r.y + 0.5).abs() < 1e-12);
        let bottom = c.cap(Vec3::new(1.0, -9.5, 2.0), Vec3::zero(), 1.0).unwrap();
        assert!((bottom.r.y - 0.5).abs() < 1e-12);
        // s = r × ŷ = (−z, 0, x): (−2, 0, 1), v_iw = −Ω s.
        assert!((bottom.v.x - 1.0).abs() < 1e-12 && (bottom.v.z + 0.5).abs() < 1e-12);
        assert!(c.cap(Vec3::new(0.0, 5.0, 0.0), Vec3::zero(), 1.0).is_none());
        assert!(
            drum(false)
                .cap(Vec3::new(0.0, 9.9, 0.0), Vec3::zero(), 1.0)
                .is_none()
        );
    }
}
