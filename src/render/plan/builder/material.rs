//! The materials' step of the builder: each material's maps, derived maps,
//! tunables, defines and pipeline variants, then every material's uploads
//! and instances.

use super::Builder;
use crate::render::derived::{self, PlannedDerived};
use crate::render::error::{RenderError, input};
use crate::render::maps::{MapShape, NormalSource, height_texel_bytes};
use crate::render::plan::shell::{draws_skirt, draws_walls_outside, eye_inside_shell};
use crate::render::plan::types::{
    ALBEDO_MAP_DEFINE, DOUBLE_SIDED_DEFINE, DRAW_MODES_DEFINE, HARDWARE_SAMPLING_DEFINE,
    HEIGHT_GATHER_DEFINE, MATERIAL_UBO_BYTES, POW2_MAPS_DEFINE, PipelineSet, PlannedInstance,
    PlannedMaterial, Variant, accumulation_words,
};
use crate::render::report::UploadKind;
use crate::scene::camera::Camera;
use crate::scene::desc::{LightDesc, LoadedScene, MaterialDesc, ObjectDesc, Sampling};
use crate::scene::maps::reference_jacobian;
use crate::surface::AddressMode;
use crate::technique::{
    self, AccumulationFormat, MapKind, ParamKind, PassWhen, ResolvedTunables, TechniqueInfo,
};

/// The size and depth of the height map material `m` describes.
fn height_shape(
    scene: &LoadedScene,
    name: &str,
    m: &MaterialDesc,
) -> Result<Option<MapShape>, RenderError> {
    crate::scene::maps::material_height_shape(scene, name, m)
        .map(|s| s.map(MapShape::of))
        .map_err(input)
}

/// Whether a pass runs for material `m` (its tunables `tunables`) in a
/// scene lit by `lights`.
fn pass_runs(
    pass: &technique::PassDesc,
    tunables: &ResolvedTunables,
    lights: &[LightDesc],
) -> bool {
    match pass.when {
        PassWhen::Always => true,
        PassWhen::ColoredLight => {
            let Some(first) = lights.first() else {
                return false;
            };
            let c = match first {
                LightDesc::Directional { color, .. } | LightDesc::Point { color, .. } => *color,
            };
            let grey = c[0] == c[1] && c[1] == c[2];
            !grey || tunables.get("colored_light") != 0.0
        }
        PassWhen::Choice { param, option } => {
            let Some(ParamKind::Choice { options }) =
                tunables.technique().param(param).map(|p| p.kind)
            else {
                return false;
            };
            options
                .iter()
                .position(|o| *o == option)
                .is_some_and(|i| tunables.get(param) == i as f64)
        }
    }
}

/// A shell-riding technique's height samples can be gathered: measurement
/// sampling (the renderer's one sampler then filters nothing and wraps by
/// repeat), the material addressed `repeat`, its sampled height map a power
/// of two a side (the sampler's wrap is then the mask asp_address takes).
fn height_gather(
    rides_shell: bool,
    sampling: Sampling,
    address: AddressMode,
    height_sampled: bool,
    height: Option<MapShape>,
) -> bool {
    rides_shell
        && sampling == Sampling::Measurement
        && address == AddressMode::Repeat
        && height_sampled
        && height.is_some_and(|h| h.width.is_power_of_two() && h.height.is_power_of_two())
}

/// The material's shaders address at least one texture with `asp_address`
/// (the sampled height map, the albedo map, the derived maps') and every
/// one is a power of two along both axes (a material with none, vertex-lit,
/// keeps its variant as it was).
fn pow2_maps(
    height_sampled: bool,
    height: Option<MapShape>,
    albedo: Option<[u32; 2]>,
    derived: &[PlannedDerived],
) -> bool {
    let mut sizes: Vec<[u32; 2]> = derived.iter().flat_map(derived::addressed_sizes).collect();
    if height_sampled && let Some(h) = height {
        sizes.push([h.width, h.height]);
    }
    sizes.extend(albedo);
    !sizes.is_empty()
        && sizes
            .iter()
            .all(|s| s[0].is_power_of_two() && s[1].is_power_of_two())
}

