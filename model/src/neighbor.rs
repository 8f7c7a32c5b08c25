//! Neighbour finding: a cell list over the cylinder's bounding box feeding a Verlet list
//! with a skin, rebuilt when some particle has moved more than half the skin.
//!
//! Particles are addressed by their place in the engine's arrays, which the engine keeps
//! sorted by cell for memory locality ([`NeighborList::cell_order`]); each also has a
//! permanent *id* (its place in the run's files). The list is a *half* list ordered by id:
//! row `i` holds the partners `j` with `id[j] > id[i]`, ascending in id, so each pair is
//! evaluated once, and the rows' contents do not depend on where the particles sit in the
//! arrays. Which listed pairs touch does not depend on when the list was built (a listed
//! pair beyond the cutoff contributes nothing); the engine's order of summation (its
//! `Slabs`) builds on both.
//!
//! A build tests each candidate pair once: from each particle, the rest of its own cell and
//! the 13 adjacent cells ahead of it (half the 27-cell stencil), so that every pair of
//! adjacent cells is searched from one side; each pair found goes into the row of its lower
//! id (a counting sort by row), and each row is then sorted by id. Searching the whole
//! stencil from both particles and keeping the higher ids cost twice the tests for the same
//! rows (docs/decisions/0015).

use crate::chunks;
use crate::contact::CUTOFF_FACTOR;
use crate::dispatch::{Kernels, vector_kernel};
/// At its old path for the crates that use it.
use crate::periodic::min_image_select;
use crate::real::Real;
use crate::vec::Vec3;

pub(crate) use crate::chunks::CHUNK;

/// The geometry the cell grid spans.
#[derive(Clone, Copy, Debug)]
pub struct Bounds {
    /// Cylinder diameter D: the grid spans [-D/2, D/2] in x and z.
    pub diameter: f64,
    /// Cylinder length L: the grid spans [-L/2, L/2] in y.
    pub length: f64,
    pub periodic: bool,
}

/// A grid of cells at least a given width over the cylinder's bounding box (the list's
/// cells, and the rebuild trigger's coarser ones).
#[derive(Clone, Debug)]
pub(crate) struct Grid {
    n: [usize; 3],
    inv_w: [f64; 3],
    origin: [f64; 3],
}

