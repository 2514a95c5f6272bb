//! Procedural test geometry built in code: UV spheres, quads and small scenes used by tests,
//! benchmarks and doc examples.

use std::f32::consts::PI;

use glam::{Mat3, Vec2, Vec3};

use crate::scene::{Camera, Light, Material, Mesh, Scene, Triangle};

/// A closed UV sphere of `rings × segments` quads (two triangles each, poles as fans) with
/// shared vertices, smooth normals and (u, v) = (φ/2π, θ/π) texture coordinates.
pub fn uv_sphere(center: Vec3, radius: f32, rings: u32, segments: u32, material: u32) -> Mesh {
    let (rings, segments) = (rings.max(2), segments.max(3));
    let mut positions = Vec::new();
    let mut uvs = Vec::new();
    let mut dirs = Vec::new();
    for r in 0..=rings {
        let theta = PI * r as f32 / rings as f32;
        for s in 0..=segments {
            let phi = 2.0 * PI * s as f32 / segments as f32;
            // The seam column s = segments reuses s = 0's position exactly so the mesh is closed.
            let phi_p = if s == segments { 0.0 } else { phi };
            let d = if r == 0 {
                Vec3::Z
            } else if r == rings {
                -Vec3::Z
            } else {
                Vec3::new(theta.sin() * phi_p.cos(), theta.sin() * phi_p.sin(), theta.cos())
            };
            positions.push(center + radius * d);
            dirs.push(d);
            uvs.push(Vec2::new(s as f32 / segments as f32, 1.0 - r as f32 / rings as f32));
        }
    }
    let idx = |r: u32, s: u32| r * (segments + 1) + s;
    let mut triangles = Vec::new();
    let mut normals = Vec::new();
    for r in 0..rings {
        for s in 0..segments {
            let (a, b, c, d) = (idx(r, s), idx(r + 1, s), idx(r + 1, s + 1), idx(r, s + 1));
            let mut push = |t: [u32; 3]| {
                triangles.push(Triangle { v: t, uv: Some(t), material });
                normals.push([dirs[t[0] as usize], dirs[t[1] as usize], dirs[t[2] as usize]]);
            };
            if r != 0 {
                push([a, b, d]);
            }
            if r != rings - 1 {
                push([b, c, d]);
            }
        }
    }
    Mesh { name: "sphere".into(), positions, uvs, triangles, normals, motion: None }
}

/// A flat quad with corners `o`, `o + e1`, `o + e1 + e2`, `o + e2`, UVs over [0, 1]², flat
/// shading.
pub fn quad(o: Vec3, e1: Vec3, e2: Vec3, material: u32) -> Mesh {
    Mesh {
        name: "quad".into(),
        positions: vec![o, o + e1, o + e1 + e2, o + e2],
        uvs: vec![Vec2::ZERO, Vec2::X, Vec2::ONE, Vec2::Y],
        triangles: vec![
            Triangle { v: [0, 1, 2], uv: Some([0, 1, 2]), material },
            Triangle { v: [0, 2, 3], uv: Some([0, 2, 3]), material },
        ],
        normals: Vec::new(),
        motion: None,
    }
}

/// A camera at `position` looking at `target` with world +z up (3ds Max's up axis).
pub fn look_at_camera(position: Vec3, target: Vec3, fov_x: f32) -> Camera {
    let back = (position - target).normalize();
    let right = Vec3::Z.cross(back).normalize_or(Vec3::X);
    let up = back.cross(right);
    Camera { name: "camera".into(), position, orientation: Mat3::from_cols(right, up, back), fov_x, motion: None }
}

/// A small test scene: a glossy sphere on a diffuse floor under one omni light, a dim
/// background and a camera.
pub fn cornell_like_scene() -> Scene {
    let materials = vec![
        Material { name: "floor".into(), diffuse: Vec3::new(0.6, 0.6, 0.5), ..Material::default() },
        Material {
            name: "ball".into(),
            diffuse: Vec3::new(0.5, 0.1, 0.1),
            specular: Vec3::ONE,
            shine: 0.5,
            shine_strength: 0.5,
            ..Material::default()
        },
    ];
    Scene {
        background: Vec3::splat(0.1),
        materials,
        meshes: vec![
            quad(Vec3::new(-3.0, -3.0, 0.0), Vec3::new(6.0, 0.0, 0.0), Vec3::new(0.0, 6.0, 0.0), 0),
            uv_sphere(Vec3::new(0.0, 0.0, 1.0), 1.0, 12, 24, 1),
        ],
        lights: vec![Light::omni("omni", Vec3::new(2.0, -2.0, 4.0), Vec3::ONE, 20.0)],
        cameras: vec![look_at_camera(Vec3::new(0.0, -6.0, 2.5), Vec3::new(0.0, 0.0, 0.8), 0.8)],
        ..Scene::default()
    }
}
