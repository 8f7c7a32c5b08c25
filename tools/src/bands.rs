//! Band detection in one axial concentration profile.
//!
//! Method (all lengths in small-particle diameters):
//! 1. Smoothing: each slice's small-particle fraction is replaced by the mean over a centred
//!    window `smoothing` long (empty slices, NaN, are skipped; the window wraps round the
//!    ends of periodic runs and is cut at the caps of capped runs).
//! 2. Reference: the mean small fraction of the profile's non-empty slices. Comparing with
//!    the profile's own mean, not with 1/2, matters: equal numbers of particles with big
//!    diameter b = 1.3 give a mixed small *volume* fraction near 0.3.
//! 3. Runs: each slice is assigned to the species whose side of the reference its smoothed
//!    value is on; runs of equal assignment are candidate bands. For periodic runs the
//!    first and last runs join across the wrap.
//! 4. Pruning: a run is a band if it is at least `min_width` long and stands out from its
//!    neighbours: its mean smoothed fraction differs from that of each neighbouring run by
//!    at least `threshold`. (Means, not extremes: in a mixed bed the extremes of long runs
//!    of noise grow with their length, their means do not.) The weakest run that fails (least summed departure from the reference)
//!    is absorbed into its neighbours, which then form one run, and this repeats until
//!    every run passes. Capped runs keep their end bands (marked `at_end`) under the same
//!    rule, with their one neighbour; an end run that fails joins it. Mixed profiles,
//!    whose runs differ only by noise, are absorbed down to a single run.
//! 5. A profile that ends as a single run has no bands (it is uniform, or mixed).
//!
//! Band properties: centre (middle of its extent, wrapped), width, purity (mean unsmoothed
//! fraction of the band's own species over its slices) and contrast (the difference of
//! means to its neighbours that step 4 tested).

use serde::Serialize;

use crate::error::{Result, invalid_param};
use crate::scene::{AxialGrid, Species};

/// Parameters of band detection, lengths in small-particle diameters.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct BandParams {
    /// Length of the smoothing window.
    pub smoothing: f64,
    /// Least difference in smoothed small fraction between a band and its neighbours.
    pub threshold: f64,
    /// Least band width.
    pub min_width: f64,
}

impl Default for BandParams {
    fn default() -> Self {
        BandParams {
            smoothing: 3.0,
            threshold: 0.2,
            min_width: 3.0,
        }
    }
}

impl BandParams {
    pub fn validate(&self) -> Result<()> {
        if !(self.smoothing.is_finite() && self.smoothing >= 0.0) {
            return Err(invalid_param("smoothing", "must be a length >= 0"));
        }
        if !(self.threshold.is_finite() && (0.0..1.0).contains(&self.threshold)) {
            return Err(invalid_param("threshold", "must be in [0, 1)"));
        }
        if !(self.min_width.is_finite() && self.min_width >= 0.0) {
            return Err(invalid_param("min_width", "must be a length >= 0"));
        }
        Ok(())
    }
}

/// One band: a run of consecutive slices dominated by one species.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Band {
    pub species: Species,
    /// First slice of the band; for periodic runs the band may wrap past the last slice.
    pub first_slice: usize,
    /// Number of slices.
    pub slices: usize,
    /// Axial position of the band's middle.
    pub centre: f64,
    /// Axial extent.
    pub width: f64,
    /// Mean fraction of the band's own species (1 = pure).
    pub purity: f64,
    /// Smallest difference of mean smoothed small fraction to a neighbouring band.
    pub contrast: f64,
    /// The band touches an end cap (capped runs only).
    pub at_end: bool,
}

impl Band {
    /// Whether two bands share at least one slice, in a grid of `n` slices.
    pub fn overlaps(&self, other: &Band, n: usize) -> bool {
        let (a0, a1) = (self.first_slice, self.first_slice + self.slices);
        let (b0, b1) = (other.first_slice, other.first_slice + other.slices);
        // Intervals on a ring: compare against the other interval and its images.
        [-(n as i64), 0, n as i64].iter().any(|&shift| {
            let (c0, c1) = (b0 as i64 + shift, b1 as i64 + shift);
            (a0 as i64) < c1 && c0 < a1 as i64
        })
    }

