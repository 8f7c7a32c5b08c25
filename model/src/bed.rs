//! A settled bed: a run's initial state stepped with the drum turning until the grains have
//! come to rest in the lower part of the drum (Sec. II of the paper starts its measurements
//! from such a bed). Benchmarks and studies start from one, so that what they time or
//! compare is production steps, not the fall from the lattice.

use crate::engine::{Checkpoint, Engine};
use crate::error::ModelError;
use crate::params::RunConfig;
use crate::real::Real;
use std::time::Instant;

/// A settled bed to start from.
pub struct Settled {
    pub config: RunConfig,
    pub species: Vec<u8>,
    pub diameters: Vec<f64>,
    pub checkpoint: Checkpoint,
    pub settle_seconds: f64,
}

impl Settled {
    /// An engine on `threads` threads resumed from the settled state.
    pub fn engine<R: Real>(&self, threads: usize) -> Result<Engine<R>, ModelError> {
        let cfg = RunConfig {
            threads,
            ..self.config.clone()
        };
        Engine::from_checkpoint(&cfg, &self.species, &self.diameters, &self.checkpoint)
    }
}

/// Run `steps` steps of `cfg` from its initial state with the drum turning.
pub fn settle<R: Real>(cfg: &RunConfig, steps: u64) -> Result<Settled, ModelError> {
    let t = Instant::now();
    let mut e = Engine::<R>::new(cfg)?;
    e.run_steps(steps)?;
    Ok(Settled {
        config: cfg.clone(),
        species: e.species().to_vec(),
        diameters: e.diameters().to_vec(),
        checkpoint: e.checkpoint(),
        settle_seconds: t.elapsed().as_secs_f64(),
    })
}
