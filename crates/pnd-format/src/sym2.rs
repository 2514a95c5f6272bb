//! The symmetric 2×2 matrix: every covariance and precision of the mixture (an element's `Pu` and
//! `Σh = Pu⁻¹`, a footprint's covariance, an element's conditional `Σ_s`) and the few operations
//! on it the baker, the query and the renderer share.
//!
//! Arithmetic is written once here, in the exact order the formulas are evaluated, so that every
//! caller gets the same bits. `f32` (the query's and renderer's hot paths) inverts by one
//! reciprocal and multiplies; `f64` (the baker's moment matching and boxes) divides
//! ([`Real::over`]).

use core::ops::{Add, Div, Mul, Neg, Sub};

mod sealed {
    pub trait Sealed {}
    impl Sealed for f32 {}
    impl Sealed for f64 {}
}

/// `f32` or `f64`.
pub trait Real:
    Copy
    + PartialOrd
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + sealed::Sealed
{
    const ZERO: Self;
    const HALF: Self;
    const QUARTER: Self;
    const TWO: Self;
    fn sqrt(self) -> Self;
    /// `x / d`: `x · (1/d)` in `f32`, `x / d` in `f64`.
    fn over(x: Self, d: Self) -> Self;
}

impl Real for f32 {
    const ZERO: f32 = 0.0;
    const HALF: f32 = 0.5;
    const QUARTER: f32 = 0.25;
    const TWO: f32 = 2.0;
    #[inline(always)]
    fn sqrt(self) -> f32 {
        f32::sqrt(self)
    }
    #[inline(always)]
    fn over(x: f32, d: f32) -> f32 {
        x * (1.0 / d)
    }
}

impl Real for f64 {
    const ZERO: f64 = 0.0;
    const HALF: f64 = 0.5;
    const QUARTER: f64 = 0.25;
    const TWO: f64 = 2.0;
    #[inline(always)]
    fn sqrt(self) -> f64 {
        f64::sqrt(self)
    }
    #[inline(always)]
    fn over(x: f64, d: f64) -> f64 {
        x / d
    }
}

/// The symmetric matrix `[[xx, xy], [xy, yy]]`, stored as `(xx, xy, yy)` like
/// `Element::u_prec` and every covariance array of the pnd crates.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Sym2<T> {
    pub xx: T,
    pub xy: T,
    pub yy: T,
}

impl<T: Real> Sym2<T> {
    #[inline(always)]
    pub const fn new(xx: T, xy: T, yy: T) -> Self {
        Sym2 { xx, xy, yy }
    }

    /// From `(xx, xy, yy)`.
    #[inline(always)]
    pub const fn from_array(m: [T; 3]) -> Self {
        Sym2 { xx: m[0], xy: m[1], yy: m[2] }
    }

    /// As `(xx, xy, yy)`.
    #[inline(always)]
    pub const fn to_array(self) -> [T; 3] {
        [self.xx, self.xy, self.yy]
    }

    /// `xx·yy − xy²`.
    #[inline(always)]
    pub fn det(&self) -> T {
        self.xx * self.yy - self.xy * self.xy
    }

    /// The adjugate `(yy, −xy, xx)`: the inverse times the determinant.
    #[inline(always)]
    pub fn adjugate(&self) -> Self {
        Sym2 { xx: self.yy, xy: -self.xy, yy: self.xx }
    }

    /// The inverse by the adjugate (not finite when the determinant is zero).
    #[inline(always)]
    pub fn inverse(&self) -> Self {
        let d = self.det();
        Sym2 { xx: T::over(self.yy, d), xy: T::over(-self.xy, d), yy: T::over(self.xx, d) }
    }

    /// Entry-wise sum.
    #[inline(always)]
    pub fn add(&self, o: &Self) -> Self {
        Sym2 { xx: self.xx + o.xx, xy: self.xy + o.xy, yy: self.yy + o.yy }
    }

    /// The quadratic form `(a, b) M (a, b)ᵀ = a²·xx + 2ab·xy + b²·yy`, e.g. `J_k Σh J_kᵀ` for a
    /// row `(a, b)` of a Jacobian.
    #[inline(always)]
    pub fn quad_form(&self, a: T, b: T) -> T {
        a * a * self.xx + T::TWO * a * b * self.xy + b * b * self.yy
    }

