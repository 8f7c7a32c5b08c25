//! One measurement run of the study: a setting (δt, skin, arithmetic) advanced from the
//! shared settled state for a few turns of steady rotation, sampled at fixed intervals of
//! simulated time, reduced to the observables the science uses:
//!
//! - granular temperature `T = ⟨|v − V_cell|²⟩/3` per grain, `V_cell` the mean velocity of
//!   the grains in the same 2 x 2 column of the drum's cross-section (averaged along the
//!   axis), so the solid-body rotation of the bed does not count as temperature;
//! - rotational kinetic energy per grain (`I = κ m d²/2`, from the engine's diagnostics);
//! - the free-surface slope angle ([`tools::profile`], all grains, the central 60% of the bed);
//! - the largest relative overlap over every step (what the stability guard checks) and the
//!   mean overlap of contacts over the samples;
//! - the growth per turn of the variance across axial slices (width 1) of the small-particle
//!   fraction ([`model::slices`]), the first sign of axial segregation;
//! - the power balance of [`crate::power`] and the measured `dE/dt`.

use crate::error::Result;
use crate::fit;
use crate::power::{self, Snapshot};
use model::Engine;
use model::ModelError;
use model::Real;
use model::RunConfig;
use model::Settled;
use model::slices;
use serde::{Deserialize, Serialize};
use tools::profile::{ProfileParams, SurfaceAccumulator};
use tools::scene::{Container, FrameView, Species};

/// Width of the cross-section columns over which the mean flow is taken out of the temperature.
pub const TEMPERATURE_CELL: f64 = 2.0;

/// What one run measured (means over the samples unless said otherwise).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Observables {
    #[serde(deserialize_with = "crate::json::nan_if_null")]
    pub temperature: f64,
    #[serde(deserialize_with = "crate::json::nan_if_null")]
    pub rotational_energy: f64,
    #[serde(deserialize_with = "crate::json::nan_if_null")]
    pub slope_deg: f64,
    /// Largest over every step.
    #[serde(deserialize_with = "crate::json::nan_if_null")]
    pub max_overlap: f64,
    #[serde(deserialize_with = "crate::json::nan_if_null")]
    pub mean_overlap: f64,
    /// Slope of the axial concentration variance against turns.
    #[serde(deserialize_with = "crate::json::nan_if_null")]
    pub variance_growth: f64,
    /// Variance at the first sample.
    #[serde(deserialize_with = "crate::json::nan_if_null")]
    pub variance_start: f64,
    #[serde(deserialize_with = "crate::json::nan_if_null")]
    pub wall_power: f64,
    #[serde(deserialize_with = "crate::json::nan_if_null")]
    pub dissipation: f64,
    /// `(E_end − E_start)/(t_end − t_start)`.
    #[serde(deserialize_with = "crate::json::nan_if_null")]
    pub energy_rate: f64,
    /// `(⟨P_wall⟩ + ⟨P_diss⟩ − dE/dt) / ⟨P_wall⟩`.
    #[serde(deserialize_with = "crate::json::nan_if_null")]
    pub balance_residual: f64,
    /// Standard errors of the time averages, from [`BLOCKS`] consecutive blocks.
    pub stderr: StdErrors,
}

/// Number of consecutive blocks the samples are cut into for the standard errors.
pub const BLOCKS: usize = 5;

/// Standard errors (absolute) of the time-averaged observables: the spread of the means of
/// [`BLOCKS`] consecutive blocks over √BLOCKS; for the variance growth, the fit's.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StdErrors {
    #[serde(deserialize_with = "crate::json::nan_if_null")]
    pub temperature: f64,
    #[serde(deserialize_with = "crate::json::nan_if_null")]
    pub rotational_energy: f64,
    #[serde(deserialize_with = "crate::json::nan_if_null")]
    pub slope_deg: f64,
    #[serde(deserialize_with = "crate::json::nan_if_null")]
    pub mean_overlap: f64,
    #[serde(deserialize_with = "crate::json::nan_if_null")]
    pub variance_growth: f64,
}

/// Standard error of the mean of `v` from `BLOCKS` consecutive blocks.
pub fn block_stderr(v: &[f64]) -> f64 {
    let b = BLOCKS.min(v.len());
    if b < 2 {
        return f64::NAN;
    }
    let means: Vec<f64> = (0..b)
        .map(|k| {
            let part = &v[k * v.len() / b..(k + 1) * v.len() / b];
            part.iter().sum::<f64>() / part.len() as f64
        })
        .collect();
    block_spread(&means)
}

/// `std(means)/√len` of block means.
fn block_spread(means: &[f64]) -> f64 {
    let b = means.len() as f64;
    if means.len() < 2 {
        return f64::NAN;
    }
    let m = means.iter().sum::<f64>() / b;
    let var = means.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (b - 1.0);
    (var / b).sqrt()
}

