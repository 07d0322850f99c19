//! Where the eye is relative to an object's relief: inside a plane's shell
//! (drawn from inside), in or beside the slab (a warning), the side walls
//! and skirts drawn from outside, the object's model-view, and the area of
//! a slab's screen footprint (a polygon's area, a convex hull).

use crate::render::plan::types::surface_kind;
use crate::scene::camera::Camera;
use crate::scene::desc::{MaterialDesc, ObjectDesc, ReliefSides};
use crate::scene::surface::BaseSurface;
use crate::technique::{self, TechniqueInfo};
use glam::{DMat4, DVec3};

/// Whether the renderer draws `o` from inside its relief shell: the eye
/// lies between the lowest relief (s z0 below the base) and the outer shell
/// (s (1 - z0) above it), `o`'s technique can march from inside, and the
/// base is a plane. On a curved base the march's local plane is no model of
/// a ray that runs from a distant eye through the curved slab (a sphere with
/// the eye in its shell: uv p99 40 texels at 128 steps), so there the shell
/// is drawn from outside only.
pub fn eye_inside_shell(camera: &Camera, o: &ObjectDesc, m: &MaterialDesc) -> bool {
    if !technique::find(&m.technique).is_some_and(|t| t.marches_from_inside)
        || !matches!(o.surface, BaseSurface::Plane { .. })
    {
        return false;
    }
    let eye = object_model_view(camera, o)
        .inverse()
        .transform_point3(DVec3::ZERO);
    let scale = o.transform.scale.unwrap_or(1.0);
    o.surface.offset_along_normal(eye).is_some_and(|d| {
        let d = d * scale;
        d > -m.height_scale * m.z0 && d < m.height_scale * (1.0 - m.z0)
    })
}

/// Whether the renderer draws `o`'s side walls from outside
/// ([`DrawMode::OutsideWall`], with the both-faces pipeline): a plane whose
/// `relief_sides` are walls, with a relief (height scale above 0), under a
/// single-pass shell-riding technique (the per-pixel marchers and vdm). A
/// marcher goes on from a wall point above the surface; vdm, which does not
/// march, draws the wall's own hits only. A host frame draws them too (the
/// fragment stage keeps the walls that face its moving camera).
///
/// [`DrawMode::OutsideWall`]: super::types::DrawMode::OutsideWall
pub fn draws_walls_outside(o: &ObjectDesc, m: &MaterialDesc) -> bool {
    technique::find(&m.technique).is_some_and(|t| t.rides_shell && !t.is_multi_pass())
        && has_walls(o, m)
}

/// A plane whose relief is a closed block with walls to draw.
fn has_walls(o: &ObjectDesc, m: &MaterialDesc) -> bool {
    matches!(o.surface, BaseSurface::Plane { .. })
        && o.relief_sides == ReliefSides::Walls
        && m.height_scale > 0.0
}

/// Whether the renderer draws a skirt for `o` ([`DrawMode::OutsideWall`]
/// through `glsl/skirt/`): a plane with walls under a single-pass
/// technique that displaces its vertices (tess- and mesh-displacement).
///
/// [`DrawMode::OutsideWall`]: super::types::DrawMode::OutsideWall
pub fn draws_skirt(o: &ObjectDesc, m: &MaterialDesc) -> bool {
    technique::find(&m.technique).is_some_and(|t| {
        !t.is_multi_pass()
            && matches!(
                t.base_mesh,
                technique::BaseMesh::Patches { .. } | technique::BaseMesh::DensePatches { .. }
            )
    }) && has_walls(o, m)
}

/// Area of a simple polygon (vertices in order), square pixels.
pub(super) fn polygon_area(p: &[glam::DVec2]) -> f64 {
    let n = p.len();
    (0..n)
        .map(|i| p[i].perp_dot(p[(i + 1) % n]))
        .sum::<f64>()
        .abs()
        * 0.5
}

