//! The builder: [`Plan::new`] reads the scene, the map headers and the
//! device's limits and fills a [`Plan`] in steps: the materials
//! (`material`), their uploads and instances, the objects (`object`), the
//! checks and warnings on maps and views (`checks`), the passes, the frame
//! blocks, and the device's memory check.

use crate::render::error::{RenderError, input};
use crate::render::options::RenderOptions;
use crate::render::plan::device::DeviceLimits;
use crate::render::plan::types::{
    FRAME_UBO_HEAD_BYTES, MAX_FRAMES_IN_FLIGHT, PassKind, PipelineSet, Plan, PlannedPass, Variant,
    slot_suffix,
};
use crate::render::report::{Upload, UploadKind};
use crate::scene::camera::Camera;
use crate::scene::desc::LoadedScene;
use crate::technique::{self, AccumulationFormat};

// The steps, in the order `Plan::new` takes them.
mod material;

mod object;

mod checks;

pub use checks::f32_uv_spacing;

struct Builder<'a> {
    scene: &'a LoadedScene,
    options: &'a RenderOptions,
    plan: Plan,
    /// The first multi-pass material and its accumulation format.
    accumulation_of: Option<(String, AccumulationFormat)>,
}

impl Builder<'_> {
    fn variant(&mut self, v: Variant) -> usize {
        match self.plan.variants.iter().position(|x| *x == v) {
            Some(i) => i,
            None => {
                self.plan.variants.push(v);
                self.plan.variants.len() - 1
            }
        }
    }

    fn upload(&mut self, item: impl Into<String>, kind: UploadKind, bytes: u64) {
        self.plan.uploads.push(Upload {
            item: item.into(),
            kind,
            bytes,
        });
    }

    /// The materials the objects name, sorted, with their maps, derived
    /// maps and pipelines.
    fn materials(&mut self, camera: &Camera) -> Result<(), RenderError> {
        let desc = &self.scene.desc;
        let mut used: Vec<&String> = desc.objects.iter().map(|o| &o.material).collect();
        used.sort();
        used.dedup();
        for name in used {
            let Some(m) = desc.materials.get(name) else {
                continue;
            };
            let Some(t) = technique::find(&m.technique) else {
                continue;
            };
            let pm = self.material(name, m, t, camera)?;
            self.plan.materials.push(pm);
        }
        Ok(())
    }

    /// The frame's passes: main, then pass k of every multi-pass material
    /// that runs one, then encode.
    fn passes(&mut self) {
        let techniques_in = |plan: &Plan, kind: PassKind| -> Vec<&'static str> {
            let mut names: Vec<&'static str> = Vec::new();
            for o in &plan.objects {
                let pm = &plan.materials[o.material_index];
                let draws = match (&pm.pipelines, kind) {
                    (PipelineSet::Single(_), PassKind::Main) => true,
                    (PipelineSet::Passes(v), PassKind::Material(k)) => {
                        v.iter().any(|(i, _)| *i == k)
                    }
                    _ => false,
                };
                if draws && !names.contains(&pm.technique) {
                    names.push(pm.technique);
                }
            }
            names
        };
        let mut passes = vec![PlannedPass {
            name: "main".into(),
            kind: PassKind::Main,
            techniques: techniques_in(&self.plan, PassKind::Main),
        }];
        let pass_count = self
            .plan
            .materials
            .iter()
            .filter_map(|pm| match &pm.pipelines {
                PipelineSet::Passes(v) => v.last().map(|(i, _)| i + 1),
                PipelineSet::Single(_) => None,
            })
            .max()
            .unwrap_or(0);
        for k in 0..pass_count {
            let techniques = techniques_in(&self.plan, PassKind::Material(k));
            if techniques.is_empty() {
                continue;
            }
            let label: Vec<String> = techniques
                .iter()
                .filter_map(|t| technique::find(t))
                .filter_map(|t| t.passes.get(k).map(|p| format!("{}: {}", t.name, p.name)))
                .collect();
            passes.push(PlannedPass {
                name: label.join(", "),
                kind: PassKind::Material(k),
                techniques,
            });
        }
        if self.plan.multi_pass() {
            passes.push(PlannedPass {
                name: "encode".into(),
                kind: PassKind::Encode,
                techniques: vec![],
            });
        }
        self.plan.passes = passes;
    }
}