/// A finished measurement run.
#[derive(Clone, Debug)]
pub struct Measured {
    pub observables: Observables,
    /// Final positions, velocities and spins (the bit-identity check of the skin).
    pub final_state: Vec<[f64; 3]>,
    /// Exact positions at a few samples, for the frame-precision study.
    pub frames: Vec<Vec<[f64; 3]>>,
    pub steps: u64,
}

/// How a run is sampled.
#[derive(Clone, Copy, Debug)]
pub struct Sampling {
    pub turns: f64,
    pub sample_turns: f64,
    /// Keep the exact positions of about this many samples.
    pub keep_frames: usize,
    /// Added to particle 0's x velocity at the start (the chaos twin); 0 for none.
    pub perturb: f64,
    /// The power balance is sampled this often (it fluctuates faster than the rest).
    pub power_turns: f64,
}

/// `⟨|v − V_cell|²⟩/3` over the grains, cells of [`TEMPERATURE_CELL`] across the drum.
pub fn granular_temperature(diameter: f64, pos: &[[f64; 3]], vel: &[[f64; 3]]) -> f64 {
    let nc = (diameter / TEMPERATURE_CELL).ceil().max(1.0) as usize;
    let cell = |p: &[f64; 3]| {
        let ix = ((p[0] + 0.5 * diameter) / TEMPERATURE_CELL).floor();
        let iz = ((p[2] + 0.5 * diameter) / TEMPERATURE_CELL).floor();
        let c = |k: f64| (k.max(0.0) as usize).min(nc - 1);
        c(ix) * nc + c(iz)
    };
    let mut sum = vec![[0.0f64; 3]; nc * nc];
    let mut count = vec![0usize; nc * nc];
    for (p, v) in pos.iter().zip(vel) {
        let k = cell(p);
        count[k] += 1;
        for a in 0..3 {
            sum[k][a] += v[a];
        }
    }
    let mut t = 0.0;
    for (p, v) in pos.iter().zip(vel) {
        let k = cell(p);
        let m = count[k] as f64;
        t += (0..3).map(|a| (v[a] - sum[k][a] / m).powi(2)).sum::<f64>();
    }
    if pos.is_empty() {
        0.0
    } else {
        t / (3.0 * pos.len() as f64)
    }
}

/// Variance across slices of the small-particle fraction (empty slices skipped).
pub fn axial_variance(cfg: &RunConfig, species: &[u8], diameters: &[f64], pos: &[[f64; 3]]) -> f64 {
    let v = slices::slice_volumes(
        pos.iter().map(|p| p[1]),
        species,
        diameters,
        cfg.length,
        1.0,
        cfg.periodic(),
    )
    .small_fraction();
    let c: Vec<f64> = v.into_iter().filter(|x| x.is_finite()).collect();
    if c.len() < 2 {
        return 0.0;
    }
    let m = c.iter().sum::<f64>() / c.len() as f64;
    c.iter().map(|x| (x - m).powi(2)).sum::<f64>() / c.len() as f64
}

/// The tools' species of the engine's codes.
pub fn tool_species(species: &[u8]) -> Vec<Species> {
    species
        .iter()
        .map(|&s| if s == 0 { Species::Small } else { Species::Big })
        .collect()
}

