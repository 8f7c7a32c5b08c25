//! When the neighbour list must be rebuilt: the skin's guarantee, checked locally.
//!
//! A list built with skin `s` holds every pair closer than `2^(1/6) d_ij + s` ([`crate::neighbor`]),
//! so a pair missing from it can touch now only if its separation shrank by `s` or more,
//! which needs `|Δ_i − Δ_j| ≥ s` for the displacements `Δ` since the build. The usual test
//! bounds that by `2 max |Δ|` and rebuilds once `max |Δ| ≥ s/2`. In a turning drum that is
//! pessimistic: the bed turns with the wall (on preset A the outermost grains move 0.02 a
//! step, so the test fires every ~11 steps), while grains that could meet move together.
//!
//! The engine keeps the usual test as the first stage; when it fires, [`Trigger::missed`]
//! looks closer. At each build the particles are binned into coarse cells at least
//! `H = 2^(1/6) d_max + 2s` wide. Two particles in cells that are not adjacent were at least
//! `H` apart, so they cannot touch while `max |Δ| < s`. Two particles of one cell or of two
//! adjacent cells cannot touch while the box bounding both cells' displacements has a
//! diagonal shorter than `s` (checked over windows of 2 x 2 x 2 cells, which hold every two
//! adjacent ones). The list is rebuilt only when one of these fails. On a turning bed that
//! stretches a list's life from ~12 to ~16 steps on A (86 against 64 builds per 1,000
//! steps) and from ~7 to ~10 on T (150 against 102), and buys 1.05x on A and 1.12-1.18x on J
//! and T (`granrot-sim bench --trigger local` against `--trigger usual`). A list that no
//! pair outside it could reach stays valid ~33 steps on A, ~22 on T: the boxes bound the
//! moves of all nearby grains, not only of those about to meet.
//!
//! The decision is made of minima, maxima and comparisons, which come out the same in any
//! order, so it does not depend on the number of threads; and since a listed pair beyond
//! the cutoff contributes nothing, when the list is rebuilt never changes a trajectory.

use crate::chunks;
use crate::contact::CUTOFF_FACTOR;
use crate::neighbor::{Bounds, Grid};
use crate::periodic::min_image;
use crate::real::Real;
use crate::vec::Vec3;

/// Cells per task of the box pass (whole layers of constant y, at least one).
const LAYER_TASK: usize = 512;

/// The coarse cells of the last build and the displacement box of each.
#[derive(Clone, Debug)]
pub(crate) struct Trigger<R> {
    bounds: Bounds,
    /// Cells at least `2^(1/6) d_max + 2 s` wide.
    grid: Grid,
    start: Vec<u32>,
    places: Vec<u32>,
    /// Per cell: the least and the largest displacement along x, y, z.
    boxes: Vec<[R; 6]>,
}

impl<R: Real> Trigger<R> {
    pub(crate) fn new(bounds: Bounds, dmax: f64, skin: f64) -> Self {
        Self {
            bounds,
            grid: Grid::new(bounds, CUTOFF_FACTOR * dmax + 2.0 * skin),
            start: Vec::new(),
            places: Vec::new(),
            boxes: Vec::new(),
        }
    }

    /// Bins the particles at the positions of a build.
    pub(crate) fn assign(&mut self, pos: &[Vec3<R>]) {
        let coords = self.grid.coords(pos);
        self.grid.sort(&coords, &mut self.start, &mut self.places);
        self.boxes.resize(self.grid.count(), [R::zero(); 6]);
    }

    /// Whether some pair missing from the list built at `reference` may now touch, given
    /// `max_move2`, the largest `|Δ|²` (the engine asks once the usual test,
    /// `4 max |Δ|² ≥ s²`, has fired).
    ///
    /// Every two adjacent cells lie in one window of 2 x 2 x 2 cells, so it suffices that the
    /// displacements of each window fit in a box of diagonal below `s`; unions over windows
    /// are separable (along x, z, then y), which costs a few operations per cell instead of
    /// one union per pair of adjacent cells.
    pub(crate) fn missed(
        &mut self,
        pos: &[Vec3<R>],
        reference: &[Vec3<R>],
        max_move2: R,
        skin: R,
    ) -> bool {
        if max_move2 >= skin * skin || max_move2.is_nan() {
            return true;
        }
        let periodic = self.bounds.periodic;
        let period = R::of(self.bounds.length);
        let half = R::of(0.5 * self.bounds.length);
        let [nx, ny, nz] = self.grid.dims();
        let layer = nx * nz;
        let layers_per_task = (LAYER_TASK / layer).max(1);
        let (start, places) = (&self.start, &self.places);
        // Each cell's box, then (in place, within each layer of constant y) its union with
        // the next cell along x and then with the next row along z.
        let tasks: Vec<_> = self.boxes.chunks_mut(layer * layers_per_task).collect();
        chunks::run(tasks, |t, boxes| {
            let first = t * layer * layers_per_task;
            for (k, b) in boxes.iter_mut().enumerate() {
                let c = first + k;
                let mut lo = [R::infinity(); 3];
                let mut hi = [-R::infinity(); 3];
                for &p in &places[start[c] as usize..start[c + 1] as usize] {
                    let p = p as usize;
                    let mut d = pos[p] - reference[p];
                    if periodic {
                        d.y = min_image(d.y, period, half);
                    }
                    for (a, v) in [d.x, d.y, d.z].into_iter().enumerate() {
                        // NaN never gets here: the engine rebuilds on a NaN move.
                        if v < lo[a] {
                            lo[a] = v;
                        }
                        if v > hi[a] {
                            hi[a] = v;
                        }
                    }
                }
                *b = [lo[0], lo[1], lo[2], hi[0], hi[1], hi[2]];
            }
            for l in boxes.chunks_mut(layer) {
                for row in l.chunks_mut(nx) {
                    for x in 1..row.len() {
                        row[x - 1] = union(&row[x - 1], &row[x]);
                    }
                }
                for c in nx..l.len() {
                    l[c - nx] = union(&l[c - nx], &l[c]);
                }
            }
        });
        // The union of each layer's windows with the next layer's (across the periodic end too).
        let (boxes, skin2) = (&self.boxes, skin * skin);
        let tasks: Vec<usize> = (0..ny).step_by(layers_per_task).collect();
        chunks::run(tasks, |_, y0| {
            (y0..(y0 + layers_per_task).min(ny)).any(|y| {
                let next = if y + 1 < ny {
                    y + 1
                } else if periodic {
                    0
                } else {
                    y
                };
                let (a, b) = (
                    &boxes[y * layer..][..layer],
                    &boxes[next * layer..][..layer],
                );
                a.iter()
                    .zip(b)
                    .any(|(a, b)| diagonal2(&union(a, b)) >= skin2)
            })
        })
        .into_iter()
        .any(|m| m)
    }

