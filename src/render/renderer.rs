//! The renderer: [`Renderer::render`] is [`Plan::new`] (every decision, no
//! GPU work), then [`prepare`] (the resources the plan names), then
//! [`submit::offscreen`] (own targets, each frame recorded by
//! [`crate::render::record::record`], submitted, waited on, read back).
//! Height maps are generated or loaded only for materials whose technique
//! samples them, derived maps built only where a technique declares them,
//! albedo maps decoded only where the material has one, shader variants
//! compiled only for the techniques the materials name (the compiler caches
//! SPIR-V across renders). What each item cost lands in the returned
//! [`RenderReport`], never in the plan.

use crate::gpu::{Context, DevicePipelineCache};
use crate::render::host_mesh::HostResources;
use crate::render::pipelines::PipelineCache;
pub use crate::render::pipelines::shared_set_layouts;
use crate::render::plan::{DeviceLimits, Plan};
pub use crate::render::plan::{PATCHES_PER_DRAW, eye_inside_shell, object_model_view};
use crate::render::prepare::{PrepareContext, Prepared, prepare};
use crate::render::quad_diagonal::QuadDiagonal;
use crate::render::report::RenderReport;
use crate::render::submit;
use crate::render::vdm::ViewCheck;
use crate::scene::camera::Camera;
use crate::scene::desc::LoadedScene;
use crate::shader::ShaderCompiler;

// The error, the options, the colour conventions, the frame statistics and
// the view-space lights live in leaf modules the phases share; the
// renderer's paths stay.
pub use crate::render::color::{COLOR_FORMAT, encode_color, linear_albedo};
pub use crate::render::error::RenderError;
pub use crate::render::options::RenderOptions;
pub use crate::render::submit::{FrameTiming, PassStats};
pub use crate::render::uniforms::{view_lights, view_lights_with};

/// One offscreen render: the plan it followed, what it cost, the image,
/// and the analysis targets when asked for.
pub struct RenderOutput {
    /// The plan the render followed (every decision).
    pub plan: Plan,
    /// What the render did: costs, compiles, uploads, precompute sources.
    pub report: RenderReport,
    /// The frame's passes in recording order, with per-pass timestamps.
    pub passes: Vec<PassStats>,
    /// sRGB8: the linear RGBA32F colour target encoded on the CPU with
    /// [`encode_color`].
    pub color: image::RgbaImage,
    /// Per pixel: landed uv (xy), ray distance (z), status (w; 0 = background).
    pub landed: Option<Vec<[f32; 4]>>,
    /// Per pixel: rasterised base uv.
    pub base_uv: Option<Vec<[f32; 4]>>,
    /// Per pixel: the cost model's counts of the fragment the pixel shows
    /// (x texel fetches, y gathers, z filtered samples, w search steps;
    /// glsl/common/cost.glsl), zero on background; with analysis.
    pub cost: Option<Vec<[f32; 4]>>,
    /// Per pixel: the unit shading normal the fragment was lit with, view
    /// space (xyz; w 1, 0 where it lit none: vertex-lit, emboss;
    /// glsl/common/analysis.glsl); with analysis.
    pub normal: Option<Vec<[f32; 4]>>,
    /// Timestamps and wall times of the timed frames.
    pub timing: FrameTiming,
    /// Pipeline statistics of the last frame, flag-bit order.
    pub statistics: Vec<(&'static str, u64)>,
    /// The scene's camera, as the frame was rendered with it.
    pub camera: Camera,
    /// vdm's table checked on the frame's own views (with the analysis
    /// targets), per plane object drawn with it, with its warning where
    /// the table cannot represent the relief there.
    pub view_checks: Vec<(ViewCheck, Option<String>)>,
    /// One line for each object drawn with vdm that the view check does not
    /// check (its base is not a plane): [`crate::render::vdm::unchecked_line`].
    pub unchecked_views: Vec<String>,
}

impl RenderOutput {
    /// The mean loop count per drawn pixel: the analysis target's `w`
    /// (location 2, what a technique's loops counted: height samples,
    /// node tests, cone steps) over the pixels some object drew. `None`
    /// without the analysis targets or with no drawn pixel.
    pub fn mean_steps(&self) -> Option<f64> {
        let base = self.base_uv.as_ref()?;
        let (sum, n) = base
            .iter()
            .filter(|b| b[2] > 0.0)
            .fold((0.0, 0u64), |(s, n), b| (s + f64::from(b[3]), n + 1));
        (n > 0).then(|| sum / n as f64)
    }

