//! The image group: RMSE against a long `classic` reference versus render time for the
//! `classic`, `pndf` and `smooth` specular models, on the bundled demo and on one generated quad
//! per `gen` kind ([`crate::scenes`]), the time each method needs to reach an RMSE threshold, the
//! `pndf`/`smooth` time ratio at equal spp, and image-level stability (grazing views and a
//! sub-texel footprint) with dropped non-finite samples and fireflies, all through the render
//! library (`render::pipeline::render_frame`, mixtures baked into a temporary cache).
//!
//! The reference is `classic` at a high spp with another seed: `classic` averages point-sampled
//! lobes over each pixel's hit points and so converges to the pixel footprint's P-NDF image
//! (docs/glints.md), and it is not the method under test; what remains of `pndf`'s error at high
//! spp is its bias.

use std::path::Path;
use std::time::Instant;

use glam::Vec3;
use render::film::Film;
use render::integrator::RenderStats;
use render::metrics::{fireflies, mean_luminance, rmse};
use render::microstructure::{CacheOptions, DEFAULT_STEP, NdfMethod};
use render::scene::Scene;
use render::settings::{GlintSettings, RenderSettings};
use serde::Serialize;

use crate::config::Config;
use crate::error::BenchError;
use crate::queries::kind_name;
use crate::scenes::{self, QuadScene};

/// Seed of every timed render.
const SEED: u64 = 7;
/// Seed of the references.
const REF_SEED: u64 = 1_000_003;
/// The threshold of the time-to-RMSE table is this factor times the smallest RMSE reached by
/// a glinty model (every model of [`MODELS`] but `smooth`) on the scene.
pub const THRESHOLD_FACTOR: f64 = 1.5;
/// A specular model of the error-versus-time renders: the renderer's NDF method and the level-0
/// step (texels) of the mixtures it bakes (which only the P-NDF reads).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Model {
    /// The CSV name.
    pub name: &'static str,
    pub ndf: NdfMethod,
    pub step: f32,
}

/// The models of the error-versus-time renders: the renderer's defaults for `classic`, `pndf` and
/// `smooth`, and `pndf-h1`, the P-NDF from mixtures baked at step 1 (`render --pnd-step 1`).
pub const MODELS: [Model; 4] = [
    Model { name: "classic", ndf: NdfMethod::Classic, step: DEFAULT_STEP },
    Model { name: "pndf", ndf: NdfMethod::Pndf, step: DEFAULT_STEP },
    Model { name: "pndf-h1", ndf: NdfMethod::Pndf, step: 1.0 },
    Model { name: "smooth", ndf: NdfMethod::Smooth, step: DEFAULT_STEP },
];
/// The methods of the stability cases: `classic` and `pndf` at equal spp, and `classic` at about
/// the time of `pndf`.
pub const STABILITY_METHODS: [&str; 3] = ["classic", "pndf", "classic-equal-time"];

/// One render of the error-versus-time table.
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
    /// `seconds` over the `smooth` render of the same scene at the same spp.
    pub seconds_over_smooth: f64,
    /// Mean luminance over the reference's (below 1: energy lost).
    pub mean_ratio: f64,
}

/// Per scene: the reference and the time each model needs to reach the RMSE threshold.
#[derive(Clone, Debug, Serialize)]
pub struct ImageSummary {
    pub scene: String,
    /// How the scene is set up (no commas).
    pub setup: String,
    pub ref_spp: u32,
    pub ref_seconds: f64,
    /// Mean luminance of the reference (the scale of the RMSE).
    pub ref_mean: f64,
    /// Fireflies of the reference itself: isolated bright pixels a converged glint image has, the
    /// baseline of the per-render counts.
    pub ref_fireflies: u64,
    /// [`THRESHOLD_FACTOR`] × the smallest RMSE of a glinty model.
    pub rmse_threshold: f64,
    /// Seconds to reach the threshold per model of [`MODELS`] (log-log interpolation between the
    /// measured points; `None` = not reached).
    pub seconds_to_threshold: [Option<f64>; 4],
    /// Smallest and largest `pndf`/`smooth` time ratio over the spps.
    pub pndf_over_smooth: (f64, f64),
}

