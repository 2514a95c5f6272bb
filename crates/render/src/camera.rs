//! Pinhole camera following the 3ds Max convention: the camera looks along its local −z with
//! local +y up and +x to the right of the image; `fov_x` is the horizontal field of view.

use glam::{Mat3, Vec2, Vec3};

use crate::geometry::{Differentials, Ray};
use crate::scene;

/// Horizontal field of view of the automatic camera, degrees (3ds Max's default).
pub const AUTO_FOV_DEG: f32 = 45.0;

/// The automatic camera's candidate views as (azimuth, elevation) in degrees: the camera sits in
/// direction (sin az · cos el, −cos az · cos el, sin el) from the scene's centre (azimuth 0 = 3ds
/// Max's Front view, looking along +y; 90 = the Right view). The first is the default; the others
/// are tried in order for flat models seen nearly edge-on from it.
pub const AUTO_VIEWS: [(f32, f32); 5] = [(45.0, 30.0), (-45.0, 30.0), (135.0, 30.0), (45.0, 65.0), (-135.0, 30.0)];

/// The normal of the best-fitting plane of `points` when they are flat: the principal axis of
/// least spread, when its standard deviation is below 15% of the largest one (principal
/// components by Jacobi rotations of the 3×3 covariance). `None` for a model with volume, or
/// fewer than three points.
pub fn flat_normal(points: impl Iterator<Item = Vec3> + Clone) -> Option<Vec3> {
    let (mut n, mut sum) = (0usize, glam::DVec3::ZERO);
    for p in points.clone().filter(|p| p.is_finite()) {
        n += 1;
        sum += p.as_dvec3();
    }
    if n < 3 {
        return None;
    }
    let mean = sum / n as f64;
    let mut c = [[0.0f64; 3]; 3];
    for p in points.filter(|p| p.is_finite()) {
        let d = (p.as_dvec3() - mean).to_array();
        for (i, row) in c.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                *v += d[i] * d[j];
            }
        }
    }
    let (values, vectors) = symmetric_eigen3(c);
    let (imin, imax) = (0..3)
        .fold((0, 0), |(lo, hi), i| (if values[i] < values[lo] { i } else { lo }, if values[i] > values[hi] { i } else { hi }));
    if values[imax] <= 0.0 || values[imin].max(0.0).sqrt() >= 0.15 * values[imax].sqrt() {
        return None;
    }
    let v = vectors[imin];
    Some(Vec3::new(v[0] as f32, v[1] as f32, v[2] as f32).normalize_or(Vec3::Z))
}

/// Eigenvalues and unit eigenvectors of a symmetric 3×3 matrix by cyclic Jacobi rotations.
fn symmetric_eigen3(mut a: [[f64; 3]; 3]) -> ([f64; 3], [[f64; 3]; 3]) {
    let mut v = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    for _ in 0..32 {
        let off = a[0][1] * a[0][1] + a[0][2] * a[0][2] + a[1][2] * a[1][2];
        if off <= 1e-24 * (a[0][0] * a[0][0] + a[1][1] * a[1][1] + a[2][2] * a[2][2]).max(1e-300) {
            break;
        }
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            if a[p][q] == 0.0 {
                continue;
            }
            let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
            let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
            let t = if theta == 0.0 { 1.0 } else { t };
            let (c, s) = (1.0 / (t * t + 1.0).sqrt(), t / (t * t + 1.0).sqrt());
            for row in &mut a {
                let (akp, akq) = (row[p], row[q]);
                row[p] = c * akp - s * akq;
                row[q] = s * akp + c * akq;
            }
            let (rp, rq) = (a[p], a[q]);
            for k in 0..3 {
                a[p][k] = c * rp[k] - s * rq[k];
                a[q][k] = s * rp[k] + c * rq[k];
            }
            for row in &mut v {
                let (vp, vq) = (row[p], row[q]);
                row[p] = c * vp - s * vq;
                row[q] = s * vp + c * vq;
            }
        }
    }
    let vectors = [0, 1, 2].map(|i| [v[0][i], v[1][i], v[2][i]]);
    ([a[0][0], a[1][1], a[2][2]], vectors)
}

/// A pinhole camera for an image of `width × height` pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PinholeCamera {
    pub position: Vec3,
    /// Columns: camera right, up and backward (the view direction is −z) in world space.
    pub orientation: Mat3,
    pub width: u32,
    pub height: u32,
    /// tan(fov_x / 2): half the image-plane width at distance 1.
    tan_half_x: f32,
}