    /// Pixels each object drew in the frame, in plan order, counted from
    /// the analysis target's object id (location 2, z = id + 1; a pixel a
    /// technique discarded reads as background): `None` without the
    /// analysis targets.
    pub fn object_pixels(&self) -> Option<Vec<(String, u64)>> {
        let base = self.base_uv.as_ref()?;
        let mut counts = vec![0u64; self.plan.objects.len()];
        for px in base {
            let id = px[2].round() as i64 - 1;
            if let Some(c) = usize::try_from(id).ok().and_then(|i| counts.get_mut(i)) {
                *c += 1;
            }
        }
        Some(
            self.plan
                .objects
                .iter()
                .zip(counts)
                .map(|(o, n)| (o.name.clone(), n))
                .collect(),
        )
    }

    /// Per object drawn with cone-step (a material with a cone map), the pixels whose view ray ran out
    /// of `cone_steps` before its first crossing (status
    /// [`STATUS_OUT_OF_STEPS`]) and the pixels it drew, in plan order;
    /// `None` without the analysis targets.
    pub fn cone_steps_out(&self) -> Option<Vec<(usize, u64, u64)>> {
        let (landed, base) = (self.landed.as_ref()?, self.base_uv.as_ref()?);
        let mut counts = vec![(0u64, 0u64); self.plan.objects.len()];
        for (l, b) in landed.iter().zip(base) {
            let id = b[2].round() as i64 - 1;
            if let Some(c) = usize::try_from(id).ok().and_then(|i| counts.get_mut(i)) {
                c.0 += u64::from(l[3].round() == STATUS_OUT_OF_STEPS);
                c.1 += 1;
            }
        }
        Some(
            counts
                .into_iter()
                .enumerate()
                .filter(|(i, _)| {
                    // The techniques that walk the cone map (cone-step).
                    let o = &self.plan.objects[*i];
                    self.plan.materials[o.material_index]
                        .derived
                        .iter()
                        .any(|d| {
                            matches!(d, crate::render::derived::PlannedDerived::ConeMap { .. })
                        })
                })
                .map(|(i, (out, drawn))| (i, out, drawn))
                .collect(),
        )
    }

    /// One line for each object that drew no pixel in the frame (see
    /// [`RenderOutput::object_pixels`]; none without the analysis targets),
    /// then one for each vdm object whose table the frame's own views
    /// found wanting ([`RenderOutput::view_checks`]), then one for each
    /// cone-step object where over [`CONE_STEPS_OUT_LIMIT`] of its pixels
    /// ran out of `cone_steps` ([`RenderOutput::cone_steps_out`]).
    pub fn coverage_warnings(&self) -> Vec<String> {
        let Some(counts) = self.object_pixels() else {
            return Vec::new();
        };
        let checks = self.view_checks.iter().filter_map(|(_, w)| w.clone());
        let cone = self.cone_steps_out().unwrap_or_default().into_iter().filter_map(|(i, out, drawn)| {
            let share = out as f64 / drawn.max(1) as f64;
            let o = &self.plan.objects[i];
            let steps = self.plan.materials[o.material_index].tunables.get("cone_steps");
            (share > CONE_STEPS_OUT_LIMIT).then(|| {
                format!(
                    "{}: cone-step ran out of its cone_steps ({steps}) before the first crossing on {share:.4} of its {drawn} pixels ({out}): those land where the walk stopped or on a later crossing; raise cone_steps, or draw it with maxmip",
                    o.name
                )
            })
        });
        counts
            .iter()
            .zip(&self.plan.objects)
            .filter(|((_, n), _)| *n == 0)
            .map(|((name, _), o)| {
                let technique = self.plan.materials[o.material_index].technique;
                format!(
                    "{name}: drew no pixels in this {}x{} frame (material {}, technique {technique}): it is off screen, hidden, or every fragment was discarded",
                    self.plan.image[0], self.plan.image[1], o.material
                )
            })
            .chain(checks)
            .chain(cone)
            .collect()
    }

