//! One element's contribution to the footprint P-NDF, in closed form.
//!
//! The element (see [`pnd_format::Element`]) is `G(u, s) = w · N(u; u_i, Σh) · N(s; s_i + J δu, σr² I)`
//! with `Σh = Pu⁻¹`, `σr² = 1/τ` and `w` its total weight. Against the footprint `N(u; u_p, P)`
//! the product of the two u-Gaussians is `N(u_p; u_i, M) · N(u; m, Σ_u)` with
//! `M = P + Σh`, `m = u_i + Σh M⁻¹ (u_p − u_i)`, `Σ_u = Σh − Σh M⁻¹ Σh` (standard Gaussian product
//! identity), and integrating the linear-Gaussian conditional over `u` gives
//!
//! ```text
//! ∫ Gp(u) G(u, s) du = W · N(s; μ_s, Σ_s),  W = w · N(u_p; u_i, M),
//! μ_s = s_i + J Σh M⁻¹ (u_p − u_i),        Σ_s = σr² I + J Σ_u Jᵀ.
//! ```
//!
//! This equals the issue's `c · exp(−½ΔsᵀSΔs − ½dᵀ(P + A⁻¹)⁻¹d)/√det(I + AP)` (docs/algorithms.md §4
//! shows the algebra) but needs no inverse of `P`, so it stays exact as the footprint shrinks to a
//! point (`M → Σh`, `Σ_u → 0`). Only `Pu`, `M` and `Σ_s` are inverted, each bounded below by an
//! element or roughness covariance, so f32 suffices.

use pnd_format::{Element, Sym2, exp_neg_half};

/// Mahalanobis radius (in `M`) beyond which an element's footprint weight is dropped:
/// the u-pruning of evaluation *and* sampling. A 2D Gaussian keeps `1 − e^{−R²/2}` = 98.89% of its
/// mass within R = 3 (the 3-sigma rule); the kept weights are renormalised by `KAPPA_U`.
pub const R_U: f32 = 3.0;
/// Mass of a 2D standard Gaussian within radius `R_U`: `1 − e^{−R_U²/2}`. The kept elements'
/// weights `W` are divided by it, so that the footprint is the Gaussian truncated at `R_U` and
/// renormalised, as the s-conditional is by `KAPPA`: over a dense set of elements the weights
/// sum to 1, not to 0.9889 (without it every P-NDF read 1.1% low; pnd-bench's far plates).
pub const KAPPA_U: f32 = 0.988_891;
/// Mahalanobis radius (in `Σ_s`) at which each element's conditional in `s` is truncated. The
/// truncated Gaussian is renormalised by `KAPPA`, so pruning in `s` is exact, not approximate.
pub const R_S: f32 = 4.0;
/// Mass of a 2D standard Gaussian within radius `R_S`: `1 − e^{−R_S²/2}` (chi-square, 2 dof).
pub const KAPPA: f32 = 0.999_664_55;
/// Relative slack on the s-truncation test in evaluation, so that rounding in the sampler (which
/// draws radii ≤ R_S exactly) can never place a sample where evaluation reads zero.
pub const S_TEST: f32 = R_S * R_S * (1.0 + 1e-5);
const TWO_PI: f32 = core::f32::consts::TAU;
const FOUR_PI2: f32 = 4.0 * core::f32::consts::PI * core::f32::consts::PI;

/// An element's posterior given the footprint: weight `W` and conditional `N(μ_s, Σ_s)`.
#[derive(Clone, Copy, Debug)]
pub struct Posterior {
    pub weight: f32,
    pub mean: [f32; 2],
    /// `P M⁻¹ e`: the element's offset from the footprint centre as the footprint weighs it.
    /// When the half vector varies over the footprint as `s_c + H (u − u_p)`, the element's
    /// conditional mean moves by `H · shift` (see `FootprintNdf::eval_with_gradient`); zero in
    /// the whole-period limit.
    pub shift: [f32; 2],
    /// Σ_s as (xx, xy, yy).
    pub cov: [f32; 3],
}

