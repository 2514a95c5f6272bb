//! Loading the real normal maps in `shared/corpus/normalmaps` (skipped when absent).

use std::path::PathBuf;

use pnd_bake::{GreenAxis, LoadOptions, NormalMap};

fn corpus(rel: &str) -> Option<PathBuf> {
    let p = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/corpus/normalmaps")).join(rel);
    if p.exists() {
        Some(p)
    } else {
        eprintln!("skipping: {} not present", p.display());
        None
    }
}

#[test]
fn opengl_and_directx_tiles_agree_once_green_is_flipped() {
    let (Some(gl), Some(dx)) =
        (corpus("unvanquished-test-normal/tile-gl_n.png"), corpus("unvanquished-test-normal/tile-dx_n.png"))
    else {
        return;
    };
    let (a, ra) = NormalMap::load(&gl, &LoadOptions::default()).expect("gl");
    let (b, _) = NormalMap::load(&dx, &LoadOptions { green: GreenAxis::Down, repair: true }).expect("dx");
    assert_eq!((a.width, a.height), (2048, 2048));
    assert_eq!(ra.encoding, "RGB 8-bit", "4-bit palette expands to RGB");
    // Green differs by exactly 255 − G; red/blue only in a few palette-quantised texels.
    let close = a.texels().iter().zip(b.texels()).filter(|(p, q)| (p[1] - q[1]).abs() < 0.02).count();
    assert!(close as f64 > 0.999 * a.texels().len() as f64, "{close}");
    // The recess's top edge faces down the image in the OpenGL map: some n_y < −0.3.
    assert!(a.texels().iter().any(|s| s[1] < -0.3));
}

#[test]
fn float_exr_maps_decode_as_half_n_plus_one() {
    let Some(p) = corpus("specular-manifold-sampling/Figure_10_TwostageSolutions/normalmap_gaussian.exr") else {
        return;
    };
    let (m, r) = NormalMap::load(&p, &LoadOptions::default()).expect("exr");
    assert_eq!((m.width, m.height), (512, 512));
    assert_eq!(r.repaired, 0);
    // rms slope ≈ 0.10 per SOURCES.md: the projected normals are small and centred on 0.
    let n = m.texels().len() as f64;
    let rms = (m.texels().iter().map(|s| (s[0] as f64).powi(2)).sum::<f64>() / n).sqrt();
    let mean = m.texels().iter().map(|s| s[0] as f64).sum::<f64>() / n;
    assert!(rms > 0.05 && rms < 0.2 && mean.abs() < 0.05, "rms {rms}, mean {mean}");
}
