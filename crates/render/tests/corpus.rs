//! Every file of the ASE corpus (`shared/corpus/ase` beside the checkout) renders with the
//! command line's defaults (no flag but `-o`; small images and few samples to stay fast) to an
//! image in which its model is visible: the camera sees the model (its centre rays hit it on at
//! least 2% of the image), a fifth or more of those pixels are lit (luminance above 0.002, 7/255
//! in sRGB; textures may be black in places, as the UV test image is), and the image is not one
//! flat colour. Skips when the corpus is not present.

use std::path::{Path, PathBuf};

use clap::Parser;
use render::cli::Cli;
use render::metrics::luminance;
use render::microstructure::CacheOptions;
use render::pipeline::PreparedScene;

const CORPUS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/corpus/ase");

fn ase_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(rd) = std::fs::read_dir(dir) else { return };
    for e in rd.flatten() {
        let p = e.path();
        if p.is_dir() {
            ase_files(&p, out);
        } else if p.extension().is_some_and(|x| x.eq_ignore_ascii_case("ase")) {
            out.push(p);
        }
    }
}

#[test]
fn every_corpus_file_renders_its_model_visibly_with_the_default_flags() {
    let mut files = Vec::new();
    ase_files(Path::new(CORPUS), &mut files);
    if files.is_empty() {
        eprintln!("corpus not present at {CORPUS}; skipping");
        return;
    }
    files.sort();
    let mut failures = Vec::new();
    for f in &files {
        let name = f.strip_prefix(CORPUS).unwrap_or(f).display().to_string();
        let scene = match render::ase::load(f) {
            Ok(s) => s,
            // Refusing a broken file with a clear message is allowed (InvalidUVIndex).
            Err(e) => {
                assert!(name.contains("invalid"), "{name} does not load: {e}");
                continue;
            }
        };
        let cli = Cli::try_parse_from(["render", f.to_str().expect("utf-8 path"), "-o", "unused.png"]).expect("flags");
        let mut settings = cli.render.resolve(&scene).expect("settings");
        (settings.width, settings.height, settings.spp, settings.max_depth) = (48, 36, 2, 3);
        let prepared = PreparedScene::new(&scene, scene.frames.first, &settings, &CacheOptions::for_scene(f)).expect("prepare");
        let fs = prepared.pose(scene.frames.first, &settings);
        let (film, stats) = prepared.render(&fs, &settings, &|_| {});
        assert_eq!(stats.nonfinite_samples, 0, "{name}");
        // Pixels whose centre ray hits the model.
        let mut model = Vec::new();
        for y in 0..film.height {
            for x in 0..film.width {
                let ray = fs.camera.generate_ray(glam::Vec2::new(x as f32 + 0.5, y as f32 + 0.5));
                if fs.accel.intersect(&ray, f32::INFINITY).is_some() {
                    model.push(luminance(film.get(x, y)));
                }
            }
        }
        let lum: Vec<f32> = film.pixels.iter().map(|&p| luminance(p)).collect();
        let range = lum.iter().copied().fold(f32::NEG_INFINITY, f32::max) - lum.iter().copied().fold(f32::INFINITY, f32::min);
        let seen = model.len() as f32 / lum.len() as f32;
        let lit = model.iter().filter(|&&l| l > 0.002).count() as f32 / model.len().max(1) as f32;
        let ok = seen >= 0.02 && lit >= 0.2 && range > 0.02;
        eprintln!(
            "{name}: model on {:.0}% of the image, {:.0}% of it lit, luminance range {range:.3}",
            100.0 * seen,
            100.0 * lit
        );
        if !ok {
            failures.push(name);
        }
    }
    assert!(failures.is_empty(), "models not visible in: {failures:?}");
}
