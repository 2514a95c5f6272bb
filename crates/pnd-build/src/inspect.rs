//! `pnd-build inspect`: a report on a `.pnd` file (text or JSON, documented in
//! `docs/pnd-build.md`) and pictures of its levels.

use std::collections::BTreeMap;
use std::path::Path;

use pnd_format::{Element, Mixture};
use serde_json::{Value, json};

use crate::cli::CliError;

/// The report as a JSON value (the `--json` output).
pub fn report(m: &Mixture) -> Value {
    let meta = m.metadata();
    let (major, minor) = m.version();
    let levels: Vec<Value> = m
        .level_views()
        .map(|l| {
            let mut hist: BTreeMap<u32, u64> = BTreeMap::new();
            for n in l.nodes.iter().filter(|n| n.is_leaf()) {
                *hist.entry(n.count).or_default() += 1;
            }
            let weight: f64 = l.elements.iter().map(Element::weight).sum();
            json!({
                "level": l.info.level,
                "spacing": l.info.spacing,
                "grid": l.info.grid,
                "elements": l.elements.len(),
                "nodes": l.nodes.len(),
                "depth": l.info.depth,
                "leaf_sizes": hist.iter().map(|(k, v)| json!({"size": k, "leaves": v})).collect::<Vec<_>>(),
                "bytes": size_of_val(l.elements) + size_of_val(l.nodes),
                "total_weight": weight,
                "stored": !l.elements.is_empty(),
                "lobes_mean": l.info.lobes_mean(),
                "lobes_max": l.info.lobes_max,
                "error_p50": l.info.error_p50,
                "error_p95": l.info.error_p95,
            })
        })
        .collect();
    json!({
        "file": m.path().display().to_string(),
        "version": format!("{major}.{minor}"),
        "source": {
            "name": meta.source.name,
            "hash": format!("{:016x}", meta.source.hash),
        },
        "width": meta.source.width,
        "height": meta.source.height,
        "step": meta.step,
        "sigma_r": meta.sigma_r,
        "sigma_h": meta.sigma_h,
        "green": meta.green.name(),
        "wrap": meta.wrap.name(),
        "builder": {
            "name": meta.builder.name,
            "version": meta.builder.version,
            "params": meta.builder.params.iter().map(|(k, v)| (k.clone(), Value::String(v.clone()))).collect::<serde_json::Map<_, _>>(),
        },
        "bytes": m.file_len(),
        "compressed": m.is_compressed(),
        "checksums": if m.checksums_verified() { "verified" } else { "not verified" },
        "element_size": size_of::<Element>(),
        "node_size": size_of::<pnd_format::Node>(),
        "elements": m.elements().len(),
        "nodes": m.nodes().len(),
        "levels": levels,
    })
}