/// A material's maps as planned: its height map, normal map source,
/// albedo map and derived maps.
struct MaterialMaps {
    /// The height map is loaded or generated (for the shader, or only as
    /// the source of a derived map).
    height: bool,
    /// The technique's shaders sample the height map.
    height_sampled: bool,
    /// The height map's size and depth.
    height_map: Option<MapShape>,
    /// How its stored texels become heights.
    height_rule: Option<crate::scene::maps::HeightRule>,
    /// Where its normal map comes from.
    normal: Option<NormalSource>,
    /// The reference Jacobians a derived normal map is baked for.
    derived_for: Vec<[f64; 2]>,
    /// The precomputed maps its technique declares.
    derived: Vec<PlannedDerived>,
    /// The albedo map's size, from its header.
    albedo_size: Option<[u32; 2]>,
}

impl Builder<'_> {
    /// Material `name` (drawn with `t`): its maps, then its variants (the
    /// fill pipelines, then those of its other draw modes).
    pub(super) fn material(
        &mut self,
        name: &str,
        m: &MaterialDesc,
        t: &'static TechniqueInfo,
        camera: &Camera,
    ) -> Result<PlannedMaterial, RenderError> {
        let desc = &self.scene.desc;
        let tunables = ResolvedTunables::resolve(t, name, m).map_err(input)?;
        let objects: Vec<&ObjectDesc> =
            desc.objects.iter().filter(|o| o.material == name).collect();
        let maps = self.material_maps(name, m, t, &tunables, &objects)?;
        let base = self.base_variant(m, t, &tunables, &maps);
        let accumulation = self.accumulation(name, t, &tunables)?;
        let pipelines = self.fill_pipelines(t, &tunables, &base, accumulation);
        let (inside, walls, overlay) = self.mode_variants(m, t, &objects, &base, camera);
        Ok(PlannedMaterial {
            name: name.to_string(),
            technique: t.name,
            tunables,
            height: maps.height,
            height_sampled: maps.height_sampled,
            height_map: maps.height_map,
            height_rule: maps.height_rule,
            normal: maps.normal,
            derived_for: maps.derived_for,
            derived: maps.derived,
            albedo_map: maps.albedo_size.is_some(),
            albedo_size: maps.albedo_size,
            pipelines,
            inside,
            walls,
            overlay,
        })
    }

    /// The maps material `name` needs: the height map (sampled, or only a
    /// derived map's source), the normal map's source and the Jacobians a
    /// derived one is baked for, the albedo map, the derived maps.
    fn material_maps(
        &self,
        name: &str,
        m: &MaterialDesc,
        t: &'static TechniqueInfo,
        tunables: &ResolvedTunables,
        objects: &[&ObjectDesc],
    ) -> Result<MaterialMaps, RenderError> {
        let needs_height = t.uses(MapKind::Height) || t.uses(MapKind::Displacement);
        let given = self.scene.memory_maps().normals.get(name);
        let normal = t
            .uses(MapKind::Normal)
            .then(|| match (given, m.normal_file()) {
                (Some(img), _) => NormalSource::Pixels([img.width(), img.height()]),
                (None, Some(p)) => NormalSource::Loaded(self.scene.resolve(p)),
                (None, None) => NormalSource::Derived,
            });
        let mut derived_for: Vec<[f64; 2]> = Vec::new();
        if matches!(normal, Some(NormalSource::Derived)) {
            for o in objects {
                let j = reference_jacobian(o);
                if !derived_for.contains(&j) {
                    derived_for.push(j);
                }
            }
        }
        let height = needs_height || matches!(normal, Some(NormalSource::Derived));
        let (height_map, height_rule) = if height {
            (
                height_shape(self.scene, name, m)?,
                crate::scene::maps::material_height_rule(self.scene, name, m).map_err(input)?,
            )
        } else {
            (None, None)
        };
        let albedo_size =
            crate::scene::maps::material_albedo_size(self.scene, name, m).map_err(input)?;
        let input_of = derived::PlanInput {
            scene: self.scene,
            material: name,
            desc: m,
            tunables,
            height: height_map,
            normal: normal.as_ref(),
            objects,
        };
        let planned: Vec<PlannedDerived> = t
            .derived_kinds(tunables)
            .iter()
            .filter(|k| derived::applies(**k, objects))
            .map(|k| derived::plan(*k, &input_of))
            .collect::<Result<_, _>>()?;
        Ok(MaterialMaps {
            height,
            height_sampled: needs_height,
            height_map,
            height_rule,
            normal,
            derived_for,
            derived: planned,
            albedo_size,
        })
    }

    /// The variant every pipeline of the material starts from: its
    /// technique, specialization values and defines (the tunables', and
    /// those its maps and the sampling mode call for), the render options'
    /// flags and target, its patches' control points.
    fn base_variant(
        &self,
        m: &MaterialDesc,
        t: &'static TechniqueInfo,
        tunables: &ResolvedTunables,
        maps: &MaterialMaps,
    ) -> Variant {
        let mut defines = tunables.defines();
        if pow2_maps(
            maps.height_sampled,
            maps.height_map,
            maps.albedo_size,
            &maps.derived,
        ) {
            defines.push((POW2_MAPS_DEFINE.to_string(), "1".to_string()));
        }
        if self.plan.sampling == Sampling::Hardware {
            defines.push((HARDWARE_SAMPLING_DEFINE.to_string(), "1".to_string()));
        }
        if maps.albedo_size.is_some() {
            defines.push((ALBEDO_MAP_DEFINE.to_string(), "1".to_string()));
        }
        if height_gather(
            t.rides_shell,
            self.plan.sampling,
            m.address,
            maps.height_sampled,
            maps.height_map,
        ) {
            defines.push((HEIGHT_GATHER_DEFINE.to_string(), "1".to_string()));
        }
        for d in &maps.derived {
            if let Some(name) = derived::define(d.kind()) {
                defines.push((name.to_string(), "1".to_string()));
            }
        }
        let double_sided = m.double_sided == Some(true);
        if double_sided {
            defines.push((DOUBLE_SIDED_DEFINE.to_string(), "1".to_string()));
        }
        Variant {
            technique: t.name,
            pass: None,
            specialization: tunables.specialization(),
            defines,
            analysis: self.options.analysis,
            flag_back_faces: self.options.flag_back_faces,
            wireframe: false,
            inside: false,
            skirt: false,
            walls: false,
            double_sided,
            target: self.options.target,
            accumulation: None,
            patch_points: match (t.stages.tess_control, t.quad_patches(tunables)) {
                (None, _) => 0,
                (Some(_), false) => 3,
                (Some(_), true) => 4,
            },
            vertex: crate::render::options::VertexInput::Own,
            depth_only: None,
        }
    }

    /// The accumulation target's format material `name` draws into (`None`
    /// for a single-pass technique); refused on a host frame, or where an
    /// earlier multi-pass material draws into another format.
    fn accumulation(
        &mut self,
        name: &str,
        t: &'static TechniqueInfo,
        tunables: &ResolvedTunables,
    ) -> Result<Option<AccumulationFormat>, RenderError> {
        let host = self.options.target.is_host();
        if host && t.is_multi_pass() {
            return Err(input(format!(
                "materials.{name}.technique: '{}' draws in {} passes into its own accumulation target; a host frame records single-pass techniques only",
                t.name,
                t.passes.len()
            )));
        }
        let accumulation = t.accumulation_format(tunables);
        if let Some(f) = accumulation {
            // One accumulation target per frame: every multi-pass material
            // of the scene must draw into the same format.
            match self.accumulation_of {
                Some((ref other, g)) if g != f => {
                    return Err(input(format!(
                        "materials.{name}: '{}' draws into an {} accumulation target, but materials.{other} into {}; a frame has one (give both the same mode)",
                        t.name,
                        accumulation_words(f),
                        accumulation_words(g)
                    )));
                }
                Some(_) => {}
                None => self.accumulation_of = Some((name.to_string(), f)),
            }
        }
        Ok(accumulation)
    }

    /// The fill pipelines: one in the main pass, or one per pass that runs
    /// in this scene.
    fn fill_pipelines(
        &mut self,
        t: &'static TechniqueInfo,
        tunables: &ResolvedTunables,
        base: &Variant,
        accumulation: Option<AccumulationFormat>,
    ) -> PipelineSet {
        if t.is_multi_pass() {
            let mut passes = Vec::new();
            for (i, pass) in t.passes.iter().enumerate() {
                if pass_runs(pass, tunables, &self.scene.desc.lights) {
                    let v = self.variant(Variant {
                        pass: Some(i),
                        accumulation,
                        ..base.clone()
                    });
                    passes.push((i, v));
                }
            }
            PipelineSet::Passes(passes)
        } else {
            PipelineSet::Single(self.variant(base.clone()))
        }
    }

    /// The pipelines of the material's other draws, `(inside, walls,
    /// overlay)`: the both-faces one (the eye inside a shell, or walls
    /// drawn from outside), the walls' (that one, or the skirt), the
    /// wireframe overlay.
    fn mode_variants(
        &mut self,
        m: &MaterialDesc,
        t: &'static TechniqueInfo,
        objects: &[&ObjectDesc],
        base: &Variant,
        camera: &Camera,
    ) -> (Option<usize>, Option<usize>, Option<usize>) {
        let host = self.options.target.is_host();
        // A host frame's camera moves: it records the outside draws only.
        let held = !host && objects.iter().any(|o| eye_inside_shell(camera, o, m));
        // The walls from outside: the rasteriser culls those facing away
        // in every frame, so a host frame's moving camera draws them too.
        let walled = objects.iter().any(|o| draws_walls_outside(o, m));
        let mut mode_defines = base.defines.clone();
        mode_defines.push((DRAW_MODES_DEFINE.to_string(), "1".to_string()));
        let inside = (held && !t.is_multi_pass()).then(|| {
            self.variant(Variant {
                inside: true,
                defines: mode_defines.clone(),
                ..base.clone()
            })
        });
        // The walls from outside: the same stages, the walls facing away
        // culled (only the walls draw with it).
        let outside_walls = (walled && !t.is_multi_pass()).then(|| {
            self.variant(Variant {
                walls: true,
                defines: mode_defines.clone(),
                ..base.clone()
            })
        });
        let skirt = objects.iter().any(|o| draws_skirt(o, m)).then(|| {
            self.variant(Variant {
                skirt: true,
                defines: mode_defines,
                ..base.clone()
            })
        });
        let walls = skirt.or(outside_walls);
        let overlay = self.options.wireframe.then(|| {
            self.variant(Variant {
                wireframe: true,
                ..base.clone()
            })
        });
        (inside, walls, overlay)
    }

    /// Every material's uploads and instances, in the order the renderer
    /// makes them: height, albedo, then per instance its derived maps and
    /// its material block.
    pub(super) fn material_uploads(&mut self) {
        let hardware = self.plan.sampling == Sampling::Hardware;
        self.upload("dummy", UploadKind::Texture { mips: false }, 4);
        for (mi, pm) in self.plan.materials.clone().iter().enumerate() {
            if pm.height_sampled {
                let shape = pm.height_map.unwrap_or(MapShape {
                    width: 1,
                    height: 1,
                    bits: 16,
                    channels: 1,
                });
                self.upload(
                    format!("{}-height", pm.name),
                    UploadKind::Texture { mips: hardware },
                    height_texel_bytes(&shape),
                );
            }
            if let Some([w, h]) = pm.albedo_size {
                self.upload(
                    format!("{}-albedo", pm.name),
                    UploadKind::Texture { mips: hardware },
                    u64::from(w) * u64::from(h) * 16,
                );
            }
            for (k, jacobian) in pm.instances().into_iter().enumerate() {
                for d in &pm.derived {
                    for (item, kind, bytes) in derived::uploads(d, &pm.name, k, hardware) {
                        self.upload(item, kind, bytes);
                    }
                }
                self.upload(
                    format!("{}-material", pm.name),
                    UploadKind::Uniform,
                    MATERIAL_UBO_BYTES,
                );
                self.plan.instances.push(PlannedInstance {
                    material: mi,
                    jacobian,
                });
            }
        }
    }
}
