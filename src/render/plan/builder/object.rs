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
    AdaptiveCells, DrawMode, OBJECT_UBO_BYTES, PlannedMaterial, PlannedObject, object_block_item,
    surface_kind,
};
use crate::render::report::UploadKind;
use crate::render::tess;
use crate::scene::camera::Camera;
use crate::scene::desc::{LoadedScene, MaterialDesc, ObjectDesc};
use crate::scene::maps::reference_jacobian;
use crate::scene::mesh::{Mesh, MeshError, Vertex, chord_error};
use crate::scene::surface::BaseSurface;
use crate::surface::tess_bound::PatchGrid;
use crate::surface::{BitDepth, HeightMap};
use crate::technique;

fn mesh_bytes(surface: &BaseSurface, density: [u32; 2]) -> (u64, u64) {
    let (vertices, triangles) = crate::scene::mesh::planned_size(surface, density);
    (vertices * u64::from(Vertex::STRIDE), 3 * triangles * 4)
}

/// The slab walls' vertex and index bytes (four quads).
const WALL_BYTES: u64 = 16 * Vertex::STRIDE as u64 + 24 * 4;

/// An object's mesh as planned: its grid, triangles and bytes, and the
/// quad patch grid or adaptive cells it is built on.
struct ObjectMesh {
    /// `[nu, nv]`: the scene's density, or the technique's patch grid.
    density: [u32; 2],
    /// Triangles of the mesh (before any tessellation).
    triangles: u64,
    /// Vertex and index bytes.
    bytes: (u64, u64),
    /// The quad domain's patch grid, where the material asks for quads.
    quad_grid: Option<PatchGrid>,
    /// The adaptive dense mesh's cells, where the technique builds one.
    cell_levels: Option<AdaptiveCells>,
}

/// What the steps of one object read: its name, its description, its
/// material as described and as planned, and the scene's camera.
#[derive(Clone, Copy)]
struct ObjectInput<'b> {
    name: &'b str,
    o: &'b ObjectDesc,
    m: &'b MaterialDesc,
    pm: &'b PlannedMaterial,
    camera: &'b Camera,
}

/// Names object `name` in a mesh's error.
fn mesh_error(name: &str) -> impl Fn(MeshError) -> RenderError + '_ {
    move |e| input(format!("{name}: {e}"))
}

/// Refuses what an imported glTF mesh cannot carry: the tessellation error
/// bound, quad patches and the adaptive mesh are laid on an analytic
/// base's regular patch grid.
fn check_mesh_base(name: &str, o: &ObjectDesc, pm: &PlannedMaterial) -> Result<(), RenderError> {
    let t = pm.tunables.technique();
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
    Ok(())
}

/// The height map's pixels (a 1x1 flat map where the material has none):
/// the bound's table and the error mode's view need them (the one
/// prediction that reads them).
fn height_pixels(
    scene: &LoadedScene,
    pm: &PlannedMaterial,
    m: &MaterialDesc,
) -> Result<HeightMap, RenderError> {
    match crate::scene::maps::material_height(scene, &pm.name, m).map_err(input)? {
        Some(h) => Ok(h),
        None => HeightMap::from_fn(1, 1, BitDepth::Sixteen, |_, _| 0.0).map_err(input),
    }
}

