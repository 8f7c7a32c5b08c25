//! The drawing backend of every chart: plotters' SVG or bitmap backend behind one type, and
//! the SVG's embedded bitmaps (a heat map or a render blitted onto the canvas becomes a PNG
//! `<image>` element in the SVG, pixel for pixel).

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters_backend::{BackendColor, BackendCoord, BackendTextStyle, DrawingErrorKind};

use super::{Format, Layout, PAPER, color, register_fonts, text};
use crate::error::{Result, ToolsError};

/// Colour used by the SVG backend for the placeholder of a blitted bitmap.
const PLACEHOLDER: BackendColor = BackendColor {
    alpha: 1.0,
    rgb: (1, 2, 3),
};

enum Inner<'a> {
    Svg {
        svg: SVGBackend<'a>,
        /// SVG elements (images, texts) that replace the placeholders, in drawing order.
        inserts: &'a mut Vec<String>,
        mode: text::Mode,
        /// The glyphs the outlined texts use, defined once at the top.
        glyphs: &'a mut text::Glyphs,
    },
    Png {
        bmp: BitMapBackend<'a>,
        /// The canvas, layout pixels.
        canvas: (u32, u32),
        /// PNG pixels per layout pixel.
        scale: f64,
    },
}

/// The drawing backend of a chart: plotters' SVG or bitmap backend, one type for both so
/// that every chart is drawn by one non-generic function. Charts draw in layout pixels;
/// the bitmap backend draws them `scale` times larger (a printed chart's resolution).
pub struct Backend<'a>(Inner<'a>);

/// What a chart is drawn on.
pub type Canvas<'a> = DrawingArea<Backend<'a>, Shift>;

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

/// A style with its stroke width scaled (at least one pixel).
struct Scaled<'s, S>(&'s S, f64);

impl<S: plotters_backend::BackendStyle> plotters_backend::BackendStyle for Scaled<'_, S> {
    fn color(&self) -> BackendColor {
        self.0.color()
    }
    fn stroke_width(&self) -> u32 {
        ((self.0.stroke_width() as f64 * self.1).round() as u32).max(1)
    }
}

/// A layout coordinate in PNG pixels.
fn sc(p: BackendCoord, s: f64) -> BackendCoord {
    (
        (p.0 as f64 * s).round() as i32,
        (p.1 as f64 * s).round() as i32,
    )
}

/// `src` (RGB, `from` pixels) resampled to `to` pixels, nearest neighbour (cells stay cells).
fn resample(src: &[u8], from: (u32, u32), to: (u32, u32)) -> Vec<u8> {
    let (fw, fh) = (from.0 as usize, from.1 as usize);
    let (tw, th) = (to.0 as usize, to.1 as usize);
    let mut out = Vec::with_capacity(tw * th * 3);
    for y in 0..th {
        let sy = (y * fh / th.max(1)).min(fh.saturating_sub(1));
        for x in 0..tw {
            let sx = (x * fw / tw.max(1)).min(fw.saturating_sub(1));
            let i = (sy * fw + sx) * 3;
            out.extend_from_slice(&src[i..i + 3]);
        }
    }
    out
}

/// A rectangle in a colour no chart uses marks the place of an insert in the drawing
/// order; [`embed`] replaces it.
fn placeholder(
    svg: &mut SVGBackend,
    pos: BackendCoord,
) -> Result<(), DrawingErrorKind<std::io::Error>> {
    svg.draw_rect(pos, pos, &PLACEHOLDER, true).map_err(lift)
}

fn drawing_error(e: impl std::fmt::Display) -> DrawingErrorKind<std::io::Error> {
    DrawingErrorKind::DrawingError(std::io::Error::other(e.to_string()))
}

impl Backend<'_> {
    /// Draws `img` over `footprint` layout pixels at `pos`: in the PNG resampled to the
    /// pixels the footprint covers, in the SVG embedded as it is and stretched (so that a
    /// heat map's cells or a render's pixels are kept at any print size).
    pub fn blit_raster(
        &mut self,
        pos: BackendCoord,
        footprint: (u32, u32),
        img: &crate::raster::Raster,
    ) -> Result<(), DrawingErrorKind<std::io::Error>> {
        let size = (img.width() as u32, img.height() as u32);
        if size.0 == 0 || size.1 == 0 || footprint.0 == 0 || footprint.1 == 0 {
            return Ok(());
        }
        match &mut self.0 {
            Inner::Png { bmp, scale, .. } => {
                let at = sc(pos, *scale);
                let end = sc(
                    (pos.0 + footprint.0 as i32, pos.1 + footprint.1 as i32),
                    *scale,
                );
                let to = ((end.0 - at.0).max(1) as u32, (end.1 - at.1).max(1) as u32);
                if to == size {
                    bmp.blit_bitmap(at, size, img.data()).map_err(lift)
                } else {
                    bmp.blit_bitmap(at, to, &resample(img.data(), size, to))
                        .map_err(lift)
                }
            }
            Inner::Svg { svg, inserts, .. } => {
                let png = encode_png(size.0, size.1, img.data(), None)
                    .map_err(|e| DrawingErrorKind::DrawingError(std::io::Error::other(e)))?;
                inserts.push(format!(
                    "<image x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" preserveAspectRatio=\"none\" image-rendering=\"optimizeSpeed\" style=\"image-rendering:pixelated\" href=\"data:image/png;base64,{}\"/>",
                    pos.0,
                    pos.1,
                    footprint.0,
                    footprint.1,
                    base64(&png)
                ));
                placeholder(svg, pos)
            }
        }
    }
}

