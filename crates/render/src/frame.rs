//! A scene posed at one frame: meshes moved by their motion tracks, the ray-tracing BVH, the
//! lights and the camera at the render's resolution.

use glam::Affine3A;

use crate::bvh::Accel;
use crate::camera::PinholeCamera;
use crate::light::{LightSet, SphereLight};
use crate::scene::{Mesh, Scene};
use crate::settings::RenderSettings;

/// The scene at one frame, ready to trace: posed meshes, BVH, lights and camera (materials do
/// not change between frames and are loaded once).
#[derive(Debug)]
pub struct FrameScene {
    pub meshes: Vec<Mesh>,
    pub accel: Accel,
    pub lights: LightSet,
    pub camera: PinholeCamera,
    pub frame: u32,
    /// Notes about defaults that were applied (no camera, no lights).
    pub warnings: Vec<String>,
}

fn transform_mesh(mesh: &Mesh, xf: Affine3A) -> Mesh {
    let mut m = mesh.clone();
    m.motion = None;
    for p in &mut m.positions {
        *p = xf.transform_point3(*p);
    }
    let normal_m = xf.matrix3.inverse().transpose();
    if normal_m.is_finite() {
        for n in m.normals.iter_mut().flatten() {
            *n = (normal_m * *n).normalize_or(*n);
        }
    }
    m
}

impl FrameScene {
    /// Poses `scene` at `frame` (applying each node's [`crate::scene::Motion`]) and builds the
    /// BVH, the lights and the camera for the settings' resolution.
    pub fn new(scene: &Scene, frame: u32, settings: &RenderSettings) -> Self {
        let f = frame as f32;
        let meshes: Vec<Mesh> = scene
            .meshes
            .iter()
            .map(|m| match &m.motion {
                Some(mo) => transform_mesh(m, mo.transform_at(f)),
                None => m.clone(),
            })
            .collect();
        let accel = Accel::build(&meshes);
        let (lo, hi) = accel.bounds();
        let diag = (hi - lo).length();
        let mut warnings = Vec::new();
        let radius = settings.light_radius.filter(|r| r.is_finite() && *r > 0.0).unwrap_or(0.01 * diag.max(1e-3));
        let spheres: Vec<SphereLight> = scene
            .lights
            .iter()
            .filter(|l| l.enabled && l.kind == crate::scene::LightKind::Omni)
            .map(|l| {
                let pos = l.motion.as_ref().map_or(l.position, |m| m.transform_at(f).transform_point3(l.position));
                SphereLight::from_intensity(pos, radius, l.color * l.intensity)
            })
            .filter(|s| s.center.is_finite() && s.radiance.is_finite())
            .collect();
        let lights = LightSet::new(spheres, scene.background, 0.5 * diag.max(1e-3));
        if !lights.has_emitters() {
            warnings.push("scene has no lights and a black background: the image will be black".into());
        }
        let camera = match scene.cameras.first() {
            Some(c) => {
                let mut c = c.clone();
                if let Some(m) = &c.motion {
                    let xf = m.transform_at(f);
                    c.position = xf.transform_point3(c.position);
                    c.orientation = glam::Mat3::from(xf.matrix3) * c.orientation;
                }
                PinholeCamera::from_scene(&c, settings.width, settings.height)
            }
            None => {
                warnings.push("scene has no camera: using the default front camera (45°, looking along +y)".into());
                PinholeCamera::default_for_bounds(lo, hi, settings.width, settings.height)
            }
        };
        FrameScene { meshes, accel, lights, camera, frame, warnings }
    }
}
