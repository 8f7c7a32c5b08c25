//! The tracking report as the text `granrot-bands` prints: the run, the Table I summary,
//! the wavelength, then four tables (the count over time, its changes, the final bands,
//! the tracks) written by the one table writer ([`cmdline::Table`]).

use std::fmt::Write as _;

use cmdline::{Align, Table};

use super::TrackingReport;
use crate::recording::Recording;

/// Tracks listed in the text; the rest are in `--json`.
const MAX_TRACKS: usize = 200;
/// Samples of the count over time listed in the text (evenly spread).
const MAX_TIMELINE: usize = 12;

impl TrackingReport {
    /// The report as text for a reader, about the run `rec` it was computed from.
    pub fn text(&self, rec: &Recording) -> String {
        let m = rec.metadata();
        let s = self.summary();
        let p = &self.params;
        let mut o = String::new();
        let _ = writeln!(
            o,
            "run {} ({}, L = {}, {} slices of {}){}",
            m.name,
            if m.periodic { "periodic" } else { "capped" },
            m.length,
            self.grid.n_slices,
            self.grid.slice_width,
            if rec.is_complete() {
                ""
            } else {
                ", file truncated"
            }
        );
        let _ = writeln!(
            o,
            "{} snapshots, turns {:.2} .. {:.2}, {} windows of {} turn(s); smoothing {}, threshold {}, min width {}, persistence {} turns",
            self.snapshots,
            self.first_turn,
            self.last_turn,
            self.windows,
            p.window,
            p.bands.smoothing,
            p.bands.threshold,
            p.bands.min_width,
            p.persistence
        );
        let _ = writeln!(
            o,
            "bands        {}   (initial {}, final {}, min {}, max {})",
            s.table, s.initial, s.final_count, s.min, s.max
        );
        match s.stable_from_turn {
            Some(t) => {
                let _ = writeln!(o, "stable from  turn {t:.1}");
            }
            None => {
                let _ = writeln!(o, "stable from  - (no bands at the end)");
            }
        }
        match self.timeline.last().and_then(|t| t.wavelength) {
            Some(w) => {
                let _ = writeln!(
                    o,
                    "wavelength   {:.2} (L / {:.2}), at the end: the strongest mode of the profile's spectrum",
                    w.wavelength, w.mode
                );
                // A small band and a big band make one wavelength.
                let pairs = s.final_count as f64 / 2.0;
                if s.final_count > 0 && (w.mode - pairs).abs() > 0.5 {
                    let _ = writeln!(
                        o,
                        "             the {} bands make L / {} = {:.2}; the spectrum also weighs ripples below the band threshold",
                        s.final_count,
                        pairs,
                        m.length / pairs
                    );
                }
            }
            None => {
                let _ = writeln!(o, "wavelength   -");
            }
        }
        let _ = writeln!(
            o,
            "over time (sampled; all samples in --json): bands = the accepted count, as in the changes below; seen = bands confirmed at the sample, before the {} turn(s) of persistence date a change back",
            p.persistence
        );
        o.push_str(&self.timeline_table().text());
        let _ = writeln!(o, "band count changes:");
        let mut changes =
            Table::new([("turn", Align::Right), ("bands", Align::Right)]).indent("  ");
        for c in &self.counts {
            changes.row([format!("{:.1}", c.turn), c.count.to_string()]);
        }
        o.push_str(&changes.text());
        let _ = writeln!(o, "final bands:");
        o.push_str(&self.final_table().text());
        let _ = writeln!(o, "tracks: {}", self.tracks.len());
        o.push_str(&self.tracks_table().text());
        if self.tracks.len() > MAX_TRACKS {
            let _ = writeln!(
                o,
                "  ... {} more (see --json)",
                self.tracks.len() - MAX_TRACKS
            );
        }
        o
    }

    fn timeline_table(&self) -> Table {
        let mut t = Table::new([
            ("turn", Align::Right),
            ("bands", Align::Right),
            ("seen", Align::Right),
            ("wavelength", Align::Right),
            ("offset", Align::Right),
        ])
        .indent("  ");
        let n = self.timeline.len();
        let shown = n.min(MAX_TIMELINE);
        for k in 0..shown {
            let sample = &self.timeline[if shown > 1 {
                k * (n - 1) / (shown - 1)
            } else {
                0
            }];
            let accepted = self
                .counts
                .iter()
                .take_while(|c| c.turn <= sample.turn)
                .last()
                .map_or(0, |c| c.count);
            t.row([
                format!("{:.1}", sample.turn),
                accepted.to_string(),
                sample.count.to_string(),
                sample
                    .wavelength
                    .map_or_else(|| "-".to_string(), |w| format!("{:.2}", w.wavelength)),
                format!("{:+.2}", sample.offset),
            ]);
        }
        t
    }

    fn final_table(&self) -> Table {
        let mut t = Table::new([
            ("id", Align::Right),
            ("species", Align::Left),
            ("centre", Align::Right),
            ("width", Align::Right),
            ("purity", Align::Right),
            ("", Align::Left),
        ])
        .indent("  ");
        for b in &self.final_bands {
            t.row([
                b.id.to_string(),
                b.band.species.name().to_string(),
                format!("{:.2}", b.band.centre),
                format!("{:.2}", b.band.width),
                format!("{:.3}", b.band.purity),
                if b.band.at_end { "(end)" } else { "" }.to_string(),
            ]);
        }
        t
    }

    fn tracks_table(&self) -> Table {
        let mut t = Table::new([
            ("id", Align::Right),
            ("species", Align::Left),
            ("from", Align::Right),
            ("to", Align::Right),
            ("centre", Align::Right),
            ("width", Align::Right),
            ("purity", Align::Right),
            ("travel", Align::Right),
            ("lineage", Align::Left),
        ])
        .indent("  ");
        for track in self.tracks.iter().take(MAX_TRACKS) {
            let mut lineage = String::new();
            if !track.parents.is_empty() {
                let _ = write!(lineage, "from {:?} ", track.parents);
            }
            if !track.children.is_empty() {
                let _ = write!(lineage, "into {:?}", track.children);
            }
            t.row([
                track.id.to_string(),
                track.species.name().to_string(),
                format!("{:.1}", track.start_turn),
                track
                    .end_turn
                    .map_or_else(|| "end".to_string(), |v| format!("{v:.1}")),
                format!("{:.2}", track.last.centre),
                format!("{:.2}", track.mean_width),
                format!("{:.3}", track.mean_purity),
                format!("{:.2}", track.travel),
                lineage.trim_end().to_string(),
            ]);
        }
        t
    }
}
