//! `pnd-build ndf` and `pnd-build bench` on a small baked map, through the binary.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use pnd_bake::{BakeParams, LevelSelection, NoProgress, NormalMap, bake};
use pnd_format::{WriteOptions, write_mixture};

fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_pnd-build")).args(args).output().expect("spawn pnd-build")
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 temp path")
}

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

fn ndf(file: &Path, out: &Path, level: &str) -> Output {
    run(&["ndf", s(file), "--at", "0.5,0.5", "--sigma", "4", "--level", level, "--size", "100", "--range", "0.5", "-o", s(out)])
}

#[test]
fn ndf_image_peaks_at_the_map_normal_with_s_y_up_and_integrates_to_one() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("d.exr");
    let o = ndf(&tilted_pnd(dir.path()), &out, "auto");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let said = String::from_utf8_lossy(&o.stdout);
    assert!(said.contains(&format!("Wrote {}", out.display())), "ndf names the file it wrote: {said}");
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
    let o = ndf(&tilted_pnd(dir.path()), &out, "9");
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.starts_with("error: ") && err.contains("no level 9") && err.contains("tilt.pnd"), "{err}");
    assert!(!out.exists());
}

fn bench(args: &[&str]) -> serde_json::Value {
    let o = run(&[&["bench"], args, &["--json"]].concat());
    assert!(o.status.success(), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).expect("one JSON object")
}

#[test]
fn bench_counts_work_per_query_at_the_chosen_level() {
    let dir = tempfile::tempdir().expect("tempdir");
    let file = tilted_pnd(dir.path());
    let r = bench(&[s(&file), "--sigma", "8", "--queries", "300", "--seed", "3"]);
    // Auto rule: the coarsest level with spacing ≤ σ/C = 8/2 texels is level 2 (spacing 4).
    assert_eq!((r["level"].as_u64(), r["queries"].as_u64()), (Some(2), Some(300)));
    for k in ["elements_per_query", "nodes_per_query", "ns_per_query"] {
        assert!(r[k].as_f64().is_some_and(|v| v >= 1.0 || (k == "ns_per_query" && v > 0.0)), "{k}: {r}");
    }
    let r0 = bench(&[s(&file), "--sigma", "8", "--queries", "300", "--level", "0", "--query-normals", "uniform", "--seed", "3"]);
    assert_eq!(r0["level"].as_u64(), Some(0));
    let missing = run(&["bench", s(&dir.path().join("none.pnd")), "--sigma", "1", "--queries", "10"]);
    assert_eq!(missing.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&missing.stderr).contains("none.pnd"));
    // A bad flag value is refused by the parser (exit status 2), before the file is read.
    assert_eq!(run(&["bench", s(&file), "--sigma", "1", "--queries", "0"]).status.code(), Some(2));
}
