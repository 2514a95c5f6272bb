//! Per-sample random streams and the pixel-position pattern.
//!
//! Every camera sample owns a PCG32 stream (O'Neill 2014) whose state is seeded by
//! `xxh3(seed, frame, pixel x, pixel y, sample index)`. Dimension `d` of a sample is the `d`-th
//! draw of its stream, so values depend only on (seed, frame, pixel, sample index, dimension)
//! and never on which thread renders the pixel or in which order.
//!
//! With [`PixelPattern::Stratified`] (the default) every draw is also stratified across the
//! pixel's `n` samples, dimension by dimension ("padded" sampling, pbrt-v4's
//! `PaddedSobolSampler` in spirit): a 1D draw of sample `i` lies in stratum `π_d(i)` of `n`
//! equal strata, a 2D draw is point `π_d(i)` of a correlated multi-jittered pattern of `n` points
//! (Kensler 2013, "Correlated multi-jittered sampling", Listing 6: jittered in an `m × k` grid
//! and Latin-hypercube in both axes), with `π_d` a random permutation of `0..n` keyed by the
//! pixel and the dimension, and the position inside the stratum drawn from the stream. Each
//! sample's draws are still uniform on their own, so every estimator stays unbiased; across
//! the pixel they cover the unit square evenly, which is what an integrand that depends
//! smoothly on the light sample (a footprint P-NDF under an area light) converges fastest with.

use glam::Vec2;
use rand_core::RngCore;
use rand_pcg::Pcg32;

/// How the samples of a pixel are spread.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum PixelPattern {
    /// Every dimension stratified across the pixel's samples (module docs): the sub-pixel
    /// position as with `jitter`, every light, BSDF and roulette draw by a padded, per-pixel
    /// permuted stratification.
    #[default]
    Stratified,
    /// Stratified sub-pixel positions: sample `i` of `n` falls in stratum `i` of a ⌈√n⌉×⌈√n⌉
    /// grid (strata are visited in a per-pixel random permutation when `n` is not a square),
    /// jittered inside it; every other draw independent.
    Jitter,
    /// Independent uniform positions and draws.
    Uniform,
}

/// The random stream of one camera sample.
#[derive(Debug, Clone)]
pub struct SampleStream {
    rng: Pcg32,
    /// For stratified streams: the pixel's key, this sample's index, the pixel's sample count
    /// and the next dimension.
    strata: Option<Strata>,
}

#[derive(Debug, Clone, Copy)]
struct Strata {
    key: u64,
    index: u32,
    count: u32,
    /// The pixel's correlated multi-jittered grid for the 2D draws: `m × k` cells ([`cmj`]).
    grid: (u32, u32),
    dim: u32,
}

impl Strata {
    /// The permutation seed of dimension `dim` of this pixel.
    fn seed(&self) -> u32 {
        (hash_key(&[self.key, self.dim as u64]) >> 16) as u32
    }
}

/// Maps 32 random bits to [0, 1) with 24 bits of precision (never returns 1).
fn to_unit(bits: u32) -> f32 {
    (bits >> 8) as f32 * (1.0 / 16_777_216.0)
}

/// xxh3 of the little-endian bytes of `N ≤ 6` words. Inlined with `N` known, xxh3's length
/// dispatch folds away and the bytes stay in registers.
#[inline(always)]
fn hash_key<const N: usize>(words: &[u64; N]) -> u64 {
    const { assert!(N <= 6) };
    let mut bytes = [0u8; 48];
    for (i, w) in words.iter().enumerate() {
        bytes[i * 8..i * 8 + 8].copy_from_slice(&w.to_le_bytes());
    }
    xxhash_rust::xxh3::xxh3_64(&bytes[..N * 8])
}

/// `Pcg32::seed_from_u64(state)`, computed without its byte buffer: rand_core 0.9's
/// `SeedableRng::seed_from_u64` fills the 16-byte seed with four outputs of a PCG32 (the LCG
/// step, then the XSH-RR output) stored little-endian, and rand_pcg's `from_seed` reads them
/// back as (state, increment | 1), which is `Pcg32::new(state, increment >> 1)`. Writing four
/// u32 and reading two u64 stalled store forwarding on every sample; the result is the same
/// generator (a test compares the two).
#[inline(always)]
fn pcg32_seeded(mut state: u64) -> Pcg32 {
    const MUL: u64 = 6364136223846793005;
    const INC: u64 = 11634580027462260723;
    let mut next = || {
        state = state.wrapping_mul(MUL).wrapping_add(INC);
        let xorshifted = (((state >> 18) ^ state) >> 27) as u32;
        u64::from(xorshifted.rotate_right((state >> 59) as u32))
    };
    let (a, b, c, d) = (next(), next(), next(), next());
    Pcg32::new(a | b << 32, (c | d << 32) >> 1)
}

