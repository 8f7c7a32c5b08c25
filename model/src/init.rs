//! The initial state: FCC lattice sites at number density ρ inside the cylinder, species,
//! diameters and random velocities, all from the seed (paper Sec. III).
//!
//! The paper does not state how the lattice is fitted to the container. The rule below
//! gives Table I's N exactly for every mixed run (A-T), and within 1.5% for the
//! segregated runs V-Y:
//!
//! - unit cell `a = (4/ρ)^(1/3)`; along the axis `n_y` = the largest whole number strictly
//!   below `L_region / a`; across, `n_x = n_z = floor(D / a)`;
//! - a region bounded by a wall or by another species' region ("closed") has one cell
//!   fewer along the axis and its lattice box is shortened by one cell, so that no site
//!   starts within reach of the boundary; a periodic region spans the whole length;
//! - the lattice is stretched to fill its box (cell = box / n), the four FCC sites of each
//!   cell sit at fractional offsets (¼,¼,¼), (¾,¾,¼), (¾,¼,¾), (¼,¾,¾), the box is centred on
//!   the axis, and sites farther than `D/2 − 1` from the axis are dropped.
//!
//! Mixed starts fill the whole cylinder and assign exactly half the sites to each species
//! at random. Segregated starts fill each species' region separately with the big species'
//! cell scaled by b: periodic runs put the small particles in a central band of length L/2
//! (the big region wraps around the ends), capped runs give each species one half (small
//! at y < 0). The two species then have unequal numbers (e.g. 2,200 small and 1,140 big for
//! V), the price of matching the table's N.

use glam::DVec3;

use crate::params::{Ends, InitialState, RunConfig};
use crate::rng::Rng;

/// Species code of small particles.
pub const SMALL: u8 = 0;
/// Species code of big particles.
pub const BIG: u8 = 1;

/// Particle data of an initial state, in particle-id order.
#[derive(Clone, Debug, PartialEq)]
pub struct InitialParticles {
    pub positions: Vec<[f64; 3]>,
    pub velocities: Vec<[f64; 3]>,
    pub species: Vec<u8>,
    pub diameters: Vec<f64>,
    /// Generator state after the initial state was drawn.
    pub rng_state: u64,
}

const FCC: [[f64; 3]; 4] = [
    [0.25, 0.25, 0.25],
    [0.75, 0.75, 0.25],
    [0.75, 0.25, 0.75],
    [0.25, 0.75, 0.75],
];

/// Cell counts of one region's lattice box, as [`fill_region`] fits them, in floating point
/// so that absurd parameters cannot overflow: `(n_x = n_z, n_y, cell across, cell along)`.
fn region_cells(d: f64, length: f64, a: f64, closed: bool) -> (f64, f64, f64, f64) {
    let mut ny = ((length / a).ceil() - 1.0).max(0.0);
    let mut box_y = length;
    if closed {
        ny -= 1.0;
        box_y -= a;
    }
    let nx = (d / a).floor();
    (nx, ny, d / nx, box_y / ny)
}

/// The regions of `cfg`'s initial state: (diameter of the box, length, unit cell, closed,
/// smallest diameter of the species placed there).
fn regions(cfg: &RunConfig) -> Vec<(f64, f64, f64, bool, f64)> {
    let a = (4.0 / cfg.density).cbrt();
    let (l, d) = (cfg.length, cfg.diameter);
    let capped = cfg.ends == Ends::Capped;
    let small = 1.0 - cfg.spread;
    let big = cfg.big - cfg.spread;
    match cfg.init {
        InitialState::Mixed => vec![(d, l, a, capped, small.min(big))],
        InitialState::Segregated => vec![
            (d, 0.5 * l, a, true, small),
            (d, 0.5 * l, a * cfg.big, true, big),
        ],
    }
}

/// An upper bound on the particles the filling rule places (lattice sites before the ones
/// outside the cylinder are dropped), computed without placing any: cheap for any
/// parameters, so that absurd ones are refused before memory or time is spent on them.
pub fn site_bound(cfg: &RunConfig) -> f64 {
    regions(cfg)
        .into_iter()
        .map(|(d, len, a, closed, _)| {
            let (nx, ny, _, _) = region_cells(d, len, a, closed);
            if nx > 0.0 && ny > 0.0 {
                4.0 * nx * nx * ny
            } else {
                0.0
            }
        })
        .sum()
}

