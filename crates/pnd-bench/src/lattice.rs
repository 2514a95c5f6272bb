//! The two BVH-free baselines and the exhaustive sum, over the level-0 elements rebuilt into
//! their lattice (the `.pnd` file stores them in BVH leaf order).
//!
//! Every method sums pnd-query's per-element closed form, `pnd_query::contribution::posterior`
//! (the test `exhaustive_matches_pnd_query_eval_exhaustive` checks the sums against
//! `Query::eval_exhaustive`):
//!
//! ```text
//! D_i(s) = W_i · N_trunc(s; μ_s, Σ_s),  W_i = w_i · N(u_p; u_i, M),  M = P + Σh,
//! μ_s = s_i + J Σh M⁻¹ (u_p − u_i),      Σ_s = σr² I + J (Σh − Σh M⁻¹ Σh) Jᵀ,
//! ```
//!
//! with the element dropped when `(u_p − u_i)ᵀ M⁻¹ (u_p − u_i) > R_U²` and the conditional
//! truncated at Mahalanobis radius `R_S` and renormalised by `KAPPA` (Gaussian product identity;
//! derivation in docs/algorithms.md §4). The methods differ only in which elements they visit:
//!
//! - [`Method::Exhaustive`]: every element whose centre lies in the bounding box of the u-test
//!   ellipse, `|u_i − u_p|_k ≤ R_U √M_kk`; no s-test.
//! - [`Method::Grid`]: the seed's regular-grid pruning: the lattice rectangle under the footprint's
//!   3σ box (`|u_i − u_p|_k ≤ 3√P_kk`), skipping elements whose s-box (the authors' constants,
//!   `s_i ± (|J_k|·3σh + 4σr)` per component, docs/../pndf-notes) excludes the query `s`.
//! - [`Method::Pyramid`]: Wang et al. 2020's min-max pyramid: per power-of-two block of the
//!   lattice the min/max of the element s-boxes (the exact extents of pnd-query's
//!   `element_extent`, so nothing the closed form reaches is dropped), descended as a quadtree
//!   from the single top block, pruning blocks outside the query's u-rectangle or whose s-box
//!   excludes `s`.

use pnd_format::{Element, Sym2, WrapMode};
use pnd_query::contribution::{self, FootprintParams, Posterior, R_U, S_TEST};

use crate::reference::SGrid;

/// A footprint as the element loop sees it: centre (UV, wrapped into the period for Repeat) and
/// the covariance pnd-query actually uses (`Query::effective_cov`, after its lower bound).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fp {
    pub center: [f32; 2],
    pub cov: [f32; 3],
    /// The whole-period limit `P → ∞` pnd-query takes when the footprint covers a full period
    /// in every direction: `W = w`, `Σ_u = Σh`.
    pub whole_period: bool,
}

impl Fp {
    /// The footprint as a lattice method sees it: pnd-query's effective covariance at level 0 and
    /// its whole-period rule (Repeat maps whose footprint covers a period in every direction).
    pub fn from_query(q: &pnd_query::Query<'_, '_>, f: &pnd_query::Footprint, wrap: WrapMode) -> Fp {
        let cov = q.effective_cov();
        let mut center = [f.center.x, f.center.y];
        let repeat = wrap == WrapMode::Repeat;
        if repeat {
            center = center.map(|c| c - c.floor());
        }
        let lmin = Sym2::from_array(cov).eigenvalues().0;
        Fp { center, cov, whole_period: repeat && lmin >= 1.0 }
    }
}

/// The posterior of `e` under footprint params `(center, cov, whole_period)`, or `None` beyond the
/// u-pruning radius: pnd-query's own closed form, so every method sums the same terms.
#[inline(always)]
fn posterior(e: &Element, center: [f32; 2], cov: [f32; 3], whole_period: bool) -> Option<Posterior> {
    contribution::posterior(e, &FootprintParams { center, cov, whole_period })
}

/// Per-axis half-widths of the bounding box of a posterior's truncation ellipse.
fn half_box(post: &Posterior) -> [f32; 2] {
    let r = S_TEST.sqrt();
    [r * post.cov[0].max(0.0).sqrt(), r * post.cov[2].max(0.0).sqrt()]
}

