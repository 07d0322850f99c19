//! What the user steers: the orbit camera, and the settings that become
//! scene overrides (`--set` keys) or host diagnostics. Pure data, no
//! window and no GPU: a key or a drag changes these, the viewer rebuilds
//! what changed.

use std::collections::BTreeMap;

use glam::{DQuat, DVec3};

use crate::render::plan::Plan;
use crate::scene::desc::{CameraDesc, SceneDesc};
use crate::technique::{self, ParamKind, TechniqueInfo};

/// A key's action.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Key {
    /// The selected material's next registered technique (skipping those a
    /// host frame cannot record).
    NextTechnique,
    /// Select the next material (by name order).
    NextMaterial,
    /// The wireframe overlay on or off.
    Wireframe,
    /// Back faces painted magenta (culling off) on or off.
    BackFaces,
    /// Double the current technique's main tunable.
    Raise,
    /// Halve the current technique's main tunable.
    Lower,
    /// The technique's `shadows` on or off.
    Shadows,
    /// The technique's `depth_offset` on or off.
    DepthOffset,
    /// The technique's `silhouette` on or off.
    Silhouette,
    /// A screenshot of the next frame (before the overlay).
    Screenshot,
    /// Measure the current frame against the truth (off the render thread).
    MeasureError,
    /// Show the last measurement's FLIP map instead of the frame.
    FlipMap,
    /// Back to the scene file's camera.
    ResetCamera,
    /// The text overlay on or off.
    Overlay,
    /// Close the viewer.
    Quit,
}

/// Every key: its name (a script's `key NAME`, the keyboard's character),
/// its action and what it does.
pub const KEYS: &[(&str, Key, &str)] = &[
    (
        "t",
        Key::NextTechnique,
        "next technique of the selected material",
    ),
    ("m", Key::NextMaterial, "select the next material"),
    ("w", Key::Wireframe, "wireframe overlay"),
    ("b", Key::BackFaces, "flag back faces (magenta, no culling)"),
    (
        "plus",
        Key::Raise,
        "main tunable x2 (layers, steps, level, max_error_px)",
    ),
    ("minus", Key::Lower, "main tunable / 2"),
    (
        "s",
        Key::Shadows,
        "shadows on/off (where the technique has them)",
    ),
    ("d", Key::DepthOffset, "depth offset on/off"),
    ("o", Key::Silhouette, "silhouette on/off"),
    ("p", Key::Screenshot, "screenshot (printed path)"),
    (
        "e",
        Key::MeasureError,
        "error against the truth (worker thread)",
    ),
    (
        "f",
        Key::FlipMap,
        "FLIP map of the last measurement instead of the frame",
    ),
    ("r", Key::ResetCamera, "the scene file's camera"),
    ("h", Key::Overlay, "overlay on/off"),
    ("q", Key::Quit, "quit (also Escape)"),
];

/// The keyboard character of a key name (`plus` is `+` or `=`, `minus` is `-`).
pub fn key_of_char(c: &str) -> Option<Key> {
    let name = match c {
        "+" | "=" => "plus",
        "-" | "_" => "minus",
        other => other,
    };
    let lower = name.to_ascii_lowercase();
    KEYS.iter().find(|(n, _, _)| *n == lower).map(|k| k.1)
}

/// The tunables a main-tunable key steps, first present wins: the layer
/// or step count of the marchers, tessellation's level, the error budget.
pub const MAIN_TUNABLES: &[&str] = &[
    "max_layers",
    "layers",
    "linear_steps",
    "cone_steps",
    "max_iterations",
    "level",
    "max_error_px",
];

/// The main tunable of `t`, if it has one of [`MAIN_TUNABLES`] that is a number.
pub fn main_tunable(t: &TechniqueInfo) -> Option<&'static str> {
    MAIN_TUNABLES.iter().copied().find(|n| {
        t.param(n)
            .is_some_and(|p| matches!(p.kind, ParamKind::Int { .. } | ParamKind::Float { .. }))
    })
}

