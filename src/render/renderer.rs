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

use crate::gpu::{Context, DevicePipelineCache, Format, GpuError};
use crate::lighting::{self, Light};
use crate::render::pipelines::PipelineCache;
pub use crate::render::pipelines::shared_set_layouts;
use crate::render::plan::{DeviceLimits, Plan};
pub use crate::render::plan::{PATCHES_PER_DRAW, eye_inside_shell, object_model_view};
use crate::render::prepare::{PrepareContext, Prepared, prepare};
use crate::render::report::RenderReport;
use crate::render::submit;
use crate::scene::camera::Camera;
use crate::scene::desc::{LightDesc, LoadedScene};
use crate::shader::{ShaderCompiler, ShaderError};
use glam::DVec3;

/// Why a plan, a preparation or a frame failed.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// A bad input file or value the scene points at (exit code 2).
    #[error("{0}")]
    Input(String),
    /// A Vulkan call, an allocation or a lost device.
    #[error(transparent)]
    Gpu(#[from] GpuError),
    /// A GLSL source that did not read or compile.
    #[error(transparent)]
    Shader(#[from] ShaderError),
    /// A broken invariant of the renderer itself (exit code 1).
    #[error("internal: {0}")]
    Internal(String),
}

impl crate::error::UserFault for RenderError {
    fn is_user_error(&self) -> bool {
        matches!(self, RenderError::Input(_))
    }
}

/// How to render: analysis targets, timed frames, diagnostics, the
/// attachments the pipelines are built for.
#[derive(Clone, Copy, Debug, Default)]
pub struct RenderOptions {
    /// Also write the RGBA32F analysis targets (landed uv, distance, status; base uv).
    pub analysis: bool,
    /// Timed frames after one warm-up frame (0: render once, untimed warm-up).
    pub timed_frames: u32,
    /// Diagnostic: cull nothing and paint back faces in a flag colour
    /// (magenta, `ASP_BACK_FACE_FLAG`), so a hole in a closed surface shows.
    pub flag_back_faces: bool,
    /// Overlay every drawn triangle's edges (a line pass after the fill).
    pub wireframe: bool,
    /// The attachments the pipelines are built for (the offscreen path's by
    /// default; a host engine's through [`crate::render::host`]).
    pub target: crate::render::plan::TargetFormats,
    /// Frames the host records before it waits for the oldest: one set of
    /// per-frame uniform buffers each (0 and 1 both mean one).
    pub frames_in_flight: u32,
}

/// Timestamps and wall times of the timed frames.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct FrameTiming {
    /// Timestamp interval of each timed frame, first pass to last, in ms.
    pub gpu_ms: Vec<f64>,
    /// Submit-to-fence wall time of each timed frame, in ms.
    pub wall_ms: Vec<f64>,
    /// CPU time the whole process spent over each timed frame (record,
    /// submit, fence), in ms: every thread's, from
    /// `clock_gettime(CLOCK_PROCESS_CPUTIME_ID)`, so on a CPU rasteriser
    /// (lavapipe) the work the frame took, which neither other processes on
    /// the machine nor waiting for a core inflate, as they do the
    /// timestamps and the wall time. Empty where the clock is unavailable.
    /// On a GPU it is the driver's CPU cost, not the frame's.
    pub cpu_ms: Vec<f64>,
}

fn median(v: &[f64]) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let n = s.len();
    Some(if n % 2 == 1 {
        s[n / 2]
    } else {
        0.5 * (s[n / 2 - 1] + s[n / 2])
    })
}

impl FrameTiming {
    /// Median of [`FrameTiming::gpu_ms`]; `None` without timed frames.
    pub fn median_gpu_ms(&self) -> Option<f64> {
        median(&self.gpu_ms)
    }
    /// Median of [`FrameTiming::cpu_ms`]; `None` without timed frames or
    /// the clock.
    pub fn median_cpu_ms(&self) -> Option<f64> {
        median(&self.cpu_ms)
    }

    /// Median of [`FrameTiming::wall_ms`]; `None` without timed frames.
    pub fn median_wall_ms(&self) -> Option<f64> {
        median(&self.wall_ms)
    }
}

/// One pass of the frame: `main` (every single-pass object, and the clears),
/// each pass of the multi-pass techniques, and `encode` (the linear
/// accumulation target into the sRGB colour target).
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct PassStats {
    /// `main`, the pass's name (`pass 1 (emboss shift)`), or `encode`.
    pub name: String,
    /// The techniques that drew in this pass (empty for `encode`).
    pub techniques: Vec<&'static str>,
    /// Timestamp interval of this pass in each timed frame.
    pub gpu_ms: Vec<f64>,
}

impl PassStats {
    /// Median of [`PassStats::gpu_ms`]; `None` without timed frames.
    pub fn median_gpu_ms(&self) -> Option<f64> {
        median(&self.gpu_ms)
    }
}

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
    /// Timestamps and wall times of the timed frames.
    pub timing: FrameTiming,
    /// Pipeline statistics of the last frame, flag-bit order.
    pub statistics: Vec<(&'static str, u64)>,
    /// The scene's camera, as the frame was rendered with it.
    pub camera: Camera,
}

