//! `e^{−q/2}` for the Gaussian kernels of the mixture's hot loops, branch-free in f32.

/// `e^{−q/2}` for `q ≥ 0` in f32 (0 beyond `q = 64`, i.e. eight standard deviations),
/// branch-free so that loops over it vectorise (libm's `expf` is a call per element and was a
/// third of a bake's instructions, and a tenth of a P-NDF render's). The usual reduction
/// `−q/2 = k ln 2 + r`, `|r| ≤ ln2 / 2`, with `k` rounded by the 1.5·2²³ trick and `2^k` built
/// from its bits, and `e^r` by its degree-6 Taylor polynomial: relative error below
/// `(ln2/2)^7 / 7! ≈ 1.2e-7`, f32's own precision (the test bounds it by 4e-7 against f64).
#[inline(always)]
pub fn exp_neg_half(q: f32) -> f32 {
    const MAGIC: f32 = 12_582_912.0;
    const LN2_HI: f32 = 0.693_145_75;
    const LN2_LO: f32 = 1.428_606_8e-6;
    let x = -0.5 * q.min(64.0);
    let t = x * std::f32::consts::LOG2_E + MAGIC;
    let k = t - MAGIC;
    let r = x - k * LN2_HI - k * LN2_LO;
    let mut p = 1.0 / 720.0;
    for c in [120.0, 24.0, 6.0, 2.0, 1.0, 1.0] {
        p = p * r + 1.0 / c;
    }
    let scale = f32::from_bits(((t.to_bits() as i32 - MAGIC.to_bits() as i32 + 127) as u32) << 23);
    if q > 64.0 { 0.0 } else { p * scale }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_polynomial_exp_is_within_f32_precision_of_libm_and_zero_beyond_eight_sigma() {
        for i in 0..=6400 {
            let q = i as f32 * 0.01;
            let exact = (-0.5 * q as f64).exp();
            let rel = (exp_neg_half(q) as f64 - exact).abs() / exact;
            assert!(rel < 4e-7, "q {q}: {} against {exact} (relative {rel:e})", exp_neg_half(q));
        }
        assert_eq!(exp_neg_half(64.001), 0.0);
        assert_eq!(exp_neg_half(f32::INFINITY), 0.0);
    }
}
