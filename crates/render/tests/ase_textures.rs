//! Textures against the corpus: formats load, and the UV transform reproduces assimp's baked
//! reference image of a 3ds Max bitmap with tiling 2×2 and a 45° W angle.

use std::path::Path;

use glam::{Vec2, Vec4};
use render::scene::UvTransform;
use render::texture::{Texture, TextureCache, TextureEncoding};

const ASSIMP: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/corpus/ase/assimp");

fn lum(p: Vec4) -> f32 {
    (p.x + p.y + p.z) / 3.0
}

/// Bounding box of the opaque black pixels: the textured square in these 640×480 pictures.
fn black_box(t: &Texture) -> (f32, f32, f32, f32) {
    let (mut x0, mut y0, mut x1, mut y1) = (u32::MAX, u32::MAX, 0, 0);
    for y in 0..t.height {
        for x in 0..t.width {
            let p = t.texel(x, y);
            if lum(p) < 0.1 && p.w > 0.5 {
                (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x), y1.max(y));
            }
        }
    }
    (x0 as f32, y0 as f32, x1 as f32, y1 as f32)
}

/// Fraction of a 60×60 grid of quad points where the transformed lookup into the test image's
/// square and the reference picture agree on dark versus light.
fn agreement(src: &Texture, expected: &Texture, uv: UvTransform) -> f32 {
    let (sb, eb) = (black_box(src), black_box(expected));
    let mut ok = 0;
    for j in 0..60 {
        for i in 0..60 {
            let q = Vec2::new((i as f32 + 0.5) / 60.0, (j as f32 + 0.5) / 60.0);
            let want = expected.texel((eb.0 + q.x * (eb.2 - eb.0)) as u32, (eb.1 + (1.0 - q.y) * (eb.3 - eb.1)) as u32);
            let t = uv.apply(q);
            let t = Vec2::new(t.x.rem_euclid(1.0), t.y.rem_euclid(1.0));
            let got = src.texel((sb.0 + t.x * (sb.2 - sb.0)) as u32, (sb.1 + (1.0 - t.y) * (sb.3 - sb.1)) as u32);
            ok += usize::from((lum(want) > 0.5) == (lum(got) > 0.5));
        }
    }
    ok as f32 / 3600.0
}

#[test]
fn uv_transform_matches_assimp_expected_image_for_tiling_2_and_45_degrees() {
    let src = Path::new(ASSIMP).join("3DS/UVTransformTest/UVTransformTestImg.png");
    let exp = Path::new(ASSIMP).join("expected/UVTransform_ScaleUV2x_Rotate45.png");
    if !src.is_file() || !exp.is_file() {
        eprintln!("corpus images not present; skipping");
        return;
    }
    let src = Texture::load(&src, TextureEncoding::Linear).expect("test image");
    let exp = Texture::load(&exp, TextureEncoding::Linear).expect("expected image");
    // The values written in UVTransform_ScaleUV2x_Rotate45.ASE (angle 0.7854 = π/4 to 4 decimals).
    let uv = UvTransform { offset: Vec2::ZERO, tiling: Vec2::splat(2.0), angle: std::f32::consts::FRAC_PI_4 };
    let a = agreement(&src, &exp, uv);
    assert!(a > 0.95, "agreement {a}");
    // The opposite rotation direction does not match: the test tells the conventions apart.
    let wrong = agreement(&src, &exp, UvTransform { angle: -std::f32::consts::FRAC_PI_4, ..uv });
    assert!(wrong < 0.85, "opposite rotation agreement {wrong}");
}

#[test]
fn corpus_png_and_bmp_textures_load_and_the_cache_shares_them() {
    let png = Path::new(ASSIMP).join("3DS/UVTransformTest/UVTransformTestImg.png");
    let bmp = Path::new(ASSIMP).join("../assimp-nonbsd/mp5sil.bmp");
    if !png.is_file() || !bmp.is_file() {
        eprintln!("corpus images not present; skipping");
        return;
    }
    let cache = TextureCache::new();
    let a = cache.get_path(&png, TextureEncoding::Srgb).expect("png loads");
    assert_eq!((a.width, a.height), (640, 480));
    // Bottom-left quarter of the square is black, top-left is light grey (v up).
    assert!(lum(a.sample(Vec2::new(0.3, 0.3))) < 0.05);
    assert!(lum(a.sample(Vec2::new(0.3, 0.7))) > 0.5);
    let b = cache.get_path(&bmp, TextureEncoding::Srgb).expect("bmp loads");
    assert!(b.width > 0 && b.height > 0);
    assert!(std::sync::Arc::ptr_eq(&a, &cache.get_path(&png, TextureEncoding::Srgb).expect("cached")));
    assert!(cache.warnings().is_empty());
}

#[test]
fn sixteen_bit_png_is_scaled_to_unit_range() {
    let dir = tempfile::tempdir().expect("temp dir");
    let p = dir.path().join("16.png");
    image::ImageBuffer::<image::Rgb<u16>, Vec<u16>>::from_pixel(1, 1, image::Rgb([65535, 32768, 0])).save(&p).expect("save");
    let t = Texture::load(&p, TextureEncoding::Linear).expect("loads");
    let v = t.sample(Vec2::splat(0.5));
    assert!((v - Vec4::new(1.0, 32768.0 / 65535.0, 0.0, 1.0)).length() < 1e-5, "{v}");
}
