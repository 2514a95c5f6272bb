//! Midpoint rules.

/// `∫ f(s) ds` over the square `[c − r, c + r]²` by the midpoint rule on an `n × n` grid,
/// accumulated in f64.
pub fn integrate(c: [f32; 2], r: f32, n: usize, mut f: impl FnMut([f32; 2]) -> f32) -> f64 {
    let step = 2.0 * r / n as f32;
    let mut sum = 0.0f64;
    for i in 0..n {
        for j in 0..n {
            let s = [c[0] - r + (i as f32 + 0.5) * step, c[1] - r + (j as f32 + 0.5) * step];
            sum += f(s) as f64;
        }
    }
    sum * (step as f64) * (step as f64)
}
