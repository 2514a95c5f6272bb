//! `pnd-bench raytrace`: single-threaded ray throughput of render's BVH ([`render::bvh::Accel`])
//! on fixed ray sets, written to disk so that `scripts/compare_embree.py` traces the very same
//! triangles and rays through Embree and compares hits.
//!
//! Meshes (deterministic, generated here):
//! - `anchor`: the renderer anchor scene (scripts/anchor_scene.py): a 10 × 10 plane in z = 0 and a
//!   unit sphere at (0, 0, 1) of 64 × 128 quads (16,128 triangles), 16,130 triangles in all;
//! - `terrain200k`: a 316 × 316-quad height field over [−5, 5]² (199,712 triangles), sums of sines;
//! - `blob1m`: the bumpy sphere of `crates/render/benches/bvh.rs` (500 × 1000 quads radially
//!   displaced, 998,000 triangles), seen by the same camera.
//!
//! Ray sets per mesh: `primary` (one camera ray per pixel of a [`WIDTH`] × [`HEIGHT`] image,
//! jittered in the pixel, closest hit), `bounce` (from every primary hit point, a
//! cosine-distributed direction about the geometric normal on the side of the camera, origin
//! pushed off with [`render::geometry::offset_origin`], closest hit) and `shadow` (from every
//! primary hit point that faces the mesh's light point, towards it, `tmax` = 0.9999 × distance as
//! in the integrator, any hit via [`render::bvh::Accel::occluded`]).
//!
//! Files in the data directory (little endian):
//! - `<mesh>.mesh`: `b"PNDMESH1"`, u32 vertex count V, u32 triangle count T, V × 3 f32 positions,
//!   T × 3 u32 vertex indices;
//! - `<mesh>_<kind>.rays`: `b"PNDRAYS1"`, u32 kind (0 primary, 1 bounce, 2 shadow), u32 count N,
//!   N × 3 f32 origins, N × 3 f32 directions (unit), N f32 tmax (infinite for closest hit);
//! - `<mesh>_<kind>.hits`: `b"PNDHITS1"`, u32 N, N i32 triangle (index into the mesh file; −1 =
//!   miss; for shadow rays 0 = occluded, −1 = unoccluded), N f32 t (closest-hit distance, infinite
//!   for a miss; NaN for shadow rays);
//! - `raytrace.json`: triangle and ray counts, hit counts, and seconds per repeat.
//!
//! Timing: each set is traced `repeats` times on the calling thread after one warm-up pass; the
//! best and the median pass are reported (Mrays/s = rays / seconds). Only the query calls are
//! timed (the hit triangle's original index is looked up afterwards). The shadow set is timed
//! once more as closest-hit queries (`shadow_closest_hit`, not written), to show what the any-hit
//! early exit of [`Accel::occluded`] saves. Besides wall-clock time each pass records the time the
//! thread spent on a CPU ([`thread_cpu_ns`]): on a shared machine `cpu_mrays_s` is the steadier
//! figure.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use glam::{Vec2, Vec3};
use rand_core::{RngCore, SeedableRng};
use rand_pcg::Pcg32;
use render::bvh::Accel;
use render::camera::PinholeCamera;
use render::geometry::{Frame, Ray, offset_origin};
use render::scene::{Mesh, Triangle};
use render::testing::{look_at_camera, quad, uv_sphere};

use crate::error::BenchError;

/// Image size of the primary ray set.
pub const WIDTH: u32 = 512;
pub const HEIGHT: u32 = 384;
/// Mesh names, in run order.
pub const MESHES: [&str; 3] = ["anchor", "terrain200k", "blob1m"];
pub const KINDS: [&str; 3] = ["primary", "bounce", "shadow"];

/// Options of `pnd-bench raytrace`.
#[derive(Debug, Clone, clap::Args)]
pub struct RaytraceArgs {
    /// Directory for meshes, rays, hits and raytrace.json.
    #[arg(long, default_value = "target/raytrace")]
    pub data: PathBuf,
    /// Meshes to run (comma separated; default all: anchor, terrain200k, blob1m).
    #[arg(long, value_delimiter = ',')]
    pub meshes: Option<Vec<String>>,
    /// Timed passes per ray set (best and median reported).
    #[arg(long, default_value_t = 5)]
    pub repeats: u32,
    /// Do not write the mesh, ray and hit files (timing only).
    #[arg(long)]
    pub no_write: bool,
}

