//! `render`: path-traced images of ASE scenes, with glinty microstructure materials evaluated
//! from baked position-normal mixtures.
//!
//! Pipeline: a [`scene::Scene`] (from [`ase_scene`], re-exported as [`ase`]) is posed at a frame into an
//! [`integrator::FrameScene`] (meshes, [`bvh::Accel`], [`light::LightSet`],
//! [`camera::PinholeCamera`]); [`integrator::Integrator`] traces paths, building a
//! [`bsdf::Bsdf`] per hit from the material and the [`geometry::SurfaceInteraction`] (with its
//! ray-differential footprint), whose microfacet lobes use an [`ndf::Ndf`]; the result is a
//! [`film::Film`] written as PNG/EXR.
//!
//! ```
//! use render::{integrator::{RenderSettings, render_frame}, testing::cornell_like_scene};
//! let settings = RenderSettings { width: 8, height: 6, spp: 2, ..Default::default() };
//! let (film, stats) = render_frame(&cornell_like_scene(), 0, &settings);
//! assert_eq!(stats.nonfinite_samples, 0);
//! assert!(film.mean().is_finite());
//! ```

pub use ase_scene as ase;
pub mod bsdf;
pub mod bvh;
pub mod camera;
pub mod cli;
pub mod film;
pub mod geometry;
pub mod integrator;
pub mod light;
pub mod material;
pub mod microstructure;
pub mod ndf;
pub mod sampler;
pub mod scene;
pub mod testing;
pub mod texture;
