//! The builder's checks that warn rather than refuse: a height map
//! stretched, quantised in f32 uv or terracing on its object, and a plane
//! seen so close to edge-on that its relief's top covers under half its
//! slab.

use super::Builder;
use crate::render::maps::MapShape;
use crate::render::plan::shell::{convex_hull, object_model_view, polygon_area};
use crate::scene::camera::Camera;
use crate::scene::desc::{MaterialDesc, ObjectDesc};
use crate::scene::maps::{HeightRule, RangeSource, reference_jacobian};
use crate::scene::surface::BaseSurface;
use glam::DVec3;

/// Where uv up to `max_uv` is held in f32 coarser than 1/16 texel of a
/// map `side` texels across: the spacing there in texels, and the power of
/// two the tile must stay below for 1/16 texel. `None` where it is finer.
pub fn f32_uv_spacing(max_uv: f64, side: u32) -> Option<(f64, f64)> {
    if !(max_uv.is_finite() && max_uv > 0.0) {
        return None;
    }
    // f32's spacing at |u| in [2^e, 2^(e+1)) is 2^(e-23).
    let e = max_uv.log2().floor();
    let spacing = (e - 23.0).exp2() * f64::from(side);
    if spacing <= 1.0 / 16.0 {
        return None;
    }
    let below = (20.0 - f64::from(side).log2().ceil()).exp2();
    Some((spacing, below))
}

impl Builder<'_> {
    /// World units per texel of `o`'s height map, and the warnings a map
    /// deserves on this object: a plane whose aspect differs from its
    /// map's by more than 1 % (the map is stretched), a map whose height
    /// step (one stored value under its rule) exceeds a pixel at the
    /// object's distance (it terraces), a relief under a tenth of a
    /// texel tall (it renders flat).
    pub(super) fn map_checks(
        &mut self,
        name: &str,
        o: &ObjectDesc,
        m: &MaterialDesc,
        shape: &MapShape,
        rule: Option<&HeightRule>,
        camera: &Camera,
    ) {
        let [ju, jv] = reference_jacobian(o);
        let texel = [ju / f64::from(shape.width), jv / f64::from(shape.height)];
        self.plan.texel_sizes.push((name.to_string(), texel));
        if let BaseSurface::Plane { size, tile, .. } = o.surface {
            let world = (size[0] / tile[0]) / (size[1] / tile[1]);
            let map = f64::from(shape.width) / f64::from(shape.height);
            let off = (world / map - 1.0).abs();
            if off > 0.01 {
                self.plan.warnings.push(format!(
                    "{name}: the plane's tile is {:.4}x{:.4} world units but its height map is {}x{} texels: the map is stretched {:.1} % along one side",
                    size[0] / tile[0],
                    size[1] / tile[1],
                    shape.width,
                    shape.height,
                    100.0 * off
                ));
            }
        }
        if let BaseSurface::Plane { tile, .. } = o.surface {
            let side = shape.width.max(shape.height);
            if let Some((spacing, below)) = f32_uv_spacing(tile[0].abs().max(tile[1].abs()), side) {
                self.plan.warnings.push(format!(
                    "{name}: its uv reaches {:e}, where f32 holds uv to {spacing:.3} texels of its {}x{} map: the relief is quantised (every technique, the analysis targets; the truth is f64); keep the tile below {below} for 1/16-texel uv",
                    tile[0].abs().max(tile[1].abs()),
                    shape.width,
                    shape.height
                ));
            }
        }
        if let Some(r) = rule {
            self.flat_relief_check(name, o, m, r, texel);
        }
        let levels = rule.map_or(if shape.bits == 8 { 255 } else { 65535 }, |r| r.hi - r.lo);
        if levels <= 255 && m.height_scale > 0.0 {
            let step = m.height_scale / f64::from(levels);
            let centre = object_model_view(camera, o).transform_point3(DVec3::ZERO);
            let distance = centre.length().max(camera.near);
            let pixel = 2.0 * distance * (0.5 * camera.fov_y_deg.to_radians()).tan()
                / f64::from(camera.height);
            let ranged = rule.is_some_and(|r| r.from != RangeSource::Depth);
            if step > pixel && !ranged {
                self.plan.warnings.push(format!(
                    "{name}: its 8-bit height map steps {step:.4e} world units ({:.2} pixels at its distance): the relief terraces; a 16-bit map steps 257x finer",
                    step / pixel
                ));
            } else if step > pixel {
                self.plan.warnings.push(format!(
                    "{name}: its height map steps {step:.4e} world units ({:.2} pixels at its distance): the relief terraces; its height_range spans {levels} stored values from h = 0 to 1",
                    step / pixel
                ));
            }
        }
    }

    /// Warns where `o`'s relief spans under a tenth of a texel's world
    /// size (`texel`, world units per texel along u and v): every
    /// technique then draws it flat and every metric reads about 0. A
    /// constant map (no relief at all) is left alone: it is flat on
    /// purpose.
    fn flat_relief_check(
        &mut self,
        name: &str,
        o: &ObjectDesc,
        m: &MaterialDesc,
        rule: &HeightRule,
        texel: [f64; 2],
    ) {
        let scale = o.transform.scale.unwrap_or(1.0);
        let relief = m.height_scale * scale * rule.span();
        let size = texel[0].max(texel[1]);
        if relief > 0.0 && relief < 0.1 * size {
            let hint = if rule.from == RangeSource::Map {
                "raise height_scale"
            } else {
                "set height_range = \"map\" or raise height_scale"
            };
            self.plan.warnings.push(format!(
                "{name}: its relief spans {relief:.3e} world units ({rule}), under a tenth of its {size:.3e}-unit texel: it renders flat; {hint}"
            ));
        }
    }

    /// Warns where a plane's relief top covers less than half the pixels
    /// its slab spans (a view within a fraction of a degree of the plane,
    /// from outside the shell): a technique that draws on the base mesh
    /// shades only where the top rasterises, while the truth also sees the
    /// slab's sides.
    pub(super) fn grazing_check(
        &mut self,
        name: &str,
        o: &ObjectDesc,
        m: &MaterialDesc,
        camera: &Camera,
    ) {
        let BaseSurface::Plane { size, .. } = o.surface else {
            return;
        };
        if m.height_scale <= 0.0 {
            return;
        }
        let scale = o.transform.scale.unwrap_or(1.0);
        let rotation = crate::scene::rotation(&o.transform);
        let origin = DVec3::from(o.transform.translation);
        let (lo, hi) = (-m.height_scale * m.z0, m.height_scale * (1.0 - m.z0));
        let mut top = Vec::new();
        let mut all = Vec::new();
        for (y, is_top) in [(hi, true), (lo, false)] {
            for [x, z] in [[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]] {
                let local = DVec3::new(x * size[0] * scale, y, z * size[1] * scale);
                let Some((px, _)) = camera.project(origin + rotation * local) else {
                    return;
                };
                all.push(px);
                if is_top {
                    top.push(px);
                }
            }
        }
        let slab = polygon_area(&convex_hull(all));
        let covered = polygon_area(&top);
        if slab >= 4.0 && covered < 0.5 * slab {
            let normal = rotation * DVec3::Y;
            let to_eye = (camera.eye - origin).normalize_or_zero();
            let elevation = normal.dot(to_eye).abs().asin().to_degrees();
            self.plan.warnings.push(format!(
                "{name}: seen {elevation:.3} degrees off its plane, its relief's top covers {covered:.1} pixels of the {slab:.0} its slab spans: {} draws only where the top rasterises, while the truth also sees the slab's sides",
                m.technique
            ));
        }
    }
}