/// The query's footprint as seen by one element loop: centre (already shifted for wrap) and
/// covariance, or the whole-period limit (`P → ∞`), where `W = w` and `Σ_u = Σh`.
#[derive(Clone, Copy, Debug)]
pub struct FootprintParams {
    pub center: [f32; 2],
    pub cov: [f32; 3],
    pub whole_period: bool,
}

/// The posterior of element `e` under footprint `f`, or `None` when the element lies beyond the
/// u-pruning radius `R_U` (Mahalanobis distance in `M`).
#[inline(always)]
pub fn posterior(e: &Element, f: &FootprintParams) -> Option<Posterior> {
    // Σh = Pu⁻¹ by the adjugate, and 1/det Pu = det Σh.
    let (h, inv) = e.sigma_h_and_inv_det();
    let (hxx, hxy, hyy) = (h.xx, h.xy, h.yy);
    // The element's total weight, taken only once it is known to be in reach.
    let w = || FOUR_PI2 * e.c * inv.sqrt() / e.s_prec;
    let (weight, kex, key, uxx, uxy, uyy, shift) = if f.whole_period {
        (w(), 0.0, 0.0, hxx, hxy, hyy, [0.0; 2])
    } else {
        let m = Sym2::from_array(f.cov).add(&h);
        let (mxx, mxy, myy) = (m.xx, m.xy, m.yy);
        let im = 1.0 / m.det();
        let ex = f.center[0] - e.u[0];
        let ey = f.center[1] - e.u[1];
        // g = M⁻¹ e, q = eᵀ M⁻¹ e.
        let gx = (myy * ex - mxy * ey) * im;
        let gy = (mxx * ey - mxy * ex) * im;
        let q = ex * gx + ey * gy;
        if q.is_nan() || q > R_U * R_U {
            return None;
        }
        let weight = w() * exp_neg_half(q) * im.sqrt() / (TWO_PI * KAPPA_U);
        // K = Σh M⁻¹; mean shift K e = Σh g; Σ_u = Σh − K Σh.
        let n = m.inverse();
        let (nxx, nxy, nyy) = (n.xx, n.xy, n.yy);
        let (kxx, kxy, kyx, kyy) = (hxx * nxx + hxy * nxy, hxx * nxy + hxy * nyy, hxy * nxx + hyy * nxy, hxy * nxy + hyy * nyy);
        let uxx = hxx - (kxx * hxx + kxy * hxy);
        let uyy = hyy - (kyx * hxy + kyy * hyy);
        let uxy = hxy - 0.5 * ((kxx * hxy + kxy * hyy) + (kyx * hxx + kyy * hxy));
        // P M⁻¹ e = P g.
        let shift = [f.cov[0] * gx + f.cov[1] * gy, f.cov[1] * gx + f.cov[2] * gy];
        (weight, hxx * gx + hxy * gy, hxy * gx + hyy * gy, uxx, uxy, uyy, shift)
    };
    let j = e.jacobian;
    let sr2 = 1.0 / e.s_prec;
    // μ_s = s_i + J K e; Σ_s = σr² I + J Σ_u Jᵀ (rows a = (j0, j1), b = (j2, j3)).
    let mean = [e.s[0] + j[0] * kex + j[1] * key, e.s[1] + j[2] * kex + j[3] * key];
    let (ax, ay) = (uxx * j[0] + uxy * j[1], uxy * j[0] + uyy * j[1]);
    let (bx, by) = (uxx * j[2] + uxy * j[3], uxy * j[2] + uyy * j[3]);
    let cov = [sr2 + j[0] * ax + j[1] * ay, j[2] * ax + j[3] * ay, sr2 + j[2] * bx + j[3] * by];
    Some(Posterior { weight, mean, shift, cov })
}

impl Posterior {
    /// `W · N_trunc(s; μ_s, Σ_s)`: the element's share of D_P at `s`, with the conditional
    /// truncated at Mahalanobis radius `R_S` and renormalised by `KAPPA`.
    #[inline(always)]
    pub fn density(&self, s: [f32; 2]) -> f32 {
        let c = Sym2::from_array(self.cov);
        let det = c.det();
        let dx = s[0] - self.mean[0];
        let dy = s[1] - self.mean[1];
        let q = c.adjugate_form(dx, dy) / det;
        if q.is_nan() || q > S_TEST || det.is_nan() || det <= 0.0 {
            return 0.0;
        }
        self.weight * exp_neg_half(q) / (TWO_PI * KAPPA * det.sqrt())
    }

