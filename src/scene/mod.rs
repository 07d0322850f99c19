//! Scene geometry: the analytic base surfaces every technique approximates,
//! and their tessellation into meshes.

pub mod build;
pub mod camera;
pub mod desc;
pub mod gltf;
pub mod maps;
pub mod mesh;
pub mod numbers;
pub mod point;
pub mod surface;
pub mod vdm;
pub mod vdm_params;

use glam::{DMat3, DMat4, DQuat, DVec3};

pub use numbers::unit;

/// Object-to-world rotation of a transform (Euler x, then y, then z).
pub fn rotation(t: &desc::TransformDesc) -> DMat3 {
    let [x, y, z] = t.rotation_deg.map(f64::to_radians);
    DMat3::from_quat(DQuat::from_euler(glam::EulerRot::ZYX, z, y, x))
}

/// Object-to-world transform, in f64.
pub fn object_to_world(t: &desc::TransformDesc) -> DMat4 {
    let s = t.scale.unwrap_or(1.0);
    DMat4::from_translation(DVec3::from(t.translation))
        * DMat4::from_mat3(rotation(t))
        * DMat4::from_scale(DVec3::splat(s))
}

/// Centre and radius of a sphere bounding every object's base surface pushed
/// out by its material's relief (world units).
pub fn scene_bounds(scene: &desc::SceneDesc) -> (DVec3, f64) {
    let mut spheres = Vec::new();
    for o in &scene.objects {
        let s = o.transform.scale.unwrap_or(1.0);
        let relief = scene
            .materials
            .get(&o.material)
            .map_or(0.0, |m| m.height_scale);
        spheres.push((
            DVec3::from(o.transform.translation),
            o.surface.bounding_radius() * s + relief,
        ));
    }
    let centre = spheres.iter().map(|(c, _)| *c).sum::<DVec3>() / spheres.len().max(1) as f64;
    let radius = spheres
        .iter()
        .map(|(c, r)| (*c - centre).length() + r)
        .fold(0.0, f64::max);
    (centre, radius.max(1e-6))
}

/// The camera of a scene at its image size, with near/far planes that
/// enclose every object.
pub fn camera(scene: &desc::SceneDesc) -> camera::Camera {
    let size = (scene.image.size[0], scene.image.size[1]);
    let (centre, radius) = scene_bounds(scene);
    let make = |clip| match &scene.camera {
        desc::CameraDesc::Orbit {
            elevation_deg,
            azimuth_deg,
            distance,
            target,
            fov_deg,
        } => camera::Camera::orbit(
            DVec3::from(*target),
            *elevation_deg,
            *azimuth_deg,
            *distance,
            *fov_deg,
            size,
            clip,
        ),
        desc::CameraDesc::LookAt {
            eye,
            target,
            up,
            fov_deg,
        } => camera::Camera::look_at(
            DVec3::from(*eye),
            DVec3::from(*target),
            DVec3::from(*up),
            *fov_deg,
            size,
            clip,
        ),
    };
    let probe = make((0.1, 1.0));
    let d = (centre - probe.eye).length();
    let far = (d + radius) * 1.01;
    // Depth precision follows near/far; inside the bounds fall back to a
    // small fraction of the scene's size.
    let near = ((d - radius) * 0.99).max(far * 1e-5).max(1e-6);
    make((near, far))
}
