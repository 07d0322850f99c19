//! The renderer: builds what the plan names, records one frame, reads it back.
//!
//! Per render: height maps are generated or loaded only for materials whose
//! technique samples them, normal maps derived or loaded only where the
//! technique uses one, albedo maps decoded only where the material has one,
//! shader variants compiled only for the techniques the materials name (the
//! compiler caches SPIR-V across renders), meshes tessellated per object.
//! Every item's cost lands in the returned [`Plan`].

use crate::gpu::{
    BindingKind, BlendMode, Buffer, BufferUsage, ClearValue, CompareOp, Context, CullMode,
    DepthBias, DepthDesc, DescriptorPool, DescriptorSet, DescriptorWrite, FilterGpu, Format,
    FrontFace, GpuError, GraphicsPipeline, GraphicsPipelineDesc, Image, ImageDesc, ImageLayout,
    ImageUsage, PipelineStatisticsPool, PolygonMode, RenderTarget, RenderingDesc, Sampler,
    SamplerDesc, SetLayoutBinding, SetLayoutDesc, ShaderStage, ShaderStageDesc, SpecConstant,
    TimestampPool, Topology, VertexAttribute, VertexLayout,
};
use crate::render::lighting::{self, Light, LightSet};
use crate::render::plan::{NormalSource, Plan, UploadKind, reference_jacobian};
use crate::render::tess;
use crate::render::uniforms::Std140;
use crate::scene::camera::Camera;
use crate::scene::desc::{LightDesc, LoadedScene, MaterialDesc, Sampling};
use crate::scene::mesh::{Mesh, MeshError, Vertex, chord_error};
use crate::shader::{ShaderCompiler, ShaderError};
use crate::surface::{AddressMode, BitDepth, HeightMap, MapError, NormalMap, NormalParams};
use crate::technique::{self, ParamBinding};
use glam::{DMat4, DVec2, DVec3};
use std::collections::HashMap;
use std::sync::{Arc, Mutex};
use std::time::Instant;

#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// A bad input file or value the scene points at (exit code 2).
    #[error("{0}")]
    Input(String),
    #[error(transparent)]
    Gpu(#[from] GpuError),
    #[error(transparent)]
    Shader(#[from] ShaderError),
}

impl crate::error::UserFault for RenderError {
    fn is_user_error(&self) -> bool {
        matches!(self, RenderError::Input(_))
    }
}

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
}

/// Which renderer variant of a technique's pipeline.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
struct Variant {
    analysis: bool,
    flag_back_faces: bool,
    wireframe: bool,
    /// The eye is inside the relief shell: both faces rasterised, the
    /// fragment stage keeps the side its draw mode wants.
    inside: bool,
}

/// Timestamps and wall times of the timed frames.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct FrameTiming {
    pub gpu_ms: Vec<f64>,
    pub wall_ms: Vec<f64>,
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
    pub fn median_gpu_ms(&self) -> Option<f64> {
        median(&self.gpu_ms)
    }
    pub fn median_wall_ms(&self) -> Option<f64> {
        median(&self.wall_ms)
    }
}

/// One pass of the frame: `main` (every single-pass object, and the clears),
/// each pass of the multi-pass techniques, and `encode` (the linear
/// accumulation target into the sRGB colour target).
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct PassStats {
    pub name: String,
    /// The techniques that drew in this pass (empty for `encode`).
    pub techniques: Vec<&'static str>,
    /// Timestamp interval of this pass in each timed frame.
    pub gpu_ms: Vec<f64>,
}

impl PassStats {
    pub fn median_gpu_ms(&self) -> Option<f64> {
        median(&self.gpu_ms)
    }
}

