//! The glint regime: far plates whose pixels cover many texels of a sharp microstructure map,
//! lit by a small sphere light or a point light, where the classic normal-mapped method needs
//! thousands of samples per pixel. For every `gen` kind, texels per pixel and light radius the
//! group renders a long `classic` reference (in two halves, whose difference measures the
//! reference's own noise), `classic` and `pndf` at increasing spp, and reports error against
//! time, the time each method needs to reach `pndf`'s error, image means, and the tail of the
//! per-pixel difference between two seeds (docs/results.md §7).

use std::path::Path;
use std::time::Instant;

use render::film::Film;
use render::filter::PixelFilter;
use render::metrics::{luminance, mean_luminance, rmse};
use render::microstructure::CacheOptions;
use render::scene::Scene;
use render::settings::{GlintSettings, NdfMethod, RenderSettings};
use serde::Serialize;

use crate::config::Config;
use crate::error::BenchError;
use crate::images::{emitter_mask, time_to_rmse};
use crate::queries::kind_name;
use crate::scenes::{self, QuadScene};

/// Seeds of the two halves of a reference, of the timed renders and of the tail's second render.
const REF_SEEDS: [u64; 2] = [2_000_003, 3_000_017];
const SEED: u64 = 11;
const TAIL_SEED: u64 = 29;

/// One far-plate scene of the group.
#[derive(Clone, Debug, PartialEq)]
pub struct GlintCase {
    pub quad: QuadScene,
    /// Radius of the sphere light; 0 is a point light.
    pub light_radius: f32,
}

impl GlintCase {
    pub fn name(&self) -> String {
        format!("{}-{}tpp-r{}", kind_name(self.quad.kind), self.quad.texels_per_pixel, self.light_radius)
    }
}

/// One timed render.
#[derive(Clone, Debug, Serialize)]
pub struct GlintRow {
    pub scene: String,
    pub kind: String,
    pub texels_per_pixel: f32,
    pub light_radius: f32,
    /// `classic` or `pndf`.
    pub method: String,
    pub spp: u32,
    pub seconds: f64,
    /// RMSE against the reference over its mean luminance.
    pub rel_rmse: f64,
    /// Mean luminance over the reference's.
    pub mean_ratio: f64,
}

/// Per scene: the reference, and how fast each method reaches `pndf`'s final error.
#[derive(Clone, Debug, Serialize)]
pub struct GlintSummary {
    pub scene: String,
    pub kind: String,
    pub texels_per_pixel: f32,
    pub light_radius: f32,
    pub ref_spp: u32,
    pub ref_seconds: f64,
    pub ref_mean: f64,
    /// The reference's own relative RMSE (half the RMSE between its two halves, over its mean):
    /// errors below it are not resolved.
    pub ref_noise: f64,
    /// `pndf`'s relative RMSE at its largest spp, and the seconds `pndf` first reaches it.
    pub pndf_error: f64,
    pub pndf_seconds: f64,
    /// Seconds `classic` needs to reach `pndf_error` (log-log interpolation; beyond its largest
    /// spp extrapolated as RMSE ∝ t^(−1/2), marked by `extrapolated`).
    pub classic_seconds: f64,
    pub extrapolated: bool,
    /// `classic_seconds / pndf_seconds`.
    pub speedup: f64,
    /// `pndf`'s image mean over the reference's at its largest spp.
    pub pndf_mean_ratio: f64,
    /// Largest per-pixel luminance difference between two seeds at the tail spp, over the
    /// reference's mean luminance, for `pndf` and `classic`.
    pub pndf_tail: f64,
    pub classic_tail: f64,
}

/// Everything the group measures.
#[derive(Clone, Debug, Default)]
pub struct GlintResults {
    pub rows: Vec<GlintRow>,
    pub summaries: Vec<GlintSummary>,
}

/// The cases of `cfg`: every kind × texels per pixel × light radius.
pub fn cases(cfg: &Config) -> Vec<GlintCase> {
    let mut v = Vec::new();
    for &kind in &cfg.kinds {
        for &tpp in &cfg.glint_texels_per_pixel {
            for &light_radius in &cfg.glint_light_radii {
                let quad = QuadScene {
                    name: format!("{}-{tpp}", kind_name(kind)),
                    kind,
                    map_size: cfg.image_map_size,
                    view_deg: cfg.image_view_deg,
                    texels_per_pixel: tpp,
                    width: cfg.glint_image_size.0,
                    seed: cfg.seed,
                };
                v.push(GlintCase { quad, light_radius });
            }
        }
    }
    v
}

/// Largest per-pixel luminance difference of two films over `scale`.
pub fn tail(a: &Film, b: &Film, scale: f64) -> f64 {
    let d = a.pixels.iter().zip(&b.pixels).map(|(p, q)| (luminance(*p) - luminance(*q)).abs() as f64).fold(0.0, f64::max);
    d / scale.max(1e-12)
}