/// The camera the mouse moves: an orbit about `target`, in the frame of
/// `up`: the elevation is measured from the plane across `up`, the azimuth
/// turns about `up`, and the image keeps `up` up (a look-at camera's `up`
/// survives orbiting). The frame is the shortest rotation taking +y to
/// `up`, so with `up = +y` the angles are the scene's orbit camera's.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Orbit {
    /// The point looked at.
    pub target: DVec3,
    /// Degrees above the target's plane across `up`, within ±89.
    pub elevation_deg: f64,
    /// Degrees about `up` from the frame's +z towards its +x.
    pub azimuth_deg: f64,
    /// Eye to target, world units.
    pub distance: f64,
    /// Vertical field of view, degrees.
    pub fov_deg: f64,
    /// The camera's up, unit (+y for an orbit camera).
    pub up: DVec3,
}

/// Degrees of orbit per dragged pixel.
const ORBIT_DEG_PER_PX: f64 = 0.3;
/// Zoom factor per wheel line (or per 40 dragged pixels).
const ZOOM_PER_LINE: f64 = 0.9;

impl Orbit {
    /// The scene's camera as an orbit (a look-at camera's eye and target
    /// become its angles and distance in the frame of its `up`).
    pub fn of(desc: &SceneDesc) -> Orbit {
        Orbit::of_camera(&desc.camera)
    }

    /// A scene's `[camera]` as an orbit.
    pub fn of_camera(camera: &CameraDesc) -> Orbit {
        match camera {
            CameraDesc::Orbit {
                elevation_deg,
                azimuth_deg,
                distance,
                target,
                fov_deg,
            } => Orbit {
                target: DVec3::from(*target),
                elevation_deg: *elevation_deg,
                azimuth_deg: *azimuth_deg,
                distance: *distance,
                fov_deg: *fov_deg,
                up: DVec3::Y,
            },
            CameraDesc::LookAt {
                eye,
                target,
                up,
                fov_deg,
            } => {
                let up = DVec3::from(*up).try_normalize().unwrap_or(DVec3::Y);
                let d = up_frame(up).inverse() * (DVec3::from(*eye) - DVec3::from(*target));
                let distance = d.length();
                Orbit {
                    target: DVec3::from(*target),
                    elevation_deg: (d.y / distance).clamp(-1.0, 1.0).asin().to_degrees(),
                    azimuth_deg: d.x.atan2(d.z).to_degrees(),
                    distance,
                    fov_deg: *fov_deg,
                    up,
                }
            }
        }
    }

    /// From the target towards the eye, unit, world space.
    fn back(&self) -> DVec3 {
        let (el, az) = (
            self.elevation_deg.to_radians(),
            self.azimuth_deg.to_radians(),
        );
        up_frame(self.up) * DVec3::new(el.cos() * az.sin(), el.sin(), el.cos() * az.cos())
    }

    /// As a scene's `[camera]`: an orbit camera for `up = +y`, else a
    /// look-at camera with this `up`.
    pub fn desc(&self) -> CameraDesc {
        if self.up == DVec3::Y {
            return CameraDesc::Orbit {
                elevation_deg: self.elevation_deg,
                azimuth_deg: self.azimuth_deg,
                distance: self.distance,
                target: self.target.to_array(),
                fov_deg: self.fov_deg,
            };
        }
        CameraDesc::LookAt {
            eye: (self.target + self.distance * self.back()).to_array(),
            target: self.target.to_array(),
            up: self.up.to_array(),
            fov_deg: self.fov_deg,
        }
    }

    /// A left drag by `(dx, dy)` pixels: right turns the scene right, down
    /// raises the eye.
    pub fn orbit(&mut self, dx: f64, dy: f64) {
        self.azimuth_deg = (self.azimuth_deg - dx * ORBIT_DEG_PER_PX).rem_euclid(360.0);
        self.elevation_deg = (self.elevation_deg + dy * ORBIT_DEG_PER_PX).clamp(-89.0, 89.0);
    }

    /// A right drag: the target moves across the view by the dragged
    /// pixels at the target's depth (`height_px` tall viewport).
    pub fn pan(&mut self, dx: f64, dy: f64, height_px: f64) {
        let back = self.back();
        let right = self
            .up
            .cross(back)
            .normalize_or(up_frame(self.up) * DVec3::X);
        let up = back.cross(right);
        let per_px =
            2.0 * self.distance * (self.fov_deg.to_radians() / 2.0).tan() / height_px.max(1.0);
        self.target += (-dx * right + dy * up) * per_px;
    }

