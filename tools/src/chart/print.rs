//! The printed geometry of a chart: its size on the page, the base font size in points and
//! the PNG's resolution (`--size`, `--font-size`, `--dpi`, [`Print`]).
//!
//! Every chart is laid out in layout pixels, with its texts at fixed pixel sizes
//! ([`TICK_SIZE`](super::TICK_SIZE) and up). [`Print::layout`] picks the canvas in layout
//! pixels so that, once the canvas is stretched over the page, the tick labels are the base
//! font size in points: a column-wide chart gets a smaller canvas (fewer, larger texts
//! relative to the drawing) than a page-wide one. The SVG and PDF are that canvas with the
//! page size in points; the PNG is it drawn at `dpi` pixels per inch.
//!
//! With none of the three given, a chart keeps its screen layout: one layout pixel per
//! pixel, 96 per inch, the PNG without a pHYs chunk.

use std::cell::Cell;
use std::str::FromStr;
use std::sync::RwLock;

use crate::error::{Result, ToolsError};

pub const PT_PER_IN: f64 = 72.0;
pub const MM_PER_IN: f64 = 25.4;
/// Layout pixels per inch of the screen layout (CSS pixels).
pub const SCREEN_DPI: f64 = 96.0;
/// A journal column's width (3.4 in, 86 mm; APS, Elsevier and Springer ask 3.3-3.5 in).
pub const COLUMN_IN: f64 = 3.4;
/// A journal page's text width (7 in, 178 mm).
pub const PAGE_IN: f64 = 7.0;
/// The tallest a preset makes a chart (a page's text height less room for the caption).
pub const MAX_HEIGHT_IN: f64 = 9.0;
/// The least height over width of a preset size.
pub const MIN_PRESET_ASPECT: f64 = 0.62;
/// Base font size (tick labels, legends, notes) with `--size`, points.
pub const DEFAULT_FONT_PT: f64 = 8.0;
/// PNG resolution with `--size` or `--font-size`, pixels per inch.
pub const DEFAULT_DPI: f64 = 300.0;
/// Limits of the options: a page of at most 40 in, 4-72 pt, 36-2400 dpi, and PNGs of at
/// most 20,000 pixels a side and 200 million pixels.
pub const SIZE_RANGE_IN: (f64, f64) = (0.5, 40.0);
pub const FONT_RANGE_PT: (f64, f64) = (4.0, 72.0);
pub const DPI_RANGE: (f64, f64) = (36.0, 2400.0);
pub const MAX_SIDE_PX: u32 = 20_000;
pub const MAX_PIXELS: u64 = 200_000_000;

/// The em of the tick labels in layout pixels: plotters' text size over 1.24 (the SVG's
/// `font-size`, and the PNG's em since the raster text follows it).
pub fn tick_em() -> f64 {
    super::TICK_SIZE / 1.24
}

/// The size of a chart on the page.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Size {
    /// One journal column wide ([`COLUMN_IN`]), as tall as the chart's aspect ratio makes it
    /// (at least [`MIN_PRESET_ASPECT`] of the width, at most [`MAX_HEIGHT_IN`]).
    Column,
    /// A page's text width ([`PAGE_IN`]), as tall as the chart's aspect ratio makes it.
    Page,
    /// Width and height in inches.
    Inches(f64, f64),
}

impl FromStr for Size {
    type Err = String;

    /// `column`, `page`, or `WxH` with a unit: `3.4x2.5in`, `85x60mm`.
    fn from_str(s: &str) -> std::result::Result<Size, String> {
        let t = s.trim().to_ascii_lowercase();
        match t.as_str() {
            "column" => return Ok(Size::Column),
            "page" => return Ok(Size::Page),
            _ => {}
        }
        let bad = || {
            format!("{s:?}: expected column, page or WxH with a unit, e.g. 3.4x2.5in or 85x60mm")
        };
        let (dims, per_in) = if let Some(d) = t.strip_suffix("mm") {
            (d, MM_PER_IN)
        } else if let Some(d) = t.strip_suffix("in") {
            (d, 1.0)
        } else {
            return Err(bad());
        };
        let (w, h) = dims.split_once('x').ok_or_else(bad)?;
        let num = |v: &str| v.trim().parse::<f64>().ok().filter(|v| v.is_finite());
        let (w, h) = (num(w).ok_or_else(bad)?, num(h).ok_or_else(bad)?);
        let (w, h) = (w / per_in, h / per_in);
        let (lo, hi) = SIZE_RANGE_IN;
        if !(lo..=hi).contains(&w) || !(lo..=hi).contains(&h) {
            return Err(format!(
                "{s:?}: each side must be {lo}-{hi} in ({}-{} mm)",
                lo * MM_PER_IN,
                hi * MM_PER_IN
            ));
        }
        Ok(Size::Inches(w, h))
    }
}

