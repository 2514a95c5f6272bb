//! Lights: omni lights become spherical area lights; the background is a uniform environment.
//!
//! Intensity definition: an omni light of colour c and intensity I becomes a sphere of radius r
//! emitting uniform radiance L = c·I / (π r²). Seen from distance d ≫ r it subtends π r²/d²
//! steradians, so its irradiance is c·I/d²: the light acts as a point light of intensity c·I
//! (W/sr) and the image does not change with the radius beyond the softness of shadows.

use std::f32::consts::PI;

use glam::Vec3;

use crate::geometry::Frame;

/// A spherical area light emitting `radiance` from its outside.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SphereLight {
    pub center: Vec3,
    pub radius: f32,
    pub radiance: Vec3,
}

/// A light sample as seen from a reference point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LightSample {
    /// Unit direction from the reference point to the light.
    pub wi: Vec3,
    /// Distance to the sampled point (infinite for the environment).
    pub dist: f32,
    pub radiance: Vec3,
    /// Solid-angle density of `wi` (not including the light-selection probability).
    pub pdf: f32,
}

impl SphereLight {
    /// A sphere of radius `radius` replacing an omni light of colour × intensity `power`.
    pub fn from_intensity(center: Vec3, radius: f32, intensity: Vec3) -> Self {
        let r = radius.max(1e-6);
        SphereLight { center, radius: r, radiance: intensity / (PI * r * r) }
    }

    /// The intensity c·I this sphere stands for.
    pub fn intensity(&self) -> Vec3 {
        self.radiance * (PI * self.radius * self.radius)
    }

    /// Samples the cone of directions subtended by the sphere uniformly (pbrt-v4
    /// `Sphere::Sample(ctx, u)` / `SampleUniformCone`): cosθmax = √(1 − r²/d²), density
    /// 1 / (2π (1 − cosθmax)). Points inside the sphere see only its inside, which does not
    /// emit: `None`.
    pub fn sample(&self, p: Vec3, u: [f32; 2]) -> Option<LightSample> {
        let to_c = self.center - p;
        let d2 = to_c.length_squared();
        let r2 = self.radius * self.radius;
        if d2 <= r2 * 1.0001 {
            return None;
        }
        let d = d2.sqrt();
        let sin2_max = r2 / d2;
        let cos_max = (1.0 - sin2_max).max(0.0).sqrt();
        let one_minus = cone_one_minus_cos(sin2_max, cos_max);
        let cos_t = 1.0 - u[0] * one_minus;
        let sin_t = (1.0 - cos_t * cos_t).max(0.0).sqrt();
        let phi = 2.0 * PI * u[1];
        let frame = Frame::from_normal(to_c / d);
        let wi = frame.to_world(Vec3::new(sin_t * phi.cos(), sin_t * phi.sin(), cos_t)).normalize();
        let dist = self.intersect(p, wi).unwrap_or(d - self.radius);
        Some(LightSample { wi, dist, radiance: self.radiance, pdf: 1.0 / (2.0 * PI * one_minus) })
    }

    /// The density [`SphereLight::sample`] gives direction `wi` from `p` (0 outside the cone).
    pub fn pdf(&self, p: Vec3, wi: Vec3) -> f32 {
        let to_c = self.center - p;
        let d2 = to_c.length_squared();
        let r2 = self.radius * self.radius;
        if d2 <= r2 * 1.0001 {
            return 0.0;
        }
        let sin2_max = r2 / d2;
        let cos_max = (1.0 - sin2_max).max(0.0).sqrt();
        if wi.dot(to_c) < cos_max * d2.sqrt() {
            return 0.0;
        }
        1.0 / (2.0 * PI * cone_one_minus_cos(sin2_max, cos_max))
    }

    /// The nearest positive distance along the unit direction `w` from `o` to the sphere's
    /// outside surface (rays from inside find nothing: the inside does not emit).
    pub fn intersect(&self, o: Vec3, w: Vec3) -> Option<f32> {
        let oc = o - self.center;
        let b = oc.dot(w);
        let c = oc.length_squared() - self.radius * self.radius;
        if c <= 0.0 {
            return None;
        }
        // Numerically stable form: the discriminant from the closest-approach distance
        // (pbrt-v4 Sphere::BasicIntersect, Hearn & Baker).
        let closest = oc - b * w;
        let disc = self.radius * self.radius - closest.length_squared();
        if disc < 0.0 || b >= 0.0 {
            return None;
        }
        let t = -b - disc.sqrt();
        (t > 0.0).then_some(t)
    }
}

/// 1 − cosθmax, computed from sin²θmax when the cone is narrow to avoid cancellation.
fn cone_one_minus_cos(sin2_max: f32, cos_max: f32) -> f32 {
    if sin2_max < 1e-3 { 0.5 * sin2_max + 0.125 * sin2_max * sin2_max } else { 1.0 - cos_max }
}

