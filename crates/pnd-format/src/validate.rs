//! Structural validation, run by the reader before it hands out any slice and by the writer
//! before it creates a file.
//!
//! Checked: metadata values, the level table (levels strictly increasing, element and node ranges
//! tiling the arrays in level order, grid size matching the element count), each level's BVH
//! (children after their parent and in range, every node reached exactly once, leaves covering the
//! level's elements exactly once in depth-first order, depth as declared, boxes finite and ordered,
//! child boxes inside their parent's box), and every element (finite, `Pu` and `τ` positive
//! definite, `c > 0`, mean `(u, s)` inside its leaf's box). Array checksums run on one thread
//! while the tree and elements are checked on another.

use std::path::Path;

use crate::element::Element;
use crate::error::{FormatError, Result, invalid};
use crate::metadata::{LevelInfo, Metadata};
use crate::node::Node;

/// A checksum still to verify: the section's name, its stored bytes and the stored xxh3-64.
#[derive(Debug)]
pub(crate) struct Checksum<'a> {
    pub section: &'static str,
    pub bytes: &'a [u8],
    pub expected: u64,
}

pub(crate) fn verify_checksum(path: &Path, c: &Checksum) -> Result<()> {
    let found = xxhash_rust::xxh3::xxh3_64(c.bytes);
    if found != c.expected {
        return Err(FormatError::Checksum { path: path.to_path_buf(), section: c.section.into(), expected: c.expected, found });
    }
    Ok(())
}

/// Below this many bytes of arrays, work runs on the calling thread: waking the thread pool would
/// cost more than it saves.
const PARALLEL_MIN_BYTES: usize = 1 << 20;

/// Runs `a` and `b` in parallel on the rayon pool when `bytes` is large, else one after the other.
pub(crate) fn join_if_large<A: Send, B: Send>(
    bytes: usize,
    a: impl FnOnce() -> A + Send,
    b: impl FnOnce() -> B + Send,
) -> (A, B) {
    if bytes >= PARALLEL_MIN_BYTES { rayon::join(a, b) } else { (a(), b()) }
}

/// Validates everything and verifies `checksums`, in parallel; the first error found wins.
pub(crate) fn validate(path: &Path, meta: &Metadata, elements: &[Element], nodes: &[Node], checksums: &[Checksum]) -> Result<()> {
    validate_metadata(path, meta, elements.len() as u64, nodes.len() as u64)?;
    let (sums, trees) = join_if_large(
        core::mem::size_of_val(elements) + core::mem::size_of_val(nodes),
        || checksums.iter().try_for_each(|c| verify_checksum(path, c)),
        || {
            meta.levels.iter().enumerate().try_for_each(|(i, l)| {
                // The ranges were checked against the array lengths in `validate_metadata`.
                let e = &elements[l.elements.first as usize..(l.elements.first + l.elements.count) as usize];
                let n = &nodes[l.nodes.first as usize..(l.nodes.first + l.nodes.count) as usize];
                validate_tree(path, i, l, n, e)
            })
        },
    );
    sums.and(trees)
}

