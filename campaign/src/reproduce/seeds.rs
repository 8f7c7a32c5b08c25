//! The seed study of `docs/REPRODUCTION.md`: the same runs from several initial states (the
//! seed draws the lattice's species, diameters and velocities; the model is unchanged), so
//! that a verdict carries the seed-to-seed spread of onset turn and final band count instead
//! of one sample.
//!
//! Seed K's runs go into their own folder, `<data>/s<K>/<ID>.mcap`, so each seed is an
//! ordinary tier folder that the runner completes and resumes. Each run's outcome is also
//! kept as a small summary (`<ID>-s<K>.json` beside the report's pictures), from which the
//! section is rendered again when the run files are gone.

use std::fmt::Write as _;
use std::path::Path;

use serde::{Deserialize, Serialize};

use super::long::pretty;
use super::{PlannedRun, RunAnalysis, Verdict, turns_text};
use crate::error::{CampaignError, Result, io};

/// Name of the report block the seed study owns (see [`super::splice`]).
pub const BLOCK: &str = "seed study";

/// Seeds from `1-5`, `1,3,7` or a mix (`1-3,9`), in the order given, without repeats.
pub fn parse_seeds(text: &str) -> Result<Vec<u64>> {
    let bad = |why: &str| CampaignError::Invalid(format!("--seeds {text:?}: {why}"));
    let mut out: Vec<u64> = Vec::new();
    for part in text.split(',').map(str::trim) {
        let (a, b) = match part.split_once('-') {
            Some((a, b)) => (a.trim(), b.trim()),
            None => (part, part),
        };
        let num = |s: &str| {
            s.parse::<u64>()
                .map_err(|_| bad("expected seeds like 1-5 or 1,3,7"))
        };
        let (a, b) = (num(a)?, num(b)?);
        if b < a {
            return Err(bad("a range must go upwards"));
        }
        if b - a >= 1000 {
            return Err(bad("more than 1000 seeds in a range"));
        }
        for k in a..=b {
            if !out.contains(&k) {
                out.push(k);
            }
        }
        // In total too: many ranges of under 1000 each must not add up to millions.
        if out.len() > 1000 {
            return Err(bad("more than 1000 seeds"));
        }
    }
    Ok(out)
}

/// The folder of seed `seed`'s runs under the study's data folder.
pub fn seed_dir(data: &Path, seed: u64) -> std::path::PathBuf {
    data.join(format!("s{seed}"))
}

/// One run of one seed (`<ID>-s<K>.json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SeedSummary {
    pub id: String,
    pub seed: u64,
    pub planned_turns: f64,
    pub last_turn: f64,
    pub complete: bool,
    /// The tracker's "initial -> final".
    pub bands: String,
    pub final_count: usize,
    /// First turn the tracker confirmed bands.
    pub onset_turn: Option<f64>,
    pub wall_seconds: f64,
    /// Against Table I; only for a complete run.
    pub verdict: Option<String>,
}

impl SeedSummary {
    pub fn of(run: &PlannedRun, a: &RunAnalysis, complete: bool) -> SeedSummary {
        SeedSummary {
            id: run.preset.id.clone(),
            seed: run.seed,
            planned_turns: run.turns,
            last_turn: a.last_turn,
            complete,
            bands: a.summary.table.clone(),
            final_count: a.summary.final_count,
            onset_turn: a.onset_turn,
            wall_seconds: a.wall_seconds,
            verdict: complete.then(|| Verdict::judge(&run.preset, a).text().to_string()),
        }
    }

    fn file(dir: &Path, id: &str, seed: u64) -> std::path::PathBuf {
        dir.join(format!("{id}-s{seed}.json"))
    }

    pub fn store(&self, dir: &Path) -> Result<()> {
        std::fs::create_dir_all(dir).map_err(io(dir))?;
        tools::output::write_atomic(
            &Self::file(dir, &self.id, self.seed),
            pretty(self)?.as_bytes(),
        )?;
        Ok(())
    }

    /// The summary an earlier invocation stored for run `id`, seed `seed`, if any.
    pub fn load(dir: &Path, id: &str, seed: u64) -> Result<Option<SeedSummary>> {
        let p = Self::file(dir, id, seed);
        if !p.exists() {
            return Ok(None);
        }
        let text = std::fs::read_to_string(&p).map_err(io(&p))?;
        serde_json::from_str(&text).map(Some).map_err(|e| {
            CampaignError::Invalid(format!("{}: not a seed summary: {e}", p.display()))
        })
    }
}

