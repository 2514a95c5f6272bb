//! Diagnostic: the image mean of one far plate of `pnd-bench glints` (a case name such as
//! `flakes-4tpp-r0.2`) rendered by `pndf` under each of its switches, over the mean of a classic
//! reference rendered as two halves (whose means, printed, bound the reference's own error).
//!
//! `cargo run --release -p pnd-bench --example glint_probe -- NAME [REF_SPP [MAP]]`, MAP `flat`
//! (every normal up: one Gaussian of σr, which isolates the footprint and light machinery from
//! the element model) or `tilt` (stripes of ±0.05 tilt, 8 texels wide); environment: `SPP` (pndf
//! spp, default 16), `STEP` (element step), `BOX` (box pixel filter). This is how the 1.1% of
//! every P-NDF lost to the u-truncation was found (docs/algorithms.md §4.2).
use pnd_bench::{Config, glints, scenes};
use render::filter::PixelFilter;
use render::metrics::mean_luminance;
use render::settings::{GlintSettings, NdfMethod, RenderSettings};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let Some(name) = args.get(1) else {
        eprintln!("usage: glint_probe NAME [REF_SPP [flat|tilt]]");
        std::process::exit(2);
    };
    let ref_spp: u32 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(4096);
    let map = args.get(3).cloned().unwrap_or_default();
    let cfg = Config::quick();
    let Some(c) = glints::cases(&cfg).into_iter().find(|c| &c.name() == name) else {
        eprintln!("glint_probe: no far plate named {name:?}");
        std::process::exit(2);
    };
    let dir = tempfile::tempdir().unwrap();
    let path = scenes::write(&dir.path().join(c.name()), &c.quad).unwrap();
    if !map.is_empty() {
        let n = c.quad.map_size;
        let normals = (0..n * n)
            .map(|i| {
                let (x, _y) = (i % n, i / n);
                let t: f32 = if map == "tilt" { if (x / 8) % 2 == 0 { 0.05 } else { -0.05 } } else { 0.0 };
                [t, 0.0, (1.0 - t * t).sqrt()]
            })
            .collect();
        let g = pnd_bake::generate::Generated { size: n, normals };
        let png = dir.path().join(c.name()).join(scenes::map_name(c.quad.kind));
        pnd_bake::png::write_png(&png, &[], &pnd_bake::generate::to_rgb16(&g)).unwrap();
    }
    let scene = render::ase::load(&path).unwrap();
    let mut opts = render::microstructure::CacheOptions::for_scene(&path);
    opts.dir = dir.path().join("cache");
    if let Some(step) = std::env::var("STEP").ok().and_then(|s| s.parse().ok()) {
        opts.step = step;
    }
    let (w, h) = cfg.glint_image_size;
    let filter = if std::env::var("BOX").is_ok() {
        PixelFilter::Box
    } else {
        PixelFilter::Gaussian { sigma: render::cli::GAUSSIAN_FILTER_SIGMA }
    };
    let base = RenderSettings {
        width: w,
        height: h,
        light_radius: Some(c.light_radius),
        direct_only: true,
        filter,
        ..RenderSettings::default()
    };
    let run = |g: GlintSettings, spp: u32, seed: u64| {
        let s = RenderSettings { spp, seed, glints: g, ..base.clone() };
        render::pipeline::render_frame(&scene, scene.frames.first, &s, &opts).unwrap().0
    };
    let classic = GlintSettings { ndf: NdfMethod::Classic, ..GlintSettings::default() };
    let a = mean_luminance(&run(classic, ref_spp, 1));
    let b = mean_luminance(&run(classic, ref_spp, 2));
    let r = 0.5 * (a + b);
    println!("{name} {map}: classic {ref_spp} spp halves {:.4} {:.4}", a / r, b / r);
    let p = GlintSettings::default();
    let variants: Vec<(&str, GlintSettings)> = vec![
        ("default", p),
        ("max_error 0", GlintSettings { max_error: 0.0, ..p }),
        ("no reuse", GlintSettings { pixel_reuse: false, ..p }),
        ("no closed form", GlintSettings { sphere_closed_form: false, ..p }),
    ];
    let spp: u32 = std::env::var("SPP").ok().and_then(|s| s.parse().ok()).unwrap_or(16);
    for (label, g) in variants {
        let m = mean_luminance(&run(g, spp, 3));
        println!("{name} {map}: pndf {label}: {:.4}", m / r);
    }
}
