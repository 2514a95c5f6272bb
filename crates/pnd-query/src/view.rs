//! A query-ready view of a mixture: its levels with node boxes refit for the query's exact
//! pruning rule, over elements borrowed from a mixture or arrays, or held by the view itself.

use std::ops::Range;
use std::sync::Arc;

use pnd_format::{Element, Metadata, Mixture, Node, WrapMode};

use crate::contribution::element_extent;

/// Deepest BVH a view accepts; the traversal stack has this many slots.
pub const MAX_DEPTH: usize = 64;

/// Why a mixture cannot be viewed or queried.
#[derive(Debug, thiserror::Error)]
pub enum QueryError {
    #[error("level {level}: {reason}")]
    BadLevel { level: u32, reason: String },
    #[error("the mixture has no level with elements")]
    Empty,
    #[error("the mixture has no level {0}")]
    NoSuchLevel(u32),
    #[error("invalid footprint: {0}")]
    BadFootprint(String),
    #[error("invalid metadata: {0}")]
    BadMetadata(String),
}

/// A BVH node of a [`LevelRef`], refit for the query's pruning rule (docs/algorithms.md §4.3).
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct QNode {
    /// Box of the element u-extents `u_i ± R_U √Σh,kk`.
    pub u_min: [f32; 2],
    pub u_max: [f32; 2],
    /// Box of the element centres `u_i`.
    pub c_min: [f32; 2],
    pub c_max: [f32; 2],
    /// Largest `λ_max(Σh)` of the elements below.
    pub lambda_h: f32,
    /// Box of the exact s-extents `s_i ± E_k` (any footprint).
    pub s_min: [f32; 2],
    pub s_max: [f32; 2],
    /// Box of `s_i ± R_S r_k` and the largest `R_U g_k` below: with `β` from the query the
    /// s-extents are at most `s_i ± (R_S r_k + √β R_U g_k)`.
    pub r_min: [f32; 2],
    pub r_max: [f32; 2],
    pub g: [f32; 2],
    pub first: u32,
    pub count: u32,
}

impl QNode {
    const EMPTY: QNode = QNode {
        u_min: [f32::MAX; 2],
        u_max: [f32::MIN; 2],
        c_min: [f32::MAX; 2],
        c_max: [f32::MIN; 2],
        lambda_h: 0.0,
        s_min: [f32::MAX; 2],
        s_max: [f32::MIN; 2],
        r_min: [f32::MAX; 2],
        r_max: [f32::MIN; 2],
        g: [0.0; 2],
        first: 0,
        count: 0,
    };

    fn union(&mut self, o: &QNode) {
        for a in 0..2 {
            self.u_min[a] = self.u_min[a].min(o.u_min[a]);
            self.u_max[a] = self.u_max[a].max(o.u_max[a]);
            self.c_min[a] = self.c_min[a].min(o.c_min[a]);
            self.c_max[a] = self.c_max[a].max(o.c_max[a]);
            self.s_min[a] = self.s_min[a].min(o.s_min[a]);
            self.s_max[a] = self.s_max[a].max(o.s_max[a]);
            self.r_min[a] = self.r_min[a].min(o.r_min[a]);
            self.r_max[a] = self.r_max[a].max(o.r_max[a]);
            self.g[a] = self.g[a].max(o.g[a]);
        }
        self.lambda_h = self.lambda_h.max(o.lambda_h);
    }

    /// Widens every bound by a relative 1e-5 so rounding in the element tests never escapes it.
    fn widen(&mut self) {
        let w = |lo: &mut [f32; 2], hi: &mut [f32; 2]| {
            for a in 0..2 {
                let d = 1e-5 * (hi[a] - lo[a]).abs() + 1e-7;
                lo[a] -= d;
                hi[a] += d;
            }
        };
        w(&mut self.u_min, &mut self.u_max);
        w(&mut self.c_min, &mut self.c_max);
        w(&mut self.s_min, &mut self.s_max);
        w(&mut self.r_min, &mut self.r_max);
        self.g = self.g.map(|g| g * (1.0 + 1e-5));
        self.lambda_h *= 1.0 + 1e-5;
    }
}

