//! The table that opens docs/REPRODUCTION.md: every run of Table I in one row, from the long
//! tier's stored summaries (`<images>/long/<ID>-bands.json` and `-merges.json`), so that it
//! is rewritten whenever any part of the report is, and survives the run files. A run is
//! complete at the paper's length, shown for its first turns, or not run here (with what it
//! would cost).

use std::fmt::Write as _;
use std::path::Path;

use model::presets::{self, Preset};
use model::{Ends, InitialState};

use super::long::{self, LongSummary, MergesFile};
use super::{Tier, paper_counts, plan, step, turns_text};
use crate::error::Result;

/// Name of the report block the table is kept in (see [`super::splice_top`]).
pub const BLOCK: &str = "all of Table I";

/// One run of Table I and what the repository holds of it.
#[derive(Clone, Debug)]
pub struct Row {
    pub preset: Preset,
    /// Particle-steps of the run at the paper's length and step.
    pub particle_steps: f64,
    pub stored: Option<(LongSummary, MergesFile)>,
}

/// Every Table I run, in table order, with its stored long-tier summary if there is one.
pub fn rows(summary_dir: &Path) -> Result<Vec<Row>> {
    let mut out = Vec::new();
    for preset in presets::all() {
        let only = [preset.id.clone()];
        let run = plan(Tier::Full, None, 1, Some(&only), Path::new("."))?.remove(0);
        out.push(Row {
            particle_steps: run.particle_steps(),
            stored: long::load(summary_dir, &preset.id)?,
            preset,
        });
    }
    Ok(out)
}

/// The kind of scene a run is, as docs/ACCURACY.md groups them for the choice of dt.
pub fn kind(p: &Preset) -> String {
    let c = &p.config;
    let mut parts = vec![format!("b {}", c.big), format!("D {}", c.diameter)];
    if (c.density - 0.3).abs() > 1e-9 {
        parts.push(format!("ρ {}", c.density));
    }
    if (c.omega - 0.5).abs() > 1e-9 {
        parts.push(format!("Ω {}", c.omega));
    }
    if c.ends == Ends::Capped {
        parts.push("capped".into());
    }
    if c.init == InitialState::Segregated {
        parts.push("segregated start".into());
    }
    parts.join(", ")
}

/// "0.01 (R accepts ≤ 0.01)": the dt a run used beside the step its kind of scene may use
/// ([`step::kind_step`]), or that one of its ensembles has not been judged yet.
fn dt_text(p: &Preset, dt: f64, ensemble_dir: &Path) -> String {
    let k = step::kind_step(p, ensemble_dir);
    match k.by {
        Err(_) => format!("{dt} ({})", k.short()),
        Ok(_) if dt <= k.dt + 1e-12 => format!("{dt} ({})", k.short()),
        Ok(_) => format!("{dt} (beyond: {})", k.short()),
    }
}

