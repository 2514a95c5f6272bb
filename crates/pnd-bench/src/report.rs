//! CSV files, SVG charts and printed tables of each group.

use std::fmt::Write as _;
use std::path::Path;

use crate::bakebench::{self, BakeRow};
use crate::config::Config;
use crate::error::BenchError;
use crate::glints::{self, GlintResults, GlintRow, GlintSummary};
use crate::images::{self, ImageResults, ImageRow, ImageSummary, StabilityImageRow};
use crate::plot::{Panel, Series, draw};
use crate::queries::{self, QueryRow};
use crate::stability::{self, StabilityRow};

/// A group of measurements.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Group {
    Queries,
    Bake,
    Stability,
    Images,
    Glints,
}

/// A table row that can be written as CSV.
trait Csv {
    const HEADER: &'static str;
    fn fields(&self) -> String;
}

impl Csv for QueryRow {
    const HEADER: &'static str = "kind,sigma_r,footprint_texels,method,level,ns_per_query,elements_per_query,nodes_per_query,rel_l1,timed_queries,error_footprints";
    fn fields(&self) -> String {
        format!(
            "{},{},{},{},{:.3},{:.1},{:.2},{:.2},{:.6},{},{}",
            self.kind,
            self.sigma_r,
            self.footprint,
            self.method,
            self.level,
            self.ns_per_query,
            self.elements_per_query,
            self.nodes_per_query,
            self.rel_l1,
            self.timed_queries,
            self.error_footprints
        )
    }
}

impl Csv for BakeRow {
    const HEADER: &'static str = "size,variant,seconds,peak_mib,file_mib,elements";
    fn fields(&self) -> String {
        format!("{},{},{:.3},{:.1},{:.3},{}", self.size, self.variant, self.seconds, self.peak_mib, self.file_mib, self.elements)
    }
}

impl Csv for StabilityRow {
    const HEADER: &'static str = "kind,test,param,method,rel_l1,elements_per_query,nonfinite,checked";
    fn fields(&self) -> String {
        format!(
            "{},{},{},{},{:.6},{:.2},{},{}",
            self.kind, self.test, self.param, self.method, self.rel_l1, self.elements_per_query, self.nonfinite, self.checked
        )
    }
}

impl Csv for ImageRow {
    const HEADER: &'static str = "scene,ndf,spp,seconds,rmse,nonfinite,fireflies,seconds_over_smooth,mean_ratio";
    fn fields(&self) -> String {
        format!(
            "{},{},{},{:.3},{:.6},{},{},{:.2},{:.4}",
            self.scene,
            self.ndf,
            self.spp,
            self.seconds,
            self.rmse,
            self.nonfinite,
            self.fireflies,
            self.seconds_over_smooth,
            self.mean_ratio
        )
    }
}

/// Seconds to a threshold, or `not reached`.
fn reached(t: Option<f64>) -> String {
    t.map_or_else(|| "not reached".to_string(), |t| format!("{t:.3}"))
}

impl Csv for ImageSummary {
    const HEADER: &'static str = "scene,setup,ref_ndf,ref_spp,ref_seconds,ref_mean_luminance,ref_fireflies,rmse_threshold,\
                                  classic_seconds_to_threshold,pndf_seconds_to_threshold,pndf-h1_seconds_to_threshold,smooth_seconds_to_threshold,\
                                  pndf_over_smooth_min,pndf_over_smooth_max";
    fn fields(&self) -> String {
        let t: Vec<String> = self.seconds_to_threshold.iter().map(|t| reached(*t)).collect();
        format!(
            "{},{},classic,{},{:.3},{:.6},{},{:.6},{},{:.2},{:.2}",
            self.scene,
            self.setup,
            self.ref_spp,
            self.ref_seconds,
            self.ref_mean,
            self.ref_fireflies,
            self.rmse_threshold,
            t.join(","),
            self.pndf_over_smooth.0,
            self.pndf_over_smooth.1
        )
    }
}

impl Csv for GlintRow {
    const HEADER: &'static str = "scene,kind,texels_per_pixel,light_radius,method,spp,seconds,rel_rmse,mean_ratio";
    fn fields(&self) -> String {
        format!(
            "{},{},{},{},{},{},{:.4},{:.6},{:.5}",
            self.scene,
            self.kind,
            self.texels_per_pixel,
            self.light_radius,
            self.method,
            self.spp,
            self.seconds,
            self.rel_rmse,
            self.mean_ratio
        )
    }
}

