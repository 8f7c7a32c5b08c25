//! The simulation engine: particle state in flat per-property arrays and the step pipeline
//! `kick-drift → (rebuild neighbours) → forces → kick` of the paper's leapfrog (Sec. II).
//!
//! Integration, per step of δt: `v += δt/2 a`, `ω += δt/2 α`, `r += δt v`; all forces are then
//! evaluated with these half-step `v` and `ω` (damping and friction see them); finally
//! `v += δt/2 a`, `ω += δt/2 α`. No rotational coordinates are kept.
//!
//! Forces: for each particle, pairs from the neighbour list (ascending id), then the curved
//! wall, then the nearer end cap, all through [`contact::contact`]; `a = F/m − g ẑ`,
//! `α = −(Σ r̂ × f_s)/(κ m d)` with `m = d³`.
//!
//! Every parallel loop works on fixed chunks of particles and each particle's sums are
//! ordered by particle id, so results are bit-identical for any thread count. The arrays
//! hold the particles in cell order, re-sorted every [`REARRANGE_EVERY`] neighbour-list
//! builds so that neighbours in space stay neighbours in memory; `id` names each place's particle, sums and
//! reductions follow the ids, and everything the engine hands out is in id order, so the
//! arrangement never changes a result.

use crate::chunks::{self, Team};
use crate::contact::{self, CUTOFF2_FACTOR, Coefficients};
use crate::container::Container;
use crate::error::SimError;
use crate::init::{self, BIG};
use crate::neighbor::{Bounds, CHUNK, NeighborList, min_image};
use crate::params::RunConfig;
use crate::real::Real;
use crate::vec::Vec3;
use rayon::prelude::*;
use std::sync::Arc;

/// List builds between re-sorts of the particle arrays by cell. Particles drift apart slowly
/// compared with the list's life, so sorting at every build (a copy of every array) costs
/// more than the locality it restores.
pub const REARRANGE_EVERY: u64 = 8;

/// Full state needed to continue a run bit-exactly, in f64 and particle-id order.
#[derive(Clone, Debug, PartialEq)]
pub struct Checkpoint {
    pub step: u64,
    pub positions: Vec<[f64; 3]>,
    pub velocities: Vec<[f64; 3]>,
    pub angular_velocities: Vec<[f64; 3]>,
    pub accelerations: Vec<[f64; 3]>,
    pub angular_accelerations: Vec<[f64; 3]>,
    pub rng_state: u64,
    pub rebuilds: u64,
    pub arithmetic: &'static str,
}

/// Whole-system observables at one instant.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Diagnostics {
    pub kinetic_translational: f64,
    pub kinetic_rotational: f64,
    /// Gravitational plus repulsive (WCA) potential energy.
    pub potential: f64,
    /// Largest relative overlap `1 − r/d_ij` over all contacts (0 if none overlap).
    pub max_overlap: f64,
    /// Mean of `max(0, 1 − r/d_ij)` over all contacts.
    pub mean_overlap: f64,
    /// Pairs and particle-wall contacts within the interaction range.
    pub contacts: u64,
}

impl Diagnostics {
    pub fn total_energy(&self) -> f64 {
        self.kinetic_translational + self.kinetic_rotational + self.potential
    }
}

/// Counts of the last step's work, for the guard and the benchmarks.
#[derive(Clone, Copy, Debug, Default)]
struct StepStats<R> {
    /// Smallest `r² / d_ij²` over contacts (1 = touching at the nominal diameter).
    min_ratio2: R,
    min_ratio_particle: usize,
    /// The same over particle pairs only (walls excluded).
    pair_min_ratio2: R,
}

pub struct Engine<R: Real> {
    cfg: RunConfig,
    // Per-particle arrays, in cell order (place `i` holds particle `id[i]`).
    pos: Vec<Vec3<R>>,
    vel: Vec<Vec3<R>>,
    omega: Vec<Vec3<R>>,
    acc: Vec<Vec3<R>>,
    alpha: Vec<Vec3<R>>,
    place_species: Vec<u8>,
    /// The particle at each place, and the place of each particle.
    id: Vec<u32>,
    at: Vec<u32>,
    // In id order, as handed out.
    species: Vec<u8>,
    diameters_f64: Vec<f64>,
    diam: Vec<R>,
    inv_mass: Vec<R>,
    inv_kmd: Vec<R>,
    ref_pos: Vec<Vec3<R>>,
    nbl: NeighborList,
    /// Force and spin torque of each listed pair, on its lower-id particle.
    pair: Vec<PairForce<R>>,
    container: Container<R>,
    bounds: Bounds,
    coef_pp: [[Coefficients<R>; 2]; 2],
    coef_w: [Coefficients<R>; 2],
    step: u64,
    rng_state: u64,
    rebuilds_before: u64,
    /// Re-sort the arrays by cell at every this many list builds (0: never), counting builds
    /// since the last sort (the first build keeps the given order).
    rearrange_every: u64,
    builds_since_sort: u64,
    last: StepStats<R>,
    pool: Arc<rayon::ThreadPool>,
}

