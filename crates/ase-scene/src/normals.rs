//! Shading normals: reading `*MESH_NORMALS`, deciding which space they are in, and building
//! normals from smoothing groups when the file has none.
//!
//! Space rule (see `ase-format.md` §6.1): 3ds Max writes normals in object space, Blender
//! exporters in world space, and vertices are in world space in both. Per object, each face's
//! file normal (its `*MESH_FACENORMAL`, else the mean of its corner normals) is compared with the
//! geometric normal `(B−A)×(C−A)` of its world-space vertices, once as written and once rotated
//! by the upper 3×3 of `*NODE_TM` (row-vector convention: `n_world = n · [ROW0; ROW1; ROW2]`).
//! The reading with the larger mean cosine wins if that mean exceeds [`MIN_AGREEMENT`];
//! otherwise the file normals are discarded and rebuilt from smoothing groups.

use glam::Vec3;

/// Mean cosine between file and geometric face normals below which file normals are not trusted.
pub const MIN_AGREEMENT: f32 = 0.5;

/// One entry of `*MESH_NORMALS`, in file order.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum NormalEntry {
    Face { face: u32, normal: Vec3 },
    Vertex { vertex: u32, normal: Vec3 },
}

impl NormalEntry {
    /// Applies `f` to the entry's normal.
    pub fn map_vector(&mut self, f: impl Fn(Vec3) -> Vec3) {
        match self {
            NormalEntry::Face { normal, .. } | NormalEntry::Vertex { normal, .. } => *normal = f(*normal),
        }
    }
}

/// Which space the file normals turned out to be in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NormalSpace {
    World,
    Object,
    /// Neither reading agrees with the geometry.
    Unreliable,
}

/// Per-corner normals as written (file space), or `None` when the file's normals do not cover
/// every corner.
///
/// Two layouts exist: 3ds Max writes each `*MESH_FACENORMAL` followed by three
/// `*MESH_VERTEXNORMAL v` lines, one per corner, where `v` is the vertex index (matched against
/// the face's A/B/C); Q3Map2 writes all face normals and then one vertex normal per vertex.
pub fn file_corner_normals(entries: &[NormalEntry], faces: &[[u32; 3]], vertex_count: usize) -> Option<Vec<[Vec3; 3]>> {
    if entries.is_empty() || faces.is_empty() {
        return None;
    }
    // 3ds Max layout: every face entry is followed by exactly three vertex entries.
    let mut per_face = true;
    let mut run = 3usize;
    for e in entries {
        match e {
            NormalEntry::Face { .. } => {
                if run != 3 {
                    per_face = false;
                }
                run = 0;
            }
            NormalEntry::Vertex { .. } => run += 1,
        }
    }
    per_face &= run == 3;
    let mut corners = vec![[Vec3::ZERO; 3]; faces.len()];
    let mut assigned = vec![[false; 3]; faces.len()];
    let mut vertex_normals: Vec<Option<Vec3>> = Vec::new();
    let mut current: Option<usize> = None;
    let mut ordinal = 0usize;
    for e in entries {
        match *e {
            NormalEntry::Face { face, .. } => {
                let f = face as usize;
                current = (f < faces.len()).then_some(f);
                ordinal = 0;
            }
            NormalEntry::Vertex { vertex, normal } if per_face => {
                if let Some(f) = current {
                    let k = if faces[f][ordinal.min(2)] == vertex && !assigned[f][ordinal.min(2)] {
                        Some(ordinal.min(2))
                    } else {
                        (0..3).find(|&k| faces[f][k] == vertex && !assigned[f][k]).or((ordinal < 3).then_some(ordinal))
                    };
                    if let Some(k) = k {
                        corners[f][k] = normal;
                        assigned[f][k] = true;
                    }
                }
                ordinal += 1;
            }
            NormalEntry::Vertex { vertex, normal } => {
                let v = vertex as usize;
                if v < vertex_count {
                    if vertex_normals.len() <= v {
                        vertex_normals.resize(v + 1, None);
                    }
                    vertex_normals[v] = Some(normal);
                }
            }
        }
    }
    if !per_face {
        for (f, face) in faces.iter().enumerate() {
            for k in 0..3 {
                if let Some(Some(n)) = vertex_normals.get(face[k] as usize) {
                    corners[f][k] = *n;
                    assigned[f][k] = true;
                }
            }
        }
    }
    if assigned.iter().all(|a| *a == [true; 3]) { Some(corners) } else { None }
}

