//! The run-time choice of instruction set for the vector kernels (the neighbour search, the
//! pair pass and the wall pass), written once.
//!
//! Each kernel is a plain `#[inline(always)]` body over fixed-size lanes; `vector_kernel!`
//! compiles it twice, for the baseline target and with AVX2 enabled, and picks one at run
//! time. Both copies perform the same IEEE operations in the same order (Rust never fuses a
//! multiply and an add on its own), so the choice changes the speed, never the bits; the
//! golden tests run both and compare.

/// Which copy of the vector kernels an engine runs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Kernels {
    /// AVX2 where the CPU has it, the baseline copy elsewhere.
    #[default]
    Auto,
    /// The baseline copy always (SSE2 on x86-64): the reference the vector code must match.
    Scalar,
}

impl Kernels {
    /// The environment variable that forces the baseline copy in every engine the process
    /// starts (`GRANROT_KERNELS=scalar`), for comparing whole runs of the binary.
    pub const ENV: &'static str = "GRANROT_KERNELS";

    /// [`Kernels::Scalar`] if the environment says `scalar`, else [`Kernels::Auto`].
    pub fn from_env() -> Self {
        match std::env::var(Self::ENV) {
            Ok(v) if v.eq_ignore_ascii_case("scalar") => Kernels::Scalar,
            _ => Kernels::Auto,
        }
    }

    /// Whether the AVX2 copy runs.
    #[inline(always)]
    pub fn avx2(self) -> bool {
        #[cfg(target_arch = "x86_64")]
        {
            self == Kernels::Auto && std::arch::is_x86_feature_detected!("avx2")
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            false
        }
    }
}

/// Defines, inside an `impl` block whose type has a `kernels: Kernels` field, the method
/// `name` that runs the `#[inline(always)]` method `body` compiled with AVX2 (through the
/// generated method `avx2`) when `self.kernels.avx2()`, and as compiled for the baseline
/// target otherwise.
macro_rules! vector_kernel {
    (
        $(#[$meta:meta])*
        $vis:vis unsafe fn $name:ident / $avx2:ident => $body:ident
            (&self $(, $arg:ident: $ty:ty)* $(,)?) -> $ret:ty;
    ) => {
        $crate::dispatch::vector_kernel!(@emit [$(#[$meta])*] [$vis unsafe] $name $avx2 $body
            ($($arg: $ty),*) $ret);
    };
    (
        $(#[$meta:meta])*
        $vis:vis fn $name:ident / $avx2:ident => $body:ident
            (&self $(, $arg:ident: $ty:ty)* $(,)?) -> $ret:ty;
    ) => {
        $crate::dispatch::vector_kernel!(@emit [$(#[$meta])*] [$vis] $name $avx2 $body
            ($($arg: $ty),*) $ret);
    };
    (@emit [$($meta:tt)*] [$($qual:tt)*] $name:ident $avx2:ident $body:ident
        ($($arg:ident: $ty:ty),*) $ret:ty) => {
        $($meta)*
        #[inline(never)]
        $($qual)* fn $name(&self $(, $arg: $ty)*) -> $ret {
            #[cfg(target_arch = "x86_64")]
            if self.kernels.avx2() {
                // SAFETY: the CPU has AVX2 (`Kernels::avx2` checked it).
                return unsafe { self.$avx2($($arg),*) };
            }
            self.$body($($arg),*)
        }

        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2")]
        fn $avx2(&self $(, $arg: $ty)*) -> $ret {
            self.$body($($arg),*)
        }
    };
}
pub(crate) use vector_kernel;
