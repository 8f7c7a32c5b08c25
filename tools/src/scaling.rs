//! Cost against particle count: reads the JSON rows of `granrot-sim bench --json`, fits the
//! time per step as `t = c N` (through the origin, per thread count) and draws both the time
//! per step and the cost per particle-step against N. Linear cost shows as a straight line
//! through the origin in the first chart and a flat line in the second.

use crate::chart::{self, Axis, Format, Legend, Marker, Plot, Series};
use crate::error::{Result, ToolsError};
use crate::raster::Rgb;
use serde::Deserialize;

/// One timing row, as `granrot-sim bench --json` writes it (fields not needed are ignored).
#[derive(Clone, Debug, Deserialize)]
pub struct BenchRow {
    pub scene: String,
    pub particles: usize,
    pub threads: usize,
    pub ns_per_particle_step: f64,
    #[serde(default)]
    pub rebuilds_per_1000_steps: f64,
    #[serde(default)]
    pub engine_bytes_per_particle: f64,
    #[serde(default)]
    pub peak_rss_bytes_per_particle: f64,
}

impl BenchRow {
    /// Wall time of one step of the whole scene, in milliseconds.
    pub fn ms_per_step(&self) -> f64 {
        1e-6 * self.ns_per_particle_step * self.particles as f64
    }
}

/// Rows from the text of one or more `bench --json` outputs (each a JSON array).
pub fn parse(text: &str, source: &str) -> Result<Vec<BenchRow>> {
    let rows: Vec<BenchRow> = serde_json::from_str(text).map_err(|e| {
        ToolsError::InvalidInput(format!(
            "{source}: not the JSON of `granrot-sim bench --json` ({e})"
        ))
    })?;
    for r in &rows {
        if r.particles == 0 || !(r.ns_per_particle_step.is_finite() && r.ns_per_particle_step > 0.0)
        {
            return Err(ToolsError::InvalidInput(format!(
                "{source}: scene {} has {} particles and {} ns per particle-step",
                r.scene, r.particles, r.ns_per_particle_step
            )));
        }
    }
    Ok(rows)
}

/// The fit `ms_per_step = slope N` for one thread count, with its worst relative residual.
#[derive(Clone, Debug, PartialEq)]
pub struct Fit {
    pub threads: usize,
    /// Milliseconds per step per particle (= ns per particle-step / 1e6).
    pub slope: f64,
    /// Largest |measured / fitted - 1| over the rows.
    pub worst_relative_residual: f64,
    pub rows: usize,
}

/// Least-squares fits through the origin, one per thread count (ascending). Unweighted, so
/// the largest scenes set the slope: the asymptotic cost per particle-step, against which
/// the smaller scenes' residuals show how far from linear the cost is.
pub fn fits(rows: &[BenchRow]) -> Vec<Fit> {
    let mut threads: Vec<usize> = rows.iter().map(|r| r.threads).collect();
    threads.sort_unstable();
    threads.dedup();
    threads
        .into_iter()
        .map(|t| {
            let sel: Vec<&BenchRow> = rows.iter().filter(|r| r.threads == t).collect();
            // Minimise Σ (t_k - c N_k)²  =>  c = Σ N t / Σ N².
            let (mut a, mut b) = (0.0, 0.0);
            for r in &sel {
                let n = r.particles as f64;
                a += n * r.ms_per_step();
                b += n * n;
            }
            let slope = a / b;
            let worst = sel
                .iter()
                .map(|r| (r.ms_per_step() / (slope * r.particles as f64) - 1.0).abs())
                .fold(0.0, f64::max);
            Fit {
                threads: t,
                slope,
                worst_relative_residual: worst,
                rows: sel.len(),
            }
        })
        .collect()
}

const COLORS: [Rgb; 4] = [[40, 90, 200], [200, 50, 40], [30, 150, 70], [120, 60, 160]];

fn by_threads(rows: &[BenchRow], fits: &[Fit], y: impl Fn(&BenchRow) -> f64) -> Vec<Series> {
    fits.iter()
        .enumerate()
        .map(|(k, f)| {
            let mut pts: Vec<(f64, f64)> = rows
                .iter()
                .filter(|r| r.threads == f.threads)
                .map(|r| (r.particles as f64 / 1000.0, y(r)))
                .collect();
            pts.sort_by(|a, b| a.0.total_cmp(&b.0));
            let label = format!(
                "{} thread{}",
                f.threads,
                if f.threads == 1 { "" } else { "s" }
            );
            Series::points(label, COLORS[k % COLORS.len()], Marker::Circle, 5).with(pts)
        })
        .collect()
}

