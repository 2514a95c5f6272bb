//! Triangle geometry and its acceleration structure: an 8-wide compressed-wide BVH from `obvhs`
//! traversed by its `traverse!` macro with our own node test (obvhs's slab test without its
//! per-child branches) and our own watertight ray–triangle test on the triangles of a node's
//! hit leaves eight at a time (SoA blocks), closest-hit and shadow (any-hit) queries, and the
//! construction of a [`SurfaceInteraction`] from a hit.

use std::time::Duration;

use glam::{UVec2, Vec2, Vec3, Vec3A};
use obvhs::{Boundable, BvhBuildParams, aabb::Aabb, cwbvh::CwBvh, cwbvh::builder::build_cwbvh, cwbvh::node::CwBvhNode};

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
/// in either order), so that the scalar triangle test is compiled for each.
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
    #[inline(always)]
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

/// Eight triangles, structure of arrays: `v[3 * i + axis][lane]` is coordinate `axis` of
/// vertex `i` of the triangle in `lane`. [`TriBlock::closest`] and [`TriBlock::any`] run the
/// watertight test on all eight lanes at once, written as loops over the lanes that the
/// compiler turns into SSE (baseline) or AVX (the v3 copies) instructions: the same IEEE
/// operations in the same order per lane as [`WatertightRay::intersect_k`] (Rust never
/// contracts them into FMAs), so the same bits; a lane whose f32 edge function is exactly zero
/// is handed to [`WatertightRay::intersect`] itself for its f64 recomputation.
#[derive(Clone, Copy, Debug, Default)]
#[repr(C, align(32))]
struct TriBlock {
    v: [[f32; 8]; 9],
}

/// What the eight-lane test leaves for the caller: per lane, the edge functions, the
/// determinant and the distance, and the masks of lanes that hit (`hit`, below `tmax`, f32
/// edges all non-zero) and of lanes that need the f64 recomputation (`exact`).
struct LaneHits {
    u: [f32; 8],
    v: [f32; 8],
    w: [f32; 8],
    det: [f32; 8],
    t: [f32; 8],
    hit: u32,
    exact: u32,
}

impl TriBlock {
    fn set(&mut self, lane: usize, tri: [Vec3; 3]) {
        for (i, p) in tri.iter().enumerate() {
            for axis in 0..3 {
                self.v[3 * i + axis][lane] = p[axis];
            }
        }
    }

    #[inline(always)]
    fn get(&self, lane: usize) -> [Vec3; 3] {
        let p = |i: usize| Vec3::new(self.v[3 * i][lane], self.v[3 * i + 1][lane], self.v[3 * i + 2][lane]);
        [p(0), p(1), p(2)]
    }

