//! Free-surface height across the cylinder, per species, and the slope of each surface.
//!
//! Method: the bed is divided into vertical columns, `bin_width` wide across the cylinder
//! (x) and `axial_cell` long along the axis (y). In every frame the surface of a column
//! is the top (z + d/2) of its highest particle, and that particle's species owns the
//! column. A species' surface height at x is the mean, over all axial cells and frames, of
//! the surface of the columns it owns in that x bin; `all` is the mean over every column,
//! whoever owns it. So a small-particle band contributes to the small curve and a
//! big-particle band to the big one, as the axially averaged heights of the paper's
//! Fig. 8. The slope of each curve is a least-squares line over the central `fit_fraction`
//! of the x range the bed occupies (the parts next to the wall bend), reported as an angle
//! from the horizontal, positive when the surface rises towards +x (the rising wall).

use serde::Serialize;

use crate::error::{Result, invalid_param};
use crate::scene::{Container, FrameView, Species};

/// Parameters of the surface profile, lengths in small-particle diameters.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ProfileParams {
    pub bin_width: f64,
    pub axial_cell: f64,
    /// Share of the bed's x extent, centred, over which slopes are fitted.
    pub fit_fraction: f64,
}

/// Most columns (x bins times axial cells) of a surface profile: 2^26, 1 GB of column tops.
pub const MAX_COLUMNS: u64 = 1 << 26;

impl Default for ProfileParams {
    fn default() -> Self {
        ProfileParams {
            bin_width: 1.0,
            axial_cell: 1.0,
            fit_fraction: 0.6,
        }
    }
}

impl ProfileParams {
    pub fn validate(&self) -> Result<()> {
        if !(self.bin_width.is_finite() && self.bin_width > 0.0) {
            return Err(invalid_param("bin_width", "must be > 0"));
        }
        if !(self.axial_cell.is_finite() && self.axial_cell > 0.0) {
            return Err(invalid_param("axial_cell", "must be > 0"));
        }
        if !(self.fit_fraction > 0.0 && self.fit_fraction <= 1.0) {
            return Err(invalid_param("fit_fraction", "must be in (0, 1]"));
        }
        Ok(())
    }

    /// The number of x bins and axial cells over `container`, once each and their product
    /// are within [`MAX_COLUMNS`]. The counts are computed in floating point and cast only
    /// once bounded (a cast saturates, and an unchecked product then wraps past
    /// `usize::MAX` into a small number that passes a plain comparison).
    pub fn grid(&self, container: &Container) -> Result<(usize, usize)> {
        self.validate()?;
        let side = |name: &'static str, extent: f64, what: &str, width: f64| {
            let n = (extent / width).ceil().max(1.0);
            schemas::limits::count(n, MAX_COLUMNS).ok_or_else(|| {
                invalid_param(
                    name,
                    format!(
                        "{} cuts the {what} of {extent} into {n:.3e} pieces, more than the {MAX_COLUMNS} columns a profile may have; use at least {:.3e}",
                        schemas::limits::num(width),
                        extent / MAX_COLUMNS as f64
                    ),
                )
            })
        };
        let nx = side("bin_width", container.diameter, "diameter", self.bin_width)?;
        let ny = side("axial_cell", container.length, "length", self.axial_cell)?;
        match nx.checked_mul(ny) {
            Some(n) if n <= MAX_COLUMNS => Ok((nx as usize, ny as usize)),
            _ => Err(invalid_param(
                "bin_width/axial_cell",
                format!(
                    "{nx} x {ny} columns is more than the {MAX_COLUMNS} a profile may have; widen --bin-width or --axial-cell"
                ),
            )),
        }
    }
}

/// A straight-line fit z = intercept + slope * x of a surface.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct SlopeFit {
    pub slope: f64,
    pub intercept: f64,
    /// atan(slope) in degrees.
    pub angle_deg: f64,
    pub x_from: f64,
    pub x_to: f64,
    pub points: usize,
}

/// Surface heights per x bin (NaN where a species owns no column).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SurfaceProfile {
    pub x: Vec<f64>,
    pub small: Vec<f64>,
    pub big: Vec<f64>,
    pub all: Vec<f64>,
    /// Number of columns (over all frames) behind each height.
    pub small_columns: Vec<u64>,
    pub big_columns: Vec<u64>,
    pub frames: usize,
    pub fit_small: Option<SlopeFit>,
    pub fit_big: Option<SlopeFit>,
    pub fit_all: Option<SlopeFit>,
}

/// Averages the surface of several frames.
#[derive(Debug)]
pub struct SurfaceAccumulator {
    container: Container,
    params: ProfileParams,
    nx: usize,
    ny: usize,
    /// Per column of the current frame: top height and owner.
    tops: Vec<(f64, Option<Species>)>,
    sums: [Vec<f64>; 3],
    counts: [Vec<u64>; 3],
    frames: usize,
}

