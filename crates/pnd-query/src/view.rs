//! A borrowed, query-ready view of a mixture: its levels with node boxes refit for the query's
//! exact pruning rule.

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
    #[error("invalid footprint {0}")]
    BadFootprint(String),
    #[error("invalid metadata: {0}")]
    BadMetadata(String),
}

/// One level of a [`MixtureView`]: the element slice (borrowed, e.g. from the memory map) and a
/// copy of the BVH topology whose boxes are recomputed from the elements by the bounds of
/// [`crate::contribution`], so that pruning never drops an element the sampler can pick.
#[derive(Debug)]
pub struct LevelRef<'a> {
    /// Absolute level index.
    pub level: u32,
    /// Element spacing in level-0 texels.
    pub spacing: f32,
    pub(crate) elements: &'a [Element],
    pub(crate) nodes: Vec<Node>,
}

impl<'a> LevelRef<'a> {
    /// Validates the topology (children after their parent, leaf ranges inside the slice, depth at
    /// most [`MAX_DEPTH`], elements well formed) and refits every box bottom-up.
    pub fn new(level: u32, spacing: f32, elements: &'a [Element], nodes: &[Node]) -> Result<Self, QueryError> {
        let bad = |reason: String| QueryError::BadLevel { level, reason };
        if !(spacing.is_finite() && spacing > 0.0) {
            return Err(bad(format!("spacing {spacing} is not positive")));
        }
        if nodes.is_empty() || elements.is_empty() {
            return Err(bad("no elements or no nodes".into()));
        }
        let mut out = nodes.to_vec();
        let mut height = vec![0u32; nodes.len()];
        for i in (0..nodes.len()).rev() {
            let n = nodes[i];
            let (first, count) = (n.first as usize, n.count as usize);
            let mut b = Node { u_min: [f32::MAX; 2], u_max: [f32::MIN; 2], s_min: [f32::MAX; 2], s_max: [f32::MIN; 2], ..n };
            if count > 0 {
                let leaf = first
                    .checked_add(count)
                    .and_then(|end| elements.get(first..end))
                    .ok_or_else(|| bad(format!("leaf node {i} range {first}..+{count} exceeds {} elements", elements.len())))?;
                for (k, e) in leaf.iter().enumerate() {
                    if !e.is_well_formed() || !e.weight().is_finite() {
                        return Err(bad(format!("element {} is not well formed", first + k)));
                    }
                    let (eu, es) = element_extent(e);
                    for a in 0..2 {
                        if !(eu[a].is_finite() && es[a].is_finite()) {
                            return Err(bad(format!("element {} has a non-finite extent", first + k)));
                        }
                        b.u_min[a] = b.u_min[a].min(e.u[a] - eu[a]);
                        b.u_max[a] = b.u_max[a].max(e.u[a] + eu[a]);
                        b.s_min[a] = b.s_min[a].min(e.s[a] - es[a]);
                        b.s_max[a] = b.s_max[a].max(e.s[a] + es[a]);
                    }
                }
                height[i] = 1;
            } else {
                if first <= i || first + 1 >= nodes.len() {
                    return Err(bad(format!("interior node {i} has children {first}, {} out of order or range", first + 1)));
                }
                for c in [first, first + 1] {
                    let cb = out[c];
                    for a in 0..2 {
                        b.u_min[a] = b.u_min[a].min(cb.u_min[a]);
                        b.u_max[a] = b.u_max[a].max(cb.u_max[a]);
                        b.s_min[a] = b.s_min[a].min(cb.s_min[a]);
                        b.s_max[a] = b.s_max[a].max(cb.s_max[a]);
                    }
                }
                height[i] = 1 + height[first].max(height[first + 1]);
                if height[i] as usize > MAX_DEPTH {
                    return Err(bad(format!("BVH deeper than {MAX_DEPTH}")));
                }
            }
            // Widen by a relative 1e-5 so rounding in the element tests never escapes the box.
            for a in 0..2 {
                let du = 1e-5 * (b.u_max[a] - b.u_min[a]).abs() + 1e-7;
                let ds = 1e-5 * (b.s_max[a] - b.s_min[a]).abs() + 1e-7;
                b.u_min[a] -= du;
                b.u_max[a] += du;
                b.s_min[a] -= ds;
                b.s_max[a] += ds;
            }
            out[i] = b;
        }
        Ok(LevelRef { level, spacing, elements, nodes: out })
    }

    /// The level's elements.
    pub fn elements(&self) -> &'a [Element] {
        self.elements
    }

    /// The refit root box.
    pub(crate) fn root(&self) -> &Node {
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
}

impl<'a> MixtureView<'a> {
    /// A view of a validated, mapped mixture.
    pub fn from_mixture(m: &'a Mixture) -> Result<Self, QueryError> {
        let levels = m
            .level_views()
            .filter(|l| !l.elements.is_empty())
            .map(|l| LevelRef::new(l.info.level, l.info.spacing, l.elements, l.nodes))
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
            levels.push(LevelRef::new(info.level, info.spacing, &elements[er], &nodes[nr])?);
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
        Ok(MixtureView { levels, width, height, wrap })
    }

    fn from_levels(metadata: &Metadata, levels: Vec<LevelRef<'a>>) -> Result<Self, QueryError> {
        Self::from_level_refs(levels, metadata.source.width, metadata.source.height, metadata.wrap)
    }

    /// The levels, finest first.
    pub fn levels(&self) -> &[LevelRef<'a>] {
        &self.levels
    }
}