    /// How many passes of the frame `technique` drew in.
    pub fn passes_of(&self, technique: &str) -> usize {
        self.passes
            .iter()
            .filter(|p| p.techniques.contains(&technique))
            .count()
    }

    /// The passes and their median timestamp intervals, one line each, then
    /// the frame's median timestamp and wall time (`--stats`).
    pub fn pass_report(&self) -> String {
        let ms = |v: Option<f64>| v.map_or("-".to_string(), |m| format!("{m:.3} ms"));
        let mut s = format!(
            "  passes: {} (timed frames: {})\n",
            self.passes.len(),
            self.timing.gpu_ms.len()
        );
        for p in &self.passes {
            s.push_str(&format!(
                "    {:<44} {:>12}  [{}]\n",
                p.name,
                ms(p.median_gpu_ms()),
                p.techniques.join(", ")
            ));
        }
        let sum: f64 = self.passes.iter().filter_map(|p| p.median_gpu_ms()).sum();
        s.push_str(&format!(
            "  frame: timestamps {} (sum of pass medians {sum:.3} ms), wall {}\n",
            ms(self.timing.median_gpu_ms()),
            ms(self.timing.median_wall_ms())
        ));
        s
    }
}

/// Plans, prepares and renders scenes on one context, caching pipelines
/// (by variant) and compiled SPIR-V across renders, and building pipelines
/// through one `VkPipelineCache` ([`crate::gpu::DevicePipelineCache`]).
/// Nothing is written to disk unless asked: [`Renderer::with_cache_dir`],
/// [`Renderer::with_shader_cache`].
pub struct Renderer {
    ctx: Context,
    shaders: ShaderCompiler,
    pipelines: PipelineCache,
    /// The root of the precomputed maps' disk caches (None: memory caches
    /// only).
    cache_dir: Option<std::path::PathBuf>,
    /// The device's level-1 quad diagonal, probed on first need
    /// ([`crate::render::quad_diagonal`]) or given
    /// ([`Renderer::with_quad_diagonal`]).
    quad_diagonal: std::sync::OnceLock<QuadDiagonal>,
}

/// A pipeline cache on `ctx` started from `file` (`None`: memory only);
/// none at all if the driver cannot make one (pipelines are then built
/// without).
fn device_cache(ctx: &Context, file: Option<std::path::PathBuf>) -> PipelineCache {
    match DevicePipelineCache::new(ctx, file) {
        Ok(c) => PipelineCache::new(Some(c)),
        Err(e) => {
            log::warn!("pipeline cache: {e}; pipelines are built without one");
            PipelineCache::new(None)
        }
    }
}

impl Renderer {
    /// A renderer on `ctx` compiling with `shaders`, with no disk cache for
    /// precomputed maps ([`Renderer::with_cache_dir`]) or shaders and pipelines
    /// ([`Renderer::with_shader_cache`]); its `VkPipelineCache` lives in
    /// memory.
    pub fn new(ctx: Context, shaders: ShaderCompiler) -> Renderer {
        Renderer {
            pipelines: device_cache(&ctx, None),
            ctx,
            shaders,
            cache_dir: None,
            quad_diagonal: std::sync::OnceLock::new(),
        }
    }

    /// Takes `diagonal` as the diagonal this device's tessellator splits a
    /// level-1 quad patch along, instead of probing it on first need (a
    /// device whose choice is known; a test drawing as a device of the
    /// other diagonal would). A wrong one draws tess-displacement's
    /// level-1 patches in error mode along their worse diagonal.
    pub fn with_quad_diagonal(self, diagonal: QuadDiagonal) -> Renderer {
        let quad_diagonal = std::sync::OnceLock::new();
        let _ = quad_diagonal.set(diagonal);
        Renderer {
            quad_diagonal,
            ..self
        }
    }

    /// The diagonal this device's tessellator splits a level-1 quad patch
    /// along: probed once ([`crate::render::quad_diagonal::probe`]), then
    /// kept.
    pub fn quad_diagonal(&self) -> Result<QuadDiagonal, RenderError> {
        if let Some(d) = self.quad_diagonal.get() {
            return Ok(*d);
        }
        let d = crate::render::quad_diagonal::probe(&self.ctx, &self.shaders)?;
        Ok(*self.quad_diagonal.get_or_init(|| d))
    }