impl SurfaceAccumulator {
    pub fn new(container: Container, params: ProfileParams) -> Result<SurfaceAccumulator> {
        let (nx, ny) = params.grid(&container)?;
        Ok(SurfaceAccumulator {
            container,
            params,
            nx,
            ny,
            tops: vec![(f64::NEG_INFINITY, None); nx * ny],
            sums: std::array::from_fn(|_| vec![0.0; nx]),
            counts: std::array::from_fn(|_| vec![0; nx]),
            frames: 0,
        })
    }

    /// Adds one frame. Particles outside the container's bounding box are ignored.
    pub fn add_frame(&mut self, frame: &FrameView) -> Result<()> {
        frame.check()?;
        let r = self.container.radius();
        let half_l = self.container.length / 2.0;
        self.tops
            .iter_mut()
            .for_each(|t| *t = (f64::NEG_INFINITY, None));
        for ((p, &d), &s) in frame
            .positions
            .iter()
            .zip(frame.diameters)
            .zip(frame.species)
        {
            let (x, y, z) = (p[0], p[1], p[2]);
            if !(x.is_finite() && y.is_finite() && z.is_finite()) {
                continue;
            }
            let ix = ((x + r) / self.params.bin_width).floor();
            let iy = ((y + half_l) / self.params.axial_cell).floor();
            if ix < 0.0 || iy < 0.0 || ix >= self.nx as f64 || iy >= self.ny as f64 {
                continue;
            }
            let k = iy as usize * self.nx + ix as usize;
            let top = z + d / 2.0;
            if top > self.tops[k].0 {
                self.tops[k] = (top, Some(s));
            }
        }
        for (k, &(top, owner)) in self.tops.iter().enumerate() {
            let Some(s) = owner else { continue };
            let ix = k % self.nx;
            let which = match s {
                Species::Small => 0,
                Species::Big => 1,
            };
            for w in [which, 2] {
                self.sums[w][ix] += top;
                self.counts[w][ix] += 1;
            }
        }
        self.frames += 1;
        Ok(())
    }

    pub fn finish(self) -> SurfaceProfile {
        let r = self.container.radius();
        let bw = self.params.bin_width;
        let x: Vec<f64> = (0..self.nx).map(|i| -r + (i as f64 + 0.5) * bw).collect();
        let mean = |w: usize| -> Vec<f64> {
            self.sums[w]
                .iter()
                .zip(&self.counts[w])
                .map(|(&s, &n)| if n > 0 { s / n as f64 } else { f64::NAN })
                .collect()
        };
        let (small, big, all) = (mean(0), mean(1), mean(2));
        // The fit range: the central share of the x extent where the bed has a surface.
        let present: Vec<usize> = (0..self.nx).filter(|&i| all[i].is_finite()).collect();
        let range = match (present.first(), present.last()) {
            (Some(&a), Some(&b)) => {
                let (xa, xb) = (x[a] - bw / 2.0, x[b] + bw / 2.0);
                let (c, h) = ((xa + xb) / 2.0, self.params.fit_fraction * (xb - xa) / 2.0);
                Some((c - h, c + h))
            }
            _ => None,
        };
        let fit = |h: &[f64]| range.and_then(|(a, b)| fit_line(&x, h, a, b));
        SurfaceProfile {
            fit_small: fit(&small),
            fit_big: fit(&big),
            fit_all: fit(&all),
            x,
            small,
            big,
            all,
            small_columns: self.counts[0].clone(),
            big_columns: self.counts[1].clone(),
            frames: self.frames,
        }
    }
}

/// Least-squares line through the finite points with x in [x_from, x_to]; None with
/// fewer than three.
pub fn fit_line(x: &[f64], z: &[f64], x_from: f64, x_to: f64) -> Option<SlopeFit> {
    let pts: Vec<(f64, f64)> = x
        .iter()
        .zip(z)
        .filter(|(x, z)| z.is_finite() && **x >= x_from && **x <= x_to)
        .map(|(&x, &z)| (x, z))
        .collect();
    if pts.len() < 3 {
        return None;
    }
    let n = pts.len() as f64;
    let mx = pts.iter().map(|p| p.0).sum::<f64>() / n;
    let mz = pts.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxz: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - mz)).sum();
    if sxx <= 0.0 {
        return None;
    }
    let slope = sxz / sxx;
    Some(SlopeFit {
        slope,
        intercept: mz - slope * mx,
        angle_deg: slope.atan().to_degrees(),
        x_from,
        x_to,
        points: pts.len(),
    })
}

