//! The pixel filter: how camera samples spread around the pixel centre, which is also the pixel
//! footprint microstructure materials integrate over (docs/glints.md, "Footprints").

use glam::Vec2;

/// How camera samples are spread around the pixel centre; their distribution is the pixel
/// filter, and its covariance (in pixels²) times the ray differentials' outer products is the
/// pixel footprint that microstructure materials integrate over (docs/glints.md).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PixelFilter {
    /// Uniform over the pixel square (standard deviation 1/√12 per axis).
    Box,
    /// Gaussian of standard deviation `sigma` pixels per axis (the offsets of the pixel pattern
    /// mapped through the inverse normal CDF, so stratification carries over).
    Gaussian { sigma: f32 },
}

impl PixelFilter {
    /// The filter's standard deviation per axis, in pixels.
    pub fn sigma(&self) -> f32 {
        match self {
            PixelFilter::Box => (1.0f32 / 12.0).sqrt(),
            PixelFilter::Gaussian { sigma } => *sigma,
        }
    }

    /// The offset from the pixel centre of a sample whose pattern position is `u` ∈ [0, 1)².
    pub fn offset(&self, u: Vec2) -> Vec2 {
        match self {
            PixelFilter::Box => u - Vec2::splat(0.5),
            PixelFilter::Gaussian { sigma } => Vec2::new(inverse_normal_cdf(u.x), inverse_normal_cdf(u.y)) * *sigma,
        }
    }
}

/// Φ⁻¹(p) for p clamped to [10⁻⁶, 1 − 10⁻⁶] (so |result| ≤ 4.75): Acklam's rational
/// approximation (relative error below 1.15·10⁻⁹ in f64), evaluated in f64. The coefficients
/// are quoted as published.
#[allow(clippy::excessive_precision)]
pub fn inverse_normal_cdf(p: f32) -> f32 {
    const A: [f64; 6] = [
        -3.969683028665376e1,
        2.209460984245205e2,
        -2.759285104469687e2,
        1.383577518672690e2,
        -3.066479806614716e1,
        2.506628277459239,
    ];
    const B: [f64; 5] =
        [-5.447609879822406e1, 1.615858368580409e2, -1.556989798598866e2, 6.680131188771972e1, -1.328068155288572e1];
    const C: [f64; 6] = [
        -7.784894002430293e-3,
        -3.223964580411365e-1,
        -2.400758277161838,
        -2.549732539343734,
        4.374664141464968,
        2.938163982698783,
    ];
    const D: [f64; 4] = [7.784695709041462e-3, 3.224671290700398e-1, 2.445134137142996, 3.754408661907416];
    let p = if p.is_finite() { (p as f64).clamp(1e-6, 1.0 - 1e-6) } else { 0.5 };
    let tail = |q: f64| {
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    };
    let x = if p < 0.02425 {
        tail((-2.0 * p.ln()).sqrt())
    } else if p > 1.0 - 0.02425 {
        -tail((-2.0 * (1.0 - p).ln()).sqrt())
    } else {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    };
    x as f32
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inverse_normal_cdf_matches_tabulated_quantiles() {
        // Φ⁻¹ at 0.5, 0.8413447 (1σ), 0.975, 0.01, 0.999 from standard normal tables.
        for (p, x) in [(0.5f32, 0.0f32), (0.841_344_7, 1.0), (0.975, 1.959_964), (0.01, -2.326_348), (0.999, 3.090_232)] {
            assert!((inverse_normal_cdf(p) - x).abs() < 2e-4, "Φ⁻¹({p}) = {}", inverse_normal_cdf(p));
        }
        assert!(inverse_normal_cdf(0.0).is_finite() && inverse_normal_cdf(1.0).is_finite());
        assert_eq!(PixelFilter::Box.offset(Vec2::splat(0.5)), Vec2::ZERO);
    }
}
