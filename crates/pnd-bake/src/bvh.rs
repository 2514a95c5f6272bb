//! The 4D BVH of one level over element boxes from the 3-sigma rule.

use std::collections::BTreeMap;

use pnd_format::{Element, Node};
use rayon::prelude::*;

/// Axis-aligned box in (u, s): `[u_x, u_y, s_x, s_y]` minima and maxima.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Box4 {
    pub min: [f32; 4],
    pub max: [f32; 4],
}

impl Box4 {
    const EMPTY: Box4 = Box4 { min: [f32::INFINITY; 4], max: [f32::NEG_INFINITY; 4] };

    fn union(&self, o: &Box4) -> Box4 {
        let mut b = *self;
        for a in 0..4 {
            b.min[a] = b.min[a].min(o.min[a]);
            b.max[a] = b.max[a].max(o.max[a]);
        }
        b
    }

    /// True when `o` lies inside `self`.
    pub fn contains(&self, o: &Box4) -> bool {
        (0..4).all(|a| self.min[a] <= o.min[a] && o.max[a] <= self.max[a])
    }

    /// The box of a node.
    pub fn of_node(n: &Node) -> Box4 {
        Box4 { min: [n.u_min[0], n.u_min[1], n.s_min[0], n.s_min[1]], max: [n.u_max[0], n.u_max[1], n.s_max[0], n.s_max[1]] }
    }

    fn node(&self, first: u32, count: u32) -> Node {
        Node {
            u_min: [self.min[0], self.min[1]],
            u_max: [self.max[0], self.max[1]],
            s_min: [self.min[2], self.min[3]],
            s_max: [self.max[2], self.max[3]],
            first,
            count,
        }
    }
}

/// The element's bounding box by the 3-sigma rule: per u axis `u_i ± 3σ_a` with
/// `σ_a² = (Pu⁻¹)_aa`; per s component `s_a ± 3√(J_a Pu⁻¹ J_aᵀ) ± 4/√τ` (`J_a` = row a of J),
/// i.e. the largest linearised-normal offset `J_a δu` over the 3σ ellipse of u plus 4 conditional
/// standard deviations. For curved elements (`Pu = I/σh²`, `τ = 1/σr²`) this is the authors'
/// `s_a ± |J_a|·3σh ± 4σr`. Bounds are widened by a relative 1e-6 so f32 rounding never cuts
/// an element out of its box.
pub fn element_box(e: &Element) -> Box4 {
    let h = e.sigma_h_f64();
    let su = [h.xx.sqrt() * 3.0, h.yy.sqrt() * 3.0];
    let cond = 4.0 / (e.s_prec as f64).sqrt();
    let mut b = Box4::EMPTY;
    for a in 0..2 {
        b.min[a] = widen_down(e.u[a] as f64 - su[a]);
        b.max[a] = widen_up(e.u[a] as f64 + su[a]);
        let (jx, jy) = e.jacobian_row(a);
        let var = h.quad_form(jx as f64, jy as f64);
        let r = 3.0 * var.max(0.0).sqrt() + cond;
        b.min[2 + a] = widen_down(e.s[a] as f64 - r);
        b.max[2 + a] = widen_up(e.s[a] as f64 + r);
    }
    b
}

fn widen_down(x: f64) -> f32 {
    (x - 1e-6 * x.abs().max(1e-6)) as f32
}
fn widen_up(x: f64) -> f32 {
    (x + 1e-6 * x.abs().max(1e-6)) as f32
}

/// How to split: element ranges of at most `leaf_size` become leaves; axis extents of the
/// centroids are compared in units of `scale` (one element box width per axis).
#[derive(Clone, Copy, Debug)]
pub struct BvhParams {
    pub leaf_size: usize,
    /// Per-axis normalisation `[u_x, u_y, s_x, s_y]`.
    pub scale: [f32; 4],
}

/// A built tree: nodes (root 0, children `first, first+1`), the permutation `order` with
/// `leaf-order element j = input element order[j]`, and the depth (a single leaf has depth 1).
#[derive(Debug)]
pub struct Bvh {
    pub nodes: Vec<Node>,
    pub order: Vec<u32>,
    pub depth: u32,
}

/// Number of descendants of a node over `n` elements: 0 for a leaf, else the two children and
/// their descendants. Median splits make this a function of `n` alone, so the flat layout
/// `[left, right, left's descendants, right's descendants]` is known before building and every
/// subtree can be written in parallel into its own slice.
fn descendants(n: usize, leaf: usize, memo: &mut BTreeMap<usize, usize>) -> usize {
    if n <= leaf {
        return 0;
    }
    if let Some(&d) = memo.get(&n) {
        return d;
    }
    let l = n / 2;
    let d = 2 + descendants(l, leaf, memo) + descendants(n - l, leaf, memo);
    memo.insert(n, d);
    d
}

