//! An RGB pixel buffer with the few drawing primitives the plots need (rectangles, lines,
//! discs, text from an embedded 8x8 bitmap font) and PNG encoding.

use crate::error::Result;

/// An RGB colour.
pub type Rgb = [u8; 3];

/// Width and height of one glyph of the embedded font, in pixels at scale 1.
pub const GLYPH: usize = 8;

/// An 8-bit RGB image, row-major, top row first.
#[derive(Clone, Debug, PartialEq)]
pub struct Raster {
    width: usize,
    height: usize,
    data: Vec<u8>,
}

impl Raster {
    /// An image filled with one colour.
    pub fn new(width: usize, height: usize, fill: Rgb) -> Raster {
        let mut data = Vec::with_capacity(width * height * 3);
        for _ in 0..width * height {
            data.extend_from_slice(&fill);
        }
        Raster {
            width,
            height,
            data,
        }
    }

    pub fn width(&self) -> usize {
        self.width
    }

    pub fn height(&self) -> usize {
        self.height
    }

    /// The raw RGB bytes, top row first.
    pub fn data(&self) -> &[u8] {
        &self.data
    }

    pub fn data_mut(&mut self) -> &mut [u8] {
        &mut self.data
    }

    /// The colour at (x, y), or None outside the image.
    pub fn get(&self, x: usize, y: usize) -> Option<Rgb> {
        if x >= self.width || y >= self.height {
            return None;
        }
        let i = (y * self.width + x) * 3;
        Some([self.data[i], self.data[i + 1], self.data[i + 2]])
    }

    /// Sets a pixel; coordinates outside the image are ignored.
    pub fn put(&mut self, x: i64, y: i64, c: Rgb) {
        if x < 0 || y < 0 || x >= self.width as i64 || y >= self.height as i64 {
            return;
        }
        let i = (y as usize * self.width + x as usize) * 3;
        self.data[i..i + 3].copy_from_slice(&c);
    }

    /// Fills the rectangle [x0, x0+w) x [y0, y0+h), clipped to the image.
    pub fn fill_rect(&mut self, x0: i64, y0: i64, w: i64, h: i64, c: Rgb) {
        let xa = x0.max(0);
        let ya = y0.max(0);
        let xb = (x0 + w).min(self.width as i64);
        let yb = (y0 + h).min(self.height as i64);
        for y in ya..yb {
            for x in xa..xb {
                self.put(x, y, c);
            }
        }
    }

    /// Outline of a rectangle, one pixel wide.
    pub fn stroke_rect(&mut self, x0: i64, y0: i64, w: i64, h: i64, c: Rgb) {
        self.line(x0, y0, x0 + w - 1, y0, c);
        self.line(x0, y0 + h - 1, x0 + w - 1, y0 + h - 1, c);
        self.line(x0, y0, x0, y0 + h - 1, c);
        self.line(x0 + w - 1, y0, x0 + w - 1, y0 + h - 1, c);
    }

    /// A one-pixel line (Bresenham), clipped to the image.
    pub fn line(&mut self, x0: i64, y0: i64, x1: i64, y1: i64, c: Rgb) {
        let dx = (x1 - x0).abs();
        let dy = -(y1 - y0).abs();
        let sx = if x0 < x1 { 1 } else { -1 };
        let sy = if y0 < y1 { 1 } else { -1 };
        let (mut x, mut y, mut err) = (x0, y0, dx + dy);
        // Bounded by the longer side so that huge off-image coordinates cannot loop for long.
        for _ in 0..=(dx.max(-dy) as usize).min(1 << 16) {
            self.put(x, y, c);
            if x == x1 && y == y1 {
                break;
            }
            let e2 = 2 * err;
            if e2 >= dy {
                err += dy;
                x += sx;
            }
            if e2 <= dx {
                err += dx;
                y += sy;
            }
        }
    }

    /// A filled disc of radius `r` pixels centred at (cx, cy).
    pub fn disc(&mut self, cx: f64, cy: f64, r: f64, c: Rgb) {
        let r2 = r * r;
        let (xa, xb) = ((cx - r).floor() as i64, (cx + r).ceil() as i64);
        let (ya, yb) = ((cy - r).floor() as i64, (cy + r).ceil() as i64);
        for y in ya..=yb {
            for x in xa..=xb {
                let dx = x as f64 + 0.5 - cx;
                let dy = y as f64 + 0.5 - cy;
                if dx * dx + dy * dy <= r2 {
                    self.put(x, y, c);
                }
            }
        }
    }