/// A [`Raster`](crate::raster::Raster) over a footprint of the canvas ([`Backend::blit_raster`]).
pub struct RasterElement<'r> {
    pub pos: BackendCoord,
    pub footprint: (u32, u32),
    pub img: &'r crate::raster::Raster,
}

impl<'r> plotters::element::PointCollection<'r, BackendCoord> for &'r RasterElement<'r> {
    type Point = &'r BackendCoord;
    type IntoIter = std::iter::Once<&'r BackendCoord>;
    fn point_iter(self) -> Self::IntoIter {
        std::iter::once(&self.pos)
    }
}

impl<'a> plotters::element::Drawable<Backend<'a>> for RasterElement<'_> {
    fn draw<I: Iterator<Item = BackendCoord>>(
        &self,
        mut points: I,
        backend: &mut Backend<'a>,
        _: (u32, u32),
    ) -> Result<(), DrawingErrorKind<std::io::Error>> {
        match points.next() {
            Some(pos) => backend.blit_raster(pos, self.footprint, self.img),
            None => Ok(()),
        }
    }
}

macro_rules! both {
    ($self:ident, $b:ident, $s:ident => $e:expr) => {
        match &mut $self.0 {
            Inner::Svg { svg: $b, .. } => {
                let $s = 1.0;
                $e.map_err(lift)
            }
            Inner::Png { bmp: $b, scale, .. } => {
                let $s = *scale;
                $e.map_err(lift)
            }
        }
    };
}