/// An s-box `(min_x, min_y, max_x, max_y)`.
type SBox = [f32; 4];

fn contains(b: &SBox, s: [f32; 2]) -> bool {
    s[0] >= b[0] && s[1] >= b[1] && s[0] <= b[2] && s[1] <= b[3]
}

/// Work done by one baseline, accumulated (the analogue of `pnd_query::QueryStats`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct LatticeStats {
    /// Elements whose posterior was computed.
    pub elements_evaluated: u64,
    /// Pyramid blocks tested (0 for the other methods).
    pub nodes_visited: u64,
}

/// Which BVH-free method to run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Method {
    Exhaustive,
    Grid,
    Pyramid,
}

/// Why the lattice cannot be rebuilt from a level's elements.
#[derive(Debug, thiserror::Error)]
pub enum LatticeError {
    #[error("level has {got} elements, expected {cols}x{rows}")]
    Count { got: usize, cols: u32, rows: u32 },
    #[error("element {index} at u = {u:?} falls in lattice cell ({i}, {j}), which is already taken")]
    Duplicate { index: usize, u: [f32; 2], i: i64, j: i64 },
}

/// Level-0 elements in lattice order (`j·cols + i`, element centre `((i+½)/cols, (j+½)/rows)`),
/// with per-element s-boxes and the min-max pyramid over them.
#[derive(Debug)]
pub struct Lattice {
    pub cols: u32,
    pub rows: u32,
    pub wrap: WrapMode,
    elements: Vec<Element>,
    /// Exact s-boxes (pnd-query's `element_extent` bounds).
    exact: Vec<SBox>,
    /// The authors' s-boxes used by the grid baseline.
    authors: Vec<SBox>,
    /// Largest `Σh_kk` over the elements, per axis (UV²).
    max_sigma_h2: [f32; 2],
    /// `pyramid[k]`: blocks of `2^k × 2^k` elements, `ceil(cols/2^k) × ceil(rows/2^k)` of them,
    /// each the union of its children's s-boxes. `pyramid[0]` is `exact`.
    pyramid: Vec<(u32, u32, Vec<SBox>)>,
}

/// pnd-query's exact s-extent of the element for any footprint
/// (`pnd_query::contribution::element_extent`, with its proof that it bounds every posterior):
/// the bound the BVH's node boxes are refitted from, so the pyramid and the BVH prune by the
/// same per-element reach.
fn exact_box(e: &Element) -> SBox {
    let ext = contribution::element_extent(e).s;
    // Same relative widening as pnd-query's refit boxes, so rounding never escapes the box.
    let (wx, wy) = (ext[0] * (1.0 + 1e-5) + 1e-7, ext[1] * (1.0 + 1e-5) + 1e-7);
    [e.s[0] - wx, e.s[1] - wy, e.s[0] + wx, e.s[1] + wy]
}

/// The authors' s-box: `s_i ± (|J row k| · 3σh + 4σr)` per component, σh the element's larger
/// spatial standard deviation.
fn authors_box(e: &Element) -> SBox {
    let h = e.sigma_h();
    let sh = h.xx.max(h.yy).sqrt();
    let sr = (1.0 / e.s_prec).sqrt();
    let j = e.jacobian;
    let ex = (j[0] * j[0] + j[1] * j[1]).sqrt() * 3.0 * sh + 4.0 * sr;
    let ey = (j[2] * j[2] + j[3] * j[3]).sqrt() * 3.0 * sh + 4.0 * sr;
    [e.s[0] - ex, e.s[1] - ey, e.s[0] + ex, e.s[1] + ey]
}

fn union(a: &SBox, b: &SBox) -> SBox {
    [a[0].min(b[0]), a[1].min(b[1]), a[2].max(b[2]), a[3].max(b[3])]
}

/// Inclusive range of lattice indices whose element centres `(i + ½)/n` lie in `[lo, hi]` (UV).
fn index_range(lo: f32, hi: f32, n: u32) -> (i64, i64) {
    let n = n as f64;
    ((lo as f64 * n - 0.5).ceil() as i64, (hi as f64 * n - 0.5).floor() as i64)
}

