//! What the band tracker reports: tracks, their lineage, count changes, the sampled
//! timeline and the drift windows ([`TrackingReport`]), and its Table I view
//! ([`BandSummary`]).

use serde::Serialize;

use super::TrackerParams;
use crate::bands::Band;
use crate::scene::{AxialGrid, Species};
use crate::wavelength::Wavelength;

/// A band with the id of the track it belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct TrackedBand {
    pub id: u32,
    #[serde(flatten)]
    pub band: Band,
}

/// Where a band was and what it looked like at one time.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct BandState {
    pub turn: f64,
    pub centre: f64,
    pub width: f64,
    pub purity: f64,
}

impl BandState {
    pub(super) fn of(turn: f64, b: &Band) -> BandState {
        BandState {
            turn,
            centre: b.centre,
            width: b.width,
            purity: b.purity,
        }
    }
}

/// The life of one band, from the change that created it to the change that ended it.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Track {
    pub id: u32,
    pub species: Species,
    pub start_turn: f64,
    /// None while the band still exists at the end of the record.
    pub end_turn: Option<f64>,
    /// Tracks this one came from (empty for bands that formed or were born).
    pub parents: Vec<u32>,
    /// Tracks that replaced this one.
    pub children: Vec<u32>,
    pub first: BandState,
    pub last: BandState,
    pub mean_width: f64,
    pub mean_purity: f64,
    /// Axial distance travelled (unwrapped), from `first` to `last`.
    pub travel: f64,
    /// States at the recorded sample times.
    pub samples: Vec<BandState>,
    #[serde(skip)]
    pub(super) base_offset: f64,
    #[serde(skip)]
    pub(super) sums: (f64, f64, f64),
}

impl Track {
    pub(super) fn observe(&mut self, turn: f64, b: &Band, step: f64) {
        self.last = BandState::of(turn, b);
        self.travel += step;
        self.sums.0 += 1.0;
        self.sums.1 += b.width;
        if b.purity.is_finite() {
            self.sums.2 += b.purity;
        }
        self.mean_width = self.sums.1 / self.sums.0;
        self.mean_purity = self.sums.2 / self.sums.0;
    }
}

/// Old and new bands of one species connected by overlap at a pattern change.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Lineage {
    pub parents: Vec<u32>,
    pub children: Vec<u32>,
}

/// A confirmed change of the band pattern.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Transition {
    /// First window that showed the new pattern.
    pub turn: f64,
    /// The confirmed pattern before and after, ordered by first slice.
    pub before: Vec<TrackedBand>,
    pub after: Vec<TrackedBand>,
    /// The groups that were not a plain continuation.
    pub changes: Vec<Lineage>,
}

/// The band count from `turn` on.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct CountChange {
    pub turn: f64,
    pub count: usize,
}

/// A periodic sample of the pattern.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct TimelineSample {
    pub turn: f64,
    pub count: usize,
    /// From the spectra of the windows since the previous sample; None without bands.
    pub wavelength: Option<Wavelength>,
    /// Pattern offset (axial displacement of the whole pattern since the start).
    pub offset: f64,
}

/// The pattern's drift fitted over one time window.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DriftWindow {
    pub from_turn: f64,
    pub to_turn: f64,
    /// Number of analysis windows in the fit.
    pub points: usize,
    /// Axial speed in small-particle diameters per turn (positive towards +y).
    pub speed: f64,
    /// Offset at the first and last point.
    pub start_offset: f64,
    pub end_offset: f64,
    /// Tracks present during the window.
    pub bands: Vec<u32>,
}

/// Everything the tracker found.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TrackingReport {
    pub grid: AxialGrid,
    pub params: TrackerParams,
    pub first_turn: f64,
    pub last_turn: f64,
    pub snapshots: u64,
    pub windows: u64,
    pub tracks: Vec<Track>,
    pub counts: Vec<CountChange>,
    pub transitions: Vec<Transition>,
    pub timeline: Vec<TimelineSample>,
    pub drift: Vec<DriftWindow>,
    pub final_bands: Vec<TrackedBand>,
}

/// Table I style summary of the band counts.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BandSummary {
    /// Count once the pattern had formed: the count just before it first fell.
    pub initial: usize,
    pub final_count: usize,
    pub min: usize,
    pub max: usize,
    /// "8 -> 6", "8" when it never changed, "2-6" when it rose again after falling, "-"
    /// when no bands formed.
    pub table: String,
    /// Turn from which the count never changed again (None without bands at the end).
    pub stable_from_turn: Option<f64>,
    /// Dominant wavelength at the last sample.
    pub final_wavelength: Option<f64>,
}

impl TrackingReport {
    pub fn summary(&self) -> BandSummary {
        let final_wavelength = self
            .timeline
            .last()
            .and_then(|s| s.wavelength)
            .map(|w| w.wavelength);
        BandSummary::from_counts(&self.counts, final_wavelength)
    }
}

impl BandSummary {
    /// The summary of a band-count history (count changes in time order).
    pub fn from_counts(history: &[CountChange], final_wavelength: Option<f64>) -> BandSummary {
        let counts: Vec<usize> = history
            .iter()
            .map(|c| c.count)
            .skip_while(|&c| c == 0)
            .collect();
        let (Some(&final_count), Some(&min), Some(&max)) =
            (counts.last(), counts.iter().min(), counts.iter().max())
        else {
            return BandSummary {
                initial: 0,
                final_count: 0,
                min: 0,
                max: 0,
                table: "-".into(),
                stable_from_turn: None,
                final_wavelength,
            };
        };
        let first_fall = (1..counts.len()).find(|&i| counts[i] < counts[i - 1]);
        let initial = first_fall.map_or(max, |i| counts[i - 1]);
        let rises_again =
            first_fall.is_some_and(|f| (f + 1..counts.len()).any(|i| counts[i] > counts[i - 1]));
        let table = if rises_again {
            format!("{min}-{max}")
        } else if initial == final_count {
            format!("{final_count}")
        } else {
            format!("{initial} -> {final_count}")
        };
        let stable_from_turn = if final_count > 0 {
            history.last().map(|c| c.turn)
        } else {
            None
        };
        BandSummary {
            initial,
            final_count,
            min,
            max,
            table,
            stable_from_turn,
            final_wavelength,
        }
    }
}