/// The expected particle count: [`site_bound`] times the share of the lattice's square
/// cross-section that lies within `D/2 − 1` of the axis (within a few percent of the count).
pub fn estimated_count(cfg: &RunConfig) -> f64 {
    let keep = ((cfg.diameter - 2.0) / cfg.diameter).max(0.0);
    site_bound(cfg) * std::f64::consts::FRAC_PI_4 * keep * keep
}

/// Refuses, from the parameters alone (nothing is placed or allocated), a run expected to
/// place more than `max` particles: `granrot-sim --max-particles`, whose default
/// ([`crate::params::DEFAULT_MAX_PARTICLES`]) `bench`, the campaigns and the studies apply
/// too.
pub fn check_particle_budget(cfg: &RunConfig, max: u64) -> Result<(), crate::ModelError> {
    let expected = estimated_count(cfg);
    // Written so that a NaN estimate is refused too.
    if !(expected.is_finite() && expected <= max as f64) {
        return Err(crate::ModelError::Config(format!(
            "this run would place about {:.0} particles (up to {:.0} MB of memory), more than --max-particles {max}; lower the length, diameter or density, or raise --max-particles",
            expected,
            expected * 1.8e3 / 1e6
        )));
    }
    Ok(())
}

/// Whether the lattice's nearest neighbours are closer than the smallest contact diameter
/// of the species placed there, so that *every* neighbouring pair would start overlapping:
/// such a density is refused from the parameters alone (the engine still checks the pairs
/// actually placed). Returns the nearest-neighbour distance and that diameter.
pub fn lattice_overlap(cfg: &RunConfig) -> Option<(f64, f64)> {
    regions(cfg)
        .into_iter()
        .find_map(|(d, len, a, closed, dmin)| {
            let (nx, ny, cx, cy) = region_cells(d, len, a, closed);
            if !(nx > 0.0 && ny > 0.0) {
                return None;
            }
            // FCC neighbours of the site at (1/4, 1/4, 1/4): half diagonals of the cell's faces.
            let nn = 0.5
                * (cx * cx + cy * cy)
                    .sqrt()
                    .min(cx * std::f64::consts::SQRT_2);
            (nn < dmin).then_some((nn, dmin))
        })
}

/// Lattice sites of one region: centred at `y_centre`, `length` long, unit cell `a`.
fn fill_region(d: f64, y_centre: f64, length: f64, a: f64, closed: bool) -> Vec<[f64; 3]> {
    let strictly_below = |x: f64| (x.ceil() as i64 - 1).max(0);
    let mut ny = strictly_below(length / a);
    let mut box_y = length;
    if closed {
        ny -= 1;
        box_y -= a;
    }
    let nx = (d / a).floor() as i64;
    if ny <= 0 || nx <= 0 || box_y <= 0.0 {
        return Vec::new();
    }
    let (cx, cy) = (d / nx as f64, box_y / ny as f64);
    // Site = corner + (cell index + offset in the cell) * cell size, component by component
    // (the order of operations the checkpoints and golden trajectories pin).
    let corner = DVec3::new(-0.5 * d, y_centre - 0.5 * box_y, -0.5 * d);
    let cell = DVec3::new(cx, cy, cx);
    let keep2 = (0.5 * d - 1.0).powi(2);
    let mut out = Vec::new();
    for iy in 0..ny {
        for ix in 0..nx {
            for iz in 0..nx {
                let index = DVec3::new(ix as f64, iy as f64, iz as f64);
                for off in FCC {
                    let p = corner + (index + DVec3::from_array(off)) * cell;
                    if p.x * p.x + p.z * p.z < keep2 {
                        out.push(p.to_array());
                    }
                }
            }
        }
    }
    out
}

fn wrap(y: f64, length: f64) -> f64 {
    let h = 0.5 * length;
    let mut y = y;
    if y >= h {
        y -= length;
    }
    if y < -h {
        y += length;
    }
    y
}