/// One render of an image stability case.
#[derive(Clone, Debug, Serialize)]
pub struct StabilityImageRow {
    pub scene: String,
    /// `grazing` or `subtexel`.
    pub case: String,
    pub view_deg: f32,
    pub texels_per_pixel: f32,
    /// One of [`STABILITY_METHODS`].
    pub method: String,
    pub spp: u32,
    pub seconds: f64,
    pub rmse: f64,
    pub nonfinite: u64,
    pub fireflies: u64,
    /// Mean luminance over the reference's (below 1: energy lost).
    pub mean_ratio: f64,
    pub ref_spp: u32,
    pub ref_seconds: f64,
    /// Mean luminance of the reference (the scale of the RMSE).
    pub ref_mean: f64,
    /// Pixels left out because they see the light directly ([`emitter_mask`]).
    pub emitter_pixels: usize,
}

/// Everything the image group measures.
#[derive(Clone, Debug, Default)]
pub struct ImageResults {
    pub rows: Vec<ImageRow>,
    pub summaries: Vec<ImageSummary>,
    pub stability: Vec<StabilityImageRow>,
}

/// The generated error-versus-time scenes: one quad per kind of `cfg.kinds`.
pub fn quad_scenes(cfg: &Config) -> Vec<QuadScene> {
    cfg.kinds
        .iter()
        .map(|&kind| QuadScene {
            name: kind_name(kind),
            kind,
            map_size: cfg.image_map_size,
            view_deg: cfg.image_view_deg,
            texels_per_pixel: cfg.image_texels_per_pixel,
            width: cfg.image_size.0,
            seed: cfg.seed,
        })
        .collect()
}

/// The stability cases: the `image_stability_kind` quad at each grazing angle (the usual texels
/// per pixel across the view), then at the base view angle with a sub-texel footprint. Returns
/// `(case, scene)`.
pub fn stability_cases(cfg: &Config) -> Vec<(String, QuadScene)> {
    let kind = cfg.image_stability_kind;
    let quad = |name: String, view_deg: f32, texels_per_pixel: f32| QuadScene {
        name,
        kind,
        map_size: cfg.image_map_size,
        view_deg,
        texels_per_pixel,
        width: cfg.image_size.0,
        seed: cfg.seed,
    };
    let mut v: Vec<(String, QuadScene)> = cfg
        .image_grazing
        .iter()
        .map(|&a| ("grazing".to_string(), quad(format!("{}-grazing-{a}", kind_name(kind)), a, cfg.image_texels_per_pixel)))
        .collect();
    let t = cfg.image_subtexel;
    v.push(("subtexel".into(), quad(format!("{}-subtexel-{t}", kind_name(kind)), cfg.image_view_deg, t)));
    v
}

/// A loaded scene with the settings every render of it shares.
struct Renderer<'a> {
    scene: Scene,
    opts: &'a CacheOptions,
    base: RenderSettings,
    /// Pixels that see a light directly (left out of RMSE and firefly counts).
    mask: Vec<bool>,
}

impl<'a> Renderer<'a> {
    fn new(path: &Path, cfg: &Config, cache: &'a CacheOptions, light_radius: Option<f32>) -> Result<Self, BenchError> {
        let scene = render::ase::load(path)?;
        let (width, height) = cfg.image_size;
        let base = RenderSettings { width, height, light_radius, ..RenderSettings::default() };
        let mask =
            light_radius.map_or_else(|| vec![false; (width * height) as usize], |r| emitter_mask(&scene, width, height, r));
        Ok(Renderer { scene, opts: cache, base, mask })
    }

    /// Renders with `ndf` at `spp` and `seed` from mixtures of the default step; returns the film
    /// (pixels of [`emitter_mask`] black), counters and seconds (including the cache lookup of
    /// the mixtures).
    fn render(&self, ndf: NdfMethod, spp: u32, seed: u64) -> Result<(Film, RenderStats, f64), BenchError> {
        self.render_at_step(ndf, self.opts.step, spp, seed)
    }

    /// As [`Renderer::render`] with `model`'s method and mixture step.
    fn render_model(&self, model: &Model, spp: u32, seed: u64) -> Result<(Film, RenderStats, f64), BenchError> {
        self.render_at_step(model.ndf, model.step, spp, seed)
    }

