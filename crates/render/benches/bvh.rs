//! BVH build time and ray throughput on a 1M-triangle mesh: primary rays from a camera and
//! diffuse-bounce rays (cosine-distributed from primary hit points), closest hit.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use glam::{Vec2, Vec3};
use render::bvh::Accel;
use render::camera::PinholeCamera;
use render::geometry::{Frame, Ray, offset_origin};
use render::testing::{look_at_camera, uv_sphere};

/// A bumpy sphere of 500 × 1000 quads (≈ 1M triangles), radially displaced so the BVH is not
/// trivially regular.
fn mesh() -> render::scene::Mesh {
    let mut m = uv_sphere(Vec3::ZERO, 1.0, 500, 1000, 0);
    for p in &mut m.positions {
        let d = p.normalize_or(Vec3::Z);
        *p = d * (1.0 + 0.05 * (23.0 * d.x).sin() * (17.0 * d.y).cos() * (13.0 * d.z).sin());
    }
    m
}

fn rays(accel: &Accel) -> (Vec<Ray>, Vec<Ray>) {
    let cam = look_at_camera(Vec3::new(0.0, -3.0, 0.5), Vec3::ZERO, 0.9);
    let cam = PinholeCamera::from_scene(&cam, 256, 256);
    let mut primary = Vec::new();
    let mut bounce = Vec::new();
    let mut k = 0u32;
    for y in 0..256 {
        for x in 0..256 {
            let r = cam.generate_ray(Vec2::new(x as f32 + 0.5, y as f32 + 0.5));
            let r = Ray::new(r.origin, r.direction);
            if let Some(h) = accel.intersect(&r, f32::INFINITY) {
                let p = r.at(h.t);
                let n = p.normalize();
                let n = if n.dot(r.direction) > 0.0 { -n } else { n };
                k = k.wrapping_mul(747796405).wrapping_add(2891336453);
                let u = Vec2::new((k >> 8) as f32 / 16_777_216.0, ((k.rotate_left(13)) >> 8) as f32 / 16_777_216.0);
                let d = Frame::from_normal(n).to_world(render::bsdf::sample_cosine_hemisphere(u));
                bounce.push(Ray::new(offset_origin(p, n, d), d));
            }
            primary.push(r);
        }
    }
    (primary, bounce)
}

fn bench(c: &mut Criterion) {
    let m = mesh();
    let meshes = vec![m];
    let mut g = c.benchmark_group("bvh");
    g.sample_size(10);
    g.throughput(Throughput::Elements(meshes[0].triangles.len() as u64));
    g.bench_function("build_1m_triangles", |b| b.iter(|| Accel::build(&meshes)));
    let accel = Accel::build(&meshes);
    let (primary, bounce) = rays(&accel);
    g.throughput(Throughput::Elements(primary.len() as u64));
    g.bench_function("primary_rays", |b| {
        b.iter(|| primary.iter().filter(|r| accel.intersect(r, f32::INFINITY).is_some()).count())
    });
    g.throughput(Throughput::Elements(bounce.len() as u64));
    g.bench_function("diffuse_bounce_rays", |b| {
        b.iter(|| bounce.iter().filter(|r| accel.intersect(r, f32::INFINITY).is_some()).count())
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
