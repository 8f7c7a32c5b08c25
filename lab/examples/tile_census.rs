//! Census of cluster-pair tiles on a settled bed: how many pair evaluations a tile kernel
//! (clusters of M particles, every pair of a listed cluster pair evaluated in lanes, as in
//! GROMACS' CPU kernels) would do per touching pair, for clusters of 4 and 8 cut from columns
//! of several widths, with lists at the contact range and at the contact range plus the skin.
//! docs/decisions/0010-cluster-pair-tiles-rejected.md has the numbers and the verdict.
//!
//! cargo run --release -p granrot-lab --example tile_census -- A 3000
//! (preset, settling steps; O(N²) pair counts, meant for A)
#![allow(clippy::needless_range_loop)] // geometry on [f64; 3] by axis index reads plainer

use model::presets;

fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let arg = |k: usize, d: &str| a.get(k).cloned().unwrap_or_else(|| d.to_string());
    let cfg = presets::find(&arg(0, "A")).expect("preset").config;
    let s = model::settle::<f64>(&cfg, arg(1, "3000").parse().unwrap()).expect("settle");
    let pos = &s.checkpoint.positions;
    let d = &s.diameters;
    let n = pos.len();
    let cf = 2f64.powf(1.0 / 6.0);
    let dmax = d.iter().cloned().fold(0.0, f64::max);
    let skin = cfg.skin;
    // Touching and listed pairs, every pair once (no periodic wrap here or below).
    let mut touch = 0usize;
    let mut listed = 0usize;
    for i in 0..n {
        for j in i + 1..n {
            let r = [
                pos[i][0] - pos[j][0],
                pos[i][1] - pos[j][1],
                pos[i][2] - pos[j][2],
            ];
            let r2 = r[0] * r[0] + r[1] * r[1] + r[2] * r[2];
            let dij = 0.5 * (d[i] + d[j]);
            if r2 < (cf * dij).powi(2) {
                touch += 1;
            }
            if r2 < (cf * dij + skin).powi(2) {
                listed += 1;
            }
        }
    }
    println!(
        "{} N {n}: touching {:.2}/particle, listed {:.2}/particle (skin {skin})",
        cfg.name,
        touch as f64 / n as f64,
        listed as f64 / n as f64
    );
    for &m in &[4usize, 8] {
        for &w in &[1.0f64, 1.25, 1.5, 2.0, 2.5, 3.0] {
            for &margin in &[0.0, skin] {
                // Columns in x-z of width w, sorted along y, cut into clusters of m.
                let mut cols: std::collections::BTreeMap<(i64, i64), Vec<usize>> =
                    Default::default();
                for i in 0..n {
                    cols.entry((
                        (pos[i][0] / w).floor() as i64,
                        (pos[i][2] / w).floor() as i64,
                    ))
                    .or_default()
                    .push(i);
                }
                let mut clusters: Vec<Vec<usize>> = Vec::new();
                for (_, mut v) in cols {
                    v.sort_by(|&p, &q| pos[p][1].total_cmp(&pos[q][1]));
                    for c in v.chunks(m) {
                        clusters.push(c.to_vec());
                    }
                }
                let bb: Vec<([f64; 3], [f64; 3])> = clusters
                    .iter()
                    .map(|c| {
                        let mut lo = [f64::MAX; 3];
                        let mut hi = [f64::MIN; 3];
                        for &i in c {
                            for k in 0..3 {
                                lo[k] = lo[k].min(pos[i][k]);
                                hi[k] = hi[k].max(pos[i][k]);
                            }
                        }
                        (lo, hi)
                    })
                    .collect();
                let reach = cf * dmax + margin;
                let mut tiles = 0usize;
                for a in 0..clusters.len() {
                    for b in a..clusters.len() {
                        let mut g2 = 0.0;
                        for k in 0..3 {
                            let g = (bb[b].0[k] - bb[a].1[k])
                                .max(bb[a].0[k] - bb[b].1[k])
                                .max(0.0);
                            g2 += g * g;
                        }
                        if g2 < reach * reach {
                            tiles += 1;
                        }
                    }
                }
                let evals = tiles * m * m;
                // One particle against a cluster in m lanes (i in cluster a, clusters b >= a).
                let mut rows = 0usize;
                for (a, ca) in clusters.iter().enumerate() {
                    for &i in ca {
                        for b in a..clusters.len() {
                            let mut g2 = 0.0;
                            for k in 0..3 {
                                let g = (bb[b].0[k] - pos[i][k])
                                    .max(pos[i][k] - bb[b].1[k])
                                    .max(0.0);
                                g2 += g * g;
                            }
                            if g2 < reach * reach {
                                rows += 1;
                            }
                        }
                    }
                }
                println!(
                    "M {m} column {w:.2} margin {margin}: {} clusters ({:.2} full), {tiles} tiles, {:.1} lane-pairs/particle, touching fraction {:.3}; particle x cluster: {:.1} lane-pairs/particle, fraction {:.3}",
                    clusters.len(),
                    n as f64 / (clusters.len() * m) as f64,
                    evals as f64 / n as f64,
                    touch as f64 / evals as f64,
                    (rows * m) as f64 / n as f64,
                    touch as f64 / (rows * m) as f64
                );
            }
        }
    }
}
