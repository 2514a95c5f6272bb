//! CSV files, SVG charts and printed tables of each group.

use std::fmt::Write as _;
use std::path::Path;

use crate::bakebench::{self, BakeRow};
use crate::config::Config;
use crate::images::{self, ImageRow};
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
}

/// A table row that can be written as CSV.
trait Csv {
    const HEADER: &'static str;
    fn fields(&self) -> String;
}

impl Csv for QueryRow {
    const HEADER: &'static str = "kind,footprint_texels,method,level,ns_per_query,elements_per_query,nodes_per_query,rel_l1,timed_queries,error_footprints";
    fn fields(&self) -> String {
        format!(
            "{},{},{},{:.3},{:.1},{:.2},{:.2},{:.6},{},{}",
            self.kind,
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
    const HEADER: &'static str = "scene,ndf,spp,seconds,rmse,nonfinite,fireflies";
    fn fields(&self) -> String {
        format!(
            "{},{},{},{:.3},{:.6},{},{}",
            self.scene, self.ndf, self.spp, self.seconds, self.rmse, self.nonfinite, self.fireflies
        )
    }
}

fn write_csv<T: Csv>(path: &Path, rows: &[T]) -> Result<(), String> {
    if let Some(r) = rows.iter().find(|r| r.fields().split(',').count() != T::HEADER.split(',').count()) {
        return Err(format!("{}: a field contains a comma: {}", path.display(), r.fields()));
    }
    let mut s = String::from(T::HEADER);
    s.push('\n');
    for r in rows {
        s.push_str(&r.fields());
        s.push('\n');
    }
    std::fs::write(path, s).map_err(|e| format!("{}: {e}", path.display()))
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

fn query_charts(out: &Path, rows: &[QueryRow], map_size: u32) -> Result<(), String> {
    let kinds = distinct(rows.iter().map(|r| r.kind.clone()));
    let methods = distinct(rows.iter().map(|r| r.method.clone()));
    let panels = |y: &dyn Fn(&QueryRow) -> (f64, f64), x_label: &str, y_label: &str, labels: bool| -> Vec<Panel> {
        kinds
            .iter()
            .map(|k| Panel {
                title: format!("{k} {map_size}²"),
                x_label: x_label.into(),
                y_label: y_label.into(),
                series: methods
                    .iter()
                    .map(|m| {
                        let sel: Vec<&QueryRow> = rows.iter().filter(|r| &r.kind == k && &r.method == m).collect();
                        Series {
                            name: m.clone(),
                            points: sel.iter().map(|r| y(r)).collect(),
                            labels: if labels { sel.iter().map(|r| format!("{}", r.footprint)).collect() } else { vec![] },
                        }
                    })
                    .collect(),
            })
            .collect()
    };
    let grid = |n: usize| if n <= 1 { (1, 1) } else { (n.div_ceil(2), 2) };
    let (r, c) = grid(kinds.len());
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

fn bake_chart(out: &Path, rows: &[BakeRow]) -> Result<(), String> {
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

fn stability_chart(out: &Path, rows: &[StabilityRow]) -> Result<(), String> {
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

fn image_chart(out: &Path, rows: &[ImageRow]) -> Result<(), String> {
    let ndfs = distinct(rows.iter().map(|r| r.ndf.clone()));
    let panel = Panel {
        title: format!("{} (labels: spp)", rows.first().map(|r| r.scene.as_str()).unwrap_or("")),
        x_label: "render seconds".into(),
        y_label: "RMSE vs pndf reference".into(),
        series: ndfs
            .iter()
            .map(|n| {
                let sel: Vec<&ImageRow> = rows.iter().filter(|r| &r.ndf == n).collect();
                Series {
                    name: n.clone(),
                    points: sel.iter().map(|r| (r.seconds.max(1e-4), r.rmse.max(1e-9))).collect(),
                    labels: sel.iter().map(|r| r.spp.to_string()).collect(),
                }
            })
            .collect(),
    };
    draw(&out.join("images.svg"), "Images: RMSE vs render time", 1, 1, &[panel])
}

/// Runs one group, writes `<group>.csv` and its SVG charts into `out`, and returns the table to
/// print. `exe` is the `pnd-bench` binary (the bake group runs `exe bake-child`).
pub fn run_group(group: Group, cfg: &Config, out: &Path, exe: &Path, log: &mut dyn FnMut(&str)) -> Result<String, String> {
    std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
    let mut t = String::new();
    match group {
        Group::Queries => {
            let rows = queries::run(cfg, log)?;
            write_csv(&out.join("queries.csv"), &rows)?;
            query_charts(out, &rows, cfg.map_size)?;
            let _ = writeln!(
                t,
                "{:<10} {:>7} {:<24} {:>6} {:>12} {:>12} {:>9}",
                "kind", "σ", "method", "level", "ns/query", "elems/query", "rel L1"
            );
            for r in &rows {
                let _ = writeln!(
                    t,
                    "{:<10} {:>7} {:<24} {:>6.2} {:>12.0} {:>12.1} {:>9.4}",
                    r.kind, r.footprint, r.method, r.level, r.ns_per_query, r.elements_per_query, r.rel_l1
                );
            }
        }
        Group::Bake => {
            let rows = bakebench::run(exe, &cfg.bake_sizes, cfg.seed, log)?;
            write_csv(&out.join("bake.csv"), &rows)?;
            bake_chart(out, &rows)?;
            let _ = writeln!(t, "{:>6} {:<40} {:>9} {:>10} {:>10}", "size", "variant", "seconds", "peak MiB", "file MiB");
            for r in &rows {
                let _ =
                    writeln!(t, "{:>6} {:<40} {:>9.2} {:>10.1} {:>10.2}", r.size, r.variant, r.seconds, r.peak_mib, r.file_mib);
            }
        }
        Group::Images => {
            let (w, h) = cfg.image_size;
            let rows = images::run(&cfg.scene, w, h, &cfg.image_spps, cfg.image_ref_spp, log)?;
            write_csv(&out.join("images.csv"), &rows)?;
            image_chart(out, &rows)?;
            let _ =
                writeln!(t, "{:<8} {:>5} {:>9} {:>10} {:>9} {:>9}", "ndf", "spp", "seconds", "RMSE", "nonfinite", "fireflies");
            for r in &rows {
                let _ = writeln!(
                    t,
                    "{:<8} {:>5} {:>9.2} {:>10.5} {:>9} {:>9}",
                    r.ndf, r.spp, r.seconds, r.rmse, r.nonfinite, r.fireflies
                );
            }
        }
        Group::Stability => {
            let rows = stability::run(cfg, log)?;
            write_csv(&out.join("stability.csv"), &rows)?;
            stability_chart(out, &rows)?;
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
