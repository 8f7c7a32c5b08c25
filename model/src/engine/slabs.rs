//! The order of the pair pass: the drum cut across its axis into slabs, so that each pair's
//! force is added straight into both particles' sums without two threads ever adding into
//! the same particle, and in an order that depends on nothing but the particles' positions
//! and ids (what makes trajectories bit-identical for any thread count, rebuild schedule or
//! arrangement of the arrays). With [`crate::wavefront`] (which groups of slabs run when) and
//! [`crate::chunks`] (the thread team that runs them) this is the engine's schedule.

use crate::chunks;
use crate::contact::CUTOFF2_FACTOR;
use crate::params::RunConfig;
use crate::real::Real;
use crate::vec::Vec3;
use crate::wavefront;

/// How much wider than the longest contact (`2^(1/6) d_max`) a slab is, so that rounding in
/// the slab index can never put two touching particles two slabs apart.
const SLAB_MARGIN: f64 = 1.05;

/// Particles (by id) per task of [`Slabs::sort`], at least; and at most this many tasks, so
/// that its table (tasks x slabs) and serial prefix sum grow with N, not with N².
const SORT_CHUNK: usize = 1024;
const SORT_TASKS: usize = 32;

/// Particles per block of slabs of the pair pass's wavefront (`model/src/wavefront.rs`): a
/// block's state (~200 bytes per particle read by the pair pass) should about fill a core's L2
/// cache, so that the three rounds over a block read it from L2 rather than from memory.
pub const PAIR_BLOCK: usize = 8192;
/// Drums of this many particles and more run the pair pass as a wavefront of blocks; smaller
/// ones in three sweeps. Below it the whole state (~420 bytes per particle) fits in a shared
/// L3 cache, and blocks only add work; above it the sweeps read the state from memory three
/// times. Measured with `granrot-sim bench --pair-block` (the crossover depends on the host).
pub const WAVEFRONT_FROM: usize = 131_072;

/// The drum cut across its axis into slabs, for adding each pair's force straight into both
/// particles' sums without two threads ever adding into the same particle, and in an order
/// that depends on nothing but the particles' positions.
///
/// Each slab is wider than any contact, so a touching pair's particles lie in the same or in
/// adjacent slabs. The pair pass goes over the slabs in three rounds (slabs `s ≡ 0, 1, 2`
/// mod 3; the slabs of a periodic drum are a multiple of 3, or one), and the slabs of one
/// round, three apart, touch disjoint particles: they run in parallel. (On large drums the
/// rounds advance together block by block, [`wavefront`]; slabs sharing particles still go
/// in round order, so the sums are the same.) Within a slab the
/// rows come in ascending id of the particle in the slab *now*, each row's touching
/// partners in ascending id, whatever list holds them. So every particle's sum is taken in an
/// order fixed by the positions at this step alone: the same for any number of threads,
/// rebuild schedule or arrangement of the arrays, as the tests pin.
#[derive(Clone, Debug)]
pub(super) struct Slabs {
    pub(super) count: usize,
    /// Particles (by id) per task of [`Slabs::sort`].
    chunk: usize,
    /// `count / L`, and `L / 2`, in f64 whatever the arithmetic.
    per_length: f64,
    half: f64,
    /// Places of the particles of slab `s`: `order[start[s]..start[s + 1]]`, ascending id.
    order: Vec<u32>,
    start: Vec<u32>,
    /// Scratch of [`Slabs::sort`]: the slab of each particle (by id), and for each task of
    /// `chunk` ids its count in each slab, then where its first one goes in `order`.
    of: Vec<u32>,
    table: Vec<u32>,
    /// The order of the pair pass: groups of slabs three or more apart, run one after the
    /// other ([`wavefront::groups`]), for blocks of `block` particles (0: one block).
    pub(super) groups: Vec<Vec<u32>>,
    pub(super) block: usize,
}

/// [`Slabs::sort`]'s tasks write disjoint stretches of `order` through this.
#[derive(Clone, Copy)]
struct OrderPtr(*mut u32);
// SAFETY: see above; `order` outlives the pass.
unsafe impl Send for OrderPtr {}
unsafe impl Sync for OrderPtr {}

impl OrderPtr {
    /// (A method, so that closures capture the whole wrapper, not its raw field.)
    fn at(self, k: usize) -> *mut u32 {
        self.0.wrapping_add(k)
    }
}

