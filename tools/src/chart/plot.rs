//! The x-y chart most figures are ([`Plot`]: line and marker series, fitted lines, notes at
//! data points, error bars, shaded bands, linear or log axes with labels and units), the
//! axes builder the other figures share, markers and legends.

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, VPos};

use super::ticks::{Coords, Ticked, log_ticks, nice_ticks, power_label, tick_label};
use super::{Backend, Canvas, INK, LABEL_SIZE, PAPER, TICK_SIZE, color, text, text_at, title};
use crate::error::Result;
use crate::raster::Rgb;

/// How an axis maps values to its coordinate.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Scale {
    #[default]
    Linear,
    /// Logarithmic: the values are drawn at `log10` of them, ticks labelled with the values.
    Log10,
}

/// One axis of a [`Plot`].
#[derive(Clone, Debug, Default)]
pub struct Axis {
    /// The title, with its unit.
    pub label: String,
    pub scale: Scale,
    /// Shown range (in values, not their logarithm); None takes it from the data.
    pub range: Option<(f64, f64)>,
    /// Stretch the data range to include zero (linear axes only).
    pub from_zero: bool,
    /// Named positions: category k sits at k, labelled with its name (a linear axis over
    /// -0.5 .. n - 0.5 unless a range is given).
    pub categories: Vec<String>,
}

impl Axis {
    pub fn linear(label: impl Into<String>) -> Axis {
        Axis {
            label: label.into(),
            ..Axis::default()
        }
    }
    pub fn log(label: impl Into<String>) -> Axis {
        Axis {
            label: label.into(),
            scale: Scale::Log10,
            ..Axis::default()
        }
    }
    pub fn range(mut self, a: f64, b: f64) -> Axis {
        self.range = Some((a, b));
        self
    }
    pub fn categories(label: impl Into<String>, names: Vec<String>) -> Axis {
        let n = names.len().max(1) as f64;
        Axis {
            label: label.into(),
            range: Some((-0.5, n - 0.5)),
            categories: names,
            ..Axis::default()
        }
    }
    pub fn from_zero(mut self) -> Axis {
        self.from_zero = true;
        self
    }
    fn coord(&self, v: f64) -> f64 {
        match self.scale {
            Scale::Linear => v,
            Scale::Log10 if v > 0.0 => v.log10(),
            Scale::Log10 => f64::NAN,
        }
    }
}

/// The shape of a series' markers.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Marker {
    Circle,
    Square,
    Triangle,
    Diamond,
    /// A diagonal cross.
    Cross,
    /// An upright cross.
    Plus,
}

/// One data series: points joined by a line, marked, or both.
#[derive(Clone, Debug)]
pub struct Series {
    /// Legend entry; empty: none.
    pub label: String,
    pub color: Rgb,
    /// Line width in pixels; 0 draws no line.
    pub line: u32,
    pub dashed: bool,
    /// Marker shape and radius in pixels.
    pub marker: Option<(Marker, u32)>,
    /// Points in values; non-finite points break the line.
    pub points: Vec<(f64, f64)>,
}

impl Series {
    /// Markers only.
    pub fn points(label: impl Into<String>, color: Rgb, marker: Marker, radius: u32) -> Series {
        Series {
            label: label.into(),
            color,
            line: 0,
            dashed: false,
            marker: Some((marker, radius)),
            points: Vec::new(),
        }
    }
    /// A line only.
    pub fn line(label: impl Into<String>, color: Rgb, width: u32) -> Series {
        Series {
            label: label.into(),
            color,
            line: width,
            dashed: false,
            marker: None,
            points: Vec::new(),
        }
    }
    pub fn with(mut self, points: Vec<(f64, f64)>) -> Series {
        self.points = points;
        self
    }
    pub fn joined(mut self, width: u32) -> Series {
        self.line = width;
        self
    }
    pub fn dashed(mut self) -> Series {
        self.dashed = true;
        self
    }
}

/// Text at a data point, offset by pixels (right and down).
#[derive(Clone, Debug)]
pub struct Note {
    pub at: (f64, f64),
    pub offset: (i32, i32),
    pub text: String,
    pub color: Rgb,
    pub size: f64,
}

impl Note {
    pub fn new(at: (f64, f64), offset: (i32, i32), text: impl Into<String>) -> Note {
        Note {
            at,
            offset,
            text: text.into(),
            color: [60, 60, 60],
            size: TICK_SIZE,
        }
    }
}

