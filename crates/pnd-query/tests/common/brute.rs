//! The brute-force reference P-NDF of a normal map's bilinear field.

use pnd_bake::NormalMap;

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
    let mut tmp = vec![0.0f64; n * n];
    for y in 0..n {
        for x in 0..n {
            let mut acc = 0.0;
            for (t, kv) in kern.iter().enumerate() {
                let xx = x as i64 + t as i64 - kr;
                if (0..n as i64).contains(&xx) {
                    acc += kv * hist[y * n + xx as usize];
                }
            }
            tmp[y * n + x] = acc / ksum;
        }
    }
    let mut out = vec![0.0f64; n * n];
    for y in 0..n {
        for x in 0..n {
            let mut acc = 0.0;
            for (t, kv) in kern.iter().enumerate() {
                let yy = y as i64 + t as i64 - kr;
                if (0..n as i64).contains(&yy) {
                    acc += kv * tmp[yy as usize * n + x];
                }
            }
            out[y * n + x] = acc / ksum / (cell * cell);
        }
    }
    out
}