/// The mean of two films of equal size.
fn average(a: &Film, b: &Film) -> Film {
    let pixels = a.pixels.iter().zip(&b.pixels).map(|(p, q)| 0.5 * (*p + *q)).collect();
    Film { pixels, ..a.clone() }
}

struct Case<'a> {
    scene: Scene,
    opts: &'a CacheOptions,
    base: RenderSettings,
    mask: Vec<bool>,
}

impl Case<'_> {
    fn render(&self, ndf: NdfMethod, spp: u32, seed: u64) -> Result<(Film, f64), BenchError> {
        let s = RenderSettings { spp, seed, glints: GlintSettings { ndf, ..self.base.glints }, ..self.base.clone() };
        let t = Instant::now();
        let (film, _, _) = render::pipeline::render_frame(&self.scene, self.scene.frames.first, &s, self.opts)?;
        let seconds = t.elapsed().as_secs_f64();
        let pixels = film.pixels.iter().zip(&self.mask).map(|(&p, &m)| if m { glam::Vec3::ZERO } else { p }).collect();
        Ok((Film { pixels, ..film }, seconds))
    }
}

/// Seconds at which the curve `points` (time, error; in spp order) reaches `target`: interpolated
/// by [`time_to_rmse`], or beyond its last point extrapolated as error ∝ t^(−1/2) (the Monte
/// Carlo rate of an unbiased estimator). Returns the seconds and whether they were extrapolated.
pub fn time_to_error(points: &[(f64, f64)], target: f64) -> (f64, bool) {
    match time_to_rmse(points, target) {
        Some(t) => (t, false),
        None => {
            let &(t, e) = points.last().unwrap_or(&(f64::NAN, f64::NAN));
            (t * (e / target).powi(2), true)
        }
    }
}

fn write_png(dir: Option<&Path>, name: &str, film: &Film, log: &mut dyn FnMut(&str)) -> Result<(), BenchError> {
    if let Some(dir) = dir {
        std::fs::create_dir_all(dir).map_err(crate::error::io(dir))?;
        let path = dir.join(format!("{name}.png"));
        film.write_png(&path, 0.0)?;
        log(&format!("glints: wrote {}", path.display()));
    }
    Ok(())
}

/// Runs one case.
fn run_case(
    c: &GlintCase,
    r: &Case,
    cfg: &Config,
    log: &mut dyn FnMut(&str),
) -> Result<(Vec<GlintRow>, GlintSummary), BenchError> {
    let name = c.name();
    // Bake (or find) the mixtures before anything is timed.
    r.render(NdfMethod::Pndf, 1, SEED + 1)?;
    let half = (cfg.glint_ref_spp / 2).max(1);
    let (ref_a, ta) = r.render(NdfMethod::Classic, half, REF_SEEDS[0])?;
    let (ref_b, tb) = r.render(NdfMethod::Classic, half, REF_SEEDS[1])?;
    let reference = average(&ref_a, &ref_b);
    let ref_mean = mean_luminance(&reference);
    let ref_noise = 0.5 * rmse(&ref_a, &ref_b) / ref_mean.max(1e-12);
    // The halves' means bound how well the reference itself knows the image mean.
    let half_means = (mean_luminance(&ref_a) / ref_mean.max(1e-12), mean_luminance(&ref_b) / ref_mean.max(1e-12));
    log(&format!(
        "glints: {name}: reference {} spp in {:.1} s, noise {ref_noise:.4}, half means {:.4} and {:.4}",
        2 * half,
        ta + tb,
        half_means.0,
        half_means.1
    ));
    let png_dir = cfg.image_png_dir.as_deref();
    write_png(png_dir, &format!("{name}-reference"), &reference, log)?;
    let mut rows = Vec::new();
    let mut curve = |method: &str,
                     ndf: NdfMethod,
                     spps: &[u32],
                     rows: &mut Vec<GlintRow>|
     -> Result<Vec<(f64, f64, f64, Film)>, BenchError> {
        let mut pts = Vec::new();
        for &spp in spps {
            let (film, seconds) = r.render(ndf, spp, SEED)?;
            let rel = rmse(&film, &reference) / ref_mean.max(1e-12);
            let mean_ratio = mean_luminance(&film) / ref_mean.max(1e-12);
            log(&format!("glints: {name}: {method} {spp} spp: {seconds:.2} s, relative RMSE {rel:.4}, mean {mean_ratio:.4}"));
            rows.push(GlintRow {
                scene: name.clone(),
                kind: kind_name(c.quad.kind),
                texels_per_pixel: c.quad.texels_per_pixel,
                light_radius: c.light_radius,
                method: method.to_string(),
                spp,
                seconds,
                rel_rmse: rel,
                mean_ratio,
            });
            pts.push((seconds, rel, mean_ratio, film));
        }
        Ok(pts)
    };
    let pndf = curve("pndf", NdfMethod::Pndf, &cfg.glint_pndf_spps, &mut rows)?;
    let classic = curve("classic", NdfMethod::Classic, &cfg.glint_classic_spps, &mut rows)?;
    let pndf_pts: Vec<(f64, f64)> = pndf.iter().map(|p| (p.0, p.1)).collect();
    let classic_pts: Vec<(f64, f64)> = classic.iter().map(|p| (p.0, p.1)).collect();
    let last = pndf.last().expect("at least one pndf spp");
    let pndf_error = last.1;
    // The first spp at which pndf is within rounding of its final error: a deterministic pndf
    // (point lights) has the same error at every spp but for the last bits.
    let pndf_seconds = time_to_rmse(&pndf_pts, pndf_error * (1.0 + 1e-4)).unwrap_or(last.0);
    let (classic_seconds, extrapolated) = time_to_error(&classic_pts, pndf_error);
    // Side by side: pndf at its largest spp and the classic render closest to its time.
    write_png(png_dir, &format!("{name}-pndf"), &last.3, log)?;
    if let Some(eq) = classic.iter().min_by(|a, b| (a.0 / last.0).ln().abs().total_cmp(&(b.0 / last.0).ln().abs())) {
        write_png(png_dir, &format!("{name}-classic-equal-time"), &eq.3, log)?;
    }
    let spp = cfg.glint_tail_spp;
    let pair = |ndf| -> Result<f64, BenchError> {
        let (a, _) = r.render(ndf, spp, SEED)?;
        let (b, _) = r.render(ndf, spp, TAIL_SEED)?;
        Ok(tail(&a, &b, ref_mean))
    };
    let (pndf_tail, classic_tail) = (pair(NdfMethod::Pndf)?, pair(NdfMethod::Classic)?);
    let summary = GlintSummary {
        scene: name.clone(),
        kind: kind_name(c.quad.kind),
        texels_per_pixel: c.quad.texels_per_pixel,
        light_radius: c.light_radius,
        ref_spp: 2 * half,
        ref_seconds: ta + tb,
        ref_mean,
        ref_noise,
        pndf_error,
        pndf_seconds,
        classic_seconds,
        extrapolated,
        speedup: classic_seconds / pndf_seconds.max(1e-9),
        pndf_mean_ratio: last.2,
        pndf_tail,
        classic_tail,
    };
    log(&format!(
        "glints: {name}: pndf reaches {pndf_error:.4} in {pndf_seconds:.2} s, classic in {classic_seconds:.2} s{} ({:.1}×)",
        if extrapolated { " (extrapolated)" } else { "" },
        summary.speedup
    ));
    Ok((rows, summary))
}