impl<R: Real> Engine<R> {
    /// A new run from the configuration's initial state.
    pub fn new(cfg: &RunConfig) -> Result<Self, SimError> {
        cfg.validate()?;
        let s = init::initial_state(cfg);
        if s.positions.is_empty() {
            return Err(SimError::Config(format!(
                "no lattice site fits: density {} in a {}x{} cylinder places no particle; raise `density` or the size",
                cfg.density, cfg.diameter, cfg.length
            )));
        }
        let zeros = vec![[0.0; 3]; s.positions.len()];
        let mut e = Self::assemble(
            cfg,
            &s.species,
            &s.diameters,
            &s.positions,
            &s.velocities,
            &zeros,
            s.rng_state,
        )?;
        e.compute_forces(None);
        // Lattice neighbours closer than their contact diameter: the density cannot be placed.
        // (Walls are left out: the filling rule keeps sites 1 from the wall, inside the
        // contact diameter (d + 1)/2 of a big grain, as the paper's rule implies.)
        if e.last.pair_min_ratio2.f64() < 1.0 {
            return Err(SimError::Config(format!(
                "density {} cannot be placed: initial lattice neighbours overlap by {:.0}% of their contact diameter; lower `density` or `big`",
                cfg.density,
                100.0 * (1.0 - e.last.pair_min_ratio2.f64().sqrt())
            )));
        }
        Ok(e)
    }

    /// Continue from a checkpoint; `species` and `diameters` are the run's particles.
    pub fn from_checkpoint(
        cfg: &RunConfig,
        species: &[u8],
        diameters: &[f64],
        ck: &Checkpoint,
    ) -> Result<Self, SimError> {
        cfg.validate()?;
        let n = species.len();
        let lens = [
            diameters.len(),
            ck.positions.len(),
            ck.velocities.len(),
            ck.angular_velocities.len(),
            ck.accelerations.len(),
            ck.angular_accelerations.len(),
        ];
        if lens.iter().any(|&l| l != n) {
            return Err(SimError::Resume(format!(
                "checkpoint arrays {lens:?} do not match {n} particles"
            )));
        }
        if ck.arithmetic != R::NAME {
            return Err(SimError::Resume(format!(
                "checkpoint was written in {} arithmetic, this run uses {}; pass --arithmetic {}",
                ck.arithmetic,
                R::NAME,
                ck.arithmetic
            )));
        }
        let mut e = Self::assemble(
            cfg,
            species,
            diameters,
            &ck.positions,
            &ck.velocities,
            &ck.angular_velocities,
            ck.rng_state,
        )?;
        // The arrays are in cell order by now; the checkpoint is in id order.
        let by_place = |v: &[[f64; 3]], id: &[u32]| -> Vec<Vec3<R>> {
            id.iter().map(|&o| Vec3::from_f64(v[o as usize])).collect()
        };
        e.acc = by_place(&ck.accelerations, &e.id);
        e.alpha = by_place(&ck.angular_accelerations, &e.id);
        e.step = ck.step;
        e.rebuilds_before = ck.rebuilds.saturating_sub(1);
        Ok(e)
    }

    /// A run from explicit particles (tests, custom scenes): forces are evaluated at once.
    pub fn with_particles(
        cfg: &RunConfig,
        species: &[u8],
        diameters: &[f64],
        positions: &[[f64; 3]],
        velocities: &[[f64; 3]],
        spins: &[[f64; 3]],
    ) -> Result<Self, SimError> {
        cfg.validate()?;
        let n = species.len();
        if [
            diameters.len(),
            positions.len(),
            velocities.len(),
            spins.len(),
        ]
        .iter()
        .any(|&l| l != n)
        {
            return Err(SimError::Config("particle arrays differ in length".into()));
        }
        let mut e = Self::assemble(
            cfg, species, diameters, positions, velocities, spins, cfg.seed,
        )?;
        e.compute_forces(None);
        Ok(e)
    }