    /// [`WatertightRay::intersect_k`]'s f32 part on all eight lanes, `tmin` = 0; only lanes in
    /// `lanes` count. The axis permutation only picks which rows are read, so it stays a
    /// run-time value here (one copy of the traversal instead of six).
    #[inline(always)]
    fn test(&self, wt: &WatertightRay, lanes: u32, tmax: f32) -> LaneHits {
        let (sx, sy, sz) = (wt.shear.x, wt.shear.y, wt.shear.z);
        let [kx, ky, kz] = wt.k;
        let (ox, oy, oz) = (wt.origin[kx], wt.origin[ky], wt.origin[kz]);
        let row = |i: usize, k: usize| &self.v[3 * i + k];
        let (v0x, v0y, v0z) = (row(0, kx), row(0, ky), row(0, kz));
        let (v1x, v1y, v1z) = (row(1, kx), row(1, ky), row(1, kz));
        let (v2x, v2y, v2z) = (row(2, kx), row(2, ky), row(2, kz));
        let mut h = LaneHits { u: [0.0; 8], v: [0.0; 8], w: [0.0; 8], det: [0.0; 8], t: [0.0; 8], hit: 0, exact: 0 };
        let (mut hit, mut exact) = ([0u32; 8], [0u32; 8]);
        // Branch-free (`&`, `|` on the comparisons), so that the loop vectorises.
        for l in 0..8 {
            let (az, bz, cz) = (v0z[l] - oz, v1z[l] - oz, v2z[l] - oz);
            let ax = (v0x[l] - ox) - sx * az;
            let ay = (v0y[l] - oy) - sy * az;
            let bx = (v1x[l] - ox) - sx * bz;
            let by = (v1y[l] - oy) - sy * bz;
            let cx = (v2x[l] - ox) - sx * cz;
            let cy = (v2y[l] - oy) - sy * cz;
            let u = cx * by - cy * bx;
            let vv = ax * cy - ay * cx;
            let w = bx * ay - by * ax;
            let det = u + vv + w;
            let t = (u * sz * az + vv * sz * bz + w * sz * cz) / det;
            let outside = ((u < 0.0) | (vv < 0.0) | (w < 0.0)) & ((u > 0.0) | (vv > 0.0) | (w > 0.0));
            exact[l] = ((u == 0.0) | (vv == 0.0) | (w == 0.0)) as u32;
            hit[l] = (!outside & (det != 0.0) & (t > 0.0) & (t < tmax)) as u32;
            h.u[l] = u;
            h.v[l] = vv;
            h.w[l] = w;
            h.det[l] = det;
            h.t[l] = t;
        }
        for l in 0..8 {
            h.hit |= hit[l] << l;
            h.exact |= exact[l] << l;
        }
        h.exact &= lanes;
        h.hit &= lanes & !h.exact;
        h
    }

    /// The closest hit below `tmax` among the triangles of `lanes`: its lane, distance and
    /// barycentrics, the highest lane among equal distances (the first the traversal's
    /// one-at-a-time order, highest bit first, would accept).
    #[inline(always)]
    fn closest(&self, wt: &WatertightRay, lanes: u32, tmax: f32) -> Option<(u32, f32, [f32; 3])> {
        let h = self.test(wt, lanes, tmax);
        let mut best: Option<(u32, f32, [f32; 3])> = None;
        let mut m = h.hit | h.exact;
        while m != 0 {
            let l = 31 - m.leading_zeros();
            m &= !(1 << l);
            let tmax = best.map_or(tmax, |b| b.1);
            let found = if h.exact & (1 << l) != 0 {
                let [v0, v1, v2] = self.get(l as usize);
                wt.intersect(v0, v1, v2, 0.0, tmax)
            } else if h.t[l as usize] < tmax {
                let (i, inv) = (l as usize, 1.0 / h.det[l as usize]);
                Some((h.t[i], [h.u[i] * inv, h.v[i] * inv, h.w[i] * inv]))
            } else {
                None
            };
            if let Some((t, b)) = found {
                best = Some((l, t, b));
            }
        }
        best
    }

    /// Whether any triangle of `lanes` is hit below `tmax`.
    #[inline(always)]
    fn any(&self, wt: &WatertightRay, lanes: u32, tmax: f32) -> bool {
        let h = self.test(wt, lanes, tmax);
        if h.hit != 0 {
            return true;
        }
        let mut m = h.exact;
        while m != 0 {
            let l = m.trailing_zeros();
            m &= m - 1;
            let [v0, v1, v2] = self.get(l as usize);
            if wt.intersect(v0, v1, v2, 0.0, tmax).is_some() {
                return true;
            }
        }
        false
    }
}

