//! Properties of baked mixtures that every consumer relies on.

use pnd_bake::bvh::{Box4, element_box};
use pnd_bake::{BakeParams, Baked, LevelSelection, NoProgress, NormalMap, bake};
use pnd_format::{Element, Node, WriteOptions};

/// A smooth tileable bump map with slopes up to about 0.2.
fn bumps(w: u32, h: u32) -> NormalMap {
    NormalMap::from_fn(w, h, |c, r| {
        let (x, y) = (c as f32 / w as f32 * std::f32::consts::TAU, r as f32 / h as f32 * std::f32::consts::TAU);
        [0.15 * (3.0 * x).sin() + 0.05 * (x + 2.0 * y).cos(), 0.12 * (2.0 * y).cos(), 1.0]
    })
}

fn bake_with(map: &NormalMap, params: &BakeParams) -> Baked {
    bake(map, "bumps", 7, params, &NoProgress).expect("bake")
}

#[test]
fn every_element_has_positive_c_and_positive_definite_precision() {
    let baked = bake_with(&bumps(64, 48), &BakeParams::default());
    assert!(baked.metadata.levels.len() >= 2);
    for (i, e) in baked.elements.iter().enumerate() {
        assert!(e.is_well_formed(), "element {i}: {e:?}");
        assert!(e.c > 0.0 && e.s_prec > 0.0 && e.u_prec[0] > 0.0 && e.u_prec_det() > 0.0);
    }
}

#[test]
fn total_weight_is_one_on_every_level() {
    let baked = bake_with(&bumps(96, 64), &BakeParams { levels: LevelSelection::Count(4), ..BakeParams::default() });
    assert_eq!(baked.metadata.levels.len(), 4);
    for l in &baked.metadata.levels {
        let r = l.elements.first as usize..(l.elements.first + l.elements.count) as usize;
        let w: f64 = baked.elements[r].iter().map(Element::weight).sum();
        assert!((w - 1.0).abs() < 1e-4, "level {} weight {w}", l.level);
    }
}

fn check_tree(nodes: &[Node], elements: &[Element], i: usize) {
    let n = &nodes[i];
    let b = Box4::of_node(n);
    if n.is_leaf() {
        for e in &elements[n.first as usize..(n.first + n.count) as usize] {
            assert!(b.contains(&element_box(e)), "element outside leaf {i}");
        }
    } else {
        for c in [n.first as usize, n.first as usize + 1] {
            assert!(c > i);
            assert!(b.contains(&Box4::of_node(&nodes[c])), "node {c} outside parent {i}");
            check_tree(nodes, elements, c);
        }
    }
}

#[test]
fn every_element_lies_in_its_leaf_box_and_every_node_box_contains_its_children() {
    let baked = bake_with(&bumps(50, 70), &BakeParams { leaf_size: 3, ..BakeParams::default() });
    for l in &baked.metadata.levels {
        let e = &baked.elements[l.elements.first as usize..(l.elements.first + l.elements.count) as usize];
        let n = &baked.nodes[l.nodes.first as usize..(l.nodes.first + l.nodes.count) as usize];
        check_tree(n, e, 0);
    }
}

#[test]
fn the_written_file_passes_the_format_validator() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("m.pnd");
    let baked = bake_with(&bumps(64, 64), &BakeParams { step: 0.5, ..BakeParams::default() });
    pnd_format::write_mixture(&path, &baked.metadata, &baked.elements, &baked.nodes, &WriteOptions::default()).expect("write");
    let m = pnd_format::Mixture::open(&path).expect("open");
    assert_eq!(m.levels()[0].elements.count, 128 * 128);
    assert_eq!(m.elements().len(), baked.elements.len());
}

#[test]
fn single_lobe_levels_of_a_grooved_map_store_errors_within_the_l1_bound_and_pass_the_validator() {
    // Single-lobe levels of scratches lose most of their shape: level 5's chained error (its
    // own plus level 3's plus level 1's) summed to 2.39 before it was capped at 2.
    let g = pnd_bake::generate::generate(pnd_bake::generate::Kind::Scratches, 256, 1);
    let map = NormalMap::from_fn(256, 256, |c, r| g.normals[(r * 256 + c) as usize]);
    let baked = bake_with(&map, &BakeParams { sigma_r: 0.02, max_lobes: 1, ..BakeParams::default() });
    assert!(baked.metadata.levels.iter().any(|l| l.error_p95 == 2.0), "{:?}", baked.metadata.levels);
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("m.pnd");
    pnd_format::write_mixture(&path, &baked.metadata, &baked.elements, &baked.nodes, &WriteOptions::default()).expect("write");
    pnd_format::Mixture::open(&path).expect("open");
}

