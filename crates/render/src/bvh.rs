//! Triangle geometry and its acceleration structure: an 8-wide compressed-wide BVH from `obvhs`
//! with our own watertight ray–triangle test, closest-hit and shadow (any-hit) queries, and the
//! construction of a [`SurfaceInteraction`] from a hit.

use std::time::Duration;

use glam::{UVec2, Vec2, Vec3, Vec3A};
use obvhs::{Boundable, BvhBuildParams, aabb::Aabb, cwbvh::CwBvh, cwbvh::builder::build_cwbvh};

use crate::geometry::{Frame, Ray, SurfaceInteraction};
use crate::scene::Mesh;

/// A closest hit: distance, triangle (in [`Accel`] order) and barycentrics of vertices 1 and 2.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    pub t: f32,
    pub prim: u32,
    pub b1: f32,
    pub b2: f32,
}

/// Calls the const-generic method `$recv.$f::<KX, KY, KZ>(args…)` for the axis permutation
/// `$k` of a [`WatertightRay`]: one of the six (`kz` the dominant axis, `kx`, `ky` the other two
/// in either order). Matching once per ray lets the whole traversal, with the triangle test
/// inlined, be compiled for each permutation.
macro_rules! by_permutation {
    ($k:expr, $recv:ident . $f:ident ( $($arg:expr),* $(,)? )) => {
        match $k {
            [1, 2, 0] => $recv.$f::<1, 2, 0>($($arg),*),
            [2, 1, 0] => $recv.$f::<2, 1, 0>($($arg),*),
            [2, 0, 1] => $recv.$f::<2, 0, 1>($($arg),*),
            [0, 2, 1] => $recv.$f::<0, 2, 1>($($arg),*),
            [0, 1, 2] => $recv.$f::<0, 1, 2>($($arg),*),
            _ => $recv.$f::<1, 0, 2>($($arg),*),
        }
    };
}

/// Per-ray constants of the watertight test (Woop, Benthin, Wald 2013, "Watertight
/// Ray/Triangle Intersection", JCGT 2(1), Fig. 1): the axis permutation making `kz` the
/// dominant direction axis, and the shear taking the direction to +z.
#[derive(Clone, Copy, Debug)]
pub struct WatertightRay {
    origin: Vec3,
    k: [usize; 3],
    shear: Vec3,
}

impl WatertightRay {
    pub fn new(origin: Vec3, d: Vec3) -> Self {
        let a = d.abs();
        let kz = if a.x > a.y {
            if a.x > a.z { 0 } else { 2 }
        } else if a.y > a.z {
            1
        } else {
            2
        };
        let mut kx = (kz + 1) % 3;
        let mut ky = (kx + 1) % 3;
        if d[kz] < 0.0 {
            std::mem::swap(&mut kx, &mut ky);
        }
        let shear = Vec3::new(d[kx] / d[kz], d[ky] / d[kz], 1.0 / d[kz]);
        WatertightRay { origin, k: [kx, ky, kz], shear }
    }

    /// The hit distance in `(tmin, tmax)` and the barycentrics `(b0, b1, b2)`, or `None`.
    /// Edge functions that round to exactly zero are recomputed in f64 (paper, Sec. 3), which
    /// makes shared edges watertight.
    #[inline]
    pub fn intersect(&self, v0: Vec3, v1: Vec3, v2: Vec3, tmin: f32, tmax: f32) -> Option<(f32, [f32; 3])> {
        by_permutation!(self.k, self.intersect_k(v0, v1, v2, tmin, tmax))
    }