/// Where a level's elements are.
#[derive(Debug)]
enum Elements<'a> {
    /// Borrowed, e.g. from a memory-mapped [`Mixture`] the caller keeps alive.
    Borrowed(&'a [Element]),
    /// Elements `range` of a mixture the view keeps alive itself ([`MixtureView::shared`]).
    Shared { mixture: Arc<Mixture>, range: Range<usize> },
}

/// One level of a [`MixtureView`]: its elements (in place, e.g. in the memory map) and a copy of
/// the BVH topology whose boxes are recomputed from the elements by the bounds of
/// [`crate::contribution`], so that pruning never drops an element the sampler can pick.
#[derive(Debug)]
pub struct LevelRef<'a> {
    /// Absolute level index.
    pub level: u32,
    /// Element spacing in level-0 texels.
    pub spacing: f32,
    elements: Elements<'a>,
    pub(crate) nodes: Vec<QNode>,
    /// Weighted mean of the elements' conditional s-variance `1/τ`.
    cond_var: f64,
    /// Smallest conditional s-variance `1/τ` of the level's elements.
    min_var: f64,
    /// The level's measured error against level 0 ([`pnd_format::LevelInfo::error_p50`] and
    /// `error_p95`; 0 when not known, e.g. for levels built in memory).
    pub error_p50: f32,
    pub error_p95: f32,
}

impl<'a> LevelRef<'a> {
    /// This level with the measured errors of `info`.
    pub fn with_errors(mut self, info: &pnd_format::LevelInfo) -> Self {
        self.error_p50 = info.error_p50;
        self.error_p95 = info.error_p95;
        self
    }

    /// Validates the topology (children after their parent, leaf ranges inside the slice, depth at
    /// most [`MAX_DEPTH`], elements well formed) and refits every box bottom-up.
    pub fn new(level: u32, spacing: f32, elements: &'a [Element], nodes: &[Node]) -> Result<Self, QueryError> {
        let (nodes, cond_var, min_var) = Self::refit(level, spacing, elements, nodes)?;
        Ok(LevelRef {
            level,
            spacing,
            elements: Elements::Borrowed(elements),
            nodes,
            cond_var,
            min_var,
            error_p50: 0.0,
            error_p95: 0.0,
        })
    }

