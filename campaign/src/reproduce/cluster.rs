//! A tier of Table I on a Slurm cluster: its runs become the points of a sweep plan in the
//! data folder, so that `crate::slurm` (the sweep's job array, `sbatch`, `squeue`/`sacct`
//! status) submits them unchanged; each array task runs `granrot-sweep task`, which runs or
//! resumes one run as the local runner does. The runs' files then lie in `<data>/runs/`,
//! where `granrot-reproduce --report-only` reads them (as chains of pieces).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::PlannedRun;
use crate::error::{CampaignError, Result, io};
use crate::sweep::{Plan, Point, SlurmOptions};

/// Where a data folder that holds a submitted plan keeps its run files.
pub fn runs_dir(data: &Path) -> PathBuf {
    data.join("runs")
}

/// Whether `data` holds a plan written by a submit (its runs are then in [`runs_dir`]).
pub fn is_submitted(data: &Path) -> bool {
    data.join("plan.json").is_file()
}

/// The sweep plan of `runs` (planned into [`runs_dir`]`(data)`), named `name`.
pub fn plan(
    name: &str,
    data: &Path,
    runs: &[PlannedRun],
    threads: usize,
    speed: f64,
    slurm: SlurmOptions,
) -> Result<Plan> {
    std::fs::create_dir_all(data).map_err(io(data))?;
    let dir = std::fs::canonicalize(data).map_err(io(data))?;
    let points = runs
        .iter()
        .enumerate()
        .map(|(index, r)| {
            let mut config = r.preset.config.clone();
            config.seed = r.seed;
            config.turns = r.turns;
            Point {
                index,
                name: r.spec.name.clone(),
                grid_point: index,
                seed: r.seed,
                values: BTreeMap::new(),
                particles: r.particles as usize,
                steps: (r.turns * config.steps_per_turn()).round() as u64,
                turns: r.turns,
                config,
            }
        })
        .collect::<Vec<_>>();
    let plan = Plan {
        name: name.to_string(),
        dir,
        axes: Vec::new(),
        threads: threads.max(1),
        speed,
        slurm,
        points,
    };
    // The report reads each run where the plan puts it.
    for (r, p) in runs.iter().zip(&plan.points) {
        let want = plan.output_path(p);
        if r.spec.output.file_name() != want.file_name() {
            return Err(CampaignError::Invalid(format!(
                "run {} is planned into {}, the cluster's plan into {}",
                r.spec.name,
                r.spec.output.display(),
                want.display()
            )));
        }
    }
    Ok(plan)
}
