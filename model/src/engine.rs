//! The simulation engine: the particles of a run and the step pipeline of the paper's
//! leapfrog (Sec. II), read top to bottom in `Engine::advance`: kick and drift → neighbour
//! check and rebuild → pair pass → wall and gravity pass with the closing kick → guard. The
//! parts:
//!
//! - `store`: the particle arrays (structure of arrays, in cell order) and the id/place map;
//! - `integrator`: both half kicks, the drift, Newton's law with gravity, the guard;
//! - `slabs`: the order of the pair pass (with `wavefront` and the thread team `chunks`);
//! - `pair_pass`: every touching pair once through [`crate::contact::contact`];
//! - `wall_pass`: the curved wall and the end caps, then the accelerations;
//! - `lanes`: the force law on lanes of contacts, shared by both passes;
//! - `diagnostics`: energies, overlaps and contacts.
//!
//! Every parallel loop works on fixed tasks, and every particle's sum is taken in an order
//! fixed by the positions and ids at that step (`Slabs`), so results are bit-identical for
//! any thread count, rebuild schedule or arrangement of the arrays. The arrays hold the
//! particles in cell order, re-sorted every [`REARRANGE_EVERY`] neighbour-list builds so that
//! neighbours in space stay neighbours in memory; reductions follow the ids, and everything
//! the engine hands out is in id order.

mod diagnostics;
mod integrator;
pub(crate) mod lanes;
mod pair_pass;
mod slabs;
mod store;
mod wall_pass;

pub use diagnostics::Diagnostics;
pub use store::Checkpoint;

use crate::chunks::CHUNK;
use crate::chunks::{self, Team};
use crate::contact::Coefficients;
use crate::container::Container;
use crate::dispatch::Kernels;
use crate::error::ModelError;
use crate::init;
use crate::neighbor::{Bounds, NeighborList};
use crate::params::RunConfig;
use crate::real::Real;
use crate::reference::Model;
use crate::trigger::Trigger;
use integrator::Integration;
use pair_pass::{LoadPtr, PairForce, PairPass};
use slabs::Slabs;
use std::sync::{Arc, OnceLock};
use store::Store;
use wall_pass::{WallChunk, WallPass};

/// List builds between re-sorts of the particle arrays by cell. Particles drift apart slowly
/// compared with the list's life, so sorting at every build (a copy of every array) costs
/// more than the locality it restores.
pub const REARRANGE_EVERY: u64 = 8;

/// The drum as every pass of a step sees it, made once: the curved wall and end caps
/// ([`Container`]), and along a periodic axis its length `L` and `L/2` for the minimum image
/// and the wrap.
#[derive(Clone, Copy, Debug)]
struct Drum<R> {
    container: Container<R>,
    periodic: bool,
    length: R,
    half: R,
}

impl<R: Real> Drum<R> {
    fn new(container: Container<R>, cfg: &RunConfig) -> Self {
        Drum {
            container,
            periodic: cfg.periodic(),
            length: R::of(cfg.length),
            half: R::of(0.5 * cfg.length),
        }
    }

    /// `L` and `L/2` along a periodic axis; `None` between caps.
    fn period(&self) -> Option<(R, R)> {
        self.periodic.then_some((self.length, self.half))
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
    store: Store<R>,
    nbl: NeighborList,
    /// Decides, once the usual half-skin test fires, whether the list must really be rebuilt
    /// (`None`: rebuild at once, the usual test alone).
    trigger: Option<Trigger<R>>,
    /// Sum of the pair forces and spin torques on each place, filled by the pair pass and
    /// read (and zeroed) by the wall pass.
    load: Vec<PairForce<R>>,
    slabs: Slabs,
    /// The drum every pass sees: its wall and caps, and the periodic image along the axis.
    drum: Drum<R>,
    /// dt, δt/2, the skin and the guard's bound, made once.
    integration: Integration<R>,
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
    /// Threads of the team every pass runs on.
    threads: usize,
    /// This step's positions in id order, gathered at most once per step however many
    /// observers (frame, scene, point cloud, live view) ask; emptied by every step.
    gathered: OnceLock<Arc<[f64]>>,
}

/// Engine settings that change the work of a step but never its results: each is one
/// setter of [`Engine`], and this is all of them, for a caller that sets them together.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Tuning {
    /// List builds between re-sorts of the particle arrays by cell (0: never;
    /// [`Engine::set_rearrange_every`]).
    pub rearrange_every: u64,
    /// Particles per block of the pair pass's wavefront (0: three sweeps; `None`: the
    /// engine's choice for the drum's size; [`Engine::set_pair_block`]).
    pub pair_block: Option<usize>,
    /// The local rebuild trigger behind the half-skin test ([`Engine::set_local_trigger`]).
    pub local_trigger: bool,
}