pub struct RenderOutput {
    pub plan: Plan,
    /// The frame's passes in recording order, with per-pass timestamps.
    pub passes: Vec<PassStats>,
    /// sRGB8: the linear RGBA32F colour target encoded on the CPU with
    /// [`encode_color`].
    pub color: image::RgbaImage,
    /// Per pixel: landed uv (xy), ray distance (z), status (w; 0 = background).
    pub landed: Option<Vec<[f32; 4]>>,
    /// Per pixel: rasterised base uv.
    pub base_uv: Option<Vec<[f32; 4]>>,
    pub timing: FrameTiming,
    /// Pipeline statistics of the last frame, flag-bit order.
    pub statistics: Vec<(&'static str, u64)>,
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

/// Compiled pipelines are kept per (technique, analysis, specialization
/// values, pass of a multi-pass technique) across renders; the SPIR-V is
/// shared by every specialization.
type PipelineKey = (
    &'static str,
    Variant,
    Vec<(u32, u32)>,
    Vec<(String, String)>,
    Option<usize>,
);

/// The pipelines one material draws with.
#[derive(Clone)]
enum MaterialPipelines {
    Single(Arc<GraphicsPipeline>),
    /// (pass index, pipeline) of every pass that runs for this scene.
    Passes(Vec<(usize, Arc<GraphicsPipeline>)>),
}

impl MaterialPipelines {
    fn any(&self) -> Option<&Arc<GraphicsPipeline>> {
        match self {
            MaterialPipelines::Single(p) => Some(p),
            MaterialPipelines::Passes(v) => v.first().map(|(_, p)| p),
        }
    }
}

fn pass_blend(b: technique::PassBlend) -> BlendMode {
    match b {
        technique::PassBlend::Replace => BlendMode::Replace,
        technique::PassBlend::Add => BlendMode::Add,
        technique::PassBlend::Subtract => BlendMode::Subtract,
        technique::PassBlend::Modulate => BlendMode::Modulate,
        technique::PassBlend::Modulate2x => BlendMode::Modulate2x,
    }
}

/// Whether a pass runs for material `m` in `scene`.
fn pass_runs(
    t: &technique::TechniqueInfo,
    pass: &technique::PassDesc,
    m: &MaterialDesc,
    lights: &[LightDesc],
) -> bool {
    match pass.when {
        technique::PassWhen::Always => true,
        technique::PassWhen::ColoredLight => {
            let Some(first) = lights.first() else {
                return false;
            };
            let c = match first {
                LightDesc::Directional { color, .. } | LightDesc::Point { color, .. } => *color,
            };
            let grey = c[0] == c[1] && c[1] == c[2];
            let forced = t.param("colored_light").is_some_and(|p| {
                m.params
                    .get(t.name)
                    .and_then(|ps| ps.get(p.name))
                    .and_then(|v| technique::check_param(t.name, p.name, v).ok())
                    .unwrap_or(p.default)
                    != 0.0
            });
            !grey || forced
        }
    }
}

/// The specialization constants a material's tunables select.
pub fn specialization(t: &technique::TechniqueInfo, m: &MaterialDesc) -> Vec<(u32, u32)> {
    t.params
        .iter()
        .filter_map(|p| match p.binding {
            ParamBinding::Specialization(id) => {
                let v = m
                    .params
                    .get(t.name)
                    .and_then(|ps| ps.get(p.name))
                    .and_then(|v| technique::check_param(t.name, p.name, v).ok())
                    .unwrap_or(p.default);
                let bits = match p.kind {
                    technique::ParamKind::Float { .. } => (v as f32).to_bits(),
                    technique::ParamKind::Int { .. } => v as i32 as u32,
                    technique::ParamKind::Bool => (v != 0.0) as u32,
                    technique::ParamKind::Choice { .. } => v as u32,
                };
                Some((id, bits))
            }
            ParamBinding::Uniform(_) | ParamBinding::Define(_) | ParamBinding::Host => None,
        })
        .collect()
}

/// The preprocessor defines a material's tunables select (`NAME=index`).
pub fn param_defines(t: &technique::TechniqueInfo, m: &MaterialDesc) -> Vec<(String, String)> {
    t.params
        .iter()
        .filter_map(|p| match p.binding {
            ParamBinding::Define(name) => {
                let v = tess::param(t, m, p.name);
                Some((name.to_string(), format!("{}", v as i64)))
            }
            _ => None,
        })
        .collect()
}

pub struct Renderer {
    ctx: Context,
    shaders: ShaderCompiler,
    pipelines: Mutex<HashMap<PipelineKey, Arc<GraphicsPipeline>>>,
    encode: Mutex<Option<Arc<GraphicsPipeline>>>,
    /// Where VDM tables are cached on disk (None: memory cache only).
    vdm_cache: Option<std::path::PathBuf>,
}

/// The three set layouts every technique shares (glsl/common/bindings.glsl).
pub fn shared_set_layouts() -> Vec<SetLayoutDesc> {
    let all = vec![
        ShaderStage::Vertex,
        ShaderStage::TessControl,
        ShaderStage::TessEvaluation,
        ShaderStage::Fragment,
    ];
    let ubo = |binding| SetLayoutBinding {
        binding,
        kind: BindingKind::UniformBuffer,
        stages: all.clone(),
    };
    let tex = |binding| SetLayoutBinding {
        binding,
        kind: BindingKind::CombinedImageSampler,
        stages: all.clone(),
    };
    vec![
        SetLayoutDesc {
            bindings: vec![ubo(0)],
        },
        // 4..7: the VDM table's arrays (written only for a vdm material;
        // no other shader declares them).
        SetLayoutDesc {
            bindings: vec![
                ubo(0),
                tex(1),
                tex(2),
                tex(3),
                tex(4),
                tex(5),
                tex(6),
                tex(7),
            ],
        },
        SetLayoutDesc {
            bindings: vec![ubo(0)],
        },
    ]
}

fn vertex_layout() -> VertexLayout {
    VertexLayout {
        stride: Vertex::STRIDE,
        attributes: Vertex::ATTRIBUTES
            .iter()
            .map(|a| VertexAttribute {
                location: a.location,
                offset: a.offset,
                components: a.components,
            })
            .collect(),
    }
}

/// GPU-side maps of one material instance: a material with a derived normal
/// map has one instance per reference Jacobian of its objects (sharing the
/// height and albedo textures), any other material exactly one.
struct MaterialGpu {
    ubo: Buffer,
    height: Option<Arc<Image>>,
    normal: Option<Image>,
    albedo: Option<Arc<Image>>,
    /// A vdm material's table: depth weights, depth eigen-functions, MVM
    /// weights, MVM eigen-functions (bindings 4..7).
    vdm: Option<Arc<[Image; 4]>>,
    /// The material's name: its pipeline (technique + specialization).
    name: String,
}

/// Which instance of a material an object binds: its name and, for a
/// derived normal map, the bits of the reference Jacobian it was baked for.
type InstanceKey = (String, Option<[u64; 2]>);

fn instance_key(name: &str, derived: bool, jacobian: [f64; 2]) -> InstanceKey {
    (
        name.to_string(),
        derived.then(|| jacobian.map(f64::to_bits)),
    )
}

struct ObjectGpu {
    vertices: Buffer,
    indices: Buffer,
    index_count: u32,
    /// Patches per draw for tessellated objects (0: one draw).
    patches_per_draw: u32,
    ubo: Buffer,
    /// The eye is inside the relief shell: the object UBOs of the base and
    /// the back of the shell, drawn with the inside pipeline after `ubo`'s.
    inside_ubos: Vec<Buffer>,
    /// With the eye inside a plane's shell: the slab's side walls (vertices,
    /// indices, index count), drawn with the last of `inside_ubos`.
    walls: Option<(Buffer, Buffer, u32)>,
    material: usize,
}

fn input(e: impl std::fmt::Display) -> RenderError {
    RenderError::Input(e.to_string())
}

fn mesh_error(object: &str, e: MeshError) -> RenderError {
    RenderError::Input(format!("{object}: {e}"))
}

/// The height map a material describes (None: flat, h = 0 everywhere).
pub fn material_height(
    scene: &LoadedScene,
    name: &str,
    m: &MaterialDesc,
) -> Result<Option<HeightMap>, RenderError> {
    let ctx = |key: &str| {
        let key = format!("materials.{name}.{key}");
        move |e: MapError| input(scene.error(&key, e.to_string()))
    };
    if let Some(g) = &m.height {
        return g.generate().map(Some).map_err(ctx("height"));
    }
    if let Some(p) = &m.height_map {
        return HeightMap::load(scene.resolve(p))
            .map(Some)
            .map_err(ctx("height_map"));
    }
    Ok(None)
}

/// Decodes an sRGB albedo map to RGBA8 texels.
fn load_albedo(
    scene: &LoadedScene,
    name: &str,
    path: &std::path::Path,
) -> Result<image::RgbaImage, RenderError> {
    let full = scene.resolve(path);
    let key = format!("materials.{name}.albedo_map");
    let bad = |what: String| {
        input(scene.error(
            &key,
            format!(
                "{}: {what}; expected a PNG (8-bit RGB, RGBA or grey)",
                full.display()
            ),
        ))
    };
    let reader = image::ImageReader::open(&full)
        .map_err(|e| bad(format!("cannot open ({e})")))?
        .with_guessed_format()
        .map_err(|e| bad(e.to_string()))?;
    let (w, h) = reader
        .into_dimensions()
        .map_err(|e| bad(format!("not a readable image ({e})")))?;
    if w == 0 || h == 0 || w > 16384 || h > 16384 {
        return Err(bad(format!("{w}x{h}; each side must be 1..=16384")));
    }
    let img = image::open(&full).map_err(|e| bad(format!("not a readable image ({e})")))?;
    Ok(img.to_rgba8())
}

fn height_texels(map: &HeightMap) -> (Format, Vec<u8>) {
    match map.bits() {
        BitDepth::Eight => (
            Format::R8Unorm,
            map.texels().iter().map(|v| *v as u8).collect(),
        ),
        BitDepth::Sixteen => (
            Format::R16Unorm,
            map.texels().iter().flat_map(|v| v.to_le_bytes()).collect(),
        ),
    }
}

impl Renderer {
    pub fn new(ctx: Context, shaders: ShaderCompiler) -> Renderer {
        Renderer {
            ctx,
            shaders,
            pipelines: Mutex::new(HashMap::new()),
            encode: Mutex::new(None),
            vdm_cache: None,
        }
    }

    /// Caches VDM tables in `dir` on disk (besides the per-process memory
    /// cache); `None` (the default) keeps them in memory only.
    pub fn with_vdm_cache(mut self, dir: Option<std::path::PathBuf>) -> Renderer {
        self.vdm_cache = dir;
        self
    }

    /// Creates and fills an RGBA16F 2D array texture of the VDM layout.
    fn texture_array(
        &self,
        plan: &mut Plan,
        name: &str,
        t: &crate::surface::vdm::TextureArray,
    ) -> Result<Image, RenderError> {
        plan.record_upload(
            name,
            UploadKind::Texture { mips: false },
            t.bytes.len() as u64,
        );
        let desc = ImageDesc::new_2d_array(Format::Rgba16Float, t.width, t.height, t.layers)
            .usage(ImageUsage::SAMPLED | ImageUsage::TRANSFER_DST)
            .name(name);
        let image = Image::new(&self.ctx, &desc)?;
        self.ctx.upload_image(&image, &t.bytes)?;
        Ok(image)
    }

    pub fn context(&self) -> &Context {
        &self.ctx
    }

    pub fn shaders(&self) -> &ShaderCompiler {
        &self.shaders
    }

    /// Creates and fills a sampled texture, recording its bytes in the plan.
    #[allow(clippy::too_many_arguments)]
    fn texture(
        &self,
        plan: &mut Plan,
        name: &str,
        format: Format,
        w: u32,
        h: u32,
        bytes: &[u8],
        mips: bool,
    ) -> Result<Image, RenderError> {
        plan.record_upload(name, UploadKind::Texture { mips }, bytes.len() as u64);
        let mut desc = ImageDesc::new_2d(format, w, h)
            .usage(ImageUsage::SAMPLED | ImageUsage::TRANSFER_DST | ImageUsage::TRANSFER_SRC)
            .name(name);
        if mips {
            desc = desc.full_mip_chain();
        }
        let image = Image::new(&self.ctx, &desc)?;
        self.ctx.upload_image(&image, bytes)?;
        Ok(image)
    }

    fn pipeline(
        &self,
        technique_name: &'static str,
        variant: Variant,
        spec: &[(u32, u32)],
        param_defines: &[(String, String)],
        pass: Option<usize>,
        plan: &mut Plan,
    ) -> Result<Arc<GraphicsPipeline>, RenderError> {
        let analysis = variant.analysis;
        let key = (
            technique_name,
            variant,
            spec.to_vec(),
            param_defines.to_vec(),
            pass,
        );
        if let Ok(cache) = self.pipelines.lock()
            && let Some(p) = cache.get(&key)
        {
            return Ok(p.clone());
        }
        let t = technique::find(technique_name)
            .ok_or_else(|| input(format!("unknown technique '{technique_name}'")))?;
        let mut defines: Vec<(&str, &str)> = param_defines
            .iter()
            .map(|(n, v)| (n.as_str(), v.as_str()))
            .collect();
        if analysis {
            defines.push(("ASP_ANALYSIS", "1"));
        }
        if variant.flag_back_faces {
            defines.push(("ASP_FLAG_BACK_FACES", "1"));
        }
        if variant.wireframe {
            defines.push(("ASP_WIREFRAME", "1"));
        }
        let mut label: String = defines
            .iter()
            .map(|(n, v)| {
                if n == &"ASP_ANALYSIS" {
                    " +analysis".to_string()
                } else {
                    format!(" {n}={v}")
                }
            })
            .collect();
        let shader_label = label.clone();
        if variant.inside {
            label.push_str(" (inside the shell)");
        }
        let pass_desc =
            match pass {
                Some(i) => Some(t.passes.get(i).ok_or_else(|| {
                    input(format!("technique '{technique_name}' has no pass {i}"))
                })?),
                None => None,
            };
        // A pass runs the technique's one vertex stage (the same SPIR-V for
        // every pass: same file, same defines) with the pass's fragment stage.
        let files = match pass_desc {
            Some(p) => vec![t.stages.vertex, p.fragment],
            None => t.stage_files(),
        };
        let mut stages = Vec::new();
        for file in files {
            let before = self.shaders.stats().compiles;
            let compiled = self.shaders.compile(t.name, file, &defines)?;
            if self.shaders.stats().compiles > before {
                plan.record(
                    format!("compile {file}{shader_label}"),
                    compiled.compile_time,
                );
                plan.compiled.push(format!("{file}{shader_label}"));
            }
            stages.push(ShaderStageDesc {
                stage: compiled.stage,
                spirv: compiled.spirv,
                specialization: spec
                    .iter()
                    .map(|(id, bits)| (*id, SpecConstant::U32(*bits)))
                    .collect(),
            });
        }
        let mut color_formats = match pass_desc {
            Some(p) => match p.target {
                technique::PassTarget::Accumulation => {
                    vec![(Format::Rgba8Unorm, pass_blend(p.blend))]
                }
            },
            None => vec![(COLOR_FORMAT, BlendMode::Replace)],
        };
        // The wireframe pass adds zero to the analysis targets: they keep
        // what the fill pass wrote.
        let analysis_blend = if variant.wireframe {
            BlendMode::Add
        } else {
            BlendMode::Replace
        };
        // The analysis targets belong to the first (or only) pass.
        if analysis && pass.unwrap_or(0) == 0 {
            color_formats.push((Format::Rgba32Float, analysis_blend));
            color_formats.push((Format::Rgba32Float, analysis_blend));
        }
        let tess = t.stages.tess_control.is_some();
        let depth_equal = pass_desc.is_some_and(|p| p.depth == technique::PassDepth::Equal);
        let desc = GraphicsPipelineDesc {
            name: format!(
                "{}{}{label}",
                t.name,
                match pass_desc {
                    Some(p) => format!(" pass {} ({})", pass.unwrap_or(0) + 1, p.name),
                    None => String::new(),
                }
            ),
            stages,
            vertex: vertex_layout(),
            topology: if tess {
                Topology::PatchList(3)
            } else {
                Topology::TriangleList
            },
            polygon_mode: if variant.wireframe {
                PolygonMode::Line
            } else {
                PolygonMode::Fill
            },
            cull: if variant.flag_back_faces || variant.inside {
                CullMode::None
            } else {
                CullMode::Back
            },
            front_face: FrontFace::CounterClockwise,
            depth: Some(if depth_equal {
                DepthDesc {
                    test: true,
                    write: false,
                    compare: CompareOp::Equal,
                }
            } else if variant.wireframe {
                DepthDesc {
                    test: true,
                    write: false,
                    compare: CompareOp::LessOrEqual,
                }
            } else {
                DepthDesc {
                    test: true,
                    write: true,
                    compare: CompareOp::Less,
                }
            }),
            // Lines pulled towards the eye so the filled triangles they
            // outline do not hide them.
            depth_bias: variant.wireframe.then(|| DepthBias::new(-4.0, -1.0)),
            color_formats,
            depth_format: Some(Format::D32Float),
            set_layouts: shared_set_layouts(),
            push_constants: None,
        };
        let start = Instant::now();
        let pipeline = Arc::new(GraphicsPipeline::new(&self.ctx, &desc)?);
        plan.record(format!("pipeline {}", desc.name), start.elapsed());
        if let Ok(mut cache) = self.pipelines.lock() {
            cache.insert(key, pipeline.clone());
        }
        Ok(pipeline)
    }

    /// The resolve pass: the linear accumulation target into the linear
    /// colour target (encoded to sRGB8 on the CPU with the rest of the frame).
    fn encode_pipeline(&self, plan: &mut Plan) -> Result<Arc<GraphicsPipeline>, RenderError> {
        if let Ok(cache) = self.encode.lock()
            && let Some(p) = cache.as_ref()
        {
            return Ok(p.clone());
        }
        let mut stages = Vec::new();
        for file in ["render/encode.vert", "render/encode.frag"] {
            let before = self.shaders.stats().compiles;
            let compiled = self.shaders.compile("encode", file, &[])?;
            if self.shaders.stats().compiles > before {
                plan.record(format!("compile {file}"), compiled.compile_time);
                plan.compiled.push(file.to_string());
            }
            stages.push(ShaderStageDesc {
                stage: compiled.stage,
                spirv: compiled.spirv,
                specialization: vec![],
            });
        }
        let desc = GraphicsPipelineDesc {
            name: "encode".into(),
            stages,
            vertex: VertexLayout {
                stride: 0,
                attributes: vec![],
            },
            topology: Topology::TriangleList,
            polygon_mode: PolygonMode::Fill,
            cull: CullMode::None,
            front_face: FrontFace::CounterClockwise,
            depth: None,
            color_formats: vec![(COLOR_FORMAT, BlendMode::Replace)],
            depth_format: None,
            depth_bias: None,
            set_layouts: vec![SetLayoutDesc {
                bindings: vec![SetLayoutBinding {
                    binding: 0,
                    kind: BindingKind::CombinedImageSampler,
                    stages: vec![ShaderStage::Fragment],
                }],
            }],
            push_constants: None,
        };
        let start = Instant::now();
        let pipeline = Arc::new(GraphicsPipeline::new(&self.ctx, &desc)?);
        plan.record("pipeline encode".to_string(), start.elapsed());
        if let Ok(mut cache) = self.encode.lock() {
            *cache = Some(pipeline.clone());
        }
        Ok(pipeline)
    }

    /// Renders `scene` as planned.
    pub fn render(
        &self,
        scene: &LoadedScene,
        options: &RenderOptions,
    ) -> Result<RenderOutput, RenderError> {
        let desc = &scene.desc;
        let mut plan = Plan::new(scene, options.analysis);
        let [width, height] = desc.image.size;
        let max = self.ctx.info().max_image_dimension_2d;
        if width > max || height > max {
            return Err(input(scene.error(
                "image.size",
                format!("{width}x{height}: this device allows at most {max} on a side"),
            )));
        }
        let camera = crate::scene::camera(desc);
        let hardware = desc.image.sampling == Sampling::Hardware;

        // Pipelines first: a shader error stops before any map is built.
        // One per material: materials sharing a technique and its
        // specialization share the pipeline through the cache.
        let mut pipelines: HashMap<String, MaterialPipelines> = HashMap::new();
        let mut overlays: HashMap<String, Arc<GraphicsPipeline>> = HashMap::new();
        let variant = Variant {
            analysis: options.analysis,
            flag_back_faces: options.flag_back_faces,
            wireframe: false,
            inside: false,
        };
        // Objects whose relief shell holds the eye (marching techniques).
        let inside: Vec<bool> = desc
            .objects
            .iter()
            .map(|o| eye_inside_shell(&camera, o, &desc.materials[&o.material]))
            .collect();
        let mut insides: HashMap<String, Arc<GraphicsPipeline>> = HashMap::new();
        for pm in plan.materials.clone() {
            let m = &desc.materials[&pm.name];
            let Some(t) = technique::find(pm.technique) else {
                continue;
            };
            let spec = specialization(t, m);
            let defs = param_defines(t, m);
            let p = if t.is_multi_pass() {
                let mut passes = Vec::new();
                for (i, pass) in t.passes.iter().enumerate() {
                    if pass_runs(t, pass, m, &desc.lights) {
                        let p = self.pipeline(t.name, variant, &spec, &defs, Some(i), &mut plan)?;
                        passes.push((i, p));
                    }
                }
                MaterialPipelines::Passes(passes)
            } else {
                MaterialPipelines::Single(
                    self.pipeline(t.name, variant, &spec, &defs, None, &mut plan)?,
                )
            };
            pipelines.insert(pm.name.clone(), p);
            let held = desc
                .objects
                .iter()
                .zip(&inside)
                .any(|(o, &i)| i && o.material == pm.name);
            if held && !t.is_multi_pass() {
                let v = Variant {
                    inside: true,
                    ..variant
                };
                let p = self.pipeline(t.name, v, &spec, &defs, None, &mut plan)?;
                insides.insert(pm.name.clone(), p);
            }
            if options.wireframe {
                let wire = Variant {
                    wireframe: true,
                    ..variant
                };
                let p = self.pipeline(t.name, wire, &spec, &defs, None, &mut plan)?;
                overlays.insert(pm.name.clone(), p);
            }
        }
        let Some(layout_source) = pipelines.values().find_map(|p| p.any()).cloned() else {
            return Err(input("the scene's objects name no usable material"));
        };
        let multi_pass = pipelines
            .values()
            .any(|p| matches!(p, MaterialPipelines::Passes(_)));
        let encode = if multi_pass {
            Some(self.encode_pipeline(&mut plan)?)
        } else {
            None
        };

        let dummy = self.texture(
            &mut plan,
            "dummy",
            Format::Rgba8Unorm,
            1,
            1,
            &[0, 0, 0, 0],
            false,
        )?;
        let sampler = Sampler::new(
            &self.ctx,
            &SamplerDesc {
                filter: if hardware {
                    FilterGpu::Linear
                } else {
                    FilterGpu::Nearest
                },
                mipmaps: hardware,
                address: crate::gpu::AddressModeGpu::Repeat,
                anisotropy: hardware.then_some(16.0),
            },
        )?;

        let mut materials: Vec<MaterialGpu> = Vec::new();
        let mut material_index: HashMap<InstanceKey, usize> = HashMap::new();
        // Per material with a height map: its size and slope bounds.
        let mut map_info: HashMap<String, MapInfo> = HashMap::new();
        for pm in plan.materials.clone() {
            let m = &desc.materials[&pm.name];
            let mut height_map = None;
            if pm.height {
                let start = Instant::now();
                height_map = material_height(scene, &pm.name, m)?;
                plan.record(format!("height map {}", pm.name), start.elapsed());
            }
            if let Some(h) = &height_map {
                let displaces = technique::find(pm.technique)
                    .is_some_and(|t| t.uses(technique::MapKind::Displacement));
                map_info.insert(
                    pm.name.clone(),
                    MapInfo {
                        size: (h.width(), h.height()),
                        slope: if displaces {
                            tess::slope_bounds(h, m.height_scale)
                        } else {
                            [0.0; 2]
                        },
                    },
                );
            }
            let flat;
            let h_ref = match &height_map {
                Some(h) => h,
                None => {
                    flat =
                        HeightMap::from_fn(1, 1, BitDepth::Sixteen, |_, _| 0.0).map_err(input)?;
                    &flat
                }
            };
            // Uploaded only where the shaders sample it: a height map that
            // only feeds a derived normal map stays on the CPU.
            let height = if pm.height_sampled {
                let start = Instant::now();
                let (fmt, bytes) = height_texels(h_ref);
                let image = self.texture(
                    &mut plan,
                    &format!("{}-height", pm.name),
                    fmt,
                    h_ref.width(),
                    h_ref.height(),
                    &bytes,
                    hardware,
                )?;
                plan.record(format!("upload height map {}", pm.name), start.elapsed());
                Some(Arc::new(image))
            } else {
                None
            };
            let albedo = match &m.albedo_map {
                Some(path) if pm.albedo_map => {
                    let start = Instant::now();
                    let img = load_albedo(scene, &pm.name, path)?;
                    plan.record(format!("albedo map {}", pm.name), start.elapsed());
                    Some(Arc::new(self.texture(
                        &mut plan,
                        &format!("{}-albedo", pm.name),
                        Format::Rgba32Float,
                        img.width(),
                        img.height(),
                        &linear_albedo(&img),
                        hardware,
                    )?))
                }
                _ => None,
            };
            // The VDM table, only for a vdm material.
            let mut vdm_uniform = None;
            let vdm_images = match technique::find(pm.technique) {
                Some(t) if t.name == technique::vdm::INFO.name => {
                    let start = Instant::now();
                    let objects: Vec<_> = desc
                        .objects
                        .iter()
                        .filter(|o| o.material == pm.name)
                        .map(|o| (o.surface.clone(), o.transform.scale.unwrap_or(1.0)))
                        .collect();
                    let (table, report) = crate::render::vdm::table_for(
                        t,
                        &pm.name,
                        m,
                        h_ref,
                        &objects,
                        self.vdm_cache.clone(),
                    )
                    .map_err(|e| {
                        input(
                            scene
                                .error(&format!("materials.{}.params.vdm", pm.name), e.to_string()),
                        )
                    })?;
                    plan.record(
                        format!("vdm table {} ({})", pm.name, report.source),
                        start.elapsed(),
                    );
                    let start = Instant::now();
                    let layout = table.gpu_layout();
                    let images = [
                        self.texture_array(
                            &mut plan,
                            &format!("{}-vdm-d-weights", pm.name),
                            &layout.d_weights,
                        )?,
                        self.texture_array(
                            &mut plan,
                            &format!("{}-vdm-d-eigen", pm.name),
                            &layout.d_eigen,
                        )?,
                        self.texture_array(
                            &mut plan,
                            &format!("{}-vdm-mvm-weights", pm.name),
                            &layout.mvm_weights,
                        )?,
                        self.texture_array(
                            &mut plan,
                            &format!("{}-vdm-mvm-eigen", pm.name),
                            &layout.mvm_eigen,
                        )?,
                    ];
                    plan.record(format!("upload vdm table {}", pm.name), start.elapsed());
                    vdm_uniform = Some(crate::render::vdm::VdmUniform::of(&table));
                    plan.vdm.push(report);
                    Some(Arc::new(images))
                }
                _ => None,
            };
            let derived = matches!(pm.normal, Some(NormalSource::Derived));
            // One instance per reference Jacobian for a derived normal map.
            let jacobians: Vec<[f64; 2]> = if derived {
                pm.derived_for.clone()
            } else {
                vec![[1.0, 1.0]]
            };
            for jacobian in jacobians {
                let mut normal_ref = [0.0f32; 4];
                let normal = match &pm.normal {
                    None => None,
                    Some(source) => {
                        let start = Instant::now();
                        let map = match source {
                            NormalSource::Derived => {
                                normal_ref[0] = jacobian[0] as f32;
                                normal_ref[1] = jacobian[1] as f32;
                                NormalMap::from_height(
                                    h_ref,
                                    &NormalParams {
                                        height_scale: m.height_scale,
                                        world_per_uv: DVec2::from(jacobian),
                                        address: m.address,
                                    },
                                )
                            }
                            NormalSource::Loaded(path) => NormalMap::load(path, m.normal_strength),
                        }
                        .map_err(|e| {
                            let key = match source {
                                NormalSource::Loaded(_) => "normal_map",
                                NormalSource::Derived => "height_scale",
                            };
                            input(
                                scene.error(&format!("materials.{}.{key}", pm.name), e.to_string()),
                            )
                        })?;
                        plan.record(
                            match source {
                                NormalSource::Derived => format!(
                                    "normal map {} (derived for {:.4}x{:.4})",
                                    pm.name, jacobian[0], jacobian[1]
                                ),
                                NormalSource::Loaded(_) => {
                                    format!("normal map {} (loaded)", pm.name)
                                }
                            },
                            start.elapsed(),
                        );
                        normal_ref[2] = map.width() as f32;
                        normal_ref[3] = map.height() as f32;
                        let bytes: Vec<u8> = map
                            .texels()
                            .iter()
                            .flat_map(|[x, y]| x.to_le_bytes().into_iter().chain(y.to_le_bytes()))
                            .collect();
                        Some(self.texture(
                            &mut plan,
                            &format!("{}-normal", pm.name),
                            Format::Rg16Snorm,
                            map.width(),
                            map.height(),
                            &bytes,
                            hardware,
                        )?)
                    }
                };
                let ubo = self.material_ubo(
                    &pm.name,
                    m,
                    pm.technique,
                    height.as_ref().map(|_| h_ref),
                    albedo.is_some(),
                    normal_ref,
                    vdm_uniform.unwrap_or_default(),
                )?;
                plan.record_upload(
                    format!("{}-material", pm.name),
                    UploadKind::Uniform,
                    ubo.size(),
                );
                material_index.insert(instance_key(&pm.name, derived, jacobian), materials.len());
                materials.push(MaterialGpu {
                    ubo,
                    height: height.clone(),
                    normal,
                    albedo: albedo.clone(),
                    vdm: vdm_images.clone(),
                    name: pm.name.clone(),
                });
            }
        }

        let mut objects = Vec::new();
        let max_level = self.ctx.info().max_tessellation_generation_level;
        for (i, o) in desc.objects.iter().enumerate() {
            let name = plan.objects[i].name.clone();
            let m = &desc.materials[&o.material];
            let t = technique::find(&m.technique);
            let info = map_info.get(&o.material);
            let [nu, nv] = match t {
                Some(t) => tess::base_density(t, m, o, info.map(|i| i.size)),
                None => crate::render::plan::object_density(o),
            };
            let triangles = 2 * nu as u64 * nv as u64;
            if triangles > crate::scene::mesh::MAX_TRIANGLES {
                return Err(input(format!(
                    "{name}: [{nu}, {nv}] quads ({triangles} triangles) exceed {}; lower the technique's level",
                    crate::scene::mesh::MAX_TRIANGLES
                )));
            }
            plan.objects[i].density = [nu, nv];
            plan.objects[i].triangles = triangles;
            let start = Instant::now();
            let mesh = Mesh::tessellate(&o.surface, nu, nv).map_err(|e| mesh_error(&name, e))?;
            let chord = chord_error(&o.surface, nu, nv).map_err(|e| mesh_error(&name, e))?;
            let s = o.transform.scale.unwrap_or(1.0);
            plan.chord_errors
                .push((name.clone(), chord.max * s, chord.rms * s));
            plan.record(format!("mesh {name}"), start.elapsed());
            let tessellated = t.is_some_and(|t| t.stages.tess_control.is_some());
            let cull = if tessellated {
                let pad = tess::cull_pad(chord.max * s, m, o.surface.bounding_radius() * s);
                let slope = info.map_or([0.0; 2], |i| i.slope);
                [pad as f32, slope[0] as f32, slope[1] as f32]
            } else {
                [0.0; 3]
            };
            if let (true, Some(t)) = (tessellated, t) {
                let p = tess::FactorParams::of(t, m, info.map_or((1, 1), |i| i.size));
                let mv = object_model_view(&camera, o);
                plan.tessellation
                    .push(tess::predict(&name, &p, &mesh, &mv, &camera, max_level));
            }
            let vbytes: Vec<u8> = mesh.vertices.iter().flat_map(vertex_bytes).collect();
            let ibytes: Vec<u8> = mesh.indices.iter().flat_map(|i| i.to_le_bytes()).collect();
            let vertices = Buffer::with_data(
                &self.ctx,
                &vbytes,
                BufferUsage::VERTEX,
                &format!("{name}-vertices"),
            )?;
            let indices = Buffer::with_data(
                &self.ctx,
                &ibytes,
                BufferUsage::INDEX,
                &format!("{name}-indices"),
            )?;
            plan.record_upload(
                format!("{name}-vertices"),
                UploadKind::Buffer,
                vertices.size(),
            );
            plan.record_upload(
                format!("{name}-indices"),
                UploadKind::Buffer,
                indices.size(),
            );
            let ubo = self.object_ubo(&camera, o, i as i32, &name, cull, DRAW_OUTSIDE)?;
            plan.record_upload(format!("{name}-object"), UploadKind::Uniform, ubo.size());
            let mut inside_ubos = Vec::new();
            let mut walls = None;
            if inside[i] && insides.contains_key(&o.material) {
                plan.inside_shell.push(name.clone());
                for mode in [DRAW_INSIDE_BASE, DRAW_INSIDE_SHELL, DRAW_INSIDE_WALL] {
                    let u = self.object_ubo(&camera, o, i as i32, &name, cull, mode)?;
                    plan.record_upload(
                        format!("{name}-object-inside-{mode}"),
                        UploadKind::Uniform,
                        u.size(),
                    );
                    inside_ubos.push(u);
                }
                // The slab's side walls, where a ray leaves it sideways.
                let scale = o.transform.scale.unwrap_or(1.0);
                let lo = -m.height_scale * m.z0 / scale;
                let hi = m.height_scale * (1.0 - m.z0) / scale;
                if let Some(w) = Mesh::slab_walls(&o.surface, lo, hi) {
                    let vb: Vec<u8> = w.vertices.iter().flat_map(vertex_bytes).collect();
                    let ib: Vec<u8> = w.indices.iter().flat_map(|i| i.to_le_bytes()).collect();
                    let wv = Buffer::with_data(
                        &self.ctx,
                        &vb,
                        BufferUsage::VERTEX,
                        &format!("{name}-walls-vertices"),
                    )?;
                    let wi = Buffer::with_data(
                        &self.ctx,
                        &ib,
                        BufferUsage::INDEX,
                        &format!("{name}-walls-indices"),
                    )?;
                    plan.record_upload(
                        format!("{name}-walls"),
                        UploadKind::Buffer,
                        wv.size() + wi.size(),
                    );
                    walls = Some((wv, wi, w.indices.len() as u32));
                }
            }
            let derived = plan.materials.iter().any(|pm| {
                pm.name == o.material && matches!(pm.normal, Some(NormalSource::Derived))
            });
            let key = instance_key(&o.material, derived, reference_jacobian(o));
            let Some(&material) = material_index.get(&key) else {
                return Err(input(format!(
                    "objects[{i}].material: unknown material '{}'",
                    o.material
                )));
            };
            objects.push(ObjectGpu {
                vertices,
                indices,
                index_count: mesh.indices.len() as u32,
                patches_per_draw: if tessellated { PATCHES_PER_DRAW } else { 0 },
                ubo,
                inside_ubos,
                walls,
                material,
            });
        }

        let frame_ubo = self.frame_ubo(scene, &camera)?;
        plan.record_upload("frame", UploadKind::Uniform, frame_ubo.size());
        let inside_sets: usize = objects.iter().map(|o| o.inside_ubos.len()).sum();
        let pool = DescriptorPool::new(
            &self.ctx,
            (2 + materials.len() + objects.len() + inside_sets) as u32,
        )?;
        let frame_set = pool.allocate_for_graphics(
            &layout_source,
            0,
            &[DescriptorWrite::Uniform(0, &frame_ubo)],
        )?;
        let material_sets: Vec<DescriptorSet> = materials
            .iter()
            .map(|m| {
                let mut writes = vec![
                    DescriptorWrite::Uniform(0, &m.ubo),
                    DescriptorWrite::Sampled(1, m.height.as_deref().unwrap_or(&dummy), &sampler),
                    DescriptorWrite::Sampled(2, m.normal.as_ref().unwrap_or(&dummy), &sampler),
                    DescriptorWrite::Sampled(3, m.albedo.as_deref().unwrap_or(&dummy), &sampler),
                ];
                // The VDM arrays are read with texelFetch (the sampler is
                // not used).
                match &m.vdm {
                    Some(v) => {
                        for (i, image) in v.iter().enumerate() {
                            writes.push(DescriptorWrite::Sampled(4 + i as u32, image, &sampler));
                        }
                    }
                    // lavapipe crashes binding a set with unwritten image
                    // descriptors: the 1x1 dummy fills them (no shader but
                    // vdm's declares 4..7, so its 2D view is never read).
                    None => {
                        for i in 0..4 {
                            writes.push(DescriptorWrite::Sampled(4 + i, &dummy, &sampler));
                        }
                    }
                }
                pool.allocate_for_graphics(&layout_source, 1, &writes)
            })
            .collect::<Result<_, _>>()?;
        let object_set = |ubo: &Buffer| {
            pool.allocate_for_graphics(&layout_source, 2, &[DescriptorWrite::Uniform(0, ubo)])
        };
        let object_sets: Vec<DescriptorSet> = objects
            .iter()
            .map(|o| object_set(&o.ubo))
            .collect::<Result<_, _>>()?;
        let inside_object_sets: Vec<Vec<DescriptorSet>> = objects
            .iter()
            .map(|o| o.inside_ubos.iter().map(object_set).collect())
            .collect::<Result<_, _>>()?;

        let target = |format, name: &str| {
            Image::new(
                &self.ctx,
                &ImageDesc::new_2d(format, width, height)
                    .usage(ImageUsage::COLOR_ATTACHMENT | ImageUsage::TRANSFER_SRC)
                    .name(name),
            )
        };
        let color = target(COLOR_FORMAT, "color")?;
        let landed = if options.analysis {
            Some(target(Format::Rgba32Float, "landed")?)
        } else {
            None
        };
        let base = if options.analysis {
            Some(target(Format::Rgba32Float, "base-uv")?)
        } else {
            None
        };
        let depth = Image::new(
            &self.ctx,
            &ImageDesc::new_2d(Format::D32Float, width, height)
                .usage(ImageUsage::DEPTH_ATTACHMENT)
                .name("depth"),
        )?;
        // Multi-pass techniques blend into a linear RGBA8 UNORM target (an
        // sRGB attachment would blend after decoding); the encode pass
        // writes it into the sRGB colour target where a pass drew (alpha 1).
        let accumulation = if multi_pass {
            Some(Image::new(
                &self.ctx,
                &ImageDesc::new_2d(Format::Rgba8Unorm, width, height)
                    .usage(
                        ImageUsage::COLOR_ATTACHMENT
                            | ImageUsage::SAMPLED
                            | ImageUsage::TRANSFER_SRC,
                    )
                    .name("accumulation"),
            )?)
        } else {
            None
        };
        let encode_set = match (&encode, &accumulation) {
            (Some(p), Some(acc)) => Some(pool.allocate_for_graphics(
                p,
                0,
                &[DescriptorWrite::Sampled(0, acc, &sampler)],
            )?),
            _ => None,
        };

        // The frame's passes: main, then pass k of every multi-pass
        // material that runs one, then encode.
        let pass_count = pipelines
            .values()
            .filter_map(|p| match p {
                MaterialPipelines::Passes(v) => v.last().map(|(i, _)| i + 1),
                MaterialPipelines::Single(_) => None,
            })
            .max()
            .unwrap_or(0);
        let drawn_in = |pass: Option<usize>| -> Vec<&'static str> {
            let mut names: Vec<&'static str> = Vec::new();
            for o in &objects {
                let m = &materials[o.material];
                let draws = match (&pipelines[&m.name], pass) {
                    (MaterialPipelines::Single(_), None) => true,
                    (MaterialPipelines::Passes(v), Some(k)) => v.iter().any(|(i, _)| *i == k),
                    _ => false,
                };
                if let Some(t) = plan
                    .materials
                    .iter()
                    .find(|pm| pm.name == m.name)
                    .map(|pm| pm.technique)
                    && draws
                    && !names.contains(&t)
                {
                    names.push(t);
                }
            }
            names
        };
        let mut passes = vec![PassStats {
            name: "main".into(),
            techniques: drawn_in(None),
            gpu_ms: vec![],
        }];
        let mut recorded_passes = Vec::new();
        for k in 0..pass_count {
            let techniques = drawn_in(Some(k));
            if techniques.is_empty() {
                continue;
            }
            let label: Vec<String> = techniques
                .iter()
                .filter_map(|t| technique::find(t))
                .filter_map(|t| t.passes.get(k).map(|p| format!("{}: {}", t.name, p.name)))
                .collect();
            passes.push(PassStats {
                name: label.join(", "),
                techniques,
                gpu_ms: vec![],
            });
            recorded_passes.push(k);
        }
        if multi_pass {
            passes.push(PassStats {
                name: "encode".into(),
                techniques: vec![],
                gpu_ms: vec![],
            });
        }
        let timestamps = TimestampPool::new(&self.ctx, 1 + passes.len() as u32)?;
        let stats = PipelineStatisticsPool::new(&self.ctx, 1)?;
        let bg = desc.image.background;
        let bg_clear = ClearValue::Color([bg[0] as f32, bg[1] as f32, bg[2] as f32, 1.0]);

        let frames = 1 + options.timed_frames;
        let mut timing = FrameTiming::default();
        for frame in 0..frames {
            let mut cmds = self.ctx.commands()?;
            cmds.reset_timestamps(&timestamps);
            cmds.reset_statistics(&stats);
            for img in [
                Some(&color),
                landed.as_ref(),
                base.as_ref(),
                accumulation.as_ref(),
            ]
            .into_iter()
            .flatten()
            {
                cmds.transition(img, ImageLayout::Undefined, ImageLayout::ColorAttachment);
            }
            cmds.transition(&depth, ImageLayout::Undefined, ImageLayout::DepthAttachment);
            cmds.write_timestamp(&timestamps, 0, false);
            cmds.begin_statistics(&stats, 0);
            let mut color_targets = vec![RenderTarget {
                image: &color,
                clear: bg_clear,
            }];
            for img in [landed.as_ref(), base.as_ref()].into_iter().flatten() {
                color_targets.push(RenderTarget {
                    image: img,
                    clear: ClearValue::Color([0.0; 4]),
                });
            }
            cmds.mark("main");
            cmds.begin_rendering(&RenderingDesc {
                color: color_targets,
                depth: Some(RenderTarget {
                    image: &depth,
                    clear: ClearValue::Depth(1.0),
                }),
                width,
                height,
            });
            let draw = |cmds: &mut crate::gpu::Commands,
                        pipeline: &GraphicsPipeline,
                        o: &ObjectGpu,
                        set: &DescriptorSet| {
                cmds.bind_graphics_pipeline(pipeline);
                cmds.bind_graphics_set(pipeline, 0, &frame_set);
                cmds.bind_graphics_set(pipeline, 1, &material_sets[o.material]);
                cmds.bind_graphics_set(pipeline, 2, set);
                cmds.bind_vertex_buffer(&o.vertices);
                cmds.bind_index_buffer_u32(&o.indices);
                draw_object(cmds, o);
            };
            for ((o, set), inside) in objects.iter().zip(&object_sets).zip(&inside_object_sets) {
                let m = &materials[o.material];
                if let MaterialPipelines::Single(p) = &pipelines[&m.name] {
                    draw(&mut cmds, p, o, set);
                    if let Some(p) = insides.get(&m.name) {
                        for set in &inside[..inside.len().min(2)] {
                            draw(&mut cmds, p, o, set);
                        }
                        if let (Some((wv, wi, count)), Some(set)) = (&o.walls, inside.get(2)) {
                            cmds.bind_graphics_pipeline(p);
                            cmds.bind_graphics_set(p, 0, &frame_set);
                            cmds.bind_graphics_set(p, 1, &material_sets[o.material]);
                            cmds.bind_graphics_set(p, 2, set);
                            cmds.bind_vertex_buffer(wv);
                            cmds.bind_index_buffer_u32(wi);
                            cmds.draw_indexed(*count);
                        }
                    }
                    if let Some(overlay) = overlays.get(&m.name) {
                        draw(&mut cmds, overlay, o, set);
                    }
                }
            }
            cmds.end_rendering();
            cmds.write_timestamp(&timestamps, 1, true);
            if let (Some(acc), Some(encode), Some(encode_set)) =
                (accumulation.as_ref(), encode.as_ref(), encode_set.as_ref())
            {
                for (n, &k) in recorded_passes.iter().enumerate() {
                    // Each pass blends with (and depth-tests against) what
                    // the previous one wrote.
                    cmds.memory_barrier();
                    cmds.mark(passes[1 + n].name.clone());
                    let mut color_targets = vec![RenderTarget {
                        image: acc,
                        clear: if n == 0 {
                            ClearValue::Color([bg[0] as f32, bg[1] as f32, bg[2] as f32, 0.0])
                        } else {
                            ClearValue::Load
                        },
                    }];
                    if k == 0 {
                        for img in [landed.as_ref(), base.as_ref()].into_iter().flatten() {
                            color_targets.push(RenderTarget {
                                image: img,
                                clear: ClearValue::Load,
                            });
                        }
                    }
                    cmds.begin_rendering(&RenderingDesc {
                        color: color_targets,
                        depth: Some(RenderTarget {
                            image: &depth,
                            clear: ClearValue::Load,
                        }),
                        width,
                        height,
                    });
                    for (o, set) in objects.iter().zip(&object_sets) {
                        if let MaterialPipelines::Passes(v) =
                            &pipelines[&materials[o.material].name]
                            && let Some((_, p)) = v.iter().find(|(i, _)| *i == k)
                        {
                            draw(&mut cmds, p, o, set);
                        }
                    }
                    cmds.end_rendering();
                    cmds.write_timestamp(&timestamps, 2 + n as u32, true);
                }
                cmds.transition(acc, ImageLayout::ColorAttachment, ImageLayout::ShaderRead);
                cmds.mark("encode");
                cmds.begin_rendering(&RenderingDesc {
                    color: vec![RenderTarget {
                        image: &color,
                        clear: ClearValue::Load,
                    }],
                    depth: None,
                    width,
                    height,
                });
                cmds.bind_graphics_pipeline(encode);
                cmds.bind_graphics_set(encode, 0, encode_set);
                cmds.draw(3);
                cmds.end_rendering();
                cmds.write_timestamp(&timestamps, passes.len() as u32, true);
            }
            cmds.end_statistics(&stats, 0);
            let wall = self.ctx.submit_and_wait(cmds)?;
            if frame > 0 {
                let t = timestamps.read_ns()?;
                let last = passes.len();
                timing
                    .gpu_ms
                    .push(timestamps.interval_ns(0, last as u32)? * 1e-6);
                timing.wall_ms.push(wall.as_secs_f64() * 1e3);
                for (i, p) in passes.iter_mut().enumerate() {
                    let (a, b) = (t[i], t[i + 1]);
                    p.gpu_ms.push((b - a).max(0.0) * 1e-6);
                }
            }
        }
        let statistics = stats.read(0)?;
        let color_img = encode_color(
            width,
            height,
            &self
                .ctx
                .read_rgba32f(&color, ImageLayout::ColorAttachment)?,
        );
        let landed_px = match &landed {
            Some(img) => Some(self.ctx.read_rgba32f(img, ImageLayout::ColorAttachment)?),
            None => None,
        };
        let base_px = match &base {
            Some(img) => Some(self.ctx.read_rgba32f(img, ImageLayout::ColorAttachment)?),
            None => None,
        };
        Ok(RenderOutput {
            plan,
            passes,
            color: color_img,
            landed: landed_px,
            base_uv: base_px,
            timing,
            statistics,
            camera,
        })
    }

    #[allow(clippy::too_many_arguments)]
    fn material_ubo(
        &self,
        name: &str,
        m: &MaterialDesc,
        technique_name: &'static str,
        height: Option<&HeightMap>,
        has_albedo_map: bool,
        normal_ref: [f32; 4],
        vdm: crate::render::vdm::VdmUniform,
    ) -> Result<Buffer, RenderError> {
        let albedo = DVec3::from(m.albedo.map(lighting::decode_srgb));
        let brdf = lighting::Material::new(albedo, m.specular, m.shininess, m.ambient)
            .map_err(|e| input(format!("materials.{name}: {e}")))?;
        let mut tunables = [0.0f32; 16];
        if let Some(t) = technique::find(technique_name) {
            for p in t.params {
                let value = m
                    .params
                    .get(t.name)
                    .and_then(|params| params.get(p.name))
                    .map(|v| technique::check_param(t.name, p.name, v))
                    .transpose()
                    .map_err(|e| {
                        input(format!(
                            "materials.{name}.params.{}.{}: {e}",
                            t.name, p.name
                        ))
                    })?
                    .unwrap_or(p.default);
                if let ParamBinding::Uniform(slot) = p.binding {
                    tunables[slot as usize] = value as f32;
                }
            }
        }
        let mut w = Std140::default();
        let b = brdf.std140_bytes();
        let f = |i: usize| f32::from_le_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]]);
        w.vec4([f(0), f(4), f(8), f(12)])
            .vec4([f(16), f(20), f(24), f(28)]);
        let shell = match technique::find(technique_name) {
            Some(t) if t.rides_shell => m.height_scale * (1.0 - m.z0),
            _ => 0.0,
        };
        w.vec4([
            m.height_scale as f32,
            m.z0 as f32,
            m.normal_strength as f32,
            shell as f32,
        ]);
        let (hw, hh) = height.map_or((1, 1), |h| (h.width() as i32, h.height() as i32));
        w.ivec4([address_id(m.address), has_albedo_map as i32, hw, hh]);
        w.vec4(normal_ref);
        for chunk in tunables.chunks(4) {
            w.vec4([chunk[0], chunk[1], chunk[2], chunk[3]]);
        }
        w.ivec4(vdm.size).ivec4(vdm.layers).vec4(vdm.scale);
        Ok(Buffer::with_data(
            &self.ctx,
            w.bytes(),
            BufferUsage::UNIFORM,
            &format!("{name}-material"),
        )?)
    }

    fn object_ubo(
        &self,
        camera: &Camera,
        o: &crate::scene::desc::ObjectDesc,
        id: i32,
        name: &str,
        cull: [f32; 3],
        draw_mode: i32,
    ) -> Result<Buffer, RenderError> {
        let rotation = crate::scene::rotation(&o.transform);
        let scale = o.transform.scale.unwrap_or(1.0);
        let model_view = object_model_view(camera, o);
        let normal_view = DMat4::from_mat3(camera.view_rotation * rotation);
        let (kind, params) = o.surface.gpu_params();
        let (lo, hi) = o.surface.uv_bounds();
        let mut w = Std140::default();
        w.dmat4(model_view)
            .dmat4(normal_view)
            .ivec4([kind, id, o.surface.handedness() as i32, draw_mode])
            .vec4(params)
            .vec4([lo[0] as f32, lo[1] as f32, hi[0] as f32, hi[1] as f32])
            .vec4([scale as f32, cull[0], cull[1], cull[2]]);
        Ok(Buffer::with_data(
            &self.ctx,
            w.bytes(),
            BufferUsage::UNIFORM,
            &format!("{name}-object"),
        )?)
    }

    fn frame_ubo(&self, scene: &LoadedScene, camera: &Camera) -> Result<Buffer, RenderError> {
        let desc = &scene.desc;
        let lights = view_lights(&desc.lights, camera);
        let set = LightSet::new(&lights).map_err(input)?;
        let bg = desc.image.background;
        let mut w = Std140::default();
        w.dmat4(camera.projection())
            .vec4([bg[0] as f32, bg[1] as f32, bg[2] as f32, 1.0])
            .ivec4([
                0,
                (desc.image.sampling == Sampling::Hardware) as i32,
                self.ctx.info().max_tessellation_generation_level as i32,
                0,
            ])
            .vec4([
                camera.width as f32,
                camera.height as f32,
                1.0 / camera.width as f32,
                1.0 / camera.height as f32,
            ]);
        let mut bytes = w.bytes().to_vec();
        bytes.extend_from_slice(&set.std140_bytes());
        Ok(Buffer::with_data(
            &self.ctx,
            &bytes,
            BufferUsage::UNIFORM,
            "frame",
        )?)
    }
}