    #[allow(clippy::too_many_arguments)]
    fn assemble(
        cfg: &RunConfig,
        species: &[u8],
        diameters: &[f64],
        positions: &[[f64; 3]],
        velocities: &[[f64; 3]],
        spins: &[[f64; 3]],
        rng_state: u64,
    ) -> Result<Self, SimError> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(cfg.threads)
            .build()
            .map_err(|e| SimError::Config(format!("cannot start {} threads: {e}", cfg.threads)))?;
        let fr = cfg.friction();
        let coef = |g: f64, mu: f64| Coefficients {
            gamma_n: R::of(cfg.gamma_n),
            gamma_s: R::of(g),
            mu: R::of(mu),
        };
        let mut coef_pp = [[coef(0.0, 0.0); 2]; 2];
        for (a, row) in coef_pp.iter_mut().enumerate() {
            for (b, c) in row.iter_mut().enumerate() {
                *c = coef(fr.gamma_pp[a][b], fr.mu_pp[a][b]);
            }
        }
        let coef_w = [
            coef(fr.gamma_w[0], fr.mu_w[0]),
            coef(fr.gamma_w[1], fr.mu_w[1]),
        ];
        let diam: Vec<R> = diameters.iter().map(|&d| R::of(d)).collect();
        let pos: Vec<Vec3<R>> = positions.iter().map(|&p| Vec3::from_f64(p)).collect();
        let n = pos.len();
        let species: Vec<u8> = species.iter().map(|&s| s.min(BIG)).collect();
        Ok(Self {
            cfg: cfg.clone(),
            vel: velocities.iter().map(|&v| Vec3::from_f64(v)).collect(),
            omega: spins.iter().map(|&w| Vec3::from_f64(w)).collect(),
            acc: vec![Vec3::zero(); n],
            alpha: vec![Vec3::zero(); n],
            place_species: species.clone(),
            species,
            id: (0..n as u32).collect(),
            at: (0..n as u32).collect(),
            diameters_f64: diameters.to_vec(),
            inv_mass: diameters
                .iter()
                .map(|&d| R::of(1.0 / (d * d * d)))
                .collect(),
            inv_kmd: diameters
                .iter()
                .map(|&d| R::of(1.0 / (cfg.kappa * d * d * d * d)))
                .collect(),
            diam,
            ref_pos: pos.clone(),
            pos,
            nbl: NeighborList::default(),
            pair: Vec::new(),
            container: Container {
                half_diameter: R::of(0.5 * cfg.diameter),
                half_length: R::of(0.5 * cfg.length),
                capped: !cfg.periodic(),
                omega: R::of(cfg.omega),
            },
            bounds: Bounds {
                diameter: cfg.diameter,
                length: cfg.length,
                periodic: cfg.periodic(),
            },
            coef_pp,
            coef_w,
            step: 0,
            rng_state,
            rebuilds_before: 0,
            rearrange_every: REARRANGE_EVERY,
            builds_since_sort: 0,
            last: StepStats {
                min_ratio2: R::infinity(),
                min_ratio_particle: 0,
                pair_min_ratio2: R::infinity(),
            },
            pool: Arc::new(pool),
        }
        .with_list())
    }

    fn with_list(mut self) -> Self {
        self.rebuild();
        self
    }

    fn rebuild(&mut self) {
        if self.rearrange_every > 0 && self.builds_since_sort >= self.rearrange_every {
            let order = self
                .nbl
                .cell_order(&self.pos, &self.diam, self.bounds, self.cfg.skin);
            self.rearrange(&order);
            self.builds_since_sort = 0;
        }
        self.builds_since_sort += 1;
        self.nbl
            .build(&self.pos, &self.diam, &self.id, self.bounds, self.cfg.skin);
        self.ref_pos.copy_from_slice(&self.pos);
    }

    /// How often the arrays are re-sorted by cell: at every `k`-th list build, never if 0
    /// (default [`REARRANGE_EVERY`]). Results do not depend on it; only speed does.
    pub fn set_rearrange_every(&mut self, k: u64) {
        self.rearrange_every = k;
    }

    /// Moves the particle at place `order[k]` to place `k`, in every per-particle array.
    fn rearrange(&mut self, order: &[u32]) {
        fn by<T: Copy>(v: &mut Vec<T>, order: &[u32]) {
            *v = order.iter().map(|&k| v[k as usize]).collect();
        }
        by(&mut self.pos, order);
        by(&mut self.vel, order);
        by(&mut self.omega, order);
        by(&mut self.acc, order);
        by(&mut self.alpha, order);
        by(&mut self.place_species, order);
        by(&mut self.diam, order);
        by(&mut self.inv_mass, order);
        by(&mut self.inv_kmd, order);
        by(&mut self.id, order);
        for (i, &id) in self.id.iter().enumerate() {
            self.at[id as usize] = i as u32;
        }
    }

    /// A per-particle array in id order.
    fn by_id(&self, v: &[Vec3<R>]) -> Vec<[f64; 3]> {
        self.at.iter().map(|&i| v[i as usize].to_f64()).collect()
    }

    pub fn config(&self) -> &RunConfig {
        &self.cfg
    }
    pub fn len(&self) -> usize {
        self.pos.len()
    }
    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }
    /// Threads the engine steps on: `threads` of the configuration, or every core for 0.
    pub fn threads(&self) -> usize {
        self.pool.current_num_threads()
    }
    pub fn step_count(&self) -> u64 {
        self.step
    }
    /// Simulated time, `step × δt`.
    pub fn time(&self) -> f64 {
        self.step as f64 * self.cfg.dt
    }
    /// Simulated cylinder turns, `Ω t / 2π`.
    pub fn turn(&self) -> f64 {
        self.time() * self.cfg.omega.abs() / std::f64::consts::TAU
    }
    pub fn species(&self) -> &[u8] {
        &self.species
    }
    pub fn diameters(&self) -> &[f64] {
        &self.diameters_f64
    }
    /// Neighbour-list builds so far (including any before a resume).
    pub fn rebuilds(&self) -> u64 {
        self.rebuilds_before + self.nbl.builds
    }
    /// Pairs in the neighbour list (each once).
    pub fn neighbor_entries(&self) -> usize {
        self.nbl.len()
    }
    /// Partners in the longest row of the neighbour list.
    pub fn longest_neighbor_row(&self) -> usize {
        (0..self.len())
            .map(|i| self.nbl.of(i).len())
            .max()
            .unwrap_or(0)
    }
    /// Largest relative overlap `1 − r/d_ij` over the contacts of the last force evaluation
    /// (pairs and walls; what the stability guard compares with `max_overlap`), 0 if none
    /// overlap.
    pub fn last_max_overlap(&self) -> f64 {
        (1.0 - self.last.min_ratio2.f64().sqrt()).max(0.0)
    }
    /// Bytes of particle state and neighbour structures.
    pub fn memory_bytes(&self) -> usize {
        let v = std::mem::size_of::<Vec3<R>>();
        let s = std::mem::size_of::<R>();
        self.len() * (6 * v + 3 * s + 2 + 8 + 8)
            + self.nbl.memory_bytes()
            + self.pair.capacity() * std::mem::size_of::<PairForce<R>>()
    }
    pub fn positions_f64(&self) -> Vec<[f64; 3]> {
        self.by_id(&self.pos)
    }
    /// Positions as one flat xyz-interleaved slice, for the frame codec.
    pub fn positions_xyz(&self) -> Vec<f64> {
        self.at
            .iter()
            .flat_map(|&i| self.pos[i as usize].to_f64())
            .collect()
    }
    pub fn accelerations_f64(&self) -> Vec<[f64; 3]> {
        self.by_id(&self.acc)
    }
    pub fn angular_accelerations_f64(&self) -> Vec<[f64; 3]> {
        self.by_id(&self.alpha)
    }
    pub fn velocities_f64(&self) -> Vec<[f64; 3]> {
        self.by_id(&self.vel)
    }
    pub fn angular_velocities_f64(&self) -> Vec<[f64; 3]> {
        self.by_id(&self.omega)
    }

    pub fn checkpoint(&self) -> Checkpoint {
        Checkpoint {
            step: self.step,
            positions: self.by_id(&self.pos),
            velocities: self.by_id(&self.vel),
            angular_velocities: self.by_id(&self.omega),
            accelerations: self.by_id(&self.acc),
            angular_accelerations: self.by_id(&self.alpha),
            rng_state: self.rng_state,
            rebuilds: self.rebuilds(),
            arithmetic: R::NAME,
        }
    }

    /// Advance one timestep. With several threads, each call starts and stops the engine's
    /// team of threads; [`Engine::run_steps`] keeps it for all its steps.
    pub fn step(&mut self) -> Result<(), SimError> {
        self.run_steps(1)
    }

    /// Advance `n` timesteps, stopping at the first failure. The team of `threads` threads
    /// (`chunks::Team`) stays awake between passes until it returns.
    pub fn run_steps(&mut self, n: u64) -> Result<(), SimError> {
        Team::scope(self.threads(), || {
            for _ in 0..n {
                self.step_inner()?;
            }
            Ok(())
        })
    }

    fn step_inner(&mut self) -> Result<(), SimError> {
        let dt = R::of(self.cfg.dt);
        let hdt = R::of(0.5 * self.cfg.dt);
        let container = self.container;
        let periodic = self.bounds.periodic;
        let (period, half) = (R::of(self.cfg.length), R::of(0.5 * self.cfg.length));
        // Kick and drift, tracking the largest move since the last list build and the first
        // particle (by id) that left the container or became non-finite.
        let id = &self.id;
        let tasks: Vec<_> = self
            .pos
            .chunks_mut(CHUNK)
            .zip(self.vel.chunks_mut(CHUNK))
            .zip(self.omega.chunks_mut(CHUNK))
            .zip(self.acc.chunks(CHUNK).zip(self.alpha.chunks(CHUNK)))
            .zip(self.ref_pos.chunks(CHUNK))
            .collect();
        let (max_d2, bad) = chunks::run(tasks, |c, ((((p, v), w), (a, al)), rp)| {
            let mut m = R::zero();
            let mut bad = usize::MAX;
            for k in 0..p.len() {
                v[k] += a[k] * hdt;
                w[k] += al[k] * hdt;
                let mut q = p[k] + v[k] * dt;
                if periodic {
                    if q.y >= half {
                        q.y -= period;
                    } else if q.y < -half {
                        q.y += period;
                    }
                }
                p[k] = q;
                if !(q.is_finite() && container.contains(q) && w[k].is_finite()) {
                    bad = bad.min(id[c * CHUNK + k] as usize);
                }
                let mut d = q - rp[k];
                if periodic {
                    d.y = min_image(d.y, period, half);
                }
                m = m.max(d.norm2());
            }
            (m, bad)
        })
        .into_iter()
        .fold((R::zero(), usize::MAX), |a, b| (a.0.max(b.0), a.1.min(b.1)));
        self.step += 1;
        if bad != usize::MAX {
            return Err(self.escaped(bad));
        }
        let skin = R::of(self.cfg.skin);
        // NaN displacements also force a rebuild.
        if max_d2 * R::of(4.0) >= skin * skin || max_d2.is_nan() {
            self.rebuild();
        }
        self.compute_forces(Some(hdt));
        let bound = R::of(1.0 - self.cfg.max_overlap);
        if self.last.min_ratio2 < bound * bound || self.last.min_ratio2.is_nan() {
            let i = self.last.min_ratio_particle;
            let ov = 100.0 * (1.0 - self.last.min_ratio2.f64().sqrt());
            return Err(self.unstable(format!(
                "particle {i} overlaps a neighbour or wall by {ov:.1}% of the contact diameter (limit {:.0}%)",
                100.0 * self.cfg.max_overlap
            )));
        }
        Ok(())
    }

    fn unstable(&self, what: String) -> SimError {
        SimError::Unstable {
            step: self.step,
            time: self.time(),
            what,
            advice: format!(
                "reduce dt (now {}; the paper uses 0.005) or check the parameters",
                self.cfg.dt
            ),
        }
    }

    /// The error for particle (id) `i`.
    fn escaped(&self, i: usize) -> SimError {
        let place = self.at[i] as usize;
        let p = self.pos[place].to_f64();
        let what = if !self.pos[place].is_finite() || !self.omega[place].is_finite() {
            format!("particle {i} has a non-finite position or spin")
        } else {
            let rho = (p[0] * p[0] + p[2] * p[2]).sqrt();
            format!(
                "particle {i} left the container (distance from axis {rho:.3}, D/2 = {}; y = {:.3}, L/2 = {})",
                0.5 * self.cfg.diameter,
                p[1],
                0.5 * self.cfg.length
            )
        };
        self.unstable(what)
    }

    /// Evaluate every force at the current positions and (half-step) velocities, in two
    /// passes: each listed pair once into the pair buffer, then each particle gathers its
    /// pairs in ascending partner id and adds its walls. With `kick = Some(δt/2)` the gather
    /// pass also applies the step's closing half kick (one pass over the particles fewer).
    fn compute_forces(&mut self, kick: Option<R>) {
        let slots = self.nbl.len();
        self.pair.resize(slots, PairForce::default());
        let pairs = PairPass {
            id: &self.id,
            pos: &self.pos,
            vel: &self.vel,
            omega: &self.omega,
            diam: &self.diam,
            species: &self.place_species,
            nbl: &self.nbl,
            coef_pp: self.coef_pp,
            periodic: self.bounds.periodic,
            period: R::of(self.cfg.length),
            half: R::of(0.5 * self.cfg.length),
        };
        // Split the pair buffer at chunk boundaries of rows, so tasks never depend on threads.
        let mut tasks = Vec::with_capacity(self.len().div_ceil(CHUNK));
        let mut rest = &mut self.pair[..];
        for first in (0..self.pos.len()).step_by(CHUNK) {
            let last = (first + CHUNK).min(self.pos.len());
            let len = self.nbl.first_slot(last) - self.nbl.first_slot(first);
            let (ft, r) = rest.split_at_mut(len);
            rest = r;
            tasks.push((first, last, ft));
        }
        let pair_best = chunks::run(tasks, |_, (first, last, ft)| pairs.rows(first, last, ft))
            .into_iter()
            .fold((R::infinity(), usize::MAX), lowest);
        let gather = Gather {
            id: &self.id,
            pos: &self.pos,
            diam: &self.diam,
            species: &self.place_species,
            inv_mass: &self.inv_mass,
            inv_kmd: &self.inv_kmd,
            nbl: &self.nbl,
            pair: &self.pair,
            container: self.container,
            coef_w: self.coef_w,
            g: Vec3::new(R::zero(), R::zero(), -R::of(self.cfg.gravity)),
            kick,
        };
        let tasks: Vec<_> = self
            .acc
            .chunks_mut(CHUNK)
            .zip(self.alpha.chunks_mut(CHUNK))
            .zip(self.vel.chunks_mut(CHUNK).zip(self.omega.chunks_mut(CHUNK)))
            .collect();
        let wall_best = chunks::run(tasks, |c, ((acc, alpha), (vel, omega))| {
            gather.particles(c * CHUNK, acc, alpha, vel, omega)
        })
        .into_iter()
        .fold((R::infinity(), usize::MAX), lowest);
        let (min_ratio2, min_ratio_particle) = lowest(pair_best, wall_best);
        self.last = StepStats {
            min_ratio2,
            min_ratio_particle,
            pair_min_ratio2: pair_best.0,
        };
    }

    /// Energies, overlaps and contacts now (uses the full-step velocities).
    pub fn diagnostics(&self) -> Diagnostics {
        let pool = Arc::clone(&self.pool);
        pool.install(|| self.diagnostics_inner())
    }

    fn diagnostics_inner(&self) -> Diagnostics {
        let periodic = self.bounds.periodic;
        let (period, half) = (self.cfg.length, 0.5 * self.cfg.length);
        let kappa = self.cfg.kappa;
        let g = self.cfg.gravity;
        let container = Container::<f64> {
            half_diameter: 0.5 * self.cfg.diameter,
            half_length: 0.5 * self.cfg.length,
            capped: !periodic,
            omega: self.cfg.omega,
        };
        #[derive(Default, Clone, Copy)]
        struct Acc {
            kt: f64,
            kr: f64,
            pe: f64,
            max_ov: f64,
            sum_ov: f64,
            contacts: u64,
        }
        // One partial sum per fixed chunk, combined in chunk order: deterministic.
        let parts: Vec<Acc> = (0..self.len().div_ceil(CHUNK))
            .into_par_iter()
            .map(|c| {
                let mut a = Acc::default();
                // In id order (the sums' order), whatever the arrangement of the arrays.
                for o in c * CHUNK..((c + 1) * CHUNK).min(self.len()) {
                    let i = self.at[o] as usize;
                    let d = self.diameters_f64[o];
                    let m = d * d * d;
                    let (p, v, w) = (
                        self.pos[i].to_f64(),
                        self.vel[i].to_f64(),
                        self.omega[i].to_f64(),
                    );
                    let p = Vec3::new(p[0], p[1], p[2]);
                    let v2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
                    let w2 = w[0] * w[0] + w[1] * w[1] + w[2] * w[2];
                    a.kt += 0.5 * m * v2;
                    a.kr += 0.5 * (0.5 * kappa * m * d * d) * w2;
                    a.pe += m * g * p.z;
                    let mut overlap = |r2: f64, dij: f64| {
                        if contact::in_range(r2, dij) {
                            let ov = (1.0 - r2.sqrt() / dij).max(0.0);
                            a.max_ov = a.max_ov.max(ov);
                            a.sum_ov += ov;
                            a.contacts += 1;
                            a.pe += contact::wca_potential(r2, dij);
                        }
                    };
                    for &j in self.nbl.of(i) {
                        let j = j as usize;
                        let q = self.pos[j].to_f64();
                        let mut r = p - Vec3::new(q[0], q[1], q[2]);
                        if periodic {
                            r.y = min_image(r.y, period, half);
                        }
                        overlap(
                            r.norm2(),
                            0.5 * (d + self.diameters_f64[self.id[j] as usize]),
                        );
                    }
                    let dw = Container::<f64>::contact_diameter(d);
                    for wc in [
                        container.curved(p, Vec3::zero(), d),
                        container.cap(p, Vec3::zero(), d),
                    ]
                    .into_iter()
                    .flatten()
                    {
                        overlap(wc.r.norm2(), dw);
                    }
                }
                a
            })
            .collect();
        let mut t = Acc::default();
        for a in parts {
            t.kt += a.kt;
            t.kr += a.kr;
            t.pe += a.pe;
            t.max_ov = t.max_ov.max(a.max_ov);
            t.sum_ov += a.sum_ov;
            t.contacts += a.contacts;
        }
        Diagnostics {
            kinetic_translational: t.kt,
            kinetic_rotational: t.kr,
            potential: t.pe,
            max_overlap: t.max_ov,
            mean_overlap: if t.contacts > 0 {
                t.sum_ov / t.contacts as f64
            } else {
                0.0
            },
            contacts: t.contacts,
        }
    }
}

