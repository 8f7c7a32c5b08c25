//! Property tests of every size the tools compute from options (issue #34): at and past
//! the points where an unchecked product wraps (`usize::MAX`, 2^32 x 2^32, 2^63 x 2) a size
//! is refused with an error naming the option, never a panic or an allocation, and just
//! below its bound it is accepted.

use proptest::prelude::*;
use tools::ToolsError;
use tools::profile::{MAX_COLUMNS, ProfileParams, SurfaceAccumulator};
use tools::render::{MAX_PIXELS, MAX_SIDE as RENDER_SIDE, RenderParams};
use tools::scene::{AxialGrid, Container};
use tools::spacetime::{MAX_CELLS, MAX_SIDE, SpaceTimeAccumulator, SpaceTimeConfig};

/// Sides near every overflow point of a product of two `usize`s, and near the bounds.
fn side() -> impl Strategy<Value = usize> {
    prop_oneof![
        0usize..=4,
        (MAX_SIDE - 2)..=(MAX_SIDE + 2),
        (MAX_CELLS - 2)..=(MAX_CELLS + 2),
        ((1usize << 32) - 2)..=((1usize << 32) + 2),
        ((1usize << 63) - 2)..=((1usize << 63) + 2),
        (usize::MAX - 4)..=usize::MAX,
        any::<usize>(),
    ]
}

fn config(columns: usize, rows: usize) -> SpaceTimeConfig {
    SpaceTimeConfig {
        columns,
        rows,
        ..SpaceTimeConfig::new(0.0, 1.0)
    }
}

fn names(e: &ToolsError, option: &str) -> bool {
    e.to_string().contains(option)
}

proptest! {
    /// A space-time plot is accepted exactly when both sides are in 1..=MAX_SIDE and the
    /// product, computed exactly (u128), is within MAX_CELLS; a refusal names the option.
    #[test]
    fn spacetime_cells_are_checked_without_overflow(columns in side(), rows in side()) {
        let exact = columns as u128 * rows as u128;
        let ok = (1..=MAX_SIDE).contains(&columns)
            && (1..=MAX_SIDE).contains(&rows)
            && exact <= MAX_CELLS as u128;
        match config(columns, rows).cells() {
            Ok(n) => {
                prop_assert!(ok);
                prop_assert_eq!(n as u128, exact);
            }
            Err(e) => {
                prop_assert!(!ok);
                prop_assert!(names(&e, "columns") || names(&e, "rows"), "{}", e);
            }
        }
    }

    /// The accumulator refuses what `cells` refuses before allocating anything.
    #[test]
    fn spacetime_accumulator_refuses_instead_of_allocating(
        columns in (MAX_SIDE + 1)..=usize::MAX,
        rows in side(),
    ) {
        let grid = AxialGrid::new(-6.0, 1.0, 12, true).unwrap();
        let r = SpaceTimeAccumulator::new(config(columns, rows), grid);
        prop_assert!(r.is_err());
    }

    /// A render's size: each side in 8..=MAX_SIDE and the pixels, exactly, within
    /// MAX_PIXELS.
    #[test]
    fn render_sizes_are_checked_without_overflow(width in side(), height in side()) {
        let p = RenderParams { width, height: Some(height), ..RenderParams::default() };
        let exact = width as u128 * height as u128;
        let ok = (8..=RENDER_SIDE).contains(&width)
            && (8..=RENDER_SIDE).contains(&height)
            && exact <= MAX_PIXELS as u128;
        match p.check_size() {
            Ok(()) => prop_assert!(ok),
            Err(e) => {
                prop_assert!(!ok);
                prop_assert!(names(&e, "width") || names(&e, "height"), "{}", e);
            }
        }
    }

    /// A profile's columns: accepted exactly when ceil(D / bin_width) x ceil(L /
    /// axial_cell), computed exactly, is within MAX_COLUMNS; never a panic for any positive
    /// width, however small (the casts to usize used to saturate and the product to wrap).
    #[test]
    fn profile_columns_are_checked_without_overflow(
        bin_exp in -20.0f64..2.0,
        cell_exp in -20.0f64..2.0,
        diameter in 10.0f64..64.0,
        length in 4.0f64..2000.0,
    ) {
        let params = ProfileParams {
            bin_width: 10f64.powf(bin_exp),
            axial_cell: 10f64.powf(cell_exp),
            fit_fraction: 0.6,
        };
        let c = Container::new(length, diameter, true).unwrap();
        let nx = (diameter / params.bin_width).ceil().max(1.0);
        let ny = (length / params.axial_cell).ceil().max(1.0);
        let ok = nx * ny <= MAX_COLUMNS as f64;
        match params.grid(&c) {
            Ok((x, y)) => {
                prop_assert!(ok);
                prop_assert_eq!((x as f64, y as f64), (nx, ny));
            }
            Err(e) => {
                prop_assert!(!ok, "{}", e);
                prop_assert!(names(&e, "bin_width") || names(&e, "axial_cell"), "{}", e);
            }
        }
    }
}

/// The case of the issue: 2 columns across and 2^63 along the axis, whose product wraps to
/// a small number that passed the old check and then indexed out of bounds.
#[test]
fn a_profile_whose_product_wraps_is_refused() {
    let c = Container::new(12.0, 10.0, true).unwrap();
    let params = ProfileParams {
        bin_width: 5.0,
        axial_cell: 12.0 / 2f64.powi(63),
        fit_fraction: 0.6,
    };
    let e = SurfaceAccumulator::new(c, params).unwrap_err();
    assert!(e.to_string().contains("axial_cell"), "{e}");
}

/// At the bound exactly: MAX_COLUMNS columns across a unit-long drum are accepted (the
/// check only, nothing allocated), one more is refused.
#[test]
fn profile_columns_at_the_bound() {
    let c = Container::new(1.0, MAX_COLUMNS as f64, true).unwrap();
    let at = ProfileParams {
        bin_width: 1.0,
        axial_cell: 1.0,
        fit_fraction: 0.6,
    };
    assert_eq!(at.grid(&c).unwrap(), (MAX_COLUMNS as usize, 1));
    let past = Container::new(1.0, MAX_COLUMNS as f64 + 1.0, true).unwrap();
    assert!(at.grid(&past).is_err());
}

#[test]
fn spacetime_cells_at_the_bound() {
    assert_eq!(
        config(MAX_SIDE, MAX_CELLS / MAX_SIDE).cells().unwrap(),
        MAX_CELLS
    );
    assert!(config(MAX_SIDE, MAX_CELLS / MAX_SIDE + 1).cells().is_err());
    assert!(config(1 << 63, 2).cells().is_err());
    assert!(config(1 << 32, 1 << 32).cells().is_err());
    assert!(config(usize::MAX, usize::MAX).cells().is_err());
}
