//! The paper's space-time plot: the slice concentration history as an image with time left
//! to right and axial position bottom to top, dark = pure small, light = pure big.
//!
//! Every plot has the same size whatever the run's length and the cylinder's length: the
//! history is resampled into a fixed grid of `columns` x `rows` cells. Snapshots are pushed
//! one at a time and averaged into the cell column their time falls in, so memory is
//! `columns * rows` whatever the number of snapshots. Axially each snapshot is first
//! resampled to `rows` values, weighting each slice by its overlap with the row. Columns
//! that received no snapshot (runs with fewer snapshots than columns) repeat the nearest
//! earlier column, or the nearest later one at the start.

use std::fmt::Write as _;

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, VPos};

use crate::chart::{self, Axis, Canvas, Format, INK, Marker, PLOT_BOTTOM, PLOT_LEFT, PLOT_RIGHT};
use crate::colormap::Colormap;
use crate::error::{Result, invalid_param};
use crate::raster::{Raster, Rgb};
use crate::scene::AxialGrid;

/// Default number of time columns (pixels) of a space-time plot.
pub const DEFAULT_COLUMNS: usize = 800;
/// Default number of axial rows (pixels) of a space-time plot.
pub const DEFAULT_ROWS: usize = 256;
/// Most time columns, and most axial rows, of a space-time plot: the figure around the
/// cells is drawn as a bitmap of at least that many pixels a side, and 16,384 is already
/// beyond what an image viewer shows whole.
pub const MAX_SIDE: usize = 16_384;
/// Most cells (columns x rows) of a space-time plot: 64 Mpixel, 768 MB of sums and counts.
pub const MAX_CELLS: usize = 64 << 20;

/// Shape and time range of a space-time plot.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpaceTimeConfig {
    pub columns: usize,
    pub rows: usize,
    /// First turn shown.
    pub from_turn: f64,
    /// Last turn shown.
    pub to_turn: f64,
}

impl SpaceTimeConfig {
    /// The default plot size over [from_turn, to_turn].
    pub fn new(from_turn: f64, to_turn: f64) -> SpaceTimeConfig {
        SpaceTimeConfig {
            columns: DEFAULT_COLUMNS,
            rows: DEFAULT_ROWS,
            from_turn,
            to_turn,
        }
    }

    /// The number of cells, `columns x rows`, once both sides and their product are
    /// within bounds (checked before anything is allocated; the product is computed with
    /// checked arithmetic, as an unchecked one wraps past `usize::MAX` into a small number).
    pub fn cells(&self) -> Result<usize> {
        for (name, n) in [("columns", self.columns), ("rows", self.rows)] {
            if n == 0 {
                return Err(invalid_param(name, "must be at least 1"));
            }
            if n > MAX_SIDE {
                return Err(invalid_param(
                    name,
                    format!("{n} is more than the {MAX_SIDE} a space-time plot may have"),
                ));
            }
        }
        match self.columns.checked_mul(self.rows) {
            Some(n) if n <= MAX_CELLS => Ok(n),
            _ => Err(invalid_param(
                "columns/rows",
                format!(
                    "{} x {} cells is more than the {MAX_CELLS} (64 Mpixel) a space-time plot may have",
                    self.columns, self.rows
                ),
            )),
        }
    }

    fn validate(&self) -> Result<()> {
        self.cells()?;
        if !(self.from_turn.is_finite() && self.to_turn.is_finite())
            || self.to_turn <= self.from_turn
        {
            return Err(invalid_param(
                "from/to",
                format!(
                    "time range [{}, {}] turns is empty",
                    self.from_turn, self.to_turn
                ),
            ));
        }
        Ok(())
    }
}