    /// Bytes held.
    pub(crate) fn memory_bytes(&self) -> usize {
        4 * (self.start.capacity() + self.places.capacity())
            + std::mem::size_of::<[R; 6]>() * self.boxes.capacity()
    }
}

/// The box holding two boxes (`[lo x, y, z, hi x, y, z]`; an empty one is `[∞; 3], [−∞; 3]`).
#[inline(always)]
fn union<R: Real>(a: &[R; 6], b: &[R; 6]) -> [R; 6] {
    let mut u = *a;
    for k in 0..3 {
        if b[k] < u[k] {
            u[k] = b[k];
        }
        if b[k + 3] > u[k + 3] {
            u[k + 3] = b[k + 3];
        }
    }
    u
}

/// The squared diagonal of a box (0 if it is empty).
#[inline(always)]
fn diagonal2<R: Real>(b: &[R; 6]) -> R {
    let mut w2 = R::zero();
    for k in 0..3 {
        let w = b[k + 3] - b[k];
        if w > R::zero() {
            w2 += w * w;
        }
    }
    w2
}

#[cfg(test)]
mod tests {
    use super::*;

    const SKIN: f64 = 0.4;
    /// Just beyond the list's reach for two grains of diameter 1: not listed at the build.
    const APART: f64 = CUTOFF_FACTOR + SKIN + 0.01;

    fn missed(periodic: bool, build: &[[f64; 3]], now: &[[f64; 3]]) -> bool {
        let bounds = Bounds {
            diameter: 10.0,
            length: 12.0,
            periodic,
        };
        let v = |p: &[[f64; 3]]| p.iter().map(|&q| Vec3::from_f64(q)).collect::<Vec<_>>();
        let (build, now) = (v(build), v(now));
        let mut t = Trigger::<f64>::new(bounds, 1.0, SKIN);
        t.assign(&build);
        let moved2 = build
            .iter()
            .zip(&now)
            .map(|(a, b)| {
                let mut d = *b - *a;
                d.y = min_image(d.y, 12.0, 6.0);
                d.norm2()
            })
            .fold(0.0, f64::max);
        t.missed(&now, &build, moved2, SKIN)
    }

    #[test]
    fn two_grains_closing_by_the_skin_force_a_rebuild_and_a_common_move_does_not() {
        let pair = |shift_a: f64, shift_b: f64| {
            let build = [[-1.0, 0.3, 0.2], [-1.0 + APART, 0.3, 0.2]];
            let now = [
                [build[0][0] + shift_a, 0.3, 0.2],
                [build[1][0] + shift_b, 0.3, 0.2],
            ];
            missed(false, &build, &now)
        };
        // Each moved less than the skin, together by more: they may touch, unlisted.
        assert!(pair(0.6 * SKIN, -0.6 * SKIN));
        // Closing by 0.95 of the skin, although each moved past half of it.
        assert!(!pair(0.55 * SKIN, -0.4 * SKIN));
        // The same move of both, past half the skin: no distance changed.
        assert!(!pair(0.9 * SKIN, 0.9 * SKIN));
        // One grain past the whole skin: the far cells are no longer safe.
        assert!(pair(1.01 * SKIN, 0.0));
        // Grains 1.669 apart, each moving 0.7 of the skin towards the other, end up touching.
        // Cells of the width `2^(1/6) + s` (six across D = 10, 1.667 wide) would put them
        // two cells apart, where only `max |Δ| < s` is checked; ours (2.0 wide) do not.
        let build = [[-1.668, 0.3, 0.2], [0.001, 0.3, 0.2]];
        let now = [
            [-1.668 + 0.7 * SKIN, 0.3, 0.2],
            [0.001 - 0.7 * SKIN, 0.3, 0.2],
        ];
        const { assert!(1.669 - 1.4 * SKIN < CUTOFF_FACTOR) };
        assert!(missed(false, &build, &now));
    }

    #[test]
    fn grains_closing_across_the_periodic_end_force_a_rebuild() {
        let build = [[0.5, -5.9, 0.0], [0.5, 5.9 - (APART - 0.2), 0.0]];
        let now = [
            [0.5, build[0][1] - 0.6 * SKIN + 12.0, 0.0],
            [0.5, build[1][1] + 0.6 * SKIN, 0.0],
        ];
        assert!(missed(true, &build, &now));
        let now = [
            [0.5, build[0][1] - 0.4 * SKIN + 12.0, 0.0],
            [0.5, build[1][1] + 0.4 * SKIN, 0.0],
        ];
        assert!(!missed(true, &build, &now));
    }
}