/// The smaller contact ratio of two (ratio, particle) candidates; NaN wins, then the lower id.
fn lowest<R: Real>(a: (R, usize), b: (R, usize)) -> (R, usize) {
    match (a.0.is_nan(), b.0.is_nan()) {
        (true, true) if b.1 < a.1 => b,
        (true, _) => a,
        (false, true) => b,
        (false, false) if b.0 < a.0 || (b.0 == a.0 && b.1 < a.1) => b,
        (false, false) => a,
    }
}

/// What one listed pair does to its lower-id particle: force and spin torque side by side,
/// so that the gather's read of a pair (from the partner's side, in no memory order) meets
/// one stretch of memory rather than two.
#[derive(Clone, Copy, Debug, Default)]
#[repr(C)]
struct PairForce<R> {
    f: Vec3<R>,
    t: Vec3<R>,
}

/// Inputs of the pair pass.
struct PairPass<'a, R> {
    id: &'a [u32],
    pos: &'a [Vec3<R>],
    vel: &'a [Vec3<R>],
    omega: &'a [Vec3<R>],
    diam: &'a [R],
    species: &'a [u8],
    nbl: &'a NeighborList,
    coef_pp: [[Coefficients<R>; 2]; 2],
    periodic: bool,
    period: R,
    half: R,
}

