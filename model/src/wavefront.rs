//! The order in which the pair pass visits the drum's slabs: a wavefront of blocks along the
//! axis instead of three sweeps over the whole drum.
//!
//! The pair pass adds each touching pair's force into both particles' sums, slab by slab
//! (`engine::slabs::Slabs`). The task of slab `t` writes particles of slabs `t − 1 ..= t + 1`, so two
//! tasks share a particle only when they are at most two slabs apart; every particle's sum is
//! fixed by giving each slab a *round* (`t mod 3`) and running tasks that share particles in
//! round order. Any schedule that keeps that order for every such pair gives the same bits.
//!
//! Three sweeps, one per round, read the whole drum's state three times per step; once it
//! outgrows the caches (tens of MB: a drum of ~250,000 grains on this project's machine)
//! each sweep reads it from memory again. So the slabs are cut into blocks of consecutive
//! slabs, a multiple of 3 each, and the pass runs `round 0 of block w, round 1 of block
//! w − 1, round 2 of block w − 2` for `w = 0, 1, ...`: a block's data is used by all three
//! rounds while it is in cache. Each of those groups is a set of slabs three apart, shared
//! among the threads like a whole round was; groups run one after the other. A drum of few
//! blocks gets one block, which is the three sweeps.
//!
//! The order is valid because a block is at least three slabs long, so tasks sharing
//! particles lie in the same or adjacent blocks: round 0 of block `w` runs before round 1 of
//! blocks `w − 1 ..= w + 1`, which runs before round 2 of blocks `w − 2 ..= w` (and across the
//! period of a periodic drum, block 0's rounds 0 and 1 run before the last block's 1 and 2).

/// Fewer blocks than this and the pass is the three sweeps: each group is a barrier.
const MIN_BLOCKS: usize = 4;

/// The groups of slabs the pair pass runs one after the other, for `count` slabs in blocks of
/// about `block` slabs; the slabs of a group are three or more apart.
pub(crate) fn groups(count: usize, block: usize) -> Vec<Vec<u32>> {
    if count < 3 {
        // One or two slabs (capped drums): rounds of one slab each.
        return (0..count as u32).map(|t| vec![t]).collect();
    }
    let block = block.div_ceil(3).max(1) * 3;
    let blocks = count.div_ceil(block);
    let (block, blocks) = if blocks < MIN_BLOCKS {
        (count, 1)
    } else {
        (block, blocks)
    };
    let mut out = Vec::new();
    for w in 0..blocks + 2 {
        for round in 0..3 {
            let Some(b) = w.checked_sub(round).filter(|&b| b < blocks) else {
                continue;
            };
            let slabs = b * block..((b + 1) * block).min(count);
            let group: Vec<u32> = slabs.filter(|t| t % 3 == round).map(|t| t as u32).collect();
            if !group.is_empty() {
                out.push(group);
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Slabs `a` and `b` share particles (within two slabs, across the period if periodic).
    fn share(count: usize, periodic: bool, a: usize, b: usize) -> bool {
        let d = a.abs_diff(b);
        a != b && (d <= 2 || (periodic && count - d <= 2))
    }

    fn round(count: usize, t: usize) -> usize {
        if count >= 3 { t % 3 } else { t }
    }

    #[test]
    fn every_slab_once_groups_independent_and_sharing_slabs_in_round_order() {
        for periodic in [false, true] {
            for count in (1..80).filter(|c| !periodic || *c < 3 || c % 3 == 0) {
                for block in [1, 3, 4, 6, 9, 10, 30, 100] {
                    let g = groups(count, block);
                    let mut all: Vec<u32> = g.concat();
                    all.sort_unstable();
                    assert_eq!(
                        all,
                        (0..count as u32).collect::<Vec<_>>(),
                        "{count} {block}"
                    );
                    let at: Vec<usize> = {
                        let mut at = vec![0; count];
                        for (k, group) in g.iter().enumerate() {
                            for &t in group {
                                at[t as usize] = k;
                            }
                        }
                        at
                    };
                    for a in 0..count {
                        for b in 0..count {
                            if share(count, periodic, a, b) {
                                let why = format!("{count} slabs, block {block}: {a} and {b}");
                                assert_ne!(at[a], at[b], "same group: {why}");
                                assert_eq!(
                                    at[a] < at[b],
                                    round(count, a) < round(count, b),
                                    "out of round order: {why}"
                                );
                            }
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn blocks_make_a_wavefront_and_few_blocks_are_the_three_sweeps() {
        let g = groups(12, 3);
        let want: Vec<Vec<u32>> = vec![
            vec![0],
            vec![3],
            vec![1],
            vec![6],
            vec![4],
            vec![2],
            vec![9],
            vec![7],
            vec![5],
            vec![10],
            vec![8],
            vec![11],
        ];
        assert_eq!(g, want);
        assert_eq!(
            groups(12, 6),
            vec![vec![0, 3, 6, 9], vec![1, 4, 7, 10], vec![2, 5, 8, 11]]
        );
        assert_eq!(groups(2, 3), vec![vec![0], vec![1]]);
    }
}