/// An element's centroid `(u, s)` and its input index: the build partitions a compact array
/// of these (20 bytes each, contiguous) instead of the 52-byte elements.
#[derive(Clone, Copy, Debug)]
struct Item {
    c: [f32; 4],
    i: u32,
}

struct Ctx {
    params: BvhParams,
    memo: BTreeMap<usize, usize>,
}

impl Ctx {
    fn desc(&self, n: usize) -> usize {
        if n <= self.params.leaf_size { 0 } else { self.memo[&n] }
    }

    /// Builds the node over `items` (elements `offset..offset+items.len()` in leaf order),
    /// writing its descendants into `block` whose first slot has global index `base`; returns
    /// the node (boxes are filled in later by [`refit`]) and its depth.
    fn build(&self, items: &mut [Item], offset: u32, block: &mut [Node], base: u32) -> (Node, u32) {
        let n = items.len();
        if n <= self.params.leaf_size {
            return (Node { first: offset, count: n as u32, ..Node::default() }, 1);
        }
        // Widest normalised centroid extent; ties go to the lower axis.
        let mut lo = [f32::INFINITY; 4];
        let mut hi = [f32::NEG_INFINITY; 4];
        for it in items.iter() {
            for a in 0..4 {
                lo[a] = lo[a].min(it.c[a]);
                hi[a] = hi[a].max(it.c[a]);
            }
        }
        let mut axis = 0;
        let mut widest = -1.0f32;
        for a in 0..4 {
            let ext = (hi[a] - lo[a]) / self.params.scale[a];
            if ext > widest {
                widest = ext;
                axis = a;
            }
        }
        let half = n / 2;
        // Total order (centroid, index) makes the partition independent of thread count.
        items.select_nth_unstable_by(half, |a, b| a.c[axis].total_cmp(&b.c[axis]).then(a.i.cmp(&b.i)));
        let (li, ri) = items.split_at_mut(half);
        let (pair, rest) = block.split_at_mut(2);
        let (lblock, rblock) = rest.split_at_mut(self.desc(half));
        let lbase = base + 2;
        let rbase = lbase + self.desc(half) as u32;
        let ((ln, ld), (rn, rd)) = if n > 4096 {
            rayon::join(|| self.build(li, offset, lblock, lbase), || self.build(ri, offset + half as u32, rblock, rbase))
        } else {
            (self.build(li, offset, lblock, lbase), self.build(ri, offset + half as u32, rblock, rbase))
        };
        pair[0] = ln;
        pair[1] = rn;
        (Node { first: base, count: 0, ..Node::default() }, 1 + ld.max(rd))
    }
}

/// Builds the tree topology over element centroids `(u_x, u_y, s_x, s_y)` (median split on the
/// widest normalised axis, recursively in parallel with `rayon::join`); node boxes are left
/// empty for [`refit`]. Deterministic for any thread count.
pub fn build_topology(centroids: impl IntoIterator<Item = [f32; 4]>, params: BvhParams) -> Bvh {
    let leaf_size = params.leaf_size.max(1);
    let params = BvhParams { leaf_size, ..params };
    let mut items: Vec<Item> = centroids.into_iter().enumerate().map(|(i, c)| Item { c, i: i as u32 }).collect();
    let n = items.len();
    let mut memo = BTreeMap::new();
    let total = 1 + descendants(n, leaf_size, &mut memo);
    let ctx = Ctx { params, memo };
    let mut nodes = vec![Node::default(); total];
    let (root_slot, rest) = nodes.split_at_mut(1);
    let (root, depth) = ctx.build(&mut items, 0, rest, 1);
    root_slot[0] = root;
    let order = items.iter().map(|it| it.i).collect();
    Bvh { nodes, order, depth }
}

/// Fills in node boxes bottom-up: a leaf's box is the union of its elements' boxes
/// (`leaf_element(j)` = element at leaf-order position j), an interior node's the union of its
/// children's (children have larger indices, so one reverse pass suffices).
pub fn refit(nodes: &mut [Node], leaf_element: &(dyn Fn(usize) -> Element + Sync)) {
    nodes.par_iter_mut().filter(|n| n.is_leaf()).for_each(|n| {
        let b = (n.first..n.first + n.count).fold(Box4::EMPTY, |b, j| b.union(&element_box(&leaf_element(j as usize))));
        *n = b.node(n.first, n.count);
    });
    for i in (0..nodes.len()).rev() {
        if !nodes[i].is_leaf() {
            let c = nodes[i].first as usize;
            let b = Box4::of_node(&nodes[c]).union(&Box4::of_node(&nodes[c + 1]));
            nodes[i] = b.node(nodes[i].first, 0);
        }
    }
}