/// A benchmark mesh: triangles, a camera and a light point.
pub struct BenchMesh {
    pub name: &'static str,
    pub mesh: Mesh,
    pub camera: PinholeCamera,
    pub light: Vec3,
}

fn merge(name: &str, parts: &[Mesh]) -> Mesh {
    let mut m = Mesh { name: name.into(), ..Mesh::default() };
    for p in parts {
        let base = m.positions.len() as u32;
        m.positions.extend_from_slice(&p.positions);
        m.triangles.extend(p.triangles.iter().map(|t| Triangle { v: t.v.map(|i| i + base), uv: None, material: 0 }));
    }
    m
}

/// The anchor scene's geometry: plane and 16,128-triangle sphere, camera and light of
/// scripts/anchor_scene.py.
pub fn anchor() -> BenchMesh {
    let plane = quad(Vec3::new(-5.0, -5.0, 0.0), Vec3::new(10.0, 0.0, 0.0), Vec3::new(0.0, 10.0, 0.0), 0);
    let sphere = uv_sphere(Vec3::new(0.0, 0.0, 1.0), 1.0, 64, 128, 0);
    let mesh = merge("anchor", &[plane, sphere]);
    let cam = look_at_camera(Vec3::new(0.0, -7.0, 3.5), Vec3::new(0.0, 0.0, 0.75), 45f32.to_radians());
    BenchMesh { name: "anchor", mesh, camera: PinholeCamera::from_scene(&cam, WIDTH, HEIGHT), light: Vec3::new(3.0, -3.0, 5.0) }
}

/// Terrain height at (x, y).
fn terrain_height(x: f32, y: f32) -> f32 {
    0.6 * (0.9 * x).sin() * (0.7 * y).cos()
        + 0.25 * (2.3 * x + 1.0).sin() * (1.9 * y).sin()
        + 0.08 * (7.1 * x).sin() * (6.3 * y + 0.5).cos()
}

/// A 316 × 316-quad height field (199,712 triangles) over [−5, 5]².
pub fn terrain() -> BenchMesh {
    let n = 316u32;
    let mut mesh = Mesh { name: "terrain200k".into(), ..Mesh::default() };
    for j in 0..=n {
        for i in 0..=n {
            let (x, y) = (-5.0 + 10.0 * i as f32 / n as f32, -5.0 + 10.0 * j as f32 / n as f32);
            mesh.positions.push(Vec3::new(x, y, terrain_height(x, y)));
        }
    }
    let idx = |i: u32, j: u32| j * (n + 1) + i;
    for j in 0..n {
        for i in 0..n {
            let (a, b, c, d) = (idx(i, j), idx(i + 1, j), idx(i + 1, j + 1), idx(i, j + 1));
            mesh.triangles.push(Triangle { v: [a, b, c], uv: None, material: 0 });
            mesh.triangles.push(Triangle { v: [a, c, d], uv: None, material: 0 });
        }
    }
    let cam = look_at_camera(Vec3::new(0.0, -9.0, 4.0), Vec3::ZERO, 0.9);
    BenchMesh {
        name: "terrain200k",
        mesh,
        camera: PinholeCamera::from_scene(&cam, WIDTH, HEIGHT),
        light: Vec3::new(5.0, 3.0, 1.5),
    }
}

/// The bumpy 1M-triangle sphere of `crates/render/benches/bvh.rs`.
pub fn blob() -> BenchMesh {
    let mut mesh = uv_sphere(Vec3::ZERO, 1.0, 500, 1000, 0);
    for p in &mut mesh.positions {
        let d = p.normalize_or(Vec3::Z);
        *p = d * (1.0 + 0.05 * (23.0 * d.x).sin() * (17.0 * d.y).cos() * (13.0 * d.z).sin());
    }
    let mesh = merge("blob1m", &[mesh]);
    let cam = look_at_camera(Vec3::new(0.0, -3.0, 0.5), Vec3::ZERO, 0.9);
    BenchMesh { name: "blob1m", mesh, camera: PinholeCamera::from_scene(&cam, WIDTH, HEIGHT), light: Vec3::new(2.0, -3.0, 3.0) }
}

pub fn bench_mesh(name: &str) -> Result<BenchMesh, BenchError> {
    match name {
        "anchor" => Ok(anchor()),
        "terrain200k" => Ok(terrain()),
        "blob1m" => Ok(blob()),
        _ => Err(BenchError::UnknownMesh { name: name.to_string(), known: MESHES.join(", ") }),
    }
}