impl Builder<'_> {
    /// Every object, in scene order.
    pub(super) fn objects(&mut self, camera: &Camera) -> Result<(), RenderError> {
        let desc = &self.scene.desc;
        for (i, o) in desc.objects.iter().enumerate() {
            self.object(i, o, camera)?;
        }
        Ok(())
    }

    /// Object `i`: its mesh, the tessellation twin, its draws and their
    /// blocks, its material instance and the workarounds it needs.
    fn object(&mut self, i: usize, o: &ObjectDesc, camera: &Camera) -> Result<(), RenderError> {
        let desc = &self.scene.desc;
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
        let x = ObjectInput {
            name: &name,
            o,
            m,
            pm: &pm,
            camera,
        };
        let mesh = self.object_mesh(x)?;
        let (vb, ib) = mesh.bytes;
        self.upload(format!("{name}-vertices"), UploadKind::Buffer, vb);
        self.upload(format!("{name}-indices"), UploadKind::Buffer, ib);
        let draws = self.draws(x);
        for slot in 0..self.plan.frames_in_flight {
            for mode in &draws {
                self.upload(
                    object_block_item(&name, *mode, slot),
                    UploadKind::Uniform,
                    OBJECT_UBO_BYTES,
                );
            }
        }
        let mut walls = false;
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
        let tessellated = t.stages.tess_control.is_some();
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
            density: mesh.cell_levels.as_ref().map_or(mesh.density, |c| c.grid),
            triangles: mesh.triangles,
            draws,
            walls,
            sides: matches!(o.surface, BaseSurface::Plane { .. }).then_some(o.relief_sides),
            patches_per_draw: if split { PATCHES_PER_DRAW } else { 0 },
            quad_grid: mesh.quad_grid,
            tessellated,
            cell_levels: mesh.cell_levels,
        });
        Ok(())
    }

    /// Object `name`'s mesh: its density and size, its chord error and map
    /// checks, the adaptive mesh where the technique builds one, and the
    /// tessellation twin's prediction for a tessellated technique.
    fn object_mesh(&mut self, x: ObjectInput) -> Result<ObjectMesh, RenderError> {
        let ObjectInput {
            name,
            o,
            m,
            pm,
            camera,
        } = x;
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
        let chord = chord_error(&o.surface, nu, nv).map_err(mesh_error(name))?;
        let s = o.transform.scale.unwrap_or(1.0);
        self.plan
            .chord_errors
            .push((name.to_string(), chord.max * s, chord.rms * s));
        if let Some(shape) = pm.height_map {
            self.map_checks(name, o, m, &shape, pm.height_rule.as_ref(), camera);
        }
        check_mesh_base(name, o, pm)?;
        let mut cell_levels = None;
        let quad_grid = t
            .quad_patches(&pm.tunables)
            .then(|| tess::patch_layout(t, &pm.tunables, o, map));
        let mut bytes = mesh_bytes(&o.surface, [nu, nv]);
        if quad_grid.is_some() {
            // Four indices a patch, not six a grid quad.
            bytes.1 = bytes.1 / 6 * 4;
        }
        if let Some(a) = t.adaptive_mesh(&pm.tunables) {
            let g = {
                let texels = pm.tunables.get("patch_texels");
                let (w, h) = map.unwrap_or((1, 1));
                tess::patch_density(&o.surface, w, h, texels)
            };
            let height = height_pixels(self.scene, pm, m)?;
            let table =
                tess::error_table_for(&o.surface, g, &height, m).map_err(mesh_error(name))?;
            let levels = tess::adaptive_levels(
                &table,
                &tess::ErrorView::of(camera, o, m, 0.0),
                pm.tunables.get(a.max_error_px) as f32,
                &o.surface,
                &object_model_view(camera, o),
            );
            let mesh = Mesh::adaptive(&o.surface, g[0], g[1], &levels).map_err(mesh_error(name))?;
            triangles = mesh.triangle_count() as u64;
            bytes = (
                (mesh.vertices.len() * Vertex::STRIDE as usize) as u64,
                (mesh.indices.len() * 4) as u64,
            );
            cell_levels = Some(AdaptiveCells {
                grid: g,
                levels,
                max_error_px: pm.tunables.get(a.max_error_px),
            });
        }
        if t.stages.tess_control.is_some() {
            self.predict_tessellation(x, quad_grid.as_ref(), [nu, nv])?;
        }
        Ok(ObjectMesh {
            density: [nu, nv],
            triangles,
            bytes,
            quad_grid,
            cell_levels,
        })
    }

    /// The tessellation twin's prediction for tessellated object `name`
    /// on its patch mesh (`quad_grid`'s quads, or the `[nu, nv]` triangle
    /// patches), with the error bound's table where the material has one.
    fn predict_tessellation(
        &mut self,
        x: ObjectInput,
        quad_grid: Option<&PatchGrid>,
        [nu, nv]: [u32; 2],
    ) -> Result<(), RenderError> {
        let ObjectInput {
            name,
            o,
            m,
            pm,
            camera,
        } = x;
        let mesh = match quad_grid {
            Some(g) => Mesh::quad_patches(&o.surface, g),
            None => Mesh::tessellate(&o.surface, nu, nv),
        }
        .map_err(mesh_error(name))?;
        let map = pm.height_map.map(|s| s.size());
        let p = tess::FactorParams::of(&pm.tunables, map.unwrap_or((1, 1)));
        let mv = object_model_view(camera, o);
        let table = match pm
            .derived
            .iter()
            .find(|d| matches!(d, PlannedDerived::TessBound { .. }))
        {
            Some(d) => derived::tess_error_table(d, &height_pixels(self.scene, pm, m)?, m),
            None => None,
        };
        let view = table
            .as_ref()
            .map(|t| (t, tess::ErrorView::of(camera, o, m, p.max_error_world)));
        self.plan.tessellation.push(tess::predict(
            name,
            &p,
            &mesh,
            &mv,
            camera,
            self.plan.device.max_tessellation_level,
            view,
            quad_grid.is_some(),
        ));
        Ok(())
    }

    /// Object `name`'s draw modes: from outside, and from inside its shell
    /// (the eye in a plane's shell, offscreen) or its walls from outside;
    /// with the warnings of a grazing view or an eye in the slab.
    fn draws(&mut self, x: ObjectInput) -> Vec<DrawMode> {
        let ObjectInput {
            name,
            o,
            m,
            pm,
            camera,
        } = x;
        let t = pm.tunables.technique();
        let mut draws = vec![DrawMode::Outside];
        let inside =
            !self.options.target.is_host() && pm.inside.is_some() && eye_inside_shell(camera, o, m);
        let outside_walls =
            !inside && pm.walls.is_some() && (draws_walls_outside(o, m) || draws_skirt(o, m));
        // Where the walls are drawn the slab's sides are too.
        if !inside && !outside_walls && t.base_mesh == technique::BaseMesh::Scene {
            self.grazing_check(name, o, m, camera);
        }
        if inside {
            self.plan.inside_shell.push(name.to_string());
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
                    .push(slab_warning(name, &o.material, m, t, o, &eye));
            }
        }
        draws
    }
}
