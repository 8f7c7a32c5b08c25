//! The random-number generator of the initial state (and of every synthetic test history in
//! `tools`): SplitMix64 (Steele, Lea & Flood 2014).
//!
//! Written out here rather than taken from a crate so that a seed means the same initial
//! state in every version of granrot; its one-word state goes into checkpoints.

#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Rng {
    state: u64,
}

impl Rng {
    pub fn new(seed: u64) -> Self {
        Self { state: seed }
    }

    pub fn from_state(state: u64) -> Self {
        Self { state }
    }

    pub fn state(&self) -> u64 {
        self.state
    }

    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1) with 53 random bits.
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in [-1, 1).
    pub fn symmetric(&mut self) -> f64 {
        2.0 * self.uniform() - 1.0
    }

    /// Uniform in [0, n).
    pub fn below(&mut self, n: usize) -> usize {
        ((self.next_u64() as u128 * n as u128) >> 64) as usize
    }

    /// A uniformly distributed unit vector (Marsaglia 1972).
    pub fn unit_vector(&mut self) -> [f64; 3] {
        loop {
            let a = 2.0 * self.uniform() - 1.0;
            let b = 2.0 * self.uniform() - 1.0;
            let s = a * a + b * b;
            if s < 1.0 {
                let q = 2.0 * (1.0 - s).sqrt();
                return [a * q, b * q, 1.0 - 2.0 * s];
            }
        }
    }

    pub fn shuffle<T>(&mut self, v: &mut [T]) {
        for i in (1..v.len()).rev() {
            v.swap(i, self.below(i + 1));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_first_outputs_pin_the_algorithm() {
        // SplitMix64 reference values for seed 0.
        let mut r = Rng::new(0);
        assert_eq!(r.next_u64(), 0xE220_A839_7B1D_CDAF);
        assert_eq!(r.next_u64(), 0x6E78_9E6A_A1B9_65F4);
    }

    #[test]
    fn unit_vectors_are_unit_and_uniform_is_in_range() {
        let mut r = Rng::new(7);
        let mut mean = [0.0; 3];
        for _ in 0..20000 {
            let u = r.unit_vector();
            let n = (u[0] * u[0] + u[1] * u[1] + u[2] * u[2]).sqrt();
            assert!((n - 1.0).abs() < 1e-12);
            for k in 0..3 {
                mean[k] += u[k] / 20000.0;
            }
            let x = r.uniform();
            assert!((0.0..1.0).contains(&x));
        }
        for m in mean {
            assert!(m.abs() < 0.03, "mean {m}");
        }
    }
}