    /// As [`Renderer::render`] from mixtures baked at level-0 step `step` (texels).
    fn render_at_step(&self, ndf: NdfMethod, step: f32, spp: u32, seed: u64) -> Result<(Film, RenderStats, f64), BenchError> {
        let s = RenderSettings { spp, seed, glints: GlintSettings { ndf, ..self.base.glints }, ..self.base.clone() };
        let opts = CacheOptions { step, ..self.opts.clone() };
        let t = Instant::now();
        let (film, stats, _) = render::pipeline::render_frame(&self.scene, self.scene.frames.first, &s, &opts)?;
        let seconds = t.elapsed().as_secs_f64();
        Ok((masked(&film, &self.mask), stats, seconds))
    }

    /// Bakes (or finds) the mixtures of every step of [`MODELS`] before anything is timed: one
    /// untimed 1-spp `pndf` render per step.
    fn warm_up(&self) -> Result<(), BenchError> {
        self.render(NdfMethod::Pndf, 1, REF_SEED + 1)?;
        for m in MODELS.iter().filter(|m| m.ndf == NdfMethod::Pndf && m.step != self.opts.step) {
            self.render_model(m, 1, REF_SEED + 1)?;
        }
        Ok(())
    }
}

/// Pixels whose centre ray passes within the radius `light_radius` of a light's centre plus two
/// pixels at the light's distance: at grazing views the light in the mirror direction is in the
/// frame, and its edge (radiance `I/(π r²)`, the same for every model) would dominate the RMSE.
pub fn emitter_mask(scene: &Scene, width: u32, height: u32, light_radius: f32) -> Vec<bool> {
    let mut mask = vec![false; (width * height) as usize];
    let Some(cam) = scene.cameras.first() else { return mask };
    let camera = render::camera::PinholeCamera::from_scene(cam, width, height);
    let pixel_angle = 2.0 * (0.5 * cam.fov_x).tan() / width.max(1) as f32;
    for y in 0..height {
        for x in 0..width {
            let ray = camera.generate_ray(glam::Vec2::new(x as f32 + 0.5, y as f32 + 0.5));
            mask[(y * width + x) as usize] = scene.lights.iter().any(|l| {
                let to = l.position - ray.origin;
                let along = to.dot(ray.direction);
                along > 0.0 && (to - ray.direction * along).length() < light_radius + 2.0 * pixel_angle * along
            });
        }
    }
    mask
}

/// `film` with the masked pixels set to black.
fn masked(film: &Film, mask: &[bool]) -> Film {
    let pixels = film.pixels.iter().zip(mask).map(|(&p, &m)| if m { Vec3::ZERO } else { p }).collect();
    Film { pixels, ..film.clone() }
}

fn write_png(cfg: &Config, name: &str, film: &Film, log: &mut dyn FnMut(&str)) -> Result<(), BenchError> {
    if let Some(dir) = &cfg.image_png_dir {
        std::fs::create_dir_all(dir).map_err(crate::error::io(dir))?;
        let path = dir.join(format!("{name}.png"));
        film.write_png(&path, 0.0)?;
        log(&format!("images: wrote {}", path.display()));
    }
    Ok(())
}

/// Seconds at which the curve `(seconds, rmse)` (in spp order) first reaches `threshold`:
/// interpolated in log-log between the last point above it and the first at or below it, the
/// first point's time if that is already below, `None` if no point reaches it.
pub fn time_to_rmse(points: &[(f64, f64)], threshold: f64) -> Option<f64> {
    let i = points.iter().position(|&(_, e)| e <= threshold)?;
    if i == 0 {
        return Some(points[0].0);
    }
    let ((t0, e0), (t1, e1)) = (points[i - 1], points[i]);
    let (lt0, lt1, le0, le1) = (t0.max(1e-9).ln(), t1.max(1e-9).ln(), e0.max(1e-12).ln(), e1.max(1e-12).ln());
    if (le0 - le1).abs() < 1e-12 {
        return Some(t1);
    }
    Some((lt0 + (threshold.ln() - le0) * (lt1 - lt0) / (le1 - le0)).exp())
}

