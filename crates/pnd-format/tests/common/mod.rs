//! Random valid mixtures for the integration tests and the open benchmark.
#![allow(dead_code)]

use pnd_format::{BuilderInfo, Element, GreenAxis, IndexRange, LevelInfo, Metadata, Node, SourceInfo, WrapMode};

/// splitmix64 (Steele, Lea, Flood 2014): a tiny seeded generator, enough for test data.
#[derive(Debug)]
pub struct Rng(pub u64);

impl Rng {
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    pub fn f32(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 / (1u64 << 24) as f32
    }
    pub fn range(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * self.f32()
    }
    pub fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n.max(1) as u64) as usize
    }
}

/// A random well-formed element: positive definite `Pu`, `τ > 0`, `c > 0`.
pub fn random_element(rng: &mut Rng) -> Element {
    let (a, b) = (rng.range(10.0, 1e4), rng.range(10.0, 1e4));
    let xy = rng.range(-0.9, 0.9) * (a * b).sqrt();
    let j = [rng.range(-5.0, 5.0), rng.range(-5.0, 5.0), rng.range(-5.0, 5.0), rng.range(-5.0, 5.0)];
    Element::from_weight(
        [rng.f32(), rng.f32()],
        [rng.range(-1.0, 1.0), rng.range(-1.0, 1.0)],
        [a, xy, b],
        j,
        rng.range(1.0, 1e4),
        rng.range(1e-6, 1.0),
    )
}

/// The box of the element means `elements` (which therefore contains every child's box).
fn bounds(elements: &[Element]) -> Node {
    let mut n =
        Node { u_min: [f32::MAX; 2], u_max: [f32::MIN; 2], s_min: [f32::MAX; 2], s_max: [f32::MIN; 2], first: 0, count: 0 };
    for e in elements {
        for k in 0..2 {
            n.u_min[k] = n.u_min[k].min(e.u[k]);
            n.u_max[k] = n.u_max[k].max(e.u[k]);
            n.s_min[k] = n.s_min[k].min(e.s[k]);
            n.s_max[k] = n.s_max[k].max(e.s[k]);
        }
    }
    n
}

/// Builds the subtree over `elements[lo..hi]` into `nodes[slot]` by median split, children
/// allocated as a consecutive pair after the parent; returns the subtree's depth.
fn build(nodes: &mut Vec<Node>, elements: &[Element], slot: usize, lo: usize, hi: usize, leaf: usize) -> u32 {
    let mut n = bounds(&elements[lo..hi]);
    if hi - lo <= leaf {
        n.first = lo as u32;
        n.count = (hi - lo) as u32;
        nodes[slot] = n;
        return 1;
    }
    let c = nodes.len();
    nodes.push(Node::default());
    nodes.push(Node::default());
    let mid = lo + (hi - lo) / 2;
    let d = build(nodes, elements, c, lo, mid, leaf).max(build(nodes, elements, c + 1, mid, hi, leaf));
    n.first = c as u32;
    nodes[slot] = n;
    d + 1
}

/// The BVH of one level's elements (empty for no elements) and its depth.
pub fn bvh(elements: &[Element], leaf: usize) -> (Vec<Node>, u32) {
    if elements.is_empty() {
        return (Vec::new(), 0);
    }
    let mut nodes = vec![Node::default()];
    let depth = build(&mut nodes, elements, 0, 0, elements.len(), leaf.max(1));
    (nodes, depth)
}

pub fn metadata(name: &str, levels: Vec<LevelInfo>) -> Metadata {
    Metadata {
        source: SourceInfo { name: name.into(), hash: 0x1234_5678_9abc_def0, width: 64, height: 32 },
        step: 1.0,
        sigma_r: 0.05,
        sigma_h: 0.4247,
        green: GreenAxis::Up,
        wrap: WrapMode::Repeat,
        builder: BuilderInfo { name: "pnd-format-tests".into(), version: "0".into(), params: vec![("leaf".into(), "4".into())] },
        levels,
    }
}

/// A random valid mixture with one level per entry of `level_sizes` (element counts), levels
/// numbered `first_level, first_level + 1, ...`.
pub fn random_mixture(seed: u64, level_sizes: &[usize], leaf: usize) -> (Metadata, Vec<Element>, Vec<Node>) {
    let mut rng = Rng(seed);
    let (mut elements, mut nodes, mut levels) = (Vec::new(), Vec::new(), Vec::new());
    for (k, &count) in level_sizes.iter().enumerate() {
        let level: Vec<Element> = (0..count).map(|_| random_element(&mut rng)).collect();
        let (tree, depth) = bvh(&level, leaf);
        levels.push(LevelInfo {
            level: k as u32,
            spacing: (1u32 << k) as f32,
            grid: [count as u32, 1],
            elements: IndexRange { first: elements.len() as u64, count: count as u64 },
            nodes: IndexRange { first: nodes.len() as u64, count: tree.len() as u64 },
            depth,
            lobes_max: 1,
            error_p50: 0.0,
            error_p95: 0.0,
        });
        elements.extend(level);
        nodes.extend(tree);
    }
    (metadata("random.png", levels), elements, nodes)
}

/// The section table of a file written by the real writer.
pub fn entries(bytes: &[u8]) -> Vec<pnd_format::header::SectionEntry> {
    let header: pnd_format::header::Header = bytemuck::pod_read_unaligned(&bytes[..64]);
    (0..header.section_count as usize).map(|i| bytemuck::pod_read_unaligned(&bytes[64 + 48 * i..112 + 48 * i])).collect()
}

/// The table entry of section `kind`.
pub fn section(bytes: &[u8], kind: pnd_format::header::SectionKind) -> pnd_format::header::SectionEntry {
    entries(bytes).into_iter().find(|e| e.kind == kind as u32).expect("writer output has every section")
}

/// The one-element file annotated byte by byte in `docs/format.md`.
pub fn tiny() -> (Metadata, Vec<Element>, Vec<Node>) {
    let e = Element::from_weight([0.5, 0.5], [0.25, -0.125], [4.0, 0.0, 4.0], [0.5, 0.0, 0.0, -0.25], 100.0, 1.0);
    let n = Node { u_min: [0.0, 0.0], u_max: [1.0, 1.0], s_min: [-0.5, -0.5], s_max: [0.5, 0.5], first: 0, count: 1 };
    let level = LevelInfo {
        level: 0,
        spacing: 1.0,
        grid: [1, 1],
        elements: IndexRange { first: 0, count: 1 },
        nodes: IndexRange { first: 0, count: 1 },
        depth: 1,
        lobes_max: 1,
        error_p50: 0.0,
        error_p95: 0.0,
    };
    let meta = Metadata {
        source: SourceInfo { name: "tiny.png".into(), hash: 0x0123_4567_89ab_cdef, width: 1, height: 1 },
        step: 1.0,
        sigma_r: 0.1,
        sigma_h: 0.5,
        green: GreenAxis::Up,
        wrap: WrapMode::Repeat,
        builder: BuilderInfo { name: "pnd".into(), version: "0.1.0".into(), params: vec![("h".into(), "1".into())] },
        levels: vec![level],
    };
    (meta, vec![e], vec![n])
}
