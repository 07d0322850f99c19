//! A host frame's world: where each object is and which lights shine,
//! given per frame ([`FrameWorld`]) and written into the frame's slot of
//! per-frame uniforms with the camera, so nothing is prepared again and
//! nothing waits.
//!
//! What follows a moved object: its model-view and normal matrices (the
//! object block), and with them everything the shaders derive from them:
//! the tessellation control stage's frustum and back-patch culling and its
//! edge levels, error mode's projection of the bound included (all read
//! the block and the frame's projection on the GPU), and the per-pixel
//! techniques' rays. What a placement does not change, and stays as
//! prepared: the object's uniform scale (the side walls' mesh, the culling
//! pad, a derived normal map's Jacobian and the error bound's world units
//! depend on it, so a model matrix at another scale is refused), and
//! mesh-displacement's `mode = "error"` adaptive mesh, whose levels are
//! picked once at prepare from the scene's camera and placement (as they
//! are for a host's moving camera).

use glam::{DMat3, DMat4};
use std::sync::atomic::{AtomicU64, Ordering};

use crate::render::error::RenderError;
use crate::render::prepare::{FrameView, Prepared, SlotWorld};
use crate::scene::desc::{LightDesc, check_light_list};

/// Lights one frame may carry: directional and point lights in any mix
/// (`lighting::MAX_LIGHTS`, the shaders' `ASP_MAX_LIGHTS`; the relief
/// techniques' self-shadowing keeps one visibility per light in a `vec4`).
pub const MAX_FRAME_LIGHTS: usize = crate::lighting::MAX_LIGHTS;

/// A prepared object's handle: [`crate::render::host::HostScene::object`]
/// looks it up by the scene's object name. Stable for the scene's life;
/// one from another scene is refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct ObjectId {
    scene: u64,
    index: u32,
}

impl ObjectId {
    /// The object's index in the scene's `[[objects]]` (and the plan's).
    pub fn index(self) -> usize {
        self.index as usize
    }
}

/// What one host frame says of the world, beside the camera
/// ([`crate::render::host::FrameInputs`]): where objects are and the
/// lights. Anything it leaves out is as the scene was prepared: the
/// default moves nothing and keeps the scene's lights.
#[derive(Clone, Copy, Debug, Default)]
pub struct FrameWorld<'a> {
    /// Objects placed this frame, each by its handle with its object-to-
    /// world matrix: a rotation and a translation at the object's prepared
    /// uniform scale (`transform.scale`, default 1), in f64 (asperity
    /// composes model-view in f64 and rounds once; an engine's `Mat4`
    /// converts with `as_dmat4()`). Objects not named stay where the scene
    /// put them. Each object at most once.
    pub objects: &'a [(ObjectId, DMat4)],
    /// The frame's lights in world space, as `[[lights]]` says them
    /// (directional: towards the light; point: a position), at most
    /// [`MAX_FRAME_LIGHTS`]; `None`: the scene's lights.
    pub lights: Option<&'a [LightDesc]>,
}

/// A new scene's key for its [`ObjectId`]s (unique per process).
pub(crate) fn scene_key() -> u64 {
    static NEXT: AtomicU64 = AtomicU64::new(1);
    NEXT.fetch_add(1, Ordering::Relaxed)
}

/// The handle of the object named `name` in `p` (scene key `scene`).
pub(crate) fn object_id(p: &Prepared, scene: u64, name: &str) -> Option<ObjectId> {
    let index = p.plan.objects.iter().position(|o| o.name == name)?;
    Some(ObjectId {
        scene,
        index: index as u32,
    })
}