/// An inclusive index rectangle inside one period, with the integer period shift it came from.
#[derive(Clone, Copy, Debug)]
struct Piece {
    i0: u32,
    i1: u32,
    j0: u32,
    j1: u32,
    shift: [i32; 2],
}

impl Lattice {
    /// Rebuilds the lattice from level-0 elements of a `cols × rows` grid (any order).
    pub fn new(elements: &[Element], cols: u32, rows: u32, wrap: WrapMode) -> Result<Lattice, LatticeError> {
        let n = cols as usize * rows as usize;
        if elements.len() != n {
            return Err(LatticeError::Count { got: elements.len(), cols, rows });
        }
        let mut slot: Vec<Option<Element>> = vec![None; n];
        for (index, e) in elements.iter().enumerate() {
            let i = ((e.u[0] as f64 * cols as f64).floor() as i64).clamp(0, cols as i64 - 1);
            let j = ((e.u[1] as f64 * rows as f64).floor() as i64).clamp(0, rows as i64 - 1);
            let k = j as usize * cols as usize + i as usize;
            if slot[k].is_some() {
                return Err(LatticeError::Duplicate { index, u: e.u, i, j });
            }
            slot[k] = Some(*e);
        }
        let elements: Vec<Element> = slot.into_iter().map(|e| e.unwrap_or_default()).collect();
        let exact: Vec<SBox> = elements.iter().map(exact_box).collect();
        let authors: Vec<SBox> = elements.iter().map(authors_box).collect();
        let mut max_sigma_h2 = [0.0f32; 2];
        for e in &elements {
            let h = e.sigma_h();
            max_sigma_h2 = [max_sigma_h2[0].max(h.xx), max_sigma_h2[1].max(h.yy)];
        }
        let mut pyramid = vec![(cols, rows, exact.clone())];
        while let Some((c, r, boxes)) = pyramid.last() {
            if *c == 1 && *r == 1 {
                break;
            }
            let (nc, nr) = (c.div_ceil(2), r.div_ceil(2));
            let mut next = vec![[f32::MAX, f32::MAX, f32::MIN, f32::MIN]; nc as usize * nr as usize];
            for y in 0..*r {
                for x in 0..*c {
                    let k = (y / 2) as usize * nc as usize + (x / 2) as usize;
                    next[k] = union(&next[k], &boxes[y as usize * *c as usize + x as usize]);
                }
            }
            pyramid.push((nc, nr, next));
        }
        Ok(Lattice { cols, rows, wrap, elements, exact, authors, max_sigma_h2, pyramid })
    }

    /// Number of elements.
    pub fn len(&self) -> usize {
        self.elements.len()
    }

    /// True when the lattice has no element.
    pub fn is_empty(&self) -> bool {
        self.elements.is_empty()
    }

    /// Half-extent (UV) of the u-rectangle each method scans.
    fn half_extent(&self, method: Method, fp: &Fp) -> [f32; 2] {
        match method {
            Method::Grid => [3.0 * fp.cov[0].sqrt(), 3.0 * fp.cov[2].sqrt()],
            Method::Exhaustive | Method::Pyramid => [
                R_U * (fp.cov[0] + self.max_sigma_h2[0]).sqrt() * (1.0 + 1e-5),
                R_U * (fp.cov[2] + self.max_sigma_h2[1]).sqrt() * (1.0 + 1e-5),
            ],
        }
    }

    /// The index rectangle under the footprint, split into pieces inside one period each.
    fn pieces(&self, method: Method, fp: &Fp) -> Vec<Piece> {
        if fp.whole_period {
            return vec![Piece { i0: 0, i1: self.cols - 1, j0: 0, j1: self.rows - 1, shift: [0, 0] }];
        }
        let h = self.half_extent(method, fp);
        let (ia, ib) = index_range(fp.center[0] - h[0], fp.center[0] + h[0], self.cols);
        let (ja, jb) = index_range(fp.center[1] - h[1], fp.center[1] + h[1], self.rows);
        let split = |a: i64, b: i64, n: u32| -> Vec<(u32, u32, i32)> {
            let n = n as i64;
            let mut v = Vec::new();
            if a > b {
                return v;
            }
            match self.wrap {
                WrapMode::Clamp => {
                    let (a, b) = (a.max(0), b.min(n - 1));
                    if a <= b {
                        v.push((a as u32, b as u32, 0));
                    }
                }
                WrapMode::Repeat => {
                    for k in a.div_euclid(n)..=b.div_euclid(n) {
                        let lo = a.max(k * n) - k * n;
                        let hi = b.min(k * n + n - 1) - k * n;
                        v.push((lo as u32, hi as u32, k as i32));
                    }
                }
            }
            v
        };
        let mut out = Vec::new();
        for (j0, j1, ky) in split(ja, jb, self.rows) {
            for &(i0, i1, kx) in &split(ia, ib, self.cols) {
                out.push(Piece { i0, i1, j0, j1, shift: [kx, ky] });
            }
        }
        out
    }