/// The report as readable text.
pub fn text(v: &Value) -> String {
    let mut s = String::new();
    let g = |k: &str| v[k].to_string();
    s.push_str(&format!("{}: pnd version {}\n", v["file"].as_str().unwrap_or(""), v["version"].as_str().unwrap_or("")));
    s.push_str(&format!(
        "  source     {} ({}x{}, xxh3 {})\n",
        v["source"]["name"].as_str().unwrap_or(""),
        g("width"),
        g("height"),
        v["source"]["hash"].as_str().unwrap_or("")
    ));
    s.push_str(&format!(
        "  params     step {} texels, sigma_r {}, sigma_h {} texels, green {}, wrap {}\n",
        g("step"),
        g("sigma_r"),
        g("sigma_h"),
        v["green"].as_str().unwrap_or(""),
        v["wrap"].as_str().unwrap_or("")
    ));
    s.push_str(&format!(
        "  builder    {} {} {}\n",
        v["builder"]["name"].as_str().unwrap_or(""),
        v["builder"]["version"].as_str().unwrap_or(""),
        v["builder"]["params"]
    ));
    s.push_str(&format!(
        "  file       {} bytes, {}, checksums {}, {} elements x {} B, {} nodes x {} B\n",
        g("bytes"),
        if v["compressed"].as_bool() == Some(true) { "zstd-compressed" } else { "uncompressed" },
        v["checksums"].as_str().unwrap_or(""),
        g("elements"),
        g("element_size"),
        g("nodes"),
        g("node_size")
    ));
    for l in v["levels"].as_array().into_iter().flatten() {
        if l["stored"].as_bool() == Some(false) {
            s.push_str(&format!(
                "  level {:>2}  spacing {} texels, grid {}x{}, not stored (built: {:.2} lobes/cell, max {}, error p50 {:.3} p95 {:.3})\n",
                l["level"].as_u64().unwrap_or(0),
                l["spacing"],
                l["grid"][0],
                l["grid"][1],
                l["lobes_mean"].as_f64().unwrap_or(f64::NAN),
                l["lobes_max"],
                l["error_p50"].as_f64().unwrap_or(f64::NAN),
                l["error_p95"].as_f64().unwrap_or(f64::NAN),
            ));
            continue;
        }
        let hist: Vec<String> =
            l["leaf_sizes"].as_array().into_iter().flatten().map(|h| format!("{}:{}", h["size"], h["leaves"])).collect();
        s.push_str(&format!(
            "  level {:>2}  spacing {} texels, grid {}x{}, {} elements ({:.2} lobes/cell, max {}), error p50 {:.3} p95 {:.3}, {} nodes, depth {}, {} bytes, weight {:.6}, leaf sizes {}\n",
            l["level"].as_u64().unwrap_or(0),
            l["spacing"],
            l["grid"][0],
            l["grid"][1],
            l["elements"],
            l["lobes_mean"].as_f64().unwrap_or(f64::NAN),
            l["lobes_max"],
            l["error_p50"].as_f64().unwrap_or(f64::NAN),
            l["error_p95"].as_f64().unwrap_or(f64::NAN),
            l["nodes"],
            l["depth"],
            l["bytes"],
            l["total_weight"].as_f64().unwrap_or(f64::NAN),
            hist.join(" ")
        ));
    }
    s
}

/// Writes a picture of level `k`: one pixel per grid cell, colour `0.5·(n + 1)` of the heaviest
/// element whose mean u falls in the cell, `n = (s, √(1 − |s|²))`. The `.pnd` file itself is refused as
/// the output.
pub fn dump_level(m: &Mixture, k: u32, out: &Path) -> Result<(), CliError> {
    pnd_format::atomic::check_target(out, &[m.path()])?;
    let level = m.level(k).ok_or_else(|| {
        let have: Vec<String> = m.levels().iter().map(|l| l.level.to_string()).collect();
        CliError::NoLevel { path: m.path().to_path_buf(), level: k, levels: have.join(", ") }
    })?;
    let [cols, rows] = level.info.grid;
    let mut img = image::RgbImage::new(cols, rows);
    // A cell of a multi-lobe level shows its heaviest lobe.
    let mut heaviest = vec![f64::NEG_INFINITY; cols as usize * rows as usize];
    for e in level.elements {
        let col = ((e.u[0] as f64 * cols as f64).floor() as i64).clamp(0, cols as i64 - 1) as u32;
        let row = ((e.u[1] as f64 * rows as f64).floor() as i64).clamp(0, rows as i64 - 1) as u32;
        let w = &mut heaviest[row as usize * cols as usize + col as usize];
        if e.weight() <= *w {
            continue;
        }
        *w = e.weight();
        let nz = (1.0 - e.s[0] * e.s[0] - e.s[1] * e.s[1]).max(0.0).sqrt();
        let c = |x: f32| ((x + 1.0) * 0.5 * 255.0).round().clamp(0.0, 255.0) as u8;
        img.put_pixel(col, row, image::Rgb([c(e.s[0]), c(e.s[1]), c(nz)]));
    }
    pnd_bake::png::write_png(out, &[m.path()], &img)?;
    println!("Wrote {} (level {k}, {cols}x{rows} pixels, one per grid cell).", out.display());
    Ok(())
}
