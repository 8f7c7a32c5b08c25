//! What the analyses know about a run without reading its file: the container's geometry,
//! the axial slicing of the concentration profiles, and the two particle species.
//!
//! Coordinates follow the simulation: cylinder axis along y with y in [-L/2, L/2], gravity
//! along -z, the drum turning so that the wall rises on the +x side. Lengths are in units
//! of the small-particle diameter.

use serde::Serialize;

use crate::error::{Result, ToolsError, invalid_param};

/// The two particle species of the binary mixture.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Species {
    Small,
    Big,
}

impl Species {
    /// The other species.
    pub fn other(self) -> Species {
        match self {
            Species::Small => Species::Big,
            Species::Big => Species::Small,
        }
    }

    /// Species from the file's code (0 small, 1 big).
    pub fn from_code(code: u32) -> Result<Species> {
        match code {
            0 => Ok(Species::Small),
            1 => Ok(Species::Big),
            other => Err(ToolsError::InvalidInput(format!(
                "unknown species code {other}"
            ))),
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Species::Small => "small",
            Species::Big => "big",
        }
    }
}

/// The cylinder: length and diameter in small-particle diameters, ends periodic or capped.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Container {
    pub length: f64,
    pub diameter: f64,
    pub periodic: bool,
}

impl Container {
    pub fn new(length: f64, diameter: f64, periodic: bool) -> Result<Container> {
        if !(length.is_finite() && length > 0.0) {
            return Err(invalid_param("length", format!("{length} is not positive")));
        }
        if !(diameter.is_finite() && diameter > 0.0) {
            return Err(invalid_param(
                "diameter",
                format!("{diameter} is not positive"),
            ));
        }
        Ok(Container {
            length,
            diameter,
            periodic,
        })
    }

    pub fn radius(&self) -> f64 {
        self.diameter / 2.0
    }
}

/// The axial slicing of a concentration profile: `n_slices` slices of `slice_width`
/// starting at `y_min`; periodic when the cylinder ends are periodic.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct AxialGrid {
    pub y_min: f64,
    pub slice_width: f64,
    pub n_slices: usize,
    pub periodic: bool,
}

impl AxialGrid {
    pub fn new(y_min: f64, slice_width: f64, n_slices: usize, periodic: bool) -> Result<AxialGrid> {
        if !(slice_width.is_finite() && slice_width > 0.0) {
            return Err(invalid_param(
                "slice_width",
                format!("{slice_width} is not positive"),
            ));
        }
        if n_slices < 2 {
            return Err(invalid_param(
                "n_slices",
                format!("{n_slices} slices; a profile needs at least 2"),
            ));
        }
        if !y_min.is_finite() {
            return Err(invalid_param("y_min", "not finite"));
        }
        Ok(AxialGrid {
            y_min,
            slice_width,
            n_slices,
            periodic,
        })
    }

    /// The grid spanning a container's whole length in `n_slices` equal slices.
    pub fn spanning(container: &Container, n_slices: usize) -> Result<AxialGrid> {
        AxialGrid::new(
            -container.length / 2.0,
            container.length / n_slices.max(1) as f64,
            n_slices,
            container.periodic,
        )
    }

    /// Total axial length covered by the slices.
    pub fn length(&self) -> f64 {
        self.slice_width * self.n_slices as f64
    }

    /// Axial position of the centre of slice `i`.
    pub fn centre(&self, i: usize) -> f64 {
        self.y_min + (i as f64 + 0.5) * self.slice_width
    }

    /// Axial position at fractional slice coordinate `s` (0 = `y_min`), wrapped into the
    /// grid for periodic runs.
    pub fn position(&self, s: f64) -> f64 {
        let y = self.y_min + s * self.slice_width;
        if self.periodic { self.wrap(y) } else { y }
    }

    /// `y` brought into [y_min, y_min + length) (periodic images).
    pub fn wrap(&self, y: f64) -> f64 {
        let l = self.length();
        self.y_min + (y - self.y_min).rem_euclid(l)
    }

    /// Signed axial distance from `a` to `b`, the shortest periodic image for periodic runs.
    pub fn displacement(&self, a: f64, b: f64) -> f64 {
        let d = b - a;
        if self.periodic {
            let l = self.length();
            d - l * (d / l).round()
        } else {
            d
        }
    }

    /// Checks that a profile has one value per slice.
    pub fn check(&self, fractions: &[f64]) -> Result<()> {
        if fractions.len() != self.n_slices {
            return Err(ToolsError::InvalidInput(format!(
                "profile has {} slices, the grid {}",
                fractions.len(),
                self.n_slices
            )));
        }
        Ok(())
    }
}

/// One recorded configuration: per-particle positions, diameters and species.
#[derive(Clone, Copy, Debug)]
pub struct FrameView<'a> {
    pub positions: &'a [[f64; 3]],
    pub diameters: &'a [f64],
    pub species: &'a [Species],
}

impl FrameView<'_> {
    /// Checks that the three per-particle arrays have the same length.
    pub fn check(&self) -> Result<()> {
        let n = self.positions.len();
        if self.diameters.len() != n || self.species.len() != n {
            return Err(ToolsError::InvalidInput(format!(
                "{} positions, {} diameters, {} species",
                n,
                self.diameters.len(),
                self.species.len()
            )));
        }
        Ok(())
    }

    pub fn len(&self) -> usize {
        self.positions.len()
    }

    pub fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }
}
