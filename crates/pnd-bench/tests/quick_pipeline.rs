//! The `--tiny` pipeline end to end: every group writes complete CSVs (every cell present once,
//! every number finite, no non-finite sample in any render) and its SVG charts.

use std::collections::BTreeSet;
use std::path::Path;

use pnd_bench::{Config, Group, bakebench, images, queries, run_group};

fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let header: Vec<String> = lines.next().expect("header").split(',').map(str::to_string).collect();
    let rows: Vec<Vec<String>> = lines.map(|l| l.split(',').map(str::to_string).collect()).collect();
    for r in &rows {
        assert_eq!(r.len(), header.len(), "{}: row {r:?}", path.display());
    }
    (header, rows)
}

fn col(header: &[String], name: &str) -> usize {
    header.iter().position(|h| h == name).unwrap_or_else(|| panic!("no column {name} in {header:?}"))
}

fn assert_finite(header: &[String], rows: &[Vec<String>], names: &[&str]) {
    for n in names {
        let c = col(header, n);
        for r in rows {
            let v: f64 = r[c].parse().unwrap_or_else(|_| panic!("{n} = {:?} is not a number", r[c]));
            assert!(v.is_finite() && v >= 0.0, "{n} = {v} in {r:?}");
        }
    }
}

fn assert_svg(path: &Path, must_contain: &[&str]) {
    let s = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert!(s.starts_with("<svg") && s.trim_end().ends_with("</svg>"), "{} is not a complete SVG", path.display());
    for m in must_contain {
        assert!(s.contains(m), "{} lacks {m:?}", path.display());
    }
}

