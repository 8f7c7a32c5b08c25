//! Neighbour finding: a cell list over the cylinder's bounding box feeding a Verlet list
//! with a skin, rebuilt when some particle has moved more than half the skin.
//!
//! The list is a *half* list: row `i` holds the partners `j > i`, ascending, so each pair is
//! evaluated once. A reverse index gives, for each `i`, the slots of the pairs `(j, i)` with
//! `j < i`, ascending in `j`. A particle's forces are summed over its partners in ascending id
//! order (reverse slots, then its own row), an order fixed by the ids alone: forces, and
//! hence trajectories, are bit-identical for any number of threads and do not depend on when
//! the list was rebuilt (a listed pair beyond the cutoff contributes an exact zero).

use crate::contact::CUTOFF_FACTOR;
use crate::real::Real;
use crate::vec::Vec3;
use rayon::prelude::*;

/// Rows handed to one rayon task; fixed so that the work split never depends on threads.
pub const CHUNK: usize = 256;

/// The geometry the cell grid spans.
#[derive(Clone, Copy, Debug)]
pub struct Bounds {
    /// Cylinder diameter D: the grid spans [-D/2, D/2] in x and z.
    pub diameter: f64,
    /// Cylinder length L: the grid spans [-L/2, L/2] in y.
    pub length: f64,
    pub periodic: bool,
}

#[derive(Clone, Debug)]
struct Grid {
    n: [usize; 3],
    inv_w: [f64; 3],
    origin: [f64; 3],
}

impl Grid {
    fn new(b: Bounds, min_cell: f64) -> Self {
        let ext = [b.diameter, b.length, b.diameter];
        let mut n = [1usize; 3];
        let mut inv_w = [0.0; 3];
        for k in 0..3 {
            n[k] = ((ext[k] / min_cell).floor() as usize).max(1);
            inv_w[k] = n[k] as f64 / ext[k];
        }
        Self {
            n,
            inv_w,
            origin: [-0.5 * b.diameter, -0.5 * b.length, -0.5 * b.diameter],
        }
    }

    fn coord(&self, p: [f64; 3]) -> [usize; 3] {
        let mut c = [0usize; 3];
        for k in 0..3 {
            let f = ((p[k] - self.origin[k]) * self.inv_w[k]).floor();
            c[k] = if f.is_finite() && f > 0.0 {
                (f as usize).min(self.n[k] - 1)
            } else {
                0
            };
        }
        c
    }

    fn index(&self, c: [usize; 3]) -> usize {
        (c[1] * self.n[2] + c[2]) * self.n[0] + c[0]
    }

    fn count(&self) -> usize {
        self.n[0] * self.n[1] * self.n[2]
    }

    /// The distinct cells adjacent to `c` (itself included), wrapping along y if periodic.
    fn stencil(&self, c: [usize; 3], periodic: bool, out: &mut Vec<usize>) {
        out.clear();
        let (nx, ny, nz) = (self.n[0] as isize, self.n[1] as isize, self.n[2] as isize);
        for dy in -1..=1isize {
            let mut y = c[1] as isize + dy;
            if periodic {
                y = y.rem_euclid(ny);
            } else if y < 0 || y >= ny {
                continue;
            }
            for dz in -1..=1isize {
                let z = c[2] as isize + dz;
                if z < 0 || z >= nz {
                    continue;
                }
                for dx in -1..=1isize {
                    let x = c[0] as isize + dx;
                    if x < 0 || x >= nx {
                        continue;
                    }
                    out.push(self.index([x as usize, y as usize, z as usize]));
                }
            }
        }
        out.sort_unstable();
        out.dedup();
    }
}

/// A half Verlet list in compressed rows, with a reverse index.
#[derive(Clone, Debug, Default)]
pub struct NeighborList {
    /// Scratch of the parallel build: fixed-capacity rows and their fill counts.
    cap: usize,
    counts: Vec<u32>,
    rows: Vec<u32>,
    /// Row `i` is `pairs[start[i]..start[i + 1]]`; a pair's slot is its index in `pairs`.
    start: Vec<u32>,
    pairs: Vec<u32>,
    rev_start: Vec<u32>,
    rev_slots: Vec<u32>,
    cell_start: Vec<u32>,
    cell_items: Vec<u32>,
    /// How many times the list has been built.
    pub builds: u64,
}