/// One ray set: rays with their `tmax`.
pub struct RaySet {
    pub kind: usize,
    pub rays: Vec<Ray>,
    pub tmax: Vec<f32>,
}

fn unit(rng: &mut Pcg32) -> f32 {
    (rng.next_u32() >> 8) as f32 * (1.0 / 16_777_216.0)
}

/// The primary, bounce and shadow sets of `bm` (deterministic).
pub fn ray_sets(bm: &BenchMesh, accel: &Accel) -> [RaySet; 3] {
    let meshes = std::slice::from_ref(&bm.mesh);
    let mut rng = Pcg32::seed_from_u64(0x5eed_0015);
    let mut primary = RaySet { kind: 0, rays: Vec::new(), tmax: Vec::new() };
    let mut bounce = RaySet { kind: 1, rays: Vec::new(), tmax: Vec::new() };
    let mut shadow = RaySet { kind: 2, rays: Vec::new(), tmax: Vec::new() };
    for y in 0..bm.camera.height {
        for x in 0..bm.camera.width {
            let film = Vec2::new(x as f32 + unit(&mut rng), y as f32 + unit(&mut rng));
            let r = bm.camera.generate_ray(film);
            let r = Ray::new(r.origin, r.direction);
            primary.rays.push(r);
            primary.tmax.push(f32::INFINITY);
            let u = Vec2::new(unit(&mut rng), unit(&mut rng));
            let Some(hit) = accel.intersect(&r, f32::INFINITY) else { continue };
            let si = accel.interaction(meshes, &r, &hit);
            let n = if si.n_geometric.dot(r.direction) > 0.0 { -si.n_geometric } else { si.n_geometric };
            let d = Frame::from_normal(n).to_world(render::bsdf::sample_cosine_hemisphere(u)).normalize();
            bounce.rays.push(Ray::new(offset_origin(si.p, n, d), d));
            bounce.tmax.push(f32::INFINITY);
            let to_l = bm.light - si.p;
            let w = to_l.normalize();
            if w.dot(n) > 0.0 {
                let o = offset_origin(si.p, n, w);
                shadow.rays.push(Ray::new(o, w));
                shadow.tmax.push((bm.light - o).length() * (1.0 - 1e-4));
            }
        }
    }
    [primary, bounce, shadow]
}

/// Per-ray results: triangle index in the mesh (−1 miss; shadow: 0 occluded, −1 not) and t.
pub struct Hits {
    pub prim: Vec<i32>,
    pub t: Vec<f32>,
}