impl Grid {
    pub(crate) fn new(b: Bounds, min_cell: f64) -> Self {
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

    pub(crate) fn coord(&self, p: [f64; 3]) -> [usize; 3] {
        let mut c = [0usize; 3];
        for k in 0..3 {
            // Truncation is the floor from 1 on, and below 1 the cell is 0 either way: no
            // call to `floor`, which without SSE4.1 is a library call per coordinate.
            let f = (p[k] - self.origin[k]) * self.inv_w[k];
            c[k] = if f.is_finite() && f >= 1.0 {
                (f as usize).min(self.n[k] - 1)
            } else {
                0
            };
        }
        c
    }

    /// The cell coordinates of every position (in parallel, over the current team).
    pub(crate) fn coords<R: Real>(&self, pos: &[Vec3<R>]) -> Vec<[usize; 3]> {
        chunks::run(pos.chunks(CHUNK).collect(), |_, ps| {
            ps.iter()
                .map(|p| self.coord(p.to_f64()))
                .collect::<Vec<_>>()
        })
        .concat()
    }

    pub(crate) fn index(&self, c: [usize; 3]) -> usize {
        (c[1] * self.n[2] + c[2]) * self.n[0] + c[0]
    }

    pub(crate) fn count(&self) -> usize {
        self.n[0] * self.n[1] * self.n[2]
    }

    /// Cells along x, y and z.
    pub(crate) fn dims(&self) -> [usize; 3] {
        self.n
    }

    /// Counting sort of places by cell: `items[start[c]..start[c + 1]]` are the places
    /// whose coordinates are cell `c`, ascending.
    pub(crate) fn sort(&self, coords: &[[usize; 3]], start: &mut Vec<u32>, items: &mut Vec<u32>) {
        start.clear();
        start.resize(self.count() + 1, 0);
        for &c in coords {
            start[self.index(c) + 1] += 1;
        }
        for k in 0..self.count() {
            start[k + 1] += start[k];
        }
        let mut fill = start.clone();
        items.resize(coords.len(), 0);
        for (i, &c) in coords.iter().enumerate() {
            let c = self.index(c);
            items[fill[c] as usize] = i as u32;
            fill[c] += 1;
        }
    }

    /// The half of the cells adjacent to `c` that lie ahead of it, as runs of consecutive
    /// cell indices `first..=last` (neighbours along x are adjacent in the index): the rows
    /// (y + 1, z - 1..=z + 1) and (y, z + 1), each three cells along x, wrapping along y if
    /// periodic. With the cell itself and the one after it along x (searched from the
    /// particle's own place on, [`Search::half_body`]) every pair of adjacent cells is
    /// searched from exactly one side. A periodic y of fewer than 3 cells is searched as if
    /// closed: its wrap meets its own rows, which the minimum image then measures.
    fn ahead(&self, c: [usize; 3], periodic: bool, out: &mut Vec<(usize, usize)>) {
        out.clear();
        let (nx, ny, nz) = (self.n[0], self.n[1], self.n[2]);
        let (x0, x1) = (c[0].saturating_sub(1), (c[0] + 1).min(nx - 1));
        let next_y = if c[1] + 1 < ny {
            Some(c[1] + 1)
        } else if periodic && ny >= 3 {
            Some(0)
        } else {
            None
        };
        let mut row = |y: usize, z: usize| {
            out.push((self.index([x0, y, z]), self.index([x1, y, z])));
        };
        if let Some(y) = next_y {
            for z in c[2].saturating_sub(1)..=(c[2] + 1).min(nz - 1) {
                row(y, z);
            }
        }
        if c[2] + 1 < nz {
            row(c[1], c[2] + 1);
        }
    }
}

/// Candidates tested together by [`Search::row`]: a fixed trip count the compiler turns into
/// vector code.
const PROBE: usize = 8;

/// The particles in cell order (structure of arrays), padded with `PROBE` far-away entries
/// so that a probe may read past a run's end: place in the arrays (`at`) and id.
struct ByCell<R> {
    x: Vec<R>,
    y: Vec<R>,
    z: Vec<R>,
    d: Vec<R>,
    at: Vec<u32>,
    id: Vec<u32>,
}

impl<R: Real> ByCell<R> {
    fn new(items: &[u32], pos: &[Vec3<R>], diam: &[R], ids: &[u32]) -> Self {
        // One array per property, in the order of `items`, then `PROBE` copies of `fill`.
        fn padded<T: Copy>(items: &[u32], f: impl Fn(usize) -> T, fill: T) -> Vec<T> {
            let mut v: Vec<T> = items.iter().map(|&j| f(j as usize)).collect();
            v.resize(items.len() + PROBE, fill);
            v
        }
        let far = R::of(1e15);
        ByCell {
            x: padded(items, |j| pos[j].x, far),
            y: padded(items, |j| pos[j].y, far),
            z: padded(items, |j| pos[j].z, far),
            d: padded(items, |j| diam[j], R::one()),
            at: padded(items, |j| j as u32, 0),
            id: padded(items, |j| ids[j], 0),
        }
    }
}

/// Inputs of the search of one build.
struct Search<'a, R> {
    grid: &'a Grid,
    coords: &'a [[usize; 3]],
    cell_start: &'a [u32],
    by_cell: &'a ByCell<R>,
    periodic: bool,
    period: R,
    half: R,
    cutoff_factor: R,
    skin: R,
    kernels: Kernels,
}

