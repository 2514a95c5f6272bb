//! Small hand-built mixtures: level-0 curved elements on a lattice over an analytic, periodic
//! normal field, and a median-split BVH over them, as the element and node arrays of one level
//! (build a `pnd_query::LevelRef` from them).

use pnd_format::{Element, Node};

/// Periodic analytic normal field on the unit square: `s = (a sin 2πf x + 0.3 a sin 2πg (x + y),
/// b cos 2πg y)` with x, y in UV, and its Jacobian per UV unit.
pub fn field(u: [f32; 2], a: f32, f: f32, b: f32, g: f32) -> ([f32; 2], [f32; 4]) {
    let tau = std::f32::consts::TAU;
    let s = [a * (tau * f * u[0]).sin() + 0.3 * a * (tau * g * (u[0] + u[1])).sin(), b * (tau * g * u[1]).cos()];
    let j = [
        a * tau * f * (tau * f * u[0]).cos() + 0.3 * a * tau * g * (tau * g * (u[0] + u[1])).cos(),
        0.3 * a * tau * g * (tau * g * (u[0] + u[1])).cos(),
        0.0,
        -b * tau * g * (tau * g * u[1]).sin(),
    ];
    (s, j)
}

/// Curved elements every `h` texels on a `w`×`w` texture (σh = 0.4247 h) over [`field`]
/// `(0.15, 3, 0.1, 2)`, σr = `sigma_r`, in row-major grid order.
pub fn lattice(w: u32, h: f32, sigma_r: f32) -> Vec<Element> {
    let n = (w as f32 / h).round() as u32;
    let hu = h / w as f32;
    let sh = 0.4247 * hu;
    let mut out = Vec::new();
    for r in 0..n {
        for c in 0..n {
            let u = [(c as f32 + 0.5) * hu, (r as f32 + 0.5) * hu];
            let (s, j) = field(u, 0.15, 3.0, 0.1, 2.0);
            out.push(Element::curved(u, s, j, [sh, sh], sigma_r, hu * hu));
        }
    }
    out
}

/// A median-split BVH over `elems` (reordered into leaf order), leaves of at most 4 elements.
/// The node boxes are left empty: a query view refits them.
pub fn build_bvh(elems: &mut [Element]) -> Vec<Node> {
    fn rec(nodes: &mut Vec<Node>, elems: &mut [Element], idx: usize, start: usize) {
        if elems.len() <= 4 {
            nodes[idx] = Node { first: start as u32, count: elems.len() as u32, ..Node::default() };
            return;
        }
        let span = |a: usize| {
            let (lo, hi) = elems.iter().fold((f32::MAX, f32::MIN), |(l, h), e| (l.min(e.u[a]), h.max(e.u[a])));
            hi - lo
        };
        let axis = if span(0) >= span(1) { 0 } else { 1 };
        elems.sort_by(|x, y| x.u[axis].total_cmp(&y.u[axis]));
        let mid = elems.len() / 2;
        let c = nodes.len();
        nodes.push(Node::default());
        nodes.push(Node::default());
        nodes[idx] = Node { first: c as u32, count: 0, ..Node::default() };
        let (l, r) = elems.split_at_mut(mid);
        rec(nodes, l, c, start);
        rec(nodes, r, c + 1, start + mid);
    }
    let mut nodes = vec![Node::default()];
    rec(&mut nodes, elems, 0, 0);
    nodes
}

/// A [`lattice`] with its BVH: one level of a `width`² texture at element spacing `spacing`
/// texels.
#[derive(Clone, Debug)]
pub struct Lattice {
    pub elements: Vec<Element>,
    pub nodes: Vec<Node>,
    pub width: u32,
    pub spacing: f32,
}

impl Lattice {
    pub fn new(w: u32, h: f32, sigma_r: f32) -> Self {
        let mut elements = lattice(w, h, sigma_r);
        let nodes = build_bvh(&mut elements);
        Lattice { elements, nodes, width: w, spacing: h }
    }
}