    /// Draws from the truncated conditional with two uniforms: radius from the truncated
    /// chi-square(2) CDF `ρ² = −2 ln(1 − u1·KAPPA)`, angle `2π u2`, mapped through the Cholesky
    /// factor of Σ_s.
    pub fn sample(&self, u1: f32, u2: f32) -> [f32; 2] {
        let rho = (-2.0 * (1.0 - u1.clamp(0.0, 1.0) * KAPPA).ln()).max(0.0).sqrt().min(R_S);
        let (sn, cs) = (TWO_PI * u2).sin_cos();
        let (zx, zy) = (rho * cs, rho * sn);
        let (l00, l10, l11) = Sym2::from_array(self.cov).cholesky();
        [self.mean[0] + l00 * zx, self.mean[1] + l10 * zx + l11 * zy]
    }
}

/// What an element can reach, for refitting node boxes (docs/algorithms.md §4.3) and for the
/// BVH-free baselines' s-boxes (pnd-bench).
#[derive(Clone, Copy, Debug)]
pub struct Extent {
    /// u half-extents `R_U √Σh_kk`.
    pub u: [f32; 2],
    /// Exact s half-extents `E_k` for any footprint.
    pub s: [f32; 2],
    /// `R_S r_k`, `r_k² = σr² + g_k²`.
    pub r: [f32; 2],
    /// `R_U g_k`, `g_k² = J_kᵀ Σh J_k`.
    pub g: [f32; 2],
    /// `λ_max(Σh)`.
    pub lambda_h: f32,
}

/// Per-axis half-extents of everything the element can contribute, used to refit node boxes.
/// In u: `R_U √Σh_kk`. In s: with `g_k² = J_kᵀ Σh J_k`, `t = J_kᵀ Σh M⁻¹ Σh J_k ∈ [0, g_k²]`, a
/// kept element has `|μ_s − s_i|_k ≤ R_U √t` (Cauchy–Schwarz in the `M⁻¹` inner product) and
/// `Σ_s,kk = σr² + g_k² − t` (since `Σ_u = Σh − Σh M⁻¹ Σh`), so its truncated conditional reaches
/// at most `max_t R_U √t + R_S √(r² − t)`, `r² = σr² + g_k²`: `√(R_U² + R_S²)·r` when the
/// maximiser `t* = r² R_U²/(R_U² + R_S²)` is at most `g_k²`, else `R_U g_k + R_S σr` (at `t = g_k²`).
/// Footprint-dependent form: `t ≤ β g_k²` with `β = λ_max(Σh (P + Σh)⁻¹)`, so the reach is also
/// at most `R_S r_k + √β R_U g_k` (the `r` and `g` fields).
pub fn element_extent(e: &Element) -> Extent {
    let h = e.sigma_h();
    let g2 = |(a, b): (f32, f32)| h.quad_form(a, b).max(0.0);
    let sr2 = 1.0 / e.s_prec;
    let ext_s = |g2: f32| {
        let r2 = sr2 + g2;
        let t_star = r2 * R_U * R_U / (R_U * R_U + R_S * R_S);
        if t_star <= g2 { (R_U * R_U + R_S * R_S).sqrt() * r2.sqrt() } else { R_U * g2.sqrt() + R_S * sr2.sqrt() }
    };
    let (ga, gb) = (g2(e.jacobian_row(0)), g2(e.jacobian_row(1)));
    Extent {
        u: [R_U * h.xx.sqrt(), R_U * h.yy.sqrt()],
        s: [ext_s(ga), ext_s(gb)],
        r: [R_S * (sr2 + ga).sqrt(), R_S * (sr2 + gb).sqrt()],
        g: [R_U * ga.sqrt(), R_U * gb.sqrt()],
        lambda_h: h.eigenvalues().1,
    }
}