/// The pairs one task of the search found: pair `k` belongs in the row of the particle at
/// place `owner[k]` (the pair's lower id), and `key[k]` is its partner as `id << 32 | place`.
/// Only the first `len` entries are pairs; the rest is room for a probe's appends.
#[derive(Default)]
struct Found {
    owner: Vec<u32>,
    key: Vec<u64>,
    len: usize,
}

impl<R: Real> Search<'_, R> {
    vector_kernel! {
    /// The pairs within reach of the particles at ranks `first..last` of the cell order, each
    /// pair found once, into `found`.
    fn half / half_avx2 => half_body(&self, first: usize, last: usize, found: &mut Found) -> ();
    }

    #[inline(always)]
    fn half_body(&self, first: usize, last: usize, found: &mut Found) {
        let b = self.by_cell;
        let mut runs = Vec::with_capacity(4);
        let mut cell = usize::MAX;
        let mut own_end = 0usize;
        for r in first..last {
            let c = self.coords[b.at[r] as usize];
            let index = self.grid.index(c);
            if index != cell {
                cell = index;
                self.grid.ahead(c, self.periodic, &mut runs);
                // The rest of the own cell and the next cell along x: consecutive in the order.
                let next = self
                    .grid
                    .index([(c[0] + 1).min(self.grid.n[0] - 1), c[1], c[2]]);
                own_end = self.cell_start[next + 1] as usize;
            }
            if self.periodic {
                self.probe::<true>(r, r + 1, own_end, found);
            } else {
                self.probe::<false>(r, r + 1, own_end, found);
            }
            for &(c0, c1) in &runs {
                let (lo, hi) = (
                    self.cell_start[c0] as usize,
                    self.cell_start[c1 + 1] as usize,
                );
                if self.periodic {
                    self.probe::<true>(r, lo, hi, found);
                } else {
                    self.probe::<false>(r, lo, hi, found);
                }
            }
        }
    }

    /// The candidates at ranks `lo..hi` within reach of the particle at rank `r`, appended to
    /// `found` in the row of the pair's lower id. Each probe tests `PROBE` consecutive
    /// candidates without branches; its hits are appended one by one from a bit mask.
    #[inline(always)]
    fn probe<const PERIODIC: bool>(&self, r: usize, lo: usize, hi: usize, found: &mut Found) {
        let b = self.by_cell;
        let (xi, yi, zi, di, oi, ai) = (b.x[r], b.y[r], b.z[r], b.d[r], b.id[r], b.at[r]);
        let h = R::of(0.5);
        let room = found.len + hi.saturating_sub(lo) + PROBE;
        if found.owner.len() < room {
            found.owner.resize(room + 256, 0);
            found.key.resize(room + 256, 0);
        }
        let mut s = lo;
        while s < hi {
            let (x, y, z) = (&b.x[s..s + PROBE], &b.y[s..s + PROBE], &b.z[s..s + PROBE]);
            let (d, at, id) = (&b.d[s..s + PROBE], &b.at[s..s + PROBE], &b.id[s..s + PROBE]);
            let mut hits = 0u32;
            for q in 0..PROBE {
                let mut v = Vec3::new(xi - x[q], yi - y[q], zi - z[q]);
                if PERIODIC {
                    v.y = min_image_select(v.y, self.period, self.half);
                }
                let reach = self.cutoff_factor * h * (di + d[q]) + self.skin;
                hits |= ((v.norm2() < reach * reach) as u32) << q;
            }
            if hi - s < PROBE {
                hits &= (1u32 << (hi - s)) - 1;
            }
            let m = found.len;
            let (owner, key) = (&mut found.owner[m..m + PROBE], &mut found.key[m..m + PROBE]);
            let mut w = 0;
            while hits != 0 {
                let q = hits.trailing_zeros() as usize;
                // Without a branch: which of the two has the lower id is a coin toss.
                let lower = oi < id[q];
                owner[w] = if lower { ai } else { at[q] };
                let (pid, pat) = if lower { (id[q], at[q]) } else { (oi, ai) };
                key[w] = (pid as u64) << 32 | pat as u64;
                w += 1;
                hits &= hits - 1;
            }
            found.len += w;
            s += PROBE;
        }
    }
}

