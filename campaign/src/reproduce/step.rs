//! The time step of a run's kind of scene (docs/ACCURACY.md, "The step per kind of scene"):
//! which outcome ensembles judge a run's dt, what each of them accepts, and the rule that
//! turns their verdicts into the step a run of Table I may use (`granrot-reproduce --dt
//! kind`, and the dt column of the report's table of all 24 runs).
//!
//! The rule (issue #33, item 1): an ensemble's step is its cheapest acceptable dt; where
//! that dt is next to one that changes an outcome (no dt of the sweep between them) and fewer
//! than [`MARGIN_SEEDS`] seeds decided it, five seeds decide by chance (J's ensemble accepted
//! dt 0.01 with seeds 1-5 and rejects it with 1-10), so the step is the next smaller dt of the
//! sweep until more seeds decide. A run's step is the smallest over its ensembles, and the
//! paper's dt wherever one of them is missing or incomplete.

use std::path::Path;

use model::presets::Preset;
use model::{Ends, InitialState};
use serde::Deserialize;

/// Seeds that decide a step at the margin (next to a step that changes an outcome).
pub const MARGIN_SEEDS: usize = 10;

/// The paper's time step: the step of a run whose ensembles do not allow a larger one.
pub const PAPER_DT: f64 = 0.005;

/// The outcome ensembles whose verdicts bear on run `p`'s dt: one per way its scene differs
/// from A's; A's own when none does.
pub fn ensembles(p: &Preset) -> Vec<&'static str> {
    let c = &p.config;
    let mut out = Vec::new();
    if (c.big - 1.0).abs() < 1e-9 {
        out.push("L");
    }
    if c.ends == Ends::Capped {
        out.push("R");
    }
    if c.init == InitialState::Segregated {
        out.push("V");
    }
    if (c.density - 0.4).abs() < 1e-9 {
        out.push("P");
    }
    if (c.density - 0.5).abs() < 1e-9 {
        out.push("Q");
    }
    if (c.diameter - 16.0).abs() > 1e-9 {
        out.push("J");
    }
    if (c.omega - 0.1).abs() < 1e-9 {
        out.push("U");
    }
    if out.is_empty() {
        out.push("A");
    }
    out
}

/// What one complete ensemble decided.
#[derive(Clone, Debug, PartialEq)]
pub struct Judged {
    pub ensemble: String,
    /// Its cheapest acceptable dt.
    pub accepted: f64,
    /// The smallest dt of its sweep (f64, the reference's skin) that is not acceptable.
    pub first_change: Option<f64>,
    /// Seeds per setting.
    pub seeds: usize,
    /// The step the rule gives: `accepted`, or the sweep's next smaller dt while the margin
    /// is undecided.
    pub step: f64,
}

impl Judged {
    /// Whether the accepted dt sits next to one that changes an outcome with fewer than
    /// [`MARGIN_SEEDS`] seeds behind it.
    pub fn undecided_margin(&self) -> bool {
        self.step < self.accepted
    }

    /// A few words for a table cell: "A accepts ≤ 0.0125", or "A: ≤ 0.01 until 10 seeds
    /// decide 0.0125".
    pub fn short(&self) -> String {
        if self.undecided_margin() {
            format!(
                "{}: ≤ {} until {MARGIN_SEEDS} seeds decide {}",
                self.ensemble, self.step, self.accepted
            )
        } else {
            format!("{} accepts ≤ {}", self.ensemble, self.step)
        }
    }

    /// The reason in a sentence.
    pub fn why(&self) -> String {
        let e = &self.ensemble;
        match self.first_change {
            Some(f) if self.undecided_margin() => format!(
                "{e}'s ensemble accepts dt {} by {} seeds, next to {f}, which changes an \
                 outcome: {} until {MARGIN_SEEDS} seeds decide",
                self.accepted, self.seeds, self.step
            ),
            _ if self.accepted <= PAPER_DT + 1e-12 => {
                format!(
                    "{e}'s ensemble accepts no step above the paper's {}",
                    self.accepted
                )
            }
            Some(f) => format!(
                "{e}'s ensemble accepts dt {} by {} seeds ({f} changes an outcome)",
                self.accepted, self.seeds
            ),
            None => format!(
                "{e}'s ensemble accepts dt {} by {} seeds (no dt of its sweep changes an \
                 outcome)",
                self.accepted, self.seeds
            ),
        }
    }
}

