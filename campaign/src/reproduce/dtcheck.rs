//! The dt checks of the long tier: a run's first turns at its long run's time step and at
//! another, analysed over the same turns with the same tracker settings (`--dt-check`), the
//! evidence beside docs/ACCURACY.md's outcome ensembles that a run at a cheaper dt has the
//! same outcome. Each check is stored as `dt-check-<ID>.json` beside the long tier's
//! summaries.

use std::fmt::Write as _;
use std::path::Path;

use serde::{Deserialize, Serialize};

use super::long::pretty;
use super::{RunAnalysis, turns_text};
use crate::error::{CampaignError, Result, io};

/// Turns of the dt check: the quick tier's length, long enough for bands to form.
pub const DT_CHECK_TURNS: f64 = super::QUICK_TURNS;

/// One run's first [`DT_CHECK_TURNS`] turns in the dt check.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DtCheckRun {
    pub dt: f64,
    /// Where its files are: the long run's folder or the check's.
    pub source: String,
    pub onset_turn: Option<f64>,
    pub bands: String,
    pub final_count: usize,
    pub stable_from_turn: Option<f64>,
    pub final_wavelength: Option<f64>,
    /// Space-time picture, file name in the summary folder.
    pub picture: String,
}

/// A long run's first turns at its own dt and at another (`dt-check-<ID>.json`): the evidence
/// that the dt a run used does not change its outcome, beside the outcome ensembles of
/// docs/ACCURACY.md.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DtCheck {
    pub id: String,
    pub seed: u64,
    pub turns: f64,
    pub runs: Vec<DtCheckRun>,
}

impl DtCheck {
    /// The file a check of run `id` is stored in.
    pub fn file(id: &str) -> String {
        format!("dt-check-{id}.json")
    }

    pub fn run_of(a: &RunAnalysis, source: &str, picture: &str) -> DtCheckRun {
        DtCheckRun {
            dt: a.dt,
            source: source.to_string(),
            onset_turn: a.onset_turn,
            bands: a.summary.table.clone(),
            final_count: a.summary.final_count,
            stable_from_turn: a.summary.stable_from_turn,
            final_wavelength: a.summary.final_wavelength,
            picture: picture.to_string(),
        }
    }

    pub fn store(&self, dir: &Path) -> Result<()> {
        std::fs::create_dir_all(dir).map_err(io(dir))?;
        tools::output::write_atomic(&dir.join(Self::file(&self.id)), pretty(self)?.as_bytes())?;
        Ok(())
    }

    /// Every check earlier invocations stored in `dir`, in the directory's order (the
    /// report sorts them).
    pub fn load_all(dir: &Path) -> Result<Vec<DtCheck>> {
        let entries = match std::fs::read_dir(dir) {
            Ok(e) => e,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
            Err(e) => return Err(io(dir)(e)),
        };
        let mut checks = Vec::new();
        for entry in entries {
            let p = entry.map_err(io(dir))?.path();
            let name = p.file_name().and_then(|n| n.to_str()).unwrap_or("");
            if !(name.starts_with("dt-check-") && name.ends_with(".json")) {
                continue;
            }
            let text = std::fs::read_to_string(&p).map_err(io(&p))?;
            let c: DtCheck = serde_json::from_str(&text).map_err(|e| {
                CampaignError::Invalid(format!("{}: not a dt check: {e}", p.display()))
            })?;
            checks.push(c);
        }
        Ok(checks)
    }

    /// The section's paragraph, pictures relative to the report via `rel`.
    pub fn markdown(&self, rel: impl Fn(&str) -> String) -> String {
        let mut s = format!(
            "### dt check: {}'s first {} turns at dt {}\n\n\
             The same preset and seed (seed {}) at two time steps, analysed over the same \
             turns with the same tracker settings, so that a run at a dt other than the \
             paper's can be read beside the paper's.\n\n",
            self.id,
            turns_text(self.turns),
            self.runs
                .iter()
                .map(|r| format!("{}", r.dt))
                .collect::<Vec<_>>()
                .join(" and "),
            self.seed
        );
        let mut table = cmdline::Table::plain([
            "dt",
            "files",
            "onset turn",
            "bands",
            "final count",
            "count stable from",
            "final wavelength",
        ]);
        for r in &self.runs {
            table.row([
                r.dt.to_string(),
                r.source.to_string(),
                r.onset_turn.map_or("-".into(), |t| format!("{t:.1}")),
                r.bands.to_string(),
                r.final_count.to_string(),
                r.stable_from_turn.map_or("-".into(), |t| format!("{t:.1}")),
                r.final_wavelength.map_or("-".into(), |w| format!("{w:.1}")),
            ]);
        }
        s += &table.markdown();
        s.push('\n');
        for r in &self.runs {
            let _ = writeln!(
                s,
                "![run {} at dt {}, turns 0-{}]({})\n",
                self.id,
                r.dt,
                turns_text(self.turns),
                rel(&r.picture)
            );
        }
        s
    }
}