    /// Draws ASCII text with its top-left corner at (x, y), each glyph `scale` times 8 pixels.
    /// Characters outside printable ASCII are drawn as '?'.
    pub fn text(&mut self, x: i64, y: i64, s: &str, scale: usize, c: Rgb) {
        let scale = scale.max(1) as i64;
        for (k, ch) in s.chars().enumerate() {
            let code = if ch.is_ascii() && !ch.is_ascii_control() {
                ch as usize
            } else {
                '?' as usize
            };
            let glyph = font8x8::legacy::BASIC_LEGACY[code];
            let gx = x + k as i64 * GLYPH as i64 * scale;
            for (row, bits) in glyph.iter().enumerate() {
                for col in 0..GLYPH {
                    // font8x8 stores the leftmost pixel in the lowest bit.
                    if bits & (1 << col) != 0 {
                        self.fill_rect(
                            gx + col as i64 * scale,
                            y + row as i64 * scale,
                            scale,
                            scale,
                            c,
                        );
                    }
                }
            }
        }
    }

    /// Width in pixels of `s` drawn at `scale`.
    pub fn text_width(s: &str, scale: usize) -> i64 {
        (s.chars().count() * GLYPH * scale.max(1)) as i64
    }

    /// Draws text rotated a quarter turn anticlockwise (reading bottom to top), with the
    /// top-left of its bounding box at (x, y).
    pub fn text_vertical(&mut self, x: i64, y: i64, s: &str, scale: usize, c: Rgb) {
        let w = Raster::text_width(s, scale);
        let h = (GLYPH * scale.max(1)) as i64;
        let mut tmp = Raster::new(w as usize, h as usize, [0, 0, 0]);
        tmp.text(0, 0, s, scale, [255, 255, 255]);
        for ty in 0..h {
            for tx in 0..w {
                if tmp.get(tx as usize, ty as usize) == Some([255, 255, 255]) {
                    self.put(x + ty, y + (w - 1 - tx), c);
                }
            }
        }
    }

    /// Copies `src` into this image with its top-left corner at (x0, y0).
    pub fn blit(&mut self, src: &Raster, x0: i64, y0: i64) {
        for y in 0..src.height {
            for x in 0..src.width {
                if let Some(c) = src.get(x, y) {
                    self.put(x0 + x as i64, y0 + y as i64, c);
                }
            }
        }
    }

    /// The image as PNG bytes (8-bit RGB, adaptive filtering, high compression).
    pub fn to_png(&self) -> Result<Vec<u8>> {
        let mut out = Vec::new();
        {
            let mut enc = png::Encoder::new(&mut out, self.width as u32, self.height as u32);
            enc.set_color(png::ColorType::Rgb);
            enc.set_depth(png::BitDepth::Eight);
            enc.set_compression(png::Compression::High);
            let mut writer = enc.write_header()?;
            writer.write_image_data(&self.data)?;
            writer.finish()?;
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_sets_pixels_inside_its_box_only() {
        let mut r = Raster::new(40, 12, [0, 0, 0]);
        r.text(2, 2, "1", 1, [255, 0, 0]);
        let mut lit = 0;
        for y in 0..12 {
            for x in 0..40 {
                if r.get(x, y) == Some([255, 0, 0]) {
                    lit += 1;
                    assert!((2..10).contains(&x) && (2..10).contains(&y));
                }
            }
        }
        assert!(lit > 5);
    }

    #[test]
    fn png_has_signature_and_size() {
        let r = Raster::new(7, 5, [10, 20, 30]);
        let png = r.to_png().unwrap();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
        // IHDR width and height, big-endian, right after the chunk header.
        assert_eq!(u32::from_be_bytes(png[16..20].try_into().unwrap()), 7);
        assert_eq!(u32::from_be_bytes(png[20..24].try_into().unwrap()), 5);
    }

    #[test]
    fn line_reaches_both_ends() {
        let mut r = Raster::new(10, 10, [0, 0, 0]);
        r.line(1, 8, 8, 2, [9, 9, 9]);
        assert_eq!(r.get(1, 8), Some([9, 9, 9]));
        assert_eq!(r.get(8, 2), Some([9, 9, 9]));
    }
}
