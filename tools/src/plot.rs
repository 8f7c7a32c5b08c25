//! Axes for the PNG plots: "nice" tick positions, a frame with labelled ticks, and a small
//! scatter/line chart used by the surface profile. Text uses the embedded bitmap font.

use crate::raster::{GLYPH, Raster, Rgb};

pub const INK: Rgb = [20, 20, 20];
pub const PAPER: Rgb = [255, 255, 255];

/// Tick positions covering [min, max] at a step of 1, 2 or 5 times a power of ten, about
/// `target` of them.
pub fn nice_ticks(min: f64, max: f64, target: usize) -> Vec<f64> {
    if !(min.is_finite() && max.is_finite()) || max <= min {
        return Vec::new();
    }
    let step = nice_step((max - min) / target.max(1) as f64);
    let first = (min / step).ceil() as i64;
    let last = (max / step).floor() as i64;
    (first..=last).map(|k| k as f64 * step).collect()
}

fn nice_step(raw: f64) -> f64 {
    let mag = 10f64.powf(raw.log10().floor());
    let f = raw / mag;
    let nice = if f < 1.5 {
        1.0
    } else if f < 3.0 {
        2.0
    } else if f < 7.0 {
        5.0
    } else {
        10.0
    };
    nice * mag
}

/// Ticks of an axis whose coordinate is `log10` of the value: positions (in log10 units)
/// and whether each is labelled. Spans of a decade or more get a labelled tick per decade
/// (every 2nd or 5th when there are many) and unlabelled ones at 2..9 times it; shorter
/// spans get labelled ticks at 1, 2 and 5 times a power of ten, or at every integer
/// multiple if those are too few.
pub fn log_ticks(min: f64, max: f64, target: usize) -> Vec<(f64, bool)> {
    if !(min.is_finite() && max.is_finite()) || max <= min {
        return Vec::new();
    }
    let (lo, hi) = (min.floor() as i64, max.ceil() as i64);
    let inside = |t: f64| t >= min - 1e-9 && t <= max + 1e-9;
    let at = |mantissas: &[u32]| -> Vec<f64> {
        (lo..=hi)
            .flat_map(|k| {
                mantissas
                    .iter()
                    .map(move |&m| k as f64 + f64::from(m).log10())
            })
            .filter(|&t| inside(t))
            .collect()
    };
    let decades = at(&[1]);
    if decades.len() >= 2 {
        let every: usize = [1, 2, 5, 10, 20, 50]
            .into_iter()
            .find(|&e| decades.len().div_ceil(e) <= target.max(2))
            .unwrap_or(100);
        let mut ticks: Vec<(f64, bool)> = decades
            .iter()
            .map(|&t| (t, (t.round() as i64).rem_euclid(every as i64) == 0))
            .collect();
        if every == 1 {
            ticks.extend(
                at(&[2, 3, 4, 5, 6, 7, 8, 9])
                    .into_iter()
                    .map(|t| (t, false)),
            );
        }
        return ticks;
    }
    let coarse = at(&[1, 2, 5]);
    let chosen = if coarse.len() >= 2 {
        coarse
    } else {
        at(&[1, 2, 3, 4, 5, 6, 7, 8, 9])
    };
    chosen.into_iter().map(|t| (t, true)).collect()
}

/// The label of the value `10^t` at a log tick: a plain number from 0.001 to 1000,
/// otherwise `m e k` (e.g. `2e-5`).
pub fn power_label(t: f64) -> String {
    let mut k = t.floor() as i32;
    let mut m = 10f64.powf(t - f64::from(k)).round() as i64;
    if m >= 10 {
        m = 1;
        k += 1;
    }
    match k {
        0..=3 => format!("{}", m * 10i64.pow(k as u32)),
        -3..=-1 => format!("{:.*}", (-k) as usize, m as f64 * 10f64.powi(k)),
        _ => format!("{m}e{k}"),
    }
}

