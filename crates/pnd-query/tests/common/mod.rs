//! Helpers of the query tests: the test kit's lattice as a query view, and the shared suite that
//! checks any [`FootprintPndf`] (the tree [`pnd_query::Query`] and the candidate list
//! [`pnd_query::FootprintNdf`]) by the same chi-square and normalisation tests.
#![allow(dead_code)]

pub mod brute;

use glam::Vec2;
use pnd_format::WrapMode;
use pnd_query::{FootprintPndf, LevelRef, MixtureView};
pub use pnd_testkit::mixtures::Lattice;
pub use pnd_testkit::quadrature::integrate;
pub use pnd_testkit::{Uniforms, chi2};

/// The one-level view of a lattice of the test kit.
pub fn view(lat: &Lattice, wrap: WrapMode) -> MixtureView<'_> {
    let level = LevelRef::new(0, lat.spacing, &lat.elements, &lat.nodes).expect("valid lattice");
    MixtureView::from_level_refs(vec![level], lat.width, lat.width, wrap).expect("valid view")
}

/// Chi-square p-value of `d`'s sampler against its density `eval / Z` ([`chi2::plane_p_value`]:
/// `cells²` cells over `[−r, r]²` plus one for the rest, `samples` draws).
pub fn sampler_p_value(d: &dyn FootprintPndf, rng: &mut Uniforms, cells: usize, r: f32, samples: usize) -> f64 {
    let z = d.total_weight();
    chi2::plane_p_value(rng, [0.0, 0.0], r, cells, samples, |u| d.sample(u[0], u[1], u[2]).map(|x| x.0), |s| d.eval(s) / z)
}

/// `∫ D_P ds` over `[−r, r]²` by an `n × n` midpoint rule.
pub fn integral(d: &dyn FootprintPndf, r: f32, n: usize) -> f64 {
    integrate([0.0, 0.0], r, n, |s| d.eval(Vec2::from(s)))
}

/// Draws `n` samples of `d` and checks that each reports `pdf` at its own normal to `tol`
/// (relative); returns how many samples were drawn.
pub fn check_sample_reports_its_pdf(d: &dyn FootprintPndf, rng: &mut Uniforms, n: usize, tol: f32) -> usize {
    let mut drawn = 0;
    for _ in 0..n {
        if let Some((s, pdf)) = d.sample(rng.next(), rng.next(), rng.next()) {
            let again = d.pdf(s);
            assert!((pdf - again).abs() <= tol * again, "sample reports {pdf}, pdf at its normal {again}");
            assert!(pdf > 0.0);
            drawn += 1;
        }
    }
    drawn
}
