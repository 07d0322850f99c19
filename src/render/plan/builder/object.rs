//! The objects' step of the builder: each object's mesh (the scene's
//! density, a patch grid or an adaptive dense mesh), chord error,
//! tessellation twin, draw modes, uploads and instance.

use super::Builder;
use crate::render::derived::{self, PlannedDerived};
use crate::render::error::{RenderError, input};
use crate::render::maps::NormalSource;
use crate::render::plan::device::{LAVAPIPE_PATCH_SPLIT, PATCHES_PER_DRAW};
use crate::render::plan::shell::{
    draws_skirt, draws_walls_outside, eye_in_slab, eye_inside_shell, object_model_view,
    slab_warning,
};
use crate::render::plan::types::{
    AdaptiveCells, DrawMode, OBJECT_UBO_BYTES, PlannedObject, object_block_item, surface_kind,
};
use crate::render::report::UploadKind;
use crate::render::tess;
use crate::scene::camera::Camera;
use crate::scene::maps::reference_jacobian;
use crate::scene::mesh::{Mesh, Vertex, chord_error};
use crate::scene::surface::BaseSurface;
use crate::surface::BitDepth;
use crate::technique;

fn mesh_bytes(surface: &BaseSurface, density: [u32; 2]) -> (u64, u64) {
    let (vertices, triangles) = crate::scene::mesh::planned_size(surface, density);
    (vertices * u64::from(Vertex::STRIDE), 3 * triangles * 4)
}

/// The slab walls' vertex and index bytes (four quads).
const WALL_BYTES: u64 = 16 * Vertex::STRIDE as u64 + 24 * 4;

