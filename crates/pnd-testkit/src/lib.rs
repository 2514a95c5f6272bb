//! The test kit of the pnd crates, used only as a dev-dependency: one implementation of each
//! statistical tool the tests share, so that every test measures the same thing.
//!
//! - [`chi2`]: Pearson's chi-square goodness-of-fit test with a documented pooling rule and the
//!   Šidák correction, and the binned tests of a 2D sampler over the s-plane
//!   ([`chi2::plane_p_value`]) and of a direction sampler over the sphere
//!   ([`chi2::sphere_p_value`]).
//! - [`Uniforms`]: deterministic streams of uniform numbers.
//! - [`quadrature`]: midpoint rules over squares.
//! - [`stats`]: sample mean and standard error.
//! - [`mixtures`]: small hand-built mixtures (a lattice of curved elements over an analytic normal
//!   field, with a median-split BVH) as the arrays of a `.pnd` file.
//!
//! ```
//! use pnd_testkit::{Uniforms, chi2};
//! // 100 000 uniform points on [0, 1)² against the uniform density: no reason to reject.
//! let mut u = Uniforms::new(1);
//! let p = chi2::plane_p_value(&mut u, [0.5, 0.5], 0.5, 20, 100_000, |u| Some(glam::Vec2::new(u[0], u[1])), |_| 1.0);
//! assert!(p > chi2::sidak(0.01, 1));
//! ```

pub mod chi2;
pub mod mixtures;
pub mod quadrature;
pub mod stats;
mod stream;

pub use stream::Uniforms;