    /// `lines` wheel lines towards the target (negative: away).
    pub fn zoom(&mut self, lines: f64) {
        self.distance = (self.distance * ZOOM_PER_LINE.powf(lines)).max(1e-3);
    }
}

/// The rotation of an orbit's frame: the shortest arc from +y to `up`.
fn up_frame(up: DVec3) -> DQuat {
    DQuat::from_rotation_arc(DVec3::Y, up)
}

/// The settings keys change, as scene overrides on top of the command line's.
#[derive(Clone, Debug, Default)]
pub struct Settings {
    /// The command line's `--set` and `--technique` overrides, first.
    pub base: Vec<String>,
    /// Techniques chosen by key, by material.
    pub technique: BTreeMap<String, String>,
    /// Tunables set by key: `(material, technique, key)` to a TOML value.
    pub params: BTreeMap<(String, String, String), String>,
    /// The selected material (index into the scene's materials, name order).
    pub selected: usize,
    /// The wireframe overlay.
    pub wireframe: bool,
    /// Back faces flagged.
    pub flag_back_faces: bool,
}

impl Settings {
    /// Every override, in the order they apply.
    pub fn overrides(&self) -> Vec<String> {
        let mut v = self.base.clone();
        for (m, t) in &self.technique {
            v.push(format!("materials.{m}.technique=\"{t}\""));
        }
        for ((m, t, k), value) in &self.params {
            v.push(format!("materials.{m}.params.{t}.{k}={value}"));
        }
        v
    }

