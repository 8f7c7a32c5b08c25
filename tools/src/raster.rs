//! An RGB pixel buffer: the space-time plot's cells and the renderer's image, drawn onto a
//! chart ([`crate::chart`]) pixel for pixel or encoded as PNG alone.

use crate::error::Result;

/// An RGB colour.
pub type Rgb = [u8; 3];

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

    /// An image of `data` (RGB, row-major, top row first), which must hold `width` x
    /// `height` pixels.
    pub fn from_rgb(width: usize, height: usize, data: Vec<u8>) -> Result<Raster> {
        if width.checked_mul(height).and_then(|n| n.checked_mul(3)) != Some(data.len()) {
            return Err(crate::ToolsError::InvalidInput(format!(
                "{} bytes are not a {width} x {height} RGB image",
                data.len()
            )));
        }
        Ok(Raster {
            width,
            height,
            data,
        })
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

    /// The image as PNG bytes (8-bit RGB), with `dpi` in its pHYs chunk when given.
    pub fn to_png(&self, dpi: Option<f64>) -> Result<Vec<u8>> {
        crate::chart::encode_png(self.width as u32, self.height as u32, &self.data, dpi)
    }

    /// Draws the image, one pixel per layout pixel, with its top-left corner at `pos` of
    /// `area`.
    pub fn blit(&self, area: &crate::chart::Canvas, pos: (i32, i32)) -> Result<()> {
        self.blit_over(area, pos, (self.width as u32, self.height as u32))
    }

    /// Draws the image stretched over `footprint` layout pixels from `pos` of `area` (each
    /// pixel a block: cells stay cells).
    pub fn blit_over(
        &self,
        area: &crate::chart::Canvas,
        pos: (i32, i32),
        footprint: (u32, u32),
    ) -> Result<()> {
        area.draw(&crate::chart::RasterElement {
            pos,
            footprint,
            img: self,
        })?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn png_has_signature_and_size() {
        let r = Raster::new(7, 5, [10, 20, 30]);
        let png = r.to_png(None).unwrap();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
        // IHDR width and height, big-endian, right after the chunk header.
        assert_eq!(u32::from_be_bytes(png[16..20].try_into().unwrap()), 7);
        assert_eq!(u32::from_be_bytes(png[20..24].try_into().unwrap()), 5);
    }
}