#[test]
fn tiny_pipeline_writes_complete_csvs_and_charts() {
    let cfg = Config::tiny();
    let dir = tempfile::tempdir().expect("tempdir");
    let exe = Path::new(env!("CARGO_BIN_EXE_pnd-bench"));
    for g in [Group::Queries, Group::Bake, Group::Stability, Group::Images] {
        let table = run_group(g, &cfg, dir.path(), exe, &mut |_| {}).unwrap_or_else(|e| panic!("{g:?}: {e}"));
        assert!(table.lines().count() > 1, "{g:?} printed no rows");
    }

    // Queries: every kind × σr × footprint × method exactly once (the single-lobe method
    // included), numbers finite.
    let (h, rows) = read_csv(&dir.path().join("queries.csv"));
    let methods: Vec<&str> = queries::methods().iter().map(|m| m.name()).collect();
    assert!(methods.contains(&queries::SINGLE_LOBE), "{methods:?}");
    let mut want = BTreeSet::new();
    for k in &cfg.kinds {
        for sr in queries::QUERY_SIGMA_RS {
            for f in &cfg.footprints {
                for m in &methods {
                    want.insert((queries::kind_name(*k), sr.to_string(), f.to_string(), m.to_string()));
                }
            }
        }
    }
    let got: Vec<_> = rows
        .iter()
        .map(|r| {
            let c = |n: &str| r[col(&h, n)].clone();
            (c("kind"), c("sigma_r"), c("footprint_texels"), c("method"))
        })
        .collect();
    assert_eq!(got.len(), want.len(), "duplicate or missing query cells");
    assert_eq!(got.into_iter().collect::<BTreeSet<_>>(), want);
    assert_finite(&h, &rows, &["sigma_r", "level", "ns_per_query", "elements_per_query", "nodes_per_query", "rel_l1"]);
    let mut legend = methods.clone();
    legend.extend(["σr 0.02", "σr 0.005"]);
    assert_svg(&dir.path().join("queries_error_vs_time.svg"), &legend);
    assert_svg(&dir.path().join("queries_elements.svg"), &legend);

    // Bake: every size × variant, positive sizes.
    let (h, rows) = read_csv(&dir.path().join("bake.csv"));
    assert_eq!(rows.len(), cfg.bake_sizes.len() * bakebench::VARIANTS.len());
    for s in &cfg.bake_sizes {
        for v in bakebench::VARIANTS {
            assert!(
                rows.iter().any(|r| r[col(&h, "size")] == s.to_string() && r[col(&h, "variant")] == v.name),
                "{s} {}",
                v.name
            );
        }
    }
    assert_finite(&h, &rows, &["seconds", "peak_mib", "file_mib", "elements"]);
    assert_svg(&dir.path().join("bake.svg"), &["all levels + zstd (--compress)"]);

    // Stability: every kind × case × method, and no non-finite value anywhere.
    let (h, rows) = read_csv(&dir.path().join("stability.csv"));
    assert_eq!(rows.len(), cfg.kinds.len() * (cfg.subtexel.len() + cfg.grazing.len()) * 2);
    assert_finite(&h, &rows, &["rel_l1", "elements_per_query", "checked"]);
    for r in &rows {
        assert_eq!(r[col(&h, "nonfinite")], "0", "{r:?}");
    }
    assert_svg(&dir.path().join("stability.svg"), &["grazing"]);

    // Images: every scene × ndf × spp exactly once, finite numbers, no dropped non-finite sample.
    let (h, rows) = read_csv(&dir.path().join("images.csv"));
    let scene_names: Vec<String> =
        std::iter::once("demo".to_string()).chain(images::quad_scenes(&cfg).into_iter().map(|q| q.name)).collect();
    assert_eq!(scene_names.len(), 1 + cfg.kinds.len());
    let mut want = BTreeSet::new();
    for sc in &scene_names {
        for m in images::MODELS {
            for spp in &cfg.image_spps {
                want.insert((sc.clone(), m.name.to_string(), spp.to_string()));
            }
        }
    }
    let got: Vec<_> =
        rows.iter().map(|r| (r[col(&h, "scene")].clone(), r[col(&h, "ndf")].clone(), r[col(&h, "spp")].clone())).collect();
    assert_eq!(got.len(), want.len(), "duplicate or missing image cells");
    assert_eq!(got.into_iter().collect::<BTreeSet<_>>(), want);
    assert_finite(&h, &rows, &["seconds", "rmse", "fireflies", "seconds_over_smooth", "mean_ratio"]);
    for r in &rows {
        assert_eq!(r[col(&h, "nonfinite")], "0", "{r:?}");
    }

    // Image summary: one row per scene, a classic reference at the configured spp, finite
    // numbers, and a time or "not reached" per model.
    let (h, rows) = read_csv(&dir.path().join("images_summary.csv"));
    let got: Vec<String> = rows.iter().map(|r| r[col(&h, "scene")].clone()).collect();
    assert_eq!(got, scene_names);
    assert_finite(
        &h,
        &rows,
        &["ref_seconds", "ref_mean_luminance", "ref_fireflies", "rmse_threshold", "pndf_over_smooth_min", "pndf_over_smooth_max"],
    );
    for r in &rows {
        assert_eq!(r[col(&h, "ref_ndf")], "classic");
        assert_eq!(r[col(&h, "ref_spp")], cfg.image_ref_spp.to_string());
        for m in images::MODELS {
            let v = &r[col(&h, &format!("{}_seconds_to_threshold", m.name))];
            assert!(v == "not reached" || v.parse::<f64>().is_ok_and(|t| t.is_finite() && t >= 0.0), "{v:?} in {r:?}");
        }
        // The threshold is above the best glinty RMSE, so some glinty model reaches it.
        assert!(
            images::MODELS
                .iter()
                .filter(|m| m.name != "smooth")
                .any(|m| r[col(&h, &format!("{}_seconds_to_threshold", m.name))] != "not reached"),
            "{r:?}"
        );
    }

    // Image stability: every case × method exactly once, no non-finite sample.
    let (h, rows) = read_csv(&dir.path().join("images_stability.csv"));
    let cases = images::stability_cases(&cfg);
    assert_eq!(cases.len(), cfg.image_grazing.len() + 1);
    let mut want = BTreeSet::new();
    for (_, q) in &cases {
        for m in images::STABILITY_METHODS {
            want.insert((q.name.clone(), m.to_string()));
        }
    }
    let got: Vec<_> = rows.iter().map(|r| (r[col(&h, "scene")].clone(), r[col(&h, "method")].clone())).collect();
    assert_eq!(got.len(), want.len(), "duplicate or missing stability image cells");
    assert_eq!(got.into_iter().collect::<BTreeSet<_>>(), want);
    for a in &cfg.image_grazing {
        assert!(rows.iter().any(|r| r[col(&h, "case")] == "grazing" && r[col(&h, "view_deg")] == a.to_string()), "{a}°");
    }
    assert!(
        rows.iter().any(|r| r[col(&h, "case")] == "subtexel" && r[col(&h, "texels_per_pixel")] == cfg.image_subtexel.to_string())
    );
    assert_finite(
        &h,
        &rows,
        &["view_deg", "texels_per_pixel", "spp", "seconds", "rmse", "fireflies", "ref_seconds", "ref_mean_luminance"],
    );
    for r in &rows {
        assert_eq!(r[col(&h, "nonfinite")], "0", "{r:?}");
        assert_eq!(r[col(&h, "ref_spp")], cfg.image_stability_ref_spp.to_string());
    }

    let mut panels: Vec<&str> = scene_names.iter().map(String::as_str).collect();
    panels.extend(images::MODELS.iter().map(|m| m.name));
    assert_svg(&dir.path().join("images.svg"), &panels);
    assert_svg(&dir.path().join("images_stability.svg"), &["grazing", "subtexel", "classic-equal-time", "pndf"]);
}
