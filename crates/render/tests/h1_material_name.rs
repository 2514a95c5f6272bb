//! Issue 13, H1: a material, its name included, was cloned at every shading point, so a 5 MB
//! `*MATERIAL_NAME` made a 32×24 render 50× slower (and 50 MB never finished). The BSDF is now
//! built from the material's numbers alone ([`render::bsdf::SurfaceParams`]). Checked without
//! timing: this test binary counts the bytes allocated while the frame is traced.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicU64, Ordering};

use render::microstructure::CacheOptions;
use render::pipeline::PreparedScene;
use render::settings::RenderSettings;

/// The system allocator, counting the bytes it hands out.
struct Counting;

static ALLOCATED: AtomicU64 = AtomicU64::new(0);

// SAFETY: every call is forwarded unchanged to the system allocator.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATED.fetch_add(layout.size() as u64, Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATED.fetch_add(new_size as u64, Ordering::Relaxed);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

const NAME_BYTES: usize = 5_000_000;

#[test]
fn h1_a_5_mb_material_name_is_not_copied_per_shading_point() {
    let dir = tempfile::tempdir().expect("tempdir");
    // A diffuse-mapped plate (a diffuse map made the Standard material copy its parameters per
    // hit) under a light, seen by the camera everywhere.
    image::RgbImage::from_pixel(4, 4, image::Rgb([200, 120, 40])).save(dir.path().join("wood.png")).expect("texture");
    let name = "N".repeat(NAME_BYTES);
    let text = format!(
        r#"*3DSMAX_ASCIIEXPORT 200
*MATERIAL_LIST {{ *MATERIAL_COUNT 1 *MATERIAL 0 {{ *MATERIAL_NAME "{name}" *MATERIAL_DIFFUSE 0.7 0.7 0.7
    *MATERIAL_SPECULAR 1 1 1 *MATERIAL_SHINE 0.4 *MATERIAL_SHINESTRENGTH 0.3 *MAP_DIFFUSE {{ *MAP_AMOUNT 1.0 *BITMAP "wood.png" }} }} }}
*GEOMOBJECT {{ *NODE_NAME "floor" *MESH {{ *MESH_NUMVERTEX 4 *MESH_NUMFACES 2
    *MESH_VERTEX_LIST {{ *MESH_VERTEX 0 -50 -50 0 *MESH_VERTEX 1 50 -50 0 *MESH_VERTEX 2 50 50 0 *MESH_VERTEX 3 -50 50 0 }}
    *MESH_FACE_LIST {{ *MESH_FACE 0: A: 0 B: 1 C: 2 *MESH_MTLID 0 *MESH_FACE 1: A: 0 B: 2 C: 3 *MESH_MTLID 0 }} }} *MATERIAL_REF 0 }}
*LIGHTOBJECT {{ *NODE_NAME "omni" *LIGHT_TYPE Omni *NODE_TM {{ *TM_ROW3 0 0 4 }} *LIGHT_SETTINGS {{ *LIGHT_COLOR 1 1 1 *LIGHT_INTENSITY 10 }} }}
*CAMERAOBJECT {{ *NODE_NAME "cam" *NODE_TM {{ *TM_ROW0 1 0 0 *TM_ROW1 0 1 0 *TM_ROW2 0 0 1 *TM_ROW3 0 0 3 }} *CAMERA_SETTINGS {{ *CAMERA_FOV 0.8 }} }}
"#
    );
    let path = dir.path().join("named.ase");
    std::fs::write(&path, text).expect("scene");
    let scene = render::ase::load(&path).expect("load");
    assert_eq!(scene.materials[0].name.len(), NAME_BYTES);
    let settings = RenderSettings { width: 8, height: 6, spp: 2, max_depth: 2, ..RenderSettings::default() };
    let prepared = PreparedScene::new(&scene, 0, &settings, &CacheOptions::for_scene(&path)).expect("prepare");
    let fs = prepared.pose(0, &settings);
    let before = ALLOCATED.load(Ordering::Relaxed);
    let (film, stats) = prepared.render(&fs, &settings, &|_| {});
    let during = ALLOCATED.load(Ordering::Relaxed) - before;
    // 96 camera samples hit the plate: one copy of the name per hit would be 480 MB.
    assert!(film.mean().x > 0.0 && stats.samples == 96, "the plate is lit and seen");
    assert!(during < NAME_BYTES as u64, "{during} bytes allocated while tracing");
}