#[derive(Deserialize)]
struct Summary {
    options: Options,
    decision: Decision,
}

#[derive(Deserialize)]
struct Options {
    seeds: Vec<u64>,
}

#[derive(Deserialize)]
struct Decision {
    verdicts: Vec<Verdict>,
    chosen: Option<Setting>,
}

#[derive(Deserialize)]
struct Verdict {
    setting: Setting,
    #[serde(default)]
    is_reference: bool,
    acceptable: bool,
}

#[derive(Deserialize)]
struct Setting {
    dt: f64,
    skin: f64,
    arithmetic: String,
}

/// The folder of ensemble `e` under `dir` (docs/accuracy-outcomes): A's is `dir` itself.
fn folder(dir: &Path, e: &str) -> std::path::PathBuf {
    if e == "A" {
        dir.to_path_buf()
    } else {
        dir.join("kinds").join(e)
    }
}

/// Whether the ensemble's `table.md` says every planned run is recorded ("..., 20 of 20
/// planned runs recorded.").
fn complete(dir: &Path) -> bool {
    let Ok(text) = std::fs::read_to_string(dir.join("table.md")) else {
        return false;
    };
    let counts = text
        .lines()
        .next()
        .and_then(|l| l.split_once(" planned runs recorded"))
        .and_then(|(head, _)| head.rsplit_once(", "))
        .and_then(|(_, n)| n.split_once(" of "));
    matches!(counts, Some((recorded, planned)) if recorded == planned)
}

/// What ensemble `e` under `dir` decided, if it is there and complete (never panics on a
/// file it cannot read: that ensemble is then not judged). A's kind is judged by
/// `kinds/A` once that ensemble (A alone against its own reference, as every other kind) is
/// complete, and by the main study in `dir` until then.
pub fn judged(dir: &Path, e: &str) -> Option<Judged> {
    if e == "A"
        && let Some(j) = judged_in(&dir.join("kinds").join("A"), e)
    {
        return Some(j);
    }
    judged_in(&folder(dir, e), e)
}

fn judged_in(dir: &Path, e: &str) -> Option<Judged> {
    if !complete(dir) {
        return None;
    }
    let text = std::fs::read_to_string(dir.join("summary.json")).ok()?;
    let s: Summary = serde_json::from_str(&text).ok()?;
    let accepted = s.decision.chosen?.dt;
    let reference = s.decision.verdicts.iter().find(|v| v.is_reference)?;
    let skin = reference.setting.skin;
    // The dt sweep in f64 at the reference's skin (f32 and other skins are sweeps of their own).
    let mut sweep: Vec<(f64, bool)> = s
        .decision
        .verdicts
        .iter()
        .filter(|v| v.setting.arithmetic == "f64" && (v.setting.skin - skin).abs() < 1e-12)
        .map(|v| (v.setting.dt, v.acceptable))
        .collect();
    sweep.sort_by(|a, b| a.0.total_cmp(&b.0));
    let first_change = sweep.iter().find(|v| !v.1).map(|v| v.0);
    let below = sweep
        .iter()
        .rev()
        .map(|v| v.0)
        .find(|&dt| dt < accepted - 1e-12);
    let next_above = sweep.iter().map(|v| v.0).find(|&dt| dt > accepted + 1e-12);
    let seeds = s.options.seeds.len();
    let at_margin = first_change.is_some() && first_change == next_above;
    let step = match below {
        Some(b) if at_margin && seeds < MARGIN_SEEDS => b,
        _ => accepted,
    };
    Some(Judged {
        ensemble: e.to_string(),
        accepted,
        first_change,
        seeds,
        step,
    })
}

/// The step of a run's kind of scene.
#[derive(Clone, Debug, PartialEq)]
pub struct KindStep {
    pub dt: f64,
    /// The strictest ensemble (the one that sets `dt`), or the first one not judged.
    pub by: Result<Judged, String>,
}

