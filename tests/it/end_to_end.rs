//! End to end across the crates: `pnd-build` bakes a bundled normal map into a `.pnd` beside the
//! texture, and `render` renders the bundled demo scene with it, baking the other map into its cache.

use std::path::Path;

use clap::Parser;
use pnd_bake::{BakeParams, NoProgress, WriteOptions, bake_file};
use pnd_integration::repo_root;

fn copy_demo(into: &Path) {
    for name in ["demo.ase", "scratches_micro.png", "brushed_micro.png"] {
        std::fs::copy(repo_root().join("examples/demo").join(name), into.join(name)).expect("copy demo file");
    }
}

#[test]
fn demo_renders_with_a_mixture_baked_beside_its_texture_and_one_baked_into_the_cache() {
    let dir = tempfile::tempdir().expect("tempdir");
    copy_demo(dir.path());
    let scratches = dir.path().join("scratches_micro.png");
    let beside = dir.path().join("scratches_micro.pnd");
    bake_file(&scratches, &beside, &BakeParams::default(), &WriteOptions::default(), &NoProgress).expect("bake");
    let baked_beside = pnd_format::Mixture::open(&beside).expect("open the baked mixture");
    assert!(baked_beside.is_mapped());

    let out = dir.path().join("demo.png");
    let cache = dir.path().join("cache");
    let scene = dir.path().join("demo.ase");
    let args = [
        "render".as_ref(),
        scene.as_os_str(),
        "-o".as_ref(),
        out.as_os_str(),
        "--width".as_ref(),
        "32".as_ref(),
        "--height".as_ref(),
        "24".as_ref(),
        "--spp".as_ref(),
        "2".as_ref(),
        "--pnd-cache".as_ref(),
        cache.as_os_str(),
    ];
    let cli = render::cli::Cli::try_parse_from(args).expect("arguments parse");
    render::cli::run(cli).expect("render runs");

    let cached: Vec<String> = std::fs::read_dir(&cache)
        .expect("cache exists")
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    assert!(
        cached.iter().any(|n| n.starts_with("brushed_micro-") && n.ends_with(".pnd")),
        "brushed map baked into the cache: {cached:?}"
    );
    assert!(
        !cached.iter().any(|n| n.starts_with("scratches_micro")),
        "the mixture beside the texture is used, not re-baked: {cached:?}"
    );
    for name in &cached {
        pnd_format::Mixture::open(cache.join(name)).expect("cached mixture is valid");
    }

    let img = image::open(&out).expect("output PNG decodes").to_rgb8();
    assert_eq!((img.width(), img.height()), (32, 24));
    let lit = img.pixels().filter(|p| p.0.iter().any(|&c| c > 8)).count();
    assert!(lit > 32 * 24 / 4, "the demo is lit: {lit} of {} pixels above black", 32 * 24);
}
