//! The brute-force reference P-NDF of a normal map's bilinear field.

use glam::Vec2;
use pnd_bake::NormalMap;

/// Relative L1 error `Σ|D − D_ref| / Σ D_ref` of `eval` against a [`brute_force`] grid `reference`
/// (n×n cell centres over [−r, r]²).
pub fn relative_l1_error(eval: impl Fn(Vec2) -> f32, reference: &[f64], r: f32, n: usize) -> f64 {
    let cell = 2.0 * r / n as f32;
    let (mut num, mut den) = (0.0f64, 0.0f64);
    for y in 0..n {
        for x in 0..n {
            let s = Vec2::new(-r + (x as f32 + 0.5) * cell, -r + (y as f32 + 0.5) * cell);
            num += (eval(s) as f64 - reference[y * n + x]).abs();
            den += reference[y * n + x];
        }
    }
    num / den
}

/// Brute-force P-NDF `D_ref(s) = ∫ Gp(u) Gr(n(u) − s) du` on an n×n s-grid over [−r, r]²:
/// the bilinear field is sampled every ¼ texel over ±4σ of the footprint, each sample's normal
/// splatted (bilinearly) with weight Gp(u) du, and the histogram convolved with the Gaussian Gr.
pub fn brute_force(m: &NormalMap, w: u32, center: [f32; 2], sigma_tex: f32, sigma_r: f32, r: f32, n: usize) -> Vec<f64> {
    let cell = 2.0 * r as f64 / n as f64;
    let mut hist = vec![0.0f64; n * n];
    let du = 0.25 / w as f64;
    let sig = sigma_tex as f64 / w as f64;
    let k = (4.0 * sig / du).ceil() as i64;
    let norm = 1.0 / (2.0 * std::f64::consts::PI * sig * sig);
    for iy in -k..=k {
        for ix in -k..=k {
            let (ox, oy) = (ix as f64 * du, iy as f64 * du);
            let w = norm * (-(ox * ox + oy * oy) / (2.0 * sig * sig)).exp() * du * du;
            let s = m.s_at([(center[0] as f64 + ox) as f32, (center[1] as f64 + oy) as f32]);
            let x = (s[0] as f64 + r as f64) / cell - 0.5;
            let y = (s[1] as f64 + r as f64) / cell - 0.5;
            let (x0, y0) = (x.floor(), y.floor());
            let (fx, fy) = (x - x0, y - y0);
            for (dx, dy, f) in
                [(0, 0, (1.0 - fx) * (1.0 - fy)), (1, 0, fx * (1.0 - fy)), (0, 1, (1.0 - fx) * fy), (1, 1, fx * fy)]
            {
                let (cx, cy) = (x0 as i64 + dx, y0 as i64 + dy);
                if (0..n as i64).contains(&cx) && (0..n as i64).contains(&cy) {
                    hist[cy as usize * n + cx as usize] += w * f;
                }
            }
        }
    }
    // Separable convolution with Gr = N(0, σr² I), normalised to a density per unit s-area.
    let sr = sigma_r as f64 / cell;
    let kr = (4.0 * sr).ceil() as i64;
    let kern: Vec<f64> = (-kr..=kr).map(|i| (-(i * i) as f64 / (2.0 * sr * sr)).exp()).collect();
    let ksum: f64 = kern.iter().sum();
    let along_x = blur(&hist, n, &kern, kr, ksum, (1, n));
    blur(&along_x, n, &kern, kr, ksum, (n, 1)).into_iter().map(|v| v / (cell * cell)).collect()
}

/// `src` (n×n, row-major) convolved with `kern` (half-width `kr`, sum `ksum`) along the axis whose
/// index stride is `stride.0` (the other axis' stride is `stride.1`), normalised by `ksum`.
fn blur(src: &[f64], n: usize, kern: &[f64], kr: i64, ksum: f64, stride: (usize, usize)) -> Vec<f64> {
    let mut out = vec![0.0f64; n * n];
    for b in 0..n {
        for a in 0..n {
            let mut acc = 0.0;
            for (t, kv) in kern.iter().enumerate() {
                let k = a as i64 + t as i64 - kr;
                if (0..n as i64).contains(&k) {
                    acc += kv * src[b * stride.1 + k as usize * stride.0];
                }
            }
            out[b * stride.1 + a * stride.0] = acc / ksum;
        }
    }
    out
}
