//! Coarser mip levels: cell (I, J) of level k+1 replaces the 2×2 block of level-k cells
//! `2I, 2I+1` × `2J, 2J+1` (a trailing odd row or column joins the last block, giving 3×2, 2×3
//! or 3×3 blocks), so level k+1 has `⌊cols/2⌋ × ⌊rows/2⌋` cells. This module holds the
//! moment form of elements and the single-lobe merge (`--lobes 1`: one moment-matched Gaussian
//! per cell); the `lobes` module builds the default multi-lobe cells.

use pnd_format::{Element, Sym2};
use rayon::prelude::*;

/// The 4D Gaussian of an element in moment form, f64, positions relative to `origin`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Moments {
    pub w: f64,
    /// Mean `(u_x, u_y, s_x, s_y)`, u relative to the block origin.
    pub mean: [f64; 4],
    /// Covariance, row-major 4×4.
    pub cov: [[f64; 4]; 4],
}

/// Moments of `e`: `Σuu = Pu⁻¹`, `Σsu = J Σuu`, `Σss = τ⁻¹ I + J Σuu Jᵀ` (the element is a
/// Gaussian u-marginal times a Gaussian `s | u ~ N(s_i + J δu, τ⁻¹ I)`).
pub(crate) fn moments(e: &Element, origin: [f64; 2]) -> Moments {
    let h = e.sigma_h_f64();
    let suu = [[h.xx, h.xy], [h.xy, h.yy]];
    let j = [[e.jacobian[0] as f64, e.jacobian[1] as f64], [e.jacobian[2] as f64, e.jacobian[3] as f64]];
    let mut ssu = [[0.0; 2]; 2];
    for a in 0..2 {
        for b in 0..2 {
            ssu[a][b] = j[a][0] * suu[0][b] + j[a][1] * suu[1][b];
        }
    }
    let var_cond = 1.0 / e.s_prec as f64;
    let mut cov = [[0.0; 4]; 4];
    for a in 0..2 {
        for b in 0..2 {
            cov[a][b] = suu[a][b];
            cov[2 + a][b] = ssu[a][b];
            cov[b][2 + a] = ssu[a][b];
            cov[2 + a][2 + b] = ssu[a][0] * j[b][0] + ssu[a][1] * j[b][1] + if a == b { var_cond } else { 0.0 };
        }
    }
    Moments { w: e.weight(), mean: [e.u[0] as f64 - origin[0], e.u[1] as f64 - origin[1], e.s[0] as f64, e.s[1] as f64], cov }
}

/// Moment-matches `block` into one element: total weight `W = Σ w_k`, mean `μ = Σ w_k μ_k / W`
/// and covariance `Σ = Σ w_k (Σ_k + (μ_k − μ)(μ_k − μ)ᵀ) / W` are exact for the u-marginal
/// (`Pu = Σuu⁻¹`) and the regression `J = Σsu Σuu⁻¹`; the conditional covariance
/// `Σs|u = Σss − J Σus` is a full 2×2 matrix that the element stores as the isotropic
/// `τ = 2 / tr Σs|u` (trace kept, so the s-marginal keeps its total variance, not its shape).
pub fn merge(block: &[&Element]) -> Element {
    let origin = [block[0].u[0] as f64, block[0].u[1] as f64];
    let ms: Vec<Moments> = block.iter().map(|e| moments(e, origin)).collect();
    let w: f64 = ms.iter().map(|m| m.w).sum();
    let mut mean = [0.0; 4];
    for m in &ms {
        for a in 0..4 {
            mean[a] += m.w * m.mean[a] / w;
        }
    }
    let mut cov = [[0.0; 4]; 4];
    for m in &ms {
        for a in 0..4 {
            for b in 0..4 {
                let d = (m.mean[a] - mean[a]) * (m.mean[b] - mean[b]);
                cov[a][b] += m.w * (m.cov[a][b] + d) / w;
            }
        }
    }
    let pu = Sym2::new(cov[0][0], 0.5 * (cov[0][1] + cov[1][0]), cov[1][1]).inverse();
    let suu_inv = [[pu.xx, pu.xy], [pu.xy, pu.yy]];
    let mut j = [[0.0; 2]; 2];
    for a in 0..2 {
        for b in 0..2 {
            j[a][b] = cov[2 + a][0] * suu_inv[0][b] + cov[2 + a][1] * suu_inv[1][b];
        }
    }
    let mut tr = 0.0;
    for a in 0..2 {
        tr += cov[2 + a][2 + a] - (j[a][0] * cov[0][2 + a] + j[a][1] * cov[1][2 + a]);
    }
    // Round-off can only shrink the trace below the smallest input's conditional variance
    // by cancellation; the law of total variance keeps the exact value ≥ that minimum.
    let min_var = block.iter().map(|e| 2.0 / e.s_prec as f64).fold(f64::INFINITY, f64::min);
    let tau = 2.0 / tr.max(min_var);
    Element::from_weight(
        [(mean[0] + origin[0]) as f32, (mean[1] + origin[1]) as f32],
        [mean[2] as f32, mean[3] as f32],
        [suu_inv[0][0] as f32, suu_inv[0][1] as f32, suu_inv[1][1] as f32],
        [j[0][0] as f32, j[0][1] as f32, j[1][0] as f32, j[1][1] as f32],
        tau as f32,
        w as f32,
    )
}

/// Grid size of the next level: `(⌊cols/2⌋, ⌊rows/2⌋)`.
pub fn coarser_grid(cols: u32, rows: u32) -> (u32, u32) {
    (cols / 2, rows / 2)
}