/// obvhs's `CwBvhNode::intersect_ray` (its SSE `intersect_ray_simd`: the slab test of a node's
/// eight quantised child boxes, Ylitie et al. 2017) with the same f32 operations in the same
/// order, `_mm_max_ps`/`_mm_min_ps` semantics included (the second operand when either is
/// NaN), hence the same hit mask. obvhs tests each child's hit bit with a branch, which
/// mispredicts on incoherent rays (bounce and shadow rays); here the mask is put together
/// without branches and the eight children are one loop that vectorises (8-wide in the v3
/// copies). A test compares the two on every node of a BVH.
#[inline(always)]
fn node_hits(node: &CwBvhNode, ray: &obvhs::ray::Ray, oct_inv4: u32) -> u32 {
    /// obvhs's `cwbvh::node::EPSILON`, the least entry distance of a child box.
    const EPSILON: f32 = 0.0001;
    let max = |a: f32, b: f32| if a > b { a } else { b };
    let min = |a: f32, b: f32| if a < b { a } else { b };
    let dir = node.compute_extent() * ray.inv_direction;
    let org = (Vec3A::from(node.p) - ray.origin) * ray.inv_direction;
    let near_far = |neg: bool, lo: &[u8; 8], hi: &[u8; 8]| if neg { (*hi, *lo) } else { (*lo, *hi) };
    let (x0, x1) = near_far(ray.direction.x < 0.0, &node.child_min_x, &node.child_max_x);
    let (y0, y1) = near_far(ray.direction.y < 0.0, &node.child_min_y, &node.child_max_y);
    let (z0, z1) = near_far(ray.direction.z < 0.0, &node.child_min_z, &node.child_max_z);
    let mut hit = [0u32; 8];
    for i in 0..8 {
        let tmin_x = x0[i] as f32 * dir.x + org.x;
        let tmax_x = x1[i] as f32 * dir.x + org.x;
        let tmin_y = y0[i] as f32 * dir.y + org.y;
        let tmax_y = y1[i] as f32 * dir.y + org.y;
        let tmin_z = z0[i] as f32 * dir.z + org.z;
        let tmax_z = z1[i] as f32 * dir.z + org.z;
        let tmin = max(max(tmin_x, max(tmin_y, tmin_z)), EPSILON);
        let tmax = min(min(tmax_x, min(tmax_y, tmax_z)), ray.tmax);
        hit[i] = (tmin <= tmax) as u32;
    }
    let (child_bits, bit_index) = node.get_child_and_index_bits(oct_inv4);
    let mut mask = 0;
    for (i, h) in hit.iter().enumerate() {
        let byte = |x: u64| ((x >> (8 * i)) & 0xff) as u32;
        mask |= h.wrapping_neg() & (byte(child_bits) << byte(bit_index));
    }
    mask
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
    /// The BVH, each node's `primitive_base_idx` rewritten to the first slot of its triangles in
    /// `blocks` (a multiple of 8; see [`TriBlock`]).
    bvh: Option<CwBvh>,
    /// Vertex positions in SoA blocks of eight slots: each node's triangles in BVH leaf order
    /// (`bvh.primitive_indices` applied), from a block boundary on; unused slots are zero.
    blocks: Vec<TriBlock>,
    /// (mesh, triangle) for each slot of `blocks` (`(u32::MAX, u32::MAX)` for an unused one).
    refs: Vec<(u32, u32)>,
    /// Triangles in the BVH.
    count: usize,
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
            let (blocks, refs) = (Vec::new(), Vec::new());
            return Accel { bvh: None, blocks, refs, count: 0, bounds: (Vec3::ZERO, Vec3::ZERO), left_out };
        }
        let boxes: Vec<PaddedTri> = input.iter().map(padded_bounds).collect();
        let mut build_time = Duration::ZERO;
        let mut bvh = build_cwbvh(&boxes, params, &mut build_time);
        // Each node's leaf triangles are the primitives `primitive_base_idx + 0..n` (n ≤ 24, the
        // bits of the low 24 of its hit mask); they move to slots starting at a block boundary, so
        // that the triangles of a node's hit leaves are tested eight at a time.
        let (mut blocks, mut refs) = (Vec::new(), Vec::new());
        for node in &mut bvh.nodes {
            let n = (0..8)
                .filter(|&c| node.child_meta[c] != 0 && node.imask & (1 << c) == 0)
                .map(|c| (node.child_meta[c] & 31) as u32 + (node.child_meta[c] >> 5).count_ones())
                .max()
                .unwrap_or(0);
            let first = refs.len() as u32;
            for k in 0..n.div_ceil(8) * 8 {
                let slot = refs.len();
                if slot % 8 == 0 {
                    blocks.push(TriBlock::default());
                }
                let Some(&i) = bvh.primitive_indices.get((node.primitive_base_idx + k) as usize).filter(|_| k < n) else {
                    refs.push((u32::MAX, u32::MAX));
                    continue;
                };
                blocks[slot / 8].set(slot % 8, input[i as usize]);
                refs.push(refs_in[i as usize]);
            }
            node.primitive_base_idx = first;
        }
        let count = input.len();
        debug_assert_eq!(refs.iter().filter(|r| r.0 != u32::MAX).count(), count);
        Accel { bvh: Some(bvh), blocks, refs, count, bounds: (lo, hi), left_out }
    }

    pub fn triangle_count(&self) -> usize {
        self.count
    }

    /// The vertices of the triangle in slot `slot`.
    #[inline(always)]
    fn triangle(&self, slot: u32) -> [Vec3; 3] {
        self.blocks[slot as usize / 8].get(slot as usize % 8)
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
    #[inline(always)]
    pub fn intersect(&self, ray: &Ray, tmax: f32) -> Option<Hit> {
        let bvh = self.bvh.as_ref()?;
        let wt = WatertightRay::new(ray.origin, ray.direction);
        #[cfg(target_arch = "x86_64")]
        if pnd_format::cpu::has_x86_64_v3() {
            // SAFETY: the CPU has every feature `intersect_v3` is compiled for (checked above).
            return unsafe { self.intersect_v3(bvh, &wt, ray, tmax) };
        }
        self.intersect_baseline(bvh, &wt, ray, tmax)
    }

    /// [`Accel::intersect`]'s traversal for the x86-64 baseline, kept out of line so that the
    /// dispatch inlines into its callers (the path loop's v3 copy among them).
    #[inline(never)]
    fn intersect_baseline(&self, bvh: &CwBvh, wt: &WatertightRay, ray: &Ray, tmax: f32) -> Option<Hit> {
        self.traverse_closest(bvh, wt, ray, tmax)
    }

    /// [`Accel::intersect`]'s traversal compiled for x86-64-v3 (AVX2, FMA, BMI, POPCNT, LZCNT).
    ///
    /// # Safety
    /// The CPU must have those features ([`pnd_format::cpu::has_x86_64_v3`]).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx,avx2,fma,bmi1,bmi2,lzcnt,popcnt")]
    unsafe fn intersect_v3(&self, bvh: &CwBvh, wt: &WatertightRay, ray: &Ray, tmax: f32) -> Option<Hit> {
        self.traverse_closest(bvh, wt, ray, tmax)
    }

    /// Closest-hit traversal: obvhs's `CwBvh::ray_traverse` written out with its `traverse!`
    /// macro (the same node order and tests), so that it is inlined into its caller,
    /// [`Accel::intersect_v3`] included, with [`TriBlock::closest`] as the leaf test.
    #[inline(always)]
    fn traverse_closest(&self, bvh: &CwBvh, wt: &WatertightRay, ray: &Ray, tmax: f32) -> Option<Hit> {
        let mut best: Option<Hit> = None;
        let mut r = obvhs::ray::Ray::new(Vec3A::from(ray.origin), Vec3A::from(ray.direction), 0.0, tmax);
        let mut state = bvh.new_traversal(r.direction);
        let mut node;
        obvhs::traverse!(bvh, node, state, node_hits(node, &r, state.oct_inv4), {
            // The macro hands over the node's hit triangles one at a time, highest bit first;
            // all of them are tested here at once, block by block from the highest, and the
            // group emptied. Ties keep the first triangle in that order, as testing them one by
            // one against a shrinking `r.tmax` does.
            let base = state.primitive_group.x;
            let group = state.primitive_group.y | 1 << (state.primitive_id - base);
            state.primitive_group.y = 0;
            for j in (0..3u32).rev() {
                let lanes = (group >> (8 * j)) & 0xff;
                if lanes == 0 {
                    continue;
                }
                let block = &self.blocks[(base / 8 + j) as usize];
                // A hit is closer than `r.tmax`, which then shrinks to it.
                if let Some((lane, t, b)) = block.closest(wt, lanes, r.tmax) {
                    best = Some(Hit { t, prim: base + 8 * j + lane, b1: b[1], b2: b[2] });
                    r.tmax = t;
                }
            }
        });
        best
    }

    /// Whether anything lies on the ray in `(0, tmax)` (early-out traversal).
    #[inline(always)]
    pub fn occluded(&self, ray: &Ray, tmax: f32) -> bool {
        let Some(bvh) = self.bvh.as_ref() else { return false };
        let wt = WatertightRay::new(ray.origin, ray.direction);
        #[cfg(target_arch = "x86_64")]
        if pnd_format::cpu::has_x86_64_v3() {
            // SAFETY: the CPU has every feature `occluded_v3` is compiled for (checked above).
            return unsafe { self.occluded_v3(bvh, &wt, ray, tmax) };
        }
        self.occluded_baseline(bvh, &wt, ray, tmax)
    }

    /// [`Accel::occluded`]'s traversal for the x86-64 baseline (out of line, as
    /// [`Accel::intersect_baseline`]).
    #[inline(never)]
    fn occluded_baseline(&self, bvh: &CwBvh, wt: &WatertightRay, ray: &Ray, tmax: f32) -> bool {
        self.traverse_any(bvh, wt, ray, tmax)
    }

    /// [`Accel::occluded`]'s traversal compiled for x86-64-v3.
    ///
    /// # Safety
    /// The CPU must have those features ([`pnd_format::cpu::has_x86_64_v3`]).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx,avx2,fma,bmi1,bmi2,lzcnt,popcnt")]
    unsafe fn occluded_v3(&self, bvh: &CwBvh, wt: &WatertightRay, ray: &Ray, tmax: f32) -> bool {
        self.traverse_any(bvh, wt, ray, tmax)
    }

    /// Any-hit traversal (obvhs's `CwBvh::ray_traverse_miss` written out, stopping at the first
    /// hit) with [`TriBlock::any`] as the leaf test.
    #[inline(always)]
    fn traverse_any(&self, bvh: &CwBvh, wt: &WatertightRay, ray: &Ray, tmax: f32) -> bool {
        let r = obvhs::ray::Ray::new(Vec3A::from(ray.origin), Vec3A::from(ray.direction), 0.0, tmax);
        let mut state = bvh.new_traversal(r.direction);
        let mut node;
        let mut occluded = false;
        'outer: {
            obvhs::traverse!(bvh, node, state, node_hits(node, &r, state.oct_inv4), {
                // All of the node's hit triangles at once (as in `traverse_closest`).
                let base = state.primitive_group.x;
                let group = state.primitive_group.y | 1 << (state.primitive_id - base);
                state.primitive_group.y = 0;
                for j in 0..3u32 {
                    let lanes = (group >> (8 * j)) & 0xff;
                    if lanes != 0 && self.blocks[(base / 8 + j) as usize].any(wt, lanes, r.tmax) {
                        occluded = true;
                        break 'outer;
                    }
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
        let [p0, p1, p2] = self.triangle(hit.prim);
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

    /// A xorshift64 stream of uniforms in [-1, 1) (fixed seed: the tests see the same rays every
    /// run).
    fn signed_uniforms(mut state: u64) -> impl FnMut() -> f32 {
        move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 40) as f32 / (1u64 << 24) as f32 * 2.0 - 1.0
        }
    }

    fn random_triangle(rnd: &mut impl FnMut() -> f32) -> [Vec3; 3] {
        [Vec3::new(rnd(), rnd(), rnd()), Vec3::new(rnd(), rnd(), rnd()), Vec3::new(rnd(), rnd(), rnd())]
    }

    /// The `i`-th test ray at triangle `v`: from a random origin towards a vertex, an edge
    /// midpoint or an interior point (by `i % 4`), where watertightness and the f64 edge
    /// recomputation are exercised.
    fn ray_at(v: [Vec3; 3], i: usize, rnd: &mut impl FnMut() -> f32) -> WatertightRay {
        let target = match i % 4 {
            0 => v[i % 3],
            1 => 0.5 * (v[0] + v[1]),
            _ => v[0] + rnd().abs() * (v[1] - v[0]) + rnd().abs() * (v[2] - v[0]) * 0.5,
        };
        let origin = target + 3.0 * Vec3::new(rnd(), rnd(), rnd());
        WatertightRay::new(origin, (target - origin).normalize())
    }

    /// A BVH over a uv sphere of `stacks` × `segments` on a 6 × 6 plane.
    fn sphere_on_plane(stacks: u32, segments: u32) -> Accel {
        Accel::build(&[
            crate::testing::uv_sphere(Vec3::new(0.0, 0.0, 1.0), 1.0, stacks, segments, 0),
            crate::testing::quad(Vec3::new(-3.0, -3.0, 0.0), Vec3::new(6.0, 0.0, 0.0), Vec3::new(0.0, 6.0, 0.0), 0),
        ])
    }

    /// Two low-discrepancy coordinates in [0, 1) for ray `i` (golden-ratio and √2 sequences).
    fn spread(i: usize) -> (f32, f32) {
        ((i as f32 * 0.618_034).fract(), (i as f32 * 0.414_214).fract())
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
        let mut rnd = signed_uniforms(0x2545_f491_4f6c_dd1d);
        let (mut seen, mut hits) = (std::collections::HashSet::new(), 0);
        for i in 0..20_000 {
            let v = random_triangle(&mut rnd);
            let wt = ray_at(v, i, &mut rnd);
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

    /// `node_hits` gives obvhs's `CwBvhNode::intersect_ray` hit mask on every node of a BVH
    /// (a sphere on a plane), for rays from inside and outside, axis-aligned ones among them
    /// (zero direction components: infinite and NaN slab distances), and finite and infinite
    /// `tmax`.
    #[test]
    fn node_test_equals_obvhs() {
        let accel = sphere_on_plane(16, 32);
        let bvh = accel.bvh.as_ref().unwrap();
        let (mut hits, mut tests) = (0u64, 0u64);
        for i in 0..600 {
            let (a, b) = spread(i);
            let origin =
                if i % 2 == 0 { Vec3::new(4.0 * a - 2.0, -5.0 + 3.0 * b, 0.5 + 3.0 * a * b) } else { Vec3::new(0.0, 0.0, 1.0) };
            let mut d = Vec3::new(2.0 * b - 1.0, 2.0 * a - 1.0, a + b - 1.0);
            match i % 5 {
                0 => d.x = 0.0,
                1 => (d.y, d.z) = (0.0, 0.0),
                _ => {}
            }
            let d = d.normalize_or(Vec3::Z);
            let tmax = if i % 3 == 0 { 2.0 } else { f32::INFINITY };
            let r = obvhs::ray::Ray::new(Vec3A::from(origin), Vec3A::from(d), 0.0, tmax);
            let oct = bvh.new_traversal(r.direction).oct_inv4;
            for node in &bvh.nodes {
                let want = node.intersect_ray(&r, oct);
                assert_eq!(node_hits(node, &r, oct), want, "ray {i}");
                hits += u64::from(want.count_ones());
                tests += 1;
            }
        }
        assert!(tests > 10_000 && hits > 2_000, "{hits} hit bits in {tests} node tests");
    }

    /// [`TriBlock::closest`] and [`TriBlock::any`] give, bit for bit, what testing the lanes one
    /// at a time gives (highest lane first, against a shrinking `tmax`, as the traversal did
    /// before blocks): the lane, distance and barycentrics, ties included (duplicated
    /// triangles), for rays aimed at vertices, edge midpoints and interiors (the f64 edge
    /// recomputation), with every subset of lanes.
    #[test]
    fn block_test_equals_the_one_at_a_time_test() {
        let mut rnd = signed_uniforms(0x9e37_79b9_7f4a_7c15);
        let (mut hits, mut ties, mut exact, mut occluded) = (0, 0, 0, 0);
        for i in 0..20_000usize {
            let mut tris: Vec<[Vec3; 3]> = (0..8).map(|_| random_triangle(&mut rnd)).collect();
            if i % 3 == 0 {
                tris[5] = tris[2];
            }
            if i % 5 == 0 {
                tris[6] = [tris[1][1], tris[1][0], Vec3::new(rnd(), rnd(), rnd())];
            }
            let mut block = TriBlock::default();
            for (l, t) in tris.iter().enumerate() {
                block.set(l, *t);
            }
            let wt = ray_at(tris[i % 8], i, &mut rnd);
            let lanes = (i as u32 * 37) % 255 + 1;
            let tmax = if i % 4 == 3 { 2.5 } else { 10.0 };
            let (mut want, mut tm, mut any) = (None, tmax, false);
            for l in (0..8u32).rev().filter(|l| lanes & (1 << l) != 0) {
                let [v0, v1, v2] = tris[l as usize];
                any |= wt.intersect(v0, v1, v2, 0.0, tmax).is_some();
                if let Some((t, b)) = wt.intersect(v0, v1, v2, 0.0, tm) {
                    want = Some((l, t, b));
                    tm = t;
                }
            }
            let bits = |r: Option<(u32, f32, [f32; 3])>| r.map(|(l, t, b)| (l, t.to_bits(), b.map(f32::to_bits)));
            let got = block.closest(&wt, lanes, tmax);
            assert_eq!(bits(got), bits(want), "ray {i}");
            assert_eq!(block.any(&wt, lanes, tmax), any, "ray {i}");
            hits += want.is_some() as usize;
            occluded += any as usize;
            ties += (i % 3 == 0 && lanes & 0b100100 == 0b100100 && want.is_some_and(|w| w.0 == 5)) as usize;
            exact += (block.test(&wt, lanes, tmax).exact != 0) as usize;
        }
        assert!(hits > 3_000 && occluded >= hits, "{hits} hits, {occluded} occluded");
        assert!(ties > 100, "{ties} ties");
        assert!(exact > 100, "{exact} rays with an f64 edge recomputation");
    }

    /// The public queries (the x86-64-v3 copies on a CPU that has its features) find the same
    /// hits, bit for bit, as the baseline code path, on closest-hit and any-hit rays through a
    /// sphere and a plane.
    #[test]
    fn dispatched_queries_equal_the_baseline_path() {
        let accel = sphere_on_plane(24, 48);
        let bvh = accel.bvh.as_ref().unwrap();
        let mut hits = 0;
        for i in 0..4000 {
            let (a, b) = spread(i);
            let origin = Vec3::new(4.0 * a - 2.0, -5.0 + 3.0 * b, 0.5 + 3.0 * a * b);
            let target = Vec3::new(2.0 * b - 1.0, 2.0 * a - 1.0, 2.0 * (a + b) - 1.5);
            let ray = Ray::new(origin, (target - origin).normalize());
            let wt = WatertightRay::new(ray.origin, ray.direction);
            let tmax = if i % 3 == 0 { 4.0 } else { f32::INFINITY };
            let baseline = accel.intersect_baseline(bvh, &wt, &ray, tmax);
            let got = accel.intersect(&ray, tmax);
            let bits = |h: Option<Hit>| h.map(|h| (h.t.to_bits(), h.prim, h.b1.to_bits(), h.b2.to_bits()));
            assert_eq!(bits(got), bits(baseline), "ray {i}");
            assert_eq!(accel.occluded(&ray, tmax), accel.occluded_baseline(bvh, &wt, &ray, tmax), "ray {i}");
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
