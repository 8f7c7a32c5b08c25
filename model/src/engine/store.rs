//! The particle store: one flat array per property (structure of arrays), indexed by
//! *place*, with the map between places and the particles' permanent ids.
//!
//! The engine keeps the places in cell order, re-sorted now and then so that particles near
//! in space stay near in memory ([`Store::rearrange`]); everything handed out (accessors,
//! checkpoints) is in id order. Every per-particle array is declared once, in the
//! [`store!`] list below: the permutation and the memory count are derived from that list,
//! so a new array cannot be left out of either.

use crate::init::BIG;
use crate::real::Real;
use crate::reference::Grains;
use crate::vec::Vec3;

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
    /// Positions at the last neighbour-list build; empty when unknown (older files).
    pub reference_positions: Vec<[f64; 3]>,
}

/// Declares the store: `moved` arrays are indexed by place and permuted together by
/// [`Store::rearrange`]; `kept` arrays are not permuted (indexed by id, or rewritten whole
/// after every rearrangement). Both count in [`Store::memory_bytes`].
macro_rules! store {
    (
        moved { $($(#[$mm:meta])* $m:ident: $mt:ty,)* }
        kept { $($(#[$km:meta])* $k:ident: $kt:ty,)* }
    ) => {
        pub(super) struct Store<R> {
            $($(#[$mm])* pub(super) $m: Vec<$mt>,)*
            $($(#[$km])* pub(super) $k: Vec<$kt>,)*
        }

        impl<R: Real> Store<R> {
            /// Moves the particle at place `order[k]` to place `k`, in every placed array.
            fn permute(&mut self, order: &[u32]) {
                $(self.$m = order.iter().map(|&p| self.$m[p as usize]).collect();)*
            }

            /// Bytes held by the particle arrays.
            pub(super) fn memory_bytes(&self) -> usize {
                0 $(+ self.$m.capacity() * std::mem::size_of::<$mt>())*
                  $(+ self.$k.capacity() * std::mem::size_of::<$kt>())*
            }
        }
    };
}

store! {
    moved {
        pos: Vec3<R>,
        vel: Vec3<R>,
        omega: Vec3<R>,
        acc: Vec3<R>,
        alpha: Vec3<R>,
        /// Species of the particle at each place (0 small, 1 big).
        place_species: u8,
        diam: R,
        /// `1/m = 1/d³`.
        inv_mass: R,
        /// `1/(κ m d)`: turns the summed spin torque into `−α`.
        inv_kmd: R,
        /// The particle (id) at each place.
        id: u32,
    }
    kept {
        /// The place of each particle (by id).
        at: u32,
        /// Positions at the last neighbour-list build, by place.
        ref_pos: Vec3<R>,
        /// Species and diameters by id, as handed out.
        species: u8,
        diameters: f64,
    }
}

impl<R: Real> Store<R> {
    /// Particles in id order, placed in that order.
    pub(super) fn new(
        kappa: f64,
        species: &[u8],
        diameters: &[f64],
        positions: &[[f64; 3]],
        velocities: &[[f64; 3]],
        spins: &[[f64; 3]],
    ) -> Self {
        let n = positions.len();
        let pos: Vec<Vec3<R>> = positions.iter().map(|&p| Vec3::from_f64(p)).collect();
        let species: Vec<u8> = species.iter().map(|&s| s.min(BIG)).collect();
        Store {
            vel: velocities.iter().map(|&v| Vec3::from_f64(v)).collect(),
            omega: spins.iter().map(|&w| Vec3::from_f64(w)).collect(),
            acc: vec![Vec3::zero(); n],
            alpha: vec![Vec3::zero(); n],
            place_species: species.clone(),
            diam: diameters.iter().map(|&d| R::of(d)).collect(),
            inv_mass: diameters
                .iter()
                .map(|&d| R::of(1.0 / (d * d * d)))
                .collect(),
            inv_kmd: diameters
                .iter()
                .map(|&d| R::of(1.0 / (kappa * d * d * d * d)))
                .collect(),
            id: (0..n as u32).collect(),
            at: (0..n as u32).collect(),
            ref_pos: pos.clone(),
            pos,
            species,
            diameters: diameters.to_vec(),
        }
    }

    pub(super) fn len(&self) -> usize {
        self.pos.len()
    }

    /// Moves the particle at place `order[k]` to place `k`, in every per-place array.
    pub(super) fn rearrange(&mut self, order: &[u32]) {
        self.permute(order);
        for (i, &id) in self.id.iter().enumerate() {
            self.at[id as usize] = i as u32;
        }
    }

    /// A per-place array in id order, in f64.
    pub(super) fn by_id(&self, v: &[Vec3<R>]) -> Vec<[f64; 3]> {
        self.at.iter().map(|&i| v[i as usize].to_f64()).collect()
    }

    /// An array in id order, placed.
    pub(super) fn by_place(&self, v: &[[f64; 3]]) -> Vec<Vec3<R>> {
        self.id
            .iter()
            .map(|&o| Vec3::from_f64(v[o as usize]))
            .collect()
    }

    /// The dynamic state in id order, for a checkpoint.
    pub(super) fn checkpoint(&self, step: u64, rng_state: u64, rebuilds: u64) -> Checkpoint {
        Checkpoint {
            step,
            positions: self.by_id(&self.pos),
            velocities: self.by_id(&self.vel),
            angular_velocities: self.by_id(&self.omega),
            accelerations: self.by_id(&self.acc),
            angular_accelerations: self.by_id(&self.alpha),
            rng_state,
            rebuilds,
            arithmetic: R::NAME,
            reference_positions: self.by_id(&self.ref_pos),
        }
    }
}

/// The store as the reference contact loop reads it, widened to f64 (the diagnostics').
pub(super) struct Widened<'a, R>(pub(super) &'a Store<R>);

impl<R: Real> Grains<f64> for Widened<'_, R> {
    fn len(&self) -> usize {
        self.0.len()
    }
    fn position(&self, i: usize) -> Vec3<f64> {
        Vec3::from_f64(self.0.pos[i].to_f64())
    }
    fn velocity(&self, i: usize) -> Vec3<f64> {
        Vec3::from_f64(self.0.vel[i].to_f64())
    }
    fn spin(&self, i: usize) -> Vec3<f64> {
        Vec3::from_f64(self.0.omega[i].to_f64())
    }
    fn diameter(&self, i: usize) -> f64 {
        self.0.diameters[self.0.id[i] as usize]
    }
    fn species(&self, i: usize) -> usize {
        self.0.place_species[i] as usize
    }
    fn row(&self, k: usize) -> usize {
        self.0.at[k] as usize
    }
}

/// The store as the reference contact loop reads it, in the engine's arithmetic (what the
/// pair and wall passes compute with), the rows visited in the order of `rows` (places).
#[cfg(test)]
pub(super) struct Placed<'a, R>(pub(super) &'a Store<R>, pub(super) Vec<u32>);

#[cfg(test)]
impl<R: Real> Grains<R> for Placed<'_, R> {
    fn len(&self) -> usize {
        self.0.len()
    }
    fn position(&self, i: usize) -> Vec3<R> {
        self.0.pos[i]
    }
    fn velocity(&self, i: usize) -> Vec3<R> {
        self.0.vel[i]
    }
    fn spin(&self, i: usize) -> Vec3<R> {
        self.0.omega[i]
    }
    fn diameter(&self, i: usize) -> R {
        self.0.diam[i]
    }
    fn species(&self, i: usize) -> usize {
        self.0.place_species[i] as usize
    }
    fn row(&self, k: usize) -> usize {
        self.1[k] as usize
    }
}