/// How a chart is printed: page size, base font size and PNG resolution; all None is the
/// screen layout.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Print {
    pub size: Option<Size>,
    /// Base font size (tick labels, legends, notes), points; axis titles are 13% larger,
    /// chart titles 27%.
    pub font_pt: Option<f64>,
    /// PNG pixels per inch.
    pub dpi: Option<f64>,
}

/// Where a chart is drawn and how it is printed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Layout {
    /// The canvas the chart is laid out on, layout pixels.
    pub canvas: (u32, u32),
    /// The page, points (the SVG's and PDF's size).
    pub page_pt: (f64, f64),
    /// The PNG's size in pixels.
    pub pixels: (u32, u32),
    /// PNG pixels per layout pixel.
    pub scale: f64,
    /// The PNG's resolution (its pHYs chunk); None: the screen layout, no pHYs.
    pub dpi: Option<f64>,
}

impl Layout {
    /// The screen layout of a chart of `size` layout pixels.
    pub fn screen(size: (u32, u32)) -> Layout {
        let pt = PT_PER_IN / SCREEN_DPI;
        Layout {
            canvas: size,
            page_pt: (size.0 as f64 * pt, size.1 as f64 * pt),
            pixels: size,
            scale: 1.0,
            dpi: None,
        }
    }

    /// Layout pixels per point.
    pub fn per_pt(&self) -> f64 {
        self.canvas.0 as f64 / self.page_pt.0
    }

    /// Whether this is the screen layout of `size` (nothing to scale or to state).
    pub fn is_screen(&self) -> bool {
        self.dpi.is_none()
    }
}

impl Print {
    pub fn is_screen(&self) -> bool {
        self.size.is_none() && self.font_pt.is_none() && self.dpi.is_none()
    }

    /// Checks the font size and resolution (the size is checked when parsed).
    pub fn check(&self) -> Result<()> {
        let within = |v: Option<f64>, (lo, hi): (f64, f64), what: &str, unit: &str| match v {
            Some(v) if !(v.is_finite() && (lo..=hi).contains(&v)) => Err(ToolsError::Usage(
                format!("{what} {v} is outside {lo}-{hi} {unit}"),
            )),
            _ => Ok(()),
        };
        within(self.font_pt, FONT_RANGE_PT, "--font-size", "pt")?;
        within(self.dpi, DPI_RANGE, "--dpi", "dpi")
    }

    /// The layout of a chart whose screen layout is `native` layout pixels.
    pub fn layout(&self, native: (u32, u32)) -> Result<Layout> {
        self.check()?;
        if self.is_screen() {
            return Ok(Layout::screen(native));
        }
        let (nw, nh) = (native.0.max(1) as f64, native.1.max(1) as f64);
        // A wide chart (panels side by side, a long heat map) keeps at least
        // MIN_PRESET_ASPECT of its width in height, or its texts would crowd its plots.
        let aspect = |w: f64| {
            let h = w * (nh / nw).max(MIN_PRESET_ASPECT);
            (w, h.min(MAX_HEIGHT_IN))
        };
        let (w_in, h_in) = match self.size {
            Some(Size::Column) => aspect(COLUMN_IN),
            Some(Size::Page) => aspect(PAGE_IN),
            Some(Size::Inches(w, h)) => (w, h),
            None => (nw / SCREEN_DPI, nh / SCREEN_DPI),
        };
        let font = self.font_pt.unwrap_or(if self.size.is_some() {
            DEFAULT_FONT_PT
        } else {
            tick_em() * PT_PER_IN / SCREEN_DPI
        });
        // Layout pixels per point that make the tick labels `font` points; the page is then
        // the canvas over that (within half a layout pixel of the size asked for), so that
        // the texts are exactly their sizes.
        let per_pt = tick_em() / font;
        let side = |inches: f64| ((inches * PT_PER_IN * per_pt).round() as u32).max(1);
        let canvas = (side(w_in), side(h_in));
        let page_pt = (canvas.0 as f64 / per_pt, canvas.1 as f64 / per_pt);
        let dpi = self.dpi.unwrap_or(DEFAULT_DPI);
        let scale = dpi / PT_PER_IN / per_pt;
        let px = |c: u32| ((c as f64 * scale).round() as u32).max(1);
        let pixels = (px(canvas.0), px(canvas.1));
        if pixels.0 > MAX_SIDE_PX
            || pixels.1 > MAX_SIDE_PX
            || pixels.0 as u64 * pixels.1 as u64 > MAX_PIXELS
        {
            return Err(ToolsError::Usage(format!(
                "a {w_in:.2} x {h_in:.2} in chart at {dpi} dpi would be {} x {} pixels; at most {MAX_SIDE_PX} a side and {MAX_PIXELS} in all",
                pixels.0, pixels.1
            )));
        }
        Ok(Layout {
            canvas,
            page_pt,
            pixels,
            scale,
            dpi: Some(dpi),
        })
    }
}