/// Pixels of each of the two panels.
const PANEL: (u32, u32) = (600, 440);

/// The largest worst relative residual at which a fit through the origin is drawn: past it
/// the cost is not linear in N and a line would misstate the data.
pub const FIT_DRAWN_BELOW: f64 = 0.1;

/// Two charts side by side in `format`: time per step against N, and ns per particle-step
/// against N. The line t = c N through the origin is drawn (dashed, in the legend as such)
/// only for the thread counts whose worst residual is under [`FIT_DRAWN_BELOW`]; the others'
/// points are joined, so that a cost growing faster than N shows as it is. Both y axes start
/// at zero, so one scene (one point) still gives a readable chart.
pub fn chart(rows: &[BenchRow], title: &str, format: Format) -> crate::Result<Vec<u8>> {
    let f = fits(rows);
    let nmax = rows.iter().map(|r| r.particles).max().unwrap_or(1) as f64 / 1000.0;
    let x = Axis::linear("particles N (thousands)").range(0.0, nmax * 1.1);
    let mut left = by_threads(rows, &f, BenchRow::ms_per_step);
    for (k, fit) in f.iter().enumerate() {
        if fit.rows < 2 || fit.worst_relative_residual >= FIT_DRAWN_BELOW {
            left[k] = left[k].clone().joined(1);
            continue;
        }
        left.push(
            Series::line(
                format!("fit t = {:.0} ns x N", fit.slope * 1e6),
                COLORS[k % COLORS.len()],
                2,
            )
            .dashed()
            .with(vec![
                (0.0, 0.0),
                (nmax * 1.1, fit.slope * 1000.0 * nmax * 1.1),
            ]),
        );
    }
    let panels = [
        Plot {
            title: title.to_string(),
            x: x.clone(),
            y: Axis::linear("wall time per step (ms)").from_zero(),
            series: left,
            headroom: 0.25,
            ..Plot::default()
        },
        Plot {
            title: "cost per particle-step".into(),
            x,
            y: Axis::linear("ns per particle-step").from_zero(),
            series: by_threads(rows, &f, |r| r.ns_per_particle_step)
                .into_iter()
                .map(|s| s.joined(1))
                .collect(),
            legend: Legend::LowerRight,
            ..Plot::default()
        },
    ];
    chart::draw(format, (2 * PANEL.0, PANEL.1), |root| {
        for (area, p) in root.split_evenly((1, 2)).iter().zip(&panels) {
            chart::draw_plot(area, p)?;
        }
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(n: usize, threads: usize, ns: f64) -> BenchRow {
        BenchRow {
            scene: format!("n{n}"),
            particles: n,
            threads,
            ns_per_particle_step: ns,
            rebuilds_per_1000_steps: 0.0,
            engine_bytes_per_particle: 0.0,
            peak_rss_bytes_per_particle: 0.0,
        }
    }

    #[test]
    fn linear_cost_fits_exactly_and_a_quadratic_one_does_not() {
        let lin = vec![
            row(1000, 1, 300.0),
            row(10_000, 1, 300.0),
            row(100_000, 1, 300.0),
        ];
        let f = fits(&lin);
        assert_eq!(f.len(), 1);
        assert!((f[0].slope - 300e-6).abs() < 1e-12);
        assert!(f[0].worst_relative_residual < 1e-12);
        // Cost per particle-step growing with N (time per step ~ N²) leaves large residuals.
        let quad = vec![
            row(1000, 1, 30.0),
            row(10_000, 1, 300.0),
            row(100_000, 1, 3000.0),
        ];
        assert!(fits(&quad)[0].worst_relative_residual > 0.5);
    }

    #[test]
    fn bad_json_and_empty_scenes_are_refused() {
        assert!(parse("{", "x.json").is_err());
        assert!(
            parse(
                r#"[{"scene":"A","particles":0,"threads":1,"ns_per_particle_step":3}]"#,
                "x"
            )
            .is_err()
        );
        let ok = parse(
            r#"[{"scene":"A","particles":10,"threads":2,"ns_per_particle_step":3,"extra":1}]"#,
            "x",
        )
        .unwrap();
        assert_eq!(ok[0].threads, 2);
        assert!((ok[0].ms_per_step() - 3e-5).abs() < 1e-15);
    }

    #[test]
    fn chart_has_both_panels() {
        let rows = vec![
            row(4664, 1, 300.0),
            row(62_244, 1, 320.0),
            row(4664, 2, 170.0),
        ];
        let png = chart(&rows, "t", Format::Png).unwrap();
        assert_eq!(
            u32::from_be_bytes(png[16..20].try_into().unwrap()),
            2 * PANEL.0
        );
    }
}