/// A half Verlet list in compressed rows.
#[derive(Clone, Debug, Default)]
pub struct NeighborList {
    /// Scratch of the build: the rows' partners as `id << 32 | place`, row by row.
    keys: Vec<u64>,
    /// Row `i` is `pairs[start[i]..start[i + 1]]`.
    start: Vec<u32>,
    pairs: Vec<u32>,
    cell_start: Vec<u32>,
    cell_items: Vec<u32>,
    /// How many times the list has been built.
    pub builds: u64,
    /// Which copy of the search's vector kernel runs (the same lists either way).
    pub kernels: Kernels,
}

impl NeighborList {
    /// The partners of `i` with higher ids, ascending by id (as places in the arrays).
    #[inline(always)]
    pub fn of(&self, i: usize) -> &[u32] {
        &self.pairs[self.start[i] as usize..self.start[i + 1] as usize]
    }

    /// Number of particles the list was built for.
    pub fn particles(&self) -> usize {
        self.start.len().saturating_sub(1)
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
        8 * self.keys.capacity()
            + 4 * (self.start.capacity()
                + self.pairs.capacity()
                + self.cell_start.capacity()
                + self.cell_items.capacity())
    }

    /// Counting sort of the particles into the cells of the grid for this build: fills
    /// `cell_start` and `cell_items` (places ascending within a cell) and returns the grid
    /// and each particle's cell coordinates.
    fn sort_into_cells<R: Real>(
        &mut self,
        pos: &[Vec3<R>],
        diam: &[R],
        bounds: Bounds,
        skin: f64,
    ) -> (Grid, Vec<[usize; 3]>) {
        let dmax = diam.iter().fold(0.0f64, |m, d| m.max(d.f64()));
        let grid = Grid::new(bounds, CUTOFF_FACTOR * dmax + skin);
        let coords = grid.coords(pos);
        grid.sort(&coords, &mut self.cell_start, &mut self.cell_items);
        (grid, coords)
    }

    /// The particles' places in cell order (the grid of [`NeighborList::build`]): the engine
    /// reorders its arrays by it before each build, so that particles near in space are near
    /// in memory.
    pub fn cell_order<R: Real>(
        &mut self,
        pos: &[Vec3<R>],
        diam: &[R],
        bounds: Bounds,
        skin: f64,
    ) -> Vec<u32> {
        self.sort_into_cells(pos, diam, bounds, skin);
        self.cell_items.clone()
    }

