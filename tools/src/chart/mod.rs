//! Every chart, plot and figure of the tools (and of the accuracy study, the sweep collector
//! and the reproduction report) as SVG or PNG, drawn once with plotters and written by the
//! backend the output file's extension picks.
//!
//! - [`Format`]: `.svg` or `.png`, from the output path.
//! - [`draw`]: a canvas of the chosen format, handed to a drawing closure, encoded to bytes.
//!   The PNG's text is rendered from DejaVu Sans embedded in the binary (no system fonts);
//!   the SVG's text stays text (`font-family="sans-serif"`), laid out with the same metrics.
//!   Bitmaps blitted onto the canvas (the space-time heat map, a render) are embedded in the
//!   SVG as PNG `<image>` elements, pixel for pixel.
//! - [`Plot`]: the x-y chart most figures are (line and marker series, fitted lines, notes
//!   at data points, error bars, shaded bands, linear or log axes with labels and units).
//!
//! - [`Figures`]: the formats of a tool's fixed-name figures (`--figures png,svg`).
//!
//! Drawing is deterministic: the same data give the same bytes. Parts: `backend` (the one
//! backend type over plotters' two, [`draw`]), `ticks` (coordinates, tick positions and
//! labels), `plot` ([`Plot`], [`axes`], markers, legends).

mod backend;
mod plot;
mod print;
pub mod text;
mod ticks;

use std::path::{Path, PathBuf};

/// plotters, for charts drawn outside this crate (one version for the whole workspace).
pub use plotters;

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

pub use backend::{Backend, Canvas, RasterElement, draw, draw_layout, encode_png};
pub use plot::{
    Axis, Band, Bar, Legend, Marker, Note, PLOT_BOTTOM, PLOT_LEFT, PLOT_RIGHT, PLOT_TOP, Plot,
    Scale, Series, TITLE_MARGIN, axes, draw_marker, draw_plot, legend_box,
};
pub use print::{
    COLUMN_IN, DEFAULT_DPI, DEFAULT_FONT_PT, Layout, PAGE_IN, Print, Size, current_print,
    set_print, tick_em, with_print,
};
pub use ticks::{Coords, Ticked, log_ticks, nice_ticks, power_label, tick_label};

use crate::error::{Result, ToolsError};
use crate::raster::Rgb;

/// Font family of every text (registered with the embedded DejaVu Sans for the PNGs).
pub const FONT: &str = "sans-serif";
pub const INK: Rgb = [20, 20, 20];
pub const PAPER: Rgb = [255, 255, 255];
/// Text sizes in pixels: tick labels, axis titles and legends, chart titles.
pub const TICK_SIZE: f64 = 15.0;
pub const LABEL_SIZE: f64 = 17.0;
pub const TITLE_SIZE: f64 = 19.0;

/// The file format of a chart.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    Svg,
    Png,
    Pdf,
}

impl Format {
    /// The format named by `path`'s extension (case-insensitive); a path without one (a
    /// device such as /dev/stdout) is PNG, as every picture was before SVG; any other
    /// extension is a usage error naming the supported ones.
    pub fn of_path(path: &Path) -> Result<Format> {
        let ext = path
            .extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase());
        match ext.as_deref() {
            Some("svg") => Ok(Format::Svg),
            Some("png") | None => Ok(Format::Png),
            Some("pdf") => Ok(Format::Pdf),
            Some(other) => Err(ToolsError::Usage(format!(
                "{}: unknown extension .{other}; charts are written as .svg, .png or .pdf",
                path.display()
            ))),
        }
    }

    pub fn extension(self) -> &'static str {
        match self {
            Format::Svg => "svg",
            Format::Png => "png",
            Format::Pdf => "pdf",
        }
    }
}

/// The formats of the figures a tool names itself (`--figures`): each figure is written once
/// per format as `<stem>.<ext>`, and reports link the first format's file.
#[derive(Clone, Debug, PartialEq)]
pub struct Figures(Vec<Format>, Print);

impl Default for Figures {
    fn default() -> Figures {
        Figures(vec![Format::Png], Print::default())
    }
}

impl Figures {
    /// `formats` in the order given, each once; none at all means PNG.
    pub fn new(formats: &[Format]) -> Figures {
        let mut v: Vec<Format> = Vec::new();
        for &f in formats {
            if !v.contains(&f) {
                v.push(f);
            }
        }
        if v.is_empty() {
            return Figures::default();
        }
        Figures(v, Print::default())
    }

    /// The same formats, every figure printed as `print` says.
    pub fn printed(mut self, print: Print) -> Figures {
        self.1 = print;
        self
    }

    pub fn print(&self) -> Print {
        self.1
    }

    pub fn formats(&self) -> &[Format] {
        &self.0
    }

    /// The file of the figure `stem` (a path without extension) in `format`.
    pub fn path(stem: &Path, format: Format) -> PathBuf {
        let mut s = stem.as_os_str().to_owned();
        s.push(".");
        s.push(format.extension());
        PathBuf::from(s)
    }

    /// The file reports link for the figure `stem`: the first format's.
    pub fn linked(&self, stem: &Path) -> PathBuf {
        Figures::path(stem, self.0[0])
    }