/// Checks `world` against `p` (scene key `scene`) and writes slot `slot`
/// for `view` with it: one line naming the object or light on a refusal,
/// before anything is written.
///
/// # Safety
/// As [`Prepared::write_slot`]: the slot's previous frame has completed and
/// no other thread writes the slot meanwhile.
pub(crate) unsafe fn write(
    p: &Prepared,
    scene: u64,
    slot: usize,
    view: &FrameView,
    world: &FrameWorld,
) -> Result<(), RenderError> {
    for (k, (id, model)) in world.objects.iter().enumerate() {
        let Some(o) = p.object_descs.get(id.index()).filter(|_| id.scene == scene) else {
            return Err(RenderError::Input(format!(
                "frame world objects[{k}]: an ObjectId of another HostScene"
            )));
        };
        let name = &p.plan.objects[id.index()].name;
        if world.objects[..k].iter().any(|(other, _)| other == id) {
            return Err(RenderError::Input(format!(
                "frame world objects[{k}]: object '{name}' is placed twice"
            )));
        }
        check_model(model, o.transform.scale.unwrap_or(1.0))
            .map_err(|e| RenderError::Input(format!("frame world object '{name}': {e}")))?;
    }
    if let Some(lights) = world.lights {
        check_light_list(lights).map_err(|e| RenderError::Input(format!("frame {e}")))?;
    }
    let model = |i: usize| {
        world
            .objects
            .iter()
            .find(|(id, _)| id.index() == i)
            .map(|(_, m)| *m)
    };
    // SAFETY: the caller's contract.
    unsafe {
        p.write_slot(
            slot,
            view,
            &SlotWorld {
                model: &model,
                lights: world.lights,
            },
        )
    }
}

/// Relative tolerance of a model matrix's rotation part (f32 engines'
/// matrices are orthonormal to about 1e-7).
const RIGID_TOLERANCE: f64 = 1e-4;

/// `model` is affine, its 3x3 part a proper rotation times `scale`.
fn check_model(model: &DMat4, scale: f64) -> Result<(), String> {
    let entries = model.to_cols_array();
    if !entries.iter().all(|x| x.is_finite()) {
        return Err("the model matrix has a non-finite entry".into());
    }
    let row3 = model.row(3).to_array();
    if row3 != [0.0, 0.0, 0.0, 1.0] {
        return Err(format!(
            "the model matrix's last row is {row3:?}; expected [0, 0, 0, 1] (an affine placement)"
        ));
    }
    let a = DMat3::from_mat4(*model);
    let lengths = [a.x_axis.length(), a.y_axis.length(), a.z_axis.length()];
    let r = a * (1.0 / scale);
    let off = (r.transpose() * r - DMat3::IDENTITY)
        .to_cols_array()
        .iter()
        .fold(0.0f64, |m, x| m.max(x.abs()));
    if off > RIGID_TOLERANCE || r.determinant() <= 0.0 {
        return Err(format!(
            "the model matrix is not a rotation and translation at the object's prepared scale {scale} (its axes' lengths {:.6}, {:.6}, {:.6}{}); the scale is fixed at prepare",
            lengths[0],
            lengths[1],
            lengths[2],
            if r.determinant() <= 0.0 {
                ", mirrored"
            } else {
                ""
            }
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;

    #[test]
    fn a_rigid_placement_at_the_prepared_scale_passes_and_others_are_refused_in_one_line() {
        let rigid = DMat4::from_translation(DVec3::new(0.3, -1.0, 2.0))
            * DMat4::from_rotation_y(0.7)
            * DMat4::from_rotation_x(-0.2);
        assert_eq!(check_model(&rigid, 1.0), Ok(()));
        let scaled = rigid * DMat4::from_scale(DVec3::splat(2.0));
        assert_eq!(check_model(&scaled, 2.0), Ok(()));
        // f32 matrices (an engine's) pass.
        assert_eq!(check_model(&scaled.as_mat4().as_dmat4(), 2.0), Ok(()));
        let wrong_scale = check_model(&scaled, 1.0).unwrap_err();
        assert!(
            wrong_scale.contains("prepared scale 1")
                && wrong_scale.contains("2.000000")
                && !wrong_scale.contains('\n'),
            "{wrong_scale}"
        );
        let squashed = rigid * DMat4::from_scale(DVec3::new(1.0, 0.5, 1.0));
        assert!(check_model(&squashed, 1.0).is_err());
        let mirrored = rigid * DMat4::from_scale(DVec3::new(-1.0, 1.0, 1.0));
        assert!(
            check_model(&mirrored, 1.0)
                .unwrap_err()
                .contains("mirrored")
        );
        let mut projective = rigid;
        projective.x_axis.w = 0.1;
        assert!(
            check_model(&projective, 1.0)
                .unwrap_err()
                .contains("last row")
        );
        let mut nan = rigid;
        nan.w_axis.x = f64::NAN;
        assert!(check_model(&nan, 1.0).unwrap_err().contains("non-finite"));
    }
}
