//! Deterministic uniform streams.

use rand_core::{RngCore, SeedableRng};
use rand_pcg::{Pcg32, Pcg64};

/// Uniform numbers in [0, 1) with 24 bits of precision (never 1) from a seeded PCG generator
/// (PCG64 by default; [`Uniforms::pcg32`] for the renderer's PCG32 streams).
#[derive(Clone, Debug)]
pub struct Uniforms<R = Pcg64>(R);

impl Uniforms<Pcg64> {
    pub fn new(seed: u64) -> Self {
        Uniforms(Pcg64::seed_from_u64(seed))
    }
}

impl Uniforms<Pcg32> {
    pub fn pcg32(seed: u64) -> Self {
        Uniforms(Pcg32::seed_from_u64(seed))
    }
}

impl<R: RngCore> Uniforms<R> {
    /// The next number: the top 24 of 32 random bits. (An endless stream, not an `Iterator`.)
    #[allow(clippy::should_implement_trait)]
    pub fn next(&mut self) -> f32 {
        (self.0.next_u32() >> 8) as f32 * (1.0 / 16_777_216.0)
    }

    /// The next three numbers.
    pub fn next3(&mut self) -> [f32; 3] {
        [self.next(), self.next(), self.next()]
    }
}