/// A tick label with as many decimals as the tick spacing needs.
pub fn tick_label(v: f64, ticks: &[f64]) -> String {
    let step = if ticks.len() >= 2 {
        (ticks[1] - ticks[0]).abs()
    } else {
        1.0
    };
    let decimals = if step >= 1.0 {
        0
    } else {
        (-step.log10()).ceil() as usize
    };
    let s = format!("{:.*}", decimals, v);
    // Avoid "-0".
    if s.trim_start_matches('-')
        .chars()
        .all(|c| c == '0' || c == '.')
    {
        s.trim_start_matches('-').to_string()
    } else {
        s
    }
}

/// The pixel rectangle of a plot and the data ranges it shows.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlotArea {
    pub x0: i64,
    pub y0: i64,
    pub width: i64,
    pub height: i64,
    pub x_range: (f64, f64),
    pub y_range: (f64, f64),
}

impl PlotArea {
    /// Horizontal pixel coordinate (continuous) of data value `x`.
    pub fn px(&self, x: f64) -> f64 {
        let (a, b) = self.x_range;
        self.x0 as f64 + (x - a) / (b - a) * self.width as f64
    }

    /// Vertical pixel coordinate (continuous) of data value `y`; larger y is higher.
    pub fn py(&self, y: f64) -> f64 {
        let (a, b) = self.y_range;
        (self.y0 + self.height) as f64 - (y - a) / (b - a) * self.height as f64
    }
}

/// Margins around a plot area that leave room for tick labels and axis titles at scale 1.
pub const MARGIN_LEFT: i64 = 64;
pub const MARGIN_RIGHT: i64 = 16;
pub const MARGIN_TOP: i64 = 24;
pub const MARGIN_BOTTOM: i64 = 44;

/// How an axis maps values to its coordinate.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Scale {
    #[default]
    Linear,
    /// The coordinate is `log10` of the value (callers pass log10 values); ticks are labelled
    /// with the values.
    Log10,
}

/// Ticks of an axis over `range`: (position, label if any).
fn axis_ticks(scale: Scale, range: (f64, f64), target: usize) -> Vec<(f64, Option<String>)> {
    match scale {
        Scale::Linear => {
            let t = nice_ticks(range.0, range.1, target);
            t.iter().map(|&v| (v, Some(tick_label(v, &t)))).collect()
        }
        Scale::Log10 => log_ticks(range.0, range.1, target)
            .into_iter()
            .map(|(v, labelled)| (v, labelled.then(|| power_label(v))))
            .collect(),
    }
}

/// Draws the frame of `area`, ticks on the left and bottom with labels, and the two axis
/// titles.
pub fn draw_axes(img: &mut Raster, area: &PlotArea, x_title: &str, y_title: &str) {
    draw_scaled_axes(img, area, x_title, y_title, (Scale::Linear, Scale::Linear));
}

/// [`draw_axes`] with the scale of each axis (x, y); unlabelled log ticks are shorter.
pub fn draw_scaled_axes(
    img: &mut Raster,
    area: &PlotArea,
    x_title: &str,
    y_title: &str,
    scales: (Scale, Scale),
) {
    img.stroke_rect(
        area.x0 - 1,
        area.y0 - 1,
        area.width + 2,
        area.height + 2,
        INK,
    );
    let xt = axis_ticks(scales.0, area.x_range, (area.width / 90).max(2) as usize);
    for (t, label) in &xt {
        let x = area.px(*t).round() as i64;
        let yb = area.y0 + area.height;
        let len = if label.is_some() { 4 } else { 2 };
        img.line(x, yb, x, yb + len, INK);
        if let Some(label) = label {
            let w = Raster::text_width(label, 1);
            img.text(x - w / 2, yb + 7, label, 1, INK);
        }
    }
    let yt = axis_ticks(scales.1, area.y_range, (area.height / 50).max(2) as usize);
    for (t, label) in &yt {
        let y = area.py(*t).round() as i64;
        let len = if label.is_some() { 5 } else { 3 };
        img.line(area.x0 - len, y, area.x0 - 1, y, INK);
        if let Some(label) = label {
            let w = Raster::text_width(label, 1);
            img.text(area.x0 - 8 - w, y - GLYPH as i64 / 2, label, 1, INK);
        }
    }
    let w = Raster::text_width(x_title, 1);
    img.text(
        area.x0 + area.width / 2 - w / 2,
        area.y0 + area.height + 24,
        x_title,
        1,
        INK,
    );
    let h = Raster::text_width(y_title, 1);
    img.text_vertical(4, area.y0 + area.height / 2 - h / 2, y_title, 1, INK);
}

