//! Band tracking through a slice history, streamed one snapshot at a time.
//!
//! Method:
//! 1. Time windows: snapshots are averaged slice by slice over consecutive windows of
//!    `window` turns (empty slices skipped); bands are detected in each window's mean
//!    profile ([`crate::bands`]) and its power spectrum is added to the wavelength estimate
//!    ([`crate::wavelength`]).
//! 2. Continuation: when every confirmed band overlaps exactly one newly detected band of
//!    its own species and vice versa, the bands keep their ids and their centres, widths and
//!    purities are updated.
//! 3. Debouncing: any other outcome is a candidate change of the pattern. Once windows
//!    have failed to continue the confirmed pattern for `persistence` turns in a row, the
//!    latest window's bands become the confirmed pattern, the change dated at the first
//!    window of the streak. A window that continues the confirmed pattern ends the streak,
//!    so a band flickering at the detection threshold for less than `persistence` turns
//!    does not create events.
//! 4. Lineage: at a confirmed change, old and new bands of the same species that overlap
//!    are joined into groups. A one-to-one group continues its track; otherwise the old
//!    tracks end and the new bands get new ids, their parents recorded (see
//!    [`crate::merges`] for the events this describes).
//! 5. Pattern offset: each track accumulates its own axial travel, the sum over
//!    consecutive windows of the displacement its two edges share (shortest periodic
//!    image; a band growing at one edge does not move), so detection noise does not add up;
//!    the pattern offset is the median over the confirmed bands of their travel plus the
//!    offset at which their track began. Its least-squares slope over consecutive windows
//!    of `drift_window` turns is the pattern's drift speed.
//!
//! Memory is bounded by the number of tracks, changes and samples (one every
//! `sample_every` turns), not by the number of snapshots.

mod report;
mod text;

use serde::Serialize;

pub use report::{
    BandState, BandSummary, CountChange, DriftWindow, Lineage, TimelineSample, Track, TrackedBand,
    TrackingReport, Transition,
};

use crate::bands::{Band, BandParams, detect_bands};
use crate::error::{Result, ToolsError, invalid_param};
use crate::recording::Recording;
use crate::scene::AxialGrid;
use crate::wavelength::SpectrumAccumulator;

/// Parameters of tracking; times in turns.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct TrackerParams {
    pub bands: BandParams,
    /// Length of the time windows whose mean profiles are analysed (0 = every snapshot).
    pub window: f64,
    /// How long a changed band pattern must persist to be accepted.
    pub persistence: f64,
    /// Interval between recorded samples of the band count, wavelength and band states.
    pub sample_every: f64,
    /// Length of the windows over which the drift speed is fitted.
    pub drift_window: f64,
}

impl Default for TrackerParams {
    fn default() -> Self {
        TrackerParams {
            bands: BandParams::default(),
            window: 1.0,
            persistence: 5.0,
            sample_every: 10.0,
            drift_window: 100.0,
        }
    }
}

impl TrackerParams {
    pub fn validate(&self) -> Result<()> {
        self.bands.validate()?;
        let ok = |v: f64| v.is_finite() && v >= 0.0;
        if !ok(self.window) {
            return Err(invalid_param("window", "must be >= 0 turns"));
        }
        if !ok(self.persistence) {
            return Err(invalid_param("persistence", "must be >= 0 turns"));
        }
        if !(ok(self.sample_every) && self.sample_every > 0.0) {
            return Err(invalid_param("sample_every", "must be > 0 turns"));
        }
        if !(ok(self.drift_window) && self.drift_window > 0.0) {
            return Err(invalid_param("drift_window", "must be > 0 turns"));
        }
        Ok(())
    }
}

/// A run of windows that did not continue the confirmed pattern.
#[derive(Debug, Clone, Copy)]
struct Pending {
    first_turn: f64,
}

