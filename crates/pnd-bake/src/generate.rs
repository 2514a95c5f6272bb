//! Deterministic, tileable 16-bit normal maps (`pnd-build gen`; parameters in
//! `docs/generators.md`).

use std::f64::consts::TAU;

use rand_core::{RngCore, SeedableRng};
use rand_pcg::Pcg64;
use rayon::prelude::*;

/// The kinds of generated surface.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// Random thin straight grooves on a flat surface.
    Scratches,
    /// Strongly anisotropic fine noise: grooves along image x.
    Brushed,
    /// Voronoi cells, each with its own randomly tilted flat normal.
    Flakes,
    /// Smooth isotropic bumps (band-limited sum of waves).
    Bumps,
}

impl Kind {
    /// Every kind, in the order of the command line's help.
    pub const ALL: [Kind; 4] = [Kind::Scratches, Kind::Brushed, Kind::Flakes, Kind::Bumps];

    /// The name on the command line and in file names (`scratches`, …).
    pub fn name(self) -> &'static str {
        match self {
            Kind::Scratches => "scratches",
            Kind::Brushed => "brushed",
            Kind::Flakes => "flakes",
            Kind::Bumps => "bumps",
        }
    }

    /// One line describing the surface.
    pub fn about(self) -> &'static str {
        match self {
            Kind::Scratches => "Random thin straight grooves on a flat surface",
            Kind::Brushed => "Strongly anisotropic fine noise: grooves along image x",
            Kind::Flakes => "Voronoi cells, each with its own randomly tilted flat normal",
            Kind::Bumps => "Smooth isotropic bumps (band-limited sum of waves)",
        }
    }
}

/// A name that is no [`Kind`].
#[derive(Debug, thiserror::Error)]
#[error("unknown kind {0:?} (expected scratches, brushed, flakes or bumps)")]
pub struct UnknownKind(pub String);

impl std::str::FromStr for Kind {
    type Err = UnknownKind;
    fn from_str(s: &str) -> Result<Kind, UnknownKind> {
        Kind::ALL.into_iter().find(|k| k.name() == s).ok_or_else(|| UnknownKind(s.to_string()))
    }
}

/// Smallest and largest generated side.
pub const GEN_SIDES: std::ops::RangeInclusive<u32> = 8..=16384;

/// A generated square map: unit normals, row-major, row 0 = top, `+y` = up the image.
#[derive(Clone, Debug, PartialEq)]
pub struct Generated {
    pub size: u32,
    pub normals: Vec<[f32; 3]>,
}

struct Rng(Pcg64);

