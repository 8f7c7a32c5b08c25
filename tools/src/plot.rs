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

/// Draws the frame of `area`, ticks on the left and bottom with labels, and the two axis
/// titles.
pub fn draw_axes(img: &mut Raster, area: &PlotArea, x_title: &str, y_title: &str) {
    img.stroke_rect(
        area.x0 - 1,
        area.y0 - 1,
        area.width + 2,
        area.height + 2,
        INK,
    );
    let xt = nice_ticks(
        area.x_range.0,
        area.x_range.1,
        (area.width / 90).max(2) as usize,
    );
    for &t in &xt {
        let x = area.px(t).round() as i64;
        let yb = area.y0 + area.height;
        img.line(x, yb, x, yb + 4, INK);
        let label = tick_label(t, &xt);
        let w = Raster::text_width(&label, 1);
        img.text(x - w / 2, yb + 7, &label, 1, INK);
    }
    let yt = nice_ticks(
        area.y_range.0,
        area.y_range.1,
        (area.height / 50).max(2) as usize,
    );
    for &t in &yt {
        let y = area.py(t).round() as i64;
        img.line(area.x0 - 5, y, area.x0 - 1, y, INK);
        let label = tick_label(t, &yt);
        let w = Raster::text_width(&label, 1);
        img.text(area.x0 - 8 - w, y - GLYPH as i64 / 2, &label, 1, INK);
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
    draw_axes(&mut img, &area, spec.x_title, spec.y_title);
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