    /// The selected material's name.
    pub fn material<'a>(&self, desc: &'a SceneDesc) -> Option<&'a str> {
        let n = desc.materials.len().max(1);
        desc.materials
            .keys()
            .nth(self.selected % n)
            .map(String::as_str)
    }

    /// The registered technique after `current` (wrapping), for the
    /// selected material: the caller tries it and calls again to skip it.
    pub fn next_technique(current: &str) -> &'static str {
        let names = technique::names();
        let i = names
            .iter()
            .position(|n| *n == current)
            .unwrap_or(names.len() - 1);
        names[(i + 1) % names.len()]
    }

    /// `key` of the selected material's technique stepped: numbers doubled
    /// (`up`) or halved within their range, booleans flipped; `None` when
    /// the technique has no such tunable. Returns the new value's text.
    pub fn step(&mut self, plan: &Plan, material: &str, key: &str, up: bool) -> Option<String> {
        let pm = plan.materials.iter().find(|m| m.name == material)?;
        let t = technique::find(pm.technique)?;
        let spec = t.param(key)?;
        let now = pm.tunables.get(key);
        let text = match spec.kind {
            ParamKind::Int { min, max } => {
                let v = now.round() as i64;
                let next = if up { (v * 2).max(v + 1) } else { v / 2 };
                next.clamp(min, max).to_string()
            }
            ParamKind::Float { min, max } => {
                let next = if up { now * 2.0 } else { now / 2.0 };
                let v = next.clamp(min, max);
                format!("{v:?}")
            }
            ParamKind::Bool => (now == 0.0).to_string(),
            ParamKind::Choice { .. } => return None,
        };
        self.params.insert(
            (material.to_string(), t.name.to_string(), key.to_string()),
            text.clone(),
        );
        Some(text)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_orbit_round_trips_a_look_at_camera() {
        let o = Orbit {
            target: DVec3::new(0.1, 0.0, -0.2),
            elevation_deg: 30.0,
            azimuth_deg: 40.0,
            distance: 2.5,
            fov_deg: 45.0,
            up: DVec3::Y,
        };
        let (el, az) = (30f64.to_radians(), 40f64.to_radians());
        let eye = o.target + 2.5 * DVec3::new(el.cos() * az.sin(), el.sin(), el.cos() * az.cos());
        let camera = CameraDesc::LookAt {
            eye: eye.to_array(),
            target: o.target.to_array(),
            up: [0.0, 1.0, 0.0],
            fov_deg: 45.0,
        };
        let back = Orbit::of_camera(&camera);
        assert!((back.elevation_deg - 30.0).abs() < 1e-9, "{back:?}");
        assert!((back.azimuth_deg - 40.0).abs() < 1e-9, "{back:?}");
        assert!((back.distance - 2.5).abs() < 1e-12, "{back:?}");
    }

    /// A look-at camera rolled by its `up` (+x: the scene's x axis points
    /// up the image) keeps that up through an orbit: the camera the orbit
    /// gives back has the same `up`, its eye stays at the distance, and the
    /// image's up vector stays within the plane of `up` and the view axis
    /// (no roll). Before, the orbit became an orbit camera about +y.
    #[test]
    fn a_look_at_camera_keeps_its_up_through_an_orbit() {
        use crate::scene::camera::Camera;
        let (eye, target, up) = (
            DVec3::new(0.3, 0.4, 3.0),
            DVec3::new(0.1, -0.2, 0.0),
            DVec3::new(1.0, 0.2, 0.0),
        );
        let camera = CameraDesc::LookAt {
            eye: eye.to_array(),
            target: target.to_array(),
            up: up.to_array(),
            fov_deg: 40.0,
        };
        let mut o = Orbit::of_camera(&camera);
        // Unmoved, the orbit gives back the same eye.
        let CameraDesc::LookAt {
            eye: e0, up: u0, ..
        } = o.desc()
        else {
            panic!("not a look-at camera: {:?}", o.desc());
        };
        assert!((DVec3::from(e0) - eye).length() < 1e-12, "{e0:?}");
        assert!((DVec3::from(u0) - up.normalize()).length() < 1e-15);
        o.orbit(120.0, -60.0);
        let CameraDesc::LookAt {
            eye: e1, up: u1, ..
        } = o.desc()
        else {
            panic!("not a look-at camera: {:?}", o.desc());
        };
        let e1 = DVec3::from(e1);
        assert_eq!(DVec3::from(u1), up.normalize());
        assert!(((e1 - target).length() - (eye - target).length()).abs() < 1e-12);
        // The eye moved: 36 degrees about up, 18 degrees in elevation.
        assert!((e1 - eye).length() > 1.0, "{e1:?}");
        let cam = Camera::look_at(e1, target, up, 40.0, (64, 64), (0.01, 100.0));
        // The view's up row, in world space, against up's part across the
        // view axis: the same direction.
        let forward = (target - e1).normalize();
        let want = (up - forward * forward.dot(up)).normalize();
        let got = cam.view_rotation.row(1);
        assert!(
            got.dot(want) > 1.0 - 1e-12,
            "image up {got:?}, want {want:?}"
        );
        // The elevation is about up: turning the azimuth keeps the eye's
        // height along up.
        let h = (e1 - target).dot(up.normalize());
        o.orbit(200.0, 0.0);
        let CameraDesc::LookAt { eye: e2, .. } = o.desc() else {
            panic!();
        };
        assert!(((DVec3::from(e2) - target).dot(up.normalize()) - h).abs() < 1e-12);
    }

    #[test]
    fn a_pan_moves_the_target_by_the_dragged_pixels_at_its_depth() {
        let mut o = Orbit {
            target: DVec3::ZERO,
            elevation_deg: 0.0,
            azimuth_deg: 0.0,
            distance: 2.0,
            fov_deg: 90.0,
            up: DVec3::Y,
        };
        // 90 degrees at distance 2: the viewport spans 4 units over 100 px.
        o.pan(-25.0, 0.0, 100.0);
        assert!(
            (o.target - DVec3::new(1.0, 0.0, 0.0)).length() < 1e-12,
            "{:?}",
            o.target
        );
        o.orbit(0.0, 1000.0);
        assert_eq!(o.elevation_deg, 89.0);
        o.zoom(2.0);
        assert!((o.distance - 2.0 * 0.81).abs() < 1e-12);
    }

    #[test]
    fn every_marcher_and_tessellator_has_a_main_tunable() {
        let with: Vec<&str> = technique::REGISTRY
            .iter()
            .filter(|t| main_tunable(t).is_some())
            .map(|t| t.name)
            .collect();
        for t in [
            "pom",
            "steep-parallax",
            "relief",
            "cone-step",
            "maxmip",
            "tess-displacement",
            "mesh-displacement",
        ] {
            assert!(with.contains(&t), "{t}: {with:?}");
        }
        assert_eq!(
            main_tunable(technique::find("pom").unwrap()),
            Some("max_layers")
        );
        assert_eq!(main_tunable(technique::find("normal").unwrap()), None);
    }
}
