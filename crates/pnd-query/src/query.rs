//! Footprint queries: level selection, BVH traversal, and the matched eval / pdf / sample triple.

use glam::{Vec2, Vec3};
use pnd_format::{Element, Sym2, WrapMode};

use crate::contribution::{FootprintParams, R_U, posterior};
use crate::footprint::Footprint;
use crate::level::{DEFAULT_MAX_ERROR, LOWER_BOUND, LevelChoice, choose_level};
use crate::view::{LevelRef, MAX_DEPTH, MixtureView, QNode, QueryError};

/// Options of a query.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct QueryOptions {
    pub level: LevelChoice,
    /// Octaves added to the automatic choice (positive = coarser, cheaper).
    pub level_bias: f32,
    /// The automatic choice reads no level whose measured error exceeds this (a finer one
    /// instead); [`DEFAULT_MAX_ERROR`] by default, infinite to choose by spacing alone.
    pub max_error: f32,
}

impl Default for QueryOptions {
    fn default() -> Self {
        QueryOptions { level: LevelChoice::Auto, level_bias: 0.0, max_error: DEFAULT_MAX_ERROR }
    }
}

/// Work done by queries, accumulated.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct QueryStats {
    /// Elements whose footprint weight was computed (reached in a leaf).
    pub elements_evaluated: u64,
    /// BVH nodes whose boxes were tested.
    pub nodes_visited: u64,
    /// Of the elements evaluated by a candidate list (`FootprintNdf::eval_with_stats`),
    /// those inside their truncation radius (the ones that contributed).
    pub elements_contributing: u64,
}

/// A footprint resolved against one level: the matched `eval`, `pdf`, `sample` and
/// `mean_normal`. Cheap to build (no allocation); build one per shading point.
#[derive(Clone, Copy, Debug)]
pub struct Query<'v, 'a> {
    level: &'v LevelRef<'a>,
    params: FootprintParams,
    /// Inclusive range of integer period shifts (Repeat mode); `[0, 0]` otherwise.
    shift_lo: [i32; 2],
    shift_hi: [i32; 2],
    half_extent: [f32; 2],
    /// `λ_max(P)` of the effective footprint (UV²), for the node disc test.
    p_max: f32,
    /// `√β`, `β = λh/(λh + λ_min(P))` with λh the level's largest `λ_max(Σh)` (0 in the
    /// whole-period limit), for the footprint-dependent node s-test.
    sqrt_beta: f32,
}

/// `R_U²` with a relative 1e-4 margin, so rounding never prunes a node the element test keeps.
const DISC: f32 = R_U * R_U * (1.0 + 1e-4);

impl<'a> MixtureView<'a> {
    /// Resolves `footprint` against the level chosen by `options`.
    pub fn query(&self, footprint: &Footprint, options: &QueryOptions) -> Result<Query<'_, 'a>, QueryError> {
        if !footprint.is_valid() {
            let ([x, y], [a, b, c]) = (footprint.center.to_array(), footprint.cov);
            return Err(QueryError::BadFootprint(format!(
                "centred at ({x}, {y}) with covariance [{a:e}, {b:e}, {c:e}]: not finite or not positive semi-definite"
            )));
        }
        let (w, h) = (self.width as f32, self.height as f32);
        let tex = Sym2::from_array(footprint.cov).uv_to_texels(w, h);
        let level = match options.level {
            LevelChoice::Forced(k) => self.levels.iter().find(|l| l.level == k).ok_or(QueryError::NoSuchLevel(k))?,
            LevelChoice::Auto => {
                let sigma_min = tex.eigenvalues().0.max(0.0).sqrt();
                let pick = choose_level(sigma_min, options.level_bias, options.max_error, &self.level_table);
                &self.levels[pick]
            }
        };
        let floor = (LOWER_BOUND * level.spacing).powi(2);
        let cov = tex.clamp_eigenvalues(floor).texels_to_uv(w, h);
        let mut center = [footprint.center.x, footprint.center.y];
        let repeat = self.wrap == WrapMode::Repeat;
        if repeat {
            center = center.map(|c| c - c.floor());
        }
        // A footprint wider than one period in every direction sees every element with the same
        // weight: Σ_k N(u_p − k; u_i, M) = 1 + O(exp(−2π² λ_min(M))) (Poisson summation), so it
        // is evaluated in the limit P → ∞ (error < 1e-8 relative) instead of over many shifts.
        let (p_min, p_max) = cov.eigenvalues();
        let whole_period = repeat && p_min >= 1.0;
        let half_extent = [R_U * cov.xx.sqrt(), R_U * cov.yy.sqrt()];
        let (mut shift_lo, mut shift_hi) = ([0; 2], [0; 2]);
        if repeat && !whole_period {
            let root = level.root();
            for a in 0..2 {
                shift_lo[a] = (center[a] - half_extent[a] - root.u_max[a]).ceil().max(-1e6) as i32;
                shift_hi[a] = (center[a] + half_extent[a] - root.u_min[a]).floor().min(1e6) as i32;
            }
        }
        let lh = level.root().lambda_h;
        let sqrt_beta = if whole_period { 0.0 } else { (lh / (lh + p_min.max(0.0))).sqrt() * (1.0 + 1e-5) };
        Ok(Query {
            level,
            params: FootprintParams { center, cov: cov.to_array(), whole_period },
            shift_lo,
            shift_hi,
            half_extent,
            p_max: p_max.max(0.0),
            sqrt_beta,
        })
    }
}

