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

use crate::colormap::Colormap;
use crate::error::{Result, invalid_param};
use crate::plot::{self, INK, PAPER, PlotArea};
use crate::raster::Raster;
use crate::scene::AxialGrid;

/// Default number of time columns (pixels) of a space-time plot.
pub const DEFAULT_COLUMNS: usize = 800;
/// Default number of axial rows (pixels) of a space-time plot.
pub const DEFAULT_ROWS: usize = 256;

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

    fn validate(&self) -> Result<()> {
        if self.columns == 0 || self.rows == 0 {
            return Err(invalid_param("columns/rows", "must be at least 1"));
        }
        if self.columns * self.rows > 64 << 20 {
            return Err(invalid_param("columns/rows", "plot larger than 64 Mpixel"));
        }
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
            sums: vec![0.0; config.columns * rows],
            counts: vec![0; config.columns * rows],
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
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SpaceTimeStyle {
    pub colormap: Colormap,
    /// Frame, ticks and labels in turns and length units, and a colour key.
    pub axes: bool,
}

/// A drawn space-time plot and where its data area lies in the image (for overlays).
#[derive(Clone, Debug)]
pub struct SpaceTimePlot {
    pub image: Raster,
    /// Maps (turn, axial position) to pixels.
    pub area: PlotArea,
}

const KEY_WIDTH: i64 = 12;
const KEY_MARGIN: i64 = 60;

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

    /// Draws the plot: one pixel per cell, plus axes and a colour key when asked.
    pub fn render(&self, style: &SpaceTimeStyle) -> SpaceTimePlot {
        let (w, h) = (self.columns as i64, self.rows as i64);
        let (x0, y0, width, height) = if style.axes {
            (
                plot::MARGIN_LEFT,
                plot::MARGIN_TOP,
                plot::MARGIN_LEFT + w + KEY_MARGIN + 16,
                plot::MARGIN_TOP + h + plot::MARGIN_BOTTOM,
            )
        } else {
            (0, 0, w, h)
        };
        let area = PlotArea {
            x0,
            y0,
            width: w,
            height: h,
            x_range: (self.from_turn, self.to_turn),
            y_range: (self.y_min, self.y_min + self.length),
        };
        let mut img = Raster::new(width as usize, height as usize, PAPER);
        for row in 0..self.rows {
            let py = y0 + h - 1 - row as i64;
            for col in 0..self.columns {
                img.put(
                    x0 + col as i64,
                    py,
                    style.colormap.color(self.value(col, row)),
                );
            }
        }
        if style.axes {
            plot::draw_axes(&mut img, &area, "turns", "axial position y");
            let kx = x0 + w + 16;
            for k in 0..h {
                let c = 1.0 - k as f64 / (h - 1).max(1) as f64;
                img.fill_rect(kx, y0 + k, KEY_WIDTH, 1, style.colormap.color(c));
            }
            img.stroke_rect(kx - 1, y0 - 1, KEY_WIDTH + 2, h + 2, INK);
            img.text(kx + KEY_WIDTH + 4, y0, "small", 1, INK);
            img.text(kx + KEY_WIDTH + 4, y0 + h - 8, "big", 1, INK);
        }
        SpaceTimePlot { image: img, area }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(n: usize) -> AxialGrid {
        AxialGrid::new(-8.0, 16.0 / n as f64, n, true).unwrap()
    }

    #[test]
    fn averages_snapshots_into_columns() {
        let cfg = SpaceTimeConfig {
            columns: 2,
            rows: 2,
            from_turn: 0.0,
            to_turn: 2.0,
        };
        let mut acc = SpaceTimeAccumulator::new(cfg, grid(4)).unwrap();
        acc.push(0.1, &[1.0, 1.0, 0.0, 0.0]).unwrap();
        acc.push(0.6, &[0.0, 0.0, 0.0, 0.0]).unwrap();
        acc.push(1.5, &[0.2, 0.4, 0.6, f64::NAN]).unwrap();
        acc.push(5.0, &[9.0, 9.0, 9.0, 9.0]).unwrap(); // outside the range
        let m = acc.finish();
        assert_eq!(m.snapshots_pushed, 4);
        assert_eq!(m.snapshots_used, 3);
        assert!((m.value(0, 0) - 0.5).abs() < 1e-12);
        assert!((m.value(0, 1) - 0.0).abs() < 1e-12);
        assert!((m.value(1, 0) - 0.3).abs() < 1e-12);
        // The NaN slice is skipped, not counted as zero.
        assert!((m.value(1, 1) - 0.6).abs() < 1e-12);
    }

    #[test]
    fn axial_resampling_weights_by_overlap() {
        // 3 slices into 2 rows: the middle slice is split half and half.
        let cfg = SpaceTimeConfig {
            columns: 1,
            rows: 2,
            from_turn: 0.0,
            to_turn: 1.0,
        };
        let g = AxialGrid::new(0.0, 1.0, 3, false).unwrap();
        let mut acc = SpaceTimeAccumulator::new(cfg, g).unwrap();
        acc.push(0.5, &[1.0, 0.0, 0.5]).unwrap();
        let m = acc.finish();
        assert!((m.value(0, 0) - (1.0 * 1.0 + 0.0 * 0.5) / 1.5).abs() < 1e-12);
        assert!((m.value(0, 1) - (0.0 * 0.5 + 0.5 * 1.0) / 1.5).abs() < 1e-12);
    }

    #[test]
    fn empty_columns_hold_the_previous_one() {
        let cfg = SpaceTimeConfig {
            columns: 5,
            rows: 1,
            from_turn: 0.0,
            to_turn: 5.0,
        };
        let mut acc = SpaceTimeAccumulator::new(cfg, grid(2)).unwrap();
        acc.push(1.5, &[0.2, 0.2]).unwrap();
        acc.push(3.5, &[0.8, 0.8]).unwrap();
        let m = acc.finish();
        let row: Vec<f64> = (0..5).map(|c| m.value(c, 0)).collect();
        assert_eq!(row, vec![0.2, 0.2, 0.2, 0.8, 0.8]);
    }

    #[test]
    fn picture_size_is_independent_of_run_length() {
        let style = SpaceTimeStyle {
            colormap: Colormap::Gray,
            axes: true,
        };
        let mut sizes = Vec::new();
        for (turns, n) in [(10.0, 64), (38000.0, 320)] {
            let mut acc =
                SpaceTimeAccumulator::new(SpaceTimeConfig::new(0.0, turns), grid(n)).unwrap();
            acc.push(0.0, &vec![0.5; n]).unwrap();
            let p = acc.finish().render(&style);
            sizes.push((p.image.width(), p.image.height()));
        }
        assert_eq!(sizes[0], sizes[1]);
    }

    #[test]
    fn dark_is_small_and_bottom_is_low_y() {
        let cfg = SpaceTimeConfig {
            columns: 4,
            rows: 4,
            from_turn: 0.0,
            to_turn: 1.0,
        };
        let mut acc = SpaceTimeAccumulator::new(cfg, grid(4)).unwrap();
        // Small particles in the lowest slice only.
        acc.push(0.5, &[1.0, 0.0, 0.0, 0.0]).unwrap();
        let p = acc.finish().render(&SpaceTimeStyle::default());
        let bottom = p.image.get(0, 3).unwrap();
        let top = p.image.get(0, 0).unwrap();
        assert!(
            bottom[0] < 50 && top[0] > 200,
            "bottom {bottom:?} top {top:?}"
        );
    }

    #[test]
    fn rejects_bad_input() {
        assert!(SpaceTimeAccumulator::new(SpaceTimeConfig::new(5.0, 5.0), grid(4)).is_err());
        let mut acc = SpaceTimeAccumulator::new(SpaceTimeConfig::new(0.0, 1.0), grid(4)).unwrap();
        assert!(acc.push(0.5, &[0.0; 3]).is_err());
    }
}