impl SurfaceProfile {
    /// The curves as CSV: x, heights of small, big and all, columns behind each.
    pub fn to_csv(&self) -> String {
        use crate::output::csv_num;
        let mut s = String::from("x,small,big,all,small_columns,big_columns\n");
        for i in 0..self.x.len() {
            s.push_str(&format!(
                "{:.3},{},{},{},{},{}\n",
                self.x[i],
                csv_num(Some(self.small[i]), 4),
                csv_num(Some(self.big[i]), 4),
                csv_num(Some(self.all[i]), 4),
                self.small_columns[i],
                self.big_columns[i]
            ));
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use model::Rng;

    /// A bed of random particles below the plane z = z0 + tan(angle) x inside the circle;
    /// `owner(y)` says which species fills the top two diameters at axial position y,
    /// the rest being mixed.
    fn bed(
        c: &Container,
        angle_for: impl Fn(f64) -> f64,
        owner: impl Fn(f64) -> Species,
        seed: u64,
    ) -> (Vec<[f64; 3]>, Vec<f64>, Vec<Species>) {
        let mut rng = Rng::new(seed);
        let r = c.radius();
        let (mut pos, mut dia, mut sp) = (Vec::new(), Vec::new(), Vec::new());
        let n = (3.0 * c.diameter * c.diameter * c.length) as usize;
        for _ in 0..n {
            let x = (2.0 * rng.uniform() - 1.0) * r;
            let y = (rng.uniform() - 0.5) * c.length;
            let z = (2.0 * rng.uniform() - 1.0) * r;
            let surface = -2.0 + angle_for(y).to_radians().tan() * x;
            let top_layer = z > surface - 2.0;
            let s = if top_layer {
                owner(y)
            } else if rng.uniform() < 0.5 {
                Species::Small
            } else {
                Species::Big
            };
            let d = if s == Species::Small { 1.0 } else { 1.3 };
            if z + d / 2.0 > surface || x * x + z * z > (r - d / 2.0).powi(2) {
                continue;
            }
            pos.push([x, y, z]);
            dia.push(d);
            sp.push(s);
        }
        (pos, dia, sp)
    }

    #[test]
    fn tilted_bed_slope_is_recovered_per_species() {
        let c = Container::new(32.0, 16.0, true).unwrap();
        // Small particles on top at y < 0 with a 10 degree surface, big ones at y > 0
        // with 20 degrees.
        let angle = |y: f64| if y < 0.0 { 10.0 } else { 20.0 };
        let owner = |y: f64| {
            if y < 0.0 {
                Species::Small
            } else {
                Species::Big
            }
        };
        let mut acc = SurfaceAccumulator::new(c, ProfileParams::default()).unwrap();
        for seed in 0..3 {
            let (p, d, s) = bed(&c, angle, owner, seed);
            let f = FrameView {
                positions: &p,
                diameters: &d,
                species: &s,
            };
            acc.add_frame(&f).unwrap();
        }
        let prof = acc.finish();
        assert_eq!(prof.frames, 3);
        let small = prof.fit_small.unwrap();
        let big = prof.fit_big.unwrap();
        assert!((small.angle_deg - 10.0).abs() < 0.7, "small {small:?}");
        assert!((big.angle_deg - 20.0).abs() < 0.7, "big {big:?}");
        // The mixed surface lies between.
        let all = prof.fit_all.unwrap();
        assert!(all.angle_deg > small.angle_deg && all.angle_deg < big.angle_deg);
        // Height at x = 0 near the plane's -2 (the top particle sits a little below it).
        let mid = prof.x.iter().position(|&x| (x - 0.5).abs() < 1e-9).unwrap();
        assert!(
            prof.small[mid] < -2.0 && prof.small[mid] > -2.8,
            "{}",
            prof.small[mid]
        );
        let csv = prof.to_csv();
        assert_eq!(csv.lines().count(), 17);
    }

    #[test]
    fn fit_needs_three_points() {
        assert!(fit_line(&[0.0, 1.0], &[0.0, 1.0], -1.0, 2.0).is_none());
        let f = fit_line(&[0.0, 1.0, 2.0, 9.0], &[1.0, 2.0, 3.0, 0.0], 0.0, 2.0).unwrap();
        assert!((f.slope - 1.0).abs() < 1e-12 && (f.angle_deg - 45.0).abs() < 1e-9);
    }

    #[test]
    fn rejects_mismatched_frames() {
        let c = Container::new(8.0, 8.0, true).unwrap();
        let mut acc = SurfaceAccumulator::new(c, ProfileParams::default()).unwrap();
        let f = FrameView {
            positions: &[[0.0; 3]; 2],
            diameters: &[1.0],
            species: &[Species::Small; 2],
        };
        assert!(acc.add_frame(&f).is_err());
    }
}