/// `n · [ROW0; ROW1; ROW2]`: a 3ds Max object-space direction taken to world space.
pub fn rotate_row_vector(n: Vec3, rows: &[Vec3; 3]) -> Vec3 {
    rows[0] * n.x + rows[1] * n.y + rows[2] * n.z
}

fn geometric_normal(p: &[Vec3], f: [u32; 3]) -> Vec3 {
    let (a, b, c) = (p[f[0] as usize], p[f[1] as usize], p[f[2] as usize]);
    (b - a).cross(c - a)
}

/// Decides the space of the file normals by agreement with the geometry (see the module doc).
pub fn detect_space(positions: &[Vec3], faces: &[[u32; 3]], corners: &[[Vec3; 3]], rows: &[Vec3; 3]) -> (NormalSpace, f32, f32) {
    let (mut as_is, mut rotated, mut n) = (0.0f64, 0.0f64, 0usize);
    for (i, &f) in faces.iter().enumerate() {
        let g = geometric_normal(positions, f).normalize_or_zero();
        if g == Vec3::ZERO {
            continue;
        }
        let file = corners[i][0] + corners[i][1] + corners[i][2];
        as_is += f64::from(file.normalize_or_zero().dot(g));
        rotated += f64::from(rotate_row_vector(file, rows).normalize_or_zero().dot(g));
        n += 1;
    }
    if n == 0 {
        return (NormalSpace::World, 1.0, 1.0);
    }
    let (as_is, rotated) = ((as_is / n as f64) as f32, (rotated / n as f64) as f32);
    let space = if as_is >= rotated && as_is > MIN_AGREEMENT {
        NormalSpace::World
    } else if rotated > MIN_AGREEMENT {
        NormalSpace::Object
    } else {
        NormalSpace::Unreliable
    };
    (space, as_is, rotated)
}

/// Final world-space corner normals from file normals in the detected space; a corner whose
/// normal vanishes (a singular `*NODE_TM` or a zero normal in the file) takes the face normal.
pub fn world_corner_normals(
    positions: &[Vec3],
    faces: &[[u32; 3]],
    corners: &[[Vec3; 3]],
    space: NormalSpace,
    rows: &[Vec3; 3],
) -> Vec<[Vec3; 3]> {
    faces
        .iter()
        .zip(corners)
        .map(|(&f, c)| {
            let g = geometric_normal(positions, f).normalize_or(Vec3::Z);
            c.map(|n| {
                let n = if space == NormalSpace::Object { rotate_row_vector(n, rows) } else { n };
                n.normalize_or(g)
            })
        })
        .collect()
}