/// Contacts evaluated together by [`PairPass::batch`]: enough independent lanes for the
/// compiler to turn the contact law into vector code (4 f64 lanes with AVX2, twice over).
const BATCH: usize = 8;

/// Partners of one row tested together by the scan of [`PairPass::rows`] (a power of two).
const PIECE: usize = 32;

/// The in-range pairs of a batch, gathered into lanes (structure of arrays).
#[derive(Clone, Copy)]
struct Lanes<R> {
    slot: [usize; BATCH],
    /// The id of each lane's row particle.
    row: [usize; BATCH],
    r: [[R; BATCH]; 3],
    r2: [R; BATCH],
    dij: [R; BATCH],
    v: [[R; BATCH]; 3],
    wi: [[R; BATCH]; 3],
    wj: [[R; BATCH]; 3],
    di: [R; BATCH],
    dj: [R; BATCH],
    gamma_n: [R; BATCH],
    gamma_s: [R; BATCH],
    mu: [R; BATCH],
}

impl<R: Real> Lanes<R> {
    fn new() -> Self {
        // Idle lanes hold a harmless contact (unit separation, no motion), so the batch loop
        // never meets 0/0 in lanes whose results are discarded.
        let one = [R::one(); BATCH];
        let zero = [R::zero(); BATCH];
        Lanes {
            slot: [0; BATCH],
            row: [0; BATCH],
            r: [one, zero, zero],
            r2: one,
            dij: one,
            v: [zero; 3],
            wi: [zero; 3],
            wj: [zero; 3],
            di: one,
            dj: one,
            gamma_n: zero,
            gamma_s: zero,
            mu: zero,
        }
    }
}