/// The colour target: linear radiance in f32, blended in f32, encoded to
/// sRGB8 on the CPU after readback ([`encode_color`]).
///
/// Not an sRGB8 attachment: lavapipe's float-to-sRGB store is an
/// approximation (a polynomial in `x^0.375` and `x^0.5` with hardware
/// reciprocal square roots) that lands up to about 0.7 LSB from the exact
/// encode, so one colour channel in eight of the bricks plane at s = 0 came
/// out one LSB off the ground truth's `encode_srgb` + `quantize_unorm8`
/// (FLIP mean 7e-3) although the linear values agreed to float precision.
/// Multi-pass blending therefore happens in f32, without the [0, 1] clamp an
/// 8-bit target applies between passes; the final encode clamps.
pub const COLOR_FORMAT: Format = Format::Rgba32Float;

/// Encodes linear RGBA texels (row-major) to sRGB8 exactly as the ground
/// truth does: [`lighting::encode_srgb`] then [`lighting::quantize_unorm8`]
/// per colour channel (in f64), alpha quantised as UNORM.
pub fn encode_color(width: u32, height: u32, texels: &[[f32; 4]]) -> image::RgbaImage {
    let mut img = image::RgbaImage::new(width, height);
    for (px, t) in img.pixels_mut().zip(texels) {
        let c = |v: f32| lighting::quantize_unorm8(lighting::encode_srgb(v as f64));
        *px = image::Rgba([
            c(t[0]),
            c(t[1]),
            c(t[2]),
            lighting::quantize_unorm8(t[3] as f64),
        ]);
    }
    img
}

/// An sRGB8 albedo image decoded to linear RGBA32F texel bytes with
/// [`lighting::decode_srgb`] (alpha as UNORM), the decode the ground truth
/// uses.
///
/// Not an sRGB8 texture: lavapipe decodes sRGB texels on fetch with an
/// approximation that reads slightly bright, so a fifth of the colour channels
/// of the brick photo at s = 0 came out one LSB brighter than the truth.
/// Float texels filter (hardware sampling, mips) in linear as sRGB texels do.
pub fn linear_albedo(img: &image::RgbaImage) -> Vec<u8> {
    let mut out = Vec::with_capacity(img.as_raw().len() * 4);
    for p in img.pixels() {
        for c in 0..4 {
            let v = p.0[c] as f64 / 255.0;
            let v = if c < 3 { lighting::decode_srgb(v) } else { v };
            out.extend_from_slice(&(v as f32).to_le_bytes());
        }
    }
    out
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

    /// One line for each object that drew no pixel in the frame (see
    /// [`RenderOutput::object_pixels`]; none without the analysis targets).
    pub fn coverage_warnings(&self) -> Vec<String> {
        let Some(counts) = self.object_pixels() else {
            return Vec::new();
        };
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
        }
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
        let c = PrepareContext {
            ctx: &self.ctx,
            shaders: &self.shaders,
            pipelines: &self.pipelines,
            cache_dir: self.cache_dir.clone(),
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
        let mut report = RenderReport::default();
        let prepared = self.prepare(scene, plan, &mut report)?;
        let frames = submit::offscreen(&self.ctx, &prepared, options)?;
        let Prepared { plan, camera, .. } = prepared;
        Ok(RenderOutput {
            plan,
            report,
            passes: frames.passes,
            color: frames.color,
            landed: frames.landed,
            base_uv: frames.base_uv,
            timing: frames.timing,
            statistics: frames.statistics,
            camera,
        })
    }
}

/// The scene's lights in view space, as the shaders receive them.
pub fn view_lights(lights: &[LightDesc], camera: &Camera) -> Vec<Light> {
    view_lights_with(lights, |p| camera.to_view(p), |d| camera.dir_to_view(d))
}

/// The lights in view space, with `point` and `direction` taking world
/// positions and (unit) directions there.
pub fn view_lights_with(
    lights: &[LightDesc],
    point: impl Fn(DVec3) -> DVec3,
    direction: impl Fn(DVec3) -> DVec3,
) -> Vec<Light> {
    lights
        .iter()
        .map(|l| match l {
            LightDesc::Directional {
                direction: d,
                color,
                intensity,
            } => Light::directional(
                // Overflow-safe in f64 (validation refuses a zero vector;
                // were one to get here, the readback's finite check names it).
                direction(crate::scene::unit(DVec3::from(*d)).unwrap_or(DVec3::ZERO)),
                DVec3::from(*color),
                *intensity,
            ),
            LightDesc::Point {
                position,
                color,
                intensity,
            } => Light::point(
                point(DVec3::from(*position)),
                DVec3::from(*color),
                *intensity,
            ),
        })
        .collect()
}