    /// Caches the precomputed maps whose kinds keep a disk cache (VDM
    /// tables, cone maps) under the root `dir`, each kind in its own
    /// subfolder (`vdm/`, `cone/`: `render::derived::cache_subdir`), besides
    /// the per-process memory caches; `None` (the default) keeps them in
    /// memory only. The CLI passes [`crate::io::default_cache_dir`].
    ///
    /// The shader cache is not part of it: it is a folder of its own
    /// ([`Renderer::with_shader_cache`]; the CLI's `<root>/shaders`) with its
    /// own switch (`--no-shader-cache`), because it holds what the driver and
    /// shaderc make of the shaders, not maps of a scene's inputs: turning it
    /// off times or checks a cold compile while the maps stay cached, and
    /// setting it reloads the device's pipeline cache.
    pub fn with_cache_dir(mut self, dir: Option<std::path::PathBuf>) -> Renderer {
        self.cache_dir = dir;
        self
    }

    /// Caches compiled SPIR-V (`KEY.spv`, [`crate::shader::disk`]) and this
    /// device's `VkPipelineCache` data (`KEY.pipelines`, keyed by driver,
    /// device and driver version; [`crate::gpu::DevicePipelineCache`]) in
    /// `dir` on disk, so another process skips shaderc and what the driver
    /// keeps of its own compiles; the pipeline cache is read now and saved
    /// after each preparation that built a pipeline. `None` (the default)
    /// keeps both in memory and writes nothing. The CLI passes
    /// [`crate::shader::default_cache_dir`]. Call it before rendering:
    /// pipelines built so far are dropped from the renderer's cache.
    pub fn with_shader_cache(mut self, dir: Option<std::path::PathBuf>) -> Renderer {
        let file = dir.as_ref().map(|d| {
            let info = self.ctx.info();
            d.join(crate::gpu::pipeline_cache_file_name(
                &info.name,
                &info.cache_identity,
            ))
        });
        self.shaders.set_disk_cache(dir);
        self.pipelines = device_cache(&self.ctx, file);
        self
    }

    /// The device context it renders on.
    pub fn context(&self) -> &Context {
        &self.ctx
    }

    /// The shader compiler (and its SPIR-V cache) it compiles with.
    pub fn shaders(&self) -> &ShaderCompiler {
        &self.shaders
    }

    /// The pipelines it has built, by variant (`render::host_depth` builds
    /// its depth-only variants through it).
    pub(crate) fn pipeline_cache(&self) -> &PipelineCache {
        &self.pipelines
    }

    /// The limits of this renderer's device, as the plan reads them.
    pub fn limits(&self) -> DeviceLimits {
        DeviceLimits::of(self.ctx.info())
    }

    /// Plans `scene` for this device.
    pub fn plan(&self, scene: &LoadedScene, options: &RenderOptions) -> Result<Plan, RenderError> {
        Plan::new(scene, &self.limits(), options)
    }

    /// Builds the GPU resources of `plan`.
    pub fn prepare(
        &self,
        scene: &LoadedScene,
        plan: Plan,
        report: &mut RenderReport,
    ) -> Result<Prepared, RenderError> {
        self.prepare_with_host(scene, plan, report, None)
    }

    /// [`Renderer::prepare`] drawing and sampling a host's meshes and maps
    /// where they are (`plan` went through `host_mesh::apply` with them).
    pub(crate) fn prepare_with_host(
        &self,
        scene: &LoadedScene,
        plan: Plan,
        report: &mut RenderReport,
        host: Option<&HostResources>,
    ) -> Result<Prepared, RenderError> {
        let c = PrepareContext {
            quad_diagonal: &|| self.quad_diagonal(),
            ctx: &self.ctx,
            shaders: &self.shaders,
            pipelines: &self.pipelines,
            cache_dir: self.cache_dir.clone(),
            host,
        };
        let built_before = report.pipelines.len();
        let prepared = prepare(&c, scene, plan, report);
        // Saved once the pipelines are built (when new ones were and the
        // driver's data changed), even if a later step of prepare failed.
        let built = report.pipelines.len() > built_before;
        report.pipeline_cache = self.pipelines.summary(built);
        prepared
    }

