//! Synthetic slice histories with a known band pattern, generated snapshot by snapshot,
//! for tests, benchmarks and examples. Nothing is stored per snapshot, so histories of any
//! length can be streamed.

use crate::scene::{AxialGrid, Species};
use model::Rng;

/// A band painted over the background for part of the run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SyntheticBand {
    pub species: Species,
    /// Axial extent at turn 0 (before drift).
    pub from_y: f64,
    pub to_y: f64,
    /// The band exists for turns in [appears, vanishes).
    pub appears: f64,
    pub vanishes: f64,
}

impl SyntheticBand {
    /// A band present for the whole run.
    pub fn new(species: Species, from_y: f64, to_y: f64) -> SyntheticBand {
        SyntheticBand {
            species,
            from_y,
            to_y,
            appears: f64::NEG_INFINITY,
            vanishes: f64::INFINITY,
        }
    }

    pub fn vanishing_at(self, turn: f64) -> SyntheticBand {
        SyntheticBand {
            vanishes: turn,
            ..self
        }
    }

    pub fn appearing_at(self, turn: f64) -> SyntheticBand {
        SyntheticBand {
            appears: turn,
            ..self
        }
    }
}

/// A slice history: bands over a background species, with uniform noise and a steady
/// drift of the whole pattern.
#[derive(Clone, Debug, PartialEq)]
pub struct SyntheticHistory {
    pub grid: AxialGrid,
    pub background: Species,
    /// Painted in order; later bands cover earlier ones.
    pub bands: Vec<SyntheticBand>,
    /// Small-particle fraction inside small and big regions.
    pub small_level: f64,
    pub big_level: f64,
    /// Amplitude of uniform noise added to every slice (result clamped to [0, 1]).
    pub noise: f64,
    /// Axial speed of the whole pattern, small-particle diameters per turn.
    pub drift_speed: f64,
    pub snapshots_per_turn: f64,
    pub turns: f64,
    pub seed: u64,
}

impl SyntheticHistory {
    /// The paper's run A in miniature: a periodic cylinder of length 128 in 320 slices with
    /// eight bands 16 long (small bands over [-56, -40], [-24, -8], [8, 24] and [40, 56] on
    /// a big background), 10 snapshots per turn and noise 0.15. The small band centred at
    /// y = 16 vanishes at `vanish_turn`; its big neighbours centred at 0 and 32 then join
    /// into one band centred at 16, leaving six.
    pub fn eight_to_six(turns: f64, vanish_turn: f64) -> SyntheticHistory {
        let grid = AxialGrid::new(-64.0, 0.4, 320, true).expect("valid grid");
        let bands = [-56.0, -24.0, 8.0, 40.0]
            .iter()
            .map(|&a| {
                let b = SyntheticBand::new(Species::Small, a, a + 16.0);
                if a == 8.0 {
                    b.vanishing_at(vanish_turn)
                } else {
                    b
                }
            })
            .collect();
        SyntheticHistory {
            grid,
            background: Species::Big,
            bands,
            small_level: 0.95,
            big_level: 0.05,
            noise: 0.15,
            drift_speed: 0.0,
            snapshots_per_turn: 10.0,
            turns,
            seed: 1,
        }
    }

    /// Number of snapshots in the run.
    pub fn snapshots(&self) -> usize {
        (self.turns * self.snapshots_per_turn).round() as usize
    }

    /// Turn of snapshot `k`.
    pub fn turn(&self, k: usize) -> f64 {
        k as f64 / self.snapshots_per_turn
    }

    /// Fills `out` (one value per slice) with snapshot `k` and returns its turn.
    pub fn fill(&self, k: usize, out: &mut [f64]) -> f64 {
        let turn = self.turn(k);
        let shift = self.drift_speed * turn;
        // Scrambled per snapshot: consecutive plain seeds would give the same noise shifted
        // by one slice.
        let mut rng = Rng::new(
            Rng::new(self.seed ^ (k as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)).next_u64(),
        );
        for (i, v) in out.iter_mut().enumerate().take(self.grid.n_slices) {
            let mut y = self.grid.centre(i) - shift;
            if self.grid.periodic {
                y = self.grid.wrap(y);
            }
            let mut species = self.background;
            for b in &self.bands {
                if turn >= b.appears && turn < b.vanishes && y >= b.from_y && y < b.to_y {
                    species = b.species;
                }
            }
            let level = match species {
                Species::Small => self.small_level,
                Species::Big => self.big_level,
            };
            *v = (level + self.noise * rng.symmetric()).clamp(0.0, 1.0);
        }
        turn
    }

    /// Calls `f(turn, profile)` for every snapshot in order, reusing one buffer.
    pub fn for_each(&self, mut f: impl FnMut(f64, &[f64])) {
        let mut buf = vec![0.0; self.grid.n_slices];
        for k in 0..self.snapshots() {
            let t = self.fill(k, &mut buf);
            f(t, &buf);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vanishing_band_is_gone_after_its_turn() {
        let mut h = SyntheticHistory::eight_to_six(20.0, 10.0);
        h.noise = 0.0;
        let mut buf = vec![0.0; 320];
        // Slice 200 is at y = 16.2, inside the vanishing band [8, 24).
        h.fill(99, &mut buf);
        assert_eq!(buf[200], 0.95);
        h.fill(100, &mut buf);
        assert_eq!(buf[200], 0.05);
    }

    #[test]
    fn same_snapshot_same_noise() {
        let h = SyntheticHistory::eight_to_six(20.0, 10.0);
        let (mut a, mut b) = (vec![0.0; 320], vec![0.0; 320]);
        h.fill(7, &mut a);
        h.fill(7, &mut b);
        assert_eq!(a, b);
        h.fill(8, &mut b);
        assert_ne!(a, b);
    }
}