impl DrawingBackend for Backend<'_> {
    type ErrorType = std::io::Error;

    fn get_size(&self) -> (u32, u32) {
        match &self.0 {
            Inner::Svg { svg, .. } => svg.get_size(),
            Inner::Png { canvas, .. } => *canvas,
        }
    }
    fn ensure_prepared(&mut self) -> Result<(), DrawingErrorKind<std::io::Error>> {
        both!(self, b, _s => b.ensure_prepared())
    }
    fn present(&mut self) -> Result<(), DrawingErrorKind<std::io::Error>> {
        both!(self, b, _s => b.present())
    }
    fn draw_pixel(
        &mut self,
        p: BackendCoord,
        c: BackendColor,
    ) -> Result<(), DrawingErrorKind<std::io::Error>> {
        match &mut self.0 {
            Inner::Svg { svg, .. } => svg.draw_pixel(p, c).map_err(lift),
            Inner::Png { bmp, scale, .. } if *scale == 1.0 => bmp.draw_pixel(p, c).map_err(lift),
            Inner::Png { bmp, scale, .. } => {
                let (a, z) = (sc(p, *scale), sc((p.0 + 1, p.1 + 1), *scale));
                bmp.draw_rect(a, z, &c, true).map_err(lift)
            }
        }
    }
    fn draw_line<S: plotters_backend::BackendStyle>(
        &mut self,
        from: BackendCoord,
        to: BackendCoord,
        style: &S,
    ) -> Result<(), DrawingErrorKind<std::io::Error>> {
        both!(self, b, s => b.draw_line(sc(from, s), sc(to, s), &Scaled(style, s)))
    }
    fn draw_rect<S: plotters_backend::BackendStyle>(
        &mut self,
        a: BackendCoord,
        z: BackendCoord,
        style: &S,
        fill: bool,
    ) -> Result<(), DrawingErrorKind<std::io::Error>> {
        both!(self, b, s => b.draw_rect(sc(a, s), sc(z, s), &Scaled(style, s), fill))
    }
    fn draw_path<S: plotters_backend::BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        path: I,
        style: &S,
    ) -> Result<(), DrawingErrorKind<std::io::Error>> {
        both!(self, b, s => b.draw_path(path.into_iter().map(|p| sc(p, s)), &Scaled(style, s)))
    }
    fn draw_circle<S: plotters_backend::BackendStyle>(
        &mut self,
        c: BackendCoord,
        r: u32,
        style: &S,
        fill: bool,
    ) -> Result<(), DrawingErrorKind<std::io::Error>> {
        both!(self, b, s => b.draw_circle(
            sc(c, s),
            (r as f64 * s).round() as u32,
            &Scaled(style, s),
            fill
        ))
    }
    fn fill_polygon<S: plotters_backend::BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        vert: I,
        style: &S,
    ) -> Result<(), DrawingErrorKind<std::io::Error>> {
        both!(self, b, s => b.fill_polygon(vert.into_iter().map(|p| sc(p, s)), &Scaled(style, s)))
    }
    fn draw_text<S: BackendTextStyle>(
        &mut self,
        text: &str,
        style: &S,
        pos: BackendCoord,
    ) -> Result<(), DrawingErrorKind<std::io::Error>> {
        let color = style.color();
        if color.alpha == 0.0 || text.is_empty() {
            return Ok(());
        }
        let bold = matches!(style.style(), FontStyle::Bold);
        let deg = text::degrees(&style.transform());
        match &mut self.0 {
            Inner::Svg {
                svg,
                inserts,
                mode,
                glyphs,
            } => {
                let (r, g, b) = color.rgb;
                inserts.push(
                    text::svg(
                        text,
                        style.size(),
                        bold,
                        style.anchor(),
                        pos,
                        deg,
                        &format!("#{r:02X}{g:02X}{b:02X}"),
                        color.alpha,
                        *mode,
                        glyphs,
                    )
                    .map_err(drawing_error)?,
                );
                placeholder(svg, pos)
            }
            Inner::Png { bmp, scale, .. } => {
                let s = *scale;
                let run = text::shape(text, text::em_of(style.size()) * s, bold)
                    .map_err(drawing_error)?;
                let at = (pos.0 as f64 * s, pos.1 as f64 * s);
                let (w, h) = bmp.get_size();
                let mut failed = None;
                text::raster(&run, style.anchor(), at, deg, |x, y, c| {
                    if x < 0 || y < 0 || x >= w as i32 || y >= h as i32 || failed.is_some() {
                        return;
                    }
                    let px = BackendColor {
                        alpha: color.alpha * c as f64,
                        rgb: color.rgb,
                    };
                    if let Err(e) = bmp.draw_pixel((x, y), px) {
                        failed = Some(e);
                    }
                })
                .map_err(drawing_error)?;
                match failed {
                    Some(e) => Err(lift(e)),
                    None => Ok(()),
                }
            }
        }
    }
    fn estimate_text_size<S: BackendTextStyle>(
        &self,
        text: &str,
        style: &S,
    ) -> Result<(u32, u32), DrawingErrorKind<std::io::Error>> {
        let em = text::em_of(style.size());
        let run = text::shape(text, em, matches!(style.style(), FontStyle::Bold))
            .map_err(drawing_error)?;
        Ok((run.width.ceil() as u32, em.round() as u32))
    }
    fn blit_bitmap(
        &mut self,
        pos: BackendCoord,
        size: (u32, u32),
        src: &[u8],
    ) -> Result<(), DrawingErrorKind<std::io::Error>> {
        let img = crate::raster::Raster::from_rgb(size.0 as usize, size.1 as usize, src.to_vec())
            .map_err(|e| DrawingErrorKind::DrawingError(std::io::Error::other(e)))?;
        self.blit_raster(pos, size, &img)
    }
}

impl From<DrawingAreaErrorKind<std::io::Error>> for ToolsError {
    fn from(e: DrawingAreaErrorKind<std::io::Error>) -> ToolsError {
        ToolsError::Chart(e.to_string())
    }
}

/// Encodes 8-bit RGB pixels, top row first, as PNG; `dpi` goes into its pHYs chunk.
pub fn encode_png(width: u32, height: u32, rgb: &[u8], dpi: Option<f64>) -> Result<Vec<u8>> {
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, width, height);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        enc.set_compression(png::Compression::High);
        if let Some(dpi) = dpi {
            let ppm = (dpi / 0.0254).round() as u32;
            enc.set_pixel_dims(Some(png::PixelDimensions {
                xppu: ppm,
                yppu: ppm,
                unit: png::Unit::Meter,
            }));
        }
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

/// Replaces each placeholder rectangle, in drawing order, by its insert.
fn embed(svg: String, inserts: &[String]) -> String {
    let marker = "fill=\"#010203\"";
    let mut out = String::with_capacity(svg.len() + inserts.iter().map(String::len).sum::<usize>());
    let mut rest = svg.as_str();
    for insert in inserts {
        let Some(at) = rest.find(marker) else { break };
        let start = rest[..at].rfind('<').unwrap_or(at);
        let end = rest[at..].find("/>").map_or(rest.len(), |e| at + e + 2);
        out.push_str(&rest[..start]);
        out.push_str(insert);
        rest = &rest[end..];
    }
    out.push_str(rest);
    out
}

