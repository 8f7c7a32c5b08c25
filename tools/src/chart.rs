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
//! Drawing is deterministic: the same data give the same bytes.

use std::path::Path;
use std::sync::Once;

/// plotters, for charts drawn outside this crate (one version for the whole workspace).
pub use plotters;

use plotters::coord::Shift;
use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint};
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters_backend::{BackendColor, BackendCoord, BackendTextStyle, DrawingErrorKind};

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
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    Svg,
    Png,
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
            Some(other) => Err(ToolsError::Usage(format!(
                "{}: unknown extension .{other}; charts are written as .svg or .png",
                path.display()
            ))),
        }
    }

    pub fn extension(self) -> &'static str {
        match self {
            Format::Svg => "svg",
            Format::Png => "png",
        }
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

fn register_fonts() {
    static FONTS: Once = Once::new();
    FONTS.call_once(|| {
        // Both are valid TrueType files shipped by the crate; a failure would only leave
        // the PNGs without text, which the tests catch.
        let _ = plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular());
        let _ = plotters::style::register_font(FONT, FontStyle::Bold, dejavu::sans::bold());
    });
}

/// Colour used by the SVG backend for the placeholder of a blitted bitmap.
const PLACEHOLDER: BackendColor = BackendColor {
    alpha: 1.0,
    rgb: (1, 2, 3),
};

struct Image {
    pos: BackendCoord,
    size: (u32, u32),
    png: Vec<u8>,
}

enum Inner<'a> {
    Svg {
        svg: SVGBackend<'a>,
        images: &'a mut Vec<Image>,
    },
    Png(BitMapBackend<'a>),
}

/// The drawing backend of a chart: plotters' SVG or bitmap backend, one type for both so
/// that every chart is drawn by one non-generic function.
pub struct Backend<'a>(Inner<'a>);

/// What a chart is drawn on.
pub type Canvas<'a> = DrawingArea<Backend<'a>, Shift>;

/// A linear coordinate over `range` with explicit ticks: `major` labelled (with a grid
/// line), `minor` with a faint grid line only.
#[derive(Clone, Debug)]
pub struct Ticked {
    pub range: (f64, f64),
    pub major: Vec<f64>,
    pub minor: Vec<f64>,
}

impl Ranged for Ticked {
    type FormatOption = DefaultFormatting;
    type ValueType = f64;

    fn map(&self, v: &f64, limit: (i32, i32)) -> i32 {
        let (a, b) = self.range;
        let t = (v - a) / (b - a);
        let len = (limit.1 - limit.0) as f64;
        if !t.is_finite() || len == 0.0 {
            return limit.0;
        }
        // Far outside values are clamped so that pixel arithmetic cannot overflow.
        limit.0 + (len * t.clamp(-10.0, 10.0) + 1e-3).floor() as i32
    }

    fn key_points<H: KeyPointHint>(&self, hint: H) -> Vec<f64> {
        if hint.weight().allow_light_points() {
            self.minor.clone()
        } else {
            self.major.clone()
        }
    }

    fn range(&self) -> std::ops::Range<f64> {
        self.range.0..self.range.1
    }
}

/// The coordinates of a [`Plot`] (both axes with explicit ticks).
pub type Coords = Cartesian2d<Ticked, Ticked>;

fn lift<E: std::error::Error + Send + Sync>(
    e: DrawingErrorKind<E>,
) -> DrawingErrorKind<std::io::Error> {
    match e {
        DrawingErrorKind::DrawingError(e) => {
            DrawingErrorKind::DrawingError(std::io::Error::other(e.to_string()))
        }
        DrawingErrorKind::FontError(e) => DrawingErrorKind::FontError(e),
    }
}

macro_rules! both {
    ($self:ident, $b:ident => $e:expr) => {
        match &mut $self.0 {
            Inner::Svg { svg: $b, .. } => $e.map_err(lift),
            Inner::Png($b) => $e.map_err(lift),
        }
    };
}