#[derive(Debug, Default)]
struct DriftFit {
    index: Option<i64>,
    from: f64,
    n: usize,
    st: f64,
    sp: f64,
    stt: f64,
    stp: f64,
    first: (f64, f64),
    last: (f64, f64),
    bands: Vec<u32>,
}

/// Streams slice snapshots and tracks the bands in them.
#[derive(Debug)]
pub struct BandTracker {
    params: TrackerParams,
    grid: AxialGrid,
    first_turn: Option<f64>,
    last_turn: f64,
    snapshots: u64,
    windows: u64,
    block: Option<i64>,
    block_sum: Vec<f64>,
    block_n: Vec<u32>,
    block_turns: f64,
    block_snapshots: u32,
    confirmed: Vec<TrackedBand>,
    pending: Option<Pending>,
    tracks: Vec<Track>,
    counts: Vec<CountChange>,
    transitions: Vec<Transition>,
    timeline: Vec<TimelineSample>,
    spectrum: SpectrumAccumulator,
    next_sample: f64,
    last_window_turn: f64,
    offset: f64,
    drift_fit: DriftFit,
    drift: Vec<DriftWindow>,
}

impl BandTracker {
    pub fn new(params: TrackerParams, grid: AxialGrid) -> Result<BandTracker> {
        params.validate()?;
        let n = grid.n_slices;
        Ok(BandTracker {
            params,
            grid,
            first_turn: None,
            last_turn: f64::NAN,
            snapshots: 0,
            windows: 0,
            block: None,
            block_sum: vec![0.0; n],
            block_n: vec![0; n],
            block_turns: 0.0,
            block_snapshots: 0,
            confirmed: Vec::new(),
            pending: None,
            tracks: Vec::new(),
            counts: Vec::new(),
            transitions: Vec::new(),
            timeline: Vec::new(),
            spectrum: SpectrumAccumulator::new(grid),
            next_sample: f64::NEG_INFINITY,
            last_window_turn: f64::NAN,
            offset: 0.0,
            drift_fit: DriftFit::default(),
            drift: Vec::new(),
        })
    }

    /// The axial grid the profiles must be on.
    pub fn grid(&self) -> &AxialGrid {
        &self.grid
    }

    /// Adds one snapshot taken at `turn`. Snapshots are expected in time order; one that
    /// is earlier than the current window is added to that window.
    pub fn push(&mut self, turn: f64, fractions: &[f64]) -> Result<()> {
        self.grid.check(fractions)?;
        if !turn.is_finite() {
            return Err(ToolsError::InvalidInput(format!("snapshot turn {turn}")));
        }
        let t0 = *self.first_turn.get_or_insert(turn);
        let index = if self.params.window > 0.0 {
            ((turn - t0) / self.params.window).floor() as i64
        } else {
            self.snapshots as i64
        };
        if self.block.is_some_and(|b| index > b) {
            self.flush_block()?;
        }
        if self.block.is_none_or(|b| index > b) {
            self.block = Some(index);
        }
        for ((s, n), &v) in self
            .block_sum
            .iter_mut()
            .zip(&mut self.block_n)
            .zip(fractions)
        {
            if v.is_finite() {
                *s += v;
                *n += 1;
            }
        }
        self.block_turns += turn;
        self.block_snapshots += 1;
        self.snapshots += 1;
        self.last_turn = turn;
        Ok(())
    }

    /// Ends the record and returns what was found.
    pub fn finish(mut self) -> Result<TrackingReport> {
        if self.block_snapshots > 0 {
            self.flush_block()?;
        }
        let Some(first_turn) = self.first_turn else {
            return Err(ToolsError::InvalidInput("no slice snapshots".into()));
        };
        if self.timeline.last().map(|s| s.turn) != Some(self.last_window_turn) {
            self.sample(self.last_window_turn);
        }
        self.close_drift_window();
        Ok(TrackingReport {
            grid: self.grid,
            params: self.params,
            first_turn,
            last_turn: self.last_turn,
            snapshots: self.snapshots,
            windows: self.windows,
            tracks: self.tracks,
            counts: self.counts,
            transitions: self.transitions,
            timeline: self.timeline,
            drift: self.drift,
            final_bands: self.confirmed,
        })
    }

