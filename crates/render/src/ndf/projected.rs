//! The plane of projected normals `s` that the mixture and the normal map are written in, seen
//! from the texture-aligned shading frame: `s = (h.x, ±h.y)`, the y component negated when the
//! frame's y axis runs along the texture's −v (a mirrored UV mapping, `flip_y`).

use glam::{Vec2, Vec3};

/// The projected normal `s` of the local normal `h`.
#[inline]
pub fn s_of_normal(h: Vec3, flip_y: bool) -> Vec2 {
    Vec2::new(h.x, if flip_y { -h.y } else { h.y })
}

/// The unit local normal `(s.x, ±s.y, √(1 − |s|²))` of the projected normal `s` (inverse of
/// [`s_of_normal`] on the upper hemisphere).
#[inline]
pub fn normal_of_s(s: Vec2, flip_y: bool) -> Vec3 {
    Vec3::new(s.x, if flip_y { -s.y } else { s.y }, (1.0 - s.length_squared()).max(0.0).sqrt())
}