impl Csv for GlintSummary {
    const HEADER: &'static str = "scene,kind,texels_per_pixel,light_radius,ref_ndf,ref_spp,ref_seconds,ref_mean_luminance,ref_noise,\
                                  pndf_error,pndf_seconds,classic_seconds_to_pndf_error,extrapolated,speedup,pndf_mean_ratio,pndf_tail,classic_tail";
    fn fields(&self) -> String {
        format!(
            "{},{},{},{},classic,{},{:.3},{:.6},{:.5},{:.5},{:.4},{:.4},{},{:.2},{:.5},{:.4},{:.4}",
            self.scene,
            self.kind,
            self.texels_per_pixel,
            self.light_radius,
            self.ref_spp,
            self.ref_seconds,
            self.ref_mean,
            self.ref_noise,
            self.pndf_error,
            self.pndf_seconds,
            self.classic_seconds,
            self.extrapolated,
            self.speedup,
            self.pndf_mean_ratio,
            self.pndf_tail,
            self.classic_tail
        )
    }
}

impl Csv for StabilityImageRow {
    const HEADER: &'static str = "scene,case,view_deg,texels_per_pixel,method,spp,seconds,rmse,nonfinite,fireflies,mean_ratio,ref_ndf,ref_spp,ref_seconds,ref_mean_luminance,emitter_pixels";
    fn fields(&self) -> String {
        format!(
            "{},{},{},{},{},{},{:.3},{:.6},{},{},{:.4},classic,{},{:.3},{:.6},{}",
            self.scene,
            self.case,
            self.view_deg,
            self.texels_per_pixel,
            self.method,
            self.spp,
            self.seconds,
            self.rmse,
            self.nonfinite,
            self.fireflies,
            self.mean_ratio,
            self.ref_spp,
            self.ref_seconds,
            self.ref_mean,
            self.emitter_pixels
        )
    }
}

fn write_csv<T: Csv>(path: &Path, rows: &[T]) -> Result<(), BenchError> {
    if let Some(r) = rows.iter().find(|r| r.fields().split(',').count() != T::HEADER.split(',').count()) {
        return Err(BenchError::CsvField { path: path.to_path_buf(), row: r.fields() });
    }
    let mut s = String::from(T::HEADER);
    s.push('\n');
    for r in rows {
        s.push_str(&r.fields());
        s.push('\n');
    }
    std::fs::write(path, s).map_err(crate::error::io(path))
}

/// Distinct values in first-seen order.
fn distinct<T: PartialEq + Clone>(it: impl Iterator<Item = T>) -> Vec<T> {
    let mut v: Vec<T> = Vec::new();
    for x in it {
        if !v.contains(&x) {
            v.push(x);
        }
    }
    v
}

/// One panel per kind × σr (a row per kind, a column per σr) with a curve per method.
fn query_charts(out: &Path, rows: &[QueryRow], map_size: u32) -> Result<(), BenchError> {
    let kinds = distinct(rows.iter().map(|r| r.kind.clone()));
    let sigma_rs = distinct(rows.iter().map(|r| r.sigma_r));
    let methods = distinct(rows.iter().map(|r| r.method.clone()));
    let panels = |y: &dyn Fn(&QueryRow) -> (f64, f64), x_label: &str, y_label: &str, labels: bool| -> Vec<Panel> {
        let mut panels = Vec::with_capacity(kinds.len() * sigma_rs.len());
        for k in &kinds {
            for &sr in &sigma_rs {
                panels.push(Panel {
                    title: format!("{k} {map_size}², σr {sr}"),
                    x_label: x_label.into(),
                    y_label: y_label.into(),
                    series: methods
                        .iter()
                        .map(|m| {
                            let sel: Vec<&QueryRow> =
                                rows.iter().filter(|r| &r.kind == k && r.sigma_r == sr && &r.method == m).collect();
                            Series {
                                name: m.clone(),
                                points: sel.iter().map(|r| y(r)).collect(),
                                labels: if labels { sel.iter().map(|r| format!("{}", r.footprint)).collect() } else { vec![] },
                            }
                        })
                        .collect(),
                });
            }
        }
        panels
    };
    let (r, c) = (kinds.len().max(1), sigma_rs.len().max(1));
    draw(
        &out.join("queries_error_vs_time.svg"),
        "P-NDF query: relative L1 error vs time (labels: footprint σ in texels)",
        r,
        c,
        &panels(&|q| (q.ns_per_query, q.rel_l1.max(1e-6)), "ns per query", "relative L1 error vs brute force", true),
    )?;
    draw(
        &out.join("queries_elements.svg"),
        "P-NDF query: elements evaluated per query vs footprint",
        r,
        c,
        &panels(
            &|q| (q.footprint as f64, q.elements_per_query.max(0.1)),
            "footprint σ (texels)",
            "elements evaluated per query",
            false,
        ),
    )
}

