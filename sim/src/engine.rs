//! The simulation engine: particle state in flat per-property arrays and the step pipeline
//! `kick-drift → (rebuild neighbours) → forces → kick` of the paper's leapfrog (Sec. II).
//!
//! Integration, per step of δt: `v += δt/2 a`, `ω += δt/2 α`, `r += δt v`; all forces are then
//! evaluated with these half-step `v` and `ω` (damping and friction see them); finally
//! `v += δt/2 a`, `ω += δt/2 α`. No rotational coordinates are kept.
//!
//! Forces: each touching pair of the neighbour list once, through [`contact::contact`],
//! added into both particles' sums; then, per particle, the curved wall and the nearer end
//! cap; `a = F/m − g ẑ`, `α = −(Σ r̂ × f_s)/(κ m d)` with `m = d³`.
//!
//! Every parallel loop works on fixed tasks, and every particle's sum is taken in an order
//! fixed by the positions and ids at that step (`Slabs`), so results are bit-identical for
//! any thread count, rebuild schedule or arrangement of the arrays. The arrays hold the
//! particles in cell order, re-sorted every [`REARRANGE_EVERY`] neighbour-list builds so that
//! neighbours in space stay neighbours in memory; `id` names each place's particle,
//! reductions follow the ids, and everything the engine hands out is in id order.
use crate::chunks::{self, Team};
use crate::contact::{self, CUTOFF2_FACTOR, Coefficients};
use crate::container::Container;
use crate::dispatch::{Kernels, vector_kernel};
use crate::error::SimError;
use crate::init::{self, BIG};
use crate::neighbor::{Bounds, CHUNK, NeighborList, min_image};
use crate::params::RunConfig;
use crate::real::Real;
use crate::trigger::Trigger;
use crate::vec::Vec3;
use crate::wavefront;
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
    /// Decides, once the usual half-skin test fires, whether the list must really be rebuilt
    /// (`None`: rebuild at once, the usual test alone).
    trigger: Option<Trigger<R>>,
    /// Sum of the pair forces and spin torques on each place, filled by the pair pass and
    /// read (and zeroed) by the gather pass.
    load: Vec<PairForce<R>>,
    slabs: Slabs,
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
    /// Which copy of the vector kernels runs (the same bits either way).
    kernels: Kernels,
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
        let slabs = Slabs::new(cfg, diameters);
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
            trigger: None,
            load: vec![PairForce::default(); n],
            slabs,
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
            kernels: Kernels::from_env(),
            pool: Arc::new(pool),
        }
        .with_list())
    }

    fn with_list(mut self) -> Self {
        self.nbl.kernels = self.kernels;
        // The build bins the particles for the trigger.
        self.trigger = Some(self.new_trigger());
        self.rebuild();
        self
    }

    fn new_trigger(&self) -> Trigger<R> {
        let dmax = self.diameters_f64.iter().fold(0.0f64, |m, &d| m.max(d));
        Trigger::new(self.bounds, dmax, self.cfg.skin)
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
        if let Some(t) = &mut self.trigger {
            t.assign(&self.ref_pos);
        }
    }

    /// Whether a list is kept past the usual test (some particle moved half the skin) while
    /// no pair it misses can touch yet (the module `trigger`; the default), or rebuilt at once.
    /// Results do not depend on it; only the number of builds does.
    pub fn set_local_trigger(&mut self, on: bool) {
        if on != self.trigger.is_some() {
            self.trigger = on.then(|| {
                let mut t = self.new_trigger();
                t.assign(&self.ref_pos);
                t
            });
        }
    }

    /// Runs the pair pass as a wavefront of blocks of about `particles` particles, or, for 0,
    /// in three sweeps over the drum (the default is [`PAIR_BLOCK`] from [`WAVEFRONT_FROM`]
    /// particles on, 0 below). Results do not change, only the order of independent work.
    pub fn set_pair_block(&mut self, particles: usize) {
        self.slabs.set_block(particles);
    }

    /// Which copy of the vector kernels runs: AVX2 where the CPU has it, or the baseline copy
    /// (default from [`Kernels::from_env`]). Results do not depend on it; only speed does.
    pub fn set_kernels(&mut self, k: Kernels) {
        self.kernels = k;
        self.nbl.kernels = k;
    }

    /// Which copy of the vector kernels runs.
    pub fn kernels(&self) -> Kernels {
        self.kernels
    }

    /// Particles per block of the pair pass's wavefront (0: three sweeps).
    pub fn pair_block(&self) -> usize {
        self.slabs.block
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
            + self.load.capacity() * std::mem::size_of::<PairForce<R>>()
            + self.slabs.memory_bytes()
            + self.trigger.as_ref().map_or(0, |t| t.memory_bytes())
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
        if (max_d2 * R::of(4.0) >= skin * skin || max_d2.is_nan())
            && self
                .trigger
                .as_mut()
                .is_none_or(|t| t.missed(&self.pos, &self.ref_pos, max_d2, skin))
        {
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

    /// Evaluate every force at the current positions and (half-step) velocities: each
    /// touching pair once, added straight into both particles' sums, slab by slab in three
    /// rounds ([`Slabs`], [`wavefront`]); then each particle adds its walls. With `kick = Some(δt/2)` the
    /// gather pass also applies the step's closing half kick (one pass over the particles fewer).
    fn compute_forces(&mut self, kick: Option<R>) {
        self.slabs.sort(&self.pos, &self.at);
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
            load: LoadPtr(self.load.as_mut_ptr()),
            kernels: self.kernels,
        };
        let slabs = &self.slabs;
        let mut pair_best = (R::infinity(), usize::MAX);
        for group in &slabs.groups {
            // SAFETY: the slabs of a group are at least three apart, so no particle is written
            // by two of its tasks, and groups run in an order that keeps every particle's sum
            // in round order (see `wavefront`); `load` has a slot per place.
            pair_best = chunks::run(group.clone(), |_, s| unsafe {
                pairs.rows(slabs.places(s as usize))
            })
            .into_iter()
            .fold(pair_best, lowest);
        }
        let gather = Gather {
            id: &self.id,
            pos: &self.pos,
            diam: &self.diam,
            species: &self.place_species,
            inv_mass: &self.inv_mass,
            inv_kmd: &self.inv_kmd,
            container: self.container,
            coef_w: self.coef_w,
            g: Vec3::new(R::zero(), R::zero(), -R::of(self.cfg.gravity)),
            kick,
            kernels: self.kernels,
        };
        let tasks: Vec<_> = self
            .acc
            .chunks_mut(CHUNK)
            .zip(self.alpha.chunks_mut(CHUNK))
            .zip(self.vel.chunks_mut(CHUNK).zip(self.omega.chunks_mut(CHUNK)))
            .zip(self.load.chunks_mut(CHUNK))
            .collect();
        let wall_best = chunks::run(tasks, |c, (((acc, alpha), (vel, omega)), load)| {
            let chunk = GatherChunk {
                acc,
                alpha,
                vel,
                omega,
                load,
            };
            gather.particles(c * CHUNK, chunk)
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

/// A force and a spin torque side by side: what the pairs do to one particle, summed.
#[derive(Clone, Copy, Debug, Default)]
#[repr(C)]
struct PairForce<R> {
    f: Vec3<R>,
    t: Vec3<R>,
}

/// Where the pair pass adds its forces: the engine's `load`, one slot per place.
#[derive(Clone, Copy)]
struct LoadPtr<R>(*mut PairForce<R>);
// SAFETY: the pair pass's tasks write disjoint slots (see `Slabs`), and the slots outlive it.
unsafe impl<R: Send> Send for LoadPtr<R> {}
unsafe impl<R: Sync> Sync for LoadPtr<R> {}

/// How much wider than the longest contact (`2^(1/6) d_max`) a slab is, so that rounding in
/// the slab index can never put two touching particles two slabs apart.
const SLAB_MARGIN: f64 = 1.05;

/// Particles (by id) per task of [`Slabs::sort`], at least; and at most this many tasks, so
/// that its table (tasks x slabs) and serial prefix sum grow with N, not with N².
const SORT_CHUNK: usize = 1024;
const SORT_TASKS: usize = 32;

/// Particles per block of slabs of the pair pass's wavefront (`sim/src/wavefront.rs`): a block's
/// state (~200 bytes per particle read by the pair pass) about fills a core's L2 (2 MB here).
pub const PAIR_BLOCK: usize = 8192;
/// Drums of this many particles and more run the pair pass as a wavefront of blocks; smaller
/// ones in three sweeps. Below it the state (~420 bytes per particle) stays in this machine's
/// share of L3 and blocks buy nothing or lose (example `pair_block_ab`, 2 threads: J 0.94x,
/// T 1.03x; on the 251,784-grain drum 1.07-1.13x; docs/PERFORMANCE.md, "Cost against N").
pub const WAVEFRONT_FROM: usize = 131_072;

/// The drum cut across its axis into slabs, for adding each pair's force straight into both
/// particles' sums without two threads ever adding into the same particle, and in an order
/// that depends on nothing but the particles' positions.
///
/// Each slab is wider than any contact, so a touching pair's particles lie in the same or in
/// adjacent slabs. The pair pass goes over the slabs in three rounds (slabs `s ≡ 0, 1, 2`
/// mod 3; the slabs of a periodic drum are a multiple of 3, or one), and the slabs of one
/// round, three apart, touch disjoint particles: they run in parallel. (On large drums the
/// rounds advance together block by block, [`wavefront`]; slabs sharing particles still go
/// in round order, so the sums are the same.) Within a slab the
/// rows come in ascending id of the particle in the slab *now*, each row's touching
/// partners in ascending id, whatever list holds them. So every particle's sum is taken in an
/// order fixed by the positions at this step alone: the same for any number of threads,
/// rebuild schedule or arrangement of the arrays, as the tests pin.
#[derive(Clone, Debug)]
struct Slabs {
    count: usize,
    /// Particles (by id) per task of [`Slabs::sort`].
    chunk: usize,
    /// `count / L`, and `L / 2`, in f64 whatever the arithmetic.
    per_length: f64,
    half: f64,
    /// Places of the particles of slab `s`: `order[start[s]..start[s + 1]]`, ascending id.
    order: Vec<u32>,
    start: Vec<u32>,
    /// Scratch of [`Slabs::sort`]: the slab of each particle (by id), and for each task of
    /// `chunk` ids its count in each slab, then where its first one goes in `order`.
    of: Vec<u32>,
    table: Vec<u32>,
    /// The order of the pair pass: groups of slabs three or more apart, run one after the
    /// other ([`wavefront::groups`]), for blocks of `block` particles (0: one block).
    groups: Vec<Vec<u32>>,
    block: usize,
}

/// [`Slabs::sort`]'s tasks write disjoint stretches of `order` through this.
#[derive(Clone, Copy)]
struct OrderPtr(*mut u32);
// SAFETY: see above; `order` outlives the pass.
unsafe impl Send for OrderPtr {}
unsafe impl Sync for OrderPtr {}

impl OrderPtr {
    /// (A method, so that closures capture the whole wrapper, not its raw field.)
    fn at(self, k: usize) -> *mut u32 {
        self.0.wrapping_add(k)
    }
}

impl Slabs {
    fn new(cfg: &RunConfig, diameters: &[f64]) -> Self {
        let d_max = diameters.iter().copied().fold(0.0, f64::max);
        let width = SLAB_MARGIN * CUTOFF2_FACTOR.sqrt() * d_max;
        let fit = if width > 0.0 {
            (cfg.length / width).floor().min(u32::MAX as f64) as usize
        } else {
            1
        };
        let n = diameters.len();
        // Wider slabs are always safe; more slabs than particles buy nothing.
        let fit = fit.min(n);
        let count = match (cfg.periodic(), fit) {
            // Slab `count - 1` touches slab 0 across the period: the rounds must not wrap.
            (true, 0..3) => 1,
            (true, f) => f - f % 3,
            (false, f) => f.max(1),
        };
        let chunk = n.div_ceil(SORT_TASKS).max(SORT_CHUNK);
        let mut slabs = Slabs {
            groups: Vec::new(),
            block: 0,
            count,
            chunk,
            per_length: count as f64 / cfg.length,
            half: 0.5 * cfg.length,
            order: vec![0; n],
            start: vec![0; count + 1],
            of: vec![0; n],
            table: vec![0; n.div_ceil(chunk) * count],
        };
        slabs.set_block(if n >= WAVEFRONT_FROM { PAIR_BLOCK } else { 0 });
        slabs
    }

    /// Slabs per block of `block` particles among `n` in `count` slabs (all of them for 0).
    fn block_slabs(count: usize, n: usize, block: usize) -> usize {
        if block == 0 {
            count
        } else {
            block.div_ceil(n.div_ceil(count).max(1))
        }
    }

    /// The pair pass in blocks of about `block` particles (0: one block, the three sweeps).
    fn set_block(&mut self, block: usize) {
        let n = self.order.len();
        self.groups = wavefront::groups(self.count, Self::block_slabs(self.count, n, block));
        self.block = block;
    }

    fn memory_bytes(&self) -> usize {
        4 * (self.order.capacity()
            + self.start.capacity()
            + self.of.capacity()
            + self.table.capacity())
    }

    /// Sorts the particles into their slabs, ascending id within each: a counting sort in
    /// two parallel passes (count, then place) over fixed tasks of ids, their size set by N
    /// alone, around a short serial prefix sum over slabs and tasks.
    fn sort<R: Real>(&mut self, pos: &[Vec3<R>], at: &[u32]) {
        let (count, last, chunk) = (self.count, self.count - 1, self.chunk);
        let (half, per_length) = (self.half, self.per_length);
        let tasks: Vec<_> = self
            .of
            .chunks_mut(chunk)
            .zip(at.chunks(chunk))
            .zip(self.table.chunks_mut(count))
            .collect();
        chunks::run(tasks, |_, ((of, at), counts)| {
            counts.fill(0);
            for (s, &place) in of.iter_mut().zip(at) {
                let u = (pos[place as usize].y.f64() + half) * per_length;
                // Saturating: below 0 (and NaN) is slab 0, the far end the last slab.
                *s = (u as usize).min(last) as u32;
                counts[*s as usize] += 1;
            }
        });
        let tasks = self.table.len() / count;
        let mut next = 0u32;
        for s in 0..count {
            self.start[s] = next;
            for t in 0..tasks {
                let c = &mut self.table[t * count + s];
                (*c, next) = (next, next + *c);
            }
        }
        self.start[count] = next;
        let order = OrderPtr(self.order.as_mut_ptr());
        let tasks: Vec<_> = self
            .of
            .chunks(chunk)
            .zip(at.chunks(chunk))
            .zip(self.table.chunks_mut(count))
            .collect();
        chunks::run(tasks, |_, ((of, at), first)| {
            for (&s, &place) in of.iter().zip(at) {
                let slot = &mut first[s as usize];
                // SAFETY: each task's slots for slab `s` are its own stretch of `order`, as
                // the prefix sum laid them out, all below `order.len()`.
                unsafe { *order.at(*slot as usize) = place };
                *slot += 1;
            }
        });
    }

    fn places(&self, s: usize) -> &[u32] {
        &self.order[self.start[s] as usize..self.start[s + 1] as usize]
    }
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
    load: LoadPtr<R>,
    kernels: Kernels,
}

/// Contacts evaluated together by [`PairPass::batch`]: enough independent lanes for the
/// compiler to turn the contact law into vector code (4 f64 lanes with AVX2, twice over).
const BATCH: usize = 8;

/// Partners of one row tested together by the scan of [`PairPass::rows`] (a power of two).
const PIECE: usize = 32;

/// The contact law's inputs for [`BATCH`] contacts, structure of arrays: what a batch of
/// pairs ([`Lanes`]) and a batch of wall contacts ([`WallLanes`]) share.
#[derive(Clone, Copy)]
struct LawLanes<R> {
    r: [[R; BATCH]; 3],
    r2: [R; BATCH],
    d: [R; BATCH],
    v: [[R; BATCH]; 3],
    gamma_n: [R; BATCH],
    gamma_s: [R; BATCH],
    mu: [R; BATCH],
}

impl<R: Real> LawLanes<R> {
    fn new() -> Self {
        // Idle lanes hold a harmless contact (unit separation, no motion), so the law never
        // meets 0/0 in lanes whose results are discarded.
        let one = [R::one(); BATCH];
        let zero = [R::zero(); BATCH];
        LawLanes {
            r: [one, zero, zero],
            r2: one,
            d: one,
            v: [zero; 3],
            gamma_n: zero,
            gamma_s: zero,
            mu: zero,
        }
    }

    /// Lane `k`: separation `r` (`r2 = |r|²`), contact diameter `d`, relative velocity `v`.
    #[inline(always)]
    fn set(&mut self, k: usize, r: [R; 3], r2: R, d: R, v: Vec3<R>, c: Coefficients<R>) {
        (self.r[0][k], self.r[1][k], self.r[2][k]) = (r[0], r[1], r[2]);
        (self.r2[k], self.d[k]) = (r2, d);
        (self.v[0][k], self.v[1][k], self.v[2][k]) = (v.x, v.y, v.z);
        (self.gamma_n[k], self.gamma_s[k], self.mu[k]) = (c.gamma_n, c.gamma_s, c.mu);
    }

    /// [`contact::contact`] on every lane (a fixed trip count the compiler vectorises), with
    /// lane `k`'s effective spin `spin(k)`: force and spin torque (x, y, z each), and `r²/d²`.
    #[inline(always)]
    fn eval(&self, spin: impl Fn(usize) -> Vec3<R>) -> ([[R; BATCH]; 6], [R; BATCH]) {
        let mut out = [[R::zero(); BATCH]; 6];
        let mut ratio = [R::zero(); BATCH];
        for k in 0..BATCH {
            ratio[k] = self.r2[k] / (self.d[k] * self.d[k]);
            let lane = |a: &[[R; BATCH]; 3]| Vec3::new(a[0][k], a[1][k], a[2][k]);
            let cf = contact::contact(
                lane(&self.r),
                self.r2[k],
                self.d[k],
                lane(&self.v),
                spin(k),
                Coefficients {
                    gamma_n: self.gamma_n[k],
                    gamma_s: self.gamma_s[k],
                    mu: self.mu[k],
                },
            );
            (out[0][k], out[1][k], out[2][k]) = (cf.force.x, cf.force.y, cf.force.z);
            (out[3][k], out[4][k], out[5][k]) =
                (cf.spin_torque.x, cf.spin_torque.y, cf.spin_torque.z);
        }
        (out, ratio)
    }
}

/// The in-range pairs of a batch, gathered into lanes (structure of arrays).
#[derive(Clone, Copy)]
struct Lanes<R> {
    law: LawLanes<R>,
    /// The places of each lane's two particles.
    pi: [usize; BATCH],
    pj: [usize; BATCH],
    /// The id of each lane's row particle.
    row: [usize; BATCH],
    wi: [[R; BATCH]; 3],
    wj: [[R; BATCH]; 3],
    di: [R; BATCH],
    dj: [R; BATCH],
}

impl<R: Real> Lanes<R> {
    fn new() -> Self {
        let zero = [R::zero(); BATCH];
        Lanes {
            law: LawLanes::new(),
            pi: [0; BATCH],
            pj: [0; BATCH],
            row: [0; BATCH],
            wi: [zero; 3],
            wj: [zero; 3],
            di: [R::one(); BATCH],
            dj: [R::one(); BATCH],
        }
    }
}

impl<R: Real> PairPass<'_, R> {
    vector_kernel! {
    /// Forces of the touching pairs in the rows of `places`, in that order, added into both
    /// particles' slots of `load`; returns the smallest `r²/d_ij²` met and its particle.
    ///
    /// Two stages: a scan of the list that collects the pairs in range into lanes, and
    /// [`PairPass::batch`], which evaluates the contact law on full lanes and adds the
    /// results in lane order. Vector and scalar code give the same bits (IEEE operations in
    /// the same order, no fused multiply-add), so the choice made at run time does not change
    /// trajectories.
    ///
    /// # Safety
    /// No other call may run at the same time on rows that share a particle with these
    /// (the rows of one slab's particles touch only that slab and its two neighbours).
    unsafe fn rows / rows_avx2 => rows_body(&self, places: &[u32]) -> (R, usize);
    }

    #[inline(always)]
    fn rows_body(&self, places: &[u32]) -> (R, usize) {
        if self.periodic {
            self.scan::<true>(places)
        } else {
            self.scan::<false>(places)
        }
    }

    /// The scan of [`PairPass::rows`], compiled once for periodic and once for capped ends.
    ///
    /// Each row is read in pieces of [`PIECE`] partners, twice. The first sweep computes every
    /// separation and keeps the in-range ones without branching (the index advances by the
    /// test's outcome), so the third of the pairs that are not touching costs no mispredicted
    /// branch; the second sweep loads the touching pairs' velocities into lanes. (Writing all
    /// of a pair's lane data without branching measured slower: it stores three times as much
    /// per pair.) The touching pairs reach [`PairPass::batch`] in list order.
    #[inline(always)]
    fn scan<const PERIODIC: bool>(&self, places: &[u32]) -> (R, usize) {
        let cut2 = R::of(CUTOFF2_FACTOR);
        let h = R::of(0.5);
        let mut best = (R::infinity(), usize::MAX);
        let mut lanes = Lanes::new();
        // Always below BATCH; masking it says so to the compiler (no bounds checks).
        let mut n = 0usize;
        const MASK: usize = BATCH - 1;
        let mut hit_m = [0usize; PIECE];
        let mut hit_r = [[R::zero(); PIECE]; 4];
        let mut hit_d = [[R::zero(); PIECE]; 2];
        for &i in places {
            let i = i as usize;
            let (pi, vi, wi, di) = (self.pos[i], self.vel[i], self.omega[i], self.diam[i]);
            let ci = self.species[i] as usize;
            let id_i = self.id[i] as usize;
            for piece in self.nbl.of(i).chunks(PIECE) {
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
                    (lanes.pi[k], lanes.pj[k], lanes.row[k]) = (i, j, id_i);
                    let r = [hit_r[0][q], hit_r[1][q], hit_r[2][q]];
                    lanes.law.set(k, r, hit_r[3][q], hit_d[1][q], v, c);
                    (lanes.wi[0][k], lanes.wi[1][k], lanes.wi[2][k]) = (wi.x, wi.y, wi.z);
                    (lanes.wj[0][k], lanes.wj[1][k], lanes.wj[2][k]) = (wj.x, wj.y, wj.z);
                    (lanes.di[k], lanes.dj[k]) = (di, hit_d[0][q]);
                    n += 1;
                    if n == BATCH {
                        self.batch(&lanes, BATCH, &mut best);
                        n = 0;
                    }
                }
            }
        }
        self.batch(&lanes, n, &mut best);
        best
    }

    /// The contact law on every lane (a fixed trip count the compiler vectorises), added for
    /// the first `n` in lane order (`+f` on the row's particle, `−f` on its partner, the spin
    /// torque on both); `best` becomes the smallest `r²/d_ij²` so far and its row's id (the
    /// lowest id among equals).
    #[inline(always)]
    fn batch(&self, l: &Lanes<R>, n: usize, best: &mut (R, usize)) {
        let lane = |a: &[[R; BATCH]; 3], k: usize| Vec3::new(a[0][k], a[1][k], a[2][k]);
        let (out, ratio) = l
            .law
            .eval(|k| contact::pair_spin(l.di[k], lane(&l.wi, k), l.dj[k], lane(&l.wj, k)));
        for k in 0..n.min(BATCH) {
            if ratio[k] < best.0 || (ratio[k] == best.0 && l.row[k] < best.1) {
                *best = (ratio[k], l.row[k]);
            }
            let f = Vec3::new(out[0][k], out[1][k], out[2][k]);
            let t = Vec3::new(out[3][k], out[4][k], out[5][k]);
            // SAFETY: both are places of the engine's arrays, which `load` covers, and no
            // other task adds into them now (the caller of `rows` guarantees it).
            unsafe {
                let a = &mut *self.load.0.add(l.pi[k]);
                a.f += f;
                a.t += t;
                let b = &mut *self.load.0.add(l.pj[k]);
                b.f -= f;
                b.t += t;
            }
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
    container: Container<R>,
    coef_w: [Coefficients<R>; 2],
    g: Vec3<R>,
    kick: Option<R>,
    kernels: Kernels,
}

// `Gather` indexes a chunk's particles with a mask.
const _: () = assert!(CHUNK.is_power_of_two());

/// Wall contacts evaluated together by [`Gather::walls`], like [`Lanes`] for pairs.
#[derive(Clone, Copy)]
struct WallLanes<R> {
    law: LawLanes<R>,
    /// The particle of each lane, as an index into the task's chunk.
    k: [usize; BATCH],
    /// Its spin, which the wall's friction sees.
    w: [[R; BATCH]; 3],
}

/// One task's particles in the gather pass: what it reads and writes of them.
struct GatherChunk<'a, R> {
    acc: &'a mut [Vec3<R>],
    alpha: &'a mut [Vec3<R>],
    vel: &'a mut [Vec3<R>],
    omega: &'a mut [Vec3<R>],
    load: &'a mut [PairForce<R>],
}

impl<R: Real> Gather<'_, R> {
    vector_kernel! {
    /// Accelerations of particles `first..`: their pair sums from `load` (left zeroed for the
    /// next step), then the curved wall, then the end cap.
    ///
    /// Two sweeps over the chunk: the first finds the wall contacts and evaluates them in
    /// lanes of [`BATCH`] (vector code, as the pair pass), adding each into its particle's
    /// `load` in the order found; the second turns the sums into accelerations and kicks.
    fn particles / particles_avx2 => particles_body(
        &self,
        first: usize,
        chunk: GatherChunk<'_, R>,
    ) -> (R, usize);
    }

    #[inline(always)]
    fn particles_body(&self, first: usize, chunk: GatherChunk<'_, R>) -> (R, usize) {
        let GatherChunk {
            acc,
            alpha,
            vel,
            omega,
            load,
        } = chunk;
        let len = acc.len().min(CHUNK);
        let mut low = [R::infinity(); CHUNK];
        let mut lanes = WallLanes {
            law: LawLanes::new(),
            k: [0; BATCH],
            w: [[R::zero(); BATCH]; 3],
        };
        let mut n = 0usize;
        for k in 0..len {
            let i = first + k;
            let (pi, vi, di) = (self.pos[i], vel[k], self.diam[i]);
            let dw = Container::<R>::contact_diameter(di);
            for w in [
                self.container.curved(pi, vi, di),
                self.container.cap(pi, vi, di),
            ]
            .into_iter()
            .flatten()
            {
                let r2 = w.r.norm2();
                if contact::in_range(r2, dw) {
                    let c = self.coef_w[self.species[i] as usize & 1];
                    let q = n & (BATCH - 1);
                    let wi = omega[k];
                    lanes.k[q] = k;
                    lanes.law.set(q, [w.r.x, w.r.y, w.r.z], r2, dw, w.v, c);
                    (lanes.w[0][q], lanes.w[1][q], lanes.w[2][q]) = (wi.x, wi.y, wi.z);
                    n += 1;
                    if n == BATCH {
                        Self::walls(&lanes, BATCH, load, &mut low);
                        n = 0;
                    }
                }
            }
        }
        Self::walls(&lanes, n, load, &mut low);
        let mut best = (R::infinity(), usize::MAX);
        for k in 0..len {
            let i = first + k;
            let PairForce { f, t } = std::mem::take(&mut load[k]);
            acc[k] = f * self.inv_mass[i] + self.g;
            alpha[k] = t * (-self.inv_kmd[i]);
            if let Some(h) = self.kick {
                vel[k] += acc[k] * h;
                omega[k] += alpha[k] * h;
            }
            let (id, low) = (self.id[i] as usize, low[k]);
            if low < best.0 || (low == best.0 && low < R::infinity() && id < best.1) || low.is_nan()
            {
                best = (low, id);
            }
        }
        best
    }

    /// The contact law on every lane, added for the first `n` in lane order into their
    /// particles' `load`; `low` keeps each particle's smallest `r²/d_iw²`.
    #[inline(always)]
    fn walls(l: &WallLanes<R>, n: usize, load: &mut [PairForce<R>], low: &mut [R; CHUNK]) {
        let (out, ratio) = l.law.eval(|q| Vec3::new(l.w[0][q], l.w[1][q], l.w[2][q]));
        for q in 0..n.min(BATCH) {
            let k = l.k[q] & (CHUNK - 1);
            let p = &mut load[k];
            p.f += Vec3::new(out[0][q], out[1][q], out[2][q]);
            p.t += Vec3::new(out[3][q], out[4][q], out[5][q]);
            low[k] = low[k].min(ratio[q]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::Ends;
    use crate::rng::Rng;

    fn drum(length: f64, ends: Ends) -> RunConfig {
        RunConfig {
            length,
            ends,
            ..RunConfig::default()
        }
    }

    #[test]
    fn slabs_are_wider_than_a_contact_and_a_periodic_drum_has_a_multiple_of_three() {
        let reach = CUTOFF2_FACTOR.sqrt() * 1.3;
        let mut diam = vec![1.0; 1000];
        diam[7] = 1.3;
        for (length, ends, want) in [
            (128.0, Ends::Periodic, 81),
            (128.0, Ends::Capped, 83),
            (4.5, Ends::Periodic, 1),
            (4.5, Ends::Capped, 2),
            (1.0, Ends::Capped, 1),
        ] {
            let s = Slabs::new(&drum(length, ends), &diam);
            assert_eq!(s.count, want, "L {length} {ends:?}");
            assert!(
                s.count == 1 || length / s.count as f64 >= SLAB_MARGIN * reach,
                "L {length}: slabs {} wide",
                length / s.count as f64
            );
        }
        assert_eq!(Slabs::new(&drum(10.0, Ends::Periodic), &[]).count, 1);
        // No more slabs than particles, and the sort's table grows as N, not N².
        assert_eq!(Slabs::new(&drum(1e6, Ends::Capped), &diam[..10]).count, 10);
        assert_eq!(Slabs::new(&drum(1e6, Ends::Periodic), &diam[..10]).count, 9);
        let big = Slabs::new(&drum(1e5, Ends::Capped), &vec![1.0; 200_000]);
        assert!(
            big.table.len() <= SORT_TASKS * big.count,
            "{} tasks",
            big.table.len() / big.count
        );
    }

    #[test]
    fn slabs_hold_each_particle_once_in_ascending_id_and_touching_ones_at_most_one_apart() {
        let length = 40.0;
        let d = 1.3;
        let reach = CUTOFF2_FACTOR.sqrt() * d;
        for ends in [Ends::Periodic, Ends::Capped] {
            let cfg = drum(length, ends);
            let mut rng = Rng::new(5);
            // Pairs closer than the longest contact, many straddling slab boundaries.
            let n = 3 * SORT_CHUNK + 77;
            let mut y = vec![0.0; n];
            for k in (0..n).step_by(2) {
                y[k] = length * (rng.uniform() - 0.5);
                if k + 1 < n {
                    let mut o = y[k] + reach * (2.0 * rng.uniform() - 1.0);
                    if ends == Ends::Periodic {
                        o -= length * (o / length + 0.5).floor();
                    } else {
                        o = o.clamp(-0.5 * length, 0.5 * length);
                    }
                    y[k + 1] = o;
                }
            }
            // The particle of id k sits at place at[k].
            let mut at: Vec<u32> = (0..n as u32).collect();
            rng.shuffle(&mut at);
            let mut pos = vec![Vec3::<f64>::zero(); n];
            for k in 0..n {
                pos[at[k] as usize] = Vec3::new(0.0, y[k], 0.0);
            }
            let mut slabs = Slabs::new(&cfg, &vec![d; n]);
            assert!(slabs.count >= 20, "{} slabs", slabs.count);
            slabs.sort(&pos, &at);
            let mut id = vec![0usize; n];
            for (k, &p) in at.iter().enumerate() {
                id[p as usize] = k;
            }
            let mut slab_of = vec![usize::MAX; n];
            for s in 0..slabs.count {
                let ids: Vec<usize> = slabs.places(s).iter().map(|&p| id[p as usize]).collect();
                assert!(
                    ids.windows(2).all(|w| w[0] < w[1]),
                    "slab {s} not ascending"
                );
                for &k in &ids {
                    assert_eq!(slab_of[k], usize::MAX, "particle {k} twice");
                    slab_of[k] = s;
                }
            }
            assert!(slab_of.iter().all(|&s| s != usize::MAX));
            for k in (0..n - 1).step_by(2) {
                let apart = slab_of[k].abs_diff(slab_of[k + 1]);
                let apart = match ends {
                    Ends::Periodic => apart.min(slabs.count - apart),
                    Ends::Capped => apart,
                };
                assert!(apart <= 1, "{ends:?}: y {} and {}", y[k], y[k + 1]);
            }
            // The same sort on a team of threads.
            let mut team = Slabs::new(&cfg, &vec![d; n]);
            Team::scope(3, || team.sort(&pos, &at));
            assert_eq!((team.order, team.start), (slabs.order, slabs.start));
        }
    }

    #[test]
    fn a_list_kept_past_half_the_skin_still_holds_every_touching_pair() {
        // A tumbling bed, periodic and capped, a thin skin so that lists are often kept past
        // the usual test: at every step, every pair in contact range must be in the list.
        for ends in [Ends::Periodic, Ends::Capped] {
            let cfg = RunConfig {
                diameter: 10.0,
                length: 12.0,
                skin: 0.2,
                omega: 1.0,
                ..drum(12.0, ends)
            };
            let mut e = Engine::<f64>::new(&cfg).unwrap();
            let (period, half) = (cfg.length, 0.5 * cfg.length);
            let skin2 = cfg.skin * cfg.skin;
            let mut kept = 0;
            for _ in 0..1500 {
                e.step().unwrap();
                let moved2 = (0..e.len())
                    .map(|i| {
                        let mut d = e.pos[i] - e.ref_pos[i];
                        if cfg.periodic() {
                            d.y = min_image(d.y, period, half);
                        }
                        d.norm2()
                    })
                    .fold(0.0, f64::max);
                kept += (4.0 * moved2 >= skin2) as usize;
                for i in 0..e.len() {
                    for j in 0..e.len() {
                        if e.id[j] <= e.id[i] {
                            continue;
                        }
                        let mut r = e.pos[i] - e.pos[j];
                        if cfg.periodic() {
                            r.y = min_image(r.y, period, half);
                        }
                        let dij = 0.5 * (e.diam[i] + e.diam[j]);
                        if r.norm2() < CUTOFF2_FACTOR * dij * dij {
                            assert!(
                                e.nbl.of(i).contains(&(j as u32)),
                                "{ends:?}, step {}: ids {} and {} touch but are not listed",
                                e.step_count(),
                                e.id[i],
                                e.id[j]
                            );
                        }
                    }
                }
            }
            // The check above must have met lists past the usual test, often.
            assert!(kept > 150, "{ends:?}: only {kept} steps past half the skin");
        }
    }
}
