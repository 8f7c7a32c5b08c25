//! Conservation audits shared by the physics tests and the accuracy study: the
//! model with every dissipative term switched off, and the largest energy error of a run.
//!
//! With γ_n = γ_s = 0 (Eqs. (2)-(3) vanish) and a still drum, only the WCA repulsion
//! (Eq. (1)) and gravity act, both conservative, so `E = K_t + K_r + U` is a constant of
//! the motion; leapfrog keeps its error bounded and of order δt².

use crate::engine::Engine;
use crate::error::ModelError;
use crate::params::RunConfig;
use crate::real::Real;

/// `c` with normal damping and all sliding friction off and the drum (nearly) still
/// (Ω must be non-zero: a turn is 2π/Ω).
pub fn conservative(mut c: RunConfig) -> RunConfig {
    c.gamma_n = 0.0;
    c.gamma_bb = 0.0;
    c.gamma_ss = 0.0;
    c.gamma_bw = 0.0;
    c.gamma_sw = 0.0;
    c.omega = 1e-9;
    c
}

/// Energies of a run sampled every `sample` steps for `steps` steps.
#[derive(Clone, Debug, PartialEq)]
pub struct EnergyTrace {
    /// Total energy at the start.
    pub e0: f64,
    /// Largest `|E(t) − E(0)|` over the samples.
    pub worst: f64,
    /// `E(end) − E(0)`.
    pub net: f64,
    /// Largest rise of `E` between consecutive samples (0 if it never rose).
    pub largest_rise: f64,
    /// Total energy at each sample, the start included.
    pub samples: Vec<f64>,
}

/// Advance `e` by `steps` steps, sampling the total energy every `sample` steps.
pub fn energy_trace<R: Real>(
    e: &mut Engine<R>,
    steps: u64,
    sample: u64,
) -> Result<EnergyTrace, ModelError> {
    let sample = sample.max(1);
    let e0 = e.diagnostics().total_energy();
    let mut samples = vec![e0];
    let mut done = 0;
    while done < steps {
        let k = sample.min(steps - done);
        e.run_steps(k)?;
        done += k;
        samples.push(e.diagnostics().total_energy());
    }
    let worst = samples.iter().map(|x| (x - e0).abs()).fold(0.0, f64::max);
    let largest_rise = samples.windows(2).map(|w| w[1] - w[0]).fold(0.0, f64::max);
    Ok(EnergyTrace {
        e0,
        worst,
        net: samples.last().copied().unwrap_or(e0) - e0,
        largest_rise,
        samples,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn conservative_switches_off_every_dissipative_term() {
        let c = conservative(RunConfig::default());
        assert_eq!(
            c.gamma_n + c.gamma_bb + c.gamma_ss + c.gamma_bw + c.gamma_sw,
            0.0
        );
        assert!(c.omega.abs() < 1e-6 && c.omega != 0.0);
    }

    #[test]
    fn a_conservative_bed_keeps_its_energy_and_a_damped_one_loses_it() {
        let base = RunConfig {
            diameter: 8.0,
            length: 6.0,
            threads: 1,
            ..RunConfig::default()
        };
        let mut e = Engine::<f64>::new(&conservative(base.clone())).unwrap();
        let t = energy_trace(&mut e, 400, 20).unwrap();
        assert_eq!(t.samples.len(), 21);
        // The bed falls and bounces: compare with the kinetic energy it then carries.
        let k = e.diagnostics().kinetic_translational;
        assert!(k > 10.0 && t.worst < 0.01 * k, "kinetic {k}: {t:?}");
        let mut d = Engine::<f64>::new(&RunConfig {
            omega: 1e-9,
            ..base
        })
        .unwrap();
        let t = energy_trace(&mut d, 400, 20).unwrap();
        assert!(t.net < 0.0, "damped bed gained energy: {}", t.net);
    }
}