impl<'v, 'a> Query<'v, 'a> {
    /// The absolute level index this query reads.
    pub fn level(&self) -> u32 {
        self.level.level
    }

    /// The footprint covariance actually used (UV², after the lower bound).
    pub fn effective_cov(&self) -> [f32; 3] {
        self.params.cov
    }

    /// Visits every (element, shifted footprint) pair that passes the node u-test, and, when `s`
    /// is given, the node s-test. The element-level tests happen in `f`.
    #[inline(always)]
    pub(crate) fn traverse(&self, s: Option<[f32; 2]>, stats: &mut QueryStats, mut f: impl FnMut(&Element, &FootprintParams)) {
        let nodes = &self.level.nodes;
        let elements = self.level.elements();
        let mut stack = [0u32; MAX_DEPTH + 1];
        for ky in self.shift_lo[1]..=self.shift_hi[1] {
            for kx in self.shift_lo[0]..=self.shift_hi[0] {
                let mut p = self.params;
                p.center = [p.center[0] - kx as f32, p.center[1] - ky as f32];
                let (lo, hi) = if p.whole_period {
                    ([f32::MIN; 2], [f32::MAX; 2])
                } else {
                    (
                        [p.center[0] - self.half_extent[0], p.center[1] - self.half_extent[1]],
                        [p.center[0] + self.half_extent[0], p.center[1] + self.half_extent[1]],
                    )
                };
                let mut top = 1usize;
                stack[0] = 0;
                while top > 0 {
                    top -= 1;
                    let n: &QNode = &nodes[stack[top] as usize];
                    stats.nodes_visited += 1;
                    let u_out = lo[0] > n.u_max[0] || hi[0] < n.u_min[0] || lo[1] > n.u_max[1] || hi[1] < n.u_min[1];
                    // Disc test: a kept element has |e|² ≤ eᵀM⁻¹e·λ_max(M) ≤ R_U²(λ_max(P) + λh).
                    let dx = (n.c_min[0] - p.center[0]).max(p.center[0] - n.c_max[0]).max(0.0);
                    let dy = (n.c_min[1] - p.center[1]).max(p.center[1] - n.c_max[1]).max(0.0);
                    let disc_out = !p.whole_period && dx * dx + dy * dy > DISC * (self.p_max + n.lambda_h);
                    let sb = self.sqrt_beta;
                    let s_out = s.is_some_and(|s| {
                        s[0] < n.s_min[0]
                            || s[0] > n.s_max[0]
                            || s[1] < n.s_min[1]
                            || s[1] > n.s_max[1]
                            || s[0] < n.r_min[0] - sb * n.g[0]
                            || s[0] > n.r_max[0] + sb * n.g[0]
                            || s[1] < n.r_min[1] - sb * n.g[1]
                            || s[1] > n.r_max[1] + sb * n.g[1]
                    });
                    if u_out || disc_out || s_out {
                        continue;
                    }
                    if n.count > 0 {
                        let leaf = &elements[n.first as usize..(n.first + n.count) as usize];
                        stats.elements_evaluated += leaf.len() as u64;
                        for e in leaf {
                            f(e, &p);
                        }
                    } else {
                        // Depth is bounded by MAX_DEPTH (checked in LevelRef::new), so the stack
                        // never holds more than MAX_DEPTH + 1 entries.
                        stack[top] = n.first + 1;
                        stack[top + 1] = n.first;
                        top += 2;
                    }
                }
            }
        }
    }

    /// The footprint P-NDF `D_P(s) = Σ_i W_i N_trunc(s; μ_s,i, Σ_s,i)` over the elements within the
    /// u-pruning radius (docs/algorithms.md §4). As a solid-angle NDF of `h = (s, √(1−|s|²))` it is
    /// used unchanged: `D(h) = D_P(s)`, since `ds = cos θh dω`.
    pub fn eval(&self, s: Vec2) -> f32 {
        self.eval_with_stats(s, &mut QueryStats::default())
    }

    pub fn eval_with_stats(&self, s: Vec2, stats: &mut QueryStats) -> f32 {
        if !s.is_finite() {
            return 0.0;
        }
        let s = [s.x, s.y];
        let mut sum = 0.0f32;
        self.traverse(Some(s), stats, |e, p| {
            if let Some(post) = posterior(e, p) {
                sum += post.density(s);
            }
        });
        sum
    }

    /// `D_P(s)` summed over every element of the level and every period shift, with no BVH
    /// pruning: the reference that proves the traversal drops nothing (tests, benchmarks).
    pub fn eval_exhaustive(&self, s: Vec2) -> f32 {
        let s = [s.x, s.y];
        let mut sum = 0.0f32;
        for ky in self.shift_lo[1]..=self.shift_hi[1] {
            for kx in self.shift_lo[0]..=self.shift_hi[0] {
                let mut p = self.params;
                p.center = [p.center[0] - kx as f32, p.center[1] - ky as f32];
                for e in self.level.elements() {
                    if let Some(post) = posterior(e, &p) {
                        sum += post.density(s);
                    }
                }
            }
        }
        sum
    }

