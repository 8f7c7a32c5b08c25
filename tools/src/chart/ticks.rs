//! Axis coordinates and their ticks: a linear coordinate with explicit ticks for plotters,
//! round tick positions (1, 2, 5 times a power of ten), decades on log axes, and the labels.

use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint};
use plotters::prelude::*;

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
}