    /// [`LevelRef::new`] over elements `range` of `mixture`, which the level keeps alive.
    fn shared(
        level: u32,
        spacing: f32,
        mixture: Arc<Mixture>,
        range: Range<usize>,
        nodes: &[Node],
    ) -> Result<LevelRef<'static>, QueryError> {
        let elements = mixture.elements().get(range.clone()).ok_or_else(|| QueryError::BadLevel {
            level,
            reason: format!("elements {}..{} beyond the {} stored", range.start, range.end, mixture.elements().len()),
        })?;
        let (nodes, cond_var, min_var) = Self::refit(level, spacing, elements, nodes)?;
        Ok(LevelRef {
            level,
            spacing,
            elements: Elements::Shared { mixture, range },
            nodes,
            cond_var,
            min_var,
            error_p50: 0.0,
            error_p95: 0.0,
        })
    }

    /// The checks of [`LevelRef::new`] and the refit nodes, with the level's mean and smallest
    /// conditional variance.
    fn refit(level: u32, spacing: f32, elements: &[Element], nodes: &[Node]) -> Result<(Vec<QNode>, f64, f64), QueryError> {
        let bad = |reason: String| QueryError::BadLevel { level, reason };
        if !(spacing.is_finite() && spacing > 0.0) {
            return Err(bad(format!("spacing {spacing} is not positive")));
        }
        if nodes.is_empty() || elements.is_empty() {
            return Err(bad("no elements or no nodes".into()));
        }
        let mut out = vec![QNode::EMPTY; nodes.len()];
        let mut height = vec![0u32; nodes.len()];
        let (mut wsum, mut vsum, mut min_var) = (0.0f64, 0.0f64, f64::INFINITY);
        for i in (0..nodes.len()).rev() {
            let n = nodes[i];
            let (first, count) = (n.first as usize, n.count as usize);
            let mut b = QNode { first: n.first, count: n.count, ..QNode::EMPTY };
            if count > 0 {
                let leaf = first
                    .checked_add(count)
                    .and_then(|end| elements.get(first..end))
                    .ok_or_else(|| bad(format!("leaf node {i} range {first}..+{count} exceeds {} elements", elements.len())))?;
                for (k, e) in leaf.iter().enumerate() {
                    if !e.is_well_formed() || !e.weight().is_finite() {
                        return Err(bad(format!("element {} is not well formed", first + k)));
                    }
                    let x = element_extent(e);
                    let finite = [x.u, x.s, x.r, x.g].iter().all(|v| v.iter().all(|c| c.is_finite())) && x.lambda_h.is_finite();
                    if !finite {
                        return Err(bad(format!("element {} has a non-finite extent", first + k)));
                    }
                    for a in 0..2 {
                        b.u_min[a] = b.u_min[a].min(e.u[a] - x.u[a]);
                        b.u_max[a] = b.u_max[a].max(e.u[a] + x.u[a]);
                        b.c_min[a] = b.c_min[a].min(e.u[a]);
                        b.c_max[a] = b.c_max[a].max(e.u[a]);
                        b.s_min[a] = b.s_min[a].min(e.s[a] - x.s[a]);
                        b.s_max[a] = b.s_max[a].max(e.s[a] + x.s[a]);
                        b.r_min[a] = b.r_min[a].min(e.s[a] - x.r[a]);
                        b.r_max[a] = b.r_max[a].max(e.s[a] + x.r[a]);
                        b.g[a] = b.g[a].max(x.g[a]);
                    }
                    b.lambda_h = b.lambda_h.max(x.lambda_h);
                    wsum += e.weight();
                    vsum += e.weight() / e.s_prec as f64;
                    min_var = min_var.min(1.0 / e.s_prec as f64);
                }
                height[i] = 1;
            } else {
                if first <= i || first + 1 >= nodes.len() {
                    return Err(bad(format!("interior node {i} has children {first}, {} out of order or range", first + 1)));
                }
                b.union(&out[first]);
                b.union(&out[first + 1]);
                height[i] = 1 + height[first].max(height[first + 1]);
                if height[i] as usize > MAX_DEPTH {
                    return Err(bad(format!("BVH deeper than {MAX_DEPTH}")));
                }
            }
            b.widen();
            out[i] = b;
        }
        let cond_var = if wsum > 0.0 { vsum / wsum } else { 0.0 };
        Ok((out, cond_var, min_var))
    }

    /// The level's elements, in BVH leaf order.
    #[inline]
    pub fn elements(&self) -> &[Element] {
        match &self.elements {
            Elements::Borrowed(e) => e,
            Elements::Shared { mixture, range } => &mixture.elements()[range.clone()],
        }
    }

    /// The weight-averaged conditional s-variance `Σ w_i/τ_i / Σ w_i` of the level: `σr²` for
    /// level-0 curved elements, larger for merged levels by the part of each block's normal spread
    /// that its linear fit `J` does not explain (docs/algorithms.md §2).
    pub fn mean_conditional_variance(&self) -> f64 {
        self.cond_var
    }

    /// The level's excess blur `b = √(v̄ − σr²)`: the RMS normal spread its elements add to the
    /// intrinsic roughness `σr² = sigma_r2` (0 for level 0).
    pub fn excess_blur(&self, sigma_r2: f64) -> f64 {
        (self.cond_var - sigma_r2).max(0.0).sqrt()
    }

    /// The refit root box.
    pub(crate) fn root(&self) -> &QNode {
        &self.nodes[0]
    }
}

/// A query-ready view of a mixture: `Sync`, and every query on it is allocation-free.
#[derive(Debug)]
pub struct MixtureView<'a> {
    pub(crate) levels: Vec<LevelRef<'a>>,
    /// Level-0 texture size in texels.
    pub width: u32,
    pub height: u32,
    pub wrap: WrapMode,
    /// Intrinsic roughness σr² of the mixture: the smallest conditional s-variance of any element
    /// (level-0 elements all have exactly σr²; merged ones never less).
    pub(crate) sigma_r2: f64,
    /// `(spacing, error_p50)` per level, for the automatic level choice.
    pub(crate) level_table: Vec<(f32, f32)>,
}

