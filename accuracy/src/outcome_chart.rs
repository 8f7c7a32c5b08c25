//! The chart of the outcome study ([`crate::outcomes`]): for each scene and each outcome
//! defined in its reference ensemble, the deviation of a setting's ensemble mean from the
//! reference's against the setting's cost, with the band of chance drawn twice: shaded
//! across the panel, ± the reference's seed-to-seed spread; as a grey bar at each setting,
//! ± the band the rule compares with ([`crate::outcomes::band_of_chance`]; a point whose bar
//! does not reach zero changes the outcome). The control's panels are drawn the same way,
//! though the rule asks of the control only that it stays unsegregated.

use crate::outcomes::{Ensemble, Knob, OutcomeOptions, Scene, decide};
use tools::plot::{
    ChartSpec, MARGIN_BOTTOM, MARGIN_LEFT, MARGIN_RIGHT, MARGIN_TOP, PAPER, PlotArea, Scale,
    Series, chart,
};
use tools::raster::{Raster, Rgb};

const BLUE: Rgb = [40, 90, 200];
const RED: Rgb = [200, 50, 40];
const GREEN: Rgb = [30, 150, 70];
const BLACK: Rgb = [0, 0, 0];
const BAND: Rgb = [228, 228, 228];
const BAR: Rgb = [150, 150, 150];

fn series(label: &str, color: Rgb, r: f64, points: Vec<(f64, f64)>) -> Series {
    Series {
        label: label.into(),
        color,
        marker_radius: r,
        points,
    }
}

/// The plot area [`chart`] uses (same margins, x range, the y range of the points padded 5%).
fn area(w: usize, h: usize, x: (f64, f64), s: &[Series]) -> PlotArea {
    let (a, b) = s
        .iter()
        .flat_map(|s| s.points.iter())
        .filter(|p| p.0.is_finite() && p.1.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p.1), b.max(p.1))
        });
    let (a, b) = if a.is_finite() && b > a {
        (a, b)
    } else {
        let m = if a.is_finite() { a } else { 0.0 };
        (m - 1.0, m + 1.0)
    };
    let pad = 0.05 * (b - a);
    PlotArea {
        x0: MARGIN_LEFT,
        y0: MARGIN_TOP,
        width: w as i64 - MARGIN_LEFT - MARGIN_RIGHT,
        height: h as i64 - MARGIN_TOP - MARGIN_BOTTOM,
        x_range: x,
        y_range: (a - pad, b + pad),
    }
}

/// Paints `c` on the paper-coloured pixels of a rectangle (under what is drawn already).
fn underlay(img: &mut Raster, x0: i64, y0: i64, x1: i64, y1: i64, c: Rgb) {
    for y in y0.min(y1).max(0)..=y0.max(y1).min(img.height() as i64 - 1) {
        for x in x0.min(x1).max(0)..=x0.max(x1).min(img.width() as i64 - 1) {
            if img.get(x as usize, y as usize) == Some(PAPER) {
                img.put(x, y, c);
            }
        }
    }
}