    /// Whether slice `i` belongs to the band.
    pub fn contains_slice(&self, i: usize, n: usize) -> bool {
        (i + n - self.first_slice % n) % n < self.slices
    }
}

#[derive(Clone, Copy, Debug)]
struct Run {
    positive: bool,
    start: usize,
    len: usize,
    strength: f64,
    /// Sum and count of the smoothed departures of the run's non-empty slices.
    sum: f64,
    filled: usize,
}

/// Mean of the finite values of `c` (None if there are none).
pub fn profile_mean(c: &[f64]) -> Option<f64> {
    let (s, n) = c
        .iter()
        .filter(|v| v.is_finite())
        .fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
    (n > 0).then(|| s / n as f64)
}

/// The profile smoothed by a centred box of `half` slices on each side, skipping NaN.
pub fn smooth(c: &[f64], half: usize, periodic: bool) -> Vec<f64> {
    let n = c.len() as i64;
    let h = half as i64;
    (0..n)
        .map(|i| {
            let (mut s, mut k) = (0.0, 0usize);
            for j in i - h..=i + h {
                let idx = if periodic {
                    j.rem_euclid(n)
                } else if (0..n).contains(&j) {
                    j
                } else {
                    continue;
                };
                let v = c[idx as usize];
                if v.is_finite() {
                    s += v;
                    k += 1;
                }
            }
            if k > 0 { s / k as f64 } else { f64::NAN }
        })
        .collect()
}

/// The bands of one profile (small-particle fraction per slice, NaN for empty slices),
/// ordered by first slice.
pub fn detect_bands(c: &[f64], grid: &AxialGrid, params: &BandParams) -> Result<Vec<Band>> {
    grid.check(c)?;
    params.validate()?;
    let n = c.len();
    let Some(reference) = profile_mean(c) else {
        return Ok(Vec::new());
    };
    let w = grid.slice_width;
    let half = (params.smoothing / (2.0 * w)).round() as usize;
    let half = half.min(n / 2);
    let dev: Vec<f64> = smooth(c, half, grid.periodic)
        .iter()
        .map(|s| s - reference)
        .collect();

    let Some(sides) = assign_sides(&dev, grid.periodic) else {
        return Ok(Vec::new());
    };
    let mut runs = runs_of(&sides, &dev, grid.periodic);
    let min_slices = params.min_width / w - 1e-9;
    let periodic = grid.periodic;
    let valid = |runs: &[Run], k: usize| {
        runs[k].len as f64 >= min_slices && contrast(runs, k, periodic) >= params.threshold - 1e-12
    };
    while runs.len() > 1 {
        let weakest = (0..runs.len())
            .filter(|&k| !valid(&runs, k))
            .min_by(|&a, &b| runs[a].strength.total_cmp(&runs[b].strength));
        match weakest {
            Some(k) => absorb(&mut runs, k, n, grid.periodic),
            None => break,
        }
    }
    if runs.len() <= 1 {
        return Ok(Vec::new());
    }
    let mut bands: Vec<Band> = runs
        .iter()
        .enumerate()
        .map(|(idx, r)| {
            let species = if r.positive {
                Species::Small
            } else {
                Species::Big
            };
            let (mut s, mut k) = (0.0, 0usize);
            for j in 0..r.len {
                let v = c[(r.start + j) % n];
                if v.is_finite() {
                    s += if r.positive { v } else { 1.0 - v };
                    k += 1;
                }
            }
            Band {
                species,
                first_slice: r.start,
                slices: r.len,
                centre: grid.position(r.start as f64 + r.len as f64 / 2.0),
                width: r.len as f64 * w,
                purity: if k > 0 { s / k as f64 } else { f64::NAN },
                contrast: contrast(&runs, idx, periodic),
                at_end: !grid.periodic && (r.start == 0 || r.start + r.len == n),
            }
        })
        .collect();
    bands.sort_by_key(|b| b.first_slice);
    Ok(bands)
}

