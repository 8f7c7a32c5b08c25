//! Dominant axial wavelength of the band pattern, from the power spectrum of the
//! concentration profile.
//!
//! The profile's departure from its mean (empty slices count as no departure) is Fourier
//! transformed; the wavelength is the axial length divided by the mode number of the
//! strongest non-zero mode, refined by a parabola through the peak and its neighbours.
//! Periodic runs use the profile as it is, whose modes are exactly periodic; capped runs
//! use a Hann window and zero padding to four times the length, since their pattern need
//! not fit a whole number of periods (an odd band count gives half-integer modes). Spectra
//! of several profiles can be averaged before the peak is taken, which is how a time
//! window's wavelength is found.

use std::sync::Arc;

use rustfft::num_complex::Complex;
use rustfft::{Fft, FftPlanner};
use serde::Serialize;

use crate::error::Result;
use crate::scene::AxialGrid;

/// The strongest axial mode of a profile or of an averaged spectrum.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Wavelength {
    /// Length of one period of the pattern (a pair of bands), in small-particle diameters.
    pub wavelength: f64,
    /// Periods per cylinder length.
    pub mode: f64,
    /// Share of the spectrum's power in the peak bin, a measure of regularity.
    pub peak_share: f64,
}

/// Accumulates power spectra of profiles on one axial grid.
pub struct SpectrumAccumulator {
    grid: AxialGrid,
    padded: usize,
    fft: Arc<dyn Fft<f64>>,
    window: Vec<f64>,
    buffer: Vec<Complex<f64>>,
    scratch: Vec<Complex<f64>>,
    power: Vec<f64>,
    count: usize,
}

impl std::fmt::Debug for SpectrumAccumulator {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SpectrumAccumulator")
            .field("grid", &self.grid)
            .field("count", &self.count)
            .finish_non_exhaustive()
    }
}

impl SpectrumAccumulator {
    pub fn new(grid: AxialGrid) -> SpectrumAccumulator {
        let n = grid.n_slices;
        let padded = if grid.periodic { n } else { 4 * n };
        let fft = FftPlanner::new().plan_fft_forward(padded);
        let window = (0..n)
            .map(|i| {
                if grid.periodic {
                    1.0
                } else {
                    let x = (i as f64 + 0.5) / n as f64;
                    0.5 - 0.5 * (2.0 * std::f64::consts::PI * x).cos()
                }
            })
            .collect();
        let scratch = vec![Complex::default(); fft.get_inplace_scratch_len()];
        SpectrumAccumulator {
            grid,
            padded,
            fft,
            window,
            buffer: vec![Complex::default(); padded],
            scratch,
            power: vec![0.0; padded / 2 + 1],
            count: 0,
        }
    }

    /// Adds the power spectrum of one profile.
    pub fn add(&mut self, c: &[f64]) -> Result<()> {
        self.grid.check(c)?;
        let Some(mean) = crate::bands::profile_mean(c) else {
            return Ok(());
        };
        for (k, z) in self.buffer.iter_mut().enumerate() {
            let v = c.get(k).copied().unwrap_or(f64::NAN);
            let d = if v.is_finite() { v - mean } else { 0.0 };
            *z = Complex::new(d * self.window.get(k).copied().unwrap_or(0.0), 0.0);
        }
        self.fft
            .process_with_scratch(&mut self.buffer, &mut self.scratch);
        for (p, z) in self.power.iter_mut().zip(&self.buffer) {
            *p += z.norm_sqr();
        }
        self.count += 1;
        Ok(())
    }

    /// Number of profiles added since the last reset.
    pub fn count(&self) -> usize {
        self.count
    }

    /// Forgets the profiles added so far.
    pub fn reset(&mut self) {
        self.power.iter_mut().for_each(|p| *p = 0.0);
        self.count = 0;
    }

    /// The strongest mode of the averaged spectrum, None if nothing was added or the
    /// profiles were flat.
    pub fn dominant(&self) -> Option<Wavelength> {
        if self.count == 0 {
            return None;
        }
        let p = &self.power;
        let total: f64 = p[1..].iter().sum();
        if total.is_nan() || total <= 0.0 {
            return None;
        }
        // Ignore the lowest bins of padded spectra: they hold the window's own leakage of
        // the mean, not a pattern longer than the cylinder.
        let lo = if self.grid.periodic { 1 } else { 4 };
        let hi = p.len() - 1;
        if lo >= hi {
            return None;
        }
        let (k, &peak) = p[lo..hi]
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.total_cmp(b.1))
            .map(|(i, v)| (i + lo, v))?;
        let (a, b) = (p[k - 1], p[k + 1]);
        let denom = a - 2.0 * peak + b;
        let delta = if denom < 0.0 {
            (0.5 * (a - b) / denom).clamp(-0.5, 0.5)
        } else {
            0.0
        };
        let scale = self.padded as f64 / self.grid.n_slices as f64;
        let mode = (k as f64 + delta) / scale;
        Some(Wavelength {
            wavelength: self.grid.length() / mode,
            mode,
            peak_share: peak / total,
        })
    }
}

/// The dominant wavelength of one profile.
pub fn dominant_wavelength(c: &[f64], grid: &AxialGrid) -> Result<Option<Wavelength>> {
    let mut acc = SpectrumAccumulator::new(*grid);
    acc.add(c)?;
    Ok(acc.dominant())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square(n: usize, periods: f64, phase: f64) -> Vec<f64> {
        (0..n)
            .map(|i| {
                let x = (i as f64 + 0.5) / n as f64 * periods + phase;
                if x.fract() < 0.5 { 0.9 } else { 0.1 }
            })
            .collect()
    }

    #[test]
    fn eight_periodic_bands_have_wavelength_a_quarter_of_the_length() {
        let g = AxialGrid::new(-64.0, 0.4, 320, true).unwrap();
        let w = dominant_wavelength(&square(320, 4.0, 0.3), &g)
            .unwrap()
            .unwrap();
        assert!((w.wavelength - 32.0).abs() < 0.5, "{w:?}");
        assert!(w.peak_share > 0.5);
    }

    #[test]
    fn capped_odd_pattern_gets_half_integer_mode() {
        // Seven equal bands: 3.5 periods in the length.
        let g = AxialGrid::new(-70.0, 0.5, 280, false).unwrap();
        let w = dominant_wavelength(&square(280, 3.5, 0.5), &g)
            .unwrap()
            .unwrap();
        assert!((w.mode - 3.5).abs() < 0.15, "{w:?}");
        assert!((w.wavelength - 40.0).abs() < 2.0, "{w:?}");
    }

    #[test]
    fn flat_or_empty_profile_has_none() {
        let g = AxialGrid::new(0.0, 1.0, 64, true).unwrap();
        assert!(dominant_wavelength(&[0.3; 64], &g).unwrap().is_none());
        assert!(dominant_wavelength(&[f64::NAN; 64], &g).unwrap().is_none());
    }

    #[test]
    fn averaging_keeps_the_common_mode() {
        let g = AxialGrid::new(0.0, 1.0, 128, true).unwrap();
        let mut acc = SpectrumAccumulator::new(g);
        for phase in [0.0, 0.1, 0.2, 0.7] {
            acc.add(&square(128, 3.0, phase)).unwrap();
        }
        assert_eq!(acc.count(), 4);
        let w = acc.dominant().unwrap();
        assert!((w.mode - 3.0).abs() < 0.1, "{w:?}");
        acc.reset();
        assert!(acc.dominant().is_none());
    }
}