/// Convex hull of `points` (Andrew's monotone chain), in order.
pub(super) fn convex_hull(mut points: Vec<glam::DVec2>) -> Vec<glam::DVec2> {
    points.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    if points.len() < 3 {
        return points;
    }
    let turn = |o: glam::DVec2, a: glam::DVec2, b: glam::DVec2| (a - o).perp_dot(b - o);
    let mut hull: Vec<glam::DVec2> = Vec::new();
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &glam::DVec2>> = if pass == 0 {
            Box::new(points.iter())
        } else {
            Box::new(points.iter().rev())
        };
        for &q in iter {
            while hull.len() >= start + 2
                && turn(hull[hull.len() - 2], hull[hull.len() - 1], q) <= 0.0
            {
                hull.pop();
            }
            hull.push(q);
        }
        hull.pop();
    }
    hull
}

/// Where the eye sits in an object's relief slab (see [`eye_in_slab`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EyeInSlab {
    /// The eye's offset from the base along its normal, world units.
    pub offset: f64,
    /// The slab's range of offsets: the lowest relief `-s z0` and the
    /// outer shell `s (1 - z0)`.
    pub range: (f64, f64),
    /// On a plane: the eye lies outside the plane's rectangle, beside the
    /// slab rather than over it.
    pub beside: bool,
}

/// The eye's place in `o`'s relief slab when its offset along the base's
/// normal lies between the lowest relief and the outer shell, inside the
/// slab (on any base) or beside it (off a plane's edges, within its range
/// of heights); `None` when the eye is above or below the slab. A
/// shell-riding technique draws the shell from outside, which an eye there
/// sees from behind: the renderer draws such an object from inside only
/// for a marching technique over a plane with the eye over it
/// ([`eye_inside_shell`]); otherwise the plan warns (the relief is taller
/// than the camera's distance allows).
pub fn eye_in_slab(camera: &Camera, o: &ObjectDesc, m: &MaterialDesc) -> Option<EyeInSlab> {
    let eye = object_model_view(camera, o)
        .inverse()
        .transform_point3(DVec3::ZERO);
    let scale = o.transform.scale.unwrap_or(1.0);
    let (offset, beside) = match (&o.surface, o.surface.offset_along_normal(eye)) {
        (_, Some(d)) => (d, false),
        (BaseSurface::Plane { .. }, None) => (eye.y, true),
        (_, None) => return None,
    };
    let offset = offset * scale;
    // `+ 0.0`: no "-0" printed for z0 = 0.
    let range = (-m.height_scale * m.z0 + 0.0, m.height_scale * (1.0 - m.z0));
    (m.height_scale > 0.0 && offset > range.0 && offset < range.1).then_some(EyeInSlab {
        offset,
        range,
        beside,
    })
}

/// The warning of an eye in the slab of object `name` ([`eye_in_slab`]),
/// with the height scale below which the eye is out of it.
pub(super) fn slab_warning(
    name: &str,
    material: &str,
    m: &MaterialDesc,
    t: &TechniqueInfo,
    o: &ObjectDesc,
    eye: &EyeInSlab,
) -> String {
    let place = if eye.beside {
        "beside the plane (off its edges, within the slab's heights)".to_string()
    } else if matches!(o.surface, BaseSurface::Plane { .. }) {
        format!(
            "inside the slab over the plane ({} is not drawn from inside)",
            t.name
        )
    } else {
        format!(
            "inside the slab of the {} (a curved base is drawn from outside only)",
            surface_kind(&o.surface)
        )
    };
    let limit = if eye.offset >= 0.0 {
        (m.z0 < 1.0).then(|| eye.offset / (1.0 - m.z0))
    } else {
        (m.z0 > 0.0).then(|| -eye.offset / m.z0)
    };
    format!(
        "{name}: the relief is taller than the camera's distance allows: the eye is {:.4} world units from the base, {place}, and the slab spans {:.4}..{:.4} (materials.{material}.height_scale {}, z0 {}); {} draws the relief's shell from outside, which the eye sees from behind, so the object may draw nothing{}",
        eye.offset,
        eye.range.0,
        eye.range.1,
        m.height_scale,
        m.z0,
        t.name,
        limit.map_or(String::new(), |l| format!(
            " (a height_scale below {l:.4} keeps the eye out of the slab)"
        ))
    )
}

/// Camera-relative model-view of an object (f64), as its UBO holds it.
pub fn object_model_view(camera: &Camera, o: &ObjectDesc) -> DMat4 {
    crate::render::tess::object_model_view(camera, o)
}