/// Columns (or rows) of level k covered by block `b` of `n` blocks over `fine` cells: `2b, 2b+1`,
/// plus `2b+2` for the last block when `fine` is odd.
pub(crate) fn span(b: u32, n: u32, fine: u32) -> std::ops::Range<u32> {
    let end = if b + 1 == n { fine } else { 2 * b + 2 };
    2 * b..end
}

/// Access to level k's elements by row-major grid index.
#[derive(Clone, Copy, Debug)]
pub enum Fine<'a> {
    /// Stored in grid order.
    Grid(&'a [Element]),
    /// Stored in leaf order; `inv[g]` is the leaf-order position of grid index g.
    Permuted { elements: &'a [Element], inv: &'a [u32] },
}

impl<'a> Fine<'a> {
    pub(crate) fn get(&self, g: usize) -> &'a Element {
        match self {
            Fine::Grid(e) => &e[g],
            Fine::Permuted { elements, inv } => &elements[inv[g] as usize],
        }
    }
}

/// Builds level k+1 (row-major grid order) from level k (`cols × rows`, `cols ≥ 2`,
/// `rows ≥ 2`).
pub fn build_coarser(fine: Fine<'_>, cols: u32, rows: u32) -> Vec<Element> {
    let (cc, cr) = coarser_grid(cols, rows);
    let mut out = vec![Element::default(); cc as usize * cr as usize];
    out.par_chunks_mut(cc as usize).enumerate().for_each(|(bj, row)| {
        let mut block: Vec<&Element> = Vec::with_capacity(9);
        for (bi, e) in row.iter_mut().enumerate() {
            block.clear();
            for j in span(bj as u32, cr, rows) {
                for i in span(bi as u32, cc, cols) {
                    block.push(fine.get(j as usize * cols as usize + i as usize));
                }
            }
            *e = merge(&block);
        }
    });
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn elem(u: [f32; 2], s: [f32; 2], j: [f32; 4]) -> Element {
        Element::curved(u, s, j, [0.01, 0.01], 0.005, 0.25)
    }

    #[test]
    fn merging_four_copies_of_a_linear_field_recovers_its_slope_and_total_weight() {
        // Four elements sampling the plane s = s0 + J δu: the merged regression must be J.
        let j = [0.5, -0.2, 0.1, 0.3];
        let at = |u: [f32; 2]| {
            let d = [u[0] - 0.5, u[1] - 0.5];
            elem(u, [0.1 + j[0] * d[0] + j[1] * d[1], -0.05 + j[2] * d[0] + j[3] * d[1]], j)
        };
        let es = [at([0.48, 0.48]), at([0.52, 0.48]), at([0.48, 0.52]), at([0.52, 0.52])];
        let m = merge(&es.iter().collect::<Vec<_>>());
        assert!((m.weight() - 1.0).abs() < 1e-5, "weight {}", m.weight());
        for k in 0..4 {
            assert!((m.jacobian[k] - j[k]).abs() < 1e-4, "J[{k}] {} vs {}", m.jacobian[k], j[k]);
        }
        assert!((m.u[0] - 0.5).abs() < 1e-6 && (m.s[0] - 0.1).abs() < 1e-6);
        // On a plane the conditional spread stays the intrinsic σr.
        assert!((1.0 / m.s_prec.sqrt() - 0.005).abs() < 1e-4, "σ {}", 1.0 / m.s_prec.sqrt());
        // u-variance: σh² + 0.02² per axis.
        let var_x = m.u_prec[2] as f64 / m.u_prec_det();
        assert!((var_x - (1e-4 + 4e-4)).abs() < 1e-8, "{var_x}");
    }

    #[test]
    fn merging_differing_normals_widens_the_conditional_spread() {
        let es = [
            elem([0.48, 0.48], [0.2, 0.0], [0.0; 4]),
            elem([0.52, 0.48], [-0.2, 0.0], [0.0; 4]),
            elem([0.48, 0.52], [-0.2, 0.0], [0.0; 4]),
            elem([0.52, 0.52], [0.2, 0.0], [0.0; 4]),
        ];
        let m = merge(&es.iter().collect::<Vec<_>>());
        // Checkerboard: no linear trend, the 0.2 spread goes into τ: tr = 2σr² + 0.04.
        assert!(m.jacobian.iter().all(|x| x.abs() < 1e-3));
        let tr = 2.0 / m.s_prec as f64;
        assert!((tr - (2.0 * 0.005f64.powi(2) + 0.04)).abs() < 1e-6, "{tr}");
        assert!(m.is_well_formed());
    }

    #[test]
    fn odd_grids_fold_the_trailing_row_and_column_into_the_last_block() {
        let (cols, rows) = (5u32, 3u32);
        let fine: Vec<Element> = (0..rows)
            .flat_map(|j| (0..cols).map(move |i| ((i as f32 + 0.5) / 5.0, (j as f32 + 0.5) / 3.0)))
            .map(|(x, y)| Element::curved([x, y], [0.0, 0.0], [0.0; 4], [0.08, 0.14], 0.005, 1.0 / 15.0))
            .collect();
        let coarse = build_coarser(Fine::Grid(&fine), cols, rows);
        assert_eq!(coarse.len(), 2);
        let total: f64 = coarse.iter().map(|e| e.weight()).sum();
        assert!((total - 1.0).abs() < 1e-5);
        // Block 1 covers columns 2..5 and rows 0..3: 9 of 15 elements.
        assert!((coarse[1].weight() - 9.0 / 15.0).abs() < 1e-5);
        assert!((coarse[1].u[0] - 0.7).abs() < 1e-5 && (coarse[1].u[1] - 0.5).abs() < 1e-5);
    }
}
