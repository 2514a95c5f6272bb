//! `pnd-build ndf` and `pnd-build bench` on a small baked map.

use std::path::{Path, PathBuf};

use pnd_build::cli_query::{BenchArgs, NdfArgs, SMode, bench_view, run_bench, run_ndf};
use pnd_build::{BakeParams, LevelSelection, NoProgress, NormalMap, bake};
use pnd_format::{Mixture, WriteOptions, write_mixture};
use pnd_query::{LevelChoice, MixtureView};

/// A 64² map with one constant normal whose projection is s = (0.3, 0.2), baked with σr = 0.02.
fn tilted_pnd(dir: &Path) -> PathBuf {
    let z = (1.0f32 - 0.09 - 0.04).sqrt();
    let map = NormalMap::from_fn(64, 64, |_, _| [0.3, 0.2, z]);
    let params = BakeParams { sigma_r: 0.02, levels: LevelSelection::Count(3), ..BakeParams::default() };
    let b = bake(&map, "tilt.png", 0, &params, &NoProgress).expect("bake");
    let path = dir.join("tilt.pnd");
    write_mixture(&path, &b.metadata, &b.elements, &b.nodes, &WriteOptions::default()).expect("write");
    path
}

fn ndf_args(file: PathBuf, output: PathBuf, level: LevelChoice) -> NdfArgs {
    NdfArgs { file, at: (0.5, 0.5), sigma: 4.0, aniso: None, level, size: 100, range: 0.5, stats: false, output }
}

#[test]
fn ndf_image_peaks_at_the_map_normal_with_s_y_up_and_integrates_to_one() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("d.exr");
    run_ndf(&ndf_args(tilted_pnd(dir.path()), out.clone(), LevelChoice::Auto)).expect("ndf");
    let img = exr::prelude::read_first_flat_layer_from_file(&out).expect("read exr");
    assert_eq!((img.layer_data.size.0, img.layer_data.size.1), (100, 100));
    let data = match &img.layer_data.channel_data.list[0].sample_data {
        exr::prelude::FlatSamples::F32(v) => v.clone(),
        other => panic!("expected f32 samples, got {other:?}"),
    };
    let (best, _) = data.iter().enumerate().fold((0, f32::MIN), |(bi, bv), (i, &v)| if v > bv { (i, v) } else { (bi, bv) });
    let (col, row) = (best % 100, best / 100);
    // s = (−R + 2R(col + 0.5)/N, R − 2R(row + 0.5)/N) = (0.3, 0.2) at col 79.5, row 29.5.
    assert!((79..=80).contains(&col) && (29..=30).contains(&row), "peak at col {col}, row {row}");
    let cell = (1.0f64 / 100.0).powi(2);
    let integral: f64 = data.iter().map(|&v| v as f64 * cell).sum();
    assert!((integral - 1.0).abs() < 0.02, "∫D = {integral}");
}

#[test]
fn ndf_reports_a_missing_level_as_an_error() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("d.exr");
    let err = run_ndf(&ndf_args(tilted_pnd(dir.path()), out.clone(), LevelChoice::Forced(9))).expect_err("level 9");
    assert!(err.contains("no level 9"), "{err}");
    assert!(!out.exists());
}

#[test]
fn bench_counts_work_per_query_at_the_chosen_level() {
    let dir = tempfile::tempdir().expect("tempdir");
    let m = Mixture::open(tilted_pnd(dir.path())).expect("open");
    let view = MixtureView::from_mixture(&m).expect("view");
    let r = bench_view(&view, 8.0, 300, LevelChoice::Auto, SMode::Sampled, 3).expect("bench");
    // Auto rule: the coarsest level with spacing ≤ σ/C = 8/2 texels is level 2 (spacing 4).
    assert_eq!((r.level, r.queries), (2, 300));
    assert!(r.elements_per_query >= 1.0 && r.nodes_per_query >= 1.0 && r.ns_per_query > 0.0, "{r:?}");
    let r0 = bench_view(&view, 8.0, 300, LevelChoice::Forced(0), SMode::Uniform, 3).expect("bench");
    assert_eq!(r0.level, 0);
    let missing = BenchArgs {
        file: dir.path().join("none.pnd"),
        sigma: 1.0,
        queries: 10,
        level: LevelChoice::Auto,
        s_mode: SMode::Sampled,
        seed: 1,
        json: true,
    };
    assert!(run_bench(&missing).is_err());
}