/// Issue 11's check per kind × σr ([`queries::summarise`]).
fn query_summary_table(t: &mut String, rows: &[QueryRow]) {
    let _ = writeln!(
        t,
        "\nautomatic levels (\"{}\") against the single-lobe levels and level 0: worst relative L1 over the \
         footprints (at σ); within {:.0}% (or {}× level 0) at every σ; elements per query from the smallest σ to \
         σ ≤ {} (growth at most {}×)",
        queries::AUTO,
        100.0 * queries::MAX_REL_L1,
        queries::LEVEL0_FACTOR,
        queries::GROWTH_UP_TO,
        queries::MAX_GROWTH
    );
    let _ = writeln!(
        t,
        "{:<10} {:>6} {:>16} {:>16} {:>16} {:>24} {:>7}  check",
        "kind", "σr", "auto bias 0", "single-lobe", "level 0", "auto elems/query", "growth"
    );
    let worst = |w: Option<(f32, f64)>| w.map_or_else(|| "-".to_string(), |(s, e)| format!("{e:.4} ({s})"));
    for s in queries::summarise(rows) {
        let elems = s.elements.map_or_else(|| "-".to_string(), |[(a, ea), (b, eb)]| format!("{ea:.0} (σ {a}) → {eb:.0} (σ {b})"));
        let growth = s.growth();
        let mut check = Vec::new();
        if !s.failures.is_empty() {
            let f: Vec<String> = s.failures.iter().map(|f| f.to_string()).collect();
            check.push(format!("error above the bound at σ = {}", f.join(", ")));
        }
        if growth.is_none_or(|g| !(g <= queries::MAX_GROWTH)) {
            check.push("cost not flat".to_string());
        }
        let _ = writeln!(
            t,
            "{:<10} {:>6} {:>16} {:>16} {:>16} {:>24} {:>7}  {}",
            s.kind,
            s.sigma_r,
            worst(s.worst(0)),
            worst(s.worst(1)),
            worst(s.worst(2)),
            elems,
            growth.map_or_else(|| "-".to_string(), |g| format!("{g:.2}×")),
            if check.is_empty() { "ok".to_string() } else { check.join("; ") }
        );
    }
}

fn bake_chart(out: &Path, rows: &[BakeRow]) -> Result<(), BenchError> {
    let variants = distinct(rows.iter().map(|r| r.variant.clone()));
    let panel = |title: &str, y_label: &str, y: &dyn Fn(&BakeRow) -> f64| Panel {
        title: title.into(),
        x_label: "map side (texels)".into(),
        y_label: y_label.into(),
        series: variants
            .iter()
            .map(|v| Series {
                name: v.clone(),
                points: rows.iter().filter(|r| &r.variant == v).map(|r| (r.size as f64, y(r).max(1e-4))).collect(),
                labels: vec![],
            })
            .collect(),
    };
    draw(
        &out.join("bake.svg"),
        "Baking (gen bumps, σr = 0.02, one child process per bake)",
        1,
        3,
        &[
            panel("bake time", "seconds", &|r| r.seconds),
            panel("peak memory (VmHWM)", "MiB", &|r| r.peak_mib),
            panel("file size", "MiB", &|r| r.file_mib),
        ],
    )
}