/// Streams slice snapshots into the fixed grid of a space-time plot.
#[derive(Debug)]
pub struct SpaceTimeAccumulator {
    config: SpaceTimeConfig,
    grid: AxialGrid,
    /// For each output row, the slices overlapping it and the overlap length.
    weights: Vec<Vec<(usize, f64)>>,
    row_values: Vec<f64>,
    /// Sum and count of row values per cell, indexed `col * rows + row`.
    sums: Vec<f64>,
    counts: Vec<u32>,
    pushed: u64,
    used: u64,
}

impl SpaceTimeAccumulator {
    pub fn new(config: SpaceTimeConfig, grid: AxialGrid) -> Result<SpaceTimeAccumulator> {
        config.validate()?;
        let rows = config.rows;
        let row_h = grid.length() / rows as f64;
        let w = grid.slice_width;
        let weights = (0..rows)
            .map(|r| {
                let (a, b) = (r as f64 * row_h, (r + 1) as f64 * row_h);
                let first = ((a / w).floor() as usize).min(grid.n_slices - 1);
                let last = ((b / w).ceil() as usize).min(grid.n_slices);
                (first..last)
                    .filter_map(|i| {
                        let (sa, sb) = (i as f64 * w, (i + 1) as f64 * w);
                        let overlap = sb.min(b) - sa.max(a);
                        (overlap > 1e-12 * w).then_some((i, overlap))
                    })
                    .collect()
            })
            .collect();
        Ok(SpaceTimeAccumulator {
            config,
            grid,
            weights,
            row_values: vec![0.0; rows],
            sums: vec![0.0; config.cells()?],
            counts: vec![0; config.cells()?],
            pushed: 0,
            used: 0,
        })
    }

    /// Adds one snapshot taken at `turn`; snapshots outside the plot's time range are
    /// counted but not shown.
    pub fn push(&mut self, turn: f64, fractions: &[f64]) -> Result<()> {
        self.grid.check(fractions)?;
        self.pushed += 1;
        let c = &self.config;
        if !(turn >= c.from_turn && turn <= c.to_turn) {
            return Ok(());
        }
        let span = c.to_turn - c.from_turn;
        let col = (((turn - c.from_turn) / span * c.columns as f64) as usize).min(c.columns - 1);
        for (r, ws) in self.weights.iter().enumerate() {
            let (mut s, mut n) = (0.0, 0.0);
            for &(i, w) in ws {
                let v = fractions[i];
                if v.is_finite() {
                    s += w * v;
                    n += w;
                }
            }
            self.row_values[r] = if n > 0.0 { s / n } else { f64::NAN };
        }
        let base = col * c.rows;
        for (r, &v) in self.row_values.iter().enumerate() {
            if v.is_finite() {
                self.sums[base + r] += v;
                self.counts[base + r] += 1;
            }
        }
        self.used += 1;
        Ok(())
    }

    /// The averaged plot matrix.
    pub fn finish(self) -> SpaceTimeMatrix {
        let SpaceTimeConfig { columns, rows, .. } = self.config;
        let mut values = vec![f64::NAN; columns * rows];
        let mut filled = vec![false; columns];
        for col in 0..columns {
            for row in 0..rows {
                let k = col * rows + row;
                if self.counts[k] > 0 {
                    values[row * columns + col] = self.sums[k] / self.counts[k] as f64;
                    filled[col] = true;
                }
            }
        }
        // Sample-and-hold over columns no snapshot fell into.
        let source: Vec<Option<usize>> = {
            let mut last = None;
            let mut src = vec![None; columns];
            for col in 0..columns {
                if filled[col] {
                    last = Some(col);
                }
                src[col] = last;
            }
            let first = filled.iter().position(|&f| f);
            for s in src.iter_mut() {
                if s.is_none() {
                    *s = first;
                }
            }
            src
        };
        for col in 0..columns {
            if let Some(s) = source[col].filter(|&s| s != col) {
                for row in 0..rows {
                    values[row * columns + col] = values[row * columns + s];
                }
            }
        }
        SpaceTimeMatrix {
            columns,
            rows,
            from_turn: self.config.from_turn,
            to_turn: self.config.to_turn,
            y_min: self.grid.y_min,
            length: self.grid.length(),
            snapshots_pushed: self.pushed,
            snapshots_used: self.used,
            values,
        }
    }
}