/// The scene's lights in view space, as the shaders receive them.
pub fn view_lights(lights: &[LightDesc], camera: &Camera) -> Vec<Light> {
    lights
        .iter()
        .map(|l| match l {
            LightDesc::Directional {
                direction,
                color,
                intensity,
            } => Light::directional(
                camera.dir_to_view(DVec3::from(*direction).normalize()),
                DVec3::from(*color),
                *intensity,
            ),
            LightDesc::Point {
                position,
                color,
                intensity,
            } => Light::point(
                camera.to_view(DVec3::from(*position)),
                DVec3::from(*color),
                *intensity,
            ),
        })
        .collect()
}

/// Patches per tessellated draw. lavapipe (Mesa 22.3.6) drops and garbles
/// tessellated primitives when one draw emits many (bricks-plane at one
/// segment per texel, 1.25 M of 1.49 M triangles drawn, holes and stray
/// triangles, in one draw; the clipping-primitive count still moves by a
/// few per 100 000 between 8 and 2 patches per draw and is stable from 2
/// down to 1), and its cost per triangle grows with the draw's size (level
/// 32 on 128 patches at 64x64 pixels: 1.9 s in draws of 64 patches, 0.32 s
/// in draws of 8, 0.09 s in draws of 2). Small draws avoid both. The limit
/// is in patches, not triangles: grouping low-level patches up to two
/// level-64 patches' worth of triangles a draw (104 patches at fixed level
/// 8 on bricks-plane) lost 5 % of the clipping primitives (25 056 of 26 462)
/// and saved no time at 64x64.
pub const PATCHES_PER_DRAW: u32 = 2;