    /// `det(M) · (x, y) M⁻¹ (x, y)ᵀ = yy·x² − 2·xy·x·y + xx·y²`, the quadratic form of the
    /// adjugate: a Mahalanobis distance before the division by the determinant.
    #[inline(always)]
    pub fn adjugate_form(&self, x: T, y: T) -> T {
        self.yy * x * x - T::TWO * self.xy * x * y + self.xx * y * y
    }

    /// The lower Cholesky factor `(l00, l10, l11)` of `M = L Lᵀ`, `L = [[l00, 0], [l10, l11]]`:
    /// `l00 = √xx`, `l10 = xy / l00`, `l11 = √(yy − l10²)`, each square root of a negative (or
    /// NaN) pivot taken as 0 and `l10 = 0` when `l00` is, so a semi-definite matrix gives a zero
    /// column instead of NaN. `l10` is a true division in both precisions.
    #[inline(always)]
    pub fn cholesky(&self) -> (T, T, T) {
        let pos = |x: T| if x > T::ZERO { x } else { T::ZERO };
        let l00 = pos(self.xx).sqrt();
        let l10 = if l00 > T::ZERO { self.xy / l00 } else { T::ZERO };
        let l11 = pos(self.yy - l10 * l10).sqrt();
        (l00, l10, l11)
    }

    /// Eigenvalues `(λ_min, λ_max) = mean ∓ √(¼(xx − yy)² + xy²)`.
    #[inline(always)]
    pub fn eigenvalues(&self) -> (T, T) {
        let mean = T::HALF * (self.xx + self.yy);
        let d = self.xx - self.yy;
        let r = (T::QUARTER * d * d + self.xy * self.xy).sqrt();
        (mean - r, mean + r)
    }

    /// The matrix in texel units of a `w × h` texture from UV units: `(xx·w·w, xy·w·h, yy·h·h)`.
    #[inline(always)]
    pub fn uv_to_texels(&self, w: T, h: T) -> Self {
        Sym2 { xx: self.xx * w * w, xy: self.xy * w * h, yy: self.yy * h * h }
    }

    /// The inverse of [`Sym2::uv_to_texels`]: `(xx/(w·w), xy/(w·h), yy/(h·h))`.
    #[inline(always)]
    pub fn texels_to_uv(&self, w: T, h: T) -> Self {
        Sym2 { xx: self.xx / (w * w), xy: self.xy / (w * h), yy: self.yy / (h * h) }
    }
}

impl Sym2<f32> {
    /// The matrix with every eigenvalue raised to at least `floor`, eigenvectors kept:
    /// `M + Σ_k max(0, floor − λ_k) e_k e_kᵀ` (the footprint lower bound of pnd-query).
    pub fn clamp_eigenvalues(self, floor: f32) -> Self {
        let Sym2 { xx, xy, yy } = self;
        let (l0, l1) = self.eigenvalues();
        if l0 >= floor {
            return self;
        }
        if l1 <= floor {
            return Sym2 { xx: floor, xy: 0.0, yy: floor };
        }
        // Eigenvector of λ_max: (xy, λ_max − xx) or (λ_max − yy, xy), whichever is better conditioned.
        let (vx, vy) = if (l1 - xx).abs() > (l1 - yy).abs() { (xy, l1 - xx) } else { (l1 - yy, xy) };
        let n2 = vx * vx + vy * vy;
        if n2 <= 0.0 {
            return Sym2 { xx: xx.max(floor), xy, yy: yy.max(floor) };
        }
        // M' = λ_max v vᵀ + floor (I − v vᵀ) with v normalized.
        let (px, pxy, py) = (vx * vx / n2, vx * vy / n2, vy * vy / n2);
        Sym2 { xx: l1 * px + floor * (1.0 - px), xy: (l1 - floor) * pxy, yy: l1 * py + floor * (1.0 - py) }
    }