/// A resampled space-time history: small-particle fraction per (time column, axial row).
#[derive(Clone, Debug, PartialEq)]
pub struct SpaceTimeMatrix {
    pub columns: usize,
    pub rows: usize,
    pub from_turn: f64,
    pub to_turn: f64,
    pub y_min: f64,
    pub length: f64,
    /// Snapshots offered and snapshots inside the time range.
    pub snapshots_pushed: u64,
    pub snapshots_used: u64,
    /// Row-major, row 0 = lowest axial position; NaN where there is no data.
    values: Vec<f64>,
}

/// How a space-time matrix is drawn.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SpaceTimeStyle {
    pub colormap: Colormap,
    /// Axes in turns and small-grain diameters, a numeric colour bar and the title; false:
    /// the bare cell image, one pixel per cell.
    pub axes: bool,
    /// The title, e.g. "run A: small-grain fraction, turns 0-60".
    pub title: String,
}

/// An event marked on a space-time plot: a marker at (turn, position), or a bar over the
/// plot from `turn` to `end_turn` when there is no position (a drift).
#[derive(Clone, Debug, PartialEq)]
pub struct Mark {
    pub turn: f64,
    pub end_turn: Option<f64>,
    pub position: Option<f64>,
    pub marker: Marker,
    pub color: Rgb,
}

/// Marks and their legend (label, marker; None for a bar, colour).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Marks {
    pub legend: Vec<(String, Option<Marker>, Rgb)>,
    pub marks: Vec<Mark>,
}

/// Pixels right of the plot holding the colour bar and its ticks and label.
const BAR_AREA: u32 = 110;
const BAR_WIDTH: i32 = 18;
/// Height of the legend row of marks.
const MARK_ROW: u32 = 30;
/// Radius of an event marker, pixels.
const MARK_RADIUS: u32 = 7;

impl SpaceTimeMatrix {
    /// Small fraction of cell (col, row), row 0 lowest.
    pub fn value(&self, col: usize, row: usize) -> f64 {
        self.values[row * self.columns + col]
    }

    /// Turn at the centre of column `col`.
    pub fn column_turn(&self, col: usize) -> f64 {
        self.from_turn + (col as f64 + 0.5) / self.columns as f64 * (self.to_turn - self.from_turn)
    }

    /// Axial position at the centre of row `row`.
    pub fn row_position(&self, row: usize) -> f64 {
        self.y_min + (row as f64 + 0.5) / self.rows as f64 * self.length
    }

    /// The matrix as CSV: a header with the column times in turns, then one line per axial
    /// row from the lowest position up, its position first; empty fields where no data.
    pub fn to_csv(&self) -> String {
        let mut s = String::with_capacity(self.columns * self.rows * 7);
        s.push_str("y\\turn");
        for col in 0..self.columns {
            let _ = write!(s, ",{:.3}", self.column_turn(col));
        }
        s.push('\n');
        for row in 0..self.rows {
            let _ = write!(s, "{:.4}", self.row_position(row));
            for col in 0..self.columns {
                let v = self.value(col, row);
                if v.is_finite() {
                    let _ = write!(s, ",{v:.4}");
                } else {
                    s.push(',');
                }
            }
            s.push('\n');
        }
        s
    }

    /// The cells as an image, one pixel per cell, the lowest axial row at the bottom.
    pub fn image(&self, colormap: Colormap) -> Raster {
        let mut img = Raster::new(self.columns, self.rows, [255, 255, 255]);
        for row in 0..self.rows {
            let py = (self.rows - 1 - row) as i64;
            for col in 0..self.columns {
                img.put(col as i64, py, colormap.color(self.value(col, row)));
            }
        }
        img
    }