impl PinholeCamera {
    pub fn new(position: Vec3, orientation: Mat3, fov_x: f32, width: u32, height: u32) -> Self {
        let fov = if fov_x.is_finite() && fov_x > 1e-4 && fov_x < std::f32::consts::PI - 1e-4 {
            fov_x
        } else {
            std::f32::consts::FRAC_PI_4
        };
        PinholeCamera { position, orientation, width: width.max(1), height: height.max(1), tan_half_x: (0.5 * fov).tan() }
    }

    pub fn from_scene(cam: &scene::Camera, width: u32, height: u32) -> Self {
        // Orthonormalise the columns: exporters write scaled or slightly skewed node transforms.
        let z = cam.orientation.z_axis.normalize_or(Vec3::Z);
        let x = (cam.orientation.x_axis - z * z.dot(cam.orientation.x_axis)).normalize_or(z.any_orthonormal_vector());
        let y = z.cross(x);
        Self::new(cam.position, Mat3::from_cols(x, y, z), cam.fov_x, width, height)
    }

    /// The automatic camera (`--camera auto`, and scenes without a camera): a 45° horizontal
    /// field of view looking at the centre of the bounds `lo..hi` from the three-quarter view
    /// [`AUTO_VIEWS`]\[0\] (azimuth 45° from the Front view, −y, towards the Right view, +x;
    /// elevation 30°), world +z up so the model is upright, at the distance where all eight
    /// corners of the bounds fill at most 90% of the image in each direction. `flat_normal` is
    /// the normal of the model's plane when the model is flat ([`flat_normal`]); then the first
    /// view of [`AUTO_VIEWS`] that sees that plane at 40° or more is taken (else the one that sees
    /// it most nearly face-on, at least 37°), so a flat or thin model is never seen edge-on, and a
    /// flat model lying in the ground plane is seen from 65° above.
    pub fn three_quarter_view(lo: Vec3, hi: Vec3, flat_normal: Option<Vec3>, width: u32, height: u32) -> Self {
        let (lo, hi) = if lo.is_finite() && hi.is_finite() && lo.cmple(hi).all() { (lo, hi) } else { (Vec3::ZERO, Vec3::ZERO) };
        let centre = 0.5 * (lo + hi);
        let offset = |(az, el): (f32, f32)| {
            let (az, el) = (az.to_radians(), el.to_radians());
            Vec3::new(az.sin() * el.cos(), -az.cos() * el.cos(), el.sin())
        };
        let back = match flat_normal {
            Some(n) => {
                let min_sin = 40f32.to_radians().sin();
                let seen = |o: Vec3| o.dot(n).abs();
                AUTO_VIEWS.iter().map(|&v| offset(v)).find(|&o| seen(o) >= min_sin).unwrap_or_else(|| {
                    AUTO_VIEWS.iter().map(|&v| offset(v)).max_by(|a, b| seen(*a).total_cmp(&seen(*b))).unwrap_or(Vec3::Y)
                })
            }
            None => offset(AUTO_VIEWS[0]),
        };
        let right = Vec3::Z.cross(back).normalize_or(Vec3::X);
        let up = back.cross(right);
        let fov = AUTO_FOV_DEG.to_radians();
        let tan_x = 0.9 * (0.5 * fov).tan();
        let tan_y = tan_x * height.max(1) as f32 / width.max(1) as f32;
        let extent = (hi - lo).max_element().max(1e-3);
        let mut dist = 0.0f32;
        for k in 0..8 {
            let corner = Vec3::new(
                if k & 1 == 0 { lo.x } else { hi.x },
                if k & 2 == 0 { lo.y } else { hi.y },
                if k & 4 == 0 { lo.z } else { hi.z },
            );
            let rel = corner - centre;
            let (x, y, z) = (rel.dot(right), rel.dot(up), rel.dot(back));
            dist = dist.max(z + x.abs() / tan_x).max(z + y.abs() / tan_y).max(z + 0.05 * extent);
        }
        let dist = dist.max(extent);
        Self::new(centre + back * dist, Mat3::from_cols(right, up, back), fov, width, height)
    }

