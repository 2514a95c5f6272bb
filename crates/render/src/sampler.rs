//! Per-sample random streams and the pixel-position pattern.
//!
//! Every camera sample owns a PCG32 stream (O'Neill 2014) whose state is seeded by
//! `xxh3(seed, frame, pixel x, pixel y, sample index)`. Dimension `d` of a sample is the `d`-th
//! draw of its stream, so values depend only on (seed, frame, pixel, sample index, dimension)
//! and never on which thread renders the pixel or in which order.

use glam::Vec2;
use rand_core::{RngCore, SeedableRng};
use rand_pcg::Pcg32;

/// How the sub-pixel position of each sample is chosen.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum PixelPattern {
    /// Stratified: sample `i` of `n` falls in stratum `i` of a ⌈√n⌉×⌈√n⌉ grid (strata are
    /// visited in a per-pixel random permutation when `n` is not a square), jittered inside it.
    #[default]
    Jitter,
    /// Independent uniform positions.
    Uniform,
}

/// The random stream of one camera sample.
#[derive(Debug, Clone)]
pub struct SampleStream {
    rng: Pcg32,
}

/// Maps 32 random bits to [0, 1) with 24 bits of precision (never returns 1).
fn to_unit(bits: u32) -> f32 {
    (bits >> 8) as f32 * (1.0 / 16_777_216.0)
}

fn hash_key(words: &[u64]) -> u64 {
    let mut bytes = [0u8; 48];
    for (i, w) in words.iter().enumerate().take(6) {
        bytes[i * 8..i * 8 + 8].copy_from_slice(&w.to_le_bytes());
    }
    xxhash_rust::xxh3::xxh3_64(&bytes[..words.len().min(6) * 8])
}

impl SampleStream {
    pub fn new(seed: u64, frame: u32, pixel: (u32, u32), sample: u32) -> Self {
        let h = hash_key(&[seed, frame as u64, pixel.0 as u64, pixel.1 as u64, sample as u64]);
        SampleStream { rng: Pcg32::seed_from_u64(h) }
    }

    /// The next uniform number in [0, 1).
    pub fn next_1d(&mut self) -> f32 {
        to_unit(self.rng.next_u32())
    }

    pub fn next_2d(&mut self) -> [f32; 2] {
        let a = self.next_1d();
        [a, self.next_1d()]
    }

    pub fn next_3d(&mut self) -> [f32; 3] {
        let a = self.next_1d();
        let b = self.next_1d();
        [a, b, self.next_1d()]
    }
}

/// A uniform number in [0, 1) hashed from a ray (pbrt-v4's `HashFloat(ray.o, ray.d)` for alpha
/// tests): deterministic, and drawing no dimension of any sample's stream.
pub fn ray_hash_uniform(origin: glam::Vec3, direction: glam::Vec3) -> f32 {
    let b = |v: glam::Vec3| (u64::from(v.x.to_bits()) << 32) | u64::from(v.y.to_bits());
    let h = hash_key(&[b(origin), u64::from(origin.z.to_bits()), b(direction), u64::from(direction.z.to_bits())]);
    to_unit((h >> 32) as u32)
}

/// The sub-pixel offset in [0, 1)² of sample `sample` of `count` at `pixel` (uses its own
/// hash, independent of the sample's stream).
pub fn pixel_offset(pattern: PixelPattern, seed: u64, frame: u32, pixel: (u32, u32), sample: u32, count: u32) -> Vec2 {
    let h = hash_key(&[seed ^ 0x9e37_79b9_7f4a_7c15, frame as u64, pixel.0 as u64, pixel.1 as u64, sample as u64]);
    let mut rng = Pcg32::seed_from_u64(h);
    let jitter = Vec2::new(to_unit(rng.next_u32()), to_unit(rng.next_u32()));
    match pattern {
        PixelPattern::Uniform => jitter,
        PixelPattern::Jitter => {
            let side = (count as f64).sqrt().ceil().max(1.0) as u32;
            let cells = side * side;
            // Per-pixel permutation of the strata (Kensler 2013, "Correlated multi-jittered
            // sampling", permute()), so that a non-square count still spreads over the pixel.
            let pix = hash_key(&[seed, frame as u64, pixel.0 as u64, pixel.1 as u64]) as u32;
            let cell = permute(sample % cells, cells, pix);
            Vec2::new(((cell % side) as f32 + jitter.x) / side as f32, ((cell / side) as f32 + jitter.y) / side as f32)
                .min(Vec2::splat(1.0 - f32::EPSILON))
        }
    }
}

/// A random permutation of `0..len` evaluated at `i` (Kensler 2013, Listing 3).
fn permute(mut i: u32, len: u32, p: u32) -> u32 {
    let mut w = len.wrapping_sub(1);
    w |= w >> 1;
    w |= w >> 2;
    w |= w >> 4;
    w |= w >> 8;
    w |= w >> 16;
    loop {
        i ^= p;
        i = i.wrapping_mul(0xe170893d);
        i ^= p >> 16;
        i ^= (i & w) >> 4;
        i ^= p >> 8;
        i = i.wrapping_mul(0x0929eb3f);
        i ^= p >> 23;
        i ^= (i & w) >> 1;
        i = i.wrapping_mul(1 | p >> 27);
        i = i.wrapping_mul(0x6935fa69);
        i ^= (i & w) >> 11;
        i = i.wrapping_mul(0x74dcb303);
        i ^= (i & w) >> 2;
        i = i.wrapping_mul(0x9e501cc3);
        i ^= (i & w) >> 2;
        i = i.wrapping_mul(0xc860a3df);
        i &= w;
        i ^= i >> 5;
        if i < len {
            break;
        }
    }
    (i.wrapping_add(p)) % len
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_depend_only_on_pixel_sample_and_dimension() {
        let forward: Vec<Vec<f32>> = (0..8)
            .map(|s| {
                let mut st = SampleStream::new(7, 2, (3, 4), s);
                (0..5).map(|_| st.next_1d()).collect()
            })
            .collect();
        for s in (0..8).rev() {
            let mut st = SampleStream::new(7, 2, (3, 4), s);
            let again: Vec<f32> = (0..5).map(|_| st.next_1d()).collect();
            assert_eq!(again, forward[s as usize]);
        }
        assert_ne!(forward[0], forward[1]);
        let mut other = SampleStream::new(7, 2, (4, 3), 0);
        assert_ne!(other.next_1d(), forward[0][0]);
    }

    #[test]
    fn jitter_puts_one_sample_in_each_stratum() {
        let n = 16;
        let mut seen = [false; 16];
        for s in 0..n {
            let o = pixel_offset(PixelPattern::Jitter, 1, 0, (5, 9), s, n);
            assert!(o.x >= 0.0 && o.x < 1.0 && o.y >= 0.0 && o.y < 1.0);
            let cell = (o.y * 4.0) as usize * 4 + (o.x * 4.0) as usize;
            assert!(!seen[cell], "stratum {cell} hit twice");
            seen[cell] = true;
        }
    }

    #[test]
    fn permutation_is_a_bijection() {
        for len in [1u32, 5, 9, 16, 17] {
            let mut v: Vec<u32> = (0..len).map(|i| permute(i, len, 0xdead_beef)).collect();
            v.sort_unstable();
            assert_eq!(v, (0..len).collect::<Vec<_>>());
        }
    }
}
