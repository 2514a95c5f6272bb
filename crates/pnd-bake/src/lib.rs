//! Baking normal maps into position-normal mixtures (Yan et al. 2016), the test-map generators,
//! and the renderer's cache of baked mixtures.
//!
//! The pipeline: [`NormalMap::load`] decodes a PNG/EXR into projected normals `s = (n.x, n.y)`;
//! [`bake()`] builds level 0 (one curved element per grid point at step h, module [`element`]),
//! coarser levels by moment matching 2×2 blocks ([`levels`]) and one 4D BVH per level
//! ([`bvh`]), returning a [`Baked`] mixture; [`bake_file`] does load + bake + atomic write.
//! [`generate`] makes the deterministic test maps of `pnd-build gen`; [`cache`] finds, checks
//! and bakes the mixtures a renderer needs. The equations are in
//! `docs/algorithms.md` §1–3, the command line (`pnd-build`, a thin binary over this crate) in
//! `docs/pnd-build.md`.
//!
//! ```
//! use pnd_bake::{BakeParams, LevelSelection, NoProgress, NormalMap, bake};
//! // A 64×64 map tilted along x in its left half.
//! let map = NormalMap::from_fn(64, 64, |col, _row| if col < 32 { [0.1, 0.0, 1.0] } else { [0.0, 0.0, 1.0] });
//! let params = BakeParams { levels: LevelSelection::Range { min: 0, max: 2 }, ..BakeParams::default() };
//! let baked = bake(&map, "tilt.png", 0, &params, &NoProgress)?;
//! assert_eq!(baked.metadata.levels.len(), 3);
//! assert_eq!(baked.metadata.levels[0].elements.count, 64 * 64);
//! let w: f64 = baked.elements[..64 * 64].iter().map(|e| e.weight()).sum();
//! assert!((w - 1.0).abs() < 1e-4);
//! # Ok::<(), pnd_bake::BakeError>(())
//! ```

// Index loops mirror the matrix formulas they implement.
#![allow(clippy::needless_range_loop)]

pub mod bake;
pub mod bvh;
pub mod cache;
pub mod element;
pub mod error;
pub mod generate;
pub mod levels;
pub mod lobes;
pub mod memory;
pub mod normal_map;
pub mod png;

pub use bake::{
    AUTO_MIN_ELEMENTS, BAKE_REVISION, BUILDER_NAME, BakeParams, BakeStats, BakeSummary, Baked, DEFAULT_LOBE_TOLERANCE,
    DEFAULT_MAX_LOBES, LevelSelection, MAX_ELEMENTS, MAX_THREADS, MIN_SIGMA_R, NoProgress, Progress, bake, bake_file,
    bake_memory, level_grids, thread_limit,
};
pub use error::BakeError;
pub use normal_map::{LoadOptions, LoadReport, MAX_SIDE, MIN_SIDE, NormalMap};
pub use pnd_format::{GreenAxis, WrapMode, WriteOptions};