/// A vertical bar from `lo` to `hi` at `x`, with caps.
#[derive(Clone, Copy, Debug)]
pub struct Bar {
    pub x: f64,
    pub lo: f64,
    pub hi: f64,
    pub color: Rgb,
}

/// A horizontal band shaded across the plot between two y values.
#[derive(Clone, Copy, Debug)]
pub struct Band {
    pub lo: f64,
    pub hi: f64,
    pub color: Rgb,
}

/// Where the legend goes inside the plot.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Legend {
    #[default]
    UpperLeft,
    UpperRight,
    LowerLeft,
    LowerRight,
    None,
}

/// An x-y chart: axes with titles, ticks and units, series, notes, bars, bands and a legend.
#[derive(Clone, Debug, Default)]
pub struct Plot {
    pub title: String,
    pub x: Axis,
    pub y: Axis,
    pub series: Vec<Series>,
    pub notes: Vec<Note>,
    pub bars: Vec<Bar>,
    pub bands: Vec<Band>,
    pub legend: Legend,
    /// Share of the y range added above the data (room for the legend).
    pub headroom: f64,
}

/// The shown range of an axis (in its coordinate) from the data coordinates `vs`: the
/// given range, else the data's with 5% padding (a single value gets a range around it
/// that stays on its side of zero).
fn axis_range(axis: &Axis, vs: &[f64], headroom: f64) -> (f64, f64) {
    if let Some((a, b)) = axis.range {
        let (a, b) = (axis.coord(a), axis.coord(b));
        if a.is_finite() && b.is_finite() && b > a {
            return (a, b);
        }
    }
    let (mut a, mut b) = vs
        .iter()
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    if axis.from_zero && axis.scale == Scale::Linear && a.is_finite() {
        a = a.min(0.0);
        b = b.max(0.0);
    }
    if !(a.is_finite() && b.is_finite()) {
        return (0.0, 1.0);
    }
    if b <= a {
        match axis.scale {
            Scale::Log10 => return (a - 0.5, a + 0.5 + headroom),
            Scale::Linear if a == 0.0 => return (-1.0, 1.0 + 2.0 * headroom),
            Scale::Linear => {
                // A positive value keeps a positive axis (and a negative a negative one).
                let (lo, hi) = if a > 0.0 {
                    (0.0, 1.5 * a)
                } else {
                    (1.5 * a, 0.0)
                };
                return (lo, hi + headroom * (hi - lo));
            }
        }
    }
    let pad = 0.05 * (b - a);
    let lo = if axis.from_zero && a == 0.0 {
        0.0
    } else {
        a - pad
    };
    (lo, b + pad + headroom * (b - a))
}

fn ticks_of(axis: &Axis, range: (f64, f64), target: usize) -> (Vec<f64>, Vec<f64>) {
    if !axis.categories.is_empty() {
        return (
            (0..axis.categories.len()).map(|k| k as f64).collect(),
            Vec::new(),
        );
    }
    match axis.scale {
        Scale::Linear => (nice_ticks(range.0, range.1, target), Vec::new()),
        Scale::Log10 => log_ticks(range.0, range.1, target),
    }
}

fn label_of(axis: &Axis, v: f64, ticks: &[f64]) -> String {
    if !axis.categories.is_empty() {
        let k = v.round().max(0.0) as usize;
        return axis.categories.get(k).cloned().unwrap_or_default();
    }
    match axis.scale {
        Scale::Linear => tick_label(v, ticks),
        Scale::Log10 => power_label(v),
    }
}