impl<'a> MixtureView<'a> {
    /// A view of a validated, mapped mixture.
    pub fn from_mixture(m: &'a Mixture) -> Result<Self, QueryError> {
        let levels = m
            .level_views()
            .filter(|l| !l.elements.is_empty())
            .map(|l| LevelRef::new(l.info.level, l.info.spacing, l.elements, l.nodes).map(|r| r.with_errors(l.info)))
            .collect::<Result<Vec<_>, _>>()?;
        Self::from_levels(m.metadata(), levels)
    }

    /// A view of in-memory arrays laid out as in a `.pnd` file (e.g. a freshly baked mixture):
    /// `metadata.levels[k].elements`/`nodes` index into `elements` and `nodes`.
    pub fn from_parts(metadata: &Metadata, elements: &'a [Element], nodes: &[Node]) -> Result<Self, QueryError> {
        let mut levels = Vec::new();
        for info in &metadata.levels {
            if info.elements.count == 0 {
                continue;
            }
            let range = |r: pnd_format::IndexRange, len: usize| {
                let first = usize::try_from(r.first).ok()?;
                let end = first.checked_add(usize::try_from(r.count).ok()?)?;
                (end <= len).then_some(first..end)
            };
            let er = range(info.elements, elements.len())
                .ok_or_else(|| QueryError::BadLevel { level: info.level, reason: "element range out of bounds".into() })?;
            let nr = range(info.nodes, nodes.len())
                .ok_or_else(|| QueryError::BadLevel { level: info.level, reason: "node range out of bounds".into() })?;
            levels.push(LevelRef::new(info.level, info.spacing, &elements[er], &nodes[nr])?.with_errors(info));
        }
        Self::from_levels(metadata, levels)
    }

    /// A view of explicitly given levels (finest first) of a `width`×`height` texture.
    pub fn from_level_refs(levels: Vec<LevelRef<'a>>, width: u32, height: u32, wrap: WrapMode) -> Result<Self, QueryError> {
        if width == 0 || height == 0 {
            return Err(QueryError::BadMetadata(format!("texture size {width}x{height}")));
        }
        if levels.is_empty() {
            return Err(QueryError::Empty);
        }
        if levels.windows(2).any(|w| w[1].level <= w[0].level || w[1].spacing < w[0].spacing) {
            return Err(QueryError::BadMetadata("levels are not in increasing order".into()));
        }
        let sigma_r2 = levels.iter().map(|l| l.min_var).fold(f64::INFINITY, f64::min);
        let level_table = levels.iter().map(|l| (l.spacing, l.error_p50)).collect();
        Ok(MixtureView { levels, width, height, wrap, sigma_r2, level_table })
    }

    /// A view that keeps `mixture` alive itself, so it can be stored and shared (`'static`): the
    /// renderer's view of a mixture it mapped for the whole run.
    pub fn shared(mixture: Arc<Mixture>) -> Result<MixtureView<'static>, QueryError> {
        let mut levels = Vec::new();
        for l in mixture.level_views().filter(|l| !l.elements.is_empty()) {
            let first = l.info.elements.first as usize;
            let range = first..first + l.elements.len();
            levels
                .push(LevelRef::shared(l.info.level, l.info.spacing, Arc::clone(&mixture), range, l.nodes)?.with_errors(l.info));
        }
        MixtureView::from_levels(mixture.metadata(), levels)
    }

    fn from_levels(metadata: &Metadata, levels: Vec<LevelRef<'a>>) -> Result<Self, QueryError> {
        Self::from_level_refs(levels, metadata.source.width, metadata.source.height, metadata.wrap)
    }

    /// The intrinsic roughness σr (projected-normal units), as the elements hold it.
    pub fn sigma_r(&self) -> f64 {
        self.sigma_r2.sqrt()
    }

    /// The levels, finest first.
    pub fn levels(&self) -> &[LevelRef<'a>] {
        &self.levels
    }
}
