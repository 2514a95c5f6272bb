//! Structural validation run by [`crate::Mixture::open`] before any slice is handed out.

use crate::error::Result;
use crate::reader::invalid;
use crate::{Element, Mixture, Node};

pub(crate) fn validate(m: &Mixture) -> Result<()> {
    let path = m.path();
    let meta = m.metadata();
    let elements = m.elements();
    let nodes = m.nodes();
    let sec = "metadata section";
    if meta.source.width == 0 || meta.source.height == 0 {
        return Err(invalid(path, sec, "source.width/height", format!("{}x{} is empty", meta.source.width, meta.source.height)));
    }
    for (name, v) in [("step", meta.step), ("sigma_r", meta.sigma_r), ("sigma_h", meta.sigma_h)] {
        if !(v.is_finite() && v > 0.0) {
            return Err(invalid(path, sec, name, format!("{v} is not a positive finite number")));
        }
    }
    let mut prev: Option<u32> = None;
    for (i, l) in meta.levels.iter().enumerate() {
        let field = |f: &str| format!("levels[{i}].{f}");
        if prev.is_some_and(|p| l.level <= p) {
            return Err(invalid(
                path,
                sec,
                &field("level"),
                format!("level {} does not follow level {} in increasing order", l.level, prev.unwrap_or(0)),
            ));
        }
        prev = Some(l.level);
        if !(l.spacing.is_finite() && l.spacing > 0.0) {
            return Err(invalid(path, sec, &field("spacing"), format!("{} is not a positive finite number", l.spacing)));
        }
        let e_end = l.elements.end().filter(|&e| e <= elements.len() as u64);
        if e_end.is_none() {
            return Err(invalid(
                path,
                sec,
                &field("elements"),
                format!("{}..+{} exceeds the {} elements stored", l.elements.first, l.elements.count, elements.len()),
            ));
        }
        if (l.grid[0] as u64) * (l.grid[1] as u64) != l.elements.count {
            return Err(invalid(
                path,
                sec,
                &field("grid"),
                format!("{}x{} grid does not match {} elements", l.grid[0], l.grid[1], l.elements.count),
            ));
        }
        let n_end = l.nodes.end().filter(|&e| e <= nodes.len() as u64);
        if n_end.is_none() {
            return Err(invalid(
                path,
                sec,
                &field("nodes"),
                format!("{}..+{} exceeds the {} nodes stored", l.nodes.first, l.nodes.count, nodes.len()),
            ));
        }
        if l.elements.count > 0 && l.nodes.count == 0 {
            return Err(invalid(path, sec, &field("nodes"), "a level with elements has no BVH".into()));
        }
        let lev = m.level(l.level).expect("level present in the table");
        validate_nodes(m, i, lev.nodes, lev.elements.len())?;
    }
    validate_elements(m, elements)
}

fn validate_nodes(m: &Mixture, level_idx: usize, nodes: &[Node], n_elements: usize) -> Result<()> {
    let sec = "nodes section";
    // Leaves must cover the level's elements exactly once: walking the tree depth-first, leaf
    // ranges must be consecutive from 0. Children always have larger indices, so the walk ends.
    let mut next_elem: u64 = 0;
    let mut stack: Vec<(usize, u32)> = Vec::with_capacity(64);
    if !nodes.is_empty() {
        stack.push((0, 1));
    }
    let mut visited = 0usize;
    let mut max_depth = 0u32;
    while let Some((i, depth)) = stack.pop() {
        visited += 1;
        max_depth = max_depth.max(depth);
        let n = &nodes[i];
        let field = |f: &str| format!("level {level_idx} node {i} {f}");
        let b = [n.u_min, n.u_max, n.s_min, n.s_max];
        if !b.iter().flatten().all(|x| x.is_finite())
            || n.u_min[0] > n.u_max[0]
            || n.u_min[1] > n.u_max[1]
            || n.s_min[0] > n.s_max[0]
            || n.s_min[1] > n.s_max[1]
        {
            return Err(invalid(m.path(), sec, &field("box"), "bounds are not finite or min exceeds max".into()));
        }
        if n.is_leaf() {
            if n.first as u64 != next_elem || n.first as u64 + n.count as u64 > n_elements as u64 {
                return Err(invalid(
                    m.path(),
                    sec,
                    &field("first"),
                    format!(
                        "leaf range {}..+{} is not the next run of the level's {n_elements} elements (expected start {next_elem})",
                        n.first, n.count
                    ),
                ));
            }
            next_elem += n.count as u64;
        } else {
            let c = n.first as usize;
            if c <= i || c + 1 >= nodes.len() {
                return Err(invalid(
                    m.path(),
                    sec,
                    &field("first"),
                    format!("children {c} and {} must lie after the node and inside the level's {} nodes", c + 1, nodes.len()),
                ));
            }
            stack.push((c + 1, depth + 1));
            stack.push((c, depth + 1));
        }
        if visited > nodes.len() {
            return Err(invalid(m.path(), sec, &field("first"), "nodes are shared between parents".into()));
        }
    }
    if next_elem != n_elements as u64 {
        return Err(invalid(
            m.path(),
            sec,
            &format!("level {level_idx} leaves"),
            format!("cover {next_elem} of {n_elements} elements"),
        ));
    }
    let depth_field = m.metadata().levels[level_idx].depth;
    if !nodes.is_empty() && depth_field != max_depth {
        return Err(invalid(
            m.path(),
            "metadata section",
            &format!("levels[{level_idx}].depth"),
            format!("{depth_field} but the tree is {max_depth} deep"),
        ));
    }
    Ok(())
}

fn validate_elements(m: &Mixture, elements: &[Element]) -> Result<()> {
    if let Some(i) = elements.iter().position(|e| !e.is_well_formed()) {
        return Err(invalid(
            m.path(),
            "elements section",
            &format!("element {i}"),
            "not finite, or precision not positive definite, or c <= 0".into(),
        ));
    }
    Ok(())
}
