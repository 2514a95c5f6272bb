//! ns/query and elements/query of `eval` against footprint size S = 1..64 texels on a 2048²
//! `gen bumps` map (step 1, σr = 0.005), with automatic levels and with level 0 forced.
//! Each iteration runs 256 queries (footprint centre uniform over [0,1]², s drawn by `sample`).
//! `shading_point`: the tree queries against the candidate list (`FootprintNdf`) at level 0.

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use glam::Vec2;
use pnd_bake::generate::{Kind, generate};
use pnd_bake::{BakeParams, NoProgress, NormalMap, bake};
use pnd_query::{Footprint, FootprintNdf, LevelChoice, MixtureView, QueryOptions, QueryStats};
use rand_core::{RngCore, SeedableRng};

const SIZE: u32 = 2048;
const QUERIES: usize = 256;

fn bench(c: &mut Criterion) {
    let g = generate(Kind::Bumps, SIZE, 1);
    let map = NormalMap::from_fn(SIZE, SIZE, |col, row| g.normals[(row * SIZE + col) as usize]);
    let baked = bake(&map, "bumps.png", 0, &BakeParams::default(), &NoProgress).expect("bake");
    let view = MixtureView::from_parts(&baked.metadata, &baked.elements, &baked.nodes).expect("view");
    let mut rng = rand_pcg::Pcg64::seed_from_u64(5);
    let mut uni = move || (rng.next_u32() >> 8) as f32 * (1.0 / 16_777_216.0);
    let mut group = c.benchmark_group("eval");
    group.sample_size(10).warm_up_time(std::time::Duration::from_millis(500));
    group.measurement_time(std::time::Duration::from_secs(2)).throughput(Throughput::Elements(QUERIES as u64));
    for (name, level) in [("auto", LevelChoice::Auto), ("level0", LevelChoice::Forced(0))] {
        let opts = QueryOptions { level, ..Default::default() };
        for s_tex in [1.0f32, 4.0, 16.0, 64.0] {
            let mut work = Vec::new();
            while work.len() < QUERIES {
                let fp = Footprint::isotropic_texels(Vec2::new(uni(), uni()), s_tex, SIZE, SIZE);
                let q = view.query(&fp, &opts).expect("query");
                if let Some((s, _)) = q.sample(uni(), uni(), uni()) {
                    work.push((fp, s));
                }
            }
            let mut stats = QueryStats::default();
            let mut lvl = 0;
            for (fp, s) in &work {
                let q = view.query(fp, &opts).expect("query");
                lvl = q.level();
                q.eval_with_stats(*s, &mut stats);
            }
            println!(
                "{name} S={s_tex}: level {lvl}, elements/query {:.1}, nodes/query {:.1}",
                stats.elements_evaluated as f64 / QUERIES as f64,
                stats.nodes_visited as f64 / QUERIES as f64
            );
            group.bench_with_input(BenchmarkId::new(name, s_tex), &work, |b, work| {
                b.iter(|| {
                    let mut sum = 0.0f32;
                    for (fp, s) in work {
                        if let Ok(q) = view.query(fp, &opts) {
                            sum += q.eval(*s);
                        }
                    }
                    sum
                })
            });
        }
    }
    group.finish();

    // A shading point's work: tree = 4 `Query::eval`s; tree_z = the renderer's tree path, Z and
    // the mean normal (a u-only traversal) plus 4 `Query::eval`s; list = one `footprint_ndf_into`
    // (the u-only traversal) plus 4 `FootprintNdf::eval`s; list_eval / tree_eval = one eval.
    let mut group = c.benchmark_group("shading_point");
    group.sample_size(10).warm_up_time(std::time::Duration::from_millis(300));
    group.measurement_time(std::time::Duration::from_secs(1)).throughput(Throughput::Elements(QUERIES as u64));
    let opts = QueryOptions { level: LevelChoice::Forced(0), ..Default::default() };
    for (sx, sy) in [(1.0f32, 1.0f32), (4.0, 4.0), (16.0, 2.0), (16.0, 16.0), (64.0, 8.0)] {
        let mut work = Vec::new();
        while work.len() < QUERIES {
            let fp = Footprint::anisotropic_texels(Vec2::new(uni(), uni()), sx, sy, 6.0 * uni(), SIZE, SIZE);
            let q = view.query(&fp, &opts).expect("query");
            let mut s = [Vec2::ZERO; 4];
            if s.iter_mut().all(|s| q.sample(uni(), uni(), uni()).map(|(x, _)| *s = x).is_some()) {
                work.push((fp, s));
            }
        }
        let mut buf = FootprintNdf::new();
        let (mut tree, mut list) = (QueryStats::default(), QueryStats::default());
        for (fp, s) in &work {
            let q = view.query(fp, &opts).expect("query");
            q.footprint_ndf_into(&mut buf, &mut list);
            q.eval_with_stats(s[0], &mut tree);
        }
        println!(
            "level0 {sx}x{sy}: candidates/footprint {:.1}, elements/tree eval {:.1}",
            list.elements_evaluated as f64 / QUERIES as f64,
            tree.elements_evaluated as f64 / QUERIES as f64
        );
        let id = format!("{sx}x{sy}");
        group.bench_with_input(BenchmarkId::new("tree_4_evals", &id), &work, |b, work| {
            b.iter(|| {
                let mut sum = 0.0f32;
                for (fp, s) in work {
                    if let Ok(q) = view.query(fp, &opts) {
                        sum += s.iter().map(|&s| q.eval(s)).sum::<f32>();
                    }
                }
                sum
            })
        });
        group.bench_with_input(BenchmarkId::new("tree_z_4_evals", &id), &work, |b, work| {
            b.iter(|| {
                let mut sum = 0.0f32;
                for (fp, s) in work {
                    if let Ok(q) = view.query(fp, &opts) {
                        sum += q.total_weight_and_mean_normal().0 + s.iter().map(|&s| q.eval(s)).sum::<f32>();
                    }
                }
                sum
            })
        });
        group.bench_with_input(BenchmarkId::new("list_build_4_evals", &id), &work, |b, work| {
            b.iter(|| {
                let mut sum = 0.0f32;
                for (fp, s) in work {
                    if let Ok(q) = view.query(fp, &opts) {
                        q.footprint_ndf_into(&mut buf, &mut QueryStats::default());
                        sum += s.iter().map(|&s| buf.eval(s)).sum::<f32>();
                    }
                }
                sum
            })
        });
        let built: Vec<_> = work.iter().map(|(fp, s)| (view.query(fp, &opts).expect("query").footprint_ndf(), s[0])).collect();
        group.bench_with_input(BenchmarkId::new("list_eval", &id), &built, |b, built| {
            b.iter(|| built.iter().map(|(ndf, s)| ndf.eval(*s)).sum::<f32>())
        });
        group.bench_with_input(BenchmarkId::new("tree_eval", &id), &work, |b, work| {
            b.iter(|| work.iter().map(|(fp, s)| view.query(fp, &opts).map_or(0.0, |q| q.eval(s[0]))).sum::<f32>())
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
