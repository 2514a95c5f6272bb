//! The image group: RMSE against a long reference versus render time for the `classic` and
//! `pndf` specular models on a microstructure scene (the bundled demo), the `pndf`/`smooth` time
//! ratio at equal spp, dropped non-finite samples and fireflies, through the render library
//! (`render::microstructure::render_frame`, mixtures baked into a temporary cache).

use std::path::Path;
use std::time::Instant;

use glam::Vec3;
use render::film::Film;
use render::integrator::RenderSettings;
use render::microstructure::{CacheOptions, NdfMethod};
use serde::Serialize;

/// One render of the image table.
#[derive(Clone, Debug, Serialize)]
pub struct ImageRow {
    pub scene: String,
    pub ndf: String,
    pub spp: u32,
    pub seconds: f64,
    /// Root mean square of the per-channel difference to the reference (linear radiance).
    pub rmse: f64,
    /// Samples whose radiance was NaN or infinite (dropped by the renderer).
    pub nonfinite: u64,
    /// Pixels whose luminance exceeds 10× the median luminance of their 5×5 neighbourhood.
    pub fireflies: u64,
}

fn ndf_name(n: NdfMethod) -> &'static str {
    match n {
        NdfMethod::Pndf => "pndf",
        NdfMethod::Classic => "classic",
        NdfMethod::Smooth => "smooth",
    }
}

fn luminance(c: Vec3) -> f32 {
    0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z
}

/// Pixels brighter than 10× the median luminance of their 5×5 neighbourhood (clipped at the
/// borders), counting only pixels above a floor of 1e-3 of the image mean so black regions do
/// not count noise.
pub fn fireflies(film: &Film) -> u64 {
    let (w, h) = (film.width as i64, film.height as i64);
    let lum: Vec<f32> = film.pixels.iter().map(|&p| luminance(p)).collect();
    let floor = 1e-3 * lum.iter().sum::<f32>() / lum.len().max(1) as f32;
    let mut count = 0;
    let mut win = Vec::with_capacity(25);
    for y in 0..h {
        for x in 0..w {
            win.clear();
            for dy in -2..=2 {
                for dx in -2..=2 {
                    let (xx, yy) = (x + dx, y + dy);
                    if xx >= 0 && yy >= 0 && xx < w && yy < h {
                        win.push(lum[(yy * w + xx) as usize]);
                    }
                }
            }
            win.sort_by(f32::total_cmp);
            let median = win[win.len() / 2];
            let v = lum[(y * w + x) as usize];
            if v > floor && v > 10.0 * median {
                count += 1;
            }
        }
    }
    count
}

/// RMSE of `a` against `b` over every channel of every pixel.
pub fn rmse(a: &Film, b: &Film) -> f64 {
    let sum: f64 = a.pixels.iter().zip(&b.pixels).map(|(p, q)| (*p - *q).length_squared() as f64).sum();
    (sum / (3 * a.pixels.len().max(1)) as f64).sqrt()
}

/// Renders `scene_path` with every spp of `spps` for `classic`, `pndf` and `smooth`, against a
/// `pndf` reference at `ref_spp` (another seed), at `width × height`.
pub fn run(
    scene_path: &Path,
    width: u32,
    height: u32,
    spps: &[u32],
    ref_spp: u32,
    log: &mut dyn FnMut(&str),
) -> Result<Vec<ImageRow>, String> {
    let scene = render::ase::load(scene_path).map_err(|e| e.to_string())?;
    let cache = tempfile::tempdir().map_err(|e| e.to_string())?;
    let mut opts = CacheOptions::for_scene(scene_path);
    opts.dir = cache.path().to_path_buf();
    let settings =
        |ndf: NdfMethod, spp: u32, seed: u64| RenderSettings { width, height, spp, ndf, seed, ..RenderSettings::default() };
    let render = |s: &RenderSettings| -> Result<(Film, render::integrator::RenderStats, f64), String> {
        let t = Instant::now();
        let (film, stats, _) =
            render::microstructure::render_frame(&scene, scene.frames.first, s, &opts).map_err(|e| e.to_string())?;
        Ok((film, stats, t.elapsed().as_secs_f64()))
    };
    let (reference, _, ref_seconds) = render(&settings(NdfMethod::Pndf, ref_spp, 1_000_003))?;
    log(&format!("images: reference ({ref_spp} spp pndf, {width}x{height}) in {ref_seconds:.1} s"));
    let name = scene_path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let mut rows = Vec::new();
    for ndf in [NdfMethod::Classic, NdfMethod::Pndf, NdfMethod::Smooth] {
        for &spp in spps {
            let (film, stats, seconds) = render(&settings(ndf, spp, 7))?;
            rows.push(ImageRow {
                scene: name.clone(),
                ndf: ndf_name(ndf).to_string(),
                spp,
                seconds,
                rmse: rmse(&film, &reference),
                nonfinite: stats.nonfinite_samples,
                fireflies: fireflies(&film),
            });
            log(&format!("images: {} {spp} spp: {seconds:.2} s", ndf_name(ndf)));
        }
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_lone_bright_pixel_is_a_firefly_and_a_bright_block_is_not() {
        let mut f = Film { width: 9, height: 9, pixels: vec![Vec3::splat(0.1); 81] };
        assert_eq!(fireflies(&f), 0);
        f.pixels[40] = Vec3::splat(5.0);
        assert_eq!(fireflies(&f), 1);
        for y in 0..9 {
            for x in 0..5 {
                f.pixels[y * 9 + x] = Vec3::splat(5.0);
            }
        }
        assert_eq!(fireflies(&f), 0);
        let g = Film { width: 9, height: 9, pixels: vec![Vec3::splat(0.3); 81] };
        assert!((rmse(&f, &f)).abs() < 1e-12 && rmse(&g, &Film { pixels: vec![Vec3::splat(0.1); 81], ..g.clone() }) > 0.19);
    }
}