/// The page size of a printed SVG: plotters' `width`/`height` in pixels become points.
fn set_page(svg: String, layout: &Layout) -> String {
    if layout.is_screen() {
        return svg;
    }
    let (w, h) = layout.canvas;
    let from = format!("width=\"{w}\" height=\"{h}\"");
    let to = format!(
        "width=\"{:.3}pt\" height=\"{:.3}pt\"",
        layout.page_pt.0, layout.page_pt.1
    );
    svg.replacen(&from, &to, 1)
}

/// A chart in `format` whose screen layout is `size` layout pixels, printed as the
/// current [`Print`](super::Print) says ([`super::current_print`]): a white canvas of
/// [`Print::layout`](super::Print::layout)'s size handed to `paint`, then encoded.
pub fn draw(
    format: Format,
    size: (u32, u32),
    paint: impl FnOnce(&Canvas) -> Result<()>,
) -> Result<Vec<u8>> {
    let layout = super::current_print().layout(size)?;
    draw_layout(format, &layout, paint)
}

/// The chart as SVG, its texts as `mode` says.
fn svg_of(
    layout: &Layout,
    mode: text::Mode,
    paint: impl FnOnce(&Canvas) -> Result<()>,
) -> Result<String> {
    let mut svg = String::new();
    let mut inserts = Vec::new();
    let mut glyphs = text::Glyphs::default();
    {
        let backend = Backend(Inner::Svg {
            svg: SVGBackend::with_string(&mut svg, layout.canvas),
            inserts: &mut inserts,
            mode,
            glyphs: &mut glyphs,
        });
        let root = backend.into_drawing_area();
        root.fill(&color(PAPER))?;
        paint(&root)?;
        root.present()?;
    }
    let mut svg = embed(svg, &inserts);
    // The glyphs' definitions go first inside the root element.
    let defs = glyphs.defs()?;
    if let Some(open) = svg
        .find("<svg")
        .and_then(|at| svg[at..].find('>').map(|e| at + e + 1))
    {
        svg.insert_str(open, &format!("\n{defs}"));
    }
    Ok(set_page(svg, layout))
}

/// The PDF of a chart's SVG (texts as text): one page of the SVG's size, the fonts
/// embedded (the used glyphs of DejaVu Sans, the only fonts the converter is given).
fn pdf_of(svg: &str) -> Result<Vec<u8>> {
    use svg2pdf::usvg;
    let mut opt = usvg::Options::default();
    {
        let db = opt.fontdb_mut();
        db.load_font_data(dejavu::sans::regular().to_vec());
        db.load_font_data(dejavu::sans::bold().to_vec());
        db.set_sans_serif_family(text::FAMILY);
    }
    let tree = usvg::Tree::from_str(svg, &opt)
        .map_err(|e| ToolsError::Chart(format!("the chart's SVG does not parse: {e}")))?;
    svg2pdf::to_pdf(
        &tree,
        svg2pdf::ConversionOptions::default(),
        // usvg measures in CSS pixels, 96 per inch.
        svg2pdf::PageOptions { dpi: 96.0 },
    )
    .map_err(|e| ToolsError::Chart(format!("PDF conversion failed: {e}")))
}

/// [`draw`] on a given layout.
pub fn draw_layout(
    format: Format,
    layout: &Layout,
    paint: impl FnOnce(&Canvas) -> Result<()>,
) -> Result<Vec<u8>> {
    register_fonts();
    match format {
        Format::Svg => Ok(svg_of(layout, text::Mode::Outline, paint)?.into_bytes()),
        Format::Pdf => pdf_of(&svg_of(layout, text::Mode::Text, paint)?),
        Format::Png => {
            let (w, h) = layout.pixels;
            let mut buf = vec![255u8; w as usize * h as usize * 3];
            {
                let root = Backend(Inner::Png {
                    bmp: BitMapBackend::with_buffer(&mut buf, (w, h)),
                    canvas: layout.canvas,
                    scale: layout.scale,
                })
                .into_drawing_area();
                paint(&root)?;
                root.present()?;
            }
            encode_png(w, h, &buf, layout.dpi)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_matches_the_rfc_examples() {
        assert_eq!(base64(b"foob"), "Zm9vYg==");
        assert_eq!(base64(b"fooba"), "Zm9vYmE=");
        assert_eq!(base64(b"foobar"), "Zm9vYmFy");
    }
}
