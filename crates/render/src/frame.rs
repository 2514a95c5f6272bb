//! A scene posed at one frame: meshes moved by their motion tracks, the ray-tracing BVH, the
//! lights (the scene's, the environment, or the default light) and the camera at the render's
//! resolution.

use glam::{Affine3A, Mat3, Vec3};

use crate::bvh::Accel;
use crate::camera::{AUTO_VIEWS, PinholeCamera, flat_normal};
use crate::light::{Beam, DirectionalLight, Environment, Light, LightSet, SphereLight, SpotLight};
use crate::scene::{Camera, LightKind, Mesh, Scene};
use crate::settings::{CameraChoice, RenderSettings};

/// Irradiance of the default key light on a surface facing it (a white Lambertian surface facing
/// it has radiance 2.5/π ≈ 0.8 from it).
pub const DEFAULT_KEY: f32 = 2.5;
/// Radiance of the default light's uniform environment (the fill).
pub const DEFAULT_FILL: f32 = 0.3;
/// The default key light comes from this many degrees above the camera's view axis…
pub const DEFAULT_KEY_ABOVE_DEG: f32 = 35.0;
/// …and this many degrees to the left of it (so it is behind the camera, over its left shoulder).
pub const DEFAULT_KEY_LEFT_DEG: f32 = 30.0;

/// The scene at one frame, ready to trace: posed meshes, BVH, lights and camera (materials do
/// not change between frames and are loaded once).
#[derive(Debug)]
pub struct FrameScene {
    pub meshes: Vec<Mesh>,
    pub accel: Accel,
    pub lights: LightSet,
    pub camera: PinholeCamera,
    pub frame: u32,
    /// Defaults that were applied (the default light, the automatic camera), one line each.
    pub notes: Vec<String>,
    /// Problems (nothing emits light, a camera index out of range), one line each.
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

/// A scene camera posed at frame `f` (position and orientation moved by its motion).
fn posed_camera(c: &Camera, f: f32, settings: &RenderSettings) -> PinholeCamera {
    let mut c = c.clone();
    if let Some(m) = &c.motion {
        let xf = m.transform_at(f);
        c.position = xf.transform_point3(c.position);
        c.orientation = Mat3::from(xf.matrix3) * c.orientation;
    }
    PinholeCamera::from_scene(&c, settings.width, settings.height)
}

/// The default key light for `camera`: a directional light from [`DEFAULT_KEY_ABOVE_DEG`] above
/// and [`DEFAULT_KEY_LEFT_DEG`] left of the camera's view axis, behind the camera.
pub fn default_key_light(camera: &PinholeCamera) -> DirectionalLight {
    let (right, up, back) = (camera.orientation.x_axis, camera.orientation.y_axis, camera.orientation.z_axis);
    let (el, az) = (DEFAULT_KEY_ABOVE_DEG.to_radians(), DEFAULT_KEY_LEFT_DEG.to_radians());
    let towards_light = (el.cos() * (az.cos() * back - az.sin() * right) + el.sin() * up).normalize_or(Vec3::Z);
    DirectionalLight { direction: -towards_light, irradiance: Vec3::splat(DEFAULT_KEY), beam: None }
}

impl FrameScene {
    /// Poses `scene` at `frame` (applying each node's [`crate::scene::Motion`]) and builds the
    /// BVH, the camera for the settings' resolution and the lights.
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
        let mut notes = Vec::new();
        let mut warnings = Vec::new();
        if accel.left_out() > 0 {
            warnings.push(format!(
                "frame {frame}: {} triangles with a vertex beyond ±{:e} left out",
                accel.left_out(),
                crate::limits::MAX_COORDINATE
            ));
        }