impl Slabs {
    pub(super) fn new(cfg: &RunConfig, diameters: &[f64]) -> Self {
        let d_max = diameters.iter().copied().fold(0.0, f64::max);
        let width = SLAB_MARGIN * CUTOFF2_FACTOR.sqrt() * d_max;
        let fit = if width > 0.0 {
            (cfg.length / width).floor().min(u32::MAX as f64) as usize
        } else {
            1
        };
        let n = diameters.len();
        // Wider slabs are always safe; more slabs than particles buy nothing.
        let fit = fit.min(n);
        let count = match (cfg.periodic(), fit) {
            // Slab `count - 1` touches slab 0 across the period: the rounds must not wrap.
            (true, 0..3) => 1,
            (true, f) => f - f % 3,
            (false, f) => f.max(1),
        };
        let chunk = n.div_ceil(SORT_TASKS).max(SORT_CHUNK);
        let mut slabs = Slabs {
            groups: Vec::new(),
            block: 0,
            count,
            chunk,
            per_length: count as f64 / cfg.length,
            half: 0.5 * cfg.length,
            order: vec![0; n],
            start: vec![0; count + 1],
            of: vec![0; n],
            table: vec![0; n.div_ceil(chunk) * count],
        };
        slabs.set_block(if n >= WAVEFRONT_FROM { PAIR_BLOCK } else { 0 });
        slabs
    }

    /// Slabs per block of `block` particles among `n` in `count` slabs (all of them for 0).
    fn block_slabs(count: usize, n: usize, block: usize) -> usize {
        if block == 0 {
            count
        } else {
            block.div_ceil(n.div_ceil(count).max(1))
        }
    }

    /// The pair pass in blocks of about `block` particles (0: one block, the three sweeps).
    pub(super) fn set_block(&mut self, block: usize) {
        let n = self.order.len();
        self.groups = wavefront::groups(self.count, Self::block_slabs(self.count, n, block));
        self.block = block;
    }

    pub(super) fn memory_bytes(&self) -> usize {
        4 * (self.order.capacity()
            + self.start.capacity()
            + self.of.capacity()
            + self.table.capacity())
    }

    /// Sorts the particles into their slabs, ascending id within each: a counting sort in
    /// two parallel passes (count, then place) over fixed tasks of ids, their size set by N
    /// alone, around a short serial prefix sum over slabs and tasks.
    pub(super) fn sort<R: Real>(&mut self, pos: &[Vec3<R>], at: &[u32]) {
        let (count, last, chunk) = (self.count, self.count - 1, self.chunk);
        let (half, per_length) = (self.half, self.per_length);
        let tasks: Vec<_> = self
            .of
            .chunks_mut(chunk)
            .zip(at.chunks(chunk))
            .zip(self.table.chunks_mut(count))
            .collect();
        chunks::run(tasks, |_, ((of, at), counts)| {
            counts.fill(0);
            for (s, &place) in of.iter_mut().zip(at) {
                let u = (pos[place as usize].y.f64() + half) * per_length;
                // Saturating: below 0 (and NaN) is slab 0, the far end the last slab.
                *s = (u as usize).min(last) as u32;
                counts[*s as usize] += 1;
            }
        });
        let tasks = self.table.len() / count;
        let mut next = 0u32;
        for s in 0..count {
            self.start[s] = next;
            for t in 0..tasks {
                let c = &mut self.table[t * count + s];
                (*c, next) = (next, next + *c);
            }
        }
        self.start[count] = next;
        let order = OrderPtr(self.order.as_mut_ptr());
        let tasks: Vec<_> = self
            .of
            .chunks(chunk)
            .zip(at.chunks(chunk))
            .zip(self.table.chunks_mut(count))
            .collect();
        chunks::run(tasks, |_, ((of, at), first)| {
            for (&s, &place) in of.iter().zip(at) {
                let slot = &mut first[s as usize];
                // SAFETY: each task's slots for slab `s` are its own stretch of `order`, as
                // the prefix sum laid them out, all below `order.len()`.
                unsafe { *order.at(*slot as usize) = place };
                *slot += 1;
            }
        });
    }