/// The chart; None when no setting besides the reference has an ensemble yet.
pub fn chart_of(opts: &OutcomeOptions, ens: &[Ensemble]) -> Option<Raster> {
    let names = opts.outcome_names();
    let reference = opts.reference();
    let dec = decide(opts, ens);
    let cost_of = |e: &Ensemble| {
        dec.verdicts
            .iter()
            .find(|v| v.setting == e.setting)
            .map_or(f64::NAN, |v| v.cost)
            .log10()
    };
    let xs: Vec<f64> = ens.iter().map(cost_of).filter(|x| x.is_finite()).collect();
    if ens.iter().all(|e| e.setting == reference) || xs.is_empty() {
        return None;
    }
    let (xa, xb) = xs
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            (a.min(x), b.max(x))
        });
    let pad = 0.08 * (xb - xa).max(0.2);
    // More room on the right: the reference's label stands beside it.
    let xr = (xa - pad, xb + 2.5 * pad);
    let mut panels = Vec::new();
    let (w, h) = (430usize, 300usize);
    for &scene in &opts.scenes {
        let Some(r) = ens
            .iter()
            .find(|e| e.scene == scene && e.setting == reference)
        else {
            continue;
        };
        let of_scene: Vec<&Ensemble> = ens.iter().filter(|e| e.scene == scene).collect();
        for (j, name) in names.iter().enumerate() {
            if !r.mean[j].is_finite() {
                continue;
            }
            let sd = |x: f64| if x.is_finite() { x } else { 0.0 };
            let pt = |e: &Ensemble| (cost_of(e), e.mean[j] - r.mean[j]);
            let pooled = |e: &Ensemble| crate::outcomes::band_of_chance(r, e, j);
            let mut dts: Vec<&&Ensemble> = of_scene
                .iter()
                .filter(|e| e.setting.knob() == Knob::Dt)
                .collect();
            dts.sort_by(|a, b| a.setting.dt.total_cmp(&b.setting.dt));
            let band_ref = sd(r.spread[j]);
            // Invisible extremes so that the bars and the band fit the y range.
            let mut extremes = vec![(xr.0, band_ref), (xr.0, -band_ref)];
            for e in &of_scene {
                let (x, y) = pt(e);
                extremes.push((x, y + pooled(e)));
                extremes.push((x, y - pooled(e)));
            }
            // Headroom above the data for the legend's six rows.
            let (lo, hi) = extremes
                .iter()
                .filter(|p| p.1.is_finite())
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
                    (a.min(p.1), b.max(p.1))
                });
            if lo.is_finite() {
                let span = (hi - lo).max(1e-3);
                extremes.push((xr.0, hi + 1.1 * span));
            }
            // The bars' ends and the band's edges as points broken by NaN: they set the y
            // range and draw nothing; the series gives the bars their legend entry.
            let gaps: Vec<(f64, f64)> = extremes
                .iter()
                .flat_map(|&p| [p, (f64::NAN, f64::NAN)])
                .collect();
            let s = vec![
                series(
                    "dt sweep (f64, skin 0.4)",
                    BLUE,
                    3.5,
                    dts.iter().map(|e| pt(e)).collect(),
                ),
                series(
                    "f32 at dt 0.005",
                    RED,
                    4.5,
                    of_scene
                        .iter()
                        .filter(|e| e.setting.knob() == Knob::Arithmetic)
                        .map(|e| pt(e))
                        .collect(),
                ),
                series(
                    "other skin at dt 0.005",
                    GREEN,
                    3.0,
                    of_scene
                        .iter()
                        .filter(|e| e.setting.knob() == Knob::Skin)
                        .map(|e| pt(e))
                        .collect(),
                ),
                series("reference (smallest dt, f64)", BLACK, 5.0, vec![pt(r)]),
                series("bar: +- band of chance (the rule)", BAR, 0.0, gaps),
                series("shaded: +- reference seed spread", BAND, 0.0, vec![]),
            ];
            // An outcome that no setting moves and no seed varies (the control's band
            // counts, a censored onset) has nothing to show: the table lists it.
            if of_scene.iter().all(|e| pt(e).1 == 0.0 && pooled(e) == 0.0) {
                continue;
            }
            let title = format!(
                "{}{}: {name} (mean - ref., n = {})",
                scene.id(),
                if scene == Scene::F { " control" } else { "" },
                r.seeds.len()
            );
            let spec = ChartSpec {
                width: w,
                height: h,
                title: &title,
                x_title: "CPU core-seconds per turn (1 thread)",
                y_title: "deviation",
                x_range: Some(xr),
                scales: (Scale::Log10, Scale::Linear),
            };
            let ordered = s;
            let mut img = chart(&spec, &ordered, &[]);
            let a = area(w, h, xr, &ordered);
            let y = |v: f64| a.py(v).round() as i64;
            underlay(
                &mut img,
                a.x0 + 1,
                y(band_ref),
                a.x0 + a.width - 1,
                y(-band_ref),
                BAND,
            );
            for e in &of_scene {
                let (x, d) = pt(e);
                if !(x.is_finite() && d.is_finite()) {
                    continue;
                }
                let px = a.px(x).round() as i64;
                let b = pooled(e);
                img.line(px, y(d - b), px, y(d + b), BAR);
                img.line(px - 3, y(d - b), px + 3, y(d - b), BAR);
                img.line(px - 3, y(d + b), px + 3, y(d + b), BAR);
            }
            for e in &dts {
                let (x, d) = pt(e);
                if x.is_finite() && d.is_finite() {
                    img.text(
                        a.px(x).round() as i64 + 6,
                        y(d) + 4,
                        &format!("{}", e.setting.dt),
                        1,
                        [60, 60, 60],
                    );
                }
            }
            panels.push(img);
        }
    }
    if panels.is_empty() {
        return None;
    }
    let cols = 4usize.min(panels.len());
    let rows = panels.len().div_ceil(cols);
    let mut img = Raster::new(cols * w, rows * h, PAPER);
    for (k, p) in panels.iter().enumerate() {
        img.blit(p, ((k % cols) * w) as i64, ((k / cols) * h) as i64);
    }
    Some(img)
}
