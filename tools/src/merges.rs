//! Events in the band pattern, read off the confirmed changes found by
//! [`crate::tracking`] and its drift fits.
//!
//! - merge: a band vanishes and its two neighbours (of the other species) join into one
//!   band. Position = the vanished band's centre; `bands` = [vanished], `joined` = the two
//!   neighbours, `into` = the band they became. (Several bands vanishing inside one join at
//!   once are one merge each.)
//! - vanish: a band vanishes without its neighbours joining (an end band of a capped run
//!   taken over by its one neighbour).
//! - birth: a new band appears inside a band of the other species, which splits in two.
//!   Position = the new band's centre; `bands` = [new], `joined` = [the host],
//!   `into` = the two parts of the host on either side of it.
//! - formation: a band appears where the previous confirmed pattern had no bands (the
//!   first pattern out of the mixed state, or a segregated start).
//! - reorganisation: any other change (several at once in one place), listed with the
//!   old (`bands`) and new (`into`) tracks.
//! - drift: the whole pattern moves: consecutive drift windows whose fitted speed is at
//!   least `min_speed` in the same direction, joined into one event from the first
//!   window's start to the last one's end, with the mean speed and total displacement.
//!
//! Turns are those of the first analysis window that showed the change.

use serde::Serialize;

use crate::error::{Result, invalid_param};
use crate::scene::Species;
use crate::tracking::{DriftWindow, TrackedBand, TrackingReport, Transition};

/// Kind of a pattern event.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum EventKind {
    Merge,
    Vanish,
    Birth,
    Formation,
    Reorganisation,
    Drift,
}

impl EventKind {
    pub fn name(self) -> &'static str {
        match self {
            EventKind::Merge => "merge",
            EventKind::Vanish => "vanish",
            EventKind::Birth => "birth",
            EventKind::Formation => "formation",
            EventKind::Reorganisation => "reorganisation",
            EventKind::Drift => "drift",
        }
    }
}

/// One event; fields that do not apply to a kind are empty or None.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Event {
    pub kind: EventKind,
    pub turn: f64,
    /// End of a drift.
    pub end_turn: Option<f64>,
    /// Axial position (None for drift).
    pub position: Option<f64>,
    /// Species of the band that vanished or appeared.
    pub species: Option<Species>,
    pub bands: Vec<u32>,
    pub joined: Vec<u32>,
    pub into: Vec<u32>,
    /// Drift speed, small-particle diameters per turn (positive towards +y).
    pub speed: Option<f64>,
    /// Drift displacement over the event.
    pub displacement: Option<f64>,
}

impl Event {
    fn at(kind: EventKind, turn: f64, band: Option<&TrackedBand>) -> Event {
        Event {
            kind,
            turn,
            end_turn: None,
            position: band.map(|b| b.band.centre),
            species: band.map(|b| b.band.species),
            bands: band.map(|b| vec![b.id]).unwrap_or_default(),
            joined: Vec::new(),
            into: Vec::new(),
            speed: None,
            displacement: None,
        }
    }
}

/// Parameters of event detection.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct EventParams {
    /// Least drift speed reported, small-particle diameters per turn.
    pub min_speed: f64,
}

impl Default for EventParams {
    fn default() -> Self {
        EventParams { min_speed: 0.01 }
    }
}

/// All events of a tracking report, in time order.
pub fn detect_events(report: &TrackingReport, params: &EventParams) -> Result<Vec<Event>> {
    if !(params.min_speed.is_finite() && params.min_speed >= 0.0) {
        return Err(invalid_param("min_speed", "must be >= 0"));
    }
    let periodic = report.grid.periodic;
    let mut events: Vec<Event> = report
        .transitions
        .iter()
        .flat_map(|t| classify(t, periodic))
        .collect();
    events.extend(drift_events(&report.drift, params.min_speed));
    events.sort_by(|a, b| a.turn.total_cmp(&b.turn));
    Ok(events)
}