fn draw_object(cmds: &mut crate::gpu::Commands, o: &ObjectGpu) {
    if o.patches_per_draw == 0 {
        cmds.draw_indexed(o.index_count);
        return;
    }
    let chunk = 3 * o.patches_per_draw;
    let mut first = 0;
    while first < o.index_count {
        let count = chunk.min(o.index_count - first);
        cmds.draw_indexed_range(first, count);
        first += count;
    }
}

/// `object.surface.w`, the draw mode of a shell-riding object
/// (glsl/common/relief.glsl): the outer shell seen from outside, or, with
/// the eye inside the shell, the base facing the eye, the shell from
/// behind and the slab's side walls, each marched from the eye.
const DRAW_OUTSIDE: i32 = 0;
const DRAW_INSIDE_BASE: i32 = 1;
const DRAW_INSIDE_SHELL: i32 = 2;
const DRAW_INSIDE_WALL: i32 = 3;

/// Whether the renderer draws `o` from inside its relief shell: the eye
/// lies between the lowest relief (s z0 below the base) and the outer shell
/// (s (1 - z0) above it), `o`'s technique can march from inside, and the
/// base is a plane. On a curved base the march's local plane is no model of
/// a ray that runs from a distant eye through the curved slab (a sphere with
/// the eye in its shell: uv p99 40 texels at 128 steps), so there the shell
/// is drawn from outside only.
pub fn eye_inside_shell(
    camera: &Camera,
    o: &crate::scene::desc::ObjectDesc,
    m: &crate::scene::desc::MaterialDesc,
) -> bool {
    if !technique::find(&m.technique).is_some_and(|t| t.marches_from_inside)
        || !matches!(o.surface, crate::scene::surface::BaseSurface::Plane { .. })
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

/// Camera-relative model-view of an object (f64), as its UBO holds it.
pub fn object_model_view(camera: &Camera, o: &crate::scene::desc::ObjectDesc) -> DMat4 {
    let rotation = crate::scene::rotation(&o.transform);
    let scale = o.transform.scale.unwrap_or(1.0);
    camera.view_from_offset(DVec3::from(o.transform.translation))
        * DMat4::from_mat3(rotation)
        * DMat4::from_scale(DVec3::splat(scale))
}

/// What the object stage needs from a material's height map.
struct MapInfo {
    size: (u32, u32),
    /// `s max|dh/du|`, `s max|dh/dv|` (displacement techniques only).
    slope: [f64; 2],
}

fn address_id(a: AddressMode) -> i32 {
    a.shader_id()
}

fn vertex_bytes(v: &Vertex) -> Vec<u8> {
    let mut out = Vec::with_capacity(Vertex::STRIDE as usize);
    let floats = v
        .position
        .iter()
        .chain(&v.normal)
        .chain(&v.pu)
        .chain(&v.pv)
        .chain(std::iter::once(&v.w))
        .chain(&v.uv)
        .chain(&v.shape);
    for f in floats {
        out.extend_from_slice(&f.to_le_bytes());
    }
    out
}