fn stability_chart(out: &Path, rows: &[StabilityRow]) -> Result<(), BenchError> {
    let keys = distinct(rows.iter().map(|r| (r.kind.clone(), r.method.clone())));
    let panel = |test: &str, title: &str, x_label: &str, x: &dyn Fn(&StabilityRow) -> f64| Panel {
        title: title.into(),
        x_label: x_label.into(),
        y_label: "relative L1 error vs brute force".into(),
        series: keys
            .iter()
            .map(|(k, m)| {
                let sel: Vec<&StabilityRow> = rows.iter().filter(|r| r.test == test && &r.kind == k && &r.method == m).collect();
                Series {
                    name: format!("{k}, {m}"),
                    points: sel.iter().map(|r| (x(r), r.rel_l1.max(1e-6))).collect(),
                    labels: if test == "grazing" { sel.iter().map(|r| format!("{}°", r.param)).collect() } else { vec![] },
                }
            })
            .collect(),
    };
    draw(
        &out.join("stability.svg"),
        "P-NDF query stability",
        1,
        2,
        &[
            panel("subtexel", "footprints below one texel", "footprint σ (texels)", &|r: &StabilityRow| r.param as f64),
            panel("grazing", "grazing incidence (labels: angle)", "footprint elongation 1/cos θ", &|r: &StabilityRow| {
                1.0 / (r.param as f64).to_radians().cos()
            }),
        ],
    )
}

/// One panel per kind and texels per pixel; a classic and a pndf curve per light radius.
fn glint_chart(out: &Path, res: &GlintResults) -> Result<(), BenchError> {
    let rows = &res.rows;
    let kinds = distinct(rows.iter().map(|r| r.kind.clone()));
    let tpps = distinct(rows.iter().map(|r| r.texels_per_pixel.to_string()));
    let radii = distinct(rows.iter().map(|r| r.light_radius.to_string()));
    let mut panels = Vec::new();
    for k in &kinds {
        for t in &tpps {
            let mut series = Vec::new();
            for rad in &radii {
                for m in ["classic", "pndf"] {
                    let sel: Vec<&GlintRow> = rows
                        .iter()
                        .filter(|r| {
                            &r.kind == k
                                && &r.texels_per_pixel.to_string() == t
                                && &r.light_radius.to_string() == rad
                                && r.method == m
                        })
                        .collect();
                    if sel.is_empty() {
                        continue;
                    }
                    let light = if rad == "0" { "point light".to_string() } else { format!("light r {rad}") };
                    series.push(Series {
                        name: format!("{m}, {light}"),
                        points: sel.iter().map(|r| (r.seconds.max(1e-4), r.rel_rmse.max(1e-6))).collect(),
                        labels: sel.iter().map(|r| r.spp.to_string()).collect(),
                    });
                }
            }
            panels.push(Panel {
                title: format!("{k}, {t} texels/pixel (labels: spp)"),
                x_label: "render seconds".into(),
                y_label: "RMSE / reference mean".into(),
                series,
            });
        }
    }
    let cols = tpps.len().max(1);
    draw(
        &out.join("glints.svg"),
        "Glint regime: error vs render time, far plates (log-log)",
        panels.len().div_ceil(cols),
        cols,
        &panels,
    )
}

fn glint_table(t: &mut String, res: &GlintResults) {
    let _ = writeln!(
        t,
        "{:<28} {:>9} {:>9} {:>9} {:>11} {:>8} {:>9} {:>9} {:>9}",
        "scene", "ref noise", "pndf err", "pndf s", "classic s", "speedup", "pndf mean", "pndf tail", "cls tail"
    );
    for s in &res.summaries {
        let _ = writeln!(
            t,
            "{:<28} {:>9.4} {:>9.4} {:>9.3} {:>10.2}{} {:>8.1} {:>9.4} {:>9.3} {:>9.3}",
            s.scene,
            s.ref_noise,
            s.pndf_error,
            s.pndf_seconds,
            s.classic_seconds,
            if s.extrapolated { "*" } else { " " },
            s.speedup,
            s.pndf_mean_ratio,
            s.pndf_tail,
            s.classic_tail
        );
    }
    let _ = writeln!(t, "* extrapolated beyond classic's largest spp as RMSE ∝ t^(-1/2)");
}