impl KindStep {
    /// A few words for a table cell.
    pub fn short(&self) -> String {
        match &self.by {
            Ok(j) => j.short(),
            Err(e) => format!("{e} not judged yet"),
        }
    }

    /// The reason in a sentence.
    pub fn why(&self) -> String {
        match &self.by {
            Ok(j) => j.why(),
            Err(e) => format!(
                "{e}'s ensemble is not complete in docs/accuracy-outcomes: the paper's {PAPER_DT}"
            ),
        }
    }
}

/// The step run `p` may use by the outcome ensembles under `dir` (docs/accuracy-outcomes).
/// An ensemble that allows only the paper's step decides alone; otherwise a missing one
/// leaves the run at the paper's step.
pub fn kind_step(p: &Preset, dir: &Path) -> KindStep {
    let mut strictest: Option<Judged> = None;
    let mut missing = None;
    for e in ensembles(p) {
        match judged(dir, e) {
            Some(j) if strictest.as_ref().is_none_or(|s| j.step < s.step) => strictest = Some(j),
            Some(_) => {}
            None => missing = missing.or(Some(e)),
        }
    }
    match (strictest, missing) {
        (Some(j), _) if j.step <= PAPER_DT + 1e-12 => KindStep {
            dt: PAPER_DT,
            by: Ok(j),
        },
        (_, Some(e)) => KindStep {
            dt: PAPER_DT,
            by: Err(e.to_string()),
        },
        (Some(j), None) => KindStep {
            dt: j.step,
            by: Ok(j),
        },
        (None, None) => unreachable!("every run has at least one ensemble"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use model::presets;

    /// An ensemble folder with a table header and a summary of the given dt sweep.
    fn ensemble(dir: &Path, e: &str, seeds: usize, sweep: &[(f64, bool)], complete: bool) {
        let d = folder(dir, e);
        std::fs::create_dir_all(&d).unwrap();
        let planned = seeds * sweep.len();
        let recorded = if complete { planned } else { planned - 1 };
        std::fs::write(
            d.join("table.md"),
            format!("Outcome ensembles: L = 64, {recorded} of {planned} planned runs recorded.\n"),
        )
        .unwrap();
        let chosen = sweep.iter().rev().find(|v| v.1).unwrap().0;
        let verdicts: Vec<String> = sweep
            .iter()
            .enumerate()
            .map(|(k, (dt, ok))| {
                format!(
                    r#"{{"setting": {{"dt": {dt}, "skin": 0.4, "arithmetic": "f64"}}, "is_reference": {}, "cost": 1.0, "scenes": [], "inside": {ok}, "acceptable": {ok}}}"#,
                    k == 0
                )
            })
            .collect();
        let seeds: Vec<String> = (1..=seeds).map(|s| s.to_string()).collect();
        std::fs::write(
            d.join("summary.json"),
            format!(
                r#"{{"options": {{"seeds": [{}]}}, "decision": {{"verdicts": [{}], "chosen": {{"dt": {chosen}, "skin": 0.4, "arithmetic": "f64"}}, "first_change": null}}}}"#,
                seeds.join(", "),
                verdicts.join(", ")
            ),
        )
        .unwrap();
    }

    fn scratch(name: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("granrot-step-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    const SWEEP: [f64; 4] = [0.005, 0.01, 0.0125, 0.015];

    fn sweep(first_change: Option<usize>) -> Vec<(f64, bool)> {
        SWEEP
            .iter()
            .enumerate()
            .map(|(k, &dt)| (dt, first_change.is_none_or(|f| k < f)))
            .collect()
    }

    #[test]
    fn five_seeds_at_the_margin_give_the_next_smaller_step_and_ten_decide() {
        let dir = scratch("margin");
        let a = presets::find("A").unwrap();
        // Accepted 0.0125, 0.015 changes an outcome: with 5 seeds one step below.
        ensemble(&dir, "A", 5, &sweep(Some(3)), true);
        let k = kind_step(&a, &dir);
        assert_eq!(k.dt, 0.01, "{k:?}");
        assert_eq!(k.short(), "A: ≤ 0.01 until 10 seeds decide 0.0125");
        assert!(k.why().contains("by 5 seeds, next to 0.015"), "{}", k.why());
        // The same verdicts from 10 seeds decide it.
        ensemble(&dir, "A", 10, &sweep(Some(3)), true);
        assert_eq!(kind_step(&a, &dir).dt, 0.0125);
        assert_eq!(kind_step(&a, &dir).short(), "A accepts ≤ 0.0125");
        // Nothing changes up to the sweep's end: no margin, 5 seeds suffice.
        ensemble(&dir, "A", 5, &sweep(None), true);
        assert_eq!(kind_step(&a, &dir).dt, 0.015);
        // Only the paper's step is acceptable: it stays, whatever the seeds.
        ensemble(&dir, "A", 5, &sweep(Some(1)), true);
        let k = kind_step(&a, &dir);
        assert_eq!(k.dt, 0.005);
        assert!(k.why().contains("no step above the paper's"), "{}", k.why());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn as_kind_a_is_judged_by_its_own_ensemble_once_complete() {
        let dir = scratch("kind-a");
        let a = presets::find("A").unwrap();
        ensemble(&dir, "A", 5, &sweep(Some(3)), true);
        // The helper writes A's ensemble into the folder it is given.
        let kinds_a = dir.join("kinds").join("A");
        // kinds/A under way: the main study still judges.
        ensemble(&kinds_a, "A", 10, &sweep(Some(3)), false);
        assert_eq!(kind_step(&a, &dir).dt, 0.01);
        // Complete with 10 seeds: it decides 0.0125.
        ensemble(&kinds_a, "A", 10, &sweep(Some(3)), true);
        assert_eq!(kind_step(&a, &dir).dt, 0.0125);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_run_takes_the_strictest_of_its_ensembles_and_the_papers_step_where_one_is_missing() {
        let dir = scratch("strictest");
        // X: capped (R) and a segregated start (V).
        let x = presets::find("X").unwrap();
        ensemble(&dir, "R", 10, &sweep(Some(2)), true);
        assert_eq!(kind_step(&x, &dir).dt, PAPER_DT, "V missing");
        // T: capped (R) and wide (J); J allowing only the paper's step decides without R.
        let t = presets::find("T").unwrap();
        ensemble(&dir, "J", 10, &sweep(Some(1)), true);
        assert_eq!(kind_step(&t, &dir).short(), "J accepts ≤ 0.005");
        std::fs::remove_dir_all(folder(&dir, "R")).unwrap();
        assert_eq!(kind_step(&t, &dir).short(), "J accepts ≤ 0.005");
        ensemble(&dir, "R", 10, &sweep(Some(2)), true);
        assert_eq!(kind_step(&x, &dir).by, Err("V".to_string()));
        ensemble(&dir, "V", 5, &sweep(None), false);
        assert_eq!(kind_step(&x, &dir).dt, PAPER_DT, "V incomplete");
        ensemble(&dir, "V", 5, &sweep(None), true);
        let k = kind_step(&x, &dir);
        assert_eq!((k.dt, k.short().as_str()), (0.01, "R accepts ≤ 0.01"));
        // A summary that is not one is not a verdict, and nothing panics.
        std::fs::write(folder(&dir, "V").join("summary.json"), b"{\"options\": 3").unwrap();
        assert_eq!(kind_step(&x, &dir).by, Err("V".to_string()));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn the_repositorys_ensembles_give_every_run_a_step() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/accuracy-outcomes");
        for p in presets::all() {
            let k = kind_step(&p, &dir);
            assert!(SWEEP.contains(&k.dt), "{}: {k:?}", p.id);
        }
        // J's ten seeds reject dt 0.01 (docs/ACCURACY.md): the wide drums run at the paper's.
        for id in ["J", "K", "T"] {
            assert_eq!(
                kind_step(&presets::find(id).unwrap(), &dir).dt,
                PAPER_DT,
                "{id}"
            );
        }
    }
}
