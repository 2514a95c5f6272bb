//! Microstructure materials: glinty specular surfaces described by a normal map and rendered
//! from its baked position-normal mixture (Yan et al. 2016), with the classic normal-mapped and
//! smooth methods beside it (docs/glints.md).
//!
//! Convention: a material whose `*MAP_BUMP` bitmap has a file stem ending in `micro`
//! (case-insensitive, e.g. `scratches_micro.png`) is a microstructure material; its bump bitmap is
//! read as a tangent-space normal map (red = +u, green = +v up the image, OpenGL), not as a height
//! map. Its mixture is `<stem>.pnd` beside the texture when that file's `source.hash` is the
//! xxh3-64 of the texture's bytes; otherwise one is found or baked in the cache directory
//! ([`pnd_bake::cache`]), holding only the levels the scene's footprints need
//! ([`estimate_footprints`], [`pnd_query::level_for_footprint`]).
//!
//! Texture space: ASE coordinates pass through the map's [`crate::scene::UvTransform`] to `t`, and the mixture's
//! coordinates are `u = (t.x, 1 − t.y)` (its rows run down the image while ASE's v runs up). The
//! shading frame's x axis is the surface tangent along +t.x and its y axis the tangent along +t.y,
//! so that the mixture's `s = (n.x, n.y)` (green = up = +t.y) is `(h.x, h.y)` in that frame.
//!
//! Modules: [`material`] (the material at a hit: frame, footprint, BSDF), [`pixel_cache`] (the
//! candidate list a pixel's camera samples share), [`mod@prepare`] (maps, footprints, mixtures).

pub mod material;
pub mod pixel_cache;
pub mod prepare;

pub use material::{MAX_ANISOTROPY, Microstructure, TextureFrame, is_microstructure_map, texture_frame};
pub use pixel_cache::{IndirectKey, IndirectNdfCache, NdfCaches, PIXEL_REUSE_TOLERANCE, PixelNdfCache};
pub use pnd_bake::cache::{CacheOptions, DEFAULT_STEP, MixtureSource};
pub use prepare::{MicroError, Prepared, estimate_footprints, prepare};

pub use crate::settings::{NdfMethod, ShadingNormal};
