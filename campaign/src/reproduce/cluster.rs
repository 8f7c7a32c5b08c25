//! A tier of Table I on a Slurm cluster: its runs become the points of a sweep plan in the
//! data folder, so that `crate::slurm` (the sweep's job array, `sbatch`, `squeue`/`sacct`
//! status) submits them unchanged; each array task runs `granrot-sweep task`, which runs or
//! resumes one run as the local runner does. The runs' files then lie in `<data>/runs/`,
//! where `granrot-reproduce --report-only` reads them (as chains of pieces).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::PlannedRun;
use crate::error::{Result, io};
use crate::sweep::{Plan, Point, SlurmOptions};

/// Where a data folder that holds a submitted plan keeps its run files.
pub fn runs_dir(data: &Path) -> PathBuf {
    data.join("runs")
}

/// Whether `data` holds a plan written by a submit (its runs are then in [`runs_dir`]).
pub fn is_submitted(data: &Path) -> bool {
    data.join("plan.json").is_file()
}

/// Grains per worker thread that [`threads_for`] aims at. A's 4,664 grains run 1.79x faster
/// on 2 threads than on 1 (2,332 per thread, PERFORMANCE.md); thread counts above 2 were
/// never measured here, so this is a rule of thumb, not a fit.
pub const GRAINS_PER_THREAD: u64 = 2_500;
/// The most threads [`threads_for`] gives one run.
pub const MAX_THREADS: usize = 16;

/// Worker threads of a run of `particles` grains on a cluster node: one per
/// [`GRAINS_PER_THREAD`] grains (rounded up), 1 to [`MAX_THREADS`]. Same bits for any count.
pub fn threads_for(particles: u64) -> usize {
    (particles.div_ceil(GRAINS_PER_THREAD) as usize).clamp(1, MAX_THREADS)
}

/// The sweep plan of `runs` (planned into [`runs_dir`]`(data)`), named `name`; `threads`
/// per task, or 0: each run's from its size ([`threads_for`]).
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
            // The task's configuration names every field, so the skin a local run of the same
            // command gets from its step (`RunConfig::skin_for`) is written into it.
            config.skin = model::RunConfig::skin_for(config.dt);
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
                threads: (threads == 0).then(|| threads_for(r.particles)),
            }
        })
        .collect::<Vec<_>>();
    // The runs were planned into runs_dir(data), which is where the plan puts each point's
    // file (<dir>/runs/<name>.mcap): the report reads them there.
    Ok(Plan {
        name: name.to_string(),
        dir,
        axes: Vec::new(),
        threads: threads.max(1),
        speed,
        slurm,
        points,
    })
}