impl<R: Real> PairPass<'_, R> {
    /// Forces of the listed pairs of rows `first..last`, into the rows' slots of `f` and `t`;
    /// returns the smallest `r²/d_ij²` met and its particle.
    ///
    /// Two stages: a scan of the list that zeroes every slot and collects the pairs in range
    /// into lanes, and [`PairPass::batch`], which evaluates the contact law on full lanes.
    /// Vector and scalar code give the same bits (IEEE operations in the same order, no fused
    /// multiply-add), so the choice made at run time does not change trajectories.
    #[inline(never)]
    fn rows(&self, first: usize, last: usize, ft: &mut [PairForce<R>]) -> (R, usize) {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2, checked just above.
            return unsafe { self.rows_avx2(first, last, ft) };
        }
        self.rows_body(first, last, ft)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn rows_avx2(&self, first: usize, last: usize, ft: &mut [PairForce<R>]) -> (R, usize) {
        self.rows_body(first, last, ft)
    }

    #[inline(always)]
    fn rows_body(&self, first: usize, last: usize, ft: &mut [PairForce<R>]) -> (R, usize) {
        if self.periodic {
            self.scan::<true>(first, last, ft)
        } else {
            self.scan::<false>(first, last, ft)
        }
    }

    /// The scan of [`PairPass::rows`], compiled once for periodic and once for capped ends.
    ///
    /// Each row is read in pieces of [`PIECE`] partners, twice. The first sweep computes every
    /// separation and keeps the in-range ones without branching (the index advances by the
    /// test's outcome), so the third of the pairs that are not touching costs no mispredicted
    /// branch; the second sweep loads the touching pairs' velocities into lanes. (Writing all
    /// of a pair's lane data without branching measured slower: it stores three times as much
    /// per pair.) The touching pairs reach [`PairPass::batch`] in list order, as before.
    #[inline(always)]
    fn scan<const PERIODIC: bool>(
        &self,
        first: usize,
        last: usize,
        ft: &mut [PairForce<R>],
    ) -> (R, usize) {
        let base = self.nbl.first_slot(first);
        let cut2 = R::of(CUTOFF2_FACTOR);
        let h = R::of(0.5);
        let mut best = (R::infinity(), usize::MAX);
        let mut lanes = Lanes::new();
        // Slots that hold no touching pair stay zero.
        ft.fill(PairForce::default());
        // Always below BATCH; masking it says so to the compiler (no bounds checks).
        let mut n = 0usize;
        const MASK: usize = BATCH - 1;
        let mut hit_m = [0usize; PIECE];
        let mut hit_r = [[R::zero(); PIECE]; 4];
        let mut hit_d = [[R::zero(); PIECE]; 2];
        for i in first..last {
            let row = self.nbl.first_slot(i) - base;
            let (pi, vi, wi, di) = (self.pos[i], self.vel[i], self.omega[i], self.diam[i]);
            let ci = self.species[i] as usize;
            let id_i = self.id[i] as usize;
            for (p, piece) in self.nbl.of(i).chunks(PIECE).enumerate() {
                let mut hits = 0usize;
                for (m, &j) in piece.iter().enumerate() {
                    let j = j as usize;
                    let mut r = pi - self.pos[j];
                    if PERIODIC {
                        r.y = min_image(r.y, self.period, self.half);
                    }
                    let r2 = r.norm2();
                    let dj = self.diam[j];
                    let dij = h * (di + dj);
                    // `hits <= m < PIECE` here; the mask only tells the compiler so.
                    let k = hits & (PIECE - 1);
                    hit_m[k] = m;
                    (hit_r[0][k], hit_r[1][k], hit_r[2][k], hit_r[3][k]) = (r.x, r.y, r.z, r2);
                    (hit_d[0][k], hit_d[1][k]) = (dj, dij);
                    hits += (r2 < cut2 * (dij * dij)) as usize;
                }
                for q in 0..hits.min(PIECE) {
                    let m = hit_m[q] & (PIECE - 1);
                    let j = piece[m] as usize;
                    let (v, wj) = (vi - self.vel[j], self.omega[j]);
                    let c = self.coef_pp[ci][self.species[j] as usize & 1];
                    let k = n & MASK;
                    (lanes.slot[k], lanes.row[k]) = (row + p * PIECE + m, id_i);
                    (lanes.r[0][k], lanes.r[1][k], lanes.r[2][k]) =
                        (hit_r[0][q], hit_r[1][q], hit_r[2][q]);
                    (lanes.r2[k], lanes.dij[k]) = (hit_r[3][q], hit_d[1][q]);
                    (lanes.v[0][k], lanes.v[1][k], lanes.v[2][k]) = (v.x, v.y, v.z);
                    (lanes.wi[0][k], lanes.wi[1][k], lanes.wi[2][k]) = (wi.x, wi.y, wi.z);
                    (lanes.wj[0][k], lanes.wj[1][k], lanes.wj[2][k]) = (wj.x, wj.y, wj.z);
                    (lanes.di[k], lanes.dj[k]) = (di, hit_d[0][q]);
                    (lanes.gamma_n[k], lanes.gamma_s[k], lanes.mu[k]) =
                        (c.gamma_n, c.gamma_s, c.mu);
                    n += 1;
                    if n == BATCH {
                        Self::batch(&lanes, BATCH, ft, &mut best);
                        n = 0;
                    }
                }
            }
        }
        Self::batch(&lanes, n, ft, &mut best);
        best
    }

    /// The contact law on every lane (a fixed trip count the compiler vectorises), stored for
    /// the first `n`; `best` becomes the smallest `r²/d_ij²` so far and its row's id (the
    /// lowest id among equals).
    #[inline(always)]
    fn batch(l: &Lanes<R>, n: usize, ft: &mut [PairForce<R>], best: &mut (R, usize)) {
        let mut out = [[R::zero(); BATCH]; 6];
        let mut ratio = [R::zero(); BATCH];
        for k in 0..BATCH {
            ratio[k] = l.r2[k] / (l.dij[k] * l.dij[k]);
            let lane = |a: &[[R; BATCH]; 3]| Vec3::new(a[0][k], a[1][k], a[2][k]);
            let spin = contact::pair_spin(l.di[k], lane(&l.wi), l.dj[k], lane(&l.wj));
            let cf = contact::contact(
                lane(&l.r),
                l.r2[k],
                l.dij[k],
                lane(&l.v),
                spin,
                Coefficients {
                    gamma_n: l.gamma_n[k],
                    gamma_s: l.gamma_s[k],
                    mu: l.mu[k],
                },
            );
            (out[0][k], out[1][k], out[2][k]) = (cf.force.x, cf.force.y, cf.force.z);
            (out[3][k], out[4][k], out[5][k]) =
                (cf.spin_torque.x, cf.spin_torque.y, cf.spin_torque.z);
        }
        for k in 0..n.min(BATCH) {
            if ratio[k] < best.0 || (ratio[k] == best.0 && l.row[k] < best.1) {
                *best = (ratio[k], l.row[k]);
            }
            let s = l.slot[k];
            ft[s] = PairForce {
                f: Vec3::new(out[0][k], out[1][k], out[2][k]),
                t: Vec3::new(out[3][k], out[4][k], out[5][k]),
            };
        }
    }
}