impl Plan {
    /// Plans `scene` for a device with `limits`, rendered with `options`.
    /// Reads map headers, never a Vulkan object; a material with
    /// `technique = "auto"` is resolved first ([`crate::render::auto`]:
    /// its object's height map is read for its sharpness), and the plan
    /// is the resolved scene's.
    pub fn new(
        scene: &LoadedScene,
        limits: &DeviceLimits,
        options: &RenderOptions,
    ) -> Result<Plan, RenderError> {
        Plan::new_with_choices(scene, limits, options, &Default::default())
    }

    /// [`Plan::new`] with a previous choice per object index (a viewer's,
    /// for [`crate::render::auto::choose`]'s hysteresis).
    pub fn new_with_choices(
        scene: &LoadedScene,
        limits: &DeviceLimits,
        options: &RenderOptions,
        current: &std::collections::BTreeMap<usize, usize>,
    ) -> Result<Plan, RenderError> {
        Plan::new_measured(scene, limits, options, current, None)
    }

    /// [`Plan::new_with_choices`], auto measuring its candidates on the view
    /// where its prediction is uncertain, with `measure`
    /// ([`crate::render::auto::resolve_measured`]).
    pub fn new_measured(
        scene: &LoadedScene,
        limits: &DeviceLimits,
        options: &RenderOptions,
        current: &std::collections::BTreeMap<usize, usize>,
        measure: Option<&mut crate::render::auto::MeasureFn<'_>>,
    ) -> Result<Plan, RenderError> {
        if !crate::render::auto::has_auto(scene) {
            return Plan::new_resolved(scene, limits, options);
        }
        let r = crate::render::auto::resolve_measured(scene, current, measure).map_err(input)?;
        let mut plan = Plan::new_resolved(&r.scene, limits, options)?;
        plan.warnings
            .extend(r.decisions.iter().filter_map(|d| d.warning()));
        plan.auto = r.decisions;
        plan.resolved = Some(std::sync::Arc::new(r.scene));
        Ok(plan)
    }

    fn new_resolved(
        scene: &LoadedScene,
        limits: &DeviceLimits,
        options: &RenderOptions,
    ) -> Result<Plan, RenderError> {
        let desc = &scene.desc;
        let [width, height] = desc.image.size;
        let max = limits.max_image_dimension_2d;
        if width > max || height > max {
            return Err(input(scene.error(
                "image.size",
                format!("{width}x{height}: this device allows at most {max} on a side"),
            )));
        }
        if options.target.is_host() && options.analysis {
            return Err(input(
                "the analysis targets belong to the offscreen path; a host frame records colour and depth only",
            ));
        }
        let frames_in_flight = options.frames_in_flight.max(1);
        if frames_in_flight > MAX_FRAMES_IN_FLIGHT {
            return Err(input(format!(
                "{frames_in_flight} frames in flight: at most {MAX_FRAMES_IN_FLIGHT}"
            )));
        }
        let camera = crate::scene::camera(desc);
        let mut b = Builder {
            scene,
            options,
            accumulation_of: None,
            plan: Plan {
                device: limits.clone(),
                target: options.target,
                frames_in_flight,
                sampling: desc.image.sampling,
                image: [width, height],
                background: desc.image.background,
                materials: Vec::new(),
                instances: Vec::new(),
                objects: Vec::new(),
                variants: Vec::new(),
                passes: Vec::new(),
                accumulation: None,
                chord_errors: Vec::new(),
                tessellation: Vec::new(),
                inside_shell: Vec::new(),
                workarounds: Vec::new(),
                warnings: Vec::new(),
                texel_sizes: Vec::new(),
                uploads: Vec::new(),
                auto: Vec::new(),
                resolved: None,
            },
        };
        b.materials(&camera)?;
        b.plan.accumulation = b.accumulation_of.as_ref().map(|(_, f)| *f);
        if b.plan.materials.is_empty() {
            return Err(input("the scene's objects name no usable material"));
        }
        b.material_uploads();
        b.objects(&camera)?;
        b.passes();
        // A host shading hook's frames also carry view_to_world (a mat4).
        let hook_bytes = if b.plan.target.hook.is_some() { 64 } else { 0 };
        let frame =
            FRAME_UBO_HEAD_BYTES + crate::lighting::LightSet::STD140_SIZE as u64 + hook_bytes;
        for slot in 0..frames_in_flight {
            b.upload(
                format!("frame{}", slot_suffix(slot)),
                UploadKind::Uniform,
                frame,
            );
        }
        b.plan.check_device_memory(scene)?;
        Ok(b.plan)
    }
}