impl SampleStream {
    /// An independent stream (every draw uniform and independent).
    #[inline]
    pub fn new(seed: u64, frame: u32, pixel: (u32, u32), sample: u32) -> Self {
        let h = hash_key(&[seed, frame as u64, pixel.0 as u64, pixel.1 as u64, sample as u64]);
        SampleStream { rng: pcg32_seeded(h), strata: None }
    }

    /// The next uniform number in [0, 1).
    #[inline]
    pub fn next_1d(&mut self) -> f32 {
        let u = to_unit(self.rng.next_u32());
        match &mut self.strata {
            None => u,
            Some(st) => {
                let stratum = permute(st.index, st.count, st.seed());
                st.dim += 1;
                ((stratum as f32 + u) / st.count as f32).min(ONE_MINUS_EPS)
            }
        }
    }

    #[inline]
    pub fn next_2d(&mut self) -> [f32; 2] {
        let (jx, jy) = (to_unit(self.rng.next_u32()), to_unit(self.rng.next_u32()));
        match &mut self.strata {
            None => [jx, jy],
            Some(st) => {
                let p = cmj(st.index, st.grid, st.seed(), jx, jy);
                st.dim += 1;
                p
            }
        }
    }

    pub fn next_3d(&mut self) -> [f32; 3] {
        let [a, b] = self.next_2d();
        [a, b, self.next_1d()]
    }
}

/// The largest f32 below 1.
const ONE_MINUS_EPS: f32 = 1.0 - f32::EPSILON / 2.0;

/// Point `s` of a correlated multi-jittered pattern of `n` points with permutation seed `p`
/// and jitter `(jx, jy)` (Kensler 2013, Listing 6, with the aspect ratio 1): the points form an
/// `m × k` jittered grid ([`cmj_grid`]) whose rows and columns are also
/// stratified into `m·k` strata (Latin hypercube when `n = m·k`), the cells visited in a random
/// order.
fn cmj(s: u32, (m, k): (u32, u32), p: u32, jx: f32, jy: f32) -> [f32; 2] {
    // The n samples take n distinct cells of the m × k grid chosen by a permutation of all
    // m·k cells: when n < m·k the empty cells differ from pixel to pixel, so every point of the
    // square is equally likely (the last cells are not always the empty ones).
    let s = permute(s, m * k, p.wrapping_mul(0x51633e2d));
    let sx = permute(s % m, m, p.wrapping_mul(0x68bc21eb));
    let sy = permute(s / m, k, p.wrapping_mul(0x02e5be93));
    let x = ((s % m) as f32 + (sy as f32 + jx) / k as f32) / m as f32;
    let y = ((s / m) as f32 + (sx as f32 + jy) / m as f32) / k as f32;
    [x.min(ONE_MINUS_EPS), y.min(ONE_MINUS_EPS)]
}

/// A uniform number in [0, 1) hashed from a ray (pbrt-v4's `HashFloat(ray.o, ray.d)` for alpha
/// tests): deterministic, and drawing no dimension of any sample's stream.
pub fn ray_hash_uniform(origin: glam::Vec3, direction: glam::Vec3) -> f32 {
    let b = |v: glam::Vec3| (u64::from(v.x.to_bits()) << 32) | u64::from(v.y.to_bits());
    let h = hash_key(&[b(origin), u64::from(origin.z.to_bits()), b(direction), u64::from(direction.z.to_bits())]);
    to_unit((h >> 32) as u32)
}

/// The `m × k` grid of a correlated multi-jittered pattern of `n` points: `m = round(√n)`,
/// `k = ⌈n/m⌉`.
fn cmj_grid(n: u32) -> (u32, u32) {
    let m = ((n as f64).sqrt().round() as u32).max(1);
    (m, n.div_ceil(m))
}

/// What the `count` samples of one pixel share, hashed once per pixel rather than once per
/// sample: the permutation seed of its sub-pixel strata and the key of its stratified
/// dimensions.
#[derive(Clone, Copy, Debug)]
pub struct PixelSampler {
    pattern: PixelPattern,
    seed: u64,
    frame: u32,
    pixel: (u32, u32),
    count: u32,
    /// Side of the sub-pixel strata grid and the strata permutation seed (jitter, stratified).
    side: u32,
    cells_key: u32,
    /// The stratified dimensions' key and 2D grid (stratified, more than one sample).
    strata: Option<(u64, (u32, u32))>,
}