/// Nanoseconds of CPU time this thread has used (`clock_gettime(CLOCK_THREAD_CPUTIME_ID)`), so that
/// time spent waiting for a core the machine's other users hold is not counted; `None` off
/// 64-bit Linux. (`/proc/thread-self/schedstat` is no substitute: it is only brought up to date
/// at scheduler events, milliseconds apart.)
#[cfg(all(target_os = "linux", target_pointer_width = "64"))]
pub fn thread_cpu_ns() -> Option<u64> {
    #[repr(C)]
    struct Timespec {
        tv_sec: i64,
        tv_nsec: i64,
    }
    unsafe extern "C" {
        fn clock_gettime(clock: i32, tp: *mut Timespec) -> i32;
    }
    const CLOCK_THREAD_CPUTIME_ID: i32 = 3;
    let mut ts = Timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: `ts` is a valid, writable timespec (two 64-bit fields on 64-bit Linux) and
    // clock_gettime writes nothing else.
    let rc = unsafe { clock_gettime(CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    (rc == 0).then(|| ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64)
}

#[cfg(not(all(target_os = "linux", target_pointer_width = "64")))]
pub fn thread_cpu_ns() -> Option<u64> {
    None
}

/// One timed pass: wall-clock seconds, on-CPU seconds (wall clock when unavailable) and hits.
struct Pass {
    wall: f64,
    cpu: f64,
    hits: usize,
}

/// Traces `set` once, timed (shadow rays as any-hit queries unless `closest`).
fn timed_pass(accel: &Accel, set: &RaySet, closest: bool) -> Pass {
    let cpu0 = thread_cpu_ns();
    let start = Instant::now();
    let mut count = 0usize;
    if set.kind == 2 && !closest {
        for (r, &tmax) in set.rays.iter().zip(&set.tmax) {
            count += accel.occluded(std::hint::black_box(r), tmax) as usize;
        }
    } else {
        for (r, &tmax) in set.rays.iter().zip(&set.tmax) {
            count += accel.intersect(std::hint::black_box(r), tmax).is_some() as usize;
        }
    }
    let wall = start.elapsed().as_secs_f64();
    let cpu = match (cpu0, thread_cpu_ns()) {
        (Some(a), Some(b)) if b > a => (b - a) as f64 * 1e-9,
        _ => wall,
    };
    Pass { wall, cpu, hits: std::hint::black_box(count) }
}

/// The per-ray results of `set` (untimed).
pub fn hits(accel: &Accel, mesh: &Mesh, set: &RaySet) -> Hits {
    let meshes = std::slice::from_ref(mesh);
    let mut h = Hits { prim: Vec::with_capacity(set.rays.len()), t: Vec::with_capacity(set.rays.len()) };
    for (r, &tmax) in set.rays.iter().zip(&set.tmax) {
        if set.kind == 2 {
            h.prim.push(if accel.occluded(r, tmax) { 0 } else { -1 });
            h.t.push(f32::NAN);
        } else {
            match accel.intersect(r, tmax) {
                Some(hit) => {
                    h.prim.push(accel.interaction(meshes, r, &hit).triangle as i32);
                    h.t.push(hit.t);
                }
                None => {
                    h.prim.push(-1);
                    h.t.push(f32::INFINITY);
                }
            }
        }
    }
    h
}

fn write_file(path: &Path, parts: &[&[u8]]) -> Result<(), BenchError> {
    pnd_format::atomic::write_atomic(path, &[], |f| {
        let mut w = std::io::BufWriter::new(f);
        for p in parts {
            w.write_all(p)?;
        }
        w.flush()
    })?;
    Ok(())
}

fn f32s(v: impl IntoIterator<Item = f32>) -> Vec<u8> {
    v.into_iter().flat_map(f32::to_le_bytes).collect()
}

pub fn write_mesh(path: &Path, mesh: &Mesh) -> Result<(), BenchError> {
    let pos = f32s(mesh.positions.iter().flat_map(|p| p.to_array()));
    let idx: Vec<u8> = mesh.triangles.iter().flat_map(|t| t.v).flat_map(u32::to_le_bytes).collect();
    let nv = (mesh.positions.len() as u32).to_le_bytes();
    let nt = (mesh.triangles.len() as u32).to_le_bytes();
    write_file(path, &[b"PNDMESH1", &nv, &nt, &pos, &idx])
}

pub fn write_rays(path: &Path, set: &RaySet) -> Result<(), BenchError> {
    let o = f32s(set.rays.iter().flat_map(|r| r.origin.to_array()));
    let d = f32s(set.rays.iter().flat_map(|r| r.direction.to_array()));
    let t = f32s(set.tmax.iter().copied());
    write_file(path, &[b"PNDRAYS1", &(set.kind as u32).to_le_bytes(), &(set.rays.len() as u32).to_le_bytes(), &o, &d, &t])
}

pub fn write_hits(path: &Path, h: &Hits) -> Result<(), BenchError> {
    let p: Vec<u8> = h.prim.iter().flat_map(|v| v.to_le_bytes()).collect();
    let t = f32s(h.t.iter().copied());
    write_file(path, &[b"PNDHITS1", &(h.prim.len() as u32).to_le_bytes(), &p, &t])
}

fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg").unwrap_or_default().split_whitespace().take(3).collect::<Vec<_>>().join(" ")
}

fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    if s.is_empty() { f64::NAN } else { s[s.len() / 2] }
}