fn image_charts(out: &Path, res: &ImageResults) -> Result<(), BenchError> {
    let rows = &res.rows;
    let scenes = distinct(rows.iter().map(|r| r.scene.clone()));
    let ndfs = distinct(rows.iter().map(|r| r.ndf.clone()));
    let panels: Vec<Panel> = scenes
        .iter()
        .map(|sc| Panel {
            title: format!("{sc} (labels: spp)"),
            x_label: "render seconds".into(),
            y_label: "RMSE vs classic reference".into(),
            series: ndfs
                .iter()
                .map(|n| {
                    let sel: Vec<&ImageRow> = rows.iter().filter(|r| &r.scene == sc && &r.ndf == n).collect();
                    Series {
                        name: n.clone(),
                        points: sel.iter().map(|r| (r.seconds.max(1e-4), r.rmse.max(1e-9))).collect(),
                        labels: sel.iter().map(|r| r.spp.to_string()).collect(),
                    }
                })
                .collect(),
        })
        .collect();
    let grid = |n: usize| if n <= 1 { (1, 1) } else { (n.div_ceil(2), 2) };
    let (r, c) = grid(panels.len());
    draw(&out.join("images.svg"), "Images: RMSE vs render time (log-log)", r, c, &panels)?;

    let st = &res.stability;
    let cases = distinct(st.iter().map(|r| r.scene.clone()));
    let methods = distinct(st.iter().map(|r| r.method.clone()));
    let panels: Vec<Panel> = cases
        .iter()
        .map(|sc| {
            let first = st.iter().find(|r| &r.scene == sc);
            Panel {
                title: first.map_or_else(String::new, |r| {
                    format!("{}: view {}°, {} texels/px (labels: spp)", r.case, r.view_deg, r.texels_per_pixel)
                }),
                x_label: "render seconds".into(),
                y_label: "RMSE vs classic reference".into(),
                series: methods
                    .iter()
                    .map(|m| {
                        let sel: Vec<&StabilityImageRow> = st.iter().filter(|r| &r.scene == sc && &r.method == m).collect();
                        Series {
                            name: m.clone(),
                            points: sel.iter().map(|r| (r.seconds.max(1e-4), r.rmse.max(1e-9))).collect(),
                            labels: sel.iter().map(|r| r.spp.to_string()).collect(),
                        }
                    })
                    .collect(),
            }
        })
        .collect();
    let (r, c) = grid(panels.len());
    draw(&out.join("images_stability.svg"), "Images at grazing views and a sub-texel footprint", r, c, &panels)
}

fn image_tables(t: &mut String, res: &ImageResults) {
    let _ = writeln!(
        t,
        "{:<10} {:<8} {:>5} {:>9} {:>10} {:>9} {:>9} {:>9} {:>9}",
        "scene", "ndf", "spp", "seconds", "RMSE", "nonfinite", "fireflies", "/smooth", "mean/ref"
    );
    for r in &res.rows {
        let _ = writeln!(
            t,
            "{:<10} {:<8} {:>5} {:>9.2} {:>10.5} {:>9} {:>9} {:>9.1} {:>9.3}",
            r.scene, r.ndf, r.spp, r.seconds, r.rmse, r.nonfinite, r.fireflies, r.seconds_over_smooth, r.mean_ratio
        );
    }
    let _ = writeln!(t, "\nseconds to reach the RMSE threshold ({}× the best RMSE of a glinty model)", images::THRESHOLD_FACTOR);
    let _ = writeln!(
        t,
        "{:<10} {:>8} {:>9} {:>9} {:>7} {:>10} {:>12} {:>12} {:>12} {:>12} {:>14}",
        "scene",
        "ref spp",
        "ref s",
        "ref mean",
        "ref ff",
        "threshold",
        "classic s",
        "pndf s",
        "pndf-h1 s",
        "smooth s",
        "pndf/smooth"
    );
    for s in &res.summaries {
        let [classic, pndf, pndf_h1, smooth] = s.seconds_to_threshold.map(reached);
        let _ = writeln!(
            t,
            "{:<10} {:>8} {:>9.1} {:>9.4} {:>7} {:>10.5} {:>12} {:>12} {:>12} {:>12} {:>6.1}–{:<6.1}",
            s.scene,
            s.ref_spp,
            s.ref_seconds,
            s.ref_mean,
            s.ref_fireflies,
            s.rmse_threshold,
            classic,
            pndf,
            pndf_h1,
            smooth,
            s.pndf_over_smooth.0,
            s.pndf_over_smooth.1
        );
    }
    let _ = writeln!(t, "\nstability images (reference: classic)");
    let _ = writeln!(
        t,
        "{:<22} {:>6} {:>8} {:<19} {:>5} {:>9} {:>10} {:>9} {:>9} {:>9} {:>8} {:>9} {:>8}",
        "scene",
        "view°",
        "texel/px",
        "method",
        "spp",
        "seconds",
        "RMSE",
        "nonfinite",
        "fireflies",
        "mean/ref",
        "ref spp",
        "ref mean",
        "masked"
    );
    for r in &res.stability {
        let _ = writeln!(
            t,
            "{:<22} {:>6} {:>8} {:<19} {:>5} {:>9.2} {:>10.5} {:>9} {:>9} {:>9.3} {:>8} {:>9.4} {:>8}",
            r.scene,
            r.view_deg,
            r.texels_per_pixel,
            r.method,
            r.spp,
            r.seconds,
            r.rmse,
            r.nonfinite,
            r.fireflies,
            r.mean_ratio,
            r.ref_spp,
            r.ref_mean,
            r.emitter_pixels
        );
    }
}