/// Run `cfg` (its δt, skin and arithmetic `R`) from the settled state and measure.
/// A run the stability guard stops returns the guard's [`ModelError::Unstable`].
pub fn measure<R: Real>(
    s: &Settled,
    cfg: &RunConfig,
    sampling: Sampling,
    progress: &mut dyn FnMut(u64),
) -> std::result::Result<Result<Measured>, ModelError> {
    let mut ck = s.checkpoint.clone();
    ck.arithmetic = R::NAME;
    // Count steps (and so time, `step × δt`, in the guard's messages) from the settled state:
    // the settling steps were taken at another δt.
    ck.step = 0;
    if sampling.perturb != 0.0
        && let Some(v) = ck.velocities.first_mut()
    {
        v[0] += sampling.perturb;
    }
    let mut e = Engine::<R>::from_checkpoint(cfg, &s.species, &s.diameters, &ck)?;
    let spt = cfg.steps_per_turn();
    let total = (sampling.turns * spt).round().max(1.0) as u64;
    let every = ((sampling.sample_turns * spt).round() as u64).clamp(1, total);
    let samples = total / every;
    let stride = (samples / sampling.keep_frames.max(1) as u64).max(1);
    let n = e.len() as f64;
    let container = match Container::new(cfg.length, cfg.diameter, cfg.periodic()) {
        Ok(c) => c,
        Err(err) => return Ok(Err(err.into())),
    };
    let mut surface = match SurfaceAccumulator::new(container, ProfileParams::default()) {
        Ok(a) => a,
        Err(err) => return Ok(Err(err.into())),
    };
    let mut block_surfaces = Vec::new();
    for _ in 0..BLOCKS {
        match SurfaceAccumulator::new(container, ProfileParams::default()) {
            Ok(a) => block_surfaces.push(a),
            Err(err) => return Ok(Err(err.into())),
        }
    }
    let power_every = ((sampling.power_turns * spt).round() as u64).clamp(1, every);
    let (mut pw, mut pd, mut np) = (0.0, 0.0, 0u64);
    let species = tool_species(&s.species);
    let (e_start, t_start) = (e.diagnostics().total_energy(), e.time());
    let mut max_overlap: f64 = 0.0;
    let (mut temp, mut rot, mut mov) = (Vec::new(), Vec::new(), Vec::new());
    let (mut turns, mut vars) = (Vec::new(), Vec::new());
    let mut frames = Vec::new();
    let mut k = 0u64;
    let mut done = 0u64;
    while done + every <= total {
        for j in 1..=every {
            e.run_steps(1)?;
            max_overlap = max_overlap.max(e.last_max_overlap());
            if j % power_every == 0 {
                let (x, v, w) = (
                    e.positions_f64(),
                    e.velocities_f64(),
                    e.angular_velocities_f64(),
                );
                let p = power::power(
                    cfg,
                    &Snapshot {
                        species: &s.species,
                        diameters: &s.diameters,
                        positions: &x,
                        velocities: &v,
                        spins: &w,
                    },
                );
                pw += p.wall_input;
                pd += p.dissipation;
                np += 1;
            }
        }
        done += every;
        progress(every);
        let d = e.diagnostics();
        let (x, v) = (e.positions_f64(), e.velocities_f64());
        temp.push(granular_temperature(cfg.diameter, &x, &v));
        rot.push(d.kinetic_rotational / n);
        mov.push(d.mean_overlap);
        turns.push(e.turn());
        vars.push(axial_variance(cfg, &s.species, &s.diameters, &x));
        let view = FrameView {
            positions: &x,
            diameters: &s.diameters,
            species: &species,
        };
        let block = ((k as usize * BLOCKS) / samples.max(1) as usize).min(BLOCKS - 1);
        if let Err(err) = surface
            .add_frame(&view)
            .and_then(|_| block_surfaces[block].add_frame(&view))
        {
            return Ok(Err(err.into()));
        }
        if k.is_multiple_of(stride) && frames.len() < sampling.keep_frames {
            frames.push(x);
        }
        k += 1;
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
    let energy_rate = (e.diagnostics().total_energy() - e_start) / (e.time() - t_start);
    let (wall_power, dissipation) = (pw / np.max(1) as f64, pd / np.max(1) as f64);
    let block_slopes: Vec<f64> = block_surfaces
        .into_iter()
        .filter_map(|a| a.finish().fit_all.map(|f| f.angle_deg))
        .collect();
    let slope_deg = surface.finish().fit_all.map_or(f64::NAN, |f| f.angle_deg);
    let (variance_growth, variance_se) =
        fit::line(&turns, &vars).map_or((f64::NAN, f64::NAN), |l| (l.0, l.2));
    let mut final_state = e.positions_f64();
    final_state.extend(e.velocities_f64());
    final_state.extend(e.angular_velocities_f64());
    Ok(Ok(Measured {
        observables: Observables {
            temperature: mean(&temp),
            rotational_energy: mean(&rot),
            slope_deg,
            max_overlap,
            mean_overlap: mean(&mov),
            variance_growth,
            variance_start: vars.first().copied().unwrap_or(f64::NAN),
            wall_power,
            dissipation,
            energy_rate,
            balance_residual: (wall_power + dissipation - energy_rate) / wall_power,
            stderr: StdErrors {
                temperature: block_stderr(&temp),
                rotational_energy: block_stderr(&rot),
                slope_deg: block_spread(&block_slopes),
                mean_overlap: block_stderr(&mov),
                variance_growth: variance_se,
            },
        },
        final_state,
        frames,
        steps: done,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solid_body_rotation_has_no_temperature_and_noise_does() {
        let mut pos = Vec::new();
        let mut vel = Vec::new();
        // Grains on a grid, all moving with the same velocity inside each column.
        for i in 0..8 {
            for j in 0..8 {
                let (x, z) = (-3.5 + i as f64, -3.5 + j as f64);
                pos.push([x, 0.0, z]);
                vel.push([-0.5 * z, 0.0, 0.5 * x]);
            }
        }
        let uniform: Vec<[f64; 3]> = pos.iter().map(|_| [1.0, 2.0, 0.0]).collect();
        assert!(granular_temperature(8.0, &pos, &uniform) < 1e-24);
        let rot = granular_temperature(8.0, &pos, &vel);
        // Within a 2 x 2 column the rotation leaves a spread of ±0.25 per component.
        assert!((rot - 2.0 * 0.0625 / 3.0).abs() < 1e-12, "{rot}");
        let mut hot = vel.clone();
        for (k, v) in hot.iter_mut().enumerate() {
            v[1] += if k % 2 == 0 { 1.0 } else { -1.0 };
        }
        assert!(granular_temperature(8.0, &pos, &hot) > rot + 0.3);
    }
}