/// Runs the subcommand: builds each mesh's BVH, generates and times its ray sets, writes the
/// files and raytrace.json, and prints a table (stdout).
pub fn run(args: &RaytraceArgs) -> Result<(), BenchError> {
    let names: Vec<String> = args.meshes.clone().unwrap_or_else(|| MESHES.iter().map(|s| s.to_string()).collect());
    std::fs::create_dir_all(&args.data).map_err(crate::error::io(&args.data))?;
    let repeats = args.repeats.max(1);
    let mut json = Vec::new();
    println!("# pnd-bench raytrace: render::bvh::Accel (obvhs CwBvh, medium build, watertight test), 1 thread");
    println!("# load average at start: {}", load_average());
    println!("mesh,triangles,build_s,kind,rays,hits,best_s,median_s,best_mrays_s,median_mrays_s,best_cpu_s,cpu_mrays_s,load_avg");
    for name in &names {
        let bm = bench_mesh(name)?;
        let t0 = Instant::now();
        let accel = Accel::build(std::slice::from_ref(&bm.mesh));
        let build = t0.elapsed().as_secs_f64();
        let sets = ray_sets(&bm, &accel);
        if !args.no_write {
            write_mesh(&args.data.join(format!("{name}.mesh")), &bm.mesh)?;
        }
        // The shadow set once more as closest-hit queries: what any-hit early exit saves.
        let runs = sets.iter().map(|s| (s, false)).chain(std::iter::once((&sets[2], true)));
        for (set, closest) in runs {
            let kind = if closest { "shadow_closest_hit" } else { KINDS[set.kind] };
            let (mut secs, mut cpu) = (Vec::new(), Vec::new());
            let mut count = 0;
            // One untimed warm-up pass (caches, page faults of the BVH).
            let _ = timed_pass(&accel, set, closest);
            for _ in 0..repeats {
                let p = timed_pass(&accel, set, closest);
                secs.push(p.wall);
                cpu.push(p.cpu);
                count = p.hits;
            }
            let best = secs.iter().copied().fold(f64::INFINITY, f64::min);
            let best_cpu = cpu.iter().copied().fold(f64::INFINITY, f64::min);
            let med = median(&secs);
            let n = set.rays.len();
            let load = load_average();
            println!(
                "{name},{},{build:.3},{kind},{n},{count},{best:.4},{med:.4},{:.3},{:.3},{best_cpu:.4},{:.3},{load}",
                bm.mesh.triangles.len(),
                n as f64 / best / 1e6,
                n as f64 / med / 1e6,
                n as f64 / best_cpu / 1e6
            );
            if !args.no_write && !closest {
                write_rays(&args.data.join(format!("{name}_{kind}.rays")), set)?;
                write_hits(&args.data.join(format!("{name}_{kind}.hits")), &hits(&accel, &bm.mesh, set))?;
            }
            json.push(serde_json::json!({
                "mesh": name, "triangles": bm.mesh.triangles.len(), "build_s": build, "kind": kind,
                "rays": n, "hits": count, "seconds": secs, "cpu_seconds": cpu, "best_s": best, "median_s": med,
                "best_cpu_s": best_cpu, "cpu_mrays_s": n as f64 / best_cpu / 1e6,
                "best_mrays_s": n as f64 / best / 1e6, "median_mrays_s": n as f64 / med / 1e6, "load_avg": load,
            }));
        }
    }
    let path = args.data.join("raytrace.json");
    let text = serde_json::to_string_pretty(&json)?;
    write_file(&path, &[text.as_bytes()])?;
    println!("# load average at end: {}", load_average());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn anchor_mesh_has_the_anchor_triangle_count() {
        assert_eq!(anchor().mesh.triangles.len(), 16_130);
        assert_eq!(terrain().mesh.triangles.len(), 199_712);
    }

    #[test]
    fn written_files_have_the_documented_layout() {
        let bm = anchor();
        let accel = Accel::build(std::slice::from_ref(&bm.mesh));
        let dir = tempfile::tempdir().unwrap();
        let sets = ray_sets(&bm, &accel);
        assert_eq!(sets[0].rays.len(), (WIDTH * HEIGHT) as usize);
        assert!(sets[1].rays.len() > sets[0].rays.len() / 2, "most camera rays hit the plane or sphere");
        let p = dir.path().join("a.rays");
        write_rays(&p, &sets[2]).unwrap();
        let bytes = std::fs::read(&p).unwrap();
        assert_eq!(bytes.len(), 16 + sets[2].rays.len() * 28);
        let h = hits(&accel, &bm.mesh, &sets[0]);
        let hit = h.prim.iter().position(|&p| p >= 0).unwrap();
        let r = sets[0].rays[hit];
        let [a, b, c] = bm.mesh.triangles[h.prim[hit] as usize].v.map(|i| bm.mesh.positions[i as usize]);
        let p = r.at(h.t[hit]);
        // The hit point lies in the plane of the reported triangle.
        let n = (b - a).cross(c - a).normalize();
        assert!((p - a).dot(n).abs() < 1e-4);
    }
}
