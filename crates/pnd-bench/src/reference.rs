//! The brute-force footprint P-NDF `D_ref(s) = ∫ Gp(u) Gr(n(u) − s) du` (Yan et al. 2016, eq. 3
//! with a Gaussian intrinsic roughness `Gr = N(0, σr² I)`), by dense quadrature over the bilinear
//! normal field of [`NormalMap::s_at`], evaluated on a regular grid of `s`.
//!
//! Quadrature: the footprint's ±4σ box (texel units) is cut into the bilinear cells between
//! texel centres; each cell gets `n × n` stratified samples (one uniformly jittered point per
//! sub-square, so every cell's estimate is unbiased) with `n` large enough that the field
//! moves less than σr/2 between samples (`n ≥ Δs_cell / (σr/2)`, Δs_cell the largest change of a
//! component over the cell's four corner texels, which bound the bilinear cell) and that `Gp`
//! changes little (`n ≥ 4/σ_min`), capped at 32. When the footprint covers so many steep cells
//! that this exceeds [`SAMPLE_BUDGET`], every `n` is scaled down (at least 1): the per-cell
//! estimates stay unbiased and their noise averages over the many cells. Each sample of weight `Gp(u)·du` is deposited
//! into the s-grid by bilinear (cloud-in-cell) weights, and the histogram is convolved separably
//! with a Gaussian of variance `σr² − Δ²/6` per axis: the deposit itself is a convolution with a
//! unit hat of width 2Δ (variance Δ²/6), so the total kernel has variance σr² to second order.
//! Finally D is divided by the sum of the quadrature weights, so `Σ D Δ² = 1`.

use pnd_bake::NormalMap;
use pnd_format::Sym2;
use rayon::prelude::*;

/// A regular grid of s-points `(x0 + i·dx, y0 + j·dx)`, `i < nx`, `j < ny`, row-major.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SGrid {
    pub x0: f32,
    pub y0: f32,
    pub dx: f32,
    pub nx: usize,
    pub ny: usize,
}

impl SGrid {
    /// The point `(i, j)`.
    #[inline]
    pub fn point(&self, i: usize, j: usize) -> [f32; 2] {
        [self.x0 + i as f32 * self.dx, self.y0 + j as f32 * self.dx]
    }

    fn range(lo: f32, hi: f32, o: f32, d: f32, n: usize) -> Option<(usize, usize)> {
        if !(lo <= hi) || n == 0 {
            return None;
        }
        let a = ((lo - o) / d).ceil().max(0.0);
        let b = ((hi - o) / d).floor().min(n as f32 - 1.0);
        (a <= b).then_some((a as usize, b as usize))
    }

    /// Inclusive column range with x in `[lo, hi]`, if any.
    pub fn x_range(&self, lo: f32, hi: f32) -> Option<(usize, usize)> {
        Self::range(lo, hi, self.x0, self.dx, self.nx)
    }

    /// Inclusive row range with y in `[lo, hi]`, if any.
    pub fn y_range(&self, lo: f32, hi: f32) -> Option<(usize, usize)> {
        Self::range(lo, hi, self.y0, self.dx, self.ny)
    }

    /// Every `stride`-th point of this grid, starting at its first point.
    pub fn subsample(&self, stride: usize) -> SGrid {
        let stride = stride.max(1);
        SGrid {
            x0: self.x0,
            y0: self.y0,
            dx: self.dx * stride as f32,
            nx: (self.nx - 1) / stride + 1,
            ny: (self.ny - 1) / stride + 1,
        }
    }
}

/// The reference on a fine grid, and the quadrature's size.
#[derive(Clone, Debug)]
pub struct Reference {
    pub grid: SGrid,
    /// `D_ref` at the grid points, row-major.
    pub d: Vec<f64>,
    /// Quadrature samples taken.
    pub samples: u64,
}

impl Reference {
    /// `D_ref` at every `stride`-th grid point, with the matching subsampled grid.
    pub fn subsampled(&self, stride: usize) -> (SGrid, Vec<f64>) {
        let g = self.grid.subsample(stride);
        let mut v = Vec::with_capacity(g.nx * g.ny);
        for j in 0..g.ny {
            for i in 0..g.nx {
                v.push(self.d[j * stride * self.grid.nx + i * stride]);
            }
        }
        (g, v)
    }
}

/// Largest fine-grid side; the spacing grows beyond it.
const MAX_SIDE: usize = 1024;
/// Quadrature samples per reference, at most (about), before sub-sample counts are scaled down.
pub const SAMPLE_BUDGET: f64 = 8e6;

/// A uniform number in [0, 1) from a 64-bit key (splitmix64 finaliser).
fn hash01(mut z: u64) -> f64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 53) as f64
}