/// One data series of a chart: points joined by lines, each drawn as a disc.
#[derive(Clone, Debug)]
pub struct Series {
    pub label: String,
    pub color: Rgb,
    /// Disc radius in pixels; 0 draws the line only.
    pub marker_radius: f64,
    pub points: Vec<(f64, f64)>,
}

/// A straight line drawn across a chart, y = intercept + slope * x over [x_from, x_to].
#[derive(Clone, Debug)]
pub struct FitLine {
    pub color: Rgb,
    pub slope: f64,
    pub intercept: f64,
    pub x_from: f64,
    pub x_to: f64,
}

/// Size, titles and optional fixed x range of a chart.
#[derive(Clone, Debug)]
pub struct ChartSpec<'a> {
    pub width: usize,
    pub height: usize,
    pub title: &'a str,
    pub x_title: &'a str,
    pub y_title: &'a str,
    /// Shown x range; None takes it from the data.
    pub x_range: Option<(f64, f64)>,
    /// Scales of the x and y axes; on a [`Scale::Log10`] axis the points, ranges and fit
    /// lines are given as log10 of the values.
    pub scales: (Scale, Scale),
}

/// A chart of several series with axes, a legend in the top-left corner and a title.
/// The y range is taken from the data with 5% padding.
pub fn chart(spec: &ChartSpec, series: &[Series], lines: &[FitLine]) -> Raster {
    let (width, height) = (spec.width, spec.height);
    let mut img = Raster::new(width, height, PAPER);
    let finite = |v: f64| v.is_finite();
    let pts = || {
        series
            .iter()
            .flat_map(|s| s.points.iter())
            .filter(|p| finite(p.0) && finite(p.1))
    };
    let (mut xa, mut xb) = spec.x_range.unwrap_or_else(|| {
        pts().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p.0), b.max(p.0))
        })
    });
    let (mut ya, mut yb) = pts().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
        (a.min(p.1), b.max(p.1))
    });
    if !(xa.is_finite() && xb.is_finite()) || xb <= xa {
        (xa, xb) = (0.0, 1.0);
    }
    if !(ya.is_finite() && yb.is_finite()) || yb <= ya {
        let mid = if ya.is_finite() { ya } else { 0.0 };
        (ya, yb) = (mid - 1.0, mid + 1.0);
    }
    let pad_y = 0.05 * (yb - ya);
    let area = PlotArea {
        x0: MARGIN_LEFT,
        y0: MARGIN_TOP,
        width: width as i64 - MARGIN_LEFT - MARGIN_RIGHT,
        height: height as i64 - MARGIN_TOP - MARGIN_BOTTOM,
        x_range: (xa, xb),
        y_range: (ya - pad_y, yb + pad_y),
    };
    for l in lines {
        let n = 200;
        let mut prev: Option<(i64, i64)> = None;
        for k in 0..=n {
            let x = l.x_from + (l.x_to - l.x_from) * k as f64 / n as f64;
            let p = (
                area.px(x).round() as i64,
                area.py(l.intercept + l.slope * x).round() as i64,
            );
            if let Some(q) = prev {
                // Dashed: every other segment.
                if (k / 6) % 2 == 0 {
                    img.line(q.0, q.1, p.0, p.1, l.color);
                }
            }
            prev = Some(p);
        }
    }
    for s in series {
        let mut prev: Option<(i64, i64)> = None;
        for &(x, y) in &s.points {
            if !(finite(x) && finite(y)) {
                prev = None;
                continue;
            }
            let p = (area.px(x).round() as i64, area.py(y).round() as i64);
            if let Some(q) = prev {
                img.line(q.0, q.1, p.0, p.1, s.color);
            }
            if s.marker_radius > 0.0 {
                img.disc(area.px(x), area.py(y), s.marker_radius, s.color);
            }
            prev = Some(p);
        }
    }
    // Clear the margins that lines may have crossed, then draw the axes on top.
    img.fill_rect(0, 0, width as i64, area.y0 - 1, PAPER);
    img.fill_rect(
        0,
        area.y0 + area.height + 1,
        width as i64,
        height as i64,
        PAPER,
    );
    img.fill_rect(0, 0, area.x0 - 1, height as i64, PAPER);
    img.fill_rect(
        area.x0 + area.width + 1,
        0,
        width as i64,
        height as i64,
        PAPER,
    );
    draw_scaled_axes(&mut img, &area, spec.x_title, spec.y_title, spec.scales);
    img.text(area.x0, 6, spec.title, 1, INK);
    for (k, s) in series.iter().enumerate() {
        let y = area.y0 + 8 + k as i64 * 14;
        img.fill_rect(area.x0 + 8, y, 16, 8, s.color);
        img.text(area.x0 + 30, y, &s.label, 1, INK);
    }
    img
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_round_and_inside() {
        let t = nice_ticks(0.0, 4300.0, 8);
        assert_eq!(t.first(), Some(&0.0));
        assert!(t.iter().all(|&v| (0.0..=4300.0).contains(&v)));
        assert_eq!(t[1] - t[0], 500.0);
        let t = nice_ticks(-64.0, 64.0, 5);
        assert_eq!(t, vec![-60.0, -40.0, -20.0, 0.0, 20.0, 40.0, 60.0]);
    }

    #[test]
    fn labels_use_needed_decimals() {
        let t = [0.0, 0.5, 1.0];
        assert_eq!(tick_label(0.5, &t), "0.5");
        assert_eq!(tick_label(-0.0, &t), "0.0");
        assert_eq!(tick_label(20.0, &[0.0, 20.0]), "20");
    }

    #[test]
    fn log_ticks_label_decades_and_mark_the_multiples_between() {
        // 0.001 .. 3: decades 1e-3 .. 1 labelled, 2..9 times each unlabelled.
        let t = log_ticks(-3.0, 3f64.log10(), 6);
        let labelled: Vec<String> = t.iter().filter(|x| x.1).map(|x| power_label(x.0)).collect();
        assert_eq!(labelled, ["0.001", "0.01", "0.1", "1"]);
        let minor = t.iter().filter(|x| !x.1).count();
        assert_eq!(minor, 3 * 8 + 2, "2..9 in three decades, then 2 and 3");
        // Many decades: every other one labelled.
        let t = log_ticks(-12.0, 0.0, 8);
        assert!(t.iter().all(|x| x.1 == (x.0.round() as i64 % 2 == 0)));
        assert_eq!(power_label(-12.0), "1e-12");
        // Less than a decade: 1, 2 and 5 times powers of ten.
        let t: Vec<String> = log_ticks(0.2, 1.5, 6)
            .iter()
            .map(|x| power_label(x.0))
            .collect();
        assert_eq!(t, ["2", "5", "10", "20"]);
        // Too narrow for 1-2-5: every integer multiple.
        let t: Vec<String> = log_ticks(2f64.log10(), 4.5f64.log10(), 6)
            .iter()
            .map(|x| power_label(x.0))
            .collect();
        assert_eq!(t, ["2", "3", "4"]);
        assert!(log_ticks(1.0, 1.0, 5).is_empty());
        assert_eq!(power_label(4f64.log10() + 5.0), "4e5");
        assert_eq!(power_label(0.999_999_999_9), "10");
    }

    #[test]
    fn plot_area_maps_ends_to_edges() {
        let a = PlotArea {
            x0: 10,
            y0: 5,
            width: 100,
            height: 50,
            x_range: (0.0, 10.0),
            y_range: (-1.0, 1.0),
        };
        assert_eq!(a.px(0.0), 10.0);
        assert_eq!(a.px(10.0), 110.0);
        assert_eq!(a.py(-1.0), 55.0);
        assert_eq!(a.py(1.0), 5.0);
    }
}