/// Mean, least and greatest of some values.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Spread {
    pub n: usize,
    pub mean: f64,
    pub min: f64,
    pub max: f64,
}

impl Spread {
    pub fn of(values: &[f64]) -> Option<Spread> {
        if values.is_empty() {
            return None;
        }
        Some(Spread {
            n: values.len(),
            mean: values.iter().sum::<f64>() / values.len() as f64,
            min: values.iter().copied().fold(f64::INFINITY, f64::min),
            max: values.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        })
    }

    /// "mean 7.3, min-max 6-8" with `decimals` for min and max.
    pub fn text(&self, decimals: usize) -> String {
        format!(
            "mean {:.2}, min-max {:.*}-{:.*}",
            self.mean, decimals, self.min, decimals, self.max
        )
    }
}

/// One seed of the study: its planned run and what is known of it (None: not started).
#[derive(Clone, Debug)]
pub struct SeedEntry {
    pub run: PlannedRun,
    pub summary: Option<SeedSummary>,
    /// Read back from a stored summary rather than from run files.
    pub stored: bool,
    /// The space-time plot, relative to the report.
    pub picture: Option<String>,
}

/// The markdown of the seed study (without the block markers): per run id a table of its
/// seeds and the spread over the complete ones.
pub fn section(command: &str, data_dir: &Path, entries: &[SeedEntry]) -> String {
    let mut s = String::new();
    let mut ids: Vec<&str> = Vec::new();
    for e in entries {
        if !ids.contains(&e.run.preset.id.as_str()) {
            ids.push(&e.run.preset.id);
        }
    }
    let turns = entries.first().map_or(0.0, |e| e.run.turns);
    let _ = writeln!(
        s,
        "## Seed study: {} at {} turns\n",
        ids.join(", "),
        turns_text(turns)
    );
    let _ = writeln!(
        s,
        "The same run from several seeds (the seed draws the initial lattice's species, \
         diameters and velocities; parameters unchanged), so that the verdict carries a spread \
         instead of one sample. Written by `granrot-reproduce` from the run files in `{}` \
         (seed K in `s<K>/`) and the summaries stored beside the pictures; do not edit by \
         hand. Rerun with:\n\n```sh\n{command}\n```\n",
        data_dir.display()
    );
    s += "Onset turn: the first turn at which the band tracker confirmed bands. Only complete \
          runs enter the statistics; the others are listed as far as they got.\n\n";
    for id in ids {
        let group: Vec<&SeedEntry> = entries.iter().filter(|e| e.run.preset.id == id).collect();
        let paper = &group[0].run.preset.paper_bands;
        let _ = writeln!(
            s,
            "### {id} (paper: bands {paper} after {} turns)\n",
            turns_text(group[0].run.preset.config.turns)
        );
        let mut table = cmdline::Table::plain([
            "seed",
            "state",
            "onset turn",
            "bands",
            "final count",
            "verdict",
            "space-time",
        ]);
        for e in &group {
            match &e.summary {
                Some(r) => table.row([
                    r.seed.to_string(),
                    format!(
                        "{}{}",
                        if r.complete {
                            format!("complete ({} turns)", turns_text(r.last_turn))
                        } else {
                            format!(
                                "in progress: {} of {} turns",
                                turns_text(r.last_turn),
                                turns_text(r.planned_turns)
                            )
                        },
                        if e.stored { ", stored summary" } else { "" }
                    ),
                    r.onset_turn.map_or("-".into(), |t| format!("{t:.1}")),
                    format!("{}{}", r.bands, if r.complete { "" } else { " so far" }),
                    r.final_count.to_string(),
                    r.verdict.as_deref().unwrap_or("none yet").to_string(),
                    e.picture
                        .as_ref()
                        .map_or("-".into(), |p| format!("[png]({p})")),
                ]),
                None => table.row([
                    e.run.seed.to_string(),
                    "not started".into(),
                    "-".into(),
                    "-".into(),
                    "-".into(),
                    "-".into(),
                    "-".into(),
                ]),
            };
        }
        s += &table.markdown();
        let done: Vec<&SeedSummary> = group
            .iter()
            .filter_map(|e| e.summary.as_ref())
            .filter(|r| r.complete)
            .collect();
        s.push('\n');
        if done.is_empty() {
            let _ = writeln!(s, "No seed complete yet: no statistics.\n");
            continue;
        }
        let seeds: Vec<String> = done.iter().map(|r| r.seed.to_string()).collect();
        let finals: Vec<f64> = done.iter().map(|r| r.final_count as f64).collect();
        let onsets: Vec<f64> = done.iter().filter_map(|r| r.onset_turn).collect();
        let agree = done
            .iter()
            .filter(|r| r.verdict.as_deref() == Some(Verdict::Agrees.text()))
            .count();
        let f = Spread::of(&finals).expect("at least one complete seed");
        let _ = writeln!(
            s,
            "**{id}'s verdict over {} complete seed{} ({}): agrees with Table I in {agree} of {}.** \
             Final band count {} (each: {}). Onset turn {} (each: {}).\n",
            done.len(),
            if done.len() == 1 { "" } else { "s" },
            seeds.join(", "),
            done.len(),
            f.text(0),
            done.iter()
                .map(|r| r.final_count.to_string())
                .collect::<Vec<_>>()
                .join(", "),
            match Spread::of(&onsets) {
                Some(o) if o.n == done.len() => o.text(1),
                Some(o) => format!("{} over the {} seeds with bands", o.text(1), o.n),
                None => "- (no bands in any seed)".into(),
            },
            done.iter()
                .map(|r| r.onset_turn.map_or("-".into(), |t| format!("{t:.1}")))
                .collect::<Vec<_>>()
                .join(", "),
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reproduce::{Tier, plan};

    #[test]
    fn seeds_parse_as_ranges_and_lists() {
        assert_eq!(parse_seeds("1-5").unwrap(), vec![1, 2, 3, 4, 5]);
        assert_eq!(parse_seeds("3,1,2-3").unwrap(), vec![3, 1, 2]);
        assert_eq!(parse_seeds("7").unwrap(), vec![7]);
        for bad in ["", "5-1", "a", "1-", "0-5000"] {
            assert!(parse_seeds(bad).is_err(), "{bad:?}");
        }
    }

    fn entry(seed: u64, onset: Option<f64>, count: usize, complete: bool) -> SeedEntry {
        let run = plan(
            Tier::Quick,
            None,
            seed,
            Some(&["A".to_string()]),
            Path::new("/x"),
        )
        .unwrap()
        .remove(0);
        SeedEntry {
            summary: Some(SeedSummary {
                id: "A".into(),
                seed,
                planned_turns: 300.0,
                last_turn: if complete { 300.0 } else { 120.0 },
                complete,
                bands: count.to_string(),
                final_count: count,
                onset_turn: onset,
                wall_seconds: 600.0,
                verdict: complete.then(|| {
                    if count >= 4 {
                        "agrees"
                    } else {
                        "count differs"
                    }
                    .to_string()
                }),
            }),
            run,
            stored: false,
            picture: None,
        }
    }

    #[test]
    fn the_spread_over_seeds_leaves_out_unfinished_ones() {
        let entries = [
            entry(1, Some(20.0), 8, true),
            entry(2, Some(31.0), 6, true),
            entry(3, Some(99.0), 2, false),
        ];
        let text = section(
            "granrot-reproduce --seeds 1-3",
            Path::new("repro-seeds"),
            &entries,
        );
        assert!(
            text.contains("over 2 complete seeds (1, 2): agrees with Table I in 2 of 2"),
            "{text}"
        );
        assert!(
            text.contains("Final band count mean 7.00, min-max 6-8 (each: 8, 6)"),
            "{text}"
        );
        assert!(
            text.contains("Onset turn mean 25.50, min-max 20.0-31.0 (each: 20.0, 31.0)"),
            "{text}"
        );
        assert!(
            text.contains("| 3 | in progress: 120 of 300 turns |"),
            "{text}"
        );
        let none = section("c", Path::new("d"), &[entry(3, None, 0, false)]);
        assert!(none.contains("No seed complete yet"), "{none}");
        assert_eq!(Spread::of(&[]), None);
    }
}