impl DrawingBackend for Backend<'_> {
    type ErrorType = std::io::Error;

    fn get_size(&self) -> (u32, u32) {
        match &self.0 {
            Inner::Svg { svg, .. } => svg.get_size(),
            Inner::Png(b) => b.get_size(),
        }
    }
    fn ensure_prepared(&mut self) -> Result<(), DrawingErrorKind<std::io::Error>> {
        both!(self, b => b.ensure_prepared())
    }
    fn present(&mut self) -> Result<(), DrawingErrorKind<std::io::Error>> {
        both!(self, b => b.present())
    }
    fn draw_pixel(
        &mut self,
        p: BackendCoord,
        c: BackendColor,
    ) -> Result<(), DrawingErrorKind<std::io::Error>> {
        both!(self, b => b.draw_pixel(p, c))
    }
    fn draw_line<S: plotters_backend::BackendStyle>(
        &mut self,
        from: BackendCoord,
        to: BackendCoord,
        style: &S,
    ) -> Result<(), DrawingErrorKind<std::io::Error>> {
        both!(self, b => b.draw_line(from, to, style))
    }
    fn draw_rect<S: plotters_backend::BackendStyle>(
        &mut self,
        a: BackendCoord,
        z: BackendCoord,
        style: &S,
        fill: bool,
    ) -> Result<(), DrawingErrorKind<std::io::Error>> {
        both!(self, b => b.draw_rect(a, z, style, fill))
    }
    fn draw_path<S: plotters_backend::BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        path: I,
        style: &S,
    ) -> Result<(), DrawingErrorKind<std::io::Error>> {
        both!(self, b => b.draw_path(path, style))
    }
    fn draw_circle<S: plotters_backend::BackendStyle>(
        &mut self,
        c: BackendCoord,
        r: u32,
        style: &S,
        fill: bool,
    ) -> Result<(), DrawingErrorKind<std::io::Error>> {
        both!(self, b => b.draw_circle(c, r, style, fill))
    }
    fn fill_polygon<S: plotters_backend::BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        vert: I,
        style: &S,
    ) -> Result<(), DrawingErrorKind<std::io::Error>> {
        both!(self, b => b.fill_polygon(vert, style))
    }
    fn draw_text<S: BackendTextStyle>(
        &mut self,
        text: &str,
        style: &S,
        pos: BackendCoord,
    ) -> Result<(), DrawingErrorKind<std::io::Error>> {
        both!(self, b => b.draw_text(text, style, pos))
    }
    fn estimate_text_size<S: BackendTextStyle>(
        &self,
        text: &str,
        style: &S,
    ) -> Result<(u32, u32), DrawingErrorKind<std::io::Error>> {
        match &self.0 {
            Inner::Svg { svg, .. } => svg.estimate_text_size(text, style).map_err(lift),
            Inner::Png(b) => b.estimate_text_size(text, style).map_err(lift),
        }
    }
    fn blit_bitmap(
        &mut self,
        pos: BackendCoord,
        size: (u32, u32),
        src: &[u8],
    ) -> Result<(), DrawingErrorKind<std::io::Error>> {
        match &mut self.0 {
            Inner::Png(b) => b.blit_bitmap(pos, size, src).map_err(lift),
            Inner::Svg { svg, images } => {
                let png = encode_png(size.0, size.1, src)
                    .map_err(|e| DrawingErrorKind::DrawingError(std::io::Error::other(e)))?;
                images.push(Image { pos, size, png });
                // A rectangle in a colour no chart uses marks the place in the drawing
                // order; `embed_images` replaces it by the image.
                let far = (pos.0 + size.0 as i32, pos.1 + size.1 as i32);
                svg.draw_rect(pos, far, &PLACEHOLDER, true).map_err(lift)
            }
        }
    }
}

impl From<DrawingAreaErrorKind<std::io::Error>> for ToolsError {
    fn from(e: DrawingAreaErrorKind<std::io::Error>) -> ToolsError {
        ToolsError::Chart(e.to_string())
    }
}

/// Encodes 8-bit RGB pixels, top row first, as PNG.
pub fn encode_png(width: u32, height: u32, rgb: &[u8]) -> Result<Vec<u8>> {
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, width, height);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        enc.set_compression(png::Compression::High);
        let mut writer = enc.write_header()?;
        writer.write_image_data(rgb)?;
        writer.finish()?;
    }
    Ok(out)
}

fn base64(bytes: &[u8]) -> String {
    const ABC: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for c in bytes.chunks(3) {
        let n = (c[0] as u32) << 16
            | (*c.get(1).unwrap_or(&0) as u32) << 8
            | *c.get(2).unwrap_or(&0) as u32;
        for k in 0..4 {
            if k <= c.len() {
                s.push(ABC[(n >> (18 - 6 * k) & 63) as usize] as char);
            } else {
                s.push('=');
            }
        }
    }
    s
}