    pub(super) fn places(&self, s: usize) -> &[u32] {
        &self.order[self.start[s] as usize..self.start[s + 1] as usize]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::chunks::Team;
    use crate::params::Ends;
    use crate::rng::Rng;

    fn drum(length: f64, ends: Ends) -> RunConfig {
        RunConfig {
            length,
            ends,
            ..RunConfig::default()
        }
    }

    #[test]
    fn slabs_are_wider_than_a_contact_and_a_periodic_drum_has_a_multiple_of_three() {
        let reach = CUTOFF2_FACTOR.sqrt() * 1.3;
        let mut diam = vec![1.0; 1000];
        diam[7] = 1.3;
        for (length, ends, want) in [
            (128.0, Ends::Periodic, 81),
            (128.0, Ends::Capped, 83),
            (4.5, Ends::Periodic, 1),
            (4.5, Ends::Capped, 2),
            (1.0, Ends::Capped, 1),
        ] {
            let s = Slabs::new(&drum(length, ends), &diam);
            assert_eq!(s.count, want, "L {length} {ends:?}");
            assert!(
                s.count == 1 || length / s.count as f64 >= SLAB_MARGIN * reach,
                "L {length}: slabs {} wide",
                length / s.count as f64
            );
        }
        assert_eq!(Slabs::new(&drum(10.0, Ends::Periodic), &[]).count, 1);
        // No more slabs than particles, and the sort's table grows as N, not N².
        assert_eq!(Slabs::new(&drum(1e6, Ends::Capped), &diam[..10]).count, 10);
        assert_eq!(Slabs::new(&drum(1e6, Ends::Periodic), &diam[..10]).count, 9);
        let big = Slabs::new(&drum(1e5, Ends::Capped), &vec![1.0; 200_000]);
        assert!(
            big.table.len() <= SORT_TASKS * big.count,
            "{} tasks",
            big.table.len() / big.count
        );
    }

    #[test]
    fn slabs_hold_each_particle_once_in_ascending_id_and_touching_ones_at_most_one_apart() {
        let length = 40.0;
        let d = 1.3;
        let reach = CUTOFF2_FACTOR.sqrt() * d;
        for ends in [Ends::Periodic, Ends::Capped] {
            let cfg = drum(length, ends);
            let mut rng = Rng::new(5);
            // Pairs closer than the longest contact, many straddling slab boundaries.
            let n = 3 * SORT_CHUNK + 77;
            let mut y = vec![0.0; n];
            for k in (0..n).step_by(2) {
                y[k] = length * (rng.uniform() - 0.5);
                if k + 1 < n {
                    let mut o = y[k] + reach * (2.0 * rng.uniform() - 1.0);
                    if ends == Ends::Periodic {
                        o -= length * (o / length + 0.5).floor();
                    } else {
                        o = o.clamp(-0.5 * length, 0.5 * length);
                    }
                    y[k + 1] = o;
                }
            }
            // The particle of id k sits at place at[k].
            let mut at: Vec<u32> = (0..n as u32).collect();
            rng.shuffle(&mut at);
            let mut pos = vec![Vec3::<f64>::zero(); n];
            for k in 0..n {
                pos[at[k] as usize] = Vec3::new(0.0, y[k], 0.0);
            }
            let mut slabs = Slabs::new(&cfg, &vec![d; n]);
            assert!(slabs.count >= 20, "{} slabs", slabs.count);
            slabs.sort(&pos, &at);
            let mut id = vec![0usize; n];
            for (k, &p) in at.iter().enumerate() {
                id[p as usize] = k;
            }
            let mut slab_of = vec![usize::MAX; n];
            for s in 0..slabs.count {
                let ids: Vec<usize> = slabs.places(s).iter().map(|&p| id[p as usize]).collect();
                assert!(
                    ids.windows(2).all(|w| w[0] < w[1]),
                    "slab {s} not ascending"
                );
                for &k in &ids {
                    assert_eq!(slab_of[k], usize::MAX, "particle {k} twice");
                    slab_of[k] = s;
                }
            }
            assert!(slab_of.iter().all(|&s| s != usize::MAX));
            for k in (0..n - 1).step_by(2) {
                let apart = slab_of[k].abs_diff(slab_of[k + 1]);
                let apart = match ends {
                    Ends::Periodic => apart.min(slabs.count - apart),
                    Ends::Capped => apart,
                };
                assert!(apart <= 1, "{ends:?}: y {} and {}", y[k], y[k + 1]);
            }
            // The same sort on a team of threads.
            let mut team = Slabs::new(&cfg, &vec![d; n]);
            Team::scope(3, || team.sort(&pos, &at));
            assert_eq!((team.order, team.start), (slabs.order, slabs.start));
        }
    }
}