/// Per-axis normalisation for splitting `elements`: at least `scale`, widened to the mean width
/// of the elements' own boxes. Merged (coarse) elements spread over the normals of their whole
/// block, so their s-boxes are many times `8σr` wide; measured against `8σr` the s axis would
/// win most splits and leaves would gather spatially scattered elements that the query's u-test
/// cannot prune.
pub fn element_scale(elements: &[Element], scale: [f32; 4]) -> [f32; 4] {
    if elements.is_empty() {
        return scale;
    }
    let mut sum = [0.0f64; 4];
    for e in elements {
        let b = element_box(e);
        for a in 0..4 {
            sum[a] += (b.max[a] - b.min[a]) as f64;
        }
    }
    let mut out = scale;
    for a in 0..4 {
        out[a] = out[a].max((sum[a] / elements.len() as f64) as f32);
    }
    out
}

/// Builds the BVH of `elements` (given in any order): topology from their centroids, with axes
/// normalised by [`element_scale`], then boxes; the elements must then be stored in the returned
/// `order`.
pub fn build(elements: &[Element], params: BvhParams) -> Bvh {
    let params = BvhParams { scale: element_scale(elements, params.scale), ..params };
    let mut bvh = build_topology(elements.iter().map(|e| [e.u[0], e.u[1], e.s[0], e.s[1]]), params);
    let order = &bvh.order;
    refit(&mut bvh.nodes, &|j| elements[order[j] as usize]);
    bvh
}

/// Reorders `v` in place so that `new v[j] = old v[order[j]]`, following the permutation's
/// cycles (no second copy of the array); `order` is consumed.
pub fn apply_order<T: Copy>(v: &mut [T], mut order: Vec<u32>) {
    const DONE: u32 = u32::MAX;
    for start in 0..v.len() {
        if order[start] == DONE {
            continue;
        }
        let tmp = v[start];
        let mut k = start;
        loop {
            let src = order[k] as usize;
            order[k] = DONE;
            if src == start {
                v[k] = tmp;
                break;
            }
            v[k] = v[src];
            k = src;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn apply_order_permutes_like_a_gather() {
        let v: Vec<u32> = (100..120).collect();
        let order: Vec<u32> = (0..20).map(|i| (i * 7 + 3) % 20).collect();
        let want: Vec<u32> = order.iter().map(|&i| v[i as usize]).collect();
        let mut got = v.clone();
        apply_order(&mut got, order);
        assert_eq!(got, want);
    }

    #[test]
    fn node_count_matches_the_precomputed_layout_for_awkward_sizes() {
        for n in [1usize, 2, 5, 8, 9, 31, 100, 1023] {
            let es: Vec<Element> = (0..n)
                .map(|i| {
                    Element::curved(
                        [(i as f32 * 0.37) % 1.0, (i as f32 * 0.11) % 1.0],
                        [0.0, 0.0],
                        [0.0; 4],
                        [0.01, 0.01],
                        0.005,
                        1.0 / n as f32,
                    )
                })
                .collect();
            let bvh = build(&es, BvhParams { leaf_size: 4, scale: [0.06, 0.06, 0.04, 0.04] });
            let leaves: usize = bvh.nodes.iter().filter(|n| n.is_leaf()).map(|n| n.count as usize).sum();
            assert_eq!(leaves, n);
            let mut seen = bvh.order.clone();
            seen.sort_unstable();
            assert_eq!(seen, (0..n as u32).collect::<Vec<_>>());
        }
    }

    #[test]
    fn element_scale_widens_axes_to_the_mean_element_box_width() {
        // Coarse-like elements: wide conditional spread (τ = 1/0.05²), so s-boxes ≈ 8·0.05 = 0.4.
        let es: Vec<Element> = (0..16)
            .map(|i| Element::curved([i as f32 / 16.0, 0.5], [0.0, 0.0], [0.0; 4], [0.01, 0.01], 0.05, 1.0 / 16.0))
            .collect();
        let given = [0.1, 0.1, 0.04, 0.04];
        let s = element_scale(&es, given);
        let b = element_box(&es[0]);
        assert_eq!(&s[..2], &given[..2], "u boxes (0.06) are narrower than the given scale");
        for a in 2..4 {
            assert!((s[a] - (b.max[a] - b.min[a])).abs() < 1e-6, "axis {a}: {} vs {}", s[a], b.max[a] - b.min[a]);
        }
    }
}