    /// The matrix with its smaller eigenvalue raised to at least `λ_max / r²`, eigenvectors kept:
    /// `M + (floor − λ_min) v vᵀ` with `v` the unit eigenvector of `λ_min`. Bounds the ratio of
    /// the standard deviations along the axes (anisotropy) to `r` without shrinking the major axis.
    pub fn bound_anisotropy(self, r: f32) -> Self {
        let Sym2 { xx, xy, yy } = self;
        let (lmin, lmax) = self.eigenvalues();
        let floor = lmax / (r * r);
        if lmin.is_nan() || lmin >= floor || lmax.is_nan() || lmax <= 0.0 {
            return self;
        }
        let (vx, vy) = if (lmin - xx).abs() > (lmin - yy).abs() { (xy, lmin - xx) } else { (lmin - yy, xy) };
        let n2 = vx * vx + vy * vy;
        if n2.is_nan() || n2 <= 0.0 {
            return Sym2 { xx: xx.max(floor), xy, yy: yy.max(floor) };
        }
        let k = (floor - lmin) / n2;
        Sym2 { xx: xx + k * vx * vx, xy: xy + k * vx * vy, yy: yy + k * vy * vy }
    }
}

impl From<Sym2<f32>> for Sym2<f64> {
    fn from(m: Sym2<f32>) -> Self {
        Sym2 { xx: m.xx as f64, xy: m.xy as f64, yy: m.yy as f64 }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inverse_times_matrix_is_identity_and_eigenvalues_bracket_the_diagonal() {
        let m = Sym2::new(4.0f64, 1.5, 2.0);
        let i = m.inverse();
        let (a, b, c) = (m.xx * i.xx + m.xy * i.xy, m.xx * i.xy + m.xy * i.yy, m.xy * i.xy + m.yy * i.yy);
        assert!((a - 1.0).abs() < 1e-12 && b.abs() < 1e-12 && (c - 1.0).abs() < 1e-12);
        let (l0, l1) = m.eigenvalues();
        assert!((l0 + l1 - 6.0).abs() < 1e-12 && (l0 * l1 - m.det()).abs() < 1e-12);
        assert_eq!(m.quad_form(1.0, 0.0), 4.0);
        assert!((m.adjugate_form(1.0, 2.0) / m.det() - m.inverse().quad_form(1.0, 2.0)).abs() < 1e-12);
    }

    #[test]
    fn clamp_eigenvalues_raises_only_the_small_axis() {
        // Axes 4 and 0.1 (standard deviations) rotated by 0.6 rad.
        let (s, c) = 0.6f32.sin_cos();
        let (l1, l2) = (16.0f32, 0.01f32);
        let m = Sym2::new(c * c * l1 + s * s * l2, c * s * (l1 - l2), s * s * l1 + c * c * l2);
        let (a, b) = m.clamp_eigenvalues(1.0).eigenvalues();
        assert!((a - 1.0).abs() < 1e-4 && (b - 16.0).abs() < 1e-3, "{a} {b}");
        let keep = Sym2::new(4.0f32, 0.5, 3.0);
        assert_eq!(keep.clamp_eigenvalues(1.0), keep);
    }

    #[test]
    fn anisotropy_bound_widens_only_the_minor_axis() {
        // Axes 100 and 1 rotated by 0.3 rad, bound 16: the minor becomes 100/16, the major stays.
        let (s, c) = 0.3f32.sin_cos();
        let (l1, l2) = (100.0f32 * 100.0, 1.0f32);
        let m = Sym2::new(c * c * l1 + s * s * l2, c * s * (l1 - l2), s * s * l1 + c * c * l2);
        let (lo, hi) = m.bound_anisotropy(16.0).eigenvalues();
        assert!((hi / l1 - 1.0).abs() < 1e-3 && (lo / (l1 / 256.0) - 1.0).abs() < 1e-3, "{lo} {hi}");
        let iso = Sym2::new(4.0f32, 0.0, 4.0);
        assert_eq!(iso.bound_anisotropy(16.0), iso);
    }

    #[test]
    fn texel_scaling_round_trips() {
        let m = Sym2::new(1e-4f32, -2e-5, 3e-4);
        let t = m.uv_to_texels(512.0, 256.0);
        assert_eq!(t.xx, 1e-4 * 512.0 * 512.0);
        let back = t.texels_to_uv(512.0, 256.0);
        assert!((back.xx - m.xx).abs() < 1e-9 && (back.xy - m.xy).abs() < 1e-9 && (back.yy - m.yy).abs() < 1e-9);
    }
}