/// Draws a marker of `shape` and radius `r` pixels centred at the pixel `p`.
pub fn draw_marker(area: &Canvas, p: (i32, i32), shape: Marker, r: u32, c: Rgb) -> Result<()> {
    let style = color(c).filled();
    let ri = r as i32;
    let stroke = color(c).stroke_width((r / 2).max(2));
    match shape {
        Marker::Circle => area.draw(&Circle::new(p, r, style))?,
        Marker::Square => area.draw(&Rectangle::new(
            [(p.0 - ri, p.1 - ri), (p.0 + ri, p.1 + ri)],
            style,
        ))?,
        Marker::Triangle => area.draw(&Polygon::new(
            vec![
                (p.0, p.1 - ri - 1),
                (p.0 - ri, p.1 + ri),
                (p.0 + ri, p.1 + ri),
            ],
            style,
        ))?,
        Marker::Diamond => area.draw(&Polygon::new(
            vec![
                (p.0, p.1 - ri - 1),
                (p.0 + ri + 1, p.1),
                (p.0, p.1 + ri + 1),
                (p.0 - ri - 1, p.1),
            ],
            style,
        ))?,
        Marker::Cross => {
            area.draw(&PathElement::new(
                vec![(p.0 - ri, p.1 - ri), (p.0 + ri, p.1 + ri)],
                stroke,
            ))?;
            area.draw(&PathElement::new(
                vec![(p.0 - ri, p.1 + ri), (p.0 + ri, p.1 - ri)],
                stroke,
            ))?;
        }
        Marker::Plus => {
            area.draw(&PathElement::new(
                vec![(p.0 - ri, p.1), (p.0 + ri, p.1)],
                stroke,
            ))?;
            area.draw(&PathElement::new(
                vec![(p.0, p.1 - ri), (p.0, p.1 + ri)],
                stroke,
            ))?;
        }
    }
    Ok(())
}

/// Dash and gap of a dashed series, pixels (in its lines and in the legend).
const DASH: i32 = 12;
const GAP: i32 = 7;

/// Margins (pixels) around the plotting area of a [`Plot`]: left label area, bottom label
/// area, top and right.
pub const PLOT_LEFT: u32 = 78;
pub const PLOT_BOTTOM: u32 = 58;
pub const PLOT_TOP: u32 = 12;
pub const PLOT_RIGHT: u32 = 22;
/// Margin between a vertical axis title and the figure's edge (inside [`PLOT_LEFT`] for the
/// y axis): plotters draws the rotated title flush with its label area's outer edge, where
/// the glyphs' ascenders or descenders would be cut.
pub const TITLE_MARGIN: u32 = 5;

/// Builds the axes of a chart over `x` and `y` (coordinates: values or their log10) on
/// `area`, with ticks, titles, a grid when asked and a frame just outside the plotting area,
/// and returns the chart to draw into. `underlay` is drawn first at the plotting area's
/// top-left corner, stretched over the plotting area (pixel for pixel when it is the
/// plotting area's size).
pub fn axes<'a, 'b>(
    area: &'a Canvas<'b>,
    x: (&Axis, (f64, f64)),
    y: (&Axis, (f64, f64)),
    grid: bool,
    underlay: Option<&crate::raster::Raster>,
) -> Result<ChartContext<'a, Backend<'b>, Coords>> {
    let (w, h) = area.dim_in_pixel();
    let xt = ticks_of(x.0, x.1, ((w / 110) as usize).max(2));
    let yt = ticks_of(y.0, y.1, ((h / 60) as usize).max(2));
    let mut chart = ChartBuilder::on(area)
        .margin_top(PLOT_TOP)
        .margin_right(PLOT_RIGHT)
        // The y title is drawn rotated at the label area's left edge, its descenders
        // towards the figure's edge: a few pixels of margin keep them (the plotting area
        // still starts PLOT_LEFT from the left, as the pixel-exact layouts assume).
        .margin_left(TITLE_MARGIN)
        .x_label_area_size(PLOT_BOTTOM)
        .y_label_area_size(PLOT_LEFT - TITLE_MARGIN)
        .build_cartesian_2d(
            Ticked {
                range: x.1,
                major: xt.0.clone(),
                minor: xt.1.clone(),
            },
            Ticked {
                range: y.1,
                major: yt.0.clone(),
                minor: yt.1.clone(),
            },
        )?;
    let (xs, ys) = chart.plotting_area().get_pixel_range();
    let screen = chart.plotting_area().use_screen_coord();
    if let Some(img) = underlay {
        let footprint = ((xs.end - xs.start) as u32, (ys.end - ys.start) as u32);
        img.blit_over(&screen, (xs.start, ys.start), footprint)?;
    }
    // An axis title longer than its axis (a narrow printed chart) is set smaller, down to
    // the tick labels' size.
    let fit = |label: &str, length: i32| {
        let width = super::text::shape(label, super::text::em_of(LABEL_SIZE), false)
            .map_or(0.0, |r| r.width)
            + 6.0;
        let length = length.max(1) as f64;
        if width <= length {
            LABEL_SIZE
        } else {
            (LABEL_SIZE * length / width).max(TICK_SIZE)
        }
    };
    let x_title = fit(&x.0.label, xs.end - xs.start);
    let y_title = fit(&y.0.label, ys.end - ys.start + PLOT_TOP as i32);
    let xf = |v: &f64| label_of(x.0, *v, &xt.0);
    let yf = |v: &f64| label_of(y.0, *v, &yt.0);
    let mut mesh = chart.configure_mesh();
    mesh.x_desc(x.0.label.as_str())
        .y_desc(y.0.label.as_str())
        .x_labels(xt.0.len().max(2) * 4)
        .y_labels(yt.0.len().max(2) * 4)
        .x_label_formatter(&xf)
        .y_label_formatter(&yf)
        .label_style(text(TICK_SIZE, INK))
        .axis_desc_style(text(x_title.min(y_title), INK))
        .axis_style(color(INK).stroke_width(1))
        .bold_line_style(color([225, 225, 225]).stroke_width(1))
        .light_line_style(color([242, 242, 242]).stroke_width(1))
        .set_all_tick_mark_size(5);
    if !grid {
        mesh.disable_mesh();
    }
    mesh.draw()?;
    // A frame on all four sides, just outside the plotting area (drawn on the whole area:
    // the plotting area would clip it onto its own edge pixels).
    area.use_screen_coord().draw(&Rectangle::new(
        [(xs.start - 1, ys.start - 1), (xs.end, ys.end)],
        color(INK).stroke_width(1),
    ))?;
    Ok(chart)
}

