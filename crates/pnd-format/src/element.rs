//! The mixture element: one anisotropic 4D Gaussian over (texture position u, projected normal s).

use bytemuck::{Pod, Zeroable};

use crate::sym2::Sym2;

/// One 4D Gaussian of the position-normal mixture, 52 bytes on disk (13 little-endian `f32`).
///
/// The element's density over position `u` (UV units, `[0,1]²`) and projected normal `s` is
///
/// ```text
/// G(u, s) = c · exp(−½ δuᵀ Pu δu − ½ τ |δs − J δu|²),   δu = u − u_i,  δs = s − s_i
/// ```
///
/// i.e. a Gaussian marginal in `u` with precision `Pu` (= `u_prec`), and given `u` a Gaussian in `s`
/// centred on the linearised normal field `s_i + J δu` with isotropic precision `τ` (= `s_prec`).
/// For the curved elements of Yan et al. 2016 (§4) `Pu = I/σh²`, `τ = 1/σr²` and `J` is the
/// normal-map Jacobian `ds/du`; the 4×4 precision blocks are then (paper eq. 7)
/// `A = Pu + τ JᵀJ`, `B = −τ Jᵀ`, `C = τ I`. Coarser mip levels store moment-matched elements in the
/// same form.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct Element {
    /// Mean position `u_i` in UV units.
    pub u: [f32; 2],
    /// Mean projected normal `s_i = (n.x, n.y)`.
    pub s: [f32; 2],
    /// Symmetric 2×2 spatial precision `Pu` as `(xx, xy, yy)`, UV⁻² units.
    pub u_prec: [f32; 3],
    /// Row-major 2×2 Jacobian `J = ds/du`: `[dsx/du, dsx/dv, dsy/du, dsy/dv]`, per UV unit.
    pub jacobian: [f32; 4],
    /// Precision `τ` of `s` given `u` (`1/σr²` for level-0 elements).
    pub s_prec: f32,
    /// Coefficient `c` in front of the exponential.
    pub c: f32,
}

const _: () = assert!(core::mem::size_of::<Element>() == 52);
const _: () = assert!(core::mem::align_of::<Element>() == 4);

impl Element {
    /// A curved element (Yan et al. 2016, §4.1) at `u` with normal `s` and Jacobian `j`, spatial
    /// standard deviations `sigma_h` (per axis, UV units), intrinsic roughness `sigma_r`, and total
    /// weight `weight` = ∫∫ G du ds (the element's area share `h_u·h_v` at level 0).
    pub fn curved(u: [f32; 2], s: [f32; 2], j: [f32; 4], sigma_h: [f32; 2], sigma_r: f32, weight: f32) -> Self {
        let u_prec = [1.0 / (sigma_h[0] * sigma_h[0]), 0.0, 1.0 / (sigma_h[1] * sigma_h[1])];
        let s_prec = 1.0 / (sigma_r * sigma_r);
        Self::from_weight(u, s, u_prec, j, s_prec, weight)
    }

    /// Builds an element from its total weight `w = ∫∫ G du ds`. The u-marginal integrates to
    /// `2π/√det Pu` and the conditional in s to `2π/τ`, so `c = w · √det Pu · τ / (4π²)`; for
    /// curved elements this is the paper's constant `h²/(4π² σh² σr²)`.
    pub fn from_weight(u: [f32; 2], s: [f32; 2], u_prec: [f32; 3], jacobian: [f32; 4], s_prec: f32, weight: f32) -> Self {
        let det = Sym2::<f64>::from(Sym2::from_array(u_prec)).det();
        let c = weight as f64 * det.max(0.0).sqrt() * s_prec as f64 / (4.0 * core::f64::consts::PI * core::f64::consts::PI);
        Element { u, s, u_prec, jacobian, s_prec, c: c as f32 }
    }

    /// The spatial precision `Pu`.
    #[inline(always)]
    pub fn u_precision(&self) -> Sym2<f32> {
        Sym2::from_array(self.u_prec)
    }

    /// The spatial covariance `Σh = Pu⁻¹` in `f32` and `1/det Pu` (= `det Σh`): the form the
    /// query's closed form and the renderer read.
    #[inline(always)]
    pub fn sigma_h_and_inv_det(&self) -> (Sym2<f32>, f32) {
        let p = self.u_precision();
        (p.inverse(), 1.0 / p.det())
    }

    /// The spatial covariance `Σh = Pu⁻¹` in `f32`.
    #[inline(always)]
    pub fn sigma_h(&self) -> Sym2<f32> {
        self.u_precision().inverse()
    }

    /// The spatial covariance `Σh = Pu⁻¹` in `f64` (the baker's moments and boxes).
    #[inline(always)]
    pub fn sigma_h_f64(&self) -> Sym2<f64> {
        Sym2::<f64>::from(self.u_precision()).inverse()
    }

    /// Row `k` of the Jacobian `J`: `(∂s_k/∂u, ∂s_k/∂v)`.
    #[inline(always)]
    pub fn jacobian_row(&self, k: usize) -> (f32, f32) {
        (self.jacobian[2 * k], self.jacobian[2 * k + 1])
    }

    /// Total weight `∫∫ G du ds = 4π² c / (√det Pu · τ)` (inverse of [`Element::from_weight`]).
    pub fn weight(&self) -> f64 {
        let det = self.u_prec_det();
        4.0 * core::f64::consts::PI * core::f64::consts::PI * self.c as f64 / (det.sqrt() * self.s_prec as f64)
    }

    /// Determinant of the spatial precision block `Pu`, in f64.
    #[inline(always)]
    pub fn u_prec_det(&self) -> f64 {
        Sym2::<f64>::from(self.u_precision()).det()
    }

    /// True when every field is finite, `Pu` and `τ` are positive definite and `c > 0`.
    pub fn is_well_formed(&self) -> bool {
        let f: &[f32; 13] = bytemuck::cast_ref(self);
        f.iter().all(|x| x.is_finite())
            && self.u_prec[0] > 0.0
            && self.u_prec[2] > 0.0
            && self.u_prec_det() > 0.0
            && self.s_prec > 0.0
            && self.c > 0.0
    }
}