#[test]
fn one_and_two_threads_give_identical_mixtures() {
    let map = bumps(80, 72);
    let a = bake_with(&map, &BakeParams { threads: Some(1), ..BakeParams::default() });
    let b = bake_with(&map, &BakeParams { threads: Some(2), ..BakeParams::default() });
    assert_eq!(a.metadata, b.metadata);
    assert!(a.elements == b.elements && a.nodes == b.nodes);
}

#[test]
fn level_range_stores_only_the_requested_levels() {
    let baked =
        bake_with(&bumps(64, 64), &BakeParams { levels: LevelSelection::Range { min: 1, max: 99 }, ..BakeParams::default() });
    let stored: Vec<u32> = baked.metadata.levels.iter().filter(|l| l.elements.count > 0).map(|l| l.level).collect();
    // 64 → 32 → … → 1: levels 1..=6 (level 6 is 1×1; max is clamped to it).
    assert_eq!(stored, vec![1, 2, 3, 4, 5, 6]);
    // Level 0 was built (every level is built from it) and is recorded without elements.
    let l0 = &baked.metadata.levels[0];
    assert!(l0.level == 0 && l0.elements.count == 0 && l0.nodes.count == 0 && l0.grid == [64, 64], "{l0:?}");
    let l1 = &baked.metadata.levels[1];
    assert_eq!(l1.grid, [32, 32]);
    assert!(l1.elements.count >= 32 * 32 && l1.elements.count <= 32 * 32 * l1.lobes_max as u64, "{l1:?}");
    assert_eq!(l1.elements.first, 0);
}

/// Mixture density at (u, s) from the elements whose u lies within 4 texels (the rest are
/// negligible: > 9σh away).
fn density(elements: &[Element], u: [f32; 2], s: [f32; 2], radius: f32) -> f64 {
    elements
        .iter()
        .filter(|e| (e.u[0] - u[0]).abs() < radius && (e.u[1] - u[1]).abs() < radius)
        .map(|e| {
            let du = [(u[0] - e.u[0]) as f64, (u[1] - e.u[1]) as f64];
            let p = e.u_prec.map(|x| x as f64);
            let q = p[0] * du[0] * du[0] + 2.0 * p[1] * du[0] * du[1] + p[2] * du[1] * du[1];
            let j = e.jacobian.map(|x| x as f64);
            let ds = [
                s[0] as f64 - e.s[0] as f64 - j[0] * du[0] - j[1] * du[1],
                s[1] as f64 - e.s[1] as f64 - j[2] * du[0] - j[3] * du[1],
            ];
            e.c as f64 * (-0.5 * q - 0.5 * e.s_prec as f64 * (ds[0] * ds[0] + ds[1] * ds[1])).exp()
        })
        .sum()
}

#[test]
fn level0_density_at_a_texel_peaks_at_the_maps_normal() {
    // At step 0.5 no element sits on the texel centre: the peak lands on the normal only if
    // the four surrounding elements' Jacobians carry the field there.
    let map = bumps(64, 64);
    for (step, col, row) in [(1.0, 5u32, 9u32), (1.0, 63, 0), (0.5, 20, 40), (0.5, 7, 33)] {
        let params = BakeParams { step, levels: LevelSelection::Count(1), ..BakeParams::default() };
        let baked = bake_with(&map, &params);
        let sr = params.sigma_r;
        {
            let u = [(col as f32 + 0.5) / 64.0, (row as f32 + 0.5) / 64.0];
            let n = map.texel(col, row);
            // Search a ±2σr window at σr/10 spacing for the density maximum.
            let mut best = (f64::MIN, [0.0f32; 2]);
            for a in -20..=20 {
                for b in -20..=20 {
                    let s = [n[0] + a as f32 * sr / 10.0, n[1] + b as f32 * sr / 10.0];
                    let d = density(&baked.elements, u, s, 4.0 / 64.0);
                    if d > best.0 {
                        best = (d, s);
                    }
                }
            }
            let err = ((best.1[0] - n[0]).powi(2) + (best.1[1] - n[1]).powi(2)).sqrt();
            assert!(err <= 0.25 * sr, "step {step} texel ({col},{row}): peak {:?} vs normal {n:?}", best.1);
        }
    }
}

#[test]
fn bakes_beyond_the_element_limit_are_refused_before_allocating() {
    // 64² texels at step 0.003 would be 21333² ≈ 4.6e8 level-0 elements > 2^28.
    let params = BakeParams { step: 0.003, ..BakeParams::default() };
    match bake(&bumps(64, 64), "tiny-step", 0, &params, &NoProgress) {
        Err(pnd_bake::BakeError::Param { name: "step", reason }) => assert!(reason.contains("limit"), "{reason}"),
        other => panic!("expected a step error, got {other:?}"),
    }
}
