//! The limits of a render, checked before any work so that input beyond them gets one clear
//! error instead of a panic, an abort or an out-of-memory kill: the largest image, the sample
//! count, the coordinate range of the geometry, and the memory an image needs (docs/limits.md).
//! The thread limit is [`pnd_bake::thread_limit`], shared with the bakes.

use std::path::PathBuf;

use crate::scene::Scene;

/// Most samples per pixel (`--spp`): 2^24. Sample `i` of `n` is placed in one of ⌈√n⌉² strata of
/// the pixel by `f32` arithmetic, which has no room for finer strata.
pub const MAX_SPP: u32 = 1 << 24;

/// Most pixels of an image (width × height): 2^31, so that pixel indices fit the integrator's
/// 32-bit arithmetic. Images that fit this limit are further checked against the memory
/// available ([`check_image`]).
pub const MAX_PIXELS: u64 = 1 << 31;

/// Largest vertex coordinate magnitude of the geometry. The BVH builder (obvhs) computes box
/// surface areas and costs in `f32`, which overflow for scenes near 1e19 (it then panics), and
/// ray offsets scale with the coordinates; 1e15 leaves a margin of four orders of magnitude.
pub const MAX_COORDINATE: f32 = 1e15;

/// Bytes per pixel a render holds at its peak: the film (12), the tiles gathered before they are
/// copied into it (12) and the 8-bit image encoded from it (3), plus the float image of an EXR
/// output and its encoder's copy (12).
pub fn image_bytes_per_pixel(exr: bool) -> u64 {
    12 + 12 + 3 + if exr { 12 } else { 0 }
}

/// Why a render is refused before it starts.
#[derive(Debug, thiserror::Error)]
pub enum LimitError {
    #[error(
        "--width {width} --height {height}: {pixels} pixels is more than the limit of {MAX_PIXELS} pixels (it would need about {})",
        pnd_bake::memory::format_bytes(*bytes)
    )]
    TooManyPixels { width: u32, height: u32, pixels: u64, bytes: u64 },
    #[error(
        "--width {width} --height {height}: the image needs about {} of memory ({per_pixel} bytes per pixel for the film, its tiles and the encoders); {} is available",
        pnd_bake::memory::format_bytes(*bytes),
        pnd_bake::memory::format_bytes(*available)
    )]
    ImageMemory { width: u32, height: u32, per_pixel: u64, bytes: u64, available: u64 },
    #[error(
        "{}: object {object:?}: vertex {vertex} at ({}, {}, {}) is beyond ±{MAX_COORDINATE:e}, the largest coordinate the renderer supports",
        file.display(), position[0], position[1], position[2]
    )]
    Coordinate { file: PathBuf, object: String, vertex: usize, position: [f32; 3] },
}

/// Checks a `width × height` image (with an EXR output when `exr`) against [`MAX_PIXELS`] and the
/// memory this process can still allocate ([`pnd_bake::memory::available`]).
pub fn check_image(width: u32, height: u32, exr: bool) -> Result<(), LimitError> {
    let pixels = width as u64 * height as u64;
    let per_pixel = image_bytes_per_pixel(exr);
    let bytes = pixels.saturating_mul(per_pixel);
    if pixels > MAX_PIXELS {
        return Err(LimitError::TooManyPixels { width, height, pixels, bytes });
    }
    match pnd_bake::memory::available() {
        Some(available) if bytes > available => Err(LimitError::ImageMemory { width, height, per_pixel, bytes, available }),
        _ => Ok(()),
    }
}

/// At most 60 characters of `name`, for messages (names can be megabytes long).
fn excerpt(name: &str) -> String {
    match name.char_indices().nth(60) {
        Some((i, _)) => format!("{}…", &name[..i]),
        None => name.to_string(),
    }
}

/// Refuses a scene with a vertex coordinate beyond [`MAX_COORDINATE`] (in its stored, frame-0
/// pose; posed frames leave such triangles out with a warning, counted by the BVH's
/// `Accel::left_out`: named in words, as the BVH depends on this module and not the reverse).
pub fn check_scene(scene: &Scene) -> Result<(), LimitError> {
    for mesh in &scene.meshes {
        if let Some((vertex, p)) = mesh.positions.iter().enumerate().find(|(_, p)| !within_limit(**p)) {
            return Err(LimitError::Coordinate {
                file: scene.source.clone(),
                object: excerpt(&mesh.name),
                vertex,
                position: p.to_array(),
            });
        }
    }
    Ok(())
}

/// Whether every coordinate of `p` is finite and at most [`MAX_COORDINATE`] in magnitude.
pub fn within_limit(p: glam::Vec3) -> bool {
    p.is_finite() && p.abs().max_element() <= MAX_COORDINATE
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn h4_images_beyond_the_pixel_limit_are_refused_with_their_memory() {
        let e = check_image(100_000, 100_000, false).unwrap_err();
        let m = e.to_string();
        assert!(m.contains("10000000000 pixels") && m.contains("270.0 GB"), "{m}");
        assert!(check_image(64, 48, true).is_ok());
    }

    #[test]
    fn p1_coordinates_beyond_the_limit_are_found_with_their_object() {
        let mut scene = crate::testing::cornell_like_scene();
        assert!(check_scene(&scene).is_ok());
        scene.meshes[0].positions[2] = glam::Vec3::new(1e19, 0.0, -1e19);
        scene.meshes[0].name = "n".repeat(1000);
        let m = check_scene(&scene).unwrap_err().to_string();
        assert!(m.contains("vertex 2 at (10000000000000000000, 0, -10000000000000000000)") && m.contains("±1e15"), "{m}");
        assert!(m.len() < 300, "the name is cut: {m}");
    }
}