    fn flush_block(&mut self) -> Result<()> {
        let profile: Vec<f64> = self
            .block_sum
            .iter()
            .zip(&self.block_n)
            .map(|(&s, &n)| if n > 0 { s / n as f64 } else { f64::NAN })
            .collect();
        let turn = self.block_turns / self.block_snapshots as f64;
        self.block_sum.iter_mut().for_each(|v| *v = 0.0);
        self.block_n.iter_mut().for_each(|v| *v = 0);
        self.block_turns = 0.0;
        self.block_snapshots = 0;
        self.windows += 1;
        self.last_window_turn = turn;

        let bands = detect_bands(&profile, &self.grid, &self.params.bands)?;
        self.spectrum.add(&profile)?;
        if self.counts.is_empty() {
            self.counts.push(CountChange { turn, count: 0 });
        }
        let matched = self.update(turn, bands);
        if matched && !self.confirmed.is_empty() {
            self.add_drift_point(turn);
        }
        if turn >= self.next_sample {
            self.sample(turn);
            let t0 = self.first_turn.unwrap_or(turn);
            let k = ((turn - t0) / self.params.sample_every).floor() + 1.0;
            self.next_sample = t0 + k * self.params.sample_every;
        }
        Ok(())
    }

    fn sample(&mut self, turn: f64) {
        if !turn.is_finite() {
            return;
        }
        let wavelength = if self.confirmed.is_empty() {
            None
        } else {
            self.spectrum.dominant()
        };
        self.spectrum.reset();
        self.timeline.push(TimelineSample {
            turn,
            count: self.confirmed.len(),
            wavelength,
            offset: self.offset,
        });
        for tb in &self.confirmed {
            self.tracks[tb.id as usize]
                .samples
                .push(BandState::of(turn, &tb.band));
        }
    }

    /// Returns whether the new bands continued the confirmed pattern one to one.
    fn update(&mut self, turn: f64, bands: Vec<Band>) -> bool {
        if let Some(pairs) = one_to_one(&self.confirmed, &bands, self.grid.n_slices) {
            let mut totals = Vec::with_capacity(pairs.len());
            for (tb, &j) in self.confirmed.iter_mut().zip(&pairs) {
                let new = bands[j];
                let step = common_shift(&self.grid, &tb.band, &new);
                tb.band = new;
                let track = &mut self.tracks[tb.id as usize];
                track.observe(turn, &new, step);
                totals.push(track.base_offset + track.travel);
            }
            if !totals.is_empty() {
                self.offset = median(&mut totals);
            }
            self.confirmed.sort_by_key(|tb| tb.band.first_slice);
            self.pending = None;
            return true;
        }
        let pending = *self.pending.get_or_insert(Pending { first_turn: turn });
        if turn - pending.first_turn >= self.params.persistence - 1e-9 {
            self.commit(pending.first_turn, turn, bands);
        }
        false
    }