/// The error-versus-time renders of one scene and its summary.
fn sweep(
    name: &str,
    setup: String,
    r: &Renderer,
    cfg: &Config,
    log: &mut dyn FnMut(&str),
) -> Result<(Vec<ImageRow>, ImageSummary), BenchError> {
    r.warm_up()?;
    let (reference, _, ref_seconds) = r.render(NdfMethod::Classic, cfg.image_ref_spp, REF_SEED)?;
    log(&format!("images: {name}: reference ({} spp classic) in {ref_seconds:.1} s", cfg.image_ref_spp));
    write_png(cfg, &format!("{name}-reference"), &reference, log)?;
    let mut rows: Vec<ImageRow> = Vec::new();
    for model in &MODELS {
        for &spp in &cfg.image_spps {
            let (film, stats, seconds) = r.render_model(model, spp, SEED)?;
            if model.ndf != NdfMethod::Smooth && cfg.image_spps.last() == Some(&spp) {
                write_png(cfg, &format!("{name}-{}", model.name), &film, log)?;
            }
            rows.push(ImageRow {
                scene: name.to_string(),
                ndf: model.name.to_string(),
                spp,
                seconds,
                rmse: rmse(&film, &reference),
                nonfinite: stats.nonfinite_samples,
                fireflies: fireflies(&film),
                seconds_over_smooth: 0.0,
                mean_ratio: mean_luminance(&film) / mean_luminance(&reference).max(1e-12),
            });
            log(&format!("images: {name}: {} {spp} spp: {seconds:.2} s", model.name));
        }
    }
    let smooth: Vec<(u32, f64)> = rows.iter().filter(|x| x.ndf == "smooth").map(|x| (x.spp, x.seconds)).collect();
    for row in &mut rows {
        let s = smooth.iter().find(|(spp, _)| *spp == row.spp).map_or(f64::NAN, |p| p.1);
        row.seconds_over_smooth = row.seconds / s.max(1e-9);
    }
    let best = rows.iter().filter(|x| x.ndf != "smooth").map(|x| x.rmse).fold(f64::INFINITY, f64::min);
    let rmse_threshold = THRESHOLD_FACTOR * best;
    let seconds_to_threshold = MODELS.map(|m| {
        let pts: Vec<(f64, f64)> = rows.iter().filter(|x| x.ndf == m.name).map(|x| (x.seconds, x.rmse)).collect();
        time_to_rmse(&pts, rmse_threshold)
    });
    let ratios = rows.iter().filter(|x| x.ndf == "pndf").map(|x| x.seconds_over_smooth);
    let pndf_over_smooth = ratios.fold((f64::INFINITY, 0.0f64), |(lo, hi), v| (lo.min(v), hi.max(v)));
    let summary = ImageSummary {
        scene: name.to_string(),
        setup,
        ref_spp: cfg.image_ref_spp,
        ref_seconds,
        ref_mean: mean_luminance(&reference),
        ref_fireflies: fireflies(&reference),
        rmse_threshold,
        seconds_to_threshold,
        pndf_over_smooth,
    };
    Ok((rows, summary))
}

/// One stability case: the reference, then `classic` and `pndf` at `image_stability_spp`, then
/// `classic` at about the time `pndf` took (at most a quarter of the reference's spp).
fn stability_case(
    case: &str,
    q: &QuadScene,
    r: &Renderer,
    cfg: &Config,
    log: &mut dyn FnMut(&str),
) -> Result<Vec<StabilityImageRow>, BenchError> {
    r.warm_up()?;
    let ref_spp = cfg.image_stability_ref_spp;
    let (reference, _, ref_seconds) = r.render(NdfMethod::Classic, ref_spp, REF_SEED)?;
    log(&format!("images: {}: reference ({ref_spp} spp classic) in {ref_seconds:.1} s", q.name));
    write_png(cfg, &format!("{}-reference", q.name), &reference, log)?;
    let spp = cfg.image_stability_spp;
    let classic = r.render(NdfMethod::Classic, spp, SEED)?;
    let pndf = r.render(NdfMethod::Pndf, spp, SEED)?;
    write_png(cfg, &format!("{}-pndf", q.name), &pndf.0, log)?;
    let equal = (spp as f64 * pndf.2 / classic.2.max(1e-6)).round();
    let equal_spp = equal.clamp(spp as f64, (ref_spp / 4).max(spp) as f64) as u32;
    let equal_time = r.render(NdfMethod::Classic, equal_spp, SEED)?;
    let mut rows = Vec::new();
    for (method, spp, (film, stats, seconds)) in
        [(STABILITY_METHODS[0], spp, classic), (STABILITY_METHODS[1], spp, pndf), (STABILITY_METHODS[2], equal_spp, equal_time)]
    {
        log(&format!("images: {}: {method} {spp} spp: {seconds:.2} s", q.name));
        rows.push(StabilityImageRow {
            scene: q.name.clone(),
            case: case.to_string(),
            view_deg: q.view_deg,
            texels_per_pixel: q.texels_per_pixel,
            method: method.to_string(),
            spp,
            seconds,
            rmse: rmse(&film, &reference),
            nonfinite: stats.nonfinite_samples,
            fireflies: fireflies(&film),
            mean_ratio: mean_luminance(&film) / mean_luminance(&reference).max(1e-12),
            ref_spp,
            ref_seconds,
            ref_mean: mean_luminance(&reference),
            emitter_pixels: r.mask.iter().filter(|&&m| m).count(),
        });
    }
    Ok(rows)
}

