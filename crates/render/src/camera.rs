//! Pinhole camera following the 3ds Max convention: the camera looks along its local −z with
//! local +y up and +x to the right of the image; `fov_x` is the horizontal field of view.

use glam::{Mat3, Vec2, Vec3};

use crate::geometry::{Differentials, Ray};
use crate::scene;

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

    /// The default camera when a scene has none: 45° horizontal field of view, looking along
    /// world −y from in front of the scene bounds (3ds Max's "Front" view, z up), at a distance
    /// that frames the bounding sphere.
    pub fn default_for_bounds(lo: Vec3, hi: Vec3, width: u32, height: u32) -> Self {
        let centre = 0.5 * (lo + hi);
        let radius = (0.5 * (hi - lo).length()).max(1e-3);
        let fov = std::f32::consts::FRAC_PI_4;
        let aspect = height as f32 / width.max(1) as f32;
        let half = (0.5 * fov).tan() * aspect.min(1.0);
        let dist = radius / half.atan().sin();
        // Right = +x, up = +z, backward = −y (so the view direction is +y into the scene).
        let orientation = Mat3::from_cols(Vec3::X, Vec3::Z, -Vec3::Y);
        Self::new(centre - Vec3::Y * dist, orientation, fov, width, height)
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
        Ray {
            origin: self.position,
            direction: self.direction(film),
            differentials: Some(Differentials {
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
    fn projection_inverts_ray_generation() {
        let cam = PinholeCamera::new(Vec3::new(1.0, 2.0, 3.0), Mat3::from_rotation_y(0.4), 1.0, 64, 48);
        let film = Vec2::new(10.5, 37.25);
        let r = cam.generate_ray(film);
        let back = cam.project(r.at(5.0)).unwrap();
        assert!((back - film).length() < 1e-3, "{back}");
    }
}