    fn commit(&mut self, event_turn: f64, now: f64, bands: Vec<Band>) {
        let n = self.grid.n_slices;
        let m = self.confirmed.len();
        let mut uf = UnionFind::new(m + bands.len());
        for (i, c) in self.confirmed.iter().enumerate() {
            for (j, d) in bands.iter().enumerate() {
                if c.band.species == d.species && c.band.overlaps(d, n) {
                    uf.union(i, m + j);
                }
            }
        }
        let mut groups: Vec<(usize, Vec<usize>, Vec<usize>)> = Vec::new();
        for k in 0..m + bands.len() {
            let root = uf.find(k);
            let g = match groups.iter().position(|g| g.0 == root) {
                Some(p) => p,
                None => {
                    groups.push((root, Vec::new(), Vec::new()));
                    groups.len() - 1
                }
            };
            if k < m {
                groups[g].1.push(k);
            } else {
                groups[g].2.push(k - m);
            }
        }
        let mut ids: Vec<Option<u32>> = vec![None; bands.len()];
        let mut changes = Vec::new();
        for (_, parents, children) in &groups {
            if let ([p], [c]) = (parents.as_slice(), children.as_slice()) {
                let id = self.confirmed[*p].id;
                let step = common_shift(&self.grid, &self.confirmed[*p].band, &bands[*c]);
                self.tracks[id as usize].observe(now, &bands[*c], step);
                ids[*c] = Some(id);
                continue;
            }
            let parent_ids: Vec<u32> = parents.iter().map(|&p| self.confirmed[p].id).collect();
            let mut child_ids = Vec::new();
            for &c in children {
                let id = self.tracks.len() as u32;
                let b = &bands[c];
                let state = BandState::of(now, b);
                self.tracks.push(Track {
                    id,
                    species: b.species,
                    start_turn: event_turn,
                    end_turn: None,
                    parents: parent_ids.clone(),
                    children: Vec::new(),
                    first: state,
                    last: state,
                    mean_width: b.width,
                    mean_purity: b.purity,
                    travel: 0.0,
                    samples: Vec::new(),
                    base_offset: self.offset,
                    sums: (
                        1.0,
                        b.width,
                        if b.purity.is_finite() { b.purity } else { 0.0 },
                    ),
                });
                ids[c] = Some(id);
                child_ids.push(id);
            }
            for &p in &parent_ids {
                let t = &mut self.tracks[p as usize];
                t.end_turn = Some(event_turn);
                t.children = child_ids.clone();
            }
            changes.push(Lineage {
                parents: parent_ids,
                children: child_ids,
            });
        }
        let mut after: Vec<TrackedBand> = bands
            .iter()
            .zip(&ids)
            .map(|(b, id)| TrackedBand {
                id: id.expect("every new band is in a group"),
                band: *b,
            })
            .collect();
        after.sort_by_key(|tb| tb.band.first_slice);
        if self.counts.last().map(|c| c.count) != Some(after.len()) {
            match self.counts.last_mut() {
                Some(last) if last.turn == event_turn => last.count = after.len(),
                _ => self.counts.push(CountChange {
                    turn: event_turn,
                    count: after.len(),
                }),
            }
        }
        self.transitions.push(Transition {
            turn: event_turn,
            before: std::mem::take(&mut self.confirmed),
            after: after.clone(),
            changes,
        });
        self.confirmed = after;
        self.pending = None;
    }

    fn add_drift_point(&mut self, turn: f64) {
        let t0 = self.first_turn.unwrap_or(turn);
        let index = ((turn - t0) / self.params.drift_window).floor() as i64;
        if self.drift_fit.index != Some(index) {
            self.close_drift_window();
            self.drift_fit = DriftFit {
                index: Some(index),
                from: t0 + index as f64 * self.params.drift_window,
                first: (turn, self.offset),
                ..DriftFit::default()
            };
        }
        let f = &mut self.drift_fit;
        f.n += 1;
        f.st += turn;
        f.sp += self.offset;
        f.stt += turn * turn;
        f.stp += turn * self.offset;
        f.last = (turn, self.offset);
        for tb in &self.confirmed {
            if !f.bands.contains(&tb.id) {
                f.bands.push(tb.id);
            }
        }
    }

    fn close_drift_window(&mut self) {
        let f = std::mem::take(&mut self.drift_fit);
        if f.index.is_none() || f.n < 2 {
            return;
        }
        let n = f.n as f64;
        let var = f.stt - f.st * f.st / n;
        if var <= 0.0 {
            return;
        }
        let speed = (f.stp - f.st * f.sp / n) / var;
        let mut bands = f.bands;
        bands.sort_unstable();
        self.drift.push(DriftWindow {
            from_turn: f.from,
            to_turn: f.from + self.params.drift_window,
            points: f.n,
            speed,
            start_offset: f.first.1,
            end_offset: f.last.1,
            bands,
        });
    }
}