impl PixelSampler {
    #[inline]
    pub fn new(pattern: PixelPattern, seed: u64, frame: u32, pixel: (u32, u32), count: u32) -> Self {
        let (mut side, mut cells_key, mut strata) = (1, 0, None);
        if pattern != PixelPattern::Uniform {
            // At most 65535² strata, the most a u32 counts (65536² wraps to 0); larger counts
            // put several samples in a stratum.
            side = ((count as f64).sqrt().ceil() as u32).clamp(1, 65535);
            cells_key = hash_key(&[seed, frame as u64, pixel.0 as u64, pixel.1 as u64]) as u32;
        }
        if pattern == PixelPattern::Stratified && count > 1 {
            let key = hash_key(&[seed ^ 0x5bd1_e995, frame as u64, pixel.0 as u64, pixel.1 as u64]);
            strata = Some((key, cmj_grid(count)));
        }
        PixelSampler { pattern, seed, frame, pixel, count, side, cells_key, strata }
    }

    /// The sub-pixel offset in [0, 1)² of sample `sample` (from its own hash, independent of the
    /// sample's stream).
    #[inline]
    pub fn offset(&self, sample: u32) -> Vec2 {
        let (seed, frame, pixel) = (self.seed, self.frame, self.pixel);
        let h = hash_key(&[seed ^ 0x9e37_79b9_7f4a_7c15, frame as u64, pixel.0 as u64, pixel.1 as u64, sample as u64]);
        let mut rng = pcg32_seeded(h);
        let jitter = Vec2::new(to_unit(rng.next_u32()), to_unit(rng.next_u32()));
        match self.pattern {
            PixelPattern::Uniform => jitter,
            PixelPattern::Jitter | PixelPattern::Stratified => {
                let side = self.side;
                let cells = side * side;
                // Per-pixel permutation of the strata (Kensler 2013, "Correlated multi-jittered
                // sampling", permute()), so that a non-square count still spreads over the pixel.
                let cell = permute(sample % cells, cells, self.cells_key);
                Vec2::new(((cell % side) as f32 + jitter.x) / side as f32, ((cell / side) as f32 + jitter.y) / side as f32)
                    .min(Vec2::splat(1.0 - f32::EPSILON))
            }
        }
    }

