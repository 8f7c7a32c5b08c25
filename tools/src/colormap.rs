//! Colour maps for concentration plots: the paper's grey scale and two perceptual maps.
//!
//! Every map takes the small-particle fraction c in [0, 1] and returns dark for pure small
//! (c = 1) and light for pure big (c = 0), as in the paper's space-time plots.

use serde::Serialize;

use crate::raster::Rgb;

/// Colour used where a cell holds no data (an empty slice, or outside the recorded span).
pub const NO_DATA: Rgb = [178, 34, 52];

/// The colour map of a concentration plot.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Colormap {
    /// Grey levels from near black (pure small) to near white (pure big), as in the paper.
    #[default]
    Gray,
    /// Perceptually uniform, dark violet (small) to yellow (big).
    Viridis,
    /// Perceptually uniform and colour-blind safe, dark blue (small) to yellow (big).
    Cividis,
}

impl Colormap {
    /// Colour of small-particle fraction `c`; NaN gives [`NO_DATA`].
    pub fn color(self, c: f64) -> Rgb {
        if c.is_nan() {
            return NO_DATA;
        }
        let t = 1.0 - c.clamp(0.0, 1.0);
        match self {
            Colormap::Gray => {
                // Not full black/white, so that the plot frame and markers stay visible.
                let g = (16.0 + t * (240.0 - 16.0)).round() as u8;
                [g, g, g]
            }
            Colormap::Viridis => to_rgb(colorous::VIRIDIS.eval_continuous(t)),
            Colormap::Cividis => to_rgb(colorous::CIVIDIS.eval_continuous(t)),
        }
    }
}

fn to_rgb(c: colorous::Color) -> Rgb {
    [c.r, c.g, c.b]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn luminance(c: Rgb) -> f64 {
        0.2126 * c[0] as f64 + 0.7152 * c[1] as f64 + 0.0722 * c[2] as f64
    }

    #[test]
    fn every_map_is_dark_for_small_and_light_for_big() {
        for map in [Colormap::Gray, Colormap::Viridis, Colormap::Cividis] {
            let mut last = -1.0;
            for k in 0..=10 {
                // Decreasing c must give increasing luminance.
                let lum = luminance(map.color(1.0 - k as f64 / 10.0));
                assert!(lum > last, "{map:?} not monotone at step {k}");
                last = lum;
            }
        }
    }

    #[test]
    fn nan_is_marked() {
        assert_eq!(Colormap::Gray.color(f64::NAN), NO_DATA);
    }
}