/// Inputs of the gather pass.
struct Gather<'a, R> {
    id: &'a [u32],
    pos: &'a [Vec3<R>],
    diam: &'a [R],
    species: &'a [u8],
    inv_mass: &'a [R],
    inv_kmd: &'a [R],
    nbl: &'a NeighborList,
    pair: &'a [PairForce<R>],
    container: Container<R>,
    coef_w: [Coefficients<R>; 2],
    g: Vec3<R>,
    kick: Option<R>,
}

impl<R: Real> Gather<'_, R> {
    /// Accelerations of particles `first..`: pairs in ascending partner id (those with lower
    /// ids from the reverse index, with the force negated), then the walls.
    #[inline(never)]
    fn particles(
        &self,
        first: usize,
        acc: &mut [Vec3<R>],
        alpha: &mut [Vec3<R>],
        vel: &mut [Vec3<R>],
        omega: &mut [Vec3<R>],
    ) -> (R, usize) {
        let mut best = (R::infinity(), usize::MAX);
        for k in 0..acc.len() {
            let i = first + k;
            let mut f = Vec3::zero();
            let mut t = Vec3::zero();
            for &s in self.nbl.reverse(i) {
                let p = self.pair[s as usize];
                f -= p.f;
                t += p.t;
            }
            let row = self.nbl.first_slot(i);
            for s in row..row + self.nbl.of(i).len() {
                let p = self.pair[s];
                f += p.f;
                t += p.t;
            }
            let (pi, vi, wi, di) = (self.pos[i], vel[k], omega[k], self.diam[i]);
            let ci = self.species[i] as usize;
            let dw = Container::<R>::contact_diameter(di);
            let mut low = R::infinity();
            for w in [
                self.container.curved(pi, vi, di),
                self.container.cap(pi, vi, di),
            ]
            .into_iter()
            .flatten()
            {
                let r2 = w.r.norm2();
                if contact::in_range(r2, dw) {
                    let cf = contact::contact(w.r, r2, dw, w.v, wi, self.coef_w[ci]);
                    f += cf.force;
                    t += cf.spin_torque;
                    low = low.min(r2 / (dw * dw));
                }
            }
            acc[k] = f * self.inv_mass[i] + self.g;
            alpha[k] = t * (-self.inv_kmd[i]);
            if let Some(h) = self.kick {
                vel[k] += acc[k] * h;
                omega[k] += alpha[k] * h;
            }
            let id = self.id[i] as usize;
            if low < best.0 || (low == best.0 && low < R::infinity() && id < best.1) || low.is_nan()
            {
                best = (low, id);
            }
        }
        best
    }
}