impl Builder<'_> {
    pub(super) fn objects(&mut self, camera: &Camera) -> Result<(), RenderError> {
        let desc = &self.scene.desc;
        let max_level = self.plan.device.max_tessellation_level;
        for (i, o) in desc.objects.iter().enumerate() {
            let name = o.name.clone().unwrap_or_else(|| format!("object{i}"));
            let Some(mi) = self
                .plan
                .materials
                .iter()
                .position(|pm| pm.name == o.material)
            else {
                return Err(input(format!(
                    "objects[{i}].material: unknown material '{}'",
                    o.material
                )));
            };
            let pm = self.plan.materials[mi].clone();
            let m = &desc.materials[&o.material];
            let t = pm.tunables.technique();
            let map = pm.height_map.map(|s| s.size());
            let [nu, nv] = tess::base_density(t, &pm.tunables, o, map);
            let mut triangles = crate::scene::mesh::planned_size(&o.surface, [nu, nv]).1;
            if triangles > crate::scene::mesh::MAX_TRIANGLES {
                return Err(input(format!(
                    "{name}: [{nu}, {nv}] quads ({triangles} triangles) exceed {}; lower the technique's level",
                    crate::scene::mesh::MAX_TRIANGLES
                )));
            }
            let mesh_error = |e: crate::scene::mesh::MeshError| input(format!("{name}: {e}"));
            let chord = chord_error(&o.surface, nu, nv).map_err(mesh_error)?;
            let s = o.transform.scale.unwrap_or(1.0);
            self.plan
                .chord_errors
                .push((name.clone(), chord.max * s, chord.rms * s));
            if let Some(shape) = pm.height_map {
                self.map_checks(&name, o, m, &shape, camera);
            }
            let tessellated = t.stages.tess_control.is_some();
            if o.surface.mesh_base().is_some()
                && pm
                    .derived
                    .iter()
                    .any(|d| matches!(d, PlannedDerived::TessBound { .. }))
            {
                // The bound is laid on an analytic base's regular patch grid
                // (surface/tess_bound.rs); a mesh's triangles are no grid.
                return Err(input(format!(
                    "{name}: material '{}' ({}) needs the tessellation error bound, which is laid on an analytic base's regular patch grid; an imported glTF mesh has none: pick another mode of the technique",
                    o.material, t.name
                )));
            }
            if o.surface.mesh_base().is_some() && t.quad_patches(&pm.tunables) {
                // Quad patches are the cells of an analytic base's grid.
                return Err(input(format!(
                    "{name}: material '{}' ({}) asks for quad patches, which are the cells of an analytic base's patch grid; an imported glTF mesh's patches are its triangles: use the triangle domain",
                    o.material, t.name
                )));
            }
            if o.surface.mesh_base().is_some() && t.adaptive_mesh(&pm.tunables).is_some() {
                // The adaptive mesh's cells are the analytic base's patch grid.
                return Err(input(format!(
                    "{name}: material '{}' ({}) asks for the adaptive mesh, whose cells are an analytic base's regular patch grid; an imported glTF mesh has none: pick another mode of the technique",
                    o.material, t.name
                )));
            }
            // The bound's table and the error mode's view need the height
            // map's pixels (the one prediction that reads them).
            let height = || -> Result<crate::surface::HeightMap, RenderError> {
                match crate::scene::maps::material_height(self.scene, &pm.name, m).map_err(input)? {
                    Some(h) => Ok(h),
                    None => crate::surface::HeightMap::from_fn(1, 1, BitDepth::Sixteen, |_, _| 0.0)
                        .map_err(input),
                }
            };
            let error_view = || {
                let (lo, hi) = o.surface.uv_bounds();
                let viewport = glam::DVec2::new(camera.width as f64, camera.height as f64);
                tess::ErrorView {
                    uv_bounds: [lo[0] as f32, lo[1] as f32, hi[0] as f32, hi[1] as f32],
                    px_per_unit: tess::pixels_per_unit(&camera.projection(), viewport, s),
                    pad: (s * m.height_scale.abs() * m.z0.max(1.0 - m.z0)) as f32,
                }
            };
            let mut cell_levels = None;
            let quad_grid = t
                .quad_patches(&pm.tunables)
                .then(|| tess::patch_layout(t, &pm.tunables, o, map));
            let mut mesh_size = mesh_bytes(&o.surface, [nu, nv]);
            if quad_grid.is_some() {
                // Four indices a patch, not six a grid quad.
                mesh_size.1 = mesh_size.1 / 6 * 4;
            }
            if let Some(a) = t.adaptive_mesh(&pm.tunables) {
                let g = {
                    let texels = pm.tunables.get("patch_texels");
                    let (w, h) = map.unwrap_or((1, 1));
                    tess::patch_density(&o.surface, w, h, texels)
                };
                let table =
                    tess::error_table_for(&o.surface, g, &height()?, m).map_err(mesh_error)?;
                let levels = tess::adaptive_levels(
                    &table,
                    &error_view(),
                    pm.tunables.get(a.max_error_px) as f32,
                    &o.surface,
                    &object_model_view(camera, o),
                );
                let mesh = Mesh::adaptive(&o.surface, g[0], g[1], &levels).map_err(mesh_error)?;
                triangles = mesh.triangle_count() as u64;
                mesh_size = (
                    (mesh.vertices.len() * Vertex::STRIDE as usize) as u64,
                    (mesh.indices.len() * 4) as u64,
                );
                cell_levels = Some(AdaptiveCells {
                    grid: g,
                    levels,
                    max_error_px: pm.tunables.get(a.max_error_px),
                });
            }
            if tessellated {
                let mesh = match &quad_grid {
                    Some(g) => Mesh::quad_patches(&o.surface, g),
                    None => Mesh::tessellate(&o.surface, nu, nv),
                }
                .map_err(mesh_error)?;
                let p = tess::FactorParams::of(&pm.tunables, map.unwrap_or((1, 1)));
                let mv = object_model_view(camera, o);
                let table = match pm
                    .derived
                    .iter()
                    .find(|d| matches!(d, PlannedDerived::TessBound { .. }))
                {
                    Some(d) => derived::tess_error_table(d, &height()?, m),
                    None => None,
                };
                let view = table.as_ref().map(|t| (t, error_view()));
                self.plan.tessellation.push(tess::predict(
                    &name,
                    &p,
                    &mesh,
                    &mv,
                    camera,
                    max_level,
                    view,
                    quad_grid.is_some(),
                ));
            }
            let (vb, ib) = mesh_size;
            self.upload(format!("{name}-vertices"), UploadKind::Buffer, vb);
            self.upload(format!("{name}-indices"), UploadKind::Buffer, ib);
            let mut draws = vec![DrawMode::Outside];
            let mut walls = false;
            let inside = !self.options.target.is_host()
                && pm.inside.is_some()
                && eye_inside_shell(camera, o, m);
            let outside_walls =
                !inside && pm.walls.is_some() && (draws_walls_outside(o, m) || draws_skirt(o, m));
            // Where the walls are drawn the slab's sides are too.
            if !inside && !outside_walls && t.base_mesh == technique::BaseMesh::Scene {
                self.grazing_check(&name, o, m, camera);
            }
            if inside {
                self.plan.inside_shell.push(name.clone());
                draws.extend([
                    DrawMode::InsideBase,
                    DrawMode::InsideShell,
                    DrawMode::InsideWall,
                ]);
            } else {
                if outside_walls {
                    draws.push(DrawMode::OutsideWall);
                }
                // Beside a plane's edges its walls face the eye.
                if t.rides_shell
                    && let Some(eye) = eye_in_slab(camera, o, m)
                    && !(eye.beside && outside_walls)
                {
                    self.plan
                        .warnings
                        .push(slab_warning(&name, &o.material, m, t, o, &eye));
                }
            }
            for slot in 0..self.plan.frames_in_flight {
                for mode in &draws {
                    self.upload(
                        object_block_item(&name, *mode, slot),
                        UploadKind::Uniform,
                        OBJECT_UBO_BYTES,
                    );
                }
            }
            if draws.len() > 1 && matches!(o.surface, BaseSurface::Plane { .. }) {
                walls = true;
                self.upload(format!("{name}-walls"), UploadKind::Buffer, WALL_BYTES);
            }
            let jacobian = if matches!(pm.normal, Some(NormalSource::Derived)) {
                reference_jacobian(o)
            } else {
                [1.0, 1.0]
            };
            let Some(instance) = self
                .plan
                .instances
                .iter()
                .position(|x| x.material == mi && x.jacobian == jacobian)
            else {
                return Err(input(format!(
                    "objects[{i}].material: unknown material '{}'",
                    o.material
                )));
            };
            let split = tessellated && self.plan.device.lavapipe;
            if split && !self.plan.workarounds.contains(&LAVAPIPE_PATCH_SPLIT) {
                self.plan.workarounds.push(LAVAPIPE_PATCH_SPLIT);
            }
            self.plan.objects.push(PlannedObject {
                name,
                material: o.material.clone(),
                material_index: mi,
                instance,
                surface: surface_kind(&o.surface).to_string(),
                density: cell_levels.as_ref().map_or([nu, nv], |c| c.grid),
                triangles,
                draws,
                walls,
                sides: matches!(o.surface, BaseSurface::Plane { .. }).then_some(o.relief_sides),
                patches_per_draw: if split { PATCHES_PER_DRAW } else { 0 },
                quad_grid,
                tessellated,
                cell_levels,
            });
        }
        Ok(())
    }
}