/// Runs the group: scenes and maps in a temporary directory, mixtures baked into a temporary
/// cache, every case of [`cases`].
pub fn run(cfg: &Config, log: &mut dyn FnMut(&str)) -> Result<GlintResults, BenchError> {
    let dir = tempfile::tempdir().map_err(BenchError::TempDir)?;
    let mut opts = CacheOptions::for_scene(&cfg.scene);
    opts.dir = dir.path().join("cache");
    if let Some(step) = cfg.glint_step {
        opts.step = step;
    }
    let mut out = GlintResults::default();
    let (w, h) = cfg.glint_image_size;
    for c in cases(cfg).into_iter().filter(|c| cfg.glint_scenes.as_ref().is_none_or(|n| n.contains(&c.name()))) {
        let path = scenes::write(&dir.path().join(c.name()), &c.quad)?;
        let scene = render::ase::load(&path)?;
        let mut base = RenderSettings {
            width: w,
            height: h,
            light_radius: Some(c.light_radius),
            direct_only: true,
            filter: PixelFilter::Gaussian { sigma: render::cli::GAUSSIAN_FILTER_SIGMA },
            ..RenderSettings::default()
        };
        if let Some(e) = cfg.glint_max_error {
            base.glints.max_error = e;
        }
        let mask = if c.light_radius > 0.0 { emitter_mask(&scene, w, h, c.light_radius) } else { vec![false; (w * h) as usize] };
        let case = Case { scene, opts: &opts, base, mask };
        let (rows, summary) = run_case(&c, &case, cfg, log)?;
        out.rows.extend(rows);
        out.summaries.push(summary);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_to_error_extrapolates_beyond_the_curve_at_the_monte_carlo_rate() {
        let pts = [(1.0, 0.4), (4.0, 0.2)];
        assert_eq!(time_to_error(&pts, 0.2), (4.0, false));
        // Half the last error needs four times the last time.
        let (t, ex) = time_to_error(&pts, 0.1);
        assert!(ex && (t - 16.0).abs() < 1e-9, "{t}");
    }

    #[test]
    fn tail_is_the_largest_pixel_difference_over_the_scale() {
        let a = Film { width: 2, height: 1, pixels: vec![glam::Vec3::ONE, glam::Vec3::ZERO] };
        let b = Film { width: 2, height: 1, pixels: vec![glam::Vec3::ONE, glam::Vec3::splat(3.0)] };
        assert!((tail(&a, &b, 2.0) - 1.5).abs() < 1e-6);
    }
}
