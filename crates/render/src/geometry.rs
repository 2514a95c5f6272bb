//! Rays, ray differentials, shading frames and the surface interaction a material sees.
//!
//! Conventions follow pbrt-v4 (`ray.h`, `interaction.h`): a [`Ray`] may carry the origins and
//! directions of two auxiliary rays offset by one pixel in x and in y; at a hit they give the
//! surface footprint `dpdx, dpdy` and its texture-space image `duvdx, duvdy`.

use glam::{Vec2, Vec3};

/// Auxiliary rays one pixel away in x and in y (pbrt-v4 `RayDifferential`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Differentials {
    pub rx_origin: Vec3,
    pub rx_direction: Vec3,
    pub ry_origin: Vec3,
    pub ry_direction: Vec3,
}

/// A ray with a unit direction and optional differentials.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    pub origin: Vec3,
    pub direction: Vec3,
    pub differentials: Option<Differentials>,
}

impl Ray {
    pub fn new(origin: Vec3, direction: Vec3) -> Self {
        Ray { origin, direction, differentials: None }
    }

    pub fn at(&self, t: f32) -> Vec3 {
        self.origin + t * self.direction
    }
}

/// An orthonormal frame; `n` is the local z axis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Frame {
    pub t: Vec3,
    pub b: Vec3,
    pub n: Vec3,
}

impl Frame {
    /// A frame around `n` (unit) with an arbitrary tangent (Duff et al. 2017, "Building an
    /// orthonormal basis, revisited").
    pub fn from_normal(n: Vec3) -> Self {
        let (t, b) = n.any_orthonormal_pair();
        Frame { t, b, n }
    }

    /// A frame around `n` (unit) whose tangent is `tangent` made orthogonal to `n`
    /// (Gram–Schmidt); falls back to an arbitrary tangent when `tangent` is parallel to `n`.
    pub fn from_normal_tangent(n: Vec3, tangent: Vec3) -> Self {
        let t = tangent - n * n.dot(tangent);
        let len = t.length();
        if len.is_nan() || len <= 1e-12 || !len.is_finite() {
            return Frame::from_normal(n);
        }
        let t = t / len;
        Frame { t, b: n.cross(t), n }
    }

    pub fn to_local(&self, v: Vec3) -> Vec3 {
        Vec3::new(v.dot(self.t), v.dot(self.b), v.dot(self.n))
    }

    pub fn to_world(&self, v: Vec3) -> Vec3 {
        self.t * v.x + self.b * v.y + self.n * v.z
    }

    /// The same frame seen from the other side (z flipped, still right-handed).
    pub fn flipped(&self) -> Self {
        Frame { t: self.t, b: -self.b, n: -self.n }
    }
}

/// Everything a material needs about a ray hit (pbrt-v4 `SurfaceInteraction`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurfaceInteraction {
    pub p: Vec3,
    /// Unit geometric normal from the triangle winding, turned to the side of the shading normal.
    pub n_geometric: Vec3,
    /// Shading frame: interpolated vertex normal, tangent along ∂p/∂u.
    pub shading: Frame,
    pub uv: Vec2,
    pub dpdu: Vec3,
    pub dpdv: Vec3,
    /// Derivatives of the (unnormalised) interpolated shading normal in u and v.
    pub dndu: Vec3,
    pub dndv: Vec3,
    /// Direction towards the ray's origin (−ray direction).
    pub wo: Vec3,
    /// The ray's origin (the camera, or the previous vertex of the path).
    pub origin: Vec3,
    /// Surface footprint of a one-pixel offset in x and in y, and its texture-space image.
    /// All zero when `has_differentials` is false.
    pub dpdx: Vec3,
    pub dpdy: Vec3,
    pub duvdx: Vec2,
    pub duvdy: Vec2,
    /// Whether the footprint above is known: false when the ray carried no differentials or an
    /// offset ray is parallel to the tangent plane (then the footprint is unbounded).
    pub has_differentials: bool,
    /// Index into `Scene::materials`.
    pub material: u32,
    /// Index of the mesh and triangle that were hit.
    pub mesh: u32,
    pub triangle: u32,
}

/// `a*b - c*d` with one rounding error less (Kahan's algorithm via FMA), as pbrt-v4's
/// `DifferenceOfProducts`.
fn difference_of_products(a: f32, b: f32, c: f32, d: f32) -> f32 {
    let cd = c * d;
    let err = (-c).mul_add(d, cd);
    let dop = a.mul_add(b, -cd);
    dop + err
}

