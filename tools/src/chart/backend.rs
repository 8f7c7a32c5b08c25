//! The drawing backend of every chart: plotters' SVG or bitmap backend behind one type, and
//! the SVG's embedded bitmaps (a heat map or a render blitted onto the canvas becomes a PNG
//! `<image>` element in the SVG, pixel for pixel).

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters_backend::{BackendColor, BackendCoord, BackendTextStyle, DrawingErrorKind};

use super::{Format, PAPER, color, register_fonts};
use crate::error::{Result, ToolsError};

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