    /// Renders `scene` as planned: plan, prepare, then the offscreen frames.
    pub fn render(
        &self,
        scene: &LoadedScene,
        options: &RenderOptions,
    ) -> Result<RenderOutput, RenderError> {
        let plan = self.plan(scene, options)?;
        self.render_plan(scene, plan, options)
    }

    /// [`Renderer::render`] with `technique = "auto"` measuring its
    /// candidates against the exact truth where its prediction is uncertain
    /// (`measure`: [`crate::render::auto::resolve_measured`]).
    pub fn render_measured(
        &self,
        scene: &LoadedScene,
        options: &RenderOptions,
        measure: &mut crate::render::auto::MeasureFn<'_>,
    ) -> Result<RenderOutput, RenderError> {
        let current = Default::default();
        let plan = Plan::new_measured(scene, &self.limits(), options, &current, Some(measure))?;
        self.render_plan(scene, plan, options)
    }

    /// Prepares `plan` (of `scene`) and renders its offscreen frames.
    fn render_plan(
        &self,
        scene: &LoadedScene,
        plan: Plan,
        options: &RenderOptions,
    ) -> Result<RenderOutput, RenderError> {
        let mut report = RenderReport::default();
        let prepared = self.prepare(scene, plan, &mut report)?;
        let frames = submit::offscreen(&self.ctx, &prepared, options)?;
        let Prepared { plan, camera, .. } = prepared;
        let (view_checks, unchecked_views) = match (&frames.landed, &frames.base_uv) {
            (Some(landed), Some(base)) => vdm_view_checks(scene, &plan, &camera, landed, base)?,
            _ => (Vec::new(), Vec::new()),
        };
        Ok(RenderOutput {
            plan,
            report,
            passes: frames.passes,
            color: frames.color,
            landed: frames.landed,
            base_uv: frames.base_uv,
            cost: frames.cost,
            normal: frames.normal,
            timing: frames.timing,
            statistics: frames.statistics,
            camera,
            view_checks,
            unchecked_views,
        })
    }
}

/// The analysis target's status of a hit whose search ran out of its
/// steps (`ASP_STATUS_OUT_OF_STEPS`, glsl/common/outputs.glsl; cone-step's
/// view ray out of `cone_steps`).
pub const STATUS_OUT_OF_STEPS: f32 = 8.0;

/// The share of a cone-step object's pixels out of `cone_steps` above
/// which [`RenderOutput::coverage_warnings`] warns (a few pixels at grazing
/// views or cliffs run out on every shipped scene; a tenth of a percent is
/// what a budget's p99 could not absorb).
pub const CONE_STEPS_OUT_LIMIT: f64 = 0.001;

/// The view checks of [`RenderOutput`]: a plane object's and the lines of
/// the vdm objects it does not check.
type ViewChecks = (Vec<(ViewCheck, Option<String>)>, Vec<String>);

/// vdm's table checked on the frame's own views, for every plane object
/// drawn with vdm ([`crate::render::vdm::view_check`]), with the warning of
/// each that cannot represent its relief; a line for each other object
/// drawn with vdm, which it does not check.
fn vdm_view_checks(
    scene: &LoadedScene,
    plan: &Plan,
    camera: &Camera,
    landed: &[[f32; 4]],
    base: &[[f32; 4]],
) -> Result<ViewChecks, RenderError> {
    let mut checks = Vec::new();
    let mut unchecked = Vec::new();
    for (i, o) in plan.objects.iter().enumerate() {
        let pm = &plan.materials[o.material_index];
        let Some(table) = pm.derived.iter().find_map(|d| match d {
            crate::render::derived::PlannedDerived::VdmTable(t) => Some(t),
            _ => None,
        }) else {
            continue;
        };
        if !matches!(
            scene.desc.objects[i].surface,
            crate::scene::surface::BaseSurface::Plane { .. }
        ) {
            unchecked.push(crate::render::vdm::unchecked_line(&o.name, &o.material));
            continue;
        }
        if let Some(c) = crate::render::vdm::view_check(scene, i, &o.name, camera, landed, base)? {
            let words = format!(
                "its table is {}x{} from the {}x{} map, S {:.2} table texels",
                table.table[0],
                table.table[1],
                table.map[0],
                table.map[1],
                table.params.scale_texels()
            );
            let warning = c.warning(&words);
            checks.push((c, warning));
        }
    }
    Ok((checks, unchecked))
}
