//! `render`: path-traced images of ASE scenes, with glinty microstructure materials evaluated
//! from baked position-normal mixtures.

pub mod ase;
pub mod bsdf;
pub mod bvh;
pub mod camera;
pub mod film;
pub mod integrator;
pub mod light;
pub mod ndf;
pub mod sampler;
pub mod scene;
pub mod texture;
