//! The footprint P-NDF as one interface, whichever way it is evaluated: by tree walks
//! ([`Query`]) or from the footprint's candidate list ([`FootprintNdf`]). Both are the same
//! distribution over the s-plane (docs/algorithms.md §4.2), checked by the same tests.

use glam::{Vec2, Vec3};

use crate::candidates::FootprintNdf;
use crate::query::Query;

/// The matched eval / pdf / sample triple of a footprint's P-NDF over the projected normals
/// `s`, with its total weight and mean normal.
pub trait FootprintPndf {
    /// `D_P(s)`.
    fn eval(&self, s: Vec2) -> f32;
    /// `D_P(s) / Z`: the exact density of [`FootprintPndf::sample`].
    fn pdf(&self, s: Vec2) -> f32;
    /// `(s, pdf(s))` from three uniforms, or `None` when nothing is in reach or `s` falls outside
    /// the unit disk.
    fn sample(&self, u1: f32, u2: f32, u3: f32) -> Option<(Vec2, f32)>;
    /// `Z = ∫ D_P ds`.
    fn total_weight(&self) -> f32;
    /// The weight-weighted mean normal, lifted to the hemisphere.
    fn mean_normal(&self) -> Vec3;
}

impl FootprintPndf for Query<'_, '_> {
    fn eval(&self, s: Vec2) -> f32 {
        Query::eval(self, s)
    }
    fn pdf(&self, s: Vec2) -> f32 {
        Query::pdf(self, s)
    }
    fn sample(&self, u1: f32, u2: f32, u3: f32) -> Option<(Vec2, f32)> {
        Query::sample(self, u1, u2, u3)
    }
    fn total_weight(&self) -> f32 {
        Query::total_weight(self)
    }
    fn mean_normal(&self) -> Vec3 {
        Query::mean_normal(self)
    }
}

impl FootprintPndf for FootprintNdf {
    fn eval(&self, s: Vec2) -> f32 {
        FootprintNdf::eval(self, s)
    }
    fn pdf(&self, s: Vec2) -> f32 {
        FootprintNdf::pdf(self, s)
    }
    fn sample(&self, u1: f32, u2: f32, u3: f32) -> Option<(Vec2, f32)> {
        FootprintNdf::sample(self, u1, u2, u3)
    }
    fn total_weight(&self) -> f32 {
        FootprintNdf::total_weight(self)
    }
    fn mean_normal(&self) -> Vec3 {
        FootprintNdf::mean_normal(self)
    }
}