/// The two neighbours of band `i` of a pattern ordered along the axis.
fn neighbours(pattern: &[TrackedBand], i: usize, periodic: bool) -> Vec<u32> {
    let m = pattern.len();
    let mut out = Vec::new();
    if periodic {
        if m >= 3 {
            out.push(pattern[(i + m - 1) % m].id);
            out.push(pattern[(i + 1) % m].id);
        }
    } else {
        if i > 0 {
            out.push(pattern[i - 1].id);
        }
        if i + 1 < m {
            out.push(pattern[i + 1].id);
        }
    }
    out
}

fn contains_all(set: &[u32], items: &[u32]) -> bool {
    items.iter().all(|i| set.contains(i))
}

/// Events of one confirmed change of the pattern.
pub fn classify(t: &Transition, periodic: bool) -> Vec<Event> {
    let mut used = vec![false; t.changes.len()];
    let mut events = Vec::new();
    for (k, ch) in t.changes.iter().enumerate() {
        match (ch.parents.as_slice(), ch.children.as_slice()) {
            ([gone], []) => {
                used[k] = true;
                let i = t
                    .before
                    .iter()
                    .position(|b| b.id == *gone)
                    .expect("parent is in the old pattern");
                let nb = neighbours(&t.before, i, periodic);
                // Several bands vanishing inside one join all share its group.
                let join = t.changes.iter().position(|c| {
                    nb.len() == 2 && c.children.len() == 1 && contains_all(&c.parents, &nb)
                });
                let mut e = Event::at(EventKind::Vanish, t.turn, Some(&t.before[i]));
                if let Some(j) = join {
                    used[j] = true;
                    e.kind = EventKind::Merge;
                    e.joined = nb;
                    e.into = t.changes[j].children.clone();
                }
                events.push(e);
            }
            ([], [born]) => {
                used[k] = true;
                let i = t
                    .after
                    .iter()
                    .position(|b| b.id == *born)
                    .expect("child is in the new pattern");
                let nb = neighbours(&t.after, i, periodic);
                // Several bands born inside one host all share its group.
                let split = t.changes.iter().position(|c| {
                    nb.len() == 2 && c.parents.len() == 1 && contains_all(&c.children, &nb)
                });
                let kind = if t.before.is_empty() {
                    EventKind::Formation
                } else {
                    EventKind::Birth
                };
                let mut e = Event::at(kind, t.turn, Some(&t.after[i]));
                if let Some(j) = split {
                    used[j] = true;
                    e.joined = t.changes[j].parents.clone();
                    e.into = nb;
                }
                events.push(e);
            }
            _ => {}
        }
    }
    for (k, ch) in t.changes.iter().enumerate() {
        if used[k] {
            continue;
        }
        let new: Vec<&TrackedBand> = t
            .after
            .iter()
            .filter(|b| ch.children.contains(&b.id))
            .collect();
        let position = (!new.is_empty())
            .then(|| new.iter().map(|b| b.band.centre).sum::<f64>() / new.len() as f64);
        events.push(Event {
            kind: EventKind::Reorganisation,
            turn: t.turn,
            end_turn: None,
            position,
            species: new.first().map(|b| b.band.species),
            bands: ch.parents.clone(),
            joined: Vec::new(),
            into: ch.children.clone(),
            speed: None,
            displacement: None,
        });
    }
    events
}