/// Runs one group, writes `<group>.csv` (the image group also `images_summary.csv` and
/// `images_stability.csv`) and its SVG charts into `out`, and returns the table to
/// print. `exe` is the `pnd-bench` binary (the bake group runs `exe bake-child`).
pub fn run_group(group: Group, cfg: &Config, out: &Path, exe: &Path, log: &mut dyn FnMut(&str)) -> Result<String, BenchError> {
    std::fs::create_dir_all(out).map_err(crate::error::io(out))?;
    let mut t = String::new();
    let wrote = |log: &mut dyn FnMut(&str), names: &[&str]| {
        let files: Vec<String> = names.iter().map(|n| out.join(n).display().to_string()).collect();
        log(&format!("wrote {}", files.join(", ")));
    };
    match group {
        Group::Queries => {
            let rows = queries::run(cfg, log)?;
            write_csv(&out.join("queries.csv"), &rows)?;
            query_charts(out, &rows, cfg.map_size)?;
            wrote(log, &["queries.csv", "queries_error_vs_time.svg", "queries_elements.svg"]);
            let _ = writeln!(
                t,
                "{:<10} {:>6} {:>7} {:<24} {:>6} {:>12} {:>12} {:>9}",
                "kind", "σr", "σ", "method", "level", "ns/query", "elems/query", "rel L1"
            );
            for r in &rows {
                let _ = writeln!(
                    t,
                    "{:<10} {:>6} {:>7} {:<24} {:>6.2} {:>12.0} {:>12.1} {:>9.4}",
                    r.kind, r.sigma_r, r.footprint, r.method, r.level, r.ns_per_query, r.elements_per_query, r.rel_l1
                );
            }
            query_summary_table(&mut t, &rows);
        }
        Group::Bake => {
            let rows = bakebench::run(exe, &cfg.bake_sizes, cfg.seed, log)?;
            write_csv(&out.join("bake.csv"), &rows)?;
            bake_chart(out, &rows)?;
            wrote(log, &["bake.csv", "bake.svg"]);
            let _ = writeln!(t, "{:>6} {:<40} {:>9} {:>10} {:>10}", "size", "variant", "seconds", "peak MiB", "file MiB");
            for r in &rows {
                let _ =
                    writeln!(t, "{:>6} {:<40} {:>9.2} {:>10.1} {:>10.2}", r.size, r.variant, r.seconds, r.peak_mib, r.file_mib);
            }
        }
        Group::Images => {
            let res = images::run(cfg, log)?;
            write_csv(&out.join("images.csv"), &res.rows)?;
            write_csv(&out.join("images_summary.csv"), &res.summaries)?;
            write_csv(&out.join("images_stability.csv"), &res.stability)?;
            image_charts(out, &res)?;
            wrote(log, &["images.csv", "images_summary.csv", "images_stability.csv", "images.svg", "images_stability.svg"]);
            image_tables(&mut t, &res);
        }
        Group::Glints => {
            let res = glints::run(cfg, log)?;
            write_csv(&out.join("glints.csv"), &res.rows)?;
            write_csv(&out.join("glints_summary.csv"), &res.summaries)?;
            glint_chart(out, &res)?;
            glint_table(&mut t, &res);
        }
        Group::Stability => {
            let rows = stability::run(cfg, log)?;
            write_csv(&out.join("stability.csv"), &rows)?;
            stability_chart(out, &rows)?;
            wrote(log, &["stability.csv", "stability.svg"]);
            let _ = writeln!(
                t,
                "{:<10} {:<9} {:>6} {:<20} {:>9} {:>12} {:>9}",
                "kind", "test", "param", "method", "rel L1", "elems/query", "nonfinite"
            );
            for r in &rows {
                let _ = writeln!(
                    t,
                    "{:<10} {:<9} {:>6} {:<20} {:>9.4} {:>12.1} {:>9}",
                    r.kind, r.test, r.param, r.method, r.rel_l1, r.elements_per_query, r.nonfinite
                );
            }
        }
    }
    Ok(t)
}
