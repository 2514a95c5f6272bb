//! Which level a footprint reads (docs/algorithms.md §4.5): the rule of the query, exported once
//! so that a renderer deciding which levels to bake ([`level_for_footprint`]) asks exactly the
//! question the query answers.

use pnd_format::level_spacing;

/// Level-selection constant `C`: the automatic rule picks the coarsest level whose element
/// spacing is at most `σ_min · 2^bias / C` (σ_min = the footprint's smaller standard deviation,
/// in level-0 texels). Measured (docs/algorithms.md §4): C = 2 keeps `gen bumps` within 9%
/// relative L1 of brute force at every footprint tested, and keeps the elements evaluated per
/// query within 4× from S = 1 to 64 texels (C = 4 grew 12×, because coarse elements' wide
/// s-boxes defeat the s-pruning and the u-reach grows as C²).
pub const LEVEL_C: f32 = 2.0;
/// Footprint lower bound, as a fraction of the queried level's spacing: every eigenvalue of the
/// footprint covariance is raised to at least `(LOWER_BOUND · spacing)²` texels². With level-0
/// σh ≈ 0.43 h the element windows then sum to one within ≈ 0.1% (Poisson summation: the ripple
/// of a lattice of Gaussians of variance M is ≈ 2 exp(−2π² M / h²) per axis).
pub const LOWER_BOUND: f32 = 0.5;

/// Which level a query reads.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LevelChoice {
    /// The rule of [`LEVEL_C`], shifted by `level_bias` octaves.
    Auto,
    /// This absolute level index.
    Forced(u32),
    /// The level of [`LevelChoice::Auto`], or the coarsest finer level whose
    /// [excess blur](crate::LevelRef::excess_blur) is at most this many σr (level 0, whose blur
    /// is 0, when none is). Trades elements per query for accuracy on maps whose 2×2 blocks hold
    /// normals a single Gaussian cannot (grooves, flakes); docs/algorithms.md §4.5.
    AutoMaxBlur(f32),
}

/// The largest element spacing (level-0 texels) the automatic rule reads for a footprint whose
/// smaller standard deviation is `sigma_min` texels: `σ_min · 2^bias / C` (a non-finite bias
/// counts as 0).
#[inline]
pub fn spacing_limit(sigma_min: f32, level_bias: f32) -> f32 {
    let bias = if level_bias.is_finite() { level_bias } else { 0.0 };
    sigma_min * bias.exp2() / LEVEL_C
}

/// The index of the coarsest of `spacings` (finest first) at most `limit`, if any; the automatic
/// rule reads that level, or the finest when there is none.
#[inline]
pub fn coarsest_within(limit: f32, spacings: impl IntoIterator<Item = f32>) -> Option<usize> {
    spacings.into_iter().enumerate().filter(|&(_, s)| s <= limit).map(|(i, _)| i).last()
}

/// The absolute level the automatic rule reads for a footprint of smaller standard deviation
/// `sigma_min` texels with `level_bias`, on a mixture of level-0 step `step` texels that holds
/// every level (0 to 31): what a renderer bakes to serve that footprint.
pub fn level_for_footprint(sigma_min: f32, step: f32, level_bias: f32) -> u32 {
    let limit = spacing_limit(sigma_min, level_bias);
    coarsest_within(limit, (0..32).map(|k| level_spacing(step, k))).unwrap_or(0) as u32
}