fn validate_metadata(path: &Path, meta: &Metadata, n_elements: u64, n_nodes: u64) -> Result<()> {
    let sec = "metadata section";
    if meta.source.width == 0 || meta.source.height == 0 {
        return Err(invalid(path, sec, "source.width/height", format!("{}x{} is empty", meta.source.width, meta.source.height)));
    }
    for (name, v) in [("step", meta.step), ("sigma_r", meta.sigma_r), ("sigma_h", meta.sigma_h)] {
        if !(v.is_finite() && v > 0.0) {
            return Err(invalid(path, sec, name, format!("{v} is not a positive finite number")));
        }
    }
    let (mut next_elem, mut next_node) = (0u64, 0u64);
    for (i, l) in meta.levels.iter().enumerate() {
        let field = |f: &str| format!("levels[{i}].{f}");
        if i > 0 && l.level <= meta.levels[i - 1].level {
            return Err(invalid(
                path,
                sec,
                &field("level"),
                format!("level {} does not follow level {} in increasing order", l.level, meta.levels[i - 1].level),
            ));
        }
        if !(l.spacing.is_finite() && l.spacing > 0.0) {
            return Err(invalid(path, sec, &field("spacing"), format!("{} is not a positive finite number", l.spacing)));
        }
        for (name, r, next, total, what) in [
            ("elements", l.elements, &mut next_elem, n_elements, "elements"),
            ("nodes", l.nodes, &mut next_node, n_nodes, "nodes"),
        ] {
            if r.first != *next || r.end().is_none_or(|e| e > total) {
                return Err(invalid(
                    path,
                    sec,
                    &field(name),
                    format!("{}..+{} is not the next run of the {total} {what} stored (expected start {next})", r.first, r.count),
                ));
            }
            *next += r.count;
        }
        let cells = (l.grid[0] as u64) * (l.grid[1] as u64);
        if l.lobes_max == 0 || l.lobes_max > MAX_LOBES {
            return Err(invalid(path, sec, &field("lobes_max"), format!("{} is not in 1..={MAX_LOBES}", l.lobes_max)));
        }
        // A level recorded but not stored (its measured error kept for planning) has no elements.
        let stored = l.elements.count > 0;
        if stored && (l.elements.count < cells || l.elements.count > cells.saturating_mul(l.lobes_max as u64)) {
            return Err(invalid(
                path,
                sec,
                &field("grid"),
                format!(
                    "{}x{} cells of 1 to {} lobes do not hold {} elements",
                    l.grid[0], l.grid[1], l.lobes_max, l.elements.count
                ),
            ));
        }
        if l.level == 0 && l.lobes_max != 1 {
            return Err(invalid(path, sec, &field("lobes_max"), format!("{} at level 0 (one element per cell)", l.lobes_max)));
        }
        for (name, e) in [("error_p50", l.error_p50), ("error_p95", l.error_p95)] {
            if !(e.is_finite() && (0.0..=2.0).contains(&e)) {
                return Err(invalid(path, sec, &field(name), format!("{e} is not a relative L1 distance in [0, 2]")));
            }
        }
        if l.error_p50 > l.error_p95 {
            return Err(invalid(path, sec, &field("error_p50"), format!("{} exceeds error_p95 {}", l.error_p50, l.error_p95)));
        }
        if (l.elements.count == 0) != (l.nodes.count == 0) {
            return Err(invalid(
                path,
                sec,
                &field("nodes"),
                format!("{} nodes for {} elements (a BVH exactly when there are elements)", l.nodes.count, l.elements.count),
            ));
        }
    }
    for (total, used, name) in [(n_elements, next_elem, "elements"), (n_nodes, next_node, "nodes")] {
        if total != used {
            return Err(invalid(path, sec, "levels", format!("the levels use {used} of the {total} {name} stored")));
        }
    }
    Ok(())
}

/// Most lobes a cell of a coarse level may hold.
pub const MAX_LOBES: u32 = 64;

fn box_ok(n: &Node) -> bool {
    let b = [n.u_min, n.u_max, n.s_min, n.s_max];
    b.iter().flatten().all(|x| x.is_finite())
        && n.u_min[0] <= n.u_max[0]
        && n.u_min[1] <= n.u_max[1]
        && n.s_min[0] <= n.s_max[0]
        && n.s_min[1] <= n.s_max[1]
}

fn contains(outer: &Node, inner: &Node) -> bool {
    (0..2).all(|k| {
        outer.u_min[k] <= inner.u_min[k]
            && inner.u_max[k] <= outer.u_max[k]
            && outer.s_min[k] <= inner.s_min[k]
            && inner.s_max[k] <= outer.s_max[k]
    })
}

/// Branch-free per-element check (no short-circuit `&&`), so the leaf loop vectorises: the fields
/// are finite (exponent not all ones), `Pu` is positive definite (positive diagonal and
/// determinant), `τ > 0`, `c > 0`, and the mean lies inside the leaf box.
#[inline(always)]
fn element_ok(e: &Element, b: &Node) -> bool {
    let f: &[f32; 13] = bytemuck::cast_ref(e);
    let mut ok = true;
    for x in f {
        ok &= x.to_bits() & 0x7f80_0000 != 0x7f80_0000;
    }
    let p = e.u_prec;
    ok &= (p[0] > 0.0) & (p[2] > 0.0) & (e.u_prec_det() > 0.0) & (e.s_prec > 0.0) & (e.c > 0.0);
    for k in 0..2 {
        ok &= (b.u_min[k] <= e.u[k]) & (e.u[k] <= b.u_max[k]) & (b.s_min[k] <= e.s[k]) & (e.s[k] <= b.s_max[k]);
    }
    ok
}