    /// Size in pixels of the drawn plot.
    pub fn figure_size(&self, style: &SpaceTimeStyle, marks: &Marks) -> (u32, u32) {
        let (w, h) = (self.columns as u32, self.rows as u32);
        if !style.axes {
            return (w, h);
        }
        let legend = if marks.legend.is_empty() { 0 } else { MARK_ROW };
        (
            PLOT_LEFT + w + PLOT_RIGHT + BAR_AREA,
            chart::title_height() + legend + chart::PLOT_TOP + h + PLOT_BOTTOM,
        )
    }

    /// Draws the plot in `format`: the cells pixel for pixel, with axes (time in turns,
    /// axial position in small-grain diameters), a colour bar of the small-grain fraction
    /// 0-1, the title and the marks when `style.axes`; the bare cells otherwise.
    pub fn draw(&self, format: Format, style: &SpaceTimeStyle, marks: &Marks) -> Result<Vec<u8>> {
        let size = self.figure_size(style, marks);
        let img = self.image(style.colormap);
        chart::draw(format, size, |root| {
            if !style.axes {
                return img.blit_over(root, (0, 0), root.dim_in_pixel());
            }
            self.draw_axes(root, style, marks, &img)
        })
    }

    fn draw_axes(
        &self,
        root: &Canvas,
        style: &SpaceTimeStyle,
        marks: &Marks,
        img: &Raster,
    ) -> Result<()> {
        let mut area = chart::title(root, &style.title)?;
        if !marks.legend.is_empty() {
            let (row, rest) = area.split_vertically(MARK_ROW);
            legend_row(&row, &marks.legend)?;
            area = rest;
        }
        // The plot takes what the canvas leaves (the cells, pixel for pixel, in the screen
        // layout; stretched over it in a printed one).
        let (aw, ah) = area.dim_in_pixel();
        let cols = aw.saturating_sub(PLOT_LEFT + PLOT_RIGHT + BAR_AREA).max(1);
        let rows = ah.saturating_sub(chart::PLOT_TOP + PLOT_BOTTOM).max(1);
        let (left, right) = area.split_horizontally(PLOT_LEFT + cols + PLOT_RIGHT);
        let x = Axis::linear("time (turns)");
        // A label longer than the plot is tall would be cut at the figure's edges.
        let y = Axis::linear(fitting(
            root,
            &["axial y (small diameters)", "y (small diam.)", "y"],
            rows,
        )?);
        let (y0, y1) = (self.y_min, self.y_min + self.length);
        let chart = chart::axes(
            &left,
            (&x, (self.from_turn, self.to_turn)),
            (&y, (y0, y1)),
            false,
            Some(img),
        )?;
        let plotting = chart.plotting_area();
        let screen = plotting.use_screen_coord();
        // Drift bars go in the margin above the plot, outside the plotting area's clip.
        let above = left.use_screen_coord();
        let (xs, ys) = plotting.get_pixel_range();
        for m in &marks.marks {
            let px = plotting.map_coordinate(&(m.turn, y0)).0;
            match m.position {
                Some(p) => {
                    let at = plotting.map_coordinate(&(m.turn, p));
                    // A white halo keeps the marker visible on dark and light bands.
                    chart::draw_marker(&screen, at, m.marker, MARK_RADIUS + 2, [255, 255, 255])?;
                    chart::draw_marker(&screen, at, m.marker, MARK_RADIUS, m.color)?;
                }
                None => {
                    let end = plotting
                        .map_coordinate(&(m.end_turn.unwrap_or(m.turn), y0))
                        .0;
                    above.draw(&Rectangle::new(
                        [
                            (px.max(xs.start), ys.start - 10),
                            ((end).max(px + 2).min(xs.end), ys.start - 3),
                        ],
                        chart::color(m.color).filled(),
                    ))?;
                }
            }
        }
        colour_bar(&right, style.colormap, rows)
    }
}

