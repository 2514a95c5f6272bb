//! Measurements of docs/glints.md on the bundled demo (not a test):
//! - equal-time comparison: RMSE (`render::metrics::rmse`, per channel) of `pndf` and of
//!   `classic` against a long reference, over a
//!   ladder of sample counts, interpolated at equal wall time, and the time each method needs
//!   to reach the other's error (log–log interpolation of its own ladder);
//! - render-time overhead of `pndf` (and `classic`) over `smooth` at equal spp.
//!
//! `cargo run --release -p pnd-integration --example glint_bench [-- WIDTH HEIGHT REF_SPP]`
//! (defaults 160 120 512). All renders of one run use the same thread pool and scene.

use std::error::Error;
use std::time::Instant;

use render::film::Film;
use render::filter::PixelFilter;
use render::frame::FrameScene;
use render::metrics::rmse;
use render::microstructure::{CacheOptions, NdfMethod};
use render::pipeline::PreparedScene;
use render::settings::{GlintSettings, RenderSettings};

/// Renders and returns the film and the wall time in seconds.
fn timed(prepared: &PreparedScene, fs: &FrameScene, s: &RenderSettings) -> (Film, f64) {
    let t = Instant::now();
    let (film, _) = prepared.render(fs, s, &|_| {});
    (film, t.elapsed().as_secs_f64())
}

/// log–log interpolation of `y(x)` through the points `(x_k, y_k)` (x increasing).
fn interp_loglog(points: &[(f64, f64)], x: f64) -> f64 {
    let (lx, ly): (Vec<f64>, Vec<f64>) = points.iter().map(|(a, b)| (a.ln(), b.ln())).unzip();
    let t = x.ln();
    let k = (1..lx.len()).find(|&k| lx[k] >= t).unwrap_or(lx.len() - 1).max(1);
    let f = (t - lx[k - 1]) / (lx[k] - lx[k - 1]);
    (ly[k - 1] + f * (ly[k] - ly[k - 1])).exp()
}

fn main() -> Result<(), Box<dyn Error>> {
    let args: Vec<u32> = std::env::args().skip(1).map(|a| a.parse()).collect::<Result<_, _>>()?;
    let (width, height, ref_spp) = (*args.first().unwrap_or(&160), *args.get(1).unwrap_or(&120), *args.get(2).unwrap_or(&512));
    let demo = pnd_integration::repo_root().join("examples/demo/demo.ase");
    let scene = render::ase::load(&demo)?;
    let base = RenderSettings { width, height, filter: PixelFilter::Gaussian { sigma: 0.3 }, ..RenderSettings::default() };
    let dir = tempfile::tempdir()?;
    let opts = CacheOptions { dir: dir.path().to_path_buf(), ..CacheOptions::for_scene(&demo) };
    let t = Instant::now();
    let prepared = PreparedScene::new(&scene, scene.frames.first, &base, &opts)?;
    println!("prepare (bake) {:.2} s", t.elapsed().as_secs_f64());
    for n in &prepared.notes {
        println!("  {n}");
    }
    let fs = prepared.pose(scene.frames.first, &base);
    let with = |ndf: NdfMethod, spp: u32, seed: u64| RenderSettings {
        spp,
        seed,
        glints: GlintSettings { ndf, ..base.glints },
        ..base.clone()
    };
    let timed = |s: &RenderSettings| timed(&prepared, &fs, s);

    // Overhead at equal spp.
    let spp = 8;
    let (_, ts) = timed(&with(NdfMethod::Smooth, spp, 1));
    let (_, tp) = timed(&with(NdfMethod::Pndf, spp, 1));
    let (_, tc) = timed(&with(NdfMethod::Classic, spp, 1));
    println!(
        "{width}x{height} at {spp} spp: smooth {ts:.2} s, pndf {tp:.2} s ({:.2}x smooth), classic {tc:.2} s ({:.2}x smooth)",
        tp / ts,
        tc / ts
    );

    // The reference: pndf and classic converge to the same image (tests/glint_render.rs); the
    // reference is the mean of both at ref_spp, with seeds unused by the ladder.
    let (rp, trp) = timed(&with(NdfMethod::Pndf, ref_spp, 99));
    let (rc, trc) = timed(&with(NdfMethod::Classic, ref_spp, 98));
    let reference = Film { width, height, pixels: rp.pixels.iter().zip(&rc.pixels).map(|(a, b)| 0.5 * (*a + *b)).collect() };
    println!(
        "reference: pndf {ref_spp} spp {trp:.1} s, classic {ref_spp} spp {trc:.1} s; their RMSE to each other {:.5}",
        rmse(&rp, &rc)
    );
    let mut ladders = Vec::new();
    for ndf in [NdfMethod::Pndf, NdfMethod::Classic] {
        let mut points = Vec::new();
        for spp in [1u32, 2, 4, 8, 16, 32] {
            let (film, secs) = timed(&with(ndf, spp, 7));
            let e = rmse(&film, &reference);
            println!("  {ndf:?} {spp:>3} spp: {secs:6.2} s, RMSE {e:.5}");
            points.push((secs, e));
        }
        ladders.push(points);
    }
    let (p, c) = (&ladders[0], &ladders[1]);
    for &(t, e) in p.iter().skip(2).take(3) {
        let ec = interp_loglog(c, t);
        // Time as a function of error: the ladders inverted (error decreasing → reversed).
        let inv = |l: &[(f64, f64)]| l.iter().map(|&(a, b)| (b, a)).rev().collect::<Vec<_>>();
        let t_classic = interp_loglog(&inv(c), e);
        let t_pndf = interp_loglog(&inv(p), ec);
        println!(
            "equal time {t:.2} s: RMSE pndf {e:.5}, classic {ec:.5}; classic needs {t_classic:.2} s ({:.2}x) to reach \
             pndf's error, pndf needs {t_pndf:.2} s ({:.2}x) to reach classic's",
            t_classic / t,
            t_pndf / t
        );
    }
    Ok(())
}