    /// [`WatertightRay::intersect`] for the axis permutation `[KX, KY, KZ]` (which must be
    /// `self.k`) known at compile time: the nine permuted component reads are then plain field
    /// reads instead of runtime `Vec3` indexing (a third of the test's instructions), with the
    /// same arithmetic in the same order, hence the same bits.
    #[inline(always)]
    fn intersect_k<const KX: usize, const KY: usize, const KZ: usize>(
        &self,
        v0: Vec3,
        v1: Vec3,
        v2: Vec3,
        tmin: f32,
        tmax: f32,
    ) -> Option<(f32, [f32; 3])> {
        debug_assert_eq!(self.k, [KX, KY, KZ]);
        let (sx, sy, sz) = (self.shear.x, self.shear.y, self.shear.z);
        let a = v0 - self.origin;
        let b = v1 - self.origin;
        let c = v2 - self.origin;
        let ax = a[KX] - sx * a[KZ];
        let ay = a[KY] - sy * a[KZ];
        let bx = b[KX] - sx * b[KZ];
        let by = b[KY] - sy * b[KZ];
        let cx = c[KX] - sx * c[KZ];
        let cy = c[KY] - sy * c[KZ];
        let mut u = cx * by - cy * bx;
        let mut v = ax * cy - ay * cx;
        let mut w = bx * ay - by * ax;
        if u == 0.0 || v == 0.0 || w == 0.0 {
            let e = |px: f32, py: f32, qx: f32, qy: f32| (px as f64 * qy as f64 - py as f64 * qx as f64) as f32;
            u = e(cx, cy, bx, by);
            v = e(ax, ay, cx, cy);
            w = e(bx, by, ax, ay);
        }
        if (u < 0.0 || v < 0.0 || w < 0.0) && (u > 0.0 || v > 0.0 || w > 0.0) {
            return None;
        }
        let det = u + v + w;
        if det == 0.0 {
            return None;
        }
        let t_scaled = u * sz * a[KZ] + v * sz * b[KZ] + w * sz * c[KZ];
        let t = t_scaled / det;
        if !(t > tmin && t < tmax) {
            return None;
        }
        let inv = 1.0 / det;
        Some((t, [u * inv, v * inv, w * inv]))
    }
}

/// A triangle's bounding box padded outward, the primitive the BVH is built over.
///
/// obvhs's slab test with rounded reciprocal directions (and its quantised 8-wide boxes) can
/// miss a ray that touches a box exactly at its boundary, which is where rays aimed at mesh
/// vertices and edges hit; padding every box by 2⁻¹⁶ of its largest coordinate magnitude (plus
/// 10⁻⁶) makes traversal conservative, and the exact watertight test decides the hit (after
/// Ize 2013, "Robust BVH Ray Traversal", which pads the slab distances instead).
#[derive(Debug)]
struct PaddedTri(Aabb);

impl Boundable for PaddedTri {
    fn aabb(&self) -> Aabb {
        self.0
    }
}

fn padded_bounds(p: &[Vec3; 3]) -> PaddedTri {
    let lo = p[0].min(p[1]).min(p[2]);
    let hi = p[0].max(p[1]).max(p[2]);
    let pad = Vec3::splat(1.5e-5 * lo.abs().max(hi.abs()).max_element() + 1e-6);
    PaddedTri(Aabb::new(Vec3A::from(lo - pad), Vec3A::from(hi + pad)))
}

/// Scene triangles in BVH order with the acceleration structure over them.
#[derive(Debug)]
pub struct Accel {
    bvh: Option<CwBvh>,
    /// Vertex positions per triangle, in BVH leaf order (`bvh.primitive_indices` applied).
    tris: Vec<[Vec3; 3]>,
    /// (mesh, triangle) for each entry of `tris`.
    refs: Vec<(u32, u32)>,
    bounds: (Vec3, Vec3),
    /// Triangles left out for a vertex beyond [`crate::limits::MAX_COORDINATE`].
    left_out: usize,
}

impl Accel {
    /// Builds the BVH over all triangles of `meshes` (`BvhBuildParams::medium_build`, over padded
    /// triangle boxes, see `PaddedTri`). Triangles with non-finite vertices are left out, and so
    /// are triangles with a coordinate beyond [`crate::limits::MAX_COORDINATE`] (counted by
    /// [`Accel::left_out`]), on which the BVH builder would overflow.
    pub fn build(meshes: &[Mesh]) -> Self {
        Self::build_with(meshes, BvhBuildParams::medium_build())
    }

    pub fn build_with(meshes: &[Mesh], params: BvhBuildParams) -> Self {
        let mut input = Vec::new();
        let mut refs_in = Vec::new();
        let mut left_out = 0;
        let (mut lo, mut hi) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
        for (mi, mesh) in meshes.iter().enumerate() {
            for (ti, tri) in mesh.triangles.iter().enumerate() {
                let Some(p) = tri.v.iter().map(|&i| mesh.positions.get(i as usize).copied()).collect::<Option<Vec<_>>>() else {
                    continue;
                };
                if !p.iter().all(|v| v.is_finite()) {
                    continue;
                }
                if !p.iter().all(|v| crate::limits::within_limit(*v)) {
                    left_out += 1;
                    continue;
                }
                for v in &p {
                    lo = lo.min(*v);
                    hi = hi.max(*v);
                }
                input.push([p[0], p[1], p[2]]);
                refs_in.push((mi as u32, ti as u32));
            }
        }
        if input.is_empty() {
            return Accel { bvh: None, tris: Vec::new(), refs: Vec::new(), bounds: (Vec3::ZERO, Vec3::ZERO), left_out };
        }
        let boxes: Vec<PaddedTri> = input.iter().map(padded_bounds).collect();
        let mut build_time = Duration::ZERO;
        let bvh = build_cwbvh(&boxes, params, &mut build_time);
        let tris = bvh.primitive_indices.iter().map(|&i| input[i as usize]).collect();
        let refs = bvh.primitive_indices.iter().map(|&i| refs_in[i as usize]).collect();
        Accel { bvh: Some(bvh), tris, refs, bounds: (lo, hi), left_out }
    }