    /// The direction through film position `film` (pixels, origin top-left, y down).
    fn direction(&self, film: Vec2) -> Vec3 {
        let sx = (2.0 * film.x / self.width as f32 - 1.0) * self.tan_half_x;
        let sy = (1.0 - 2.0 * film.y / self.height as f32) * self.tan_half_x * self.height as f32 / self.width as f32;
        (self.orientation * Vec3::new(sx, sy, -1.0)).normalize()
    }

    /// The camera ray through `film` with differentials for one-pixel offsets in x and y
    /// (pbrt-v4 `PerspectiveCamera::GenerateRayDifferential`).
    pub fn generate_ray(&self, film: Vec2) -> Ray {
        self.generate_ray_with(film, true)
    }

    /// The camera ray through `film`, with its differentials only when `differentials` is set
    /// (its direction is the same either way): rays whose paths meet no material that reads the
    /// footprint need none (the two extra directions, and their updates at every hit and bounce,
    /// were 15% of the time of a diffuse scene).
    #[inline]
    pub fn generate_ray_with(&self, film: Vec2, differentials: bool) -> Ray {
        Ray {
            origin: self.position,
            direction: self.direction(film),
            differentials: differentials.then(|| Differentials {
                rx_origin: self.position,
                rx_direction: self.direction(film + Vec2::X),
                ry_origin: self.position,
                ry_direction: self.direction(film + Vec2::Y),
            }),
        }
    }

    /// The film position (pixels) where world point `p` projects, if it is in front.
    pub fn project(&self, p: Vec3) -> Option<Vec2> {
        let local = self.orientation.transpose() * (p - self.position);
        if local.z >= 0.0 {
            return None;
        }
        let sx = local.x / -local.z / self.tan_half_x;
        let sy = local.y / -local.z / (self.tan_half_x * self.height as f32 / self.width as f32);
        Some(Vec2::new((sx + 1.0) * 0.5 * self.width as f32, (1.0 - sy) * 0.5 * self.height as f32))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flat_points_give_their_plane_normal_and_a_box_gives_none() {
        let tilted = (0..100).map(|i| {
            let (x, y) = ((i % 10) as f32, (i / 10) as f32);
            Vec3::new(x, y, 0.3 * x + 0.01 * ((i * 7) % 3) as f32)
        });
        let n = flat_normal(tilted).expect("flat");
        assert!(n.dot(Vec3::new(-0.3, 0.0, 1.0).normalize()).abs() > 0.999, "{n}");
        let cube = (0..8).map(|k| Vec3::new((k & 1) as f32, ((k >> 1) & 1) as f32, ((k >> 2) & 1) as f32));
        assert_eq!(flat_normal(cube), None);
    }

    #[test]
    fn three_quarter_view_sees_every_corner_and_never_a_plane_edge_on() {
        let (lo, hi) = (Vec3::new(-1.0, -2.0, 0.0), Vec3::new(3.0, 2.0, 1.0));
        let cam = PinholeCamera::three_quarter_view(lo, hi, None, 64, 48);
        for k in 0..8 {
            let c = Vec3::new(
                if k & 1 == 0 { lo.x } else { hi.x },
                if k & 2 == 0 { lo.y } else { hi.y },
                if k & 4 == 0 { lo.z } else { hi.z },
            );
            let f = cam.project(c).expect("in front");
            assert!(f.x >= 0.0 && f.x <= 64.0 && f.y >= 0.0 && f.y <= 48.0, "corner {c} at {f}");
        }
        assert!(cam.orientation.y_axis.z > 0.8, "upright: {}", cam.orientation.y_axis);
        // A plane containing the default view direction is seen from another candidate view.
        let default_back = cam.orientation.z_axis;
        let n = default_back.cross(Vec3::Z).normalize();
        let cam = PinholeCamera::three_quarter_view(lo, hi, Some(n), 64, 48);
        assert!(cam.orientation.z_axis.dot(n).abs() >= 20f32.to_radians().sin() - 1e-6);
    }

    #[test]
    fn projection_inverts_ray_generation() {
        let cam = PinholeCamera::new(Vec3::new(1.0, 2.0, 3.0), Mat3::from_rotation_y(0.4), 1.0, 64, 48);
        let film = Vec2::new(10.5, 37.25);
        let r = cam.generate_ray(film);
        let back = cam.project(r.at(5.0)).unwrap();
        assert!((back - film).length() < 1e-3, "{back}");
    }
}