/// Runs the image group: the demo and every generated quad of [`quad_scenes`] (error versus time
/// for every model of [`MODELS`] at every spp of `cfg.image_spps`), then every case of
/// [`stability_cases`]. Scenes and maps are written to a temporary directory, mixtures are baked
/// into a temporary cache.
pub fn run(cfg: &Config, log: &mut dyn FnMut(&str)) -> Result<ImageResults, BenchError> {
    let dir = tempfile::tempdir().map_err(BenchError::TempDir)?;
    let mut cache = CacheOptions::for_scene(&cfg.scene);
    cache.dir = dir.path().join("cache");
    let mut out = ImageResults::default();
    let demo = Renderer::new(&cfg.scene, cfg, &cache, None)?;
    let demo_name = cfg.scene.file_stem().map_or_else(|| "demo".to_string(), |s| s.to_string_lossy().into_owned());
    let setup = format!("{demo_name}.ase as written (light radius: the renderer's default)");
    let (rows, summary) = sweep(&demo_name, setup, &demo, cfg, log)?;
    out.rows.extend(rows);
    out.summaries.push(summary);
    for q in quad_scenes(cfg) {
        let path = scenes::write(&dir.path().join(&q.name), &q)?;
        let r = Renderer::new(&path, cfg, &cache, Some(q.light_radius()))?;
        let (rows, summary) = sweep(&q.name, q.setup(), &r, cfg, log)?;
        out.rows.extend(rows);
        out.summaries.push(summary);
    }
    for (case, q) in stability_cases(cfg) {
        let path = scenes::write(&dir.path().join(&q.name), &q)?;
        let r = Renderer::new(&path, cfg, &cache, Some(q.light_radius()))?;
        out.stability.extend(stability_case(&case, &q, &r, cfg, log)?);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_to_rmse_interpolates_in_log_log_and_reports_unreached_thresholds() {
        let pts = [(1.0, 0.4), (4.0, 0.2), (16.0, 0.1)];
        // Halfway in log error between 0.2 and 0.1 is halfway in log time between 4 and 16.
        let t = time_to_rmse(&pts, (0.2f64 * 0.1).sqrt()).expect("reached");
        assert!((t - 8.0).abs() < 1e-9, "{t}");
        assert_eq!(time_to_rmse(&pts, 0.5), Some(1.0));
        assert_eq!(time_to_rmse(&pts, 0.05), None);
    }

    #[test]
    fn emitter_mask_covers_the_light_in_view_at_grazing_angles_only() {
        let dir = tempfile::tempdir().expect("tempdir");
        let cfg = Config::tiny();
        let (w, h) = cfg.image_size;
        for (case, q) in stability_cases(&cfg) {
            let path = scenes::write(dir.path(), &q).expect("write scene");
            let scene = render::ase::load(&path).expect("load scene");
            let n = emitter_mask(&scene, w, h, q.light_radius()).iter().filter(|&&m| m).count();
            // At 80° and more the light in the mirror direction is within the vertical field of
            // view (about ±11° at 4:3); at 30° it is far outside.
            if case == "grazing" {
                assert!(n > 0 && n < (w * h / 4) as usize, "{}: {n} pixels", q.name);
            } else {
                assert_eq!(n, 0, "{}", q.name);
            }
        }
    }
}
