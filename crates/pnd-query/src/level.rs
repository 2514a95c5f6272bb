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
}

/// Default `QueryOptions::max_error`: the automatic rule reads no level whose measured
/// error (the median over blocks of 4×4 cells, [`pnd_format::LevelInfo::error_p50`]) exceeds
/// this; chosen by measurement (docs/algorithms.md §4.5).
pub const DEFAULT_MAX_ERROR: f32 = 0.1;

/// The automatic choice over `levels` (finest first, each `(spacing, error_p50)`): the coarsest
/// level whose spacing is within [`spacing_limit`], or a finer one while its measured error
/// exceeds `max_error` (the finest when every level does). Returns the index into `levels`.
pub fn choose_level(sigma_min: f32, level_bias: f32, max_error: f32, levels: &[(f32, f32)]) -> usize {
    let limit = spacing_limit(sigma_min, level_bias);
    let mut k = coarsest_within(limit, levels.iter().map(|l| l.0)).unwrap_or(0);
    // A NaN tolerance counts as no tolerance (coarsest by spacing).
    while k > 0 && levels[k].1 > max_error {
        k -= 1;
    }
    k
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
/// every level (0 to 31) with no measured error: the coarsest level a renderer must bake to
/// serve that footprint before it knows the levels' errors.
pub fn level_for_footprint(sigma_min: f32, step: f32, level_bias: f32) -> u32 {
    let limit = spacing_limit(sigma_min, level_bias);
    coarsest_within(limit, (0..32).map(|k| level_spacing(step, k))).unwrap_or(0) as u32
}

/// The absolute level the automatic rule (with errors) reads for that footprint among the levels
/// a bake recorded, stored or not (`LevelInfo` entries with no elements still carry their
/// measured error): what a renderer must store once it knows the errors.
pub fn level_for_footprint_among(sigma_min: f32, level_bias: f32, max_error: f32, levels: &[pnd_format::LevelInfo]) -> u32 {
    let v: Vec<(f32, f32)> = levels.iter().map(|l| (l.spacing, l.error_p50)).collect();
    levels.get(choose_level(sigma_min, level_bias, max_error, &v)).map_or(0, |l| l.level)
}