impl NeighborList {
    /// The partners `j > i` of `i`, ascending by id.
    #[inline(always)]
    pub fn of(&self, i: usize) -> &[u32] {
        &self.pairs[self.start[i] as usize..self.start[i + 1] as usize]
    }

    /// Slot of the first pair of row `i`; row `i`'s pairs occupy consecutive slots.
    #[inline(always)]
    pub fn first_slot(&self, i: usize) -> usize {
        self.start[i] as usize
    }

    /// Number of particles the list was built for.
    pub fn particles(&self) -> usize {
        self.start.len().saturating_sub(1)
    }

    /// Flat slots of the pairs `(j, i)` with `j < i`, ascending in `j`.
    #[inline(always)]
    pub fn reverse(&self, i: usize) -> &[u32] {
        &self.rev_slots[self.rev_start[i] as usize..self.rev_start[i + 1] as usize]
    }

    /// Number of listed pairs.
    pub fn len(&self) -> usize {
        self.pairs.len()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Bytes held by the list and the cell structure.
    pub fn memory_bytes(&self) -> usize {
        4 * (self.counts.capacity()
            + self.rows.capacity()
            + self.start.capacity()
            + self.pairs.capacity()
            + self.rev_start.capacity()
            + self.rev_slots.capacity()
            + self.cell_start.capacity()
            + self.cell_items.capacity())
    }

    /// Rebuild from positions: every pair closer than `2^(1/6) d_ij + skin` is listed once.
    pub fn build<R: Real>(&mut self, pos: &[Vec3<R>], diam: &[R], bounds: Bounds, skin: f64) {
        let n = pos.len();
        let dmax = diam.iter().fold(0.0f64, |m, d| m.max(d.f64()));
        let grid = Grid::new(bounds, CUTOFF_FACTOR * dmax + skin);
        let cells: Vec<usize> = pos
            .iter()
            .map(|p| grid.index(grid.coord(p.to_f64())))
            .collect();
        // Counting sort of particles by cell; ids ascend within a cell.
        self.cell_start.clear();
        self.cell_start.resize(grid.count() + 1, 0);
        for &c in &cells {
            self.cell_start[c + 1] += 1;
        }
        for k in 0..grid.count() {
            self.cell_start[k + 1] += self.cell_start[k];
        }
        let mut fill = self.cell_start.clone();
        self.cell_items.resize(n, 0);
        for (i, &c) in cells.iter().enumerate() {
            self.cell_items[fill[c] as usize] = i as u32;
            fill[c] += 1;
        }
        if self.cap == 0 {
            self.cap = 32;
        }
        self.counts.resize(n, 0);
        let period = R::of(bounds.length);
        let half = R::of(0.5 * bounds.length);
        let periodic = bounds.periodic;
        let cf = R::of(CUTOFF_FACTOR);
        let skin_r = R::of(skin);
        loop {
            self.rows.resize(n * self.cap, 0);
            let cap = self.cap;
            let (start, items) = (&self.cell_start, &self.cell_items);
            let needed = self
                .rows
                .par_chunks_mut(cap * CHUNK)
                .zip(self.counts.par_chunks_mut(CHUNK))
                .enumerate()
                .map(|(chunk, (rows, counts))| {
                    let mut stencil = Vec::with_capacity(27);
                    let mut most = 0usize;
                    for (k, count) in counts.iter_mut().enumerate() {
                        let i = chunk * CHUNK + k;
                        let (pi, di) = (pos[i], diam[i]);
                        grid.stencil(grid.coord(pi.to_f64()), periodic, &mut stencil);
                        let row = &mut rows[k * cap..(k + 1) * cap];
                        let mut m = 0usize;
                        for &c in &stencil {
                            for &j in &items[start[c] as usize..start[c + 1] as usize] {
                                let j = j as usize;
                                if j <= i {
                                    continue;
                                }
                                let mut r = pi - pos[j];
                                if periodic {
                                    r.y = min_image(r.y, period, half);
                                }
                                let reach = cf * R::of(0.5) * (di + diam[j]) + skin_r;
                                if r.norm2() < reach * reach {
                                    if m < cap {
                                        row[m] = j as u32;
                                    }
                                    m += 1;
                                }
                            }
                        }
                        if m <= cap {
                            row[..m].sort_unstable();
                        }
                        *count = m.min(cap) as u32;
                        most = most.max(m);
                    }
                    most
                })
                .max()
                .unwrap_or(0);
            if needed <= self.cap {
                break;
            }
            self.cap = needed + needed / 4 + 4;
        }
        // Compress the rows, then build the reverse index by a counting pass; scanning rows in
        // ascending i keeps each reverse row ascending in its partner id.
        self.start.clear();
        self.start.push(0);
        self.pairs.clear();
        for i in 0..n {
            self.pairs.extend_from_slice(
                &self.rows[i * self.cap..i * self.cap + self.counts[i] as usize],
            );
            self.start.push(self.pairs.len() as u32);
        }
        self.rev_start.clear();
        self.rev_start.resize(n + 1, 0);
        for &j in &self.pairs {
            self.rev_start[j as usize + 1] += 1;
        }
        for i in 0..n {
            self.rev_start[i + 1] += self.rev_start[i];
        }
        self.rev_slots.resize(self.pairs.len(), 0);
        let mut fill: Vec<u32> = self.rev_start[..n].to_vec();
        for (slot, &j) in self.pairs.iter().enumerate() {
            self.rev_slots[fill[j as usize] as usize] = slot as u32;
            fill[j as usize] += 1;
        }
        self.builds += 1;
    }
}

/// Minimum-image separation along a periodic axis of length `period` (`half` = period/2),
/// for separations already within one period.
#[inline(always)]
pub fn min_image<R: Real>(d: R, period: R, half: R) -> R {
    if d > half {
        d - period
    } else if d < -half {
        d + period
    } else {
        d
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    fn brute(pos: &[Vec3<f64>], diam: &[f64], b: Bounds, skin: f64) -> Vec<Vec<u32>> {
        (0..pos.len())
            .map(|i| {
                (0..pos.len())
                    .filter(|&j| j > i)
                    .filter(|&j| {
                        let mut r = pos[i] - pos[j];
                        if b.periodic {
                            r.y = min_image(r.y, b.length, 0.5 * b.length);
                        }
                        let reach = CUTOFF_FACTOR * 0.5 * (diam[i] + diam[j]) + skin;
                        j != i && r.norm2() < reach * reach
                    })
                    .map(|j| j as u32)
                    .collect()
            })
            .collect()
    }

    #[test]
    fn cell_list_finds_exactly_the_brute_force_pairs() {
        for &(periodic, length) in &[(true, 12.0), (false, 12.0), (true, 3.0)] {
            let b = Bounds {
                diameter: 8.0,
                length,
                periodic,
            };
            let mut rng = Rng::new(3);
            let n = 600;
            let pos: Vec<Vec3<f64>> = (0..n)
                .map(|_| {
                    Vec3::new(
                        8.0 * rng.uniform() - 4.0,
                        length * rng.uniform() - 0.5 * length,
                        8.0 * rng.uniform() - 4.0,
                    )
                })
                .collect();
            let diam: Vec<f64> = (0..n)
                .map(|i| {
                    if i % 2 == 0 {
                        1.0 - 0.2 * rng.uniform()
                    } else {
                        1.3 - 0.2 * rng.uniform()
                    }
                })
                .collect();
            let mut nl = NeighborList::default();
            nl.build(&pos, &diam, b, 0.4);
            let want = brute(&pos, &diam, b, 0.4);
            for (i, w) in want.iter().enumerate() {
                assert_eq!(
                    nl.of(i),
                    w.as_slice(),
                    "particle {i}, periodic {periodic}, L {length}"
                );
                // Reverse slots name exactly the rows that list i, ascending.
                let back: Vec<usize> = nl
                    .reverse(i)
                    .iter()
                    .map(|&s| {
                        (0..n)
                            .find(|&j| {
                                nl.first_slot(j) <= s as usize
                                    && (s as usize) < nl.first_slot(j) + nl.of(j).len()
                            })
                            .unwrap()
                    })
                    .collect();
                let want_back: Vec<usize> =
                    (0..i).filter(|&j| want[j].contains(&(i as u32))).collect();
                assert_eq!(back, want_back);
                for &s in nl.reverse(i) {
                    assert_eq!(nl.pairs[s as usize] as usize, i);
                }
            }
            assert!(nl.len() > n / 2, "test scene too sparse");
        }
    }
}