/// The markdown of the table (without the block markers); `speed` prices the runs not run,
/// and `ensemble_dir` (docs/accuracy-outcomes) holds the ensembles that judge each dt.
pub fn table(rows: &[Row], speed: f64, ensemble_dir: &Path) -> String {
    let mut s = String::from("## All of Table I\n\n");
    let complete = rows
        .iter()
        .filter(|r| r.stored.as_ref().is_some_and(|(l, _)| l.complete))
        .count();
    let _ = writeln!(
        s,
        "{complete} of {} runs complete at the paper's length. Written by `granrot-reproduce` \
         from the long tier's summaries (below, and in docs/repro/long/); a run shown for its \
         first turns was run with `--tier long --runs <ID> --turns N`. Not-run runs are priced \
         at the paper's dt 0.005 and {speed:.2e} particle-steps/s per core. Beside each dt (in its place \
         for a run without one), the step the outcome ensembles of its kind of scene allow \
         (docs/ACCURACY.md, \"The step per kind of scene\"; the strictest where a scene \
         differs from A's in more than one way; one step below the accepted dt while fewer \
         than 10 seeds decide an accepted dt next to one that changes an outcome), which \
         `granrot-reproduce --dt kind` runs at.\n",
        rows.len()
    );
    let mut table = cmdline::Table::plain([
        "run",
        "scene",
        "state",
        "dt",
        "seed",
        "bands: paper",
        "bands: granrot (initial -> final)",
        "merges",
        "verdict",
    ]);
    for r in rows {
        let p = &r.preset;
        let paper_turns = p.config.turns;
        match &r.stored {
            Some((l, m)) => {
                let merges = m.events.iter().filter(|e| e.kind == "merge").count();
                let state = if l.complete {
                    format!("complete, {paper_turns:.0} turns")
                } else if l.planned_turns < paper_turns {
                    format!(
                        "first {} turns (of {})",
                        turns_text(l.last_turn),
                        turns_text(paper_turns)
                    )
                } else {
                    format!(
                        "in progress: {} of {} turns",
                        turns_text(l.last_turn),
                        turns_text(paper_turns)
                    )
                };
                let verdict = match (&l.verdict, l.complete) {
                    (Some(v), true) => v.clone(),
                    (Some(v), false) => format!("so far: {v}"),
                    (None, _) => "-".into(),
                };
                table.row([
                    p.id.to_string(),
                    kind(p).to_string(),
                    state,
                    dt_text(p, l.dt, ensemble_dir),
                    l.seed.to_string(),
                    p.paper_bands.to_string(),
                    if paper_counts(&l.bands).is_some() || l.final_count > 0 {
                        l.bands.clone()
                    } else {
                        "-".into()
                    },
                    merges.to_string(),
                    verdict,
                ]);
            }
            None => {
                let hours = r.particle_steps / speed / 3600.0;
                table.row([
                    p.id.to_string(),
                    kind(p).to_string(),
                    format!("not run here ({hours:.1} core-hours)"),
                    format!("- ({})", step::kind_step(p, ensemble_dir).short()),
                    "-".into(),
                    p.paper_bands.to_string(),
                    "-".into(),
                    "-".into(),
                    "-".into(),
                ]);
            }
        }
    }
    s += &table.markdown();
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_has_every_run_and_says_how_far_each_got() {
        // The repository's own summaries: C is complete at the paper's 500 turns.
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/repro/long");
        let rows = rows(&dir).unwrap();
        assert_eq!(rows.len(), 24);
        let ens = dir.join("../../accuracy-outcomes");
        let text = table(&rows, 5.3e6, &ens);
        let lines: Vec<&str> = text.lines().filter(|l| l.starts_with("| ")).collect();
        // Header and 24 runs.
        assert_eq!(lines.len(), 25, "{text}");
        let c = lines.iter().find(|l| l.starts_with("| C |")).unwrap();
        assert!(
            c.contains("complete, 500 turns") && c.contains("| 10 -> 8 |"),
            "{c}"
        );
        // C is A's kind: its dt is shown beside what A's ensemble allows (the wording, which
        // changes as the ensembles grow, is pinned by `step`'s tests on fixed ensembles).
        let k = step::kind_step(&presets::find("C").unwrap(), &ens);
        assert!(c.contains(&format!("| 0.01 ({}) |", k.short())), "{c}");
        assert!(k.short().starts_with('A'), "{k:?}");
        // A run with no summary is priced, never left blank.
        let empty = super::rows(Path::new("/nonexistent")).unwrap();
        let t = table(&empty, 5.3e6, Path::new("/nonexistent"));
        assert_eq!(t.matches("not run here").count(), 24, "{t}");
        assert!(t.starts_with("## All of Table I\n\n0 of 24 runs complete"));
    }

    #[test]
    fn kinds_name_what_sets_a_scene_apart() {
        let k = |id: &str| kind(&presets::find(id).unwrap());
        assert_eq!(k("A"), "b 1.3, D 16");
        assert!(k("R").contains("capped"), "{}", k("R"));
        assert!(k("V").contains("segregated start"), "{}", k("V"));
        assert!(
            k("K").contains("Ω 0.1") && k("K").contains("D 24"),
            "{}",
            k("K")
        );
        let e = |id: &str| step::ensembles(&presets::find(id).unwrap());
        assert_eq!(e("A"), ["A"]);
        assert_eq!(e("X"), ["R", "V"]);
        assert_eq!(e("K"), ["J", "U"]);
    }
}
