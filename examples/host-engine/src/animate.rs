//! `--animate N`: over N frames every asperity object moves on a small
//! circle and turns about its vertical axis, each directional light circles
//! about the world's y axis and a point light circles above the scene, all
//! given per frame (`FrameWorld`) to one prepared scene. Then the same
//! scene is prepared afresh with the last frame's placements and lights
//! and drawn once: the two images must match.
//!
//! Shared by the example's `main.rs` and asperity's `tests/host.rs`.

use crate::engine::*;

/// The animated run's last frame and the freshly prepared scene's frame,
/// both as the engine reads them back (RGBA8, sRGB-encoded).
pub struct Animated {
    pub last: Vec<u8>,
    pub fresh: Vec<u8>,
}

/// `scene` at time `t` in 0..=1: object `k` shifted by
/// `0.15 (cos a, 0, sin a) + (0, 0.03 sin a, 0)`, `a = 2 pi t + k`, and
/// turned `50 t` degrees about y; directional lights turned `270 t` degrees
/// about y; a point light added at `(1.2 cos b, 1.0, 1.2 sin b)`,
/// `b = 2 pi t`.
pub fn scene_at(scene: &LoadedScene, t: f64) -> LoadedScene {
    let mut out = scene.clone();
    let tau = std::f64::consts::TAU;
    for (k, o) in out.desc.objects.iter_mut().enumerate() {
        let a = tau * t + k as f64;
        let p = &mut o.transform.translation;
        p[0] += 0.15 * a.cos();
        p[1] += 0.03 * a.sin();
        p[2] += 0.15 * a.sin();
        o.transform.rotation_deg[1] += 50.0 * t;
    }
    let (s, c) = (0.75 * tau * t).sin_cos();
    for l in &mut out.desc.lights {
        if let LightDesc::Directional { direction: d, .. } = l {
            *d = [c * d[0] + s * d[2], d[1], -s * d[0] + c * d[2]];
        }
    }
    let (s, c) = (tau * t).sin_cos();
    out.desc.lights.push(LightDesc::Point {
        position: [1.2 * c, 1.0, 1.2 * s],
        color: [1.0, 0.85, 0.6],
        intensity: 0.8,
    });
    out
}

/// Runs `frames` frames (at least 1) of the animation on one prepared
/// scene with the scene's camera, then one frame of `scene_at(scene, 1)`
/// prepared afresh.
pub fn animate(
    engine: &mut Engine,
    renderer: &Renderer,
    scene: &LoadedScene,
    target: &HostTarget,
    frames: u32,
) -> Result<Animated, Error> {
    let camera = asperity::scene::camera(&scene.desc);
    let view = camera.view_matrix().as_mat4();
    let projection = camera.projection().as_mat4();
    let last = {
        let (prepared, _) = renderer.prepare_for_host(scene, target)?;
        let ids: Vec<ObjectId> = (0..scene.desc.objects.len())
            .map(|i| {
                let name = scene.desc.objects[i]
                    .name
                    .clone()
                    .unwrap_or_else(|| format!("object{i}"));
                prepared
                    .object(&name)
                    .ok_or_else(|| format!("no object '{name}' in the prepared scene"))
            })
            .collect::<Result<_, _>>()?;
        let mut placed = Vec::with_capacity(ids.len());
        for f in 0..frames {
            let t = if frames > 1 {
                f64::from(f) / f64::from(frames - 1)
            } else {
                1.0
            };
            let state = scene_at(scene, t);
            placed.clear();
            for (id, o) in ids.iter().zip(&state.desc.objects) {
                placed.push((*id, asperity::scene::object_to_world(&o.transform)));
            }
            let world = FrameWorld {
                objects: &placed,
                lights: Some(&state.desc.lights),
            };
            engine.frame_world(&prepared, view, projection, &world)?;
        }
        let rgba = engine.read_back()?;
        // read_back waited for every frame: the scene may go.
        drop(prepared);
        rgba
    };
    let fresh = {
        let (prepared, _) = renderer.prepare_for_host(&scene_at(scene, 1.0), target)?;
        engine.frame(&prepared, view, projection)?;
        let rgba = engine.read_back()?;
        drop(prepared);
        rgba
    };
    Ok(Animated { last, fresh })
}