    /// `Z = Σ_i W_i = ∫ D_P(s) ds` over the whole s-plane: the footprint weight captured by the
    /// pruned element set (≈ 1 in Repeat mode).
    pub fn total_weight(&self) -> f32 {
        self.total_weight_with_stats(&mut QueryStats::default())
    }

    pub fn total_weight_with_stats(&self, stats: &mut QueryStats) -> f32 {
        let mut z = 0.0f32;
        self.traverse(None, stats, |e, p| {
            if let Some(post) = posterior(e, p) {
                z += post.weight;
            }
        });
        z
    }

    /// The density of [`Query::sample`] over the s-plane: `D_P(s) / Z`.
    pub fn pdf(&self, s: Vec2) -> f32 {
        self.eval_pdf_with_stats(s, &mut QueryStats::default()).1
    }

    /// `(eval(s), pdf(s))` in one call.
    pub fn eval_pdf_with_stats(&self, s: Vec2, stats: &mut QueryStats) -> (f32, f32) {
        let d = self.eval_with_stats(s, stats);
        let z = self.total_weight_with_stats(stats);
        (d, if z > 0.0 { d / z } else { 0.0 })
    }

    /// Draws `s` with density exactly [`Query::pdf`]: element `i` with probability `W_i / Z` among
    /// the same elements `eval` sums (`u1`), then `s` from its truncated conditional (`u2`, `u3`).
    /// Returns `(s, pdf(s))`, or `None` when no element is in reach or `s` falls outside the unit
    /// disk (no such normal exists).
    pub fn sample(&self, u1: f32, u2: f32, u3: f32) -> Option<(Vec2, f32)> {
        self.sample_with_stats(u1, u2, u3, &mut QueryStats::default())
    }

    pub fn sample_with_stats(&self, u1: f32, u2: f32, u3: f32, stats: &mut QueryStats) -> Option<(Vec2, f32)> {
        let z = self.total_weight_with_stats(stats);
        self.sample_given_total_with_stats(z, u1, u2, u3, stats)
    }

    /// [`Query::sample`] for a caller that already holds `z = self.total_weight()` (a BSDF that
    /// resolves Z once per shading point): saves the traversal that computes it. Passing any
    /// other `z` gives a different distribution.
    pub fn sample_given_total(&self, z: f32, u1: f32, u2: f32, u3: f32) -> Option<(Vec2, f32)> {
        self.sample_given_total_with_stats(z, u1, u2, u3, &mut QueryStats::default())
    }

    /// [`Query::sample_given_total`] counting the work in `stats`.
    pub fn sample_given_total_with_stats(
        &self,
        z: f32,
        u1: f32,
        u2: f32,
        u3: f32,
        stats: &mut QueryStats,
    ) -> Option<(Vec2, f32)> {
        if z.is_nan() || z <= 0.0 {
            return None;
        }
        let target = u1.clamp(0.0, 1.0) * z;
        let mut acc = 0.0f32;
        let mut chosen = None;
        // Same traversal and summation order as `total_weight`, so the running sum reproduces Z.
        self.traverse(None, stats, |e, p| {
            if chosen.is_some_and(|(_, done)| done) {
                return;
            }
            if let Some(post) = posterior(e, p).filter(|post| post.weight > 0.0) {
                acc += post.weight;
                chosen = Some((post, acc > target));
            }
        });
        let (post, _) = chosen?;
        let s = post.sample(u2, u3);
        let s = Vec2::new(s[0], s[1]);
        if s.is_nan() || s.length_squared() >= 1.0 {
            return None;
        }
        let d = self.eval_with_stats(s, stats);
        Some((s, d / z))
    }

    /// The contribution-weighted mean normal `Σ W_i μ_s,i / Z`, lifted to the hemisphere.
    pub fn mean_normal(&self) -> Vec3 {
        self.total_weight_and_mean_normal().1
    }

    /// [`Query::total_weight`] and [`Query::mean_normal`] from one traversal; the weight is
    /// summed in the same order, so it is bit-identical to `total_weight()`.
    pub fn total_weight_and_mean_normal(&self) -> (f32, Vec3) {
        let mut z = 0.0f32;
        let mut m = [0.0f32; 2];
        self.traverse(None, &mut QueryStats::default(), |e, p| {
            if let Some(post) = posterior(e, p) {
                z += post.weight;
                m[0] += post.weight * post.mean[0];
                m[1] += post.weight * post.mean[1];
            }
        });
        if z.is_nan() || z <= 0.0 {
            return (z, Vec3::Z);
        }
        let mut s = Vec2::new(m[0] / z, m[1] / z);
        if s.length_squared() > 0.999_999 {
            s = s.normalize() * 0.999_999f32.sqrt();
        }
        (z, Vec3::new(s.x, s.y, (1.0 - s.length_squared()).max(0.0).sqrt()))
    }
}