    /// `D_P(s)` by `method`, counting the work in `stats`.
    pub fn eval(&self, method: Method, fp: &Fp, s: [f32; 2], stats: &mut LatticeStats) -> f32 {
        let mut sum = 0.0f32;
        for p in self.pieces(method, fp) {
            let center = [fp.center[0] - p.shift[0] as f32, fp.center[1] - p.shift[1] as f32];
            match method {
                Method::Exhaustive | Method::Grid => {
                    for j in p.j0..=p.j1 {
                        let row = j as usize * self.cols as usize;
                        for i in p.i0..=p.i1 {
                            let k = row + i as usize;
                            if method == Method::Grid && !contains(&self.authors[k], s) {
                                continue;
                            }
                            stats.elements_evaluated += 1;
                            if let Some(post) = posterior(&self.elements[k], center, fp.cov, fp.whole_period) {
                                sum += post.density(s);
                            }
                        }
                    }
                }
                Method::Pyramid => {
                    self.descend(&p, s, stats, |k| {
                        if let Some(post) = posterior(&self.elements[k], center, fp.cov, fp.whole_period) {
                            sum += post.density(s);
                        }
                    });
                }
            }
        }
        sum
    }

    /// Quadtree descent of the min-max pyramid over the index rectangle of `p`, calling `f` with
    /// the lattice index of every element whose own s-box (and every ancestor's) contains `s`.
    fn descend(&self, p: &Piece, s: [f32; 2], stats: &mut LatticeStats, mut f: impl FnMut(usize)) {
        // Start at the finest level whose blocks are as large as the rectangle (at most 2 × 2
        // of them cover it), as Wang et al.'s range-query table does, rather than at the root.
        let top = self.pyramid.len() - 1;
        let extent = (p.i1 - p.i0 + 1).max(p.j1 - p.j0 + 1);
        let k0 = (extent.next_power_of_two().trailing_zeros() as usize).min(top);
        // Depth-first: at most 4 start blocks plus 3 pending siblings per level below.
        let mut stack = [(0usize, 0u32, 0u32); 4 + 3 * 32];
        let mut len = 0;
        for by in (p.j0 >> k0)..=(p.j1 >> k0) {
            for bx in (p.i0 >> k0)..=(p.i1 >> k0) {
                stack[len] = (k0, bx, by);
                len += 1;
            }
        }
        while len > 0 {
            len -= 1;
            let (k, bx, by) = stack[len];
            stats.nodes_visited += 1;
            // Block (bx, by) of level k covers lattice indices [bx·2^k, (bx+1)·2^k − 1].
            let (x0, y0) = (bx << k, by << k);
            let (x1, y1) = (((bx + 1) << k) - 1, ((by + 1) << k) - 1);
            if x0 > p.i1 || x1 < p.i0 || y0 > p.j1 || y1 < p.j0 {
                continue;
            }
            let (c, _, boxes) = &self.pyramid[k];
            if !contains(&boxes[by as usize * *c as usize + bx as usize], s) {
                continue;
            }
            if k == 0 {
                stats.elements_evaluated += 1;
                f(by as usize * self.cols as usize + bx as usize);
                continue;
            }
            let (cc, cr, _) = &self.pyramid[k - 1];
            for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                let (nx, ny) = (2 * bx + dx, 2 * by + dy);
                if nx < *cc && ny < *cr {
                    stack[len] = (k - 1, nx, ny);
                    len += 1;
                }
            }
        }
    }

    /// `D_P` by `method` at every point of `grid` (row-major, `ny × nx`), each element's posterior
    /// computed once and spread over the grid points inside its truncation box and, for the
    /// pruned methods, inside its s-box: the same sum as [`Lattice::eval`] at every point.
    pub fn eval_grid(&self, method: Method, fp: &Fp, grid: &SGrid) -> Vec<f64> {
        let mut out = vec![0.0f64; grid.nx * grid.ny];
        for p in self.pieces(method, fp) {
            let center = [fp.center[0] - p.shift[0] as f32, fp.center[1] - p.shift[1] as f32];
            for j in p.j0..=p.j1 {
                for i in p.i0..=p.i1 {
                    let k = j as usize * self.cols as usize + i as usize;
                    let Some(post) = posterior(&self.elements[k], center, fp.cov, fp.whole_period) else {
                        continue;
                    };
                    let hb = half_box(&post);
                    let mut b = [post.mean[0] - hb[0], post.mean[1] - hb[1], post.mean[0] + hb[0], post.mean[1] + hb[1]];
                    let clip = match method {
                        Method::Exhaustive => None,
                        Method::Grid => Some(&self.authors[k]),
                        Method::Pyramid => Some(&self.exact[k]),
                    };
                    if let Some(c) = clip {
                        b = [b[0].max(c[0]), b[1].max(c[1]), b[2].min(c[2]), b[3].min(c[3])];
                    }
                    let Some((xa, xb)) = grid.x_range(b[0], b[2]) else { continue };
                    let Some((ya, yb)) = grid.y_range(b[1], b[3]) else { continue };
                    for y in ya..=yb {
                        for x in xa..=xb {
                            let s = grid.point(x, y);
                            if clip.is_none_or(|c| contains(c, s)) {
                                out[y * grid.nx + x] += post.density(s) as f64;
                            }
                        }
                    }
                }
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec2;
    use pnd_bake::{BakeParams, NoProgress, NormalMap, bake};
    use pnd_query::{Footprint, LevelChoice, MixtureView, QueryOptions};

    fn baked(size: u32) -> pnd_bake::Baked {
        let map = NormalMap::from_fn(size, size, |c, r| {
            let (x, y) = (c as f32 * 0.7, r as f32 * 0.45);
            [0.25 * x.sin() * (0.3 * y).cos(), 0.2 * (y + 0.5 * x).sin(), 1.0]
        });
        let params = BakeParams { sigma_r: 0.02, ..BakeParams::default() };
        bake(&map, "t", 0, &params, &NoProgress).expect("bake")
    }

    fn setup(b: &pnd_bake::Baked) -> (MixtureView<'_>, Lattice) {
        let view = MixtureView::from_parts(&b.metadata, &b.elements, &b.nodes).expect("view");
        let info = &b.metadata.levels[0];
        let lat = Lattice::new(view.levels()[0].elements(), info.grid[0], info.grid[1], view.wrap).expect("lattice");
        (view, lat)
    }

    fn fp_of(view: &MixtureView<'_>, center: Vec2, sigma: f32) -> (Footprint, Fp) {
        let f = Footprint::isotropic_texels(center, sigma, view.width, view.height);
        let q = view
            .query(&f, &QueryOptions { level: LevelChoice::Forced(0), level_bias: 0.0, ..QueryOptions::default() })
            .expect("query");
        (f, Fp::from_query(&q, &f, view.wrap))
    }

    #[test]
    fn lattice_rebuild_puts_every_element_in_its_own_cell() {
        let b = baked(32);
        let (_, lat) = setup(&b);
        for j in 0..lat.rows {
            for i in 0..lat.cols {
                let e = &lat.elements[(j * lat.cols + i) as usize];
                assert!((e.u[0] - (i as f32 + 0.5) / 32.0).abs() < 1e-6 && (e.u[1] - (j as f32 + 0.5) / 32.0).abs() < 1e-6);
            }
        }
        let dup = [lat.elements[0], lat.elements[0]];
        assert!(Lattice::new(&dup, 2, 1, WrapMode::Repeat).is_err());
    }

    #[test]
    fn exhaustive_matches_pnd_query_eval_exhaustive() {
        let b = baked(32);
        let (view, lat) = setup(&b);
        for (c, sigma) in [(Vec2::new(0.02, 0.97), 1.5), (Vec2::new(0.5, 0.4), 4.0), (Vec2::new(0.3, 0.1), 40.0)] {
            let (f, fp) = fp_of(&view, c, sigma);
            let q = view
                .query(&f, &QueryOptions { level: LevelChoice::Forced(0), level_bias: 0.0, ..QueryOptions::default() })
                .expect("query");
            for k in 0..40 {
                let s = Vec2::new(-0.3 + 0.015 * k as f32, 0.1 - 0.007 * k as f32);
                let want = q.eval_exhaustive(s);
                let got = lat.eval(Method::Exhaustive, &fp, [s.x, s.y], &mut LatticeStats::default());
                assert!((got - want).abs() <= 1e-4 * want.abs() + 1e-6, "σ {sigma} s {s}: {got} vs {want}");
            }
        }
    }

    #[test]
    fn pyramid_equals_bvh_and_grid_drops_little_mass() {
        let b = baked(32);
        let (view, lat) = setup(&b);
        let (mut sum_d, mut sum_grid_err) = (0.0f64, 0.0f64);
        for (c, sigma) in [(Vec2::new(0.9, 0.05), 2.0), (Vec2::new(0.5, 0.5), 6.0)] {
            let (f, fp) = fp_of(&view, c, sigma);
            let q = view
                .query(&f, &QueryOptions { level: LevelChoice::Forced(0), level_bias: 0.0, ..QueryOptions::default() })
                .expect("query");
            for k in 0..60 {
                let s = Vec2::new(-0.3 + 0.01 * k as f32, 0.2 - 0.006 * k as f32);
                let want = q.eval(s);
                let mut st = LatticeStats::default();
                let pyr = lat.eval(Method::Pyramid, &fp, [s.x, s.y], &mut st);
                assert!((pyr - want).abs() <= 1e-4 * want.abs() + 1e-6, "pyramid {pyr} vs {want}");
                let grid = lat.eval(Method::Grid, &fp, [s.x, s.y], &mut LatticeStats::default());
                sum_d += want as f64;
                sum_grid_err += (grid - want).abs() as f64;
            }
        }
        assert!(sum_d > 0.0);
        assert!(sum_grid_err / sum_d < 0.2, "grid baseline relative difference {}", sum_grid_err / sum_d);
    }

    #[test]
    fn pyramid_prunes_elements_the_exhaustive_sum_visits() {
        let b = baked(64);
        let (view, lat) = setup(&b);
        let (_, fp) = fp_of(&view, Vec2::new(0.5, 0.5), 8.0);
        let (mut ex, mut py) = (LatticeStats::default(), LatticeStats::default());
        lat.eval(Method::Exhaustive, &fp, [0.9, 0.9], &mut ex);
        lat.eval(Method::Pyramid, &fp, [0.9, 0.9], &mut py);
        assert!(ex.elements_evaluated > 1000, "{ex:?}");
        assert_eq!(py.elements_evaluated, 0, "s = (0.9, 0.9) is outside every element's s-box");
    }

    #[test]
    fn eval_grid_matches_pointwise_eval_for_every_method() {
        let b = baked(32);
        let (view, lat) = setup(&b);
        let (_, fp) = fp_of(&view, Vec2::new(0.97, 0.5), 3.0);
        let grid = SGrid { x0: -0.4, y0: -0.35, dx: 0.02, nx: 40, ny: 36 };
        for m in [Method::Exhaustive, Method::Grid, Method::Pyramid] {
            let batch = lat.eval_grid(m, &fp, &grid);
            for y in 0..grid.ny {
                for x in 0..grid.nx {
                    let p = lat.eval(m, &fp, grid.point(x, y), &mut LatticeStats::default()) as f64;
                    let b = batch[y * grid.nx + x];
                    assert!((p - b).abs() <= 1e-4 * p.abs() + 1e-6, "{m:?} at ({x}, {y}): {b} vs {p}");
                }
            }
        }
    }
}