/// Draws `plot` on `area` (its title at the top, the chart below).
pub fn draw_plot(area: &Canvas, plot: &Plot) -> Result<()> {
    let area = if plot.title.is_empty() {
        area.clone()
    } else {
        title(area, &plot.title)?
    };
    let (px, py) = (&plot.x, &plot.y);
    let mut xs: Vec<f64> = Vec::new();
    let mut ys: Vec<f64> = Vec::new();
    for s in &plot.series {
        for &(x, y) in &s.points {
            let (cx, cy) = (px.coord(x), py.coord(y));
            if cx.is_finite() && cy.is_finite() {
                xs.push(cx);
                ys.push(cy);
            }
        }
    }
    for b in &plot.bars {
        xs.push(px.coord(b.x));
        ys.extend([py.coord(b.lo), py.coord(b.hi)]);
    }
    for b in &plot.bands {
        ys.extend([py.coord(b.lo), py.coord(b.hi)]);
    }
    let xr = axis_range(px, &xs, 0.0);
    let yr = axis_range(py, &ys, plot.headroom);
    let mut chart = axes(&area, (px, xr), (py, yr), true, None)?;
    let pt = |(x, y): (f64, f64)| (px.coord(x), py.coord(y));
    let ok = |p: &(f64, f64)| p.0.is_finite() && p.1.is_finite();
    for b in &plot.bands {
        let (lo, hi) = (py.coord(b.lo), py.coord(b.hi));
        if lo.is_finite() && hi.is_finite() {
            chart.draw_series(std::iter::once(Rectangle::new(
                [(xr.0, lo.max(yr.0)), (xr.1, hi.min(yr.1))],
                color(b.color).filled(),
            )))?;
        }
    }
    for b in &plot.bars {
        let (x, lo, hi) = (px.coord(b.x), py.coord(b.lo), py.coord(b.hi));
        if x.is_finite() && lo.is_finite() && hi.is_finite() {
            chart.draw_series(std::iter::once(ErrorBar::new_vertical(
                x,
                lo,
                (lo + hi) / 2.0,
                hi,
                color(b.color).stroke_width(2),
                10,
            )))?;
        }
    }
    for s in &plot.series {
        let pts: Vec<(f64, f64)> = s.points.iter().map(|&p| pt(p)).collect();
        if s.line > 0 {
            let style = color(s.color).stroke_width(s.line);
            for run in pts.split(|p| !ok(p)).filter(|r| r.len() >= 2) {
                if s.dashed {
                    chart.draw_series(DashedLineSeries::new(
                        run.to_vec(),
                        DASH as u32,
                        GAP as u32,
                        style,
                    ))?;
                } else {
                    chart.draw_series(LineSeries::new(run.to_vec(), style))?;
                }
            }
        }
    }
    let plotting = chart.plotting_area();
    let screen = plotting.use_screen_coord();
    for s in &plot.series {
        if let Some((shape, r)) = s.marker {
            for p in s.points.iter().map(|&p| pt(p)).filter(ok) {
                draw_marker(&screen, plotting.map_coordinate(&p), shape, r, s.color)?;
            }
        }
    }
    // Notes in order, each at the first of eight spots around its point (its own offset
    // first, then mirrored below, to the left, beside and over or under the point) that
    // covers no note already placed, no marker and no error bar and stays inside the plot;
    // where none does, the first spot clear of notes only (markers and bars are thin, a
    // note over a note is unreadable); one that fits nowhere is left out.
    let (xs_px, ys_px) = plotting.get_pixel_range();
    let inside = |b: &(i32, i32, i32, i32)| {
        b.0 >= xs_px.start && b.2 <= xs_px.end && b.1 >= ys_px.start && b.3 <= ys_px.end
    };
    let hits = |a: &(i32, i32, i32, i32), o: &(i32, i32, i32, i32)| {
        a.0 < o.2 && o.0 < a.2 && a.1 < o.3 && o.1 < a.3
    };
    let mut obstacles: Vec<(i32, i32, i32, i32)> = Vec::new();
    for s in &plot.series {
        if let Some((_, r)) = s.marker {
            let r = r as i32 + 1;
            for p in s.points.iter().map(|&p| pt(p)).filter(ok) {
                let c = plotting.map_coordinate(&p);
                obstacles.push((c.0 - r, c.1 - r, c.0 + r + 1, c.1 + r + 1));
            }
        }
    }
    for b in &plot.bars {
        let (x, lo, hi) = (px.coord(b.x), py.coord(b.lo), py.coord(b.hi));
        if x.is_finite() && lo.is_finite() && hi.is_finite() {
            let top = plotting.map_coordinate(&(x, hi.min(yr.1)));
            let bottom = plotting.map_coordinate(&(x, lo.max(yr.0)));
            // The bar's caps are 10 px wide; its stem 2.
            obstacles.push((top.0 - 5, top.1 - 1, top.0 + 6, top.1 + 2));
            obstacles.push((bottom.0 - 5, bottom.1 - 1, bottom.0 + 6, bottom.1 + 2));
            obstacles.push((top.0 - 1, top.1, top.0 + 2, bottom.1));
        }
    }
    let mut placed: Vec<(i32, i32, i32, i32)> = Vec::new();
    for n in &plot.notes {
        let p = pt(n.at);
        if !ok(&p) {
            continue;
        }
        let at = plotting.map_coordinate(&p);
        let (w, h) = screen.estimate_text_size(&n.text, &text(n.size, n.color))?;
        let (w, h) = (w as i32, h as i32);
        let (dx, dy) = n.offset;
        let (ax, ay) = (dx.abs(), dy.abs());
        let candidates = [
            (dx, dy),
            (dx, -dy - h),
            (-dx - w, dy),
            (-dx - w, -dy - h),
            (ax, -h / 2),
            (-ax - w, -h / 2),
            (-w / 2, -ay - h),
            (-w / 2, ay),
        ];
        let boxes: Vec<_> = candidates
            .iter()
            .map(|&(ox, oy)| (at.0 + ox, at.1 + oy, at.0 + ox + w, at.1 + oy + h))
            .collect();
        let clear_of_notes = |b: &(i32, i32, i32, i32)| !placed.iter().any(|o| hits(b, o));
        let spot = boxes
            .iter()
            .find(|b| inside(b) && clear_of_notes(b) && !obstacles.iter().any(|o| hits(b, o)))
            .or_else(|| boxes.iter().find(|b| clear_of_notes(b)))
            .copied();
        if let Some(b) = spot {
            placed.push(b);
            screen.draw(&Text::new(
                n.text.clone(),
                (b.0, b.1),
                text(n.size, n.color),
            ))?;
        }
    }
    let entries: Vec<&Series> = plot.series.iter().filter(|s| !s.label.is_empty()).collect();
    if plot.legend != Legend::None && !entries.is_empty() {
        let (xs, ys) = plotting.get_pixel_range();
        legend(
            &screen,
            (xs.start, xs.end, ys.start, ys.end),
            plot.legend,
            &entries,
        )?;
    }
    Ok(())
}