    /// Draws the figure `stem` once per format with `paint` and writes each file atomically
    /// (creating the folder); returns the paths written.
    pub fn write<E: From<ToolsError>>(
        &self,
        stem: &Path,
        paint: impl Fn(Format) -> std::result::Result<Vec<u8>, E>,
    ) -> std::result::Result<Vec<PathBuf>, E> {
        if let Some(dir) = stem.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|cause| ToolsError::Io {
                path: dir.to_path_buf(),
                cause,
            })?;
        }
        self.1.check()?;
        let mut out = Vec::new();
        for &f in &self.0 {
            let p = Figures::path(stem, f);
            let bytes = with_print(self.1, || paint(f))?;
            crate::output::write_atomic(&p, &bytes)?;
            out.push(p);
        }
        Ok(out)
    }
}

/// Checks before any work that every path names a supported chart format.
pub fn check_formats<'a>(paths: impl IntoIterator<Item = &'a Path>) -> Result<()> {
    for p in paths {
        Format::of_path(p)?;
    }
    Ok(())
}

/// The embedded font (DejaVu Sans) the PNGs' text is drawn with, for tools that lay the
/// SVG's text out the same way (the tests' SVG parser).
pub fn font_data() -> &'static [u8] {
    dejavu::sans::regular()
}

/// Registers the embedded font under [`FONT`] with plotters, which looks fonts up when it
/// builds text styles (the text itself is shaped and drawn by [`text`]).
pub(crate) fn register_fonts() {
    static FONTS: std::sync::Once = std::sync::Once::new();
    FONTS.call_once(|| {
        let _ = plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular());
        let _ = plotters::style::register_font(FONT, FontStyle::Bold, dejavu::sans::bold());
    });
}

/// A plotters colour.
pub fn color(c: Rgb) -> RGBColor {
    RGBColor(c[0], c[1], c[2])
}

/// A text style of `size` pixels in `c`.
pub fn text(size: f64, c: Rgb) -> TextStyle<'static> {
    TextStyle {
        font: (FONT, size).into_font(),
        color: color(c).to_backend_color(),
        pos: Pos::new(HPos::Left, VPos::Top),
    }
}

/// [`text`] anchored at `h`, `v`.
pub fn text_at(size: f64, c: Rgb, h: HPos, v: VPos) -> TextStyle<'static> {
    text(size, c).pos(Pos::new(h, v))
}

/// Height of the band [`title`] takes.
pub fn title_height() -> u32 {
    (TITLE_SIZE * 1.8) as u32
}

/// Draws a title centred at the top of `area`, returning the area below it.
pub fn title<'a>(area: &Canvas<'a>, title: &str) -> Result<Canvas<'a>> {
    let h = title_height();
    let (w, _) = area.dim_in_pixel();
    // A title wider than the chart (a narrow printed one) is set smaller, down to the
    // tick labels' size.
    let width =
        |size: f64| text::shape(title, text::em_of(size), true).map_or(0.0, |r| r.width) + 8.0;
    let size = if width(TITLE_SIZE) <= w as f64 {
        TITLE_SIZE
    } else {
        (TITLE_SIZE * w as f64 / width(TITLE_SIZE)).max(TICK_SIZE)
    };
    area.draw(&Text::new(
        title.to_string(),
        (w as i32 / 2, h as i32 / 2),
        TextStyle {
            font: (FONT, size, FontStyle::Bold).into_font(),
            color: color(INK).to_backend_color(),
            pos: Pos::new(HPos::Center, VPos::Center),
        },
    ))?;
    Ok(area.split_vertically(h).1)
}

/// A number of turns for a title: an integer when whole, else one decimal.
pub fn turns(t: f64) -> String {
    if (t - t.round()).abs() < 0.05 {
        format!("{:.0}", t.round())
    } else {
        format!("{t:.1}")
    }
}

/// "turns a-b" for a title.
pub fn turn_span(a: f64, b: f64) -> String {
    format!("turns {}\u{2013}{}", turns(a), turns(b))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn figures_are_written_once_per_format_and_link_the_first() {
        let f = Figures::new(&[Format::Svg, Format::Png, Format::Svg]);
        assert_eq!(f.formats(), [Format::Svg, Format::Png]);
        assert_eq!(Figures::new(&[]), Figures::default());
        let stem = Path::new("out/phase-gamma-0.5");
        assert_eq!(f.linked(stem), Path::new("out/phase-gamma-0.5.svg"));
        let dir = std::env::temp_dir().join(format!("granrot-figures-{}", std::process::id()));
        let written = f
            .write(&dir.join("sub/fig"), |format| {
                Ok::<_, ToolsError>(format.extension().as_bytes().to_vec())
            })
            .unwrap();
        assert_eq!(written.len(), 2);
        assert_eq!(std::fs::read(dir.join("sub/fig.svg")).unwrap(), b"svg");
        assert_eq!(std::fs::read(dir.join("sub/fig.png")).unwrap(), b"png");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn the_extension_picks_the_format() {
        assert_eq!(Format::of_path(Path::new("a.SVG")).unwrap(), Format::Svg);
        assert_eq!(Format::of_path(Path::new("a/b.png")).unwrap(), Format::Png);
        assert_eq!(
            Format::of_path(Path::new("/dev/stdout")).unwrap(),
            Format::Png
        );
        assert_eq!(Format::of_path(Path::new("a.PDF")).unwrap(), Format::Pdf);
        for bad in ["a.jpg", "a.eps"] {
            let e = Format::of_path(Path::new(bad)).unwrap_err().to_string();
            assert!(e.contains(".svg, .png or .pdf"), "{e}");
        }
    }
}