impl SurfaceInteraction {
    /// A hit at the origin of the plane z = 0 seen from +z (normal and `wo` +z, shading frame with
    /// tangent +x), at texture coordinates `uv` with tangents `dpdu`, `dpdv` and one-pixel UV
    /// differentials of 0.01 along u and v; material, mesh and triangle 0. A fixture for the tests
    /// of materials.
    pub fn on_plane(uv: Vec2, dpdu: Vec3, dpdv: Vec3) -> SurfaceInteraction {
        SurfaceInteraction {
            p: Vec3::ZERO,
            n_geometric: Vec3::Z,
            shading: Frame::from_normal_tangent(Vec3::Z, Vec3::X),
            uv,
            dpdu,
            dpdv,
            dndu: Vec3::ZERO,
            dndv: Vec3::ZERO,
            wo: Vec3::Z,
            origin: Vec3::Z,
            dpdx: Vec3::ZERO,
            dpdy: Vec3::ZERO,
            duvdx: Vec2::new(0.01, 0.0),
            duvdy: Vec2::new(0.0, 0.01),
            has_differentials: true,
            material: 0,
            mesh: 0,
            triangle: 0,
        }
    }

    /// Computes `dpdx, dpdy, duvdx, duvdy` from the ray differentials (pbrt-v4
    /// `SurfaceInteraction::ComputeDifferentials`): intersect both offset rays with the tangent
    /// plane at `p`, then solve the 3×2 least-squares system `dp = dpdu du + dpdv dv` through
    /// its normal equations. The footprint is never clamped.
    pub fn compute_differentials(&mut self, ray: &Ray) {
        self.has_differentials = false;
        self.dpdx = Vec3::ZERO;
        self.dpdy = Vec3::ZERO;
        self.duvdx = Vec2::ZERO;
        self.duvdy = Vec2::ZERO;
        let Some(d) = ray.differentials else { return };
        let n = self.n_geometric;
        let plane = n.dot(self.p);
        let tx = (plane - n.dot(d.rx_origin)) / n.dot(d.rx_direction);
        let ty = (plane - n.dot(d.ry_origin)) / n.dot(d.ry_direction);
        if !tx.is_finite() || !ty.is_finite() {
            return;
        }
        let dpdx = d.rx_origin + tx * d.rx_direction - self.p;
        let dpdy = d.ry_origin + ty * d.ry_direction - self.p;
        let ata00 = self.dpdu.dot(self.dpdu);
        let ata01 = self.dpdu.dot(self.dpdv);
        let ata11 = self.dpdv.dot(self.dpdv);
        let inv_det = 1.0 / difference_of_products(ata00, ata11, ata01, ata01);
        let inv_det = if inv_det.is_finite() { inv_det } else { 0.0 };
        let solve = |dp: Vec3| {
            let b0 = self.dpdu.dot(dp);
            let b1 = self.dpdv.dot(dp);
            Vec2::new(
                difference_of_products(ata11, b0, ata01, b1) * inv_det,
                difference_of_products(ata00, b1, ata01, b0) * inv_det,
            )
        };
        let (duvdx, duvdy) = (solve(dpdx), solve(dpdy));
        if !(dpdx.is_finite() && dpdy.is_finite() && duvdx.is_finite() && duvdy.is_finite()) {
            return;
        }
        self.dpdx = dpdx;
        self.dpdy = dpdy;
        self.duvdx = duvdx;
        self.duvdy = duvdy;
        self.has_differentials = true;
    }

    /// Derivatives of the shading normal along the pixel offsets (chain rule through u, v).
    fn dndxy(&self) -> (Vec3, Vec3) {
        (self.dndu * self.duvdx.x + self.dndv * self.duvdx.y, self.dndu * self.duvdy.x + self.dndv * self.duvdy.y)
    }

    /// A ray leaving the surface towards `wi`, its origin pushed off the surface along the
    /// geometric normal on the side of `wi` (see [`offset_origin`]).
    pub fn spawn(&self, wi: Vec3) -> Ray {
        Ray::new(offset_origin(self.p, self.n_geometric, wi), wi)
    }