impl<R: Real> Engine<R> {
    /// A new run from the configuration's initial state.
    pub fn new(cfg: &RunConfig) -> Result<Self, ModelError> {
        cfg.validate()?;
        let s = init::initial_state(cfg);
        if s.positions.is_empty() {
            return Err(ModelError::Config(format!(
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
        e.compute_forces();
        // Lattice neighbours closer than their contact diameter: the density cannot be placed.
        // (Walls are left out: the filling rule keeps sites 1 from the wall, inside the
        // contact diameter (d + 1)/2 of a big grain, as the paper's rule implies.)
        if e.last.pair_min_ratio2.f64() < 1.0 {
            return Err(ModelError::Config(format!(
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
    ) -> Result<Self, ModelError> {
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
            return Err(ModelError::Resume(format!(
                "checkpoint arrays {lens:?} do not match {n} particles"
            )));
        }
        if ck.arithmetic != R::NAME {
            return Err(ModelError::Resume(format!(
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
        if ck.reference_positions.len() == n {
            // The list is built again from where the interrupted run last built it: the same
            // pairs, the same trigger state, so the next rebuilds fall on the same steps and
            // the cumulative count of a resumed run equals the uninterrupted one's.
            e.store.pos = e.store.by_place(&ck.reference_positions);
            e.rebuild();
            e.store.pos = e.store.by_place(&ck.positions);
        }
        // The arrays are in cell order by now; the checkpoint is in id order.
        e.store.acc = e.store.by_place(&ck.accelerations);
        e.store.alpha = e.store.by_place(&ck.angular_accelerations);
        e.step = ck.step;
        e.rebuilds_before = ck.rebuilds.saturating_sub(e.nbl.builds);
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
    ) -> Result<Self, ModelError> {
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
            return Err(ModelError::Config(
                "particle arrays differ in length".into(),
            ));
        }
        let mut e = Self::assemble(
            cfg, species, diameters, positions, velocities, spins, cfg.seed,
        )?;
        e.compute_forces();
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
    ) -> Result<Self, ModelError> {
        let threads = match cfg.threads {
            0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
            t => t,
        };
        // The coefficients and the container exactly as the reference contact loop has them.
        let model = Model::<R>::new(cfg);
        let store = Store::new(cfg.kappa, species, diameters, positions, velocities, spins);
        let n = store.len();
        let slabs = Slabs::new(cfg, diameters);
        Ok(Self {
            cfg: cfg.clone(),
            store,
            nbl: NeighborList::default(),
            trigger: None,
            load: vec![PairForce::default(); n],
            slabs,
            drum: Drum::new(model.container, cfg),
            integration: Integration::new(cfg),
            bounds: Bounds {
                diameter: cfg.diameter,
                length: cfg.length,
                periodic: cfg.periodic(),
            },
            coef_pp: model.coef_pp,
            coef_w: model.coef_w,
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
            threads,
            gathered: OnceLock::new(),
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
        let dmax = self.store.diameters.iter().fold(0.0f64, |m, &d| m.max(d));
        Trigger::new(self.bounds, dmax, self.cfg.skin)
    }

    fn rebuild(&mut self) {
        if self.rearrange_every > 0 && self.builds_since_sort >= self.rearrange_every {
            let s = &mut self.store;
            let order = self
                .nbl
                .cell_order(&s.pos, &s.diam, self.bounds, self.cfg.skin);
            s.rearrange(&order);
            self.builds_since_sort = 0;
        }
        self.builds_since_sort += 1;
        let s = &mut self.store;
        self.nbl
            .build(&s.pos, &s.diam, &s.id, self.bounds, self.cfg.skin);
        s.ref_pos.copy_from_slice(&s.pos);
        if let Some(t) = &mut self.trigger {
            t.assign(&s.ref_pos);
        }
    }

    /// Applies every setting of `t` at once (what `granrot-sim bench` varies).
    pub fn set_tuning(&mut self, t: Tuning) {
        self.set_rearrange_every(t.rearrange_every);
        if let Some(b) = t.pair_block {
            self.set_pair_block(b);
        }
        self.set_local_trigger(t.local_trigger);
    }

    /// Whether a list is kept past the usual test (some particle moved half the skin) while
    /// no pair it misses can touch yet (the module `trigger`; the default), or rebuilt at once.
    /// Results do not depend on it; only the number of builds does.
    pub fn set_local_trigger(&mut self, on: bool) {
        if on != self.trigger.is_some() {
            self.trigger = on.then(|| {
                let mut t = self.new_trigger();
                t.assign(&self.store.ref_pos);
                t
            });
        }
    }

    /// The neighbour list's skin from now on; the list is built again at once. Results do
    /// not depend on the skin (the list only decides which pairs are tested); the number of
    /// builds and the pairs tested per step do. Refused as the configuration's skin is.
    pub fn set_skin(&mut self, skin: f64) -> Result<(), ModelError> {
        let cfg = RunConfig {
            skin,
            ..self.cfg.clone()
        };
        cfg.validate()?;
        self.cfg = cfg;
        self.integration = Integration::new(&self.cfg);
        if self.trigger.is_some() {
            self.trigger = Some(self.new_trigger());
        }
        Team::scope(self.threads, || self.rebuild());
        Ok(())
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

    pub fn config(&self) -> &RunConfig {
        &self.cfg
    }
    pub fn len(&self) -> usize {
        self.store.len()
    }
    pub fn is_empty(&self) -> bool {
        self.store.len() == 0
    }
    /// Threads the engine steps on: `threads` of the configuration, or every core for 0.
    pub fn threads(&self) -> usize {
        self.threads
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
        &self.store.species
    }
    pub fn diameters(&self) -> &[f64] {
        &self.store.diameters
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
        self.store.memory_bytes()
            + self.nbl.memory_bytes()
            + self.load.capacity() * std::mem::size_of::<PairForce<R>>()
            + self.slabs.memory_bytes()
            + self.trigger.as_ref().map_or(0, |t| t.memory_bytes())
    }
    pub fn positions_f64(&self) -> Vec<[f64; 3]> {
        self.store.by_id(&self.store.pos)
    }
    /// Positions as one flat xyz-interleaved slice in id order, for the frame codec and the
    /// views: gathered once per step and shared by every caller of that step.
    pub fn positions_xyz(&self) -> Arc<[f64]> {
        self.gathered
            .get_or_init(|| {
                let s = &self.store;
                s.at.iter()
                    .flat_map(|&i| s.pos[i as usize].to_f64())
                    .collect()
            })
            .clone()
    }
    pub fn accelerations_f64(&self) -> Vec<[f64; 3]> {
        self.store.by_id(&self.store.acc)
    }
    pub fn angular_accelerations_f64(&self) -> Vec<[f64; 3]> {
        self.store.by_id(&self.store.alpha)
    }
    pub fn velocities_f64(&self) -> Vec<[f64; 3]> {
        self.store.by_id(&self.store.vel)
    }
    pub fn angular_velocities_f64(&self) -> Vec<[f64; 3]> {
        self.store.by_id(&self.store.omega)
    }

    pub fn checkpoint(&self) -> Checkpoint {
        self.store
            .checkpoint(self.step, self.rng_state, self.rebuilds())
    }

    /// Advance one timestep. With several threads, each call starts and stops the engine's
    /// team of threads; [`Engine::run_steps`] keeps it for all its steps.
    pub fn step(&mut self) -> Result<(), ModelError> {
        self.run_steps(1)
    }

    /// Advance `n` timesteps, stopping at the first failure. The team of `threads` threads
    /// (`chunks::Team`) stays awake between passes until it returns.
    pub fn run_steps(&mut self, n: u64) -> Result<(), ModelError> {
        Team::scope(self.threads(), || {
            for _ in 0..n {
                self.advance()?;
            }
            Ok(())
        })
    }

    /// As [`Engine::run_steps`], but returns early, at a step boundary, once `stop` is set;
    /// gives the steps taken. The flag is read before every step, so a signal is acted on
    /// within one step whatever the batch (a batch of 200 steps of a 617k-grain drum is
    /// 7.5 s on one thread, and Slurm's SIGKILL follows its SIGTERM after 30 s).
    pub fn run_steps_until(
        &mut self,
        n: u64,
        stop: &std::sync::atomic::AtomicBool,
    ) -> Result<u64, ModelError> {
        use std::sync::atomic::Ordering;
        Team::scope(self.threads(), || {
            for k in 0..n {
                if stop.load(Ordering::Relaxed) {
                    return Ok(k);
                }
                self.advance()?;
            }
            Ok(n)
        })
    }

    /// One step of the paper's leapfrog (Sec. II), stage by stage. Each stage is one pass
    /// over the particles (or their pairs) on the engine's team, over fixed chunks of
    /// [`CHUNK`] particles.
    fn advance(&mut self) -> Result<(), ModelError> {
        self.gathered = OnceLock::new();
        // 1. Opening half kick and drift (`integrator`); a particle that left the drum or
        //    turned non-finite stops the run here.
        let moved2 = self.kick_and_drift()?;
        // 2. Neighbour check and rebuild (`neighbor`, `trigger`).
        if self.list_is_stale(moved2) {
            self.rebuild();
        }
        // 3. Pair pass: every touching pair once, Eqs. (1)-(3) (`pair_pass`, `contact`).
        let pairs = self.pair_pass();
        // 4. Wall and gravity pass with the closing half kick (`wall_pass`, `container`).
        let walls = self.wall_pass(Some(self.integration.half_dt));
        self.last = StepStats::of(pairs, walls);
        // 5. Guard: an overlap beyond `max_overlap` stops the run.
        self.guard_overlap()
    }

    /// Every force at the current positions and (half-step) velocities, without a kick: the
    /// state a run starts from, and what the diagnostics and tests read.
    fn compute_forces(&mut self) {
        let pairs = self.pair_pass();
        let walls = self.wall_pass(None);
        self.last = StepStats::of(pairs, walls);
    }

    /// Each touching pair once, added straight into both particles' sums, slab by slab in
    /// three rounds ([`Slabs`], [`crate::wavefront`]; [`pair_pass`]). Gives the smallest
    /// contact ratio and its particle.
    fn pair_pass(&mut self) -> (R, usize) {
        let st = &mut self.store;
        self.slabs.sort(&st.pos, &st.at);
        let pairs = PairPass {
            id: &st.id,
            pos: &st.pos,
            vel: &st.vel,
            omega: &st.omega,
            diam: &st.diam,
            species: &st.place_species,
            nbl: &self.nbl,
            coef_pp: self.coef_pp,
            periodic: self.drum.periodic,
            period: self.drum.length,
            half: self.drum.half,
            load: LoadPtr(self.load.as_mut_ptr()),
            kernels: self.kernels,
        };
        let slabs = &self.slabs;
        let mut best = (R::infinity(), usize::MAX);
        for group in &slabs.groups {
            // SAFETY: the slabs of a group are at least three apart, so no particle is written
            // by two of its tasks, and groups run in an order that keeps every particle's sum
            // in round order (see `wavefront`); `load` has a slot per place.
            best = chunks::run(group.clone(), |_, s| unsafe {
                pairs.rows(slabs.places(s as usize))
            })
            .into_iter()
            .fold(best, lowest);
        }
        best
    }

    /// Each particle adds its walls and gravity to the pair pass's sums and gets its
    /// accelerations ([`wall_pass`]); with `kick = Some(δt/2)` it also takes the step's
    /// closing half kick (one pass over the particles fewer). Gives the smallest contact
    /// ratio with a wall and its particle.
    fn wall_pass(&mut self, kick: Option<R>) -> (R, usize) {
        let st = &mut self.store;
        let walls = WallPass {
            id: &st.id,
            pos: &st.pos,
            diam: &st.diam,
            species: &st.place_species,
            inv_mass: &st.inv_mass,
            inv_kmd: &st.inv_kmd,
            container: self.drum.container,
            coef_w: self.coef_w,
            g: integrator::gravity(self.cfg.gravity),
            kick,
            kernels: self.kernels,
        };
        let tasks: Vec<_> = st
            .acc
            .chunks_mut(CHUNK)
            .zip(st.alpha.chunks_mut(CHUNK))
            .zip(st.vel.chunks_mut(CHUNK).zip(st.omega.chunks_mut(CHUNK)))
            .zip(self.load.chunks_mut(CHUNK))
            .collect();
        chunks::run(tasks, |c, (((acc, alpha), (vel, omega)), load)| {
            let chunk = WallChunk {
                acc,
                alpha,
                vel,
                omega,
                load,
            };
            walls.particles(c * CHUNK, chunk)
        })
        .into_iter()
        .fold((R::infinity(), usize::MAX), lowest)
    }
}

impl<R: Real> StepStats<R> {
    /// The step's statistics from the pair pass's and the wall pass's smallest ratios.
    fn of(pairs: (R, usize), walls: (R, usize)) -> Self {
        let (min_ratio2, min_ratio_particle) = lowest(pairs, walls);
        StepStats {
            min_ratio2,
            min_ratio_particle,
            pair_min_ratio2: pairs.0,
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

#[cfg(test)]
mod tests;