/// A row of legend entries (marker or bar swatch, label) from the left of `area`.
fn legend_row(area: &Canvas, entries: &[(String, Option<Marker>, Rgb)]) -> Result<()> {
    let style = chart::text(chart::TICK_SIZE, INK);
    let mut x = PLOT_LEFT as i32;
    let cy = (MARK_ROW / 2) as i32;
    for (label, marker, c) in entries {
        match marker {
            Some(m) => chart::draw_marker(area, (x + 8, cy), *m, MARK_RADIUS, *c)?,
            None => area.draw(&Rectangle::new(
                [(x, cy - 3), (x + 18, cy + 3)],
                chart::color(*c).filled(),
            ))?,
        }
        area.draw(&Text::new(
            label.clone(),
            (x + 24, cy),
            chart::text_at(chart::TICK_SIZE, INK, HPos::Left, VPos::Center),
        ))?;
        x += 24 + area.estimate_text_size(label, &style)?.0 as i32 + 22;
    }
    Ok(())
}

/// The first of `labels` (longest first) whose text at the axis-label size fits along
/// `length` pixels, else the last.
fn fitting<'a>(area: &Canvas, labels: &[&'a str], length: u32) -> Result<&'a str> {
    let style = chart::text(chart::LABEL_SIZE, INK);
    for label in labels {
        if area.estimate_text_size(label, &style)?.0 + 8 <= length {
            return Ok(label);
        }
    }
    Ok(labels.last().copied().unwrap_or(""))
}

/// The colour bar: the map from small-grain fraction 1 (top) to 0 (bottom) with ticks
/// every 0.2 and its label, as tall as the plot (`rows` pixels).
fn colour_bar(area: &Canvas, map: Colormap, rows: u32) -> Result<()> {
    let bar = {
        let mut r = Raster::new(BAR_WIDTH as usize, rows as usize, [255, 255, 255]);
        for y in 0..rows as i64 {
            let c = map.color(1.0 - y as f64 / (rows as f64 - 1.0).max(1.0));
            for x in 0..BAR_WIDTH as i64 {
                r.put(x, y, c);
            }
        }
        r
    };
    let (w, _) = area.dim_in_pixel();
    let ticks: Vec<f64> = (0..=5).map(|k| k as f64 * 0.2).collect();
    let mut chart = ChartBuilder::on(area)
        .margin_top(chart::PLOT_TOP)
        .margin_left(16)
        .margin_right(chart::TITLE_MARGIN)
        .x_label_area_size(PLOT_BOTTOM)
        .right_y_label_area_size(w.saturating_sub(16 + BAR_WIDTH as u32 + chart::TITLE_MARGIN))
        .build_cartesian_2d(
            chart::Ticked {
                range: (0.0, 1.0),
                major: vec![],
                minor: vec![],
            },
            chart::Ticked {
                range: (0.0, 1.0),
                major: ticks.clone(),
                minor: vec![],
            },
        )?;
    let plotting = chart.plotting_area().clone();
    let (xs, ys) = plotting.get_pixel_range();
    bar.blit(&plotting.use_screen_coord(), (xs.start, ys.start))?;
    let fmt = |v: &f64| chart::tick_label(*v, &ticks);
    chart
        .configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_desc(fitting(
            area,
            &["small-grain fraction", "small fraction", "small"],
            rows,
        )?)
        .y_labels(12)
        .y_label_formatter(&fmt)
        .label_style(chart::text(chart::TICK_SIZE, INK))
        .axis_desc_style(chart::text(chart::LABEL_SIZE, INK))
        .set_all_tick_mark_size(5)
        .draw()?;
    area.use_screen_coord().draw(&Rectangle::new(
        [(xs.start - 1, ys.start - 1), (xs.end, ys.end)],
        chart::color(INK).stroke_width(1),
    ))?;
    Ok(())
}

#[cfg(test)]
mod tests;
