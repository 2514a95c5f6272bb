//! Footprint P-NDF queries over a baked position-normal mixture (Yan et al. 2016, §5).
//!
//! Principal types:
//! - [`MixtureView`]: a `Sync` view of a mixture's levels, from a mapped
//!   [`pnd_format::Mixture`] ([`MixtureView::from_mixture`]) or in-memory arrays
//!   ([`MixtureView::from_parts`]). It copies the BVH topology with boxes refit for the exact
//!   pruning rule of [`contribution`]; elements stay borrowed.
//! - [`Footprint`]: the pixel's Gaussian footprint in UV space.
//! - [`Query`]: a footprint resolved against a level, with the matched
//!   [`eval`](Query::eval) (D_P(s)), [`pdf`](Query::pdf) (D_P(s)/Z, the density of
//!   [`sample`](Query::sample)) and [`mean_normal`](Query::mean_normal). No allocation per query.
//! - [`FootprintNdf`]: the same P-NDF as a flat list of the footprint's candidate elements, built
//!   by one traversal ([`Query::footprint_ndf`]), for a shading point that evaluates and samples
//!   one footprint several times.
//! - [`FootprintPndf`]: the interface both share (one test suite checks both).
//! - [`level_for_footprint`]: the level rule of the query (`LEVEL_C`), for a renderer that decides
//!   which levels to bake.
//!
//! ```no_run
//! use glam::Vec2;
//! use pnd_query::{Footprint, MixtureView, QueryOptions};
//! let m = pnd_format::Mixture::open("scratches.pnd")?;
//! let view = MixtureView::from_mixture(&m)?;
//! let fp = Footprint::isotropic_texels(Vec2::new(0.3, 0.7), 4.0, view.width, view.height);
//! let q = view.query(&fp, &QueryOptions::default())?;
//! let d = q.eval(Vec2::new(0.05, 0.0));
//! if let Some((s, pdf)) = q.sample(0.1, 0.5, 0.9) {
//!     assert!((q.pdf(s) - pdf).abs() <= 1e-4 * pdf);
//! }
//! # let _ = d;
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod candidates;
pub mod contribution;
mod distribution;
pub mod ellipse;
mod footprint;
mod level;
mod query;
mod view;

pub use candidates::FootprintNdf;
pub use distribution::FootprintPndf;
pub use footprint::Footprint;
pub use level::{
    DEFAULT_MAX_ERROR, LEVEL_C, LOWER_BOUND, LevelChoice, choose_level, coarsest_within, level_for_footprint,
    level_for_footprint_among, spacing_limit,
};
pub use query::{Query, QueryOptions, QueryStats};
pub use view::{LevelRef, MAX_DEPTH, MixtureView, QueryError};

#[cfg(test)]
mod sync_check {
    fn assert_sync<T: Sync + Send>() {}
    #[test]
    fn mixture_view_is_sync_and_send() {
        assert_sync::<crate::MixtureView<'static>>();
        assert_sync::<crate::Query<'static, 'static>>();
    }
}