impl Rng {
    fn new(seed: u64, kind: Kind) -> Rng {
        Rng(Pcg64::seed_from_u64(seed ^ (kind as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)))
    }
    /// Uniform in [0, 1) from the top 53 bits.
    fn f(&mut self) -> f64 {
        (self.0.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.f()
    }
    fn int(&mut self, lo: i64, hi: i64) -> i64 {
        lo + (self.f() * (hi - lo + 1) as f64).floor() as i64
    }
}

/// Generates `kind` at `size × size` texels from `seed`.
pub fn generate(kind: Kind, size: u32, seed: u64) -> Generated {
    let mut rng = Rng::new(seed, kind);
    let normals = match kind {
        Kind::Bumps => waves(size, &bump_waves(size, &mut rng)),
        Kind::Brushed => waves(size, &brushed_waves(size, &mut rng)),
        Kind::Scratches => from_height(size, &scratch_height(size, &mut rng)),
        Kind::Flakes => flakes(size, &mut rng),
    };
    Generated { size, normals }
}

/// One wave `a·sin(2π(fx·x + fy·y)/N + φ)` with integer frequencies (cycles per tile), so the
/// sum is exactly periodic over the tile.
#[derive(Clone, Copy, Debug)]
struct Wave {
    a: f64,
    fx: i64,
    fy: i64,
    phase: f64,
}

/// Rescales amplitudes so the rms slope along x and y together is `target`: each wave adds
/// `a²(2π|f|/N)²/2` to the mean squared gradient.
fn normalise_slope(size: u32, waves: &mut [Wave], target: f64) {
    let k = TAU / size as f64;
    let ms: f64 = waves.iter().map(|w| w.a * w.a * k * k * ((w.fx * w.fx + w.fy * w.fy) as f64) / 2.0).sum();
    let s = if ms > 0.0 { target / ms.sqrt() } else { 0.0 };
    for w in waves {
        w.a *= s;
    }
}

/// Bumps: 64 waves with frequencies uniform in the annulus 4 ≤ |f| ≤ 16 cycles per 512
/// texels (scaled with the size), amplitude ∝ 1/|f|, rms slope 0.15.
fn bump_waves(size: u32, rng: &mut Rng) -> Vec<Wave> {
    let scale = size as f64 / 512.0;
    let (lo, hi) = ((4.0 * scale).max(1.0), (16.0 * scale).max(2.0));
    let mut v = Vec::with_capacity(64);
    while v.len() < 64 {
        let r = rng.range(lo, hi);
        let t = rng.range(0.0, TAU);
        let (fx, fy) = ((r * t.cos()).round() as i64, (r * t.sin()).round() as i64);
        let phase = rng.range(0.0, TAU);
        if fx != 0 || fy != 0 {
            v.push(Wave { a: 1.0 / ((fx * fx + fy * fy) as f64).sqrt(), fx, fy, phase });
        }
    }
    normalise_slope(size, &mut v, 0.15);
    v
}

/// Brushed: 128 waves with integer |fx| ≤ 2 and fy uniform in [N/64, N/8] cycles per tile
/// (periods of 8 to 64 texels across the grooves), amplitude ∝ 1/√fy, rms slope 0.3 (almost all
/// along y).
fn brushed_waves(size: u32, rng: &mut Rng) -> Vec<Wave> {
    let (lo, hi) = ((size as i64 / 64).max(1), (size as i64 / 8).max(2));
    let mut v = Vec::with_capacity(128);
    for _ in 0..128 {
        let fx = rng.int(-2, 2);
        let fy = rng.int(lo, hi);
        let phase = rng.range(0.0, TAU);
        v.push(Wave { a: 1.0 / (fy as f64).sqrt(), fx, fy, phase });
    }
    normalise_slope(size, &mut v, 0.3);
    v
}

/// Normals of a sum of waves from the analytic gradient, `n ∝ (−∂h/∂x, +∂h/∂row, 1)`
/// (height in texel units; `+∂h/∂row` because +y points up the image).
fn waves(size: u32, waves: &[Wave]) -> Vec<[f32; 3]> {
    let n = size as usize;
    let k = TAU / size as f64;
    // Separable tables: sin/cos of the x part (with phase) and of the y part per wave.
    let tx: Vec<Vec<(f64, f64)>> =
        waves.iter().map(|w| (0..n).map(|x| (k * (w.fx * x as i64) as f64 + w.phase).sin_cos()).collect()).collect();
    let ty: Vec<Vec<(f64, f64)>> =
        waves.iter().map(|w| (0..n).map(|y| (k * (w.fy * y as i64) as f64).sin_cos()).collect()).collect();
    let mut out = vec![[0.0f32; 3]; n * n];
    out.par_chunks_mut(n).enumerate().for_each(|(y, row)| {
        for (x, px) in row.iter_mut().enumerate() {
            let (mut gx, mut gy) = (0.0, 0.0);
            for (wi, w) in waves.iter().enumerate() {
                let (sa, ca) = tx[wi][x];
                let (sb, cb) = ty[wi][y];
                // cos(A + B) = cos A cos B − sin A sin B.
                let c = ca * cb - sa * sb;
                gx += w.a * k * w.fx as f64 * c;
                gy += w.a * k * w.fy as f64 * c;
            }
            *px = unit([-gx, gy, 1.0]);
        }
    });
    out
}

fn unit(v: [f64; 3]) -> [f32; 3] {
    let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    [(v[0] / l) as f32, (v[1] / l) as f32, (v[2] / l) as f32]
}

/// Scratches: `N/8` straight grooves, each with a uniform random centre and direction,
/// length uniform in [N/8, N/2], half-width w uniform in [0.75, 2] texels and depth uniform in
/// [0.3, 1]·w, profile `−depth·(1 − (r/w)²)²` at distance r < w from the segment (C¹, so slopes
/// stay bounded), drawn with wrap-around; overlapping grooves take the deeper value.
fn scratch_height(size: u32, rng: &mut Rng) -> Vec<f64> {
    let n = size as i64;
    let mut h = vec![0.0f64; (n * n) as usize];
    for _ in 0..(n / 8).max(1) {
        let (cx, cy) = (rng.range(0.0, n as f64), rng.range(0.0, n as f64));
        let t = rng.range(0.0, TAU);
        let len = rng.range(n as f64 / 8.0, n as f64 / 2.0);
        let w = rng.range(0.75, 2.0);
        let depth = rng.range(0.3, 1.0) * w;
        let (dx, dy) = (t.cos() * len / 2.0, t.sin() * len / 2.0);
        let (ax, ay, bx, by) = (cx - dx, cy - dy, cx + dx, cy + dy);
        let (x0, x1) = ((ax.min(bx) - w).floor() as i64, (ax.max(bx) + w).ceil() as i64);
        let (y0, y1) = ((ay.min(by) - w).floor() as i64, (ay.max(by) + w).ceil() as i64);
        let (vx, vy) = (bx - ax, by - ay);
        let vv = vx * vx + vy * vy;
        for y in y0..=y1 {
            for x in x0..=x1 {
                let (px, py) = (x as f64 + 0.5 - ax, y as f64 + 0.5 - ay);
                let t = ((px * vx + py * vy) / vv).clamp(0.0, 1.0);
                let (ex, ey) = (px - t * vx, py - t * vy);
                let r = (ex * ex + ey * ey).sqrt();
                if r < w {
                    let q = 1.0 - (r / w) * (r / w);
                    let v = -depth * q * q;
                    let idx = (y.rem_euclid(n) * n + x.rem_euclid(n)) as usize;
                    h[idx] = h[idx].min(v);
                }
            }
        }
    }
    h
}

/// Normals of a periodic height field by central differences with wrap-around.
fn from_height(size: u32, h: &[f64]) -> Vec<[f32; 3]> {
    let n = size as usize;
    let at = |x: usize, y: usize| h[y * n + x];
    let mut out = vec![[0.0f32; 3]; n * n];
    out.par_chunks_mut(n).enumerate().for_each(|(y, row)| {
        for (x, px) in row.iter_mut().enumerate() {
            let gx = (at((x + 1) % n, y) - at((x + n - 1) % n, y)) / 2.0;
            let gy = (at(x, (y + 1) % n) - at(x, (y + n - 1) % n)) / 2.0;
            *px = unit([-gx, gy, 1.0]);
        }
    });
    out
}

/// Flakes: a jittered grid of `G = max(1, round(N/16))` cells per side (cells ≈ 16 texels),
/// one feature point uniform in each cell, each with a normal tilted by `0.2·√ξ` radians (tilts
/// uniform over a disc) at a uniform azimuth; every texel takes the normal of its nearest
/// feature point under wrap-around distance (Voronoi).
fn flakes(size: u32, rng: &mut Rng) -> Vec<[f32; 3]> {
    let n = size as usize;
    let g = ((size as f64 / 16.0).round() as usize).max(1);
    let cell = size as f64 / g as f64;
    let mut points = Vec::with_capacity(g * g);
    for j in 0..g {
        for i in 0..g {
            let p = [(i as f64 + rng.f()) * cell, (j as f64 + rng.f()) * cell];
            let tilt = 0.2 * rng.f().sqrt();
            let az = rng.range(0.0, TAU);
            let normal = unit([tilt.sin() * az.cos(), tilt.sin() * az.sin(), tilt.cos()]);
            points.push((p, normal));
        }
    }
    let mut out = vec![[0.0f32; 3]; n * n];
    out.par_chunks_mut(n).enumerate().for_each(|(y, row)| {
        for (x, px) in row.iter_mut().enumerate() {
            let (qx, qy) = (x as f64 + 0.5, y as f64 + 0.5);
            let (ci, cj) = ((qx / cell) as i64, (qy / cell) as i64);
            let mut best = (f64::INFINITY, [0.0, 0.0, 1.0]);
            for dj in -1..=1 {
                for di in -1..=1 {
                    let (i, j) = ((ci + di).rem_euclid(g as i64), (cj + dj).rem_euclid(g as i64));
                    let (p, nrm) = points[j as usize * g + i as usize];
                    // Wrap-around offset: the nearest periodic copy of the point.
                    let wrap = |d: f64| d - size as f64 * (d / size as f64).round();
                    let (ex, ey) = (wrap(p[0] - qx), wrap(p[1] - qy));
                    let d2 = ex * ex + ey * ey;
                    if d2 < best.0 {
                        best = (d2, nrm);
                    }
                }
            }
            *px = best.1;
        }
    });
    out
}

/// Encodes unit normals as 16-bit RGB, `c = round(65535·(n + 1)/2)`.
pub fn to_rgb16(g: &Generated) -> image::ImageBuffer<image::Rgb<u16>, Vec<u16>> {
    let mut raw = Vec::with_capacity(g.normals.len() * 3);
    for n in &g.normals {
        for &c in n {
            raw.push(((c as f64 + 1.0) * 0.5 * 65535.0).round().clamp(0.0, 65535.0) as u16);
        }
    }
    image::ImageBuffer::from_raw(g.size, g.size, raw).unwrap_or_else(|| image::ImageBuffer::new(g.size, g.size))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Mean |Δn| across the wrap seam (last column to first, last row to first) divided by the
    /// mean |Δn| between interior neighbours; ≈ 1 for a tileable map.
    fn seam_ratio(g: &Generated) -> f64 {
        let n = g.size as usize;
        let d = |a: [f32; 3], b: [f32; 3]| ((0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f32>() as f64).sqrt();
        let at = |x: usize, y: usize| g.normals[y * n + x];
        let mut seam = 0.0;
        for k in 0..n {
            seam += d(at(n - 1, k), at(0, k)) + d(at(k, n - 1), at(k, 0));
        }
        // Reference: interior lines at multiples of 16 texels, where flake cell columns meet
        // as they do at the seam (the other kinds have no preferred lines).
        let mut refsum = 0.0;
        for m in (16..n).step_by(16) {
            for k in 0..n {
                refsum += d(at(m - 1, k), at(m, k)) + d(at(k, m - 1), at(k, m));
            }
        }
        let lines = (16..n).step_by(16).count() as f64;
        seam / (refsum / lines).max(1e-12)
    }

    #[test]
    fn every_kind_is_tileable_across_opposite_edges() {
        for kind in [Kind::Scratches, Kind::Brushed, Kind::Flakes, Kind::Bumps] {
            let g = generate(kind, 128, 3);
            let r = seam_ratio(&g);
            assert!(r < 2.0, "{kind:?}: seam/interior difference ratio {r}");
        }
    }

    #[test]
    fn a_non_tileable_map_fails_the_seam_check() {
        // Guard for the check above: a linear ramp in n.x has a large jump at the seam.
        let n = 64usize;
        let normals = (0..n * n).map(|i| unit([((i % n) as f64 / n as f64) - 0.5, 0.0, 1.0])).collect();
        assert!(seam_ratio(&Generated { size: 64, normals }) > 10.0);
    }

    #[test]
    fn generation_is_deterministic_per_seed_and_differs_between_seeds() {
        for kind in [Kind::Scratches, Kind::Brushed, Kind::Flakes, Kind::Bumps] {
            let a = generate(kind, 64, 11);
            assert_eq!(a, generate(kind, 64, 11), "{kind:?}");
            assert_ne!(a, generate(kind, 64, 12), "{kind:?}");
            assert!(a.normals.iter().all(|n| n.iter().all(|c| c.is_finite()) && n[2] > 0.0));
        }
    }
}