    /// The random stream of sample `sample`: independent, stratified across the pixel's
    /// samples for [`PixelPattern::Stratified`].
    #[inline]
    pub fn stream(&self, sample: u32) -> SampleStream {
        let mut s = SampleStream::new(self.seed, self.frame, self.pixel, sample);
        if let Some((key, grid)) = self.strata {
            s.strata = Some(Strata { key, index: sample % self.count, count: self.count, grid, dim: 0 });
        }
        s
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
    use rand_core::SeedableRng;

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
            let o = PixelSampler::new(PixelPattern::Jitter, 1, 0, (5, 9), n).offset(s);
            assert!(o.x >= 0.0 && o.x < 1.0 && o.y >= 0.0 && o.y < 1.0);
            let cell = (o.y * 4.0) as usize * 4 + (o.x * 4.0) as usize;
            assert!(!seen[cell], "stratum {cell} hit twice");
            seen[cell] = true;
        }
    }

    #[test]
    fn stratified_draws_put_one_sample_in_each_stratum_of_every_dimension() {
        for n in [16u32, 12, 7] {
            let mut d1 = vec![Vec::new(); 3];
            let mut d2 = Vec::new();
            for i in 0..n {
                let mut st = PixelSampler::new(PixelPattern::Stratified, 3, 1, (4, 2), n).stream(i);
                d1[0].push(st.next_1d());
                d2.push(st.next_2d());
                d1[1].push(st.next_1d());
                d1[2].push(st.next_3d()[2]);
            }
            for (k, v) in d1.iter().enumerate() {
                let mut strata: Vec<u32> = v.iter().map(|x| (x * n as f32) as u32).collect();
                strata.sort_unstable();
                assert_eq!(strata, (0..n).collect::<Vec<_>>(), "1D dimension {k}, n = {n}");
            }
            // The 2D points are a Latin hypercube in both axes (when n fills the m × k grid).
            for a in (0..2).filter(|_| n != 7) {
                let mut strata: Vec<u32> = d2.iter().map(|p| (p[a] * n as f32) as u32).collect();
                strata.sort_unstable();
                assert_eq!(strata, (0..n).collect::<Vec<_>>(), "2D axis {a}, n = {n}");
            }
        }
        // The independent stream is what `new` gives.
        let mut a = PixelSampler::new(PixelPattern::Jitter, 3, 1, (4, 2), 16).stream(5);
        let mut b = SampleStream::new(3, 1, (4, 2), 5);
        assert_eq!(a.next_3d(), b.next_3d());
    }

    #[test]
    fn stratified_draws_are_uniform_over_many_pixels() {
        // Mean and variance of one dimension over 4096 pixels × 8 samples: U(0,1) within
        // 4 standard errors (σ of the mean of 32768 uniforms: √(1/12/32768) ≈ 0.0016).
        let (mut sum, mut sq, mut n) = (0.0f64, 0.0f64, 0.0f64);
        for px in 0..4096u32 {
            for i in 0..8 {
                let mut st = PixelSampler::new(PixelPattern::Stratified, 9, 0, (px % 64, px / 64), 8).stream(i);
                let _ = st.next_2d();
                let u = st.next_1d() as f64;
                sum += u;
                sq += u * u;
                n += 1.0;
            }
        }
        let mean = sum / n;
        let var = sq / n - mean * mean;
        assert!((mean - 0.5).abs() < 4.0 * (1.0f64 / 12.0 / n).sqrt(), "mean {mean}");
        assert!((var - 1.0 / 12.0).abs() < 0.003, "variance {var}");
    }

    #[test]
    fn stratified_2d_draws_cover_the_square_evenly_for_counts_that_leave_grid_cells_empty() {
        // 8 samples take 8 of the 9 cells of a 3 × 3 grid; over 4096 pixels every cell must be
        // hit equally often: expected 8·4096/9 per cell, binomial standard deviation about 57.
        let mut hist = [0u32; 9];
        for px in 0..4096u32 {
            for i in 0..8 {
                let mut st = PixelSampler::new(PixelPattern::Stratified, 5, 0, (px % 64, px / 64), 8).stream(i);
                let [x, y] = st.next_2d();
                hist[(y * 3.0) as usize * 3 + (x * 3.0) as usize] += 1;
            }
        }
        let expected = 8.0 * 4096.0 / 9.0;
        let sd = (8.0f64 * 4096.0 * (1.0 / 9.0) * (8.0 / 9.0)).sqrt();
        for (c, &h) in hist.iter().enumerate() {
            assert!((h as f64 - expected).abs() < 5.0 * sd, "cell {c}: {h} against {expected:.0} ± {sd:.0}");
        }
    }

    #[test]
    fn p2_jitter_offsets_of_counts_beyond_65535_squared_do_not_divide_by_zero() {
        // ⌈√4294836226⌉ = 65536, whose square wrapped to 0 in u32.
        for count in [65535 * 65535, 4_294_836_226, u32::MAX] {
            for sample in [0, 1, count / 2, count - 1] {
                for pattern in [PixelPattern::Jitter, PixelPattern::Stratified] {
                    let o = PixelSampler::new(pattern, 3, 0, (0, 0), count).offset(sample);
                    assert!(o.x >= 0.0 && o.x < 1.0 && o.y >= 0.0 && o.y < 1.0, "{pattern:?} {count} {sample}: {o}");
                }
            }
        }
    }

    #[test]
    fn pcg32_seeded_is_rand_cores_seed_from_u64() {
        for i in 0..10_000u64 {
            let h = hash_key(&[i, 7]);
            for state in [i, h, u64::MAX - i] {
                let (mut a, mut b) = (pcg32_seeded(state), Pcg32::seed_from_u64(state));
                assert_eq!(a, b, "state {state:#x}");
                assert_eq!([a.next_u32(), a.next_u32()], [b.next_u32(), b.next_u32()]);
            }
        }
    }

    #[test]
    fn hash_key_is_xxh3_of_the_little_endian_words() {
        let w = [0x0123_4567_89ab_cdefu64, 3, u64::MAX, 0, 1 << 63, 42];
        let bytes: Vec<u8> = w.iter().flat_map(|x| x.to_le_bytes()).collect();
        let xxh3 = |n: usize| xxhash_rust::xxh3::xxh3_64(&bytes[..n * 8]);
        assert_eq!(hash_key(&[w[0], w[1]]), xxh3(2));
        assert_eq!(hash_key(&[w[0], w[1], w[2], w[3]]), xxh3(4));
        assert_eq!(hash_key(&[w[0], w[1], w[2], w[3], w[4]]), xxh3(5));
        assert_eq!(hash_key(&w), xxh3(6));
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