    pub fn triangle_count(&self) -> usize {
        self.tris.len()
    }

    /// Triangles left out because a vertex lies beyond [`crate::limits::MAX_COORDINATE`].
    pub fn left_out(&self) -> usize {
        self.left_out
    }

    /// Axis-aligned bounds of all triangles (zero for an empty scene).
    pub fn bounds(&self) -> (Vec3, Vec3) {
        self.bounds
    }

    /// The closest hit with `t < tmax`.
    pub fn intersect(&self, ray: &Ray, tmax: f32) -> Option<Hit> {
        let bvh = self.bvh.as_ref()?;
        let wt = WatertightRay::new(ray.origin, ray.direction);
        #[cfg(target_arch = "x86_64")]
        if crate::cpu::has_x86_64_v3() {
            // SAFETY: the CPU has every feature `intersect_v3` is compiled for (checked above).
            return unsafe { self.intersect_v3(bvh, &wt, ray, tmax) };
        }
        by_permutation!(wt.k, self.intersect_k(bvh, &wt, ray, tmax))
    }

    /// [`Accel::intersect`]'s traversal compiled for x86-64-v3 (AVX2, FMA, BMI, POPCNT, LZCNT).
    ///
    /// # Safety
    /// The CPU must have those features ([`crate::cpu::has_x86_64_v3`]).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx,avx2,fma,bmi1,bmi2,lzcnt,popcnt")]
    unsafe fn intersect_v3(&self, bvh: &CwBvh, wt: &WatertightRay, ray: &Ray, tmax: f32) -> Option<Hit> {
        by_permutation!(wt.k, self.intersect_k(bvh, wt, ray, tmax))
    }

    /// Closest-hit traversal with the triangle test of permutation `[KX, KY, KZ]`: obvhs's
    /// `CwBvh::ray_traverse` written out with its `traverse!` macro (the same node order and
    /// tests), so that it is inlined into its caller, [`Accel::intersect_v3`] included.
    #[inline(always)]
    fn intersect_k<const KX: usize, const KY: usize, const KZ: usize>(
        &self,
        bvh: &CwBvh,
        wt: &WatertightRay,
        ray: &Ray,
        tmax: f32,
    ) -> Option<Hit> {
        let mut best: Option<Hit> = None;
        let mut r = obvhs::ray::Ray::new(Vec3A::from(ray.origin), Vec3A::from(ray.direction), 0.0, tmax);
        let mut state = bvh.new_traversal(r.direction);
        let mut node;
        obvhs::traverse!(bvh, node, state, node.intersect_ray(&r, state.oct_inv4), {
            let id = state.primitive_id as usize;
            let [v0, v1, v2] = self.tris[id];
            // A hit is closer than `r.tmax`, which then shrinks to it.
            if let Some((t, b)) = wt.intersect_k::<KX, KY, KZ>(v0, v1, v2, 0.0, r.tmax) {
                best = Some(Hit { t, prim: id as u32, b1: b[1], b2: b[2] });
                r.tmax = t;
            }
        });
        best
    }

    /// Whether anything lies on the ray in `(0, tmax)` (early-out traversal).
    pub fn occluded(&self, ray: &Ray, tmax: f32) -> bool {
        let Some(bvh) = self.bvh.as_ref() else { return false };
        let wt = WatertightRay::new(ray.origin, ray.direction);
        #[cfg(target_arch = "x86_64")]
        if crate::cpu::has_x86_64_v3() {
            // SAFETY: the CPU has every feature `occluded_v3` is compiled for (checked above).
            return unsafe { self.occluded_v3(bvh, &wt, ray, tmax) };
        }
        by_permutation!(wt.k, self.occluded_k(bvh, &wt, ray, tmax))
    }

