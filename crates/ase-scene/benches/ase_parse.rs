//! Parse time of a generated 3ds Max style ASE scene with 200k faces, textures, UVs and
//! per-corner normals (the seed's C# parser took 4–7 s for 190k faces; the aim is 10× faster).
//! Reports MB/s (criterion throughput in bytes) and prints faces/s once.

use std::fmt::Write;
use std::hint::black_box;
use std::path::Path;
use std::time::Instant;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};

/// A grid of `n × n` quads (2n² faces) split over `objects` objects, written like 3ds Max 2.00.
fn generate(n: usize, objects: usize) -> String {
    let mut s = String::with_capacity(n * n * 700);
    s.push_str("*3DSMAX_ASCIIEXPORT\t200\n*COMMENT \"AsciiExport Version  2,00 - generated\"\n");
    s.push_str(
        "*SCENE {\n\t*SCENE_FIRSTFRAME 0\n\t*SCENE_LASTFRAME 100\n\t*SCENE_FRAMESPEED 30\n\t*SCENE_TICKSPERFRAME 160\n}\n",
    );
    s.push_str(
        "*MATERIAL_LIST {\n\t*MATERIAL_COUNT 1\n\t*MATERIAL 0 {\n\t\t*MATERIAL_NAME \"tex\"\n\t\t*MATERIAL_CLASS \"Standard\"\n",
    );
    s.push_str("\t\t*MATERIAL_DIFFUSE 0.5000\t0.5000\t0.5000\n");
    for slot in ["MAP_DIFFUSE", "MAP_SPECULAR", "MAP_BUMP"] {
        let _ = write!(
            s,
            "\t\t*{slot} {{\n\t\t\t*MAP_CLASS \"Bitmap\"\n\t\t\t*BITMAP \"C:\\maps\\{slot}.png\"\n\t\t\t*UVW_U_TILING 2.0000\n\t\t\t*UVW_ANGLE 0.5000\n\t\t}}\n"
        );
    }
    s.push_str("\t}\n}\n");
    let rows = n / objects;
    for o in 0..objects {
        let (nv, nf) = ((rows + 1) * (n + 1), 2 * rows * n);
        let _ = write!(s, "*GEOMOBJECT {{\n\t*NODE_NAME \"grid{o}\"\n\t*NODE_TM {{\n\t\t*NODE_NAME \"grid{o}\"\n");
        s.push_str("\t\t*TM_ROW0 1.0000\t0.0000\t0.0000\n\t\t*TM_ROW1 0.0000\t1.0000\t0.0000\n\t\t*TM_ROW2 0.0000\t0.0000\t1.0000\n\t\t*TM_ROW3 0.0000\t0.0000\t0.0000\n\t}\n");
        let _ = write!(
            s,
            "\t*MESH {{\n\t\t*TIMEVALUE 0\n\t\t*MESH_NUMVERTEX {nv}\n\t\t*MESH_NUMFACES {nf}\n\t\t*MESH_VERTEX_LIST {{\n"
        );
        let vid = |r: usize, c: usize| r * (n + 1) + c;
        for r in 0..=rows {
            for c in 0..=n {
                let (x, y) = (c as f32, (o * rows + r) as f32);
                let z = ((x * 0.1).sin() * (y * 0.1).cos()) * 3.0;
                let _ = writeln!(s, "\t\t\t*MESH_VERTEX {:5}\t{x:.4}\t{y:.4}\t{z:.4}", vid(r, c));
            }
        }
        s.push_str("\t\t}\n\t\t*MESH_FACE_LIST {\n");
        let mut faces = Vec::with_capacity(nf);
        for r in 0..rows {
            for c in 0..n {
                faces.push([vid(r, c), vid(r, c + 1), vid(r + 1, c + 1)]);
                faces.push([vid(r + 1, c + 1), vid(r + 1, c), vid(r, c)]);
            }
        }
        for (i, f) in faces.iter().enumerate() {
            let _ = writeln!(
                s,
                "\t\t\t*MESH_FACE {i:5}:    A: {:5} B: {:5} C: {:5} AB:    1 BC:    1 CA:    0\t *MESH_SMOOTHING 1 \t*MESH_MTLID 0",
                f[0], f[1], f[2]
            );
        }
        let _ = write!(s, "\t\t}}\n\t\t*MESH_NUMTVERTEX {nv}\n\t\t*MESH_TVERTLIST {{\n");
        for r in 0..=rows {
            for c in 0..=n {
                let _ = writeln!(
                    s,
                    "\t\t\t*MESH_TVERT {}\t{:.4}\t{:.4}\t0.0000",
                    vid(r, c),
                    c as f32 / n as f32,
                    r as f32 / rows as f32
                );
            }
        }
        let _ = write!(s, "\t\t}}\n\t\t*MESH_NUMTVFACES {nf}\n\t\t*MESH_TFACELIST {{\n");
        for (i, f) in faces.iter().enumerate() {
            let _ = writeln!(s, "\t\t\t*MESH_TFACE {i}\t{}\t{}\t{}", f[0], f[1], f[2]);
        }
        s.push_str("\t\t}\n\t\t*MESH_NORMALS {\n");
        for (i, f) in faces.iter().enumerate() {
            let _ = writeln!(s, "\t\t\t*MESH_FACENORMAL {i}\t0.0000\t0.0000\t1.0000");
            for v in f {
                let _ = writeln!(s, "\t\t\t\t*MESH_VERTEXNORMAL {v}\t0.0000\t0.0000\t1.0000");
            }
        }
        s.push_str("\t\t}\n\t}\n\t*PROP_MOTIONBLUR 0\n\t*PROP_CASTSHADOW 1\n\t*PROP_RECVSHADOW 1\n\t*MATERIAL_REF 0\n}\n");
    }
    s
}

fn bench(c: &mut Criterion) {
    let text = generate(317, 4);
    let path = Path::new("generated.ase");
    let scene = ase_scene::parse_str(&text, path).expect("generated scene parses");
    let faces: usize = scene.meshes.iter().map(|m| m.triangles.len()).sum();
    let t = Instant::now();
    let reps = 3;
    for _ in 0..reps {
        black_box(ase_scene::parse_str(black_box(&text), path).expect("parses"));
    }
    let secs = t.elapsed().as_secs_f64() / reps as f64;
    println!(
        "ase_parse: {faces} faces, {:.1} MB: {:.3} s per parse, {:.1} MB/s, {:.2} M faces/s",
        text.len() as f64 / 1e6,
        secs,
        text.len() as f64 / 1e6 / secs,
        faces as f64 / 1e6 / secs
    );
    let mut g = c.benchmark_group("ase_parse");
    g.sample_size(10);
    g.throughput(Throughput::Bytes(text.len() as u64));
    g.bench_function("200k_faces_textured", |b| b.iter(|| ase_scene::parse_str(black_box(&text), path).expect("parses")));
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