    /// The differentials of a ray leaving towards `wi` after a bounce (pbrt-v4
    /// `SurfaceInteraction::SpawnRay(rayi, bsdf, wi, flags, eta)`): mirror reflection
    /// differentiates `wi = −wo + 2 (wo·n) n`; refraction differentiates
    /// `wi = −wo/η + (cosθo/η − cosθi) n` with `η` the relative index of refraction across the
    /// surface in the direction of travel (`eta`). `spread` widens the direction
    /// differentials for rough lobes: each gets `spread` times a unit vector perpendicular to
    /// `wi` added (see docs/rendering.md, "Footprints"). Returns `None` without incoming
    /// differentials or footprint.
    pub fn bounce_differentials(&self, ray: &Ray, wi: Vec3, transmission: Option<f32>, spread: f32) -> Option<Differentials> {
        let d = ray.differentials?;
        if !self.has_differentials {
            return None;
        }
        let wo = self.wo;
        let mut n = self.shading.n;
        let (mut dndx, mut dndy) = self.dndxy();
        let dwodx = -d.rx_direction - wo;
        let dwody = -d.ry_direction - wo;
        let (rx, ry) = match transmission {
            None => {
                let dcos_dx = dwodx.dot(n) + wo.dot(dndx);
                let dcos_dy = dwody.dot(n) + wo.dot(dndy);
                let cos = wo.dot(n);
                (wi - dwodx + 2.0 * (cos * dndx + dcos_dx * n), wi - dwody + 2.0 * (cos * dndy + dcos_dy * n))
            }
            Some(eta) => {
                if wo.dot(n) < 0.0 {
                    n = -n;
                    dndx = -dndx;
                    dndy = -dndy;
                }
                let cos_o = wo.dot(n);
                let cos_i = wi.dot(n).abs().max(1e-8);
                let mu = cos_o / eta - cos_i;
                // d cosθi / d cosθo = cosθo / (η² cosθi), from cos²θi = 1 − (1 − cos²θo)/η².
                let dmu = 1.0 / eta - cos_o / (eta * eta * cos_i);
                let dcos_dx = dwodx.dot(n) + wo.dot(dndx);
                let dcos_dy = dwody.dot(n) + wo.dot(dndy);
                (wi - dwodx / eta + mu * dndx + dmu * dcos_dx * n, wi - dwody / eta + mu * dndy + dmu * dcos_dy * n)
            }
        };
        let (e1, e2) = wi.any_orthonormal_pair();
        let out = Differentials {
            rx_origin: self.p + self.dpdx,
            rx_direction: (rx + spread * e1).normalize(),
            ry_origin: self.p + self.dpdy,
            ry_direction: (ry + spread * e2).normalize(),
        };
        let finite = out.rx_direction.is_finite() && out.ry_direction.is_finite();
        finite.then_some(out)
    }
}

/// Pushes a ray origin off the surface along `n` (to the side of `w`) by a distance relative to
/// the magnitude of `p`: f32 intersection points carry an error of a few ulps of their largest
/// coordinate, and 2⁻¹⁶ ≈ 1.5·10⁻⁵ of it (plus an absolute 10⁻⁶) clears that with margin.
pub fn offset_origin(p: Vec3, n: Vec3, w: Vec3) -> Vec3 {
    let eps = 1.5e-5 * p.abs().max_element() + 1e-6;
    let off = n * eps;
    if w.dot(n) < 0.0 { p - off } else { p + off }
}

/// Power heuristic with β = 2 (Veach 1997, eq. 9.13) for `nf` samples of pdf `f` against `ng`
/// of pdf `g`.
pub fn power_heuristic(f: f32, g: f32) -> f32 {
    let (f2, g2) = (f * f, g * g);
    if f2.is_infinite() {
        return 1.0;
    }
    if f2 + g2 > 0.0 { f2 / (f2 + g2) } else { 0.0 }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_round_trips_and_keeps_tangent_direction() {
        let n = Vec3::new(0.3, -0.5, 0.8).normalize();
        let f = Frame::from_normal_tangent(n, Vec3::X);
        let v = Vec3::new(0.2, 0.7, -0.4);
        assert!((f.to_world(f.to_local(v)) - v).length() < 1e-6);
        assert!(f.t.dot(Vec3::X) > 0.0 && f.t.dot(n).abs() < 1e-6);
        assert!((f.t.cross(f.b) - f.n).length() < 1e-6);
    }

    #[test]
    fn differentials_of_a_plane_give_the_pixel_footprint_in_uv() {
        // Plane z = 0 with u = x, v = y; camera rays straight down with origins offset by 0.1.
        let mut si = SurfaceInteraction::on_plane(Vec2::ZERO, Vec3::X, Vec3::Y);
        si.has_differentials = false;
        let ray = Ray {
            origin: Vec3::Z,
            direction: -Vec3::Z,
            differentials: Some(Differentials {
                rx_origin: Vec3::new(0.1, 0.0, 1.0),
                rx_direction: -Vec3::Z,
                ry_origin: Vec3::new(0.0, 0.1, 1.0),
                ry_direction: -Vec3::Z,
            }),
        };
        si.compute_differentials(&ray);
        assert!(si.has_differentials);
        assert!((si.duvdx - Vec2::new(0.1, 0.0)).length() < 1e-6);
        assert!((si.duvdy - Vec2::new(0.0, 0.1)).length() < 1e-6);
        // A mirror bounce of parallel rays off a flat plane keeps them parallel.
        let wi = Vec3::Z;
        let d = si.bounce_differentials(&ray, wi, None, 0.0).unwrap();
        assert!((d.rx_direction - wi).length() < 1e-6);
        assert!((d.rx_origin - Vec3::new(0.1, 0.0, 0.0)).length() < 1e-6);
    }

    #[test]
    fn power_heuristic_weights_sum_to_one() {
        for (f, g) in [(1.0, 2.0), (0.3, 0.0), (5.0, 5.0)] {
            assert!((power_heuristic(f, g) + power_heuristic(g, f) - 1.0).abs() < 1e-6);
        }
    }
}
