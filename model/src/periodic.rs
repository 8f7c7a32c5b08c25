//! The periodic axis of a drum with periodic ends (paper Sec. II: the cylinder's axis y is
//! periodic of length L): the minimum image of a separation, and the wrap of a position back
//! into `[-L/2, L/2)`. Every use in the crate (the neighbour search, the pair pass, the
//! rebuild trigger, the drift, the diagnostics) goes through these functions.

use crate::real::Real;

/// Minimum-image separation along a periodic axis of length `period` (`half` = period/2),
/// for separations already within one period.
#[inline(always)]
pub fn min_image<R: Real>(d: R, period: R, half: R) -> R {
    if d > half {
        d - period
    } else if d < -half {
        d + period
    } else {
        d
    }
}

/// [`min_image`] computed without branches: both candidates, then a selection. The same
/// value (the test below checks every case bit for bit); loops over many separations that
/// should stay vector code (the neighbour search's probes) use this form, while the pair
/// pass's scan, whose branch is almost never taken and well predicted, is faster with the
/// branches of [`min_image`].
#[inline(always)]
pub(crate) fn min_image_select<R: Real>(d: R, period: R, half: R) -> R {
    let (down, up) = (d - period, d + period);
    let d = if d > half { down } else { d };
    if d < -half { up } else { d }
}

/// A coordinate that a drift of less than one period took out of `[-half, half)`, put back.
#[inline(always)]
pub(crate) fn wrap<R: Real>(y: R, period: R, half: R) -> R {
    if y >= half {
        y - period
    } else if y < -half {
        y + period
    } else {
        y
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    #[test]
    fn both_minimum_images_agree_bit_for_bit() {
        let mut rng = Rng::new(9);
        for _ in 0..10_000 {
            let period = 1.0 + 200.0 * rng.uniform();
            let d = period * (2.0 * rng.uniform() - 1.0);
            for d in [d, 0.5 * period, -0.5 * period, 0.0] {
                let (a, b) = (
                    min_image(d, period, 0.5 * period),
                    min_image_select(d, period, 0.5 * period),
                );
                assert_eq!(a.to_bits(), b.to_bits(), "d {d}, period {period}");
                let (a, b) = (
                    min_image(d as f32, period as f32, 0.5 * period as f32),
                    min_image_select(d as f32, period as f32, 0.5 * period as f32),
                );
                assert_eq!(a.to_bits(), b.to_bits(), "f32 d {d}, period {period}");
            }
        }
    }

    #[test]
    fn a_wrapped_coordinate_lands_in_the_half_open_period() {
        let (period, half) = (12.0, 6.0);
        assert_eq!(wrap(6.0, period, half), -6.0);
        assert_eq!(wrap(-6.0, period, half), -6.0);
        assert_eq!(wrap(-6.5, period, half), 5.5);
        assert_eq!(wrap(5.9, period, half), 5.9);
    }
}