/// Drift events from fitted windows: runs of consecutive windows moving the same way at
/// `min_speed` or more.
pub fn drift_events(windows: &[DriftWindow], min_speed: f64) -> Vec<Event> {
    let mut events: Vec<Event> = Vec::new();
    let mut current: Option<(usize, usize)> = None;
    let flush = |events: &mut Vec<Event>, (a, b): (usize, usize)| {
        let (first, last) = (&windows[a], &windows[b]);
        let duration = last.to_turn - first.from_turn;
        let displacement: f64 = windows[a..=b]
            .iter()
            .map(|w| w.speed * (w.to_turn - w.from_turn))
            .sum();
        let mut bands: Vec<u32> = windows[a..=b]
            .iter()
            .flat_map(|w| w.bands.clone())
            .collect();
        bands.sort_unstable();
        bands.dedup();
        events.push(Event {
            kind: EventKind::Drift,
            turn: first.from_turn,
            end_turn: Some(last.to_turn),
            position: None,
            species: None,
            bands,
            joined: Vec::new(),
            into: Vec::new(),
            speed: Some(displacement / duration),
            displacement: Some(displacement),
        });
    };
    for (k, w) in windows.iter().enumerate() {
        let moving = w.speed.abs() >= min_speed;
        let continues = current.is_some_and(|(_, b)| {
            let prev = &windows[b];
            b + 1 == k
                && (prev.to_turn - w.from_turn).abs() < 1e-9
                && prev.speed.signum() == w.speed.signum()
        });
        match (moving, current) {
            (true, Some((a, _))) if continues => current = Some((a, k)),
            (true, _) => {
                if let Some(c) = current {
                    flush(&mut events, c);
                }
                current = Some((k, k));
            }
            (false, Some(c)) => {
                flush(&mut events, c);
                current = None;
            }
            (false, None) => {}
        }
    }
    if let Some(c) = current {
        flush(&mut events, c);
    }
    events
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::AxialGrid;
    use crate::synthetic::{SyntheticBand, SyntheticHistory};
    use crate::tracking::{BandTracker, TrackerParams};

    fn track(h: &SyntheticHistory) -> TrackingReport {
        let mut t = BandTracker::new(TrackerParams::default(), h.grid).unwrap();
        h.for_each(|turn, c| t.push(turn, c).unwrap());
        t.finish().unwrap()
    }

    fn not_formation(events: &[Event]) -> Vec<&Event> {
        events
            .iter()
            .filter(|e| e.kind != EventKind::Formation)
            .collect()
    }

    fn centre_of(r: &TrackingReport, id: u32) -> f64 {
        r.tracks[id as usize].last.centre
    }

    #[test]
    fn eight_bands_to_six_with_one_merge_at_the_known_turn_and_place() {
        let h = SyntheticHistory::eight_to_six(200.0, 120.0);
        let r = track(&h);
        let s = r.summary();
        assert_eq!(s.table, "8 -> 6");
        assert_eq!((s.initial, s.final_count), (8, 6));
        let stable = s.stable_from_turn.unwrap();
        assert!((stable - 120.0).abs() <= 1.0, "stable from {stable}");

        let events = detect_events(&r, &EventParams::default()).unwrap();
        let formed: Vec<&Event> = events
            .iter()
            .filter(|e| e.kind == EventKind::Formation)
            .collect();
        assert_eq!(formed.len(), 8);
        assert!(formed.iter().all(|e| e.turn < 1.0));
        let rest = not_formation(&events);
        assert_eq!(rest.len(), 1, "{rest:#?}");
        let m = rest[0];
        assert_eq!(m.kind, EventKind::Merge);
        assert!((m.turn - 120.0).abs() <= 1.0, "merge at {}", m.turn);
        assert_eq!(m.species, Some(Species::Small));
        assert!((m.position.unwrap() - 16.0).abs() < 1.0, "{:?}", m.position);
        // The joined bands are the big neighbours centred at 0 and 32.
        let mut joined: Vec<f64> = m.joined.iter().map(|&id| centre_of(&r, id)).collect();
        joined.sort_by(f64::total_cmp);
        assert!(
            (joined[0] - 0.0).abs() < 1.0 && (joined[1] - 32.0).abs() < 1.0,
            "{joined:?}"
        );
        assert_eq!(m.into.len(), 1);
        let into = &r.tracks[m.into[0] as usize];
        assert_eq!(into.species, Species::Big);
        assert!((into.last.centre - 16.0).abs() < 1.0);
        assert!((into.mean_width - 48.0).abs() < 1.5, "{}", into.mean_width);
        assert_eq!(r.final_bands.len(), 6);

        // Wavelength of the regular eight-band pattern: 128 / 4.
        let early = r.timeline.iter().find(|s| s.turn >= 50.0).unwrap();
        let w = early.wavelength.unwrap().wavelength;
        assert!((w - 32.0).abs() < 1.0, "wavelength {w}");
    }

    #[test]
    fn drifting_periodic_pattern_keeps_its_bands_across_the_wrap() {
        let mut h = SyntheticHistory::eight_to_six(400.0, f64::INFINITY);
        // 0.05 per turn for 400 turns: every band crosses at least one slice boundary and
        // the top band crosses the periodic wrap.
        h.drift_speed = 0.05;
        let r = track(&h);
        assert_eq!(r.summary().table, "8");
        assert_eq!(r.tracks.len(), 8, "tracks were broken: {}", r.tracks.len());
        let events = detect_events(&r, &EventParams::default()).unwrap();
        let rest = not_formation(&events);
        assert_eq!(rest.len(), 1, "{rest:#?}");
        let d = rest[0];
        assert_eq!(d.kind, EventKind::Drift);
        let v = d.speed.unwrap();
        assert!((v - 0.05).abs() < 0.005, "speed {v}");
        assert!(d.end_turn.unwrap() - d.turn >= 300.0);
        assert_eq!(d.bands.len(), 8);
        // The band that started at [40, 56] ends near 48 + 20 = 68, i.e. -60 after wrapping.
        let ends: Vec<f64> = r.tracks.iter().map(|t| t.last.centre).collect();
        assert!(
            ends.iter()
                .any(|&c| (h.grid.displacement(c, -60.0)).abs() < 1.0),
            "{ends:?}"
        );
        assert!(r.tracks.iter().all(|t| (t.travel - 20.0).abs() < 1.0));
    }

    #[test]
    fn capped_eleven_bands_to_nine() {
        // Big at both ends: B S B S B S B S B S B over a length of 132 (12 each).
        let grid = AxialGrid::new(-66.0, 0.4, 330, false).unwrap();
        let bands = (0..5)
            .map(|k| {
                let a = -66.0 + 12.0 * (2 * k + 1) as f64;
                let b = SyntheticBand::new(Species::Small, a, a + 12.0);
                if k == 2 { b.vanishing_at(80.0) } else { b }
            })
            .collect();
        let h = SyntheticHistory {
            grid,
            background: Species::Big,
            bands,
            small_level: 0.9,
            big_level: 0.05,
            noise: 0.15,
            drift_speed: 0.0,
            snapshots_per_turn: 10.0,
            turns: 150.0,
            seed: 7,
        };
        let r = track(&h);
        let s = r.summary();
        assert_eq!(s.table, "11 -> 9");
        let first = &r.transitions[0].after;
        assert!(first[0].band.at_end && first[10].band.at_end);
        assert_eq!(first[0].band.species, Species::Big);
        let events = detect_events(&r, &EventParams::default()).unwrap();
        let rest = not_formation(&events);
        assert_eq!(rest.len(), 1, "{rest:#?}");
        assert_eq!(rest[0].kind, EventKind::Merge);
        assert!((rest[0].position.unwrap() - 0.0).abs() < 1.0);
        assert!((rest[0].turn - 80.0).abs() <= 1.0);
    }

    #[test]
    fn new_band_inside_another_is_a_birth_that_splits_its_host() {
        let grid = AxialGrid::new(-64.0, 0.4, 320, true).unwrap();
        let h = SyntheticHistory {
            grid,
            background: Species::Big,
            bands: vec![
                SyntheticBand::new(Species::Small, -30.0, 30.0),
                SyntheticBand::new(Species::Big, 6.0, 14.0).appearing_at(100.0),
            ],
            small_level: 0.9,
            big_level: 0.05,
            noise: 0.1,
            drift_speed: 0.0,
            snapshots_per_turn: 10.0,
            turns: 160.0,
            seed: 3,
        };
        let r = track(&h);
        let events = detect_events(&r, &EventParams::default()).unwrap();
        let rest = not_formation(&events);
        assert_eq!(rest.len(), 1, "{rest:#?}");
        let b = rest[0];
        assert_eq!(b.kind, EventKind::Birth);
        assert_eq!(b.species, Some(Species::Big));
        assert!((b.turn - 100.0).abs() <= 1.0);
        assert!((b.position.unwrap() - 10.0).abs() < 1.0);
        assert_eq!(b.joined.len(), 1);
        assert_eq!(r.tracks[b.joined[0] as usize].species, Species::Small);
        assert_eq!(b.into.len(), 2);
        assert_eq!(r.summary().final_count, 4);
    }

    #[test]
    fn two_bands_born_in_one_host_are_two_births() {
        let grid = AxialGrid::new(-64.0, 0.4, 320, true).unwrap();
        let h = SyntheticHistory {
            grid,
            background: Species::Big,
            bands: vec![
                SyntheticBand::new(Species::Small, -40.0, 40.0),
                SyntheticBand::new(Species::Big, -16.0, -8.0).appearing_at(60.0),
                SyntheticBand::new(Species::Big, 8.0, 16.0).appearing_at(60.0),
            ],
            small_level: 0.9,
            big_level: 0.05,
            noise: 0.1,
            drift_speed: 0.0,
            snapshots_per_turn: 10.0,
            turns: 100.0,
            seed: 5,
        };
        let r = track(&h);
        let events = detect_events(&r, &EventParams::default()).unwrap();
        let rest = not_formation(&events);
        assert_eq!(rest.len(), 2, "{rest:#?}");
        let host = r.tracks.iter().find(|t| t.children.len() == 3).unwrap().id;
        for (e, y) in rest.iter().zip([-12.0, 12.0]) {
            assert_eq!(e.kind, EventKind::Birth);
            assert!((e.position.unwrap() - y).abs() < 1.0);
            assert_eq!(e.joined, vec![host]);
            assert_eq!(e.into.len(), 2);
        }
        assert_eq!(r.summary().final_count, 6);
    }

    #[test]
    fn a_brief_flicker_is_not_an_event() {
        let mut h = SyntheticHistory::eight_to_six(200.0, f64::INFINITY);
        // The small band at [8, 24] is missing for two turns only.
        h.bands.push(SyntheticBand {
            species: Species::Big,
            from_y: 8.0,
            to_y: 24.0,
            appears: 100.0,
            vanishes: 102.0,
        });
        let r = track(&h);
        let events = detect_events(&r, &EventParams::default()).unwrap();
        assert!(not_formation(&events).is_empty(), "{events:#?}");
        assert_eq!(r.tracks.len(), 8);
    }

    #[test]
    fn drift_windows_join_while_moving_the_same_way() {
        let w = |from: f64, speed: f64| DriftWindow {
            from_turn: from,
            to_turn: from + 100.0,
            points: 100,
            speed,
            start_offset: 0.0,
            end_offset: 0.0,
            bands: vec![1, 2],
        };
        let windows = [
            w(0.0, 0.0),
            w(100.0, 0.02),
            w(200.0, 0.04),
            w(300.0, -0.03),
            w(400.0, 0.001),
        ];
        let e = drift_events(&windows, 0.01);
        assert_eq!(e.len(), 2);
        assert_eq!((e[0].turn, e[0].end_turn), (100.0, Some(300.0)));
        assert!((e[0].speed.unwrap() - 0.03).abs() < 1e-12);
        assert!((e[0].displacement.unwrap() - 6.0).abs() < 1e-9);
        assert_eq!((e[1].turn, e[1].end_turn), (300.0, Some(400.0)));
        assert!(e[1].speed.unwrap() < 0.0);
    }
}