/// For each confirmed band, the index of the one new band it continues into, if the
/// overlap relation is a perfect one-to-one pairing.
fn one_to_one(confirmed: &[TrackedBand], bands: &[Band], n: usize) -> Option<Vec<usize>> {
    if confirmed.len() != bands.len() {
        return None;
    }
    let mut claimed = vec![false; bands.len()];
    let mut pairs = Vec::with_capacity(confirmed.len());
    for c in confirmed {
        let mut hits = bands
            .iter()
            .enumerate()
            .filter(|(_, d)| d.species == c.band.species && c.band.overlaps(d, n));
        let (j, _) = hits.next()?;
        if hits.next().is_some() || claimed[j] {
            return None;
        }
        claimed[j] = true;
        pairs.push(j);
    }
    Some(pairs)
}

/// How far a band moved as a whole between two windows: the displacement its two edges
/// share (the smaller one when both move the same way, none when they move apart or
/// together), so that a band growing or shrinking at one edge does not count as moving.
fn common_shift(grid: &AxialGrid, old: &Band, new: &Band) -> f64 {
    let edge = |b: &Band, end: bool| {
        let s = b.first_slice as f64 + if end { b.slices as f64 } else { 0.0 };
        grid.y_min + s * grid.slice_width
    };
    let a = grid.displacement(edge(old, false), edge(new, false));
    let b = grid.displacement(edge(old, true), edge(new, true));
    if a.signum() != b.signum() {
        0.0
    } else if a.abs() < b.abs() {
        a
    } else {
        b
    }
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    let m = v.len();
    if m % 2 == 1 {
        v[m / 2]
    } else {
        0.5 * (v[m / 2 - 1] + v[m / 2])
    }
}

struct UnionFind(Vec<usize>);

impl UnionFind {
    fn new(n: usize) -> UnionFind {
        UnionFind((0..n).collect())
    }
    fn find(&mut self, mut k: usize) -> usize {
        while self.0[k] != k {
            self.0[k] = self.0[self.0[k]];
            k = self.0[k];
        }
        k
    }
    fn union(&mut self, a: usize, b: usize) {
        let (ra, rb) = (self.find(a), self.find(b));
        if ra != rb {
            self.0[rb] = ra;
        }
    }
}

/// The band tracker over a run's whole slice history (every piece, in file order), with
/// the parameters `params` gives for the history's span in turns (as `granrot-bands` sizes
/// its defaults); `also` sees every snapshot too (a space-time picture drawn alongside).
pub fn track_with(
    rec: &Recording,
    params: impl FnOnce(f64) -> TrackerParams,
    mut also: impl FnMut(f64, &[f64]) -> Result<()>,
) -> Result<TrackingReport> {
    let grid = rec.slice_grid()?.ok_or_else(|| {
        ToolsError::InvalidInput("the run has no slice snapshots (/granrot/slices)".into())
    })?;
    let (start, end) = rec
        .turn_span()
        .ok_or_else(|| ToolsError::InvalidInput("the run has no messages".into()))?;
    let mut tracker = BandTracker::new(params(end - start), grid)?;
    rec.stream_slices(&grid, |turn, c| {
        also(turn, c)?;
        tracker.push(turn, c)
    })?;
    tracker.finish()
}

/// [`track_with`] and nothing alongside: what `granrot-bands` reports.
pub fn track(rec: &Recording, params: impl FnOnce(f64) -> TrackerParams) -> Result<TrackingReport> {
    track_with(rec, params, |_, _| Ok(()))
}

#[cfg(test)]
mod tests;
