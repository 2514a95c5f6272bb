//! Bake throughput, stage split, peak RSS, and BVH leaf-size query cost.
//!
//! `cargo bench -p pnd-bake --bench bake -- [SIZES...]` (default 512 2048). For each size a
//! `bumps` map is generated, written as 16-bit PNG and baked with `bake_file` (default flags),
//! printing elements/s, the split between element construction, levels and BVH, and the peak
//! RSS of the bake (`VmHWM` after resetting it through `/proc/self/clear_refs`) relative to the
//! output file. Then, on the 512² map, leaf sizes 2…16 are compared by the number of nodes and
//! elements a BVH traversal visits for random footprint queries, and by traversal time.

use std::time::Instant;

use pnd_bake::bvh::{Box4, BvhParams, build, element_box};
use pnd_bake::generate::{Kind, generate, to_rgb16};
use pnd_bake::{BakeParams, LevelSelection, NoProgress, NormalMap, WriteOptions, bake, bake_file};
use pnd_format::{Element, Node};
use rand_core::{RngCore, SeedableRng};

fn peak_rss_kib() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

fn reset_peak_rss() {
    let _ = std::fs::write("/proc/self/clear_refs", "5");
}

fn bake_size(size: u32, dir: &std::path::Path) {
    let png = dir.join(format!("bumps{size}.png"));
    let out = dir.join(format!("bumps{size}.pnd"));
    {
        let g = generate(Kind::Bumps, size, 1);
        let img = to_rgb16(&g);
        drop(g);
        img.save(&png).expect("write bench map");
    }
    reset_peak_rss();
    let base = peak_rss_kib().unwrap_or(0);
    let t = Instant::now();
    let s = bake_file(&png, &out, &BakeParams::default(), &WriteOptions::default(), &NoProgress).expect("bake");
    let secs = t.elapsed().as_secs_f64();
    let peak = peak_rss_kib().unwrap_or(0);
    let stages = s.stats.element_seconds + s.stats.level_seconds + s.stats.bvh_seconds;
    println!(
        "bake {size}²: {} elements ({} levels), {} nodes, {:.1} MB in {secs:.2} s = {:.0} elements/s; \
         elements {:.2} s ({:.0}/s), levels {:.2} s, BVH {:.2} s, load+write {:.2} s; \
         peak RSS {:.1} MB (before {:.1} MB) = {:.2}x output",
        s.stats.elements_built,
        s.levels.len(),
        s.nodes,
        s.bytes as f64 / 1e6,
        s.stats.elements_built as f64 / secs,
        s.stats.element_seconds,
        s.levels[0].elements.count as f64 / s.stats.element_seconds.max(1e-9),
        s.stats.level_seconds,
        s.stats.bvh_seconds,
        secs - stages,
        peak as f64 * 1024.0 / 1e6,
        base as f64 * 1024.0 / 1e6,
        peak as f64 * 1024.0 / s.bytes as f64,
    );
    let _ = std::fs::remove_file(&png);
    let _ = std::fs::remove_file(&out);
}

/// Counts nodes and elements visited for a footprint box query (u box, point s).
fn query(nodes: &[Node], elements: &[Element], u_lo: [f32; 2], u_hi: [f32; 2], s: [f32; 2]) -> (u64, u64, u64) {
    let (mut nv, mut ev, mut hits) = (0, 0, 0);
    let mut stack = vec![0usize];
    let inside = |b: &Box4| {
        b.min[0] <= u_hi[0]
            && b.max[0] >= u_lo[0]
            && b.min[1] <= u_hi[1]
            && b.max[1] >= u_lo[1]
            && b.min[2] <= s[0]
            && b.max[2] >= s[0]
            && b.min[3] <= s[1]
            && b.max[3] >= s[1]
    };
    while let Some(i) = stack.pop() {
        nv += 1;
        let n = &nodes[i];
        if !inside(&Box4::of_node(n)) {
            continue;
        }
        if n.is_leaf() {
            for e in &elements[n.first as usize..(n.first + n.count) as usize] {
                ev += 1;
                if inside(&element_box(e)) {
                    hits += 1;
                }
            }
        } else {
            stack.push(n.first as usize + 1);
            stack.push(n.first as usize);
        }
    }
    (nv, ev, hits)
}

fn leaf_sizes() {
    let g = generate(Kind::Bumps, 512, 1);
    let map = NormalMap::from_fn(512, 512, |c, r| g.normals[(r * 512 + c) as usize]);
    let params = BakeParams { levels: LevelSelection::Count(1), ..BakeParams::default() };
    let baked = bake(&map, "bench", 0, &params, &NoProgress).expect("bake");
    let mut rng = rand_pcg::Pcg64::seed_from_u64(7);
    let mut f = || (rng.next_u64() >> 11) as f32 / (1u64 << 53) as f32;
    // Footprints of radius 2 and 8 texels at random u, s = the map's normal there plus noise
    // of 2σr, 2000 queries each.
    let queries: Vec<([f32; 2], f32, [f32; 2])> = (0..4000)
        .map(|k| {
            let u = [f(), f()];
            let r = if k % 2 == 0 { 2.0 } else { 8.0 } / 512.0;
            let n = map.s_at(u);
            (u, r, [n[0] + 0.01 * (f() - 0.5), n[1] + 0.01 * (f() - 0.5)])
        })
        .collect();
    for leaf in [2usize, 4, 6, 8, 12, 16] {
        let scale = [6.0 / 512.0 / 2.3548, 6.0 / 512.0 / 2.3548, 8.0 * params.sigma_r, 8.0 * params.sigma_r];
        let t = Instant::now();
        let bvh = build(&baked.elements, BvhParams { leaf_size: leaf, scale });
        let build_s = t.elapsed().as_secs_f64();
        let mut els = baked.elements.clone();
        pnd_bake::bvh::apply_order(&mut els, bvh.order);
        let t = Instant::now();
        let (mut nv, mut ev, mut hits) = (0u64, 0u64, 0u64);
        for &(u, r, s) in &queries {
            let (a, b, c) = query(&bvh.nodes, &els, [u[0] - r, u[1] - r], [u[0] + r, u[1] + r], s);
            nv += a;
            ev += b;
            hits += c;
        }
        let q_us = t.elapsed().as_secs_f64() * 1e6 / queries.len() as f64;
        let nq = queries.len() as f64;
        println!(
            "leaf {leaf:>2}: {} nodes, build {build_s:.3} s, per query {:.1} nodes + {:.1} elements visited ({:.1} hits), {q_us:.2} µs",
            bvh.nodes.len(),
            nv as f64 / nq,
            ev as f64 / nq,
            hits as f64 / nq
        );
    }
}

fn main() {
    let sizes: Vec<u32> = std::env::args().skip(1).filter_map(|a| a.parse().ok()).collect();
    let sizes = if sizes.is_empty() { vec![512, 2048] } else { sizes };
    let dir = tempfile::tempdir().expect("tempdir");
    for s in sizes {
        bake_size(s, dir.path());
    }
    leaf_sizes();
}