/// Brute-force `D_ref` for the footprint `N(u; center, cov)` (`center` in UV, `cov` in level-0
/// texels² as (xx, xy, yy), positive definite) on `map`, with intrinsic roughness `sigma_r`.
pub fn reference(map: &NormalMap, center: [f32; 2], cov_texels: [f64; 3], sigma_r: f32) -> Reference {
    let (w, h) = (map.width as f64, map.height as f64);
    let c = [center[0] as f64 * w, center[1] as f64 * h];
    let cov = Sym2::from_array(cov_texels);
    let inv = cov.inverse();
    let norm = 1.0 / (std::f64::consts::TAU * cov.det().sqrt());
    let sigma_min = cov.eigenvalues().0.max(1e-12).sqrt();
    let half = [4.0 * cov.xx.sqrt(), 4.0 * cov.yy.sqrt()];
    // Bilinear cells [k + ½, k + 1½) between texel centres k and k + 1 (texel units).
    let cells = |a: usize| {
        let lo = ((c[a] - half[a]) - 0.5).floor() as i64;
        let hi = ((c[a] + half[a]) - 0.5).floor() as i64;
        (lo, hi)
    };
    let (cx0, cx1) = cells(0);
    let (cy0, cy1) = cells(1);
    let s_at = |tx: f64, ty: f64| map.s_at([(tx / w) as f32, (ty / h) as f32]);
    let n_min = (4.0 / sigma_min).ceil().clamp(1.0, 32.0) as usize;
    let step = 0.5 * sigma_r as f64;
    // Pass 1: per cell the sub-sample count, and the s-range (the bilinear cell lies in the
    // per-component range of its corners).
    let rows: Vec<(Vec<u8>, [f64; 4])> = (cy0..=cy1)
        .into_par_iter()
        .map(|cy| {
            let mut subs = Vec::with_capacity((cx1 - cx0 + 1) as usize);
            let mut r = [f64::MAX, f64::MAX, f64::MIN, f64::MIN];
            for cx in cx0..=cx1 {
                let (x, y) = (cx as f64 + 0.5, cy as f64 + 0.5);
                let corners = [s_at(x, y), s_at(x + 1.0, y), s_at(x, y + 1.0), s_at(x + 1.0, y + 1.0)];
                let mut ds = 0.0f64;
                for k in 0..2 {
                    let lo = corners.iter().map(|s| s[k] as f64).fold(f64::MAX, f64::min);
                    let hi = corners.iter().map(|s| s[k] as f64).fold(f64::MIN, f64::max);
                    ds = ds.max(hi - lo);
                    r[k] = r[k].min(lo);
                    r[2 + k] = r[2 + k].max(hi);
                }
                subs.push(((ds / step).ceil() as usize).clamp(n_min, 32) as u8);
            }
            (subs, r)
        })
        .collect();
    let mut range = [f64::MAX, f64::MAX, f64::MIN, f64::MIN];
    let mut wanted = 0.0f64;
    for (subs, r) in &rows {
        range = [range[0].min(r[0]), range[1].min(r[1]), range[2].max(r[2]), range[3].max(r[3])];
        wanted += subs.iter().map(|&n| (n as f64) * (n as f64)).sum::<f64>();
    }
    let scale = if wanted > SAMPLE_BUDGET { (SAMPLE_BUDGET / wanted).sqrt() } else { 1.0 };
    let pad = 5.0 * sigma_r as f64;
    let (x0, y0) = (range[0] - pad, range[1] - pad);
    let extent = (range[2] - range[0]).max(range[3] - range[1]) + 2.0 * pad;
    let dx = (sigma_r as f64 / 4.0).max(extent / (MAX_SIDE - 1) as f64);
    let nx = ((range[2] + pad - x0) / dx).ceil() as usize + 1;
    let ny = ((range[3] + pad - y0) / dx).ceil() as usize + 1;
    // Pass 2: deposit.
    let (hist, total, samples) = rows
        .par_iter()
        .enumerate()
        .fold(
            || (vec![0.0f64; nx * ny], 0.0f64, 0u64),
            |(mut hist, mut total, mut samples), (ry, (subs, _))| {
                let cy = cy0 + ry as i64;
                for (rx, &n) in subs.iter().enumerate() {
                    let cx = cx0 + rx as i64;
                    let n = ((n as f64 * scale).floor() as usize).max(1);
                    let du = 1.0 / n as f64;
                    let key = ((cx as u64) << 32) ^ (cy as u64 & 0xFFFF_FFFF);
                    for b in 0..n {
                        for a in 0..n {
                            let k = key.wrapping_mul(1024).wrapping_add((b * n + a) as u64);
                            let tx = cx as f64 + 0.5 + (a as f64 + hash01(k.wrapping_mul(2))) * du;
                            let ty = cy as f64 + 0.5 + (b as f64 + hash01(k.wrapping_mul(2).wrapping_add(1))) * du;
                            let (ex, ey) = (tx - c[0], ty - c[1]);
                            let q = inv.quad_form(ex, ey);
                            let wq = norm * (-0.5 * q).exp() * du * du;
                            samples += 1;
                            if wq < 1e-300 {
                                continue;
                            }
                            total += wq;
                            let s = s_at(tx, ty);
                            let gx = (s[0] as f64 - x0) / dx;
                            let gy = (s[1] as f64 - y0) / dx;
                            let (ix, iy) = (gx.floor() as usize, gy.floor() as usize);
                            let (fx, fy) = (gx - ix as f64, gy - iy as f64);
                            if ix + 1 < nx && iy + 1 < ny {
                                hist[iy * nx + ix] += wq * (1.0 - fx) * (1.0 - fy);
                                hist[iy * nx + ix + 1] += wq * fx * (1.0 - fy);
                                hist[(iy + 1) * nx + ix] += wq * (1.0 - fx) * fy;
                                hist[(iy + 1) * nx + ix + 1] += wq * fx * fy;
                            }
                        }
                    }
                }
                (hist, total, samples)
            },
        )
        .reduce(
            || (vec![0.0f64; nx * ny], 0.0, 0),
            |(mut a, ta, sa), (b, tb, sb)| {
                for (x, y) in a.iter_mut().zip(b) {
                    *x += y;
                }
                (a, ta + tb, sa + sb)
            },
        );
    // Separable Gaussian, variance σr² − Δ²/6, taps normalised to sum 1/Δ.
    let var = (sigma_r as f64).powi(2) - dx * dx / 6.0;
    let sd = var.max(1e-12).sqrt();
    let r = (4.0 * sd / dx).ceil() as i64;
    let mut taps: Vec<f64> = (-r..=r).map(|k| (-0.5 * (k as f64 * dx / sd).powi(2)).exp()).collect();
    let tsum: f64 = taps.iter().sum();
    for t in &mut taps {
        *t /= tsum * dx;
    }
    let conv = |src: &[f64], stride: usize, n: usize, count: usize, step_other: usize| -> Vec<f64> {
        let mut out = vec![0.0f64; src.len()];
        for o in 0..count {
            let base = o * step_other;
            for i in 0..n {
                let mut acc = 0.0;
                for (t, &tap) in taps.iter().enumerate() {
                    let k = i as i64 + t as i64 - r;
                    if k >= 0 && (k as usize) < n {
                        acc += tap * src[base + k as usize * stride];
                    }
                }
                out[base + i * stride] = acc;
            }
        }
        out
    };
    let along_x = conv(&hist, 1, nx, ny, nx);
    let mut d = conv(&along_x, nx, ny, nx, 1);
    let inv_total = if total > 0.0 { 1.0 / total } else { 0.0 };
    for v in &mut d {
        *v *= inv_total;
    }
    Reference { grid: SGrid { x0: x0 as f32, y0: y0 as f32, dx: dx as f32, nx, ny }, d, samples }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constant_normal_gives_the_roughness_gaussian() {
        let n = [0.1f32, -0.05, 1.0];
        let map = NormalMap::from_fn(16, 16, |_, _| n);
        let s = map.texel(0, 0);
        let sr = 0.02f32;
        let r = reference(&map, [0.5, 0.5], [4.0, 0.0, 4.0], sr);
        let mut mass = 0.0;
        let mut err = 0.0;
        let mut norm = 0.0;
        for j in 0..r.grid.ny {
            for i in 0..r.grid.nx {
                let p = r.grid.point(i, j);
                let (dx, dy) = ((p[0] - s[0]) as f64, (p[1] - s[1]) as f64);
                let want =
                    (-(dx * dx + dy * dy) / (2.0 * (sr as f64).powi(2))).exp() / (std::f64::consts::TAU * (sr as f64).powi(2));
                let got = r.d[j * r.grid.nx + i];
                mass += got * (r.grid.dx as f64).powi(2);
                err += (got - want).abs();
                norm += want;
            }
        }
        assert!((mass - 1.0).abs() < 1e-6, "mass {mass}");
        assert!(err / norm < 0.02, "relative L1 against N(s0, σr²): {}", err / norm);
    }

    #[test]
    fn two_halves_split_the_mass_by_footprint_weight() {
        // Left half tilted, right half flat; a footprint centred on the boundary at u = 0.5
        // (texel boundary between columns 15 and 16) sees about half of each.
        let map = NormalMap::from_fn(32, 32, |c, _| if c < 16 { [0.3, 0.0, 1.0] } else { [0.0, 0.0, 1.0] });
        let r = reference(&map, [0.5, 0.5], [1.0, 0.0, 1.0], 0.02);
        let tilt = map.texel(0, 0)[0];
        let (mut left, mut right) = (0.0, 0.0);
        for j in 0..r.grid.ny {
            for i in 0..r.grid.nx {
                let p = r.grid.point(i, j);
                let m = r.d[j * r.grid.nx + i] * (r.grid.dx as f64).powi(2);
                if p[0] > 0.5 * tilt {
                    left += m;
                } else {
                    right += m;
                }
            }
        }
        assert!((left - right).abs() < 0.02 && (left + right - 1.0).abs() < 1e-6, "left {left} right {right}");
        assert_eq!(render::metrics::relative_l1(&r.d, &r.d), 0.0);
    }
}