/// All emitters of a frame and the probabilities of choosing each for next-event estimation.
#[derive(Clone, Debug, PartialEq)]
pub struct LightSet {
    pub spheres: Vec<SphereLight>,
    /// Radiance of escaping rays (uniform over all directions).
    pub background: Vec3,
    /// Selection probability of each sphere, then of the environment (last entry).
    select: Vec<f32>,
    cdf: Vec<f32>,
}

impl LightSet {
    /// Selection probabilities proportional to estimated power: 4π·lum(c·I) for a sphere and
    /// π·lum(L_bg)·4π R² for the background seen by a scene of bounding radius `scene_radius`.
    pub fn new(spheres: Vec<SphereLight>, background: Vec3, scene_radius: f32) -> Self {
        let lum = |c: Vec3| c.dot(Vec3::new(0.2126, 0.7152, 0.0722)).max(0.0);
        let mut w: Vec<f32> = spheres.iter().map(|s| 4.0 * PI * lum(s.intensity())).collect();
        let r = scene_radius.max(1e-3);
        w.push(PI * lum(background) * 4.0 * PI * r * r);
        let total: f32 = w.iter().sum();
        let select: Vec<f32> =
            if total > 0.0 && total.is_finite() { w.iter().map(|x| x / total).collect() } else { vec![0.0; w.len()] };
        let mut acc = 0.0;
        let cdf = select
            .iter()
            .map(|p| {
                acc += p;
                acc
            })
            .collect();
        LightSet { spheres, background, select, cdf }
    }

    pub fn has_emitters(&self) -> bool {
        self.select.iter().any(|&p| p > 0.0)
    }

    /// Probability of choosing sphere `i` (or the environment for `i == spheres.len()`).
    pub fn selection_pdf(&self, i: usize) -> f32 {
        self.select.get(i).copied().unwrap_or(0.0)
    }

    /// Chooses an emitter with `u`: `Some(index)` where `spheres.len()` is the environment.
    pub fn choose(&self, u: f32) -> Option<usize> {
        if !self.has_emitters() {
            return None;
        }
        let i = self.cdf.partition_point(|&c| c <= u).min(self.select.len() - 1);
        // Skip zero-probability entries that rounding could land on.
        (0..self.select.len()).map(|k| (i + k) % self.select.len()).find(|&k| self.select[k] > 0.0)
    }

    /// Uniform sphere sampling of the environment: density 1/(4π).
    pub fn sample_environment(&self, u: [f32; 2]) -> LightSample {
        let z = 1.0 - 2.0 * u[0];
        let r = (1.0 - z * z).max(0.0).sqrt();
        let phi = 2.0 * PI * u[1];
        LightSample {
            wi: Vec3::new(r * phi.cos(), r * phi.sin(), z),
            dist: f32::INFINITY,
            radiance: self.background,
            pdf: 1.0 / (4.0 * PI),
        }
    }

    /// The closest sphere light along a ray, with its index and distance.
    pub fn intersect(&self, o: Vec3, w: Vec3, tmax: f32) -> Option<(usize, f32)> {
        let mut best = None;
        let mut tbest = tmax;
        for (i, s) in self.spheres.iter().enumerate() {
            if let Some(t) = s.intersect(o, w)
                && t < tbest
            {
                tbest = t;
                best = Some((i, t));
            }
        }
        best
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cone_sampling_pdf_matches_its_samples_and_stays_in_the_cone() {
        let s = SphereLight::from_intensity(Vec3::new(0.0, 0.0, 5.0), 1.0, Vec3::ONE);
        let p = Vec3::ZERO;
        for i in 0..64 {
            let u = [(i as f32 + 0.5) / 64.0, ((i * 37) % 64) as f32 / 64.0];
            let ls = s.sample(p, u).unwrap();
            assert!((s.pdf(p, ls.wi) - ls.pdf).abs() < 1e-3 * ls.pdf);
            let t = s.intersect(p, ls.wi).expect("sampled direction must hit the sphere");
            assert!((t - ls.dist).abs() < 1e-4);
        }
        assert_eq!(s.pdf(p, Vec3::X), 0.0);
    }

    #[test]
    fn sphere_irradiance_is_independent_of_radius() {
        // E = ∫ L cosθ dω over the cap = L π sin²θmax = c·I / d² exactly for a sphere.
        for r in [0.1f32, 0.5, 2.0] {
            let s = SphereLight::from_intensity(Vec3::new(0.0, 0.0, 10.0), r, Vec3::splat(100.0));
            let sin2 = r * r / 100.0;
            let e = s.radiance.x * PI * sin2;
            assert!((e - 1.0).abs() < 1e-4, "r {r}: {e}");
        }
    }
}
