//! `render`: path-traced images of ASE scenes, with glinty microstructure materials evaluated
//! from baked position-normal mixtures.
//!
//! Pipeline ([`pipeline`]): a [`scene::Scene`] (from [`ase_scene`], re-exported as [`ase`]) gets
//! its materials resolved once into a [`material::MaterialTable`] (textures loaded; microstructure
//! materials' mixtures found or baked by [`microstructure::prepare()`]), is posed at a frame into a
//! [`frame::FrameScene`] (meshes, [`bvh::Accel`], [`light::LightSet`], [`camera::PinholeCamera`]),
//! and [`integrator::Integrator`] traces paths, asking each hit's [`material::SurfaceMaterial`]
//! for a [`bsdf::Bsdf`] at the [`geometry::SurfaceInteraction`] (with its ray-differential
//! footprint), whose microfacet lobes use an [`ndf::Ndf`]; the result is a [`film::Film`] written
//! as PNG/EXR. [`settings::RenderSettings`] holds every setting; [`cli`] maps the command line
//! onto it; [`metrics`] measures images.
//!
//! ```
//! use render::{pipeline::render_frame, settings::RenderSettings, testing::cornell_like_scene};
//! let scene = cornell_like_scene();
//! let settings = RenderSettings { width: 8, height: 6, spp: 2, ..Default::default() };
//! let cache = render::microstructure::CacheOptions::for_scene(&scene.source);
//! let (film, stats, _) = render_frame(&scene, 0, &settings, &cache)?;
//! assert_eq!(stats.nonfinite_samples, 0);
//! assert!(film.mean().is_finite());
//! # Ok::<(), render::microstructure::MicroError>(())
//! ```

pub use ase_scene as ase;
pub mod bsdf;
pub mod bvh;
pub mod camera;
pub mod cli;
pub mod farm;
pub mod film;
pub mod filter;
pub mod frame;
pub mod geometry;
pub mod integrator;
pub mod light;
pub mod limits;
pub mod material;
pub mod merge;
pub mod metrics;
pub mod microstructure;
pub mod ndf;
pub mod part;
pub mod pipeline;
pub mod sampler;
pub mod scene;
pub mod settings;
pub mod standard;
pub mod sum;
pub mod testing;
pub mod texture;
pub mod tiles;