/// Side of the reference for every slice (true = small); slices exactly on it or empty
/// take the side of the nearest decided slice before them (after them at a cap). None if
/// no slice is decided.
fn assign_sides(dev: &[f64], periodic: bool) -> Option<Vec<bool>> {
    let n = dev.len();
    let decided = |d: f64| (d.is_finite() && d != 0.0).then_some(d > 0.0);
    let first = (0..n).find_map(|i| decided(dev[i]))?;
    let mut current = if periodic {
        (0..n).rev().find_map(|i| decided(dev[i])).unwrap_or(first)
    } else {
        first
    };
    Some(
        dev.iter()
            .map(|&d| {
                if let Some(s) = decided(d) {
                    current = s;
                }
                current
            })
            .collect(),
    )
}

impl Run {
    fn mean(&self) -> f64 {
        if self.filled > 0 {
            self.sum / self.filled as f64
        } else {
            0.0
        }
    }
}

/// Smallest difference between run `k`'s mean and its neighbours' means.
fn contrast(runs: &[Run], k: usize, periodic: bool) -> f64 {
    let m = runs.len();
    let neighbours = if periodic {
        [Some((k + m - 1) % m), Some((k + 1) % m)]
    } else {
        [k.checked_sub(1), (k + 1 < m).then_some(k + 1)]
    };
    neighbours
        .iter()
        .flatten()
        .map(|&j| (runs[k].mean() - runs[j].mean()).abs())
        .fold(f64::INFINITY, f64::min)
}

fn runs_of(sides: &[bool], dev: &[f64], periodic: bool) -> Vec<Run> {
    let mut runs: Vec<Run> = Vec::new();
    for (i, (&s, &d)) in sides.iter().zip(dev).enumerate() {
        let filled = usize::from(d.is_finite());
        // Empty slices count as no departure.
        let d = if d.is_finite() { d } else { 0.0 };
        match runs.last_mut() {
            Some(r) if r.positive == s => {
                r.len += 1;
                r.strength += d.abs();
                r.sum += d;
                r.filled += filled;
            }
            _ => runs.push(Run {
                positive: s,
                start: i,
                len: 1,
                strength: d.abs(),
                sum: d,
                filled,
            }),
        }
    }
    if periodic && runs.len() > 1 && runs[0].positive == runs[runs.len() - 1].positive {
        let last = runs.pop().expect("more than one run");
        let first = &mut runs[0];
        first.start = last.start;
        first.len += last.len;
        first.strength += last.strength;
        first.sum += last.sum;
        first.filled += last.filled;
    }
    runs
}