    /// Rebuild from positions: every pair closer than `2^(1/6) d_ij + skin` is listed once,
    /// in the row of its particle of lower id (`ids[i]` is the id of the particle at `i`, a
    /// permutation of `0..n`).
    pub fn build<R: Real>(
        &mut self,
        pos: &[Vec3<R>],
        diam: &[R],
        ids: &[u32],
        bounds: Bounds,
        skin: f64,
    ) {
        let n = pos.len();
        let (grid, coords) = self.sort_into_cells(pos, diam, bounds, skin);
        // Candidates in cell order, so that a run of cells is read from consecutive memory.
        let by_cell = ByCell::new(&self.cell_items, pos, diam, ids);
        let search = Search {
            grid: &grid,
            coords: &coords,
            cell_start: &self.cell_start,
            by_cell: &by_cell,
            periodic: bounds.periodic,
            period: R::of(bounds.length),
            half: R::of(0.5 * bounds.length),
            cutoff_factor: R::of(CUTOFF_FACTOR),
            skin: R::of(skin),
            kernels: self.kernels,
        };
        let tasks: Vec<usize> = (0..n.div_ceil(CHUNK)).collect();
        let found = chunks::run(tasks, |_, k| {
            let mut f = Found::default();
            search.half(k * CHUNK, ((k + 1) * CHUNK).min(n), &mut f);
            f.owner.truncate(f.len);
            f.key.truncate(f.len);
            f
        });
        // Each pair into the row of its lower id (a counting sort by row), then each row in
        // ascending id: the rows' contents, and so their order, depend on the positions alone.
        self.start.clear();
        self.start.resize(n + 1, 0);
        for f in &found {
            for &o in &f.owner {
                self.start[o as usize + 1] += 1;
            }
        }
        for i in 0..n {
            self.start[i + 1] += self.start[i];
        }
        let mut fill = self.start.clone();
        self.keys.clear();
        self.keys.resize(self.start[n] as usize, 0);
        for f in &found {
            for (&o, &key) in f.owner.iter().zip(&f.key) {
                let slot = &mut fill[o as usize];
                self.keys[*slot as usize] = key;
                *slot += 1;
            }
        }
        // Rows sorted in tasks of `CHUNK` rows, each writing its stretch of the pairs.
        self.pairs.clear();
        self.pairs.resize(self.keys.len(), 0);
        let start = &self.start;
        let (mut keys, mut pairs): (&mut [u64], &mut [u32]) = (&mut self.keys, &mut self.pairs);
        let mut tasks = Vec::with_capacity(n.div_ceil(CHUNK));
        for k in 0..n.div_ceil(CHUNK) {
            let len = (start[((k + 1) * CHUNK).min(n)] - start[k * CHUNK]) as usize;
            let (kh, kt) = std::mem::take(&mut keys).split_at_mut(len);
            let (ph, pt) = std::mem::take(&mut pairs).split_at_mut(len);
            tasks.push((kh, ph));
            (keys, pairs) = (kt, pt);
        }
        chunks::run(tasks, |k, (keys, pairs)| {
            let base = start[k * CHUNK];
            for i in k * CHUNK..((k + 1) * CHUNK).min(n) {
                let (lo, hi) = ((start[i] - base) as usize, (start[i + 1] - base) as usize);
                keys[lo..hi].sort_unstable();
            }
            // The key's low half is the partner's place.
            for (p, &key) in pairs.iter_mut().zip(keys.iter()) {
                *p = key as u32;
            }
        });
        self.builds += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::periodic::min_image;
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
        for &(periodic, length) in &[
            (true, 12.0),
            (false, 12.0),
            (true, 3.0),
            (true, 4.5),
            (true, 6.0),
            (false, 4.5),
        ] {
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
            let want = brute(&pos, &diam, b, 0.4);
            // Ids in place order, then the particles shuffled in the arrays: the rows, read
            // as ids, must be the same.
            let mut place: Vec<usize> = (0..n).collect();
            for (arrangement, shuffle) in [("in id order", false), ("shuffled", true)] {
                if shuffle {
                    for k in (1..n).rev() {
                        place.swap(k, (rng.uniform() * (k + 1) as f64) as usize % (k + 1));
                    }
                }
                // The particle of id o sits at place[o].
                let mut ids = vec![0u32; n];
                let (mut p2, mut d2) = (pos.clone(), diam.clone());
                for o in 0..n {
                    ids[place[o]] = o as u32;
                    p2[place[o]] = pos[o];
                    d2[place[o]] = diam[o];
                }
                let mut nl = NeighborList::default();
                nl.build(&p2, &d2, &ids, b, 0.4);
                for (o, w) in want.iter().enumerate() {
                    let i = place[o];
                    let row: Vec<u32> = nl.of(i).iter().map(|&j| ids[j as usize]).collect();
                    assert_eq!(
                        row, *w,
                        "particle {o}, periodic {periodic}, L {length}, {arrangement}"
                    );
                }
                assert!(nl.len() > n / 2, "test scene too sparse");
            }
        }
    }
}