/// Replaces each placeholder rectangle, in drawing order, by its image.
fn embed_images(svg: String, images: &[Image]) -> String {
    let marker = "fill=\"#010203\"";
    let mut out = String::with_capacity(
        svg.len() + images.iter().map(|i| i.png.len() * 4 / 3).sum::<usize>(),
    );
    let mut rest = svg.as_str();
    for img in images {
        let Some(at) = rest.find(marker) else { break };
        let start = rest[..at].rfind('<').unwrap_or(at);
        let end = rest[at..].find("/>").map_or(rest.len(), |e| at + e + 2);
        out.push_str(&rest[..start]);
        out.push_str(&format!(
            "<image x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" preserveAspectRatio=\"none\" style=\"image-rendering:pixelated\" href=\"data:image/png;base64,{}\"/>",
            img.pos.0,
            img.pos.1,
            img.size.0,
            img.size.1,
            base64(&img.png)
        ));
        rest = &rest[end..];
    }
    out.push_str(rest);
    out
}

/// A chart of `size` pixels in `format`: a white canvas handed to `paint`, then encoded.
pub fn draw(
    format: Format,
    size: (u32, u32),
    paint: impl FnOnce(&Canvas) -> Result<()>,
) -> Result<Vec<u8>> {
    register_fonts();
    match format {
        Format::Svg => {
            let mut text = String::new();
            let mut images = Vec::new();
            {
                let backend = Backend(Inner::Svg {
                    svg: SVGBackend::with_string(&mut text, size),
                    images: &mut images,
                });
                let root = backend.into_drawing_area();
                root.fill(&color(PAPER))?;
                paint(&root)?;
                root.present()?;
            }
            Ok(embed_images(text, &images).into_bytes())
        }
        Format::Png => {
            let mut buf = vec![255u8; size.0 as usize * size.1 as usize * 3];
            {
                let root = Backend(Inner::Png(BitMapBackend::with_buffer(&mut buf, size)))
                    .into_drawing_area();
                paint(&root)?;
                root.present()?;
            }
            encode_png(size.0, size.1, &buf)
        }
    }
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
    area.draw(&Text::new(
        title.to_string(),
        (w as i32 / 2, h as i32 / 2),
        TextStyle {
            font: (FONT, TITLE_SIZE, FontStyle::Bold).into_font(),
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

/// Tick positions covering [min, max] at a step of 1, 2 or 5 times a power of ten, about
/// `target` of them.
pub fn nice_ticks(min: f64, max: f64, target: usize) -> Vec<f64> {
    if !(min.is_finite() && max.is_finite()) || max <= min {
        return Vec::new();
    }
    let raw = (max - min) / target.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let f = raw / mag;
    let step = mag
        * if f < 1.5 {
            1.0
        } else if f < 3.0 {
            2.0
        } else if f < 7.0 {
            5.0
        } else {
            10.0
        };
    let first = (min / step - 1e-9).ceil() as i64;
    let last = (max / step + 1e-9).floor() as i64;
    (first..=last).map(|k| k as f64 * step).collect()
}

/// A tick label with as many decimals as the tick spacing needs (never "-0").
pub fn tick_label(v: f64, ticks: &[f64]) -> String {
    let step = if ticks.len() >= 2 {
        (ticks[1] - ticks[0]).abs()
    } else {
        1.0
    };
    let decimals = if step >= 1.0 {
        0
    } else {
        (-step.log10() - 1e-9).ceil() as usize
    };
    let s = format!("{v:.decimals$}");
    if s.trim_start_matches('-')
        .chars()
        .all(|c| c == '0' || c == '.')
    {
        s.trim_start_matches('-').to_string()
    } else {
        s
    }
}

/// Ticks of a log axis whose coordinate is `log10` of the value: labelled positions and
/// unlabelled ones (in log10 units). Spans of a decade or more get a labelled tick per
/// decade (every 2nd or 5th when there are many) and unlabelled ones at 2..9 times it;
/// shorter spans get labelled ticks at 1, 2 and 5 times a power of ten, or at every integer
/// multiple if those are too few.
pub fn log_ticks(min: f64, max: f64, target: usize) -> (Vec<f64>, Vec<f64>) {
    if !(min.is_finite() && max.is_finite()) || max <= min {
        return (Vec::new(), Vec::new());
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
        let every: i64 = [1, 2, 5, 10, 20, 50]
            .into_iter()
            .find(|&e| decades.len().div_ceil(e as usize) <= target.max(2))
            .unwrap_or(100);
        let (major, mut minor): (Vec<f64>, Vec<f64>) = decades
            .iter()
            .partition(|t| (t.round() as i64).rem_euclid(every) == 0);
        if every == 1 {
            minor.extend(at(&[2, 3, 4, 5, 6, 7, 8, 9]));
        }
        return (major, minor);
    }
    let coarse = at(&[1, 2, 5]);
    let chosen = if coarse.len() >= 2 {
        coarse
    } else {
        at(&[1, 2, 3, 4, 5, 6, 7, 8, 9])
    };
    (chosen, Vec::new())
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
                let m = a.abs();
                // A positive value keeps a positive axis (and a negative a negative one).
                let (lo, hi) = if a > 0.0 {
                    (0.0, 1.5 * a)
                } else {
                    (1.5 * a, 0.0)
                };
                let _ = m;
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

/// Margins (pixels) around the plotting area of a [`Plot`]: left label area, bottom label
/// area, top and right.
pub const PLOT_LEFT: u32 = 78;
pub const PLOT_BOTTOM: u32 = 58;
pub const PLOT_TOP: u32 = 12;
pub const PLOT_RIGHT: u32 = 22;

/// Builds the axes of a chart over `x` and `y` (coordinates: values or their log10) on
/// `area`, with ticks, titles, a grid when asked and a frame just outside the plotting area,
/// and returns the chart to draw into. `underlay` is drawn first at the plotting area's
/// top-left corner, pixel for pixel (a heat map exactly the plotting area's size).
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
        .x_label_area_size(PLOT_BOTTOM)
        .y_label_area_size(PLOT_LEFT)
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
        img.blit(&screen, (xs.start, ys.start))?;
    }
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
        .axis_desc_style(text(LABEL_SIZE, INK))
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
                    chart.draw_series(DashedLineSeries::new(run.to_vec(), 12, 7, style))?;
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
    for n in &plot.notes {
        let p = pt(n.at);
        if ok(&p) {
            let at = plotting.map_coordinate(&p);
            screen.draw(&Text::new(
                n.text.clone(),
                (at.0 + n.offset.0, at.1 + n.offset.1),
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
            screen.draw(&PathElement::new(
                vec![(gx, cy), (gx + glyph, cy)],
                color(s.color).stroke_width(s.line),
            ))?;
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

    #[test]
    fn ticks_are_round_and_inside() {
        let t = nice_ticks(0.0, 4300.0, 8);
        assert_eq!(t.first(), Some(&0.0));
        assert!(t.iter().all(|&v| (0.0..=4300.0).contains(&v)));
        assert_eq!(t[1] - t[0], 500.0);
        let t = nice_ticks(-64.0, 64.0, 5);
        assert_eq!(t, vec![-60.0, -40.0, -20.0, 0.0, 20.0, 40.0, 60.0]);
        assert_eq!(tick_label(0.5, &[0.0, 0.5, 1.0]), "0.5");
        assert_eq!(tick_label(-0.0, &[0.0, 0.5, 1.0]), "0.0");
        assert_eq!(tick_label(20.0, &[0.0, 20.0]), "20");
    }

    #[test]
    fn log_ticks_label_decades_and_mark_the_multiples_between() {
        let (major, minor) = log_ticks(-3.0, 3f64.log10(), 6);
        let labels: Vec<String> = major.iter().map(|&t| power_label(t)).collect();
        assert_eq!(labels, ["0.001", "0.01", "0.1", "1"]);
        assert_eq!(
            minor.len(),
            3 * 8 + 2,
            "2..9 in three decades, then 2 and 3"
        );
        let (major, minor) = log_ticks(-12.0, 0.0, 8);
        assert!(major.iter().all(|t| t.round() as i64 % 2 == 0) && minor.len() == 6);
        let (major, _) = log_ticks(0.2, 1.5, 6);
        let labels: Vec<String> = major.iter().map(|&t| power_label(t)).collect();
        assert_eq!(labels, ["2", "5", "10", "20"]);
        assert_eq!(power_label(-12.0), "1e-12");
        assert_eq!(power_label(4f64.log10() + 5.0), "4e5");
        assert_eq!(power_label(0.999_999_999_9), "10");
    }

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
    fn the_extension_picks_the_format() {
        assert_eq!(Format::of_path(Path::new("a.SVG")).unwrap(), Format::Svg);
        assert_eq!(Format::of_path(Path::new("a/b.png")).unwrap(), Format::Png);
        assert_eq!(
            Format::of_path(Path::new("/dev/stdout")).unwrap(),
            Format::Png
        );
        for bad in ["a.jpg", "a.pdf"] {
            let e = Format::of_path(Path::new(bad)).unwrap_err().to_string();
            assert!(e.contains(".svg or .png"), "{e}");
        }
    }

    #[test]
    fn base64_matches_the_rfc_examples() {
        assert_eq!(base64(b"foob"), "Zm9vYg==");
        assert_eq!(base64(b"fooba"), "Zm9vYmE=");
        assert_eq!(base64(b"foobar"), "Zm9vYmFy");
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
