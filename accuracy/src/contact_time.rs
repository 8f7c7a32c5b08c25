//! The contact time t_c of the WCA repulsion (Eq. (1)) with normal damping (Eq. (2)): a
//! head-on collision of two grains of diameter `d` (mass d³ each, reduced mass d³/2),
//! integrated with a step far below any the engine uses, through [`model::contact::contact`].
//!
//! The WCA force is soft, so t_c falls with the impact speed (the grains get closer, where
//! the force is stiffer); the timestep is judged against t_c at the fastest typical impacts.

use model::Vec3;
use model::contact::{self, CUTOFF_FACTOR, Coefficients};

/// One collision: time in range, restitution, closest approach in units of `d`.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Collision {
    #[serde(deserialize_with = "crate::json::nan_if_null")]
    pub speed: f64,
    #[serde(deserialize_with = "crate::json::nan_if_null")]
    pub contact_time: f64,
    #[serde(deserialize_with = "crate::json::nan_if_null")]
    pub restitution: f64,
    #[serde(deserialize_with = "crate::json::nan_if_null")]
    pub closest: f64,
    /// Largest relative overlap `1 − r_min/d` (0 if the grains never reach r = d).
    #[serde(deserialize_with = "crate::json::nan_if_null")]
    pub max_overlap: f64,
}

/// Head-on collision of two equal grains of diameter `d` approaching at `speed`.
pub fn collision(d: f64, gamma_n: f64, speed: f64) -> Collision {
    let mu = 0.5 * d * d * d;
    let c = Coefficients {
        gamma_n,
        gamma_s: 0.0,
        mu: 0.0,
    };
    let rc = CUTOFF_FACTOR * d;
    let h = 1e-6 * d;
    let (mut r, mut rd, mut t, mut rmin) = (rc, -speed, 0.0, rc);
    // Semi-implicit Euler at h ≪ t_c; the force is evaluated at the current r and ṙ.
    loop {
        let f = contact::contact(
            Vec3::new(r, 0.0, 0.0),
            r * r,
            d,
            Vec3::new(rd, 0.0, 0.0),
            Vec3::zero(),
            c,
        )
        .force
        .x;
        rd += f / mu * h;
        r += rd * h;
        t += h;
        rmin = rmin.min(r);
        if r >= rc || t > 100.0 {
            break;
        }
    }
    Collision {
        speed,
        contact_time: t,
        restitution: rd / speed,
        closest: rmin / d,
        max_overlap: (1.0 - rmin / d).max(0.0),
    }
}

/// Stiffness `−df/dr` of the WCA repulsion between grains of contact diameter `d` at
/// separation `r` (central difference of the force law).
pub fn stiffness(d: f64, r: f64) -> f64 {
    let c = Coefficients {
        gamma_n: 0.0,
        gamma_s: 0.0,
        mu: 0.0,
    };
    let f = |x: f64| {
        contact::contact(
            Vec3::new(x, 0.0, 0.0),
            x * x,
            d,
            Vec3::zero(),
            Vec3::zero(),
            c,
        )
        .force
        .x
    };
    let h = 1e-6 * d;
    -(f(r + h) - f(r - h)) / (2.0 * h)
}

/// Leapfrog is stable for a harmonic contact of stiffness `k` and reduced mass `mu` while
/// `ω δt < 2`, `ω = √(k/μ)`: the largest stable δt.
pub fn leapfrog_limit(k: f64, mu: f64) -> f64 {
    2.0 * (mu / k).sqrt()
}

/// The relative overlap `1 − r/d` at which leapfrog at `dt` reaches its bound `ω δt = 2`
/// for grains of contact diameter `d` and reduced mass `mu`: contacts that overlap more are
/// integrated unstably.
pub fn critical_overlap(d: f64, mu: f64, dt: f64) -> f64 {
    let k_max = mu * (2.0 / dt).powi(2);
    // The stiffness grows monotonically as the grains overlap: bisect on r in (0.5 d, d).
    let (mut lo, mut hi) = (0.5 * d, CUTOFF_FACTOR * d);
    for _ in 0..80 {
        let mid = 0.5 * (lo + hi);
        if stiffness(d, mid) > k_max {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    1.0 - 0.5 * (lo + hi) / d
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn contact_time_falls_with_speed_and_matches_the_peer_script() {
        // bench/peers/contact_time.py: t_c 0.296 at v = 0.5 and 0.161 at v = 4 (d = 1, γ_n = 5).
        let slow = collision(1.0, 5.0, 0.5);
        let fast = collision(1.0, 5.0, 4.0);
        assert!((slow.contact_time - 0.296).abs() < 0.003, "{slow:?}");
        assert!((fast.contact_time - 0.161).abs() < 0.003, "{fast:?}");
        assert!(fast.closest < slow.closest);
        assert!(slow.restitution > 0.0 && slow.restitution < 1.0);
        // bench/peers/contact_time.py: −df/dr = 456 at r = d.
        assert!((stiffness(1.0, 1.0) - 456.0).abs() < 0.01);
        assert!((leapfrog_limit(456.0, 0.5) - 2.0 * (0.5f64 / 456.0).sqrt()).abs() < 1e-15);
        // The bound and the critical overlap are inverse to each other.
        let ov = critical_overlap(1.0, 0.5, 0.005);
        assert!((0.25..0.35).contains(&ov), "{ov}");
        let k = stiffness(1.0, 1.0 - ov);
        assert!((leapfrog_limit(k, 0.5) - 0.005).abs() < 1e-9);
        assert!(critical_overlap(1.0, 0.5, 0.02) < ov);
        // Without damping the collision is elastic.
        let elastic = collision(1.0, 0.0, 2.0);
        assert!((elastic.restitution - 1.0).abs() < 1e-3, "{elastic:?}");
    }
}
