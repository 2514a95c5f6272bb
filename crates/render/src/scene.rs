//! The scene the renderer consumes: the plain data of [`ase_scene`] (meshes, materials as parsed,
//! lights, cameras, motion), re-exported under the renderer's names.

pub use ase_scene::scene::*;