/// Removes run `k` by joining it and its neighbours into one run of the neighbours' side.
fn absorb(runs: &mut Vec<Run>, k: usize, n: usize, periodic: bool) {
    let m = runs.len();
    if m == 2 && periodic {
        // Two runs on a ring: flipping one leaves a uniform ring.
        let keep = runs[1 - k];
        *runs = vec![Run {
            start: 0,
            len: n,
            ..keep
        }];
        return;
    }
    if !periodic && (k == 0 || k == m - 1) {
        let nb = if k == 0 { 1 } else { m - 2 };
        let r = runs[k];
        let other = &mut runs[nb];
        other.start = other.start.min(r.start);
        other.len += r.len;
        other.sum += r.sum;
        other.filled += r.filled;
        runs.remove(k);
        return;
    }
    // Bring the neighbour before `k` to the front so the three runs are 0, 1, 2.
    let shift = (k + m - 1) % m;
    runs.rotate_left(shift);
    let (a, b, c) = (runs[0], runs[1], runs[2]);
    runs[0] = Run {
        positive: a.positive,
        start: a.start,
        len: a.len + b.len + c.len,
        strength: a.strength + c.strength,
        // The joined run's mean is over all its slices, the absorbed ones included.
        sum: a.sum + b.sum + c.sum,
        filled: a.filled + b.filled + c.filled,
    };
    runs.drain(1..3);
    if !periodic {
        runs.sort_by_key(|r| r.start);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A profile of `n` slices with small bands (fraction `hi`) over [a, b) slice ranges,
    /// big elsewhere (fraction `lo`).
    fn profile(n: usize, small: &[(usize, usize)], hi: f64, lo: f64) -> Vec<f64> {
        (0..n)
            .map(|i| {
                if small.iter().any(|&(a, b)| i >= a && i < b) {
                    hi
                } else {
                    lo
                }
            })
            .collect()
    }

    fn grid(n: usize, periodic: bool) -> AxialGrid {
        AxialGrid::new(-64.0, 128.0 / n as f64, n, periodic).unwrap()
    }

    #[test]
    fn eight_periodic_bands() {
        let n = 320;
        let c = profile(
            n,
            &[(20, 60), (100, 140), (180, 220), (260, 300)],
            0.95,
            0.05,
        );
        let b = detect_bands(&c, &grid(n, true), &BandParams::default()).unwrap();
        assert_eq!(b.len(), 8);
        let small: Vec<&Band> = b.iter().filter(|b| b.species == Species::Small).collect();
        assert_eq!(small.len(), 4);
        // Slice width 0.4: the band [20, 60) is centred at -64 + 40 * 0.4 = -48.
        assert!((small[0].centre + 48.0).abs() < 0.41, "{}", small[0].centre);
        assert!((small[0].width - 16.0).abs() < 0.81);
        assert!((small[0].purity - 0.95).abs() < 1e-9);
        assert!(b.iter().all(|b| !b.at_end));
    }

    #[test]
    fn periodic_band_wraps_across_the_ends() {
        let n = 200;
        // Small at both ends joins into one band across the wrap; two bands in all.
        let c = profile(n, &[(0, 30), (170, 200)], 0.9, 0.1);
        let b = detect_bands(&c, &grid(n, true), &BandParams::default()).unwrap();
        assert_eq!(b.len(), 2);
        let s = b.iter().find(|b| b.species == Species::Small).unwrap();
        // Band edges lie where the smoothed profile crosses the profile mean (0.34 here),
        // one slice outside the step on each side with a 5-slice smoothing window.
        assert_eq!(s.slices, 62);
        assert_eq!(s.first_slice, 169);
        // Centre at the wrap point, y = -64 (= +64).
        let d = grid(n, true).displacement(s.centre, -64.0);
        assert!(d.abs() < 1.0, "centre {}", s.centre);
        // The same profile in a capped cylinder has three bands, two of them at the ends.
        let b = detect_bands(&c, &grid(n, false), &BandParams::default()).unwrap();
        assert_eq!(b.len(), 3);
        assert!(b[0].at_end && b[2].at_end && !b[1].at_end);
    }

    #[test]
    fn capped_pattern_with_odd_band_count() {
        let n = 280;
        // B S B S B S B: seven bands, big at both ends.
        let c = profile(n, &[(40, 80), (120, 160), (200, 240)], 0.9, 0.05);
        let b = detect_bands(&c, &grid(n, false), &BandParams::default()).unwrap();
        assert_eq!(b.len(), 7);
        assert_eq!(b[0].species, Species::Big);
        assert_eq!(b[6].species, Species::Big);
        assert!(b[0].at_end && b[6].at_end);
    }

    #[test]
    fn narrow_or_weak_runs_are_absorbed() {
        let n = 320;
        // Capped: small [0, 100) with a 2-slice (0.8 long) big blip at 80, big [100, 200),
        // then a region modulated only weakly around the profile mean m = 0.474:
        // m + 0.03 over [200, 260), m - 0.09 over [260, 320). Those two differ by 0.12 only,
        // so the weaker (smaller summed departure) of them is absorbed first, leaving one
        // big band [100, 320).
        let m = 0.474;
        let mut c = profile(n, &[(0, 100)], 0.9, 0.1);
        c[80] = 0.1;
        c[81] = 0.1;
        for (i, v) in c.iter_mut().enumerate().skip(200) {
            *v = if i < 260 { m + 0.03 } else { m - 0.09 };
        }
        assert!((profile_mean(&c).unwrap() - m).abs() < 1e-9);
        let g = grid(n, false);
        let raw = BandParams {
            smoothing: 0.0,
            threshold: 0.0,
            min_width: 0.0,
        };
        assert_eq!(detect_bands(&c, &g, &raw).unwrap().len(), 6);
        let p = BandParams {
            smoothing: 0.0,
            ..BandParams::default()
        };
        let b = detect_bands(&c, &g, &p).unwrap();
        assert_eq!(b.len(), 2, "{b:?}");
        assert_eq!((b[0].first_slice, b[0].slices), (0, 100));
        assert_eq!((b[1].first_slice, b[1].slices), (100, 220));
        // Means of the departures from 0.474: small (98 x 0.426 + 2 x -0.374) / 100 = 0.41,
        // big (100 x -0.374 + 60 x 0.03 + 60 x -0.09) / 220 = -0.1864.
        assert!((b[0].contrast - 0.5964).abs() < 1e-3, "{}", b[0].contrast);
    }

    #[test]
    fn partial_segregation_is_still_banded() {
        // Small band at 0.6 in big regions at 0.2: far from pure, but clearly banded.
        let n = 320;
        let c = profile(n, &[(40, 120), (200, 280)], 0.6, 0.2);
        let b = detect_bands(&c, &grid(n, true), &BandParams::default()).unwrap();
        assert_eq!(b.len(), 4);
    }

    #[test]
    fn mixed_profile_has_no_bands() {
        let n = 320;
        // Small fluctuations around a mean of 0.3.
        let c: Vec<f64> = (0..n)
            .map(|i| 0.3 + 0.05 * ((i as f64) * 0.7).sin())
            .collect();
        let b = detect_bands(&c, &grid(n, true), &BandParams::default()).unwrap();
        assert!(b.is_empty());
        let b = detect_bands(&vec![f64::NAN; n], &grid(n, true), &BandParams::default()).unwrap();
        assert!(b.is_empty());
    }

    #[test]
    fn noisy_mixed_beds_have_no_bands() {
        // Slice-to-slice noise of a mixed bed of run A's size: about 36 particles per unit
        // slice, small volume fraction 0.31 with standard deviation 0.08.
        let n = 128;
        let g = AxialGrid::new(-64.0, 1.0, n, true).unwrap();
        let mut rng = model::Rng::new(42);
        for _ in 0..500 {
            let c: Vec<f64> = (0..n)
                .map(|_| 0.31 + 0.08 * 3f64.sqrt() * rng.symmetric())
                .collect();
            let b = detect_bands(&c, &g, &BandParams::default()).unwrap();
            assert!(b.is_empty(), "{b:?}");
        }
    }

    #[test]
    fn empty_slices_do_not_split_bands() {
        let n = 320;
        let mut c = profile(n, &[(40, 120)], 0.9, 0.1);
        for v in c.iter_mut().skip(60).take(5) {
            *v = f64::NAN;
        }
        let b = detect_bands(&c, &grid(n, true), &BandParams::default()).unwrap();
        assert_eq!(b.len(), 2);
    }

    #[test]
    fn overlap_on_a_ring() {
        let n = 100;
        let band = |first, slices| Band {
            species: Species::Small,
            first_slice: first,
            slices,
            centre: 0.0,
            width: 0.0,
            purity: 1.0,
            contrast: 1.0,
            at_end: false,
        };
        assert!(band(90, 20).overlaps(&band(5, 3), n));
        assert!(!band(90, 10).overlaps(&band(0, 5), n));
        assert!(band(90, 20).contains_slice(9, n));
        assert!(!band(90, 20).contains_slice(10, n));
    }

    #[test]
    fn rejects_wrong_length_and_bad_params() {
        let g = grid(10, true);
        assert!(detect_bands(&[0.5; 9], &g, &BandParams::default()).is_err());
        let p = BandParams {
            threshold: 1.5,
            ..BandParams::default()
        };
        assert!(detect_bands(&[0.5; 10], &g, &p).is_err());
    }
}