static PROCESS: RwLock<Print> = RwLock::new(Print {
    size: None,
    font_pt: None,
    dpi: None,
});

thread_local! {
    static THREAD: Cell<Option<Print>> = const { Cell::new(None) };
}

/// Sets how every chart of this process is printed (a tool's `--size`, `--font-size`,
/// `--dpi`), after checking it.
pub fn set_print(print: Print) -> Result<()> {
    print.check()?;
    match PROCESS.write() {
        Ok(mut p) => *p = print,
        Err(poisoned) => *poisoned.into_inner() = print,
    }
    Ok(())
}

/// How charts drawn now on this thread are printed: the innermost [`with_print`], else the
/// process's [`set_print`].
pub fn current_print() -> Print {
    THREAD
        .with(|t| t.get())
        .unwrap_or_else(|| match PROCESS.read() {
            Ok(p) => *p,
            Err(poisoned) => *poisoned.into_inner(),
        })
}

/// Runs `f` with the charts it draws on this thread printed as `print`.
pub fn with_print<T>(print: Print, f: impl FnOnce() -> T) -> T {
    struct Restore(Option<Print>);
    impl Drop for Restore {
        fn drop(&mut self) {
            THREAD.with(|t| t.set(self.0));
        }
    }
    let _restore = Restore(THREAD.with(|t| t.replace(Some(print))));
    f()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_parse_with_units_and_presets() {
        assert_eq!("column".parse::<Size>(), Ok(Size::Column));
        assert_eq!("Page".parse::<Size>(), Ok(Size::Page));
        assert_eq!("3.4x2.5in".parse::<Size>(), Ok(Size::Inches(3.4, 2.5)));
        let Ok(Size::Inches(w, h)) = "85x60mm".parse::<Size>() else {
            panic!("85x60mm")
        };
        assert!((w - 85.0 / 25.4).abs() < 1e-12 && (h - 60.0 / 25.4).abs() < 1e-12);
        for bad in [
            "3.4x2.5", "3.4in", "x2in", "0.1x2in", "nanx2in", "3x2cm", "-3x2in",
        ] {
            assert!(bad.parse::<Size>().is_err(), "{bad}");
        }
    }

    #[test]
    fn column_ticks_are_the_base_font_size_on_the_page() {
        let p = Print {
            size: Some(Size::Column),
            ..Print::default()
        };
        let l = p.layout((760, 520)).unwrap();
        // The page is a column wide (within half a layout pixel) with the screen aspect.
        assert!(
            (l.page_pt.0 - 3.4 * 72.0).abs() <= 0.5 / l.per_pt(),
            "{l:?}"
        );
        assert!((l.page_pt.1 / l.page_pt.0 - 520.0 / 760.0).abs() < 0.01);
        assert!((tick_em() / l.per_pt() - DEFAULT_FONT_PT).abs() < 1e-9);
        // 300 dpi: 1020 pixels across.
        assert!((l.pixels.0 as f64 - 1020.0).abs() <= 2.0, "{l:?}");
        assert_eq!(l.dpi, Some(300.0));
        let screen = Print::default().layout((760, 520)).unwrap();
        assert_eq!(screen, Layout::screen((760, 520)));
        assert!(screen.is_screen());
    }

    #[test]
    fn out_of_range_options_are_refused() {
        let font = Print {
            font_pt: Some(2.0),
            ..Print::default()
        };
        assert!(font.layout((10, 10)).is_err());
        let huge = Print {
            size: Some(Size::Inches(40.0, 40.0)),
            dpi: Some(2400.0),
            ..Print::default()
        };
        let e = huge.layout((10, 10)).unwrap_err().to_string();
        assert!(e.contains("pixels"), "{e}");
        assert!(set_print(font).is_err());
    }

    #[test]
    fn with_print_is_scoped_to_the_thread() {
        let p = Print {
            dpi: Some(150.0),
            ..Print::default()
        };
        assert_eq!(with_print(p, current_print), p);
        assert_eq!(current_print(), Print::default());
    }
}