/// A legend of `entries` at the top left of `area` (for a legend shared by panels).
pub fn legend_box(area: &Canvas, entries: &[&Series]) -> Result<()> {
    let (w, h) = area.dim_in_pixel();
    legend(area, (0, w as i32, 0, h as i32), Legend::UpperLeft, entries)
}

/// The legend box in a corner of the plotting area `(x0, x1, y0, y1)` (pixels): per series
/// its line and marker, then its label.
fn legend(
    screen: &Canvas,
    (x0, x1, y0, y1): (i32, i32, i32, i32),
    corner: Legend,
    entries: &[&Series],
) -> Result<()> {
    let style = text(TICK_SIZE, INK);
    let row = (TICK_SIZE * 1.35) as i32;
    let glyph = 30;
    let mut width = 0;
    for s in entries {
        width = width.max(screen.estimate_text_size(&s.label, &style)?.0 as i32);
    }
    let (w, h) = (glyph + 16 + width + 10, row * entries.len() as i32 + 10);
    let left = matches!(corner, Legend::UpperLeft | Legend::LowerLeft);
    let top = matches!(corner, Legend::UpperLeft | Legend::UpperRight);
    let bx = if left { x0 + 8 } else { x1 - 8 - w };
    let by = if top { y0 + 8 } else { y1 - 8 - h };
    screen.draw(&Rectangle::new(
        [(bx, by), (bx + w, by + h)],
        color(PAPER).mix(0.92).filled(),
    ))?;
    screen.draw(&Rectangle::new(
        [(bx, by), (bx + w, by + h)],
        color([170, 170, 170]).stroke_width(1),
    ))?;
    for (k, s) in entries.iter().enumerate() {
        let cy = by + 5 + row * k as i32 + row / 2;
        let gx = bx + 8;
        if s.line > 0 {
            // The line as plotted: solid, or the series' dashes (DASH on, GAP off).
            let style = color(s.color).stroke_width(s.line);
            let pieces: &[(i32, i32)] = if s.dashed {
                &[(0, DASH), (DASH + GAP, glyph)]
            } else {
                &[(0, glyph)]
            };
            for &(a, b) in pieces {
                screen.draw(&PathElement::new(vec![(gx + a, cy), (gx + b, cy)], style))?;
            }
        }
        if let Some((shape, r)) = s.marker {
            draw_marker(screen, (gx + glyph / 2, cy), shape, r, s.color)?;
        }
        if s.line == 0 && s.marker.is_none() {
            // A shaded band or bars: a filled swatch.
            screen.draw(&Rectangle::new(
                [(gx, cy - 6), (gx + glyph, cy + 6)],
                color(s.color).filled(),
            ))?;
        }
        screen.draw(&Text::new(
            s.label.clone(),
            (gx + glyph + 8, cy),
            text_at(TICK_SIZE, INK, HPos::Left, VPos::Center),
        ))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::chart::{Format, draw};
    #[test]
    fn one_point_gives_an_axis_on_its_side_of_zero() {
        let lin = Axis::linear("t");
        assert_eq!(axis_range(&lin, &[2.0], 0.0), (0.0, 3.0));
        assert_eq!(axis_range(&lin, &[-2.0], 0.0), (-3.0, 0.0));
        let (a, b) = axis_range(&Axis::log("t"), &[-1.0], 0.0);
        assert!(a < -1.0 && b > -1.0);
        assert_eq!(
            axis_range(&lin.clone().from_zero(), &[1.0, 3.0], 0.0).0,
            0.0
        );
    }

    #[test]
    fn svg_and_png_come_from_one_drawing() {
        let plot = Plot {
            title: "t".into(),
            x: Axis::linear("x (turns)"),
            y: Axis::log("y"),
            series: vec![
                Series::points("s", INK, Marker::Circle, 4).with(vec![(1.0, 1.0), (2.0, 10.0)]),
            ],
            ..Plot::default()
        };
        let svg = draw(Format::Svg, (300, 200), |r| draw_plot(r, &plot)).unwrap();
        let svg = String::from_utf8(svg).unwrap();
        assert!(
            svg.starts_with("<svg") && svg.contains("x (turns)"),
            "{svg}"
        );
        let png = draw(Format::Png, (300, 200), |r| draw_plot(r, &plot)).unwrap();
        assert_eq!(&png[1..4], b"PNG");
        assert_eq!(
            png,
            draw(Format::Png, (300, 200), |r| draw_plot(r, &plot)).unwrap()
        );
    }
}
