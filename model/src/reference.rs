//! The reference contact loop: every contact of a snapshot, found and described plainly, one
//! at a time, in a fixed order. The diagnostics (overlaps, the WCA potential), the power
//! audit of the accuracy study and the test of the engine's vector kernels all go through
//! [`Model::for_each_contact`]; the engine's pair and wall passes compute the same contacts
//! in lanes, and that test holds them to this loop bit for bit.
//!
//! A contact is what the force law [`contact::contact`] takes (paper Sec. II): for a pair
//! `i, j` of the neighbour list, the minimum-image separation `r = r_i − r_j`, the contact
//! diameter `d_ij = (d_i + d_j)/2`, the relative velocity `v_i − v_j`, the diameter-weighted
//! spin `(d_i ω_i + d_j ω_j)/(d_i + d_j)` and the coefficients of the two species; for the
//! curved wall and the nearer end cap, the wall's separation and velocity
//! ([`Container::curved`], [`Container::cap`]), `d_iw = (d_i + 1)/2`, the particle's spin and
//! the wall coefficients of its species. A contact is in range when `r² < 2^(1/3) d²`
//! ([`contact::in_range`]).

use crate::contact::{self, Coefficients, ContactForce};
use crate::container::Container;
use crate::neighbor::NeighborList;
use crate::params::RunConfig;
use crate::periodic::min_image;
use crate::real::Real;
use crate::vec::Vec3;

/// What a particle touches.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Partner {
    /// Another particle, by its index in the snapshot.
    Particle(usize),
    /// The curved cylinder wall.
    Curved,
    /// The nearer end cap (capped drums).
    Cap,
}

/// One contact within range, as the force law takes it.
#[derive(Clone, Copy, Debug)]
pub struct Touch<T> {
    /// The particle whose row (or walls) the contact belongs to.
    pub i: usize,
    pub partner: Partner,
    /// `r_i − r_j` (minimum image), or the wall's `r'_iw`.
    pub r: Vec3<T>,
    /// `|r|²`.
    pub r2: T,
    /// The contact diameter `d_ij` or `d_iw`.
    pub d: T,
    /// `v_i − v_j`, or `v_iw`.
    pub v: Vec3<T>,
    /// The effective spin of the sliding velocity.
    pub spin: Vec3<T>,
    pub coef: Coefficients<T>,
}

impl<T: Real> Touch<T> {
    /// The contact's force and spin torque on `i` (the partner gets `−force` and the same
    /// torque).
    #[inline]
    pub fn force(&self) -> ContactForce<T> {
        contact::contact(self.r, self.r2, self.d, self.v, self.spin, self.coef)
    }
}

/// The particles of a snapshot as the loop reads them, by index (the neighbour list's).
pub trait Grains<T> {
    fn len(&self) -> usize;
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    fn position(&self, i: usize) -> Vec3<T>;
    fn velocity(&self, i: usize) -> Vec3<T>;
    fn spin(&self, i: usize) -> Vec3<T>;
    fn diameter(&self, i: usize) -> T;
    /// 0 small, 1 big.
    fn species(&self, i: usize) -> usize;
    /// The index of the `k`-th row to visit (by default `k`; in id order, for the
    /// diagnostics' sums).
    fn row(&self, k: usize) -> usize {
        k
    }
}

/// The container and the coefficients of a run, in arithmetic `T`.
#[derive(Clone, Copy, Debug)]
pub struct Model<T> {
    pub container: Container<T>,
    /// `L` and `L/2` along a periodic axis, `None` for capped ends.
    pub period: Option<(T, T)>,
    /// Pair coefficients `[species i][species j]`.
    pub coef_pp: [[Coefficients<T>; 2]; 2],
    /// Wall coefficients per species.
    pub coef_w: [Coefficients<T>; 2],
}

impl<T: Real> Model<T> {
    pub fn new(cfg: &RunConfig) -> Self {
        let fr = cfg.friction();
        let coef = |g: f64, mu: f64| Coefficients {
            gamma_n: T::of(cfg.gamma_n),
            gamma_s: T::of(g),
            mu: T::of(mu),
        };
        let mut coef_pp = [[coef(0.0, 0.0); 2]; 2];
        for (a, row) in coef_pp.iter_mut().enumerate() {
            for (b, c) in row.iter_mut().enumerate() {
                *c = coef(fr.gamma_pp[a][b], fr.mu_pp[a][b]);
            }
        }
        Model {
            container: Container {
                half_diameter: T::of(0.5 * cfg.diameter),
                half_length: T::of(0.5 * cfg.length),
                capped: !cfg.periodic(),
                omega: T::of(cfg.omega),
            },
            period: cfg
                .periodic()
                .then(|| (T::of(cfg.length), T::of(0.5 * cfg.length))),
            coef_pp,
            coef_w: [
                coef(fr.gamma_w[0], fr.mu_w[0]),
                coef(fr.gamma_w[1], fr.mu_w[1]),
            ],
        }
    }

    /// The contacts of particle `i` in range: the partners of its row of `nbl` in the row's
    /// order (ascending id), then the curved wall, then the nearer end cap.
    pub fn row_contacts<G: Grains<T>>(
        &self,
        g: &G,
        nbl: &NeighborList,
        i: usize,
        mut f: impl FnMut(Touch<T>),
    ) {
        let (pi, vi, wi, di) = (g.position(i), g.velocity(i), g.spin(i), g.diameter(i));
        let si = g.species(i) & 1;
        for &j in nbl.of(i) {
            let j = j as usize;
            let mut r = pi - g.position(j);
            if let Some((length, half)) = self.period {
                r.y = min_image(r.y, length, half);
            }
            let r2 = r.norm2();
            let dj = g.diameter(j);
            let d = T::of(0.5) * (di + dj);
            if contact::in_range(r2, d) {
                f(Touch {
                    i,
                    partner: Partner::Particle(j),
                    r,
                    r2,
                    d,
                    v: vi - g.velocity(j),
                    spin: contact::pair_spin(di, wi, dj, g.spin(j)),
                    coef: self.coef_pp[si][g.species(j) & 1],
                });
            }
        }
        let d = Container::<T>::contact_diameter(di);
        let walls = [
            (Partner::Curved, self.container.curved(pi, vi, di)),
            (Partner::Cap, self.container.cap(pi, vi, di)),
        ];
        for (partner, w) in walls {
            let Some(w) = w else { continue };
            let r2 = w.r.norm2();
            if contact::in_range(r2, d) {
                f(Touch {
                    i,
                    partner,
                    r: w.r,
                    r2,
                    d,
                    v: w.v,
                    spin: wi,
                    coef: self.coef_w[si],
                });
            }
        }
    }

    /// Every contact in range: the particles' rows in the order of [`Grains::row`], each as
    /// [`Model::row_contacts`].
    pub fn for_each_contact<G: Grains<T>>(
        &self,
        g: &G,
        nbl: &NeighborList,
        mut f: impl FnMut(Touch<T>),
    ) {
        for k in 0..g.len() {
            self.row_contacts(g, nbl, g.row(k), &mut f);
        }
    }
}