        let auto = |notes: &mut Vec<String>, why: &str| {
            let (az, el) = AUTO_VIEWS[0];
            notes.push(format!(
                "{why}: framing the scene's bounds from the three-quarter view (azimuth {az}°, elevation {el}°, z up)"
            ));
            let flat = flat_normal(meshes.iter().flat_map(|m| m.positions.iter().copied()));
            PinholeCamera::three_quarter_view(lo, hi, flat, settings.width, settings.height)
        };
        let camera = match settings.camera {
            CameraChoice::First => match scene.cameras.first() {
                Some(c) => posed_camera(c, f, settings),
                None => auto(&mut notes, "the scene has no camera"),
            },
            CameraChoice::Index(i) => match scene.cameras.get(i) {
                Some(c) => posed_camera(c, f, settings),
                None => {
                    warnings.push(format!("the scene has {} camera(s), no camera {i}", scene.cameras.len()));
                    auto(&mut notes, "no such camera")
                }
            },
            CameraChoice::Auto => auto(&mut notes, "--camera auto"),
        };

        let radius = match settings.light_radius {
            Some(r) if r.is_finite() && r >= 0.0 => r,
            _ => 0.01 * diag.max(1e-3),
        };
        let mut lights = Vec::new();
        let mut sky = Vec3::ZERO;
        for l in scene.lights.iter().filter(|l| l.enabled) {
            let xf = l.motion.as_ref().map_or(Affine3A::IDENTITY, |m| m.transform_at(f));
            let position = xf.transform_point3(l.position);
            let direction = (xf.matrix3 * glam::Vec3A::from(l.direction)).normalize_or(glam::Vec3A::NEG_Z).into();
            let intensity = l.color * l.intensity;
            if !(position.is_finite() && intensity.is_finite()) {
                continue;
            }
            lights.push(match l.kind {
                LightKind::Omni if radius > 0.0 => Light::Sphere(SphereLight::from_intensity(position, radius, intensity)),
                LightKind::Omni => Light::Point { position, intensity },
                LightKind::TargetSpot | LightKind::FreeSpot => {
                    Light::Spot(SpotLight::from_cones(position, direction, intensity, l.hotspot, l.falloff))
                }
                LightKind::TargetDirect | LightKind::FreeDirect => {
                    let beam = (l.falloff > 0.0).then(|| Beam {
                        origin: position,
                        hotspot_radius: 0.5 * l.hotspot.clamp(0.0, l.falloff),
                        falloff_radius: 0.5 * l.falloff,
                    });
                    Light::Directional(DirectionalLight { direction, irradiance: intensity, beam })
                }
                LightKind::Sky => {
                    sky += intensity;
                    continue;
                }
            });
        }
        let lighting = &settings.lighting;
        // As in 3ds Max, the default light goes once the scene has a light, even a switched-off one.
        let default_light = lighting.default_light && scene.lights.is_empty() && lighting.environment.is_none();
        let environment = if default_light {
            Environment::Uniform(Vec3::splat(DEFAULT_FILL))
        } else {
            lighting.environment.clone().unwrap_or(Environment::Uniform(scene.background))
        };
        match environment {
            Environment::Uniform(l) => lights.push(Light::Environment(Environment::Uniform(l + sky))),
            map => {
                lights.push(Light::Environment(map));
                if sky != Vec3::ZERO {
                    lights.push(Light::Environment(Environment::Uniform(sky)));
                }
            }
        }
        let mut background = lighting.background;
        if default_light {
            lights.push(Light::Directional(default_key_light(&camera)));
            background = background.or(Some(scene.background));
            notes.push(format!(
                "the scene has no lights: using the default light (a key light of irradiance {DEFAULT_KEY} from \
                 {DEFAULT_KEY_ABOVE_DEG}° above and {DEFAULT_KEY_LEFT_DEG}° left of the view, behind the camera, and a uniform \
                 environment of {DEFAULT_FILL}); --env or --no-default-light to change it"
            ));
        }
        let lights = LightSet::new(lights, background, 0.5 * diag.max(1e-3));
        if !lights.has_emitters() {
            warnings.push("nothing in the scene emits light (no lights and a black environment): the image will be black".into());
        }
        FrameScene { meshes, accel, lights, camera, frame, notes, warnings }
    }
}