    /// [`Accel::occluded`]'s traversal compiled for x86-64-v3.
    ///
    /// # Safety
    /// The CPU must have those features ([`crate::cpu::has_x86_64_v3`]).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx,avx2,fma,bmi1,bmi2,lzcnt,popcnt")]
    unsafe fn occluded_v3(&self, bvh: &CwBvh, wt: &WatertightRay, ray: &Ray, tmax: f32) -> bool {
        by_permutation!(wt.k, self.occluded_k(bvh, wt, ray, tmax))
    }

    /// Any-hit traversal (obvhs's `CwBvh::ray_traverse_miss` written out, stopping at the first
    /// hit) with the triangle test of permutation `[KX, KY, KZ]`.
    #[inline(always)]
    fn occluded_k<const KX: usize, const KY: usize, const KZ: usize>(
        &self,
        bvh: &CwBvh,
        wt: &WatertightRay,
        ray: &Ray,
        tmax: f32,
    ) -> bool {
        let r = obvhs::ray::Ray::new(Vec3A::from(ray.origin), Vec3A::from(ray.direction), 0.0, tmax);
        let mut state = bvh.new_traversal(r.direction);
        let mut node;
        let mut occluded = false;
        'outer: {
            obvhs::traverse!(bvh, node, state, node.intersect_ray(&r, state.oct_inv4), {
                let [v0, v1, v2] = self.tris[state.primitive_id as usize];
                if wt.intersect_k::<KX, KY, KZ>(v0, v1, v2, 0.0, r.tmax).is_some() {
                    occluded = true;
                    break 'outer;
                }
            });
        }
        occluded
    }

    /// The surface interaction at `hit` (pbrt-v4 `Triangle::InteractionFromIntersection`):
    /// ∂p/∂u, ∂p/∂v from the UV parameterisation (pbrt's default (0,0), (1,0), (1,1) when the
    /// triangle has no UVs or a degenerate one), shading normal interpolated from the corner
    /// normals, geometric normal turned to its side, and the ray-differential footprint. Without
    /// differentials on the ray, ∂n/∂u, ∂n/∂v and the footprint are left zero (nothing reads them
    /// then).
    #[inline(always)]
    pub fn interaction(&self, meshes: &[Mesh], ray: &Ray, hit: &Hit) -> SurfaceInteraction {
        let (mi, ti) = self.refs[hit.prim as usize];
        let mesh = &meshes[mi as usize];
        let tri = &mesh.triangles[ti as usize];
        let [p0, p1, p2] = self.tris[hit.prim as usize];
        let b = [1.0 - hit.b1 - hit.b2, hit.b1, hit.b2];
        let uvs = tri
            .uv
            .and_then(|iu| Some([*mesh.uvs.get(iu[0] as usize)?, *mesh.uvs.get(iu[1] as usize)?, *mesh.uvs.get(iu[2] as usize)?]))
            .unwrap_or([Vec2::ZERO, Vec2::X, Vec2::ONE]);
        let p = p0 * b[0] + p1 * b[1] + p2 * b[2];
        let uv = uvs[0] * b[0] + uvs[1] * b[1] + uvs[2] * b[2];
        let ng_raw = (p0 - p2).cross(p1 - p2);
        let mut ng = ng_raw.normalize_or(Vec3::Z);
        let (duv02, duv12) = (uvs[0] - uvs[2], uvs[1] - uvs[2]);
        let (dp02, dp12) = (p0 - p2, p1 - p2);
        let det = duv02.x * duv12.y - duv02.y * duv12.x;
        let (mut dpdu, mut dpdv) = (Vec3::ZERO, Vec3::ZERO);
        let mut degenerate = det.abs() < 1e-12;
        if !degenerate {
            let inv = 1.0 / det;
            dpdu = (duv12.y * dp02 - duv02.y * dp12) * inv;
            dpdv = (duv02.x * dp12 - duv12.x * dp02) * inv;
            degenerate = dpdu.cross(dpdv).length_squared() <= 0.0 || !dpdu.is_finite() || !dpdv.is_finite();
        }
        if degenerate {
            let f = Frame::from_normal(ng);
            dpdu = f.t;
            dpdv = f.b;
        }
        let (ns, dndu, dndv) = match mesh.normals.get(ti as usize) {
            Some(n) if n.iter().all(|v| v.is_finite()) => {
                let ns = (n[0] * b[0] + n[1] * b[1] + n[2] * b[2]).normalize_or(ng);
                let (dn1, dn2) = (n[0] - n[2], n[1] - n[2]);
                // ∂n/∂u and ∂n/∂v are read only through the ray's differentials.
                if det.abs() < 1e-12 || ray.differentials.is_none() {
                    (ns, Vec3::ZERO, Vec3::ZERO)
                } else {
                    let inv = 1.0 / det;
                    let dndu = (duv12.y * dn1 - duv02.y * dn2) * inv;
                    let dndv = (duv02.x * dn2 - duv12.x * dn1) * inv;
                    if dndu.is_finite() && dndv.is_finite() { (ns, dndu, dndv) } else { (ns, Vec3::ZERO, Vec3::ZERO) }
                }
            }
            _ => (ng, Vec3::ZERO, Vec3::ZERO),
        };
        if ng.dot(ns) < 0.0 {
            ng = -ng;
        }
        let mut si = SurfaceInteraction {
            p,
            n_geometric: ng,
            shading: Frame::from_normal_tangent(ns, dpdu),
            uv,
            dpdu,
            dpdv,
            dndu,
            dndv,
            wo: -ray.direction,
            origin: ray.origin,
            dpdx: Vec3::ZERO,
            dpdy: Vec3::ZERO,
            duvdx: Vec2::ZERO,
            duvdy: Vec2::ZERO,
            has_differentials: false,
            material: tri.material,
            mesh: mi,
            triangle: ti,
        };
        if ray.differentials.is_some() {
            si.compute_differentials(ray);
        }
        si
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn p1_triangles_near_1e19_are_left_out_of_the_bvh_instead_of_panicking_it() {
        let quad = |s: f32| Mesh {
            positions: vec![Vec3::new(-s, -s, 0.0), Vec3::new(s, -s, 0.0), Vec3::new(s, s, 0.0), Vec3::new(-s, s, 0.0)],
            triangles: vec![
                crate::scene::Triangle { v: [0, 1, 2], uv: None, material: 0 },
                crate::scene::Triangle { v: [0, 2, 3], uv: None, material: 0 },
            ],
            ..Mesh::default()
        };
        for s in [1e19, 1e38, 3e38] {
            let a = Accel::build(&[quad(5.0), quad(s)]);
            assert_eq!((a.triangle_count(), a.left_out()), (2, 2), "{s}");
        }
        let a = Accel::build(&[quad(1e15)]);
        assert_eq!((a.triangle_count(), a.left_out()), (2, 0));
    }

    /// The test as it was written before the permutation became a compile-time parameter:
    /// runtime-indexed component reads, otherwise the same arithmetic.
    fn reference_intersect(wt: &WatertightRay, v0: Vec3, v1: Vec3, v2: Vec3, tmax: f32) -> Option<(f32, [f32; 3])> {
        let [kx, ky, kz] = wt.k;
        let (sx, sy, sz) = (wt.shear.x, wt.shear.y, wt.shear.z);
        let (a, b, c) = (v0 - wt.origin, v1 - wt.origin, v2 - wt.origin);
        let (ax, ay) = (a[kx] - sx * a[kz], a[ky] - sy * a[kz]);
        let (bx, by) = (b[kx] - sx * b[kz], b[ky] - sy * b[kz]);
        let (cx, cy) = (c[kx] - sx * c[kz], c[ky] - sy * c[kz]);
        let (mut u, mut v, mut w) = (cx * by - cy * bx, ax * cy - ay * cx, bx * ay - by * ax);
        if u == 0.0 || v == 0.0 || w == 0.0 {
            let e = |px: f32, py: f32, qx: f32, qy: f32| (px as f64 * qy as f64 - py as f64 * qx as f64) as f32;
            (u, v, w) = (e(cx, cy, bx, by), e(ax, ay, cx, cy), e(bx, by, ax, ay));
        }
        if (u < 0.0 || v < 0.0 || w < 0.0) && (u > 0.0 || v > 0.0 || w > 0.0) {
            return None;
        }
        let det = u + v + w;
        if det == 0.0 {
            return None;
        }
        let t = (u * sz * a[kz] + v * sz * b[kz] + w * sz * c[kz]) / det;
        if !(t > 0.0 && t < tmax) {
            return None;
        }
        let inv = 1.0 / det;
        Some((t, [u * inv, v * inv, w * inv]))
    }

    /// The compile-time permutations give exactly the bits of the runtime-indexed test, for
    /// rays of all six permutations aimed at random points, vertices and edge midpoints of
    /// random triangles (hits, misses and the f64 fallback on edges).
    #[test]
    fn permuted_test_is_bit_identical_to_the_runtime_indexed_one() {
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut rnd = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 40) as f32 / (1u64 << 24) as f32 * 2.0 - 1.0
        };
        let (mut seen, mut hits) = (std::collections::HashSet::new(), 0);
        for i in 0..20_000 {
            let v = [Vec3::new(rnd(), rnd(), rnd()), Vec3::new(rnd(), rnd(), rnd()), Vec3::new(rnd(), rnd(), rnd())];
            let target = match i % 4 {
                0 => v[i % 3],
                1 => 0.5 * (v[0] + v[1]),
                _ => v[0] + rnd().abs() * (v[1] - v[0]) + rnd().abs() * (v[2] - v[0]) * 0.5,
            };
            let origin = target + 3.0 * Vec3::new(rnd(), rnd(), rnd());
            let wt = WatertightRay::new(origin, (target - origin).normalize());
            seen.insert(wt.k);
            let got = wt.intersect(v[0], v[1], v[2], 0.0, 10.0);
            let want = reference_intersect(&wt, v[0], v[1], v[2], 10.0);
            let bits = |r: Option<(f32, [f32; 3])>| r.map(|(t, b)| (t.to_bits(), b.map(f32::to_bits)));
            assert_eq!(bits(got), bits(want), "ray {i}");
            hits += got.is_some() as usize;
        }
        assert_eq!(seen.len(), 6, "all six permutations");
        assert!(hits > 5_000, "{hits} hits");
    }

    /// The public queries (the x86-64-v3 copies on a CPU that has its features) find the same
    /// hits, bit for bit, as the baseline code path, on closest-hit and any-hit rays through a
    /// sphere and a plane.
    #[test]
    fn dispatched_queries_equal_the_baseline_path() {
        let meshes = [
            crate::testing::uv_sphere(Vec3::new(0.0, 0.0, 1.0), 1.0, 24, 48, 0),
            crate::testing::quad(Vec3::new(-3.0, -3.0, 0.0), Vec3::new(6.0, 0.0, 0.0), Vec3::new(0.0, 6.0, 0.0), 0),
        ];
        let accel = Accel::build(&meshes);
        let bvh = accel.bvh.as_ref().unwrap();
        let mut hits = 0;
        for i in 0..4000 {
            let (a, b) = ((i as f32 * 0.618_034).fract(), (i as f32 * 0.414_214).fract());
            let origin = Vec3::new(4.0 * a - 2.0, -5.0 + 3.0 * b, 0.5 + 3.0 * a * b);
            let target = Vec3::new(2.0 * b - 1.0, 2.0 * a - 1.0, 2.0 * (a + b) - 1.5);
            let ray = Ray::new(origin, (target - origin).normalize());
            let wt = WatertightRay::new(ray.origin, ray.direction);
            let tmax = if i % 3 == 0 { 4.0 } else { f32::INFINITY };
            let baseline = by_permutation!(wt.k, accel.intersect_k(bvh, &wt, &ray, tmax));
            let got = accel.intersect(&ray, tmax);
            let bits = |h: Option<Hit>| h.map(|h| (h.t.to_bits(), h.prim, h.b1.to_bits(), h.b2.to_bits()));
            assert_eq!(bits(got), bits(baseline), "ray {i}");
            assert_eq!(accel.occluded(&ray, tmax), by_permutation!(wt.k, accel.occluded_k(bvh, &wt, &ray, tmax)), "ray {i}");
            hits += got.is_some() as usize;
        }
        assert!(hits > 1000, "{hits} hits");
    }

    #[test]
    fn watertight_test_hits_inside_and_misses_outside() {
        let wt = WatertightRay::new(Vec3::new(0.25, 0.25, 1.0), -Vec3::Z);
        let (t, b) = wt.intersect(Vec3::ZERO, Vec3::X, Vec3::Y, 0.0, 10.0).unwrap();
        assert!((t - 1.0).abs() < 1e-6);
        assert!((b[1] - 0.25).abs() < 1e-6 && (b[2] - 0.25).abs() < 1e-6);
        let wt = WatertightRay::new(Vec3::new(0.75, 0.75, 1.0), -Vec3::Z);
        assert!(wt.intersect(Vec3::ZERO, Vec3::X, Vec3::Y, 0.0, 10.0).is_none());
    }
}