fn validate_tree(path: &Path, level_idx: usize, info: &LevelInfo, nodes: &[Node], elements: &[Element]) -> Result<()> {
    let sec = "nodes section";
    let n_elements = elements.len() as u64;
    // Walking depth-first from the root (node 0), leaf ranges must be consecutive from 0. Children
    // always have larger indices than their parent, so the walk terminates; counting visits
    // detects shared nodes before the walk can blow up.
    let mut next_elem: u64 = 0;
    let mut stack: Vec<(usize, u32)> = Vec::with_capacity(64);
    if !nodes.is_empty() {
        stack.push((0, 1));
    }
    let mut visited = 0usize;
    let mut max_depth = 0u32;
    while let Some((i, depth)) = stack.pop() {
        visited += 1;
        if visited > nodes.len() {
            return Err(invalid(
                path,
                sec,
                &format!("level {level_idx} node {i} first"),
                "nodes are shared between parents".into(),
            ));
        }
        max_depth = max_depth.max(depth);
        let n = &nodes[i];
        let field = |f: &str| format!("level {level_idx} node {i} {f}");
        if !box_ok(n) {
            return Err(invalid(path, sec, &field("box"), "bounds are not finite or min exceeds max".into()));
        }
        if n.is_leaf() {
            let end = n.first as u64 + n.count as u64;
            if n.first as u64 != next_elem || end > n_elements {
                return Err(invalid(
                    path,
                    sec,
                    &field("first"),
                    format!(
                        "leaf range {}..+{} is not the next run of the level's {n_elements} elements (expected start {next_elem})",
                        n.first, n.count
                    ),
                ));
            }
            let leaf = &elements[n.first as usize..end as usize];
            if !leaf.iter().fold(true, |ok, e| ok & element_ok(e, n)) {
                let j = leaf.iter().position(|e| !element_ok(e, n)).unwrap_or(0);
                let e = &leaf[j];
                let why = if e.is_well_formed() {
                    "mean (u, s) lies outside its leaf's box"
                } else {
                    "not finite, or precision not positive definite, or c <= 0"
                };
                return Err(invalid(
                    path,
                    "elements section",
                    &format!("level {level_idx} element {} (leaf node {i})", n.first as u64 + j as u64),
                    why.into(),
                ));
            }
            next_elem = end;
        } else {
            let c = n.first as usize;
            if c <= i || c + 1 >= nodes.len() {
                return Err(invalid(
                    path,
                    sec,
                    &field("first"),
                    format!("children {c} and {} must lie after the node and inside the level's {} nodes", c + 1, nodes.len()),
                ));
            }
            for child in [c, c + 1] {
                if box_ok(&nodes[child]) && !contains(n, &nodes[child]) {
                    return Err(invalid(path, sec, &field("box"), format!("does not contain the box of child {child}")));
                }
            }
            stack.push((c + 1, depth + 1));
            stack.push((c, depth + 1));
        }
    }
    if visited != nodes.len() {
        return Err(invalid(
            path,
            sec,
            &format!("level {level_idx} nodes"),
            format!("only {visited} of the level's {} nodes are reachable from the root", nodes.len()),
        ));
    }
    if next_elem != n_elements {
        return Err(invalid(
            path,
            sec,
            &format!("level {level_idx} leaves"),
            format!("cover {next_elem} of {n_elements} elements"),
        ));
    }
    if !nodes.is_empty() && info.depth != max_depth {
        return Err(invalid(
            path,
            "metadata section",
            &format!("levels[{level_idx}].depth"),
            format!("{} but the tree is {max_depth} deep", info.depth),
        ));
    }
    Ok(())
}