/// Corner normals from smoothing groups: a corner of face f at vertex v is the normalized sum,
/// over the faces g at v that share a smoothing group with f (f included), of g's unit normal
/// weighted by g's corner angle at v (angle-weighted vertex normals, Thürmer & Wüthrich 1998).
/// Faces in no group (smoothing 0) are flat.
pub fn smoothing_group_normals(positions: &[Vec3], faces: &[[u32; 3]], groups: &[u32]) -> Vec<[Vec3; 3]> {
    let n_v = positions.len();
    let unit: Vec<Vec3> = faces.iter().map(|&f| geometric_normal(positions, f).normalize_or_zero()).collect();
    let angles: Vec<[f32; 3]> = faces
        .iter()
        .map(|&f| {
            let p = f.map(|i| positions[i as usize]);
            let angle = |a: Vec3, b: Vec3, c: Vec3| {
                let (u, v) = ((b - a).normalize_or_zero(), (c - a).normalize_or_zero());
                u.dot(v).clamp(-1.0, 1.0).acos()
            };
            [angle(p[0], p[1], p[2]), angle(p[1], p[2], p[0]), angle(p[2], p[0], p[1])]
        })
        .collect();
    // Vertex → incident (face, corner), compressed rows.
    let mut start = vec![0u32; n_v + 1];
    for f in faces {
        for &v in f {
            start[v as usize + 1] += 1;
        }
    }
    for i in 0..n_v {
        start[i + 1] += start[i];
    }
    let mut fill = start.clone();
    let mut incident = vec![(0u32, 0u8); faces.len() * 3];
    for (fi, f) in faces.iter().enumerate() {
        for (k, &v) in f.iter().enumerate() {
            incident[fill[v as usize] as usize] = (fi as u32, k as u8);
            fill[v as usize] += 1;
        }
    }
    faces
        .iter()
        .enumerate()
        .map(|(fi, f)| {
            let flat = unit[fi].normalize_or(Vec3::Z);
            let mut out = [flat; 3];
            if groups[fi] == 0 {
                return out;
            }
            for (k, &v) in f.iter().enumerate() {
                let mut sum = Vec3::ZERO;
                for &(g, kg) in &incident[start[v as usize] as usize..start[v as usize + 1] as usize] {
                    if g as usize == fi || groups[g as usize] & groups[fi] != 0 {
                        sum += unit[g as usize] * angles[g as usize][kg as usize];
                    }
                }
                out[k] = sum.normalize_or(flat);
            }
            out
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn quad_fold() -> (Vec<Vec3>, Vec<[u32; 3]>) {
        // Two triangles sharing edge 0–1, folded 90° along it: normals +Z (in z=0) and +Y (in y=0).
        (vec![Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::Z], vec![[0, 1, 2], [1, 0, 3]])
    }

    #[test]
    fn shared_smoothing_group_averages_across_the_fold_and_disjoint_groups_stay_flat() {
        let (p, f) = quad_fold();
        let smooth = smoothing_group_normals(&p, &f, &[1, 1]);
        let expected = (Vec3::Z + Vec3::Y).normalize();
        assert!((smooth[0][0] - expected).length() < 1e-5, "{:?}", smooth[0][0]);
        assert!((smooth[0][2] - Vec3::Z).length() < 1e-5, "unshared vertex keeps the face normal");
        let flat = smoothing_group_normals(&p, &f, &[1, 2]);
        assert!((flat[0][0] - Vec3::Z).length() < 1e-5);
        assert!((flat[1][0] - Vec3::Y).length() < 1e-5);
    }

    #[test]
    fn object_space_normals_are_detected_and_rotated_by_the_node_tm_rows() {
        let (p, f) = quad_fold();
        // A node rotated so that object +X maps to world +Z: rows are the images of the axes.
        let rows = [Vec3::Z, Vec3::Y, -Vec3::X];
        let world = [Vec3::Z, Vec3::Y];
        let object: Vec<[Vec3; 3]> = world.iter().map(|&n| [Vec3::new(n.z, n.y, -n.x); 3]).collect();
        for (o, w) in object.iter().zip(world) {
            assert!((rotate_row_vector(o[0], &rows) - w).length() < 1e-6);
        }
        let (space, as_is, rotated) = detect_space(&p, &f, &object, &rows);
        assert_eq!(space, NormalSpace::Object, "as is {as_is}, rotated {rotated}");
        let out = world_corner_normals(&p, &f, &object, space, &rows);
        assert!((out[1][2] - Vec3::Y).length() < 1e-6);
        let (space, ..) = detect_space(&p, &f, &[[Vec3::Z; 3], [Vec3::Y; 3]], &rows);
        assert_eq!(space, NormalSpace::World);
    }

    #[test]
    fn per_vertex_layout_and_per_corner_layout_are_both_read() {
        let faces = [[0, 1, 2], [2, 1, 3]];
        let per_corner = [
            NormalEntry::Face { face: 0, normal: Vec3::Z },
            NormalEntry::Vertex { vertex: 0, normal: Vec3::X },
            NormalEntry::Vertex { vertex: 1, normal: Vec3::Y },
            NormalEntry::Vertex { vertex: 2, normal: Vec3::Z },
            NormalEntry::Face { face: 1, normal: Vec3::Z },
            NormalEntry::Vertex { vertex: 2, normal: -Vec3::X },
            NormalEntry::Vertex { vertex: 1, normal: -Vec3::Y },
            NormalEntry::Vertex { vertex: 3, normal: -Vec3::Z },
        ];
        let c = file_corner_normals(&per_corner, &faces, 4).expect("complete");
        assert_eq!(c[1], [-Vec3::X, -Vec3::Y, -Vec3::Z]);
        let mut per_vertex = vec![NormalEntry::Face { face: 0, normal: Vec3::Z }, NormalEntry::Face { face: 1, normal: Vec3::Z }];
        per_vertex.extend(
            [Vec3::X, Vec3::Y, Vec3::Z, -Vec3::Z]
                .iter()
                .enumerate()
                .map(|(i, &n)| NormalEntry::Vertex { vertex: i as u32, normal: n }),
        );
        let c = file_corner_normals(&per_vertex, &faces, 4).expect("complete");
        assert_eq!(c[1], [Vec3::Z, Vec3::Y, -Vec3::Z]);
        assert!(file_corner_normals(&per_vertex[..4], &faces, 4).is_none(), "vertex 3 has no normal");
    }
}