/// Lattice sites and species before diameters and velocities are drawn.
fn sites(cfg: &RunConfig, rng: &mut Rng) -> (Vec<[f64; 3]>, Vec<u8>) {
    let a = (4.0 / cfg.density).cbrt();
    let (l, d) = (cfg.length, cfg.diameter);
    let capped = cfg.ends == Ends::Capped;
    match cfg.init {
        InitialState::Mixed => {
            let mut pos = fill_region(d, 0.0, l, a, capped);
            if pos.len() % 2 == 1 {
                pos.pop();
            }
            let mut species: Vec<u8> = (0..pos.len())
                .map(|i| if i % 2 == 0 { SMALL } else { BIG })
                .collect();
            rng.shuffle(&mut species);
            (pos, species)
        }
        InitialState::Segregated => {
            let (small_centre, big_centre) = if capped {
                (-0.25 * l, 0.25 * l)
            } else {
                (0.0, 0.5 * l)
            };
            let small = fill_region(d, small_centre, 0.5 * l, a, true);
            let big = fill_region(d, big_centre, 0.5 * l, a * cfg.big, true);
            let mut pos = small.clone();
            let mut species = vec![SMALL; small.len()];
            for p in big {
                pos.push([p[0], wrap(p[1], l), p[2]]);
                species.push(BIG);
            }
            (pos, species)
        }
    }
}

/// The number of particles the filling rule gives for `cfg` (cheap: no velocities).
pub fn particle_count(cfg: &RunConfig) -> usize {
    sites(cfg, &mut Rng::new(cfg.seed)).0.len()
}

/// Draw the initial state of `cfg` from its seed.
pub fn initial_state(cfg: &RunConfig) -> InitialParticles {
    let mut rng = Rng::new(cfg.seed);
    let (positions, species) = sites(cfg, &mut rng);
    let diameters = species
        .iter()
        .map(|&s| {
            let nominal = if s == BIG { cfg.big } else { 1.0 };
            nominal - cfg.spread * rng.uniform()
        })
        .collect();
    let velocities = (0..positions.len())
        .map(|_| {
            let u = rng.unit_vector();
            [
                u[0] * cfg.init_speed,
                u[1] * cfg.init_speed,
                u[2] * cfg.init_speed,
            ]
        })
        .collect();
    InitialParticles {
        positions,
        velocities,
        species,
        diameters,
        rng_state: rng.state(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::presets;

    #[test]
    fn mixed_presets_match_table_i_exactly_and_segregated_within_two_percent() {
        for p in presets::all() {
            let n = particle_count(&p.config) as f64;
            let rel = (n - p.paper_n as f64).abs() / p.paper_n as f64;
            match p.config.init {
                InitialState::Mixed => assert_eq!(n as u64, p.paper_n, "run {}", p.id),
                InitialState::Segregated => {
                    assert!(rel < 0.02, "run {}: {n} vs {}", p.id, p.paper_n)
                }
            }
        }
    }

    #[test]
    fn state_is_reproducible_and_valid() {
        let mut cfg = presets::find("R").unwrap().config;
        cfg.seed = 42;
        let a = initial_state(&cfg);
        assert_eq!(a, initial_state(&cfg));
        cfg.seed = 43;
        assert_ne!(a.species, initial_state(&cfg).species);
        let n = a.positions.len();
        assert_eq!(a.species.iter().filter(|&&s| s == SMALL).count(), n / 2);
        for (i, &d) in a.diameters.iter().enumerate() {
            let nominal = if a.species[i] == BIG { 1.3 } else { 1.0 };
            assert!(d <= nominal && d >= nominal - 0.2);
        }
        for p in &a.positions {
            assert!(p[0] * p[0] + p[2] * p[2] < 49.0);
            // Capped: no site within reach of an end wall.
            assert!(p[1].abs() < 64.0 - 1.2);
        }
    }

    #[test]
    fn segregated_periodic_puts_small_in_the_central_band() {
        let cfg = presets::find("V").unwrap().config;
        let s = initial_state(&cfg);
        for (p, &sp) in s.positions.iter().zip(&s.species) {
            if sp == SMALL {
                assert!(p[1].abs() < 32.0);
            } else {
                assert!(p[1].abs() > 32.0 && p[1].abs() <= 64.0);
            }
        }
        let cap = initial_state(&presets::find("X").unwrap().config);
        for (p, &sp) in cap.positions.iter().zip(&cap.species) {
            assert_eq!(sp == SMALL, p[1] < 0.0);
        }
    }
}
