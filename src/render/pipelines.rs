//! Pipelines from the plan's [`Variant`]s, cached per renderer across
//! renders (the SPIR-V is cached per process by the shader compiler, and on
//! disk when the renderer has a shader cache) and built through the
//! renderer's `VkPipelineCache` ([`DevicePipelineCache`]), the shared set
//! layouts, and the encode pass's pipeline.

use crate::gpu::{
    BindingKind, BlendMode, CacheStart, CompareOp, Context, CullMode, DepthBias, DepthDesc,
    DevicePipelineCache, Format, FrontFace, GraphicsPipeline, GraphicsPipelineDesc, PolygonMode,
    SetLayoutBinding, SetLayoutDesc, ShaderStage, ShaderStageDesc, SpecConstant, Topology,
    VertexAttribute, VertexLayout,
};
use crate::render::color::COLOR_FORMAT;
use crate::render::derived;
use crate::render::error::RenderError;
use crate::render::host_mesh;
use crate::render::options::VertexInput;
use crate::render::plan::{COST_COUNTERS_DEFINE, DepthOnly, FRAGMENT_DEFINES, Variant};
use crate::render::report::RenderReport;
use crate::scene::mesh::Vertex;
use crate::shader::hook::{HOOK_DEFINE, HOOK_INCLUDE, define_value, hook_error_line};
use crate::shader::{ShaderCompiler, ShaderError, ShaderOrigin};
use crate::technique::{self, AccumulationFormat, PassBlend, PassDepth, PassDesc, PassTarget};
use std::collections::HashMap;
use std::sync::{Arc, Mutex};
use std::time::Instant;

/// Binding slot of set 1 for the height map and the albedo map.
pub const HEIGHT_BINDING: u32 = 1;
/// Binding slot of set 1 for the albedo map.
pub const ALBEDO_BINDING: u32 = 3;

/// The three set layouts every technique shares (glsl/common/bindings.glsl):
/// frame, material (its block, the height and albedo maps and every
/// derived map kind's textures), object.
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
    let mut material = vec![ubo(0), tex(HEIGHT_BINDING), tex(ALBEDO_BINDING)];
    material.extend(
        derived::KINDS
            .iter()
            .flat_map(|k| derived::bindings(*k))
            .map(|b| tex(*b)),
    );
    material.sort_by_key(|b| b.binding);
    vec![
        SetLayoutDesc {
            bindings: vec![ubo(0)],
        },
        SetLayoutDesc { bindings: material },
        SetLayoutDesc {
            bindings: vec![ubo(0)],
        },
    ]
}

/// Every texture binding of set 1 (the dummy fills those a material lacks).
pub fn material_texture_bindings() -> Vec<u32> {
    let mut v = vec![HEIGHT_BINDING, ALBEDO_BINDING];
    v.extend(derived::KINDS.iter().flat_map(|k| derived::bindings(*k)));
    v.sort();
    v
}

/// asperity's interleaved [`Vertex`] at binding 0, or a host mesh's
/// buffers and asperity's frame buffer ([`crate::render::host_mesh`]).
fn vertex_layout(input: &VertexInput) -> VertexLayout {
    match input {
        VertexInput::Own => VertexLayout {
            stride: Vertex::STRIDE,
            attributes: Vertex::ATTRIBUTES
                .iter()
                .map(|a| VertexAttribute {
                    location: a.location,
                    binding: 0,
                    offset: a.offset,
                    components: a.components,
                })
                .collect(),
            more_bindings: Vec::new(),
        },
        VertexInput::Host(h) => host_mesh::vertex_layout(h),
    }
}

fn pass_blend(b: PassBlend) -> BlendMode {
    match b {
        PassBlend::Replace => BlendMode::Replace,
        PassBlend::Add => BlendMode::Add,
        PassBlend::Subtract => BlendMode::Subtract,
        PassBlend::Modulate => BlendMode::Modulate,
        PassBlend::Modulate2x => BlendMode::Modulate2x,
        PassBlend::Max => BlendMode::Max,
    }
}

/// The image format of an accumulation target.
pub fn accumulation_format(f: AccumulationFormat) -> Format {
    match f {
        AccumulationFormat::Unorm8 => Format::Rgba8Unorm,
        AccumulationFormat::Float16 => Format::Rgba16Float,
    }
}

/// The pipelines a renderer has built, by variant, and the
/// `VkPipelineCache` they are built through.
#[derive(Default)]
pub struct PipelineCache {
    graphics: Mutex<HashMap<Variant, Arc<GraphicsPipeline>>>,
    encode: Mutex<Option<Arc<GraphicsPipeline>>>,
    /// `None`: pipelines are built without a `VkPipelineCache`.
    device: Option<DevicePipelineCache>,
}

/// Compiles `file` for technique `name` with `defines`, recording in
/// `report` where the SPIR-V came from (nothing for this compiler's memory
/// cache).
fn compile(
    shaders: &ShaderCompiler,
    name: &str,
    file: &str,
    defines: &[(&str, &str)],
    label: &str,
    report: &mut RenderReport,
) -> Result<crate::shader::CompiledShader, RenderError> {
    let compiled = shaders
        .compile(name, file, defines)
        .map_err(|e| hook_refusal(shaders, name, file, defines, e))?;
    let shader = format!("{file}{label}");
    let source = match &compiled.origin {
        ShaderOrigin::Memory => return Ok(compiled),
        ShaderOrigin::Compiled => "compiled".to_string(),
        ShaderOrigin::Recompiled(reason) => {
            format!("compiled (the shader cache's file was refused: {reason}; replaced)")
        }
        ShaderOrigin::Disk => {
            report.record(format!("shader cache {shader}"), compiled.compile_time);
            report.from_cache.push(shader.clone());
            report
                .shaders
                .push((shader, "from the shader cache".into()));
            return Ok(compiled);
        }
    };
    report.record(format!("compile {shader}"), compiled.compile_time);
    report.compiled.push(shader.clone());
    report.shaders.push((shader, source));
    Ok(compiled)
}

/// A stage compiled with a host's shading hook that failed: one line naming
/// the host's file and the line in it where shaderc's first error there
/// is, else the technique's stage and its first error. Any other error as
/// it is.
fn hook_refusal(
    shaders: &ShaderCompiler,
    name: &str,
    file: &str,
    defines: &[(&str, &str)],
    e: ShaderError,
) -> RenderError {
    let hook = defines
        .iter()
        .find(|(n, _)| *n == HOOK_DEFINE)
        .and_then(|(_, v)| shaders.hook(v));
    match (e, hook) {
        (ShaderError::Compile { message, .. }, Some(hook)) => {
            RenderError::Input(match hook_error_line(&message, &hook.file) {
                Some(line) => format!("host shading hook {line}"),
                None => format!(
                    "host shading hook {}: technique '{name}' ({file}) does not compile with it: {}",
                    hook.file,
                    message
                        .lines()
                        .find(|l| l.contains("error"))
                        .unwrap_or("no diagnostic")
                        .trim()
                ),
            })
        }
        (e, _) => e.into(),
    }
}

/// `bytes` of driver data, saying when that is the header alone.
fn data_size(bytes: usize) -> String {
    if bytes <= crate::gpu::VK_HEADER_BYTES {
        format!("{bytes} bytes (the header only: no pipeline data)")
    } else {
        format!("{bytes} bytes")
    }
}

impl PipelineCache {
    /// Pipelines built through `device` (see [`DevicePipelineCache`]).
    pub fn new(device: Option<DevicePipelineCache>) -> PipelineCache {
        PipelineCache {
            device,
            ..PipelineCache::default()
        }
    }

    /// The `VkPipelineCache` pipelines are built through, if any.
    pub fn device_cache(&self) -> Option<&DevicePipelineCache> {
        self.device.as_ref()
    }

    /// Builds `desc` through the device cache, recording its cost and
    /// what the cache held beforehand in `report`.
    fn build(
        &self,
        ctx: &Context,
        desc: &GraphicsPipelineDesc,
        report: &mut RenderReport,
    ) -> Result<Arc<GraphicsPipeline>, RenderError> {
        let held = match &self.device {
            None => "built without a pipeline cache".to_string(),
            Some(c) => match c.data() {
                Ok(d) => format!("the pipeline cache held {}", data_size(d.len())),
                Err(e) => format!("the pipeline cache's size is unknown ({e})"),
            },
        };
        let start = Instant::now();
        let pipeline = Arc::new(GraphicsPipeline::with_cache(
            ctx,
            desc,
            self.device.as_ref(),
        )?);
        report.record(format!("pipeline {}", desc.name), start.elapsed());
        report.pipelines.push((desc.name.clone(), held));
        Ok(pipeline)
    }

    /// One line on the device cache for `--explain`: what it started from,
    /// what it holds now, and, when `save`, whether its file was written.
    pub fn summary(&self, save: bool) -> Option<String> {
        let c = self.device.as_ref()?;
        let file = c.file().map(|f| f.display().to_string());
        let file = file.as_deref().unwrap_or("");
        let start = match c.start() {
            CacheStart::MemoryOnly => "in memory only (no shader cache folder)".to_string(),
            CacheStart::NoFile => format!("started empty (no file yet: {file})"),
            CacheStart::Loaded(n) => {
                format!("started from {file}: {} of this device's", data_size(*n))
            }
            CacheStart::Ignored(reason) => format!("{file} ignored ({reason}); started empty"),
        };
        let now = match c.data() {
            Ok(d) => format!("holds {}", data_size(d.len())),
            Err(e) => format!("size unknown ({e})"),
        };
        let saved = if !save || c.file().is_none() {
            String::new()
        } else {
            match c.save() {
                Ok(Some(n)) => format!("; saved {n} bytes"),
                Ok(None) => "; unchanged, not saved".to_string(),
                Err(e) => {
                    log::warn!("pipeline cache: not saved: {e}");
                    format!("; not saved: {e}")
                }
            }
        };
        Some(format!("{start}; {now}{saved}"))
    }

    /// The pipeline of `v`, built on first use.
    pub fn get(
        &self,
        ctx: &Context,
        shaders: &ShaderCompiler,
        v: &Variant,
        report: &mut RenderReport,
    ) -> Result<Arc<GraphicsPipeline>, RenderError> {
        if let Ok(cache) = self.graphics.lock()
            && let Some(p) = cache.get(v)
        {
            return Ok(p.clone());
        }
        let desc = graphics_desc(shaders, v, report)?;
        let pipeline = self.build(ctx, &desc, report)?;
        if let Ok(mut cache) = self.graphics.lock() {
            cache.insert(v.clone(), pipeline.clone());
        }
        Ok(pipeline)
    }

    /// The resolve pass: the linear accumulation target into the linear
    /// colour target (encoded to sRGB8 on the CPU with the rest of the frame).
    pub fn encode(
        &self,
        ctx: &Context,
        shaders: &ShaderCompiler,
        report: &mut RenderReport,
    ) -> Result<Arc<GraphicsPipeline>, RenderError> {
        if let Ok(cache) = self.encode.lock()
            && let Some(p) = cache.as_ref()
        {
            return Ok(p.clone());
        }
        let mut stages = Vec::new();
        for file in ["render/encode.vert", "render/encode.frag"] {
            let compiled = compile(shaders, "encode", file, &[], "", report)?;
            stages.push(ShaderStageDesc {
                stage: compiled.stage,
                spirv: compiled.spirv,
                specialization: vec![],
            });
        }
        let desc = GraphicsPipelineDesc {
            name: "encode".into(),
            stages,
            vertex: VertexLayout::default(),
            topology: Topology::TriangleList,
            polygon_mode: PolygonMode::Fill,
            cull: CullMode::None,
            front_face: FrontFace::CounterClockwise,
            depth: None,
            color_formats: vec![(COLOR_FORMAT, BlendMode::Replace)],
            depth_format: None,
            samples: 1,
            render_pass: None,
            depth_bias: None,
            set_layouts: vec![SetLayoutDesc {
                bindings: vec![SetLayoutBinding {
                    binding: 0,
                    kind: BindingKind::CombinedImageSampler,
                    stages: vec![ShaderStage::Fragment],
                }],
            }],
            host_set_layout: None,
            push_constants: None,
        };
        let pipeline = self.build(ctx, &desc, report)?;
        if let Ok(mut cache) = self.encode.lock() {
            *cache = Some(pipeline.clone());
        }
        Ok(pipeline)
    }
}

/// The skirt's stages (a [`Variant::skirt`]): the shared vertex stage and
/// the walls' fragment stage.
pub const SKIRT_STAGES: [&str; 2] = ["skirt/main.vert", "skirt/main.frag"];

/// The define of a depth-only variant's stages (`render::host_depth`): no
/// colour output and no shading in a fragment stage, the view direction of
/// any projection, tessellation culling and error levels for an
/// orthographic one.
pub const DEPTH_ONLY_DEFINE: &str = "ASP_DEPTH_ONLY";

/// The defines of `v`'s stages: the variant's own, then those of the
/// render flags it carries.
fn variant_defines<'a>(v: &'a Variant, hook: Option<&'a str>) -> Vec<(&'a str, &'a str)> {
    let mut defines: Vec<(&str, &str)> = v
        .defines
        .iter()
        .map(|(n, v)| (n.as_str(), v.as_str()))
        .collect();
    for (on, name) in [
        (v.analysis, "ASP_ANALYSIS"),
        (v.analysis, COST_COUNTERS_DEFINE),
        (v.flag_back_faces, "ASP_FLAG_BACK_FACES"),
        (v.wireframe, "ASP_WIREFRAME"),
        (v.target.encode_srgb, "ASP_ENCODE_SRGB"),
        (v.depth_only.is_some(), DEPTH_ONLY_DEFINE),
    ] {
        if on {
            defines.push((name, "1"));
        }
    }
    if let Some(value) = hook {
        defines.push((HOOK_DEFINE, value));
    }
    defines
}

/// The defines of `defines` that stage `file` is compiled with: the draw
/// modes, the gathered heights and the cost counters are a fragment
/// stage's (glsl/common/relief.glsl, height.glsl, cost.glsl); the vertex
/// stage reads its draw mode itself, so its SPIR-V stays the outside
/// pipeline's. So is a host's shading hook: the other stages are the
/// default's.
fn stage_subset<'a>(defines: &[(&'a str, &'a str)], file: &str) -> Vec<(&'a str, &'a str)> {
    defines
        .iter()
        .filter(|(n, _)| {
            file.ends_with(".frag") || !(FRAGMENT_DEFINES.contains(n) || *n == HOOK_DEFINE)
        })
        .copied()
        .collect()
}

/// The defines stage `file` of variant `v` is compiled with, as the
/// renderer compiles it (what a test recompiles to compare SPIR-V).
pub fn stage_defines(v: &Variant, file: &str) -> Vec<(String, String)> {
    let hook = v.target.hook.map(define_value);
    stage_subset(&variant_defines(v, hook.as_deref()), file)
        .into_iter()
        .map(|(n, v)| (n.to_string(), v.to_string()))
        .collect()
}

/// Defines in a pipeline's or stage's name (` NAME=VALUE` each, the
/// analysis define as ` +analysis`, which implies the cost counters').
fn define_words(defines: &[(&str, &str)]) -> String {
    defines
        .iter()
        .filter(|(n, _)| *n != COST_COUNTERS_DEFINE)
        .map(|(n, v)| {
            if n == &"ASP_ANALYSIS" {
                " +analysis".to_string()
            } else {
                format!(" {n}={v}")
            }
        })
        .collect()
}

/// `files` of technique `t` compiled for `v`, each with the defines its
/// kind of stage reads and `v`'s specialization values.
fn compile_stages(
    shaders: &ShaderCompiler,
    t: &technique::TechniqueInfo,
    v: &Variant,
    files: Vec<&str>,
    defines: &[(&str, &str)],
    report: &mut RenderReport,
) -> Result<Vec<ShaderStageDesc>, RenderError> {
    let mut stages = Vec::new();
    for file in files {
        let fragment = file.ends_with(".frag");
        let stage_defines = stage_subset(defines, file);
        let compiled = compile(
            shaders,
            t.name,
            file,
            &stage_defines,
            &define_words(&stage_defines),
            report,
        )?;
        if fragment
            && v.target.hook.is_some()
            && !compiled.dependencies.iter().any(|d| d == HOOK_INCLUDE)
        {
            return Err(RenderError::Input(format!(
                "technique '{}' takes no host shading hook: its fragment stage {file} shades without common/hook.glsl (docs/embedding.md lists the techniques that take one)",
                t.name
            )));
        }
        stages.push(ShaderStageDesc {
            stage: compiled.stage,
            spirv: compiled.spirv,
            specialization: v
                .specialization
                .iter()
                .map(|(id, bits)| (*id, SpecConstant::U32(*bits)))
                .collect(),
        });
    }
    Ok(stages)
}

/// The colour attachments `v` (in `pass`, if a pass) draws into, with
/// their blend modes: the colour or accumulation target, then the
/// analysis targets where it writes them.
fn color_attachments(v: &Variant, pass: Option<&PassDesc>) -> Vec<(Format, BlendMode)> {
    let mut color_formats = match pass {
        Some(p) => match p.target {
            PassTarget::Accumulation => vec![(
                accumulation_format(v.accumulation.unwrap_or(AccumulationFormat::Unorm8)),
                pass_blend(p.blend),
            )],
        },
        None => std::iter::once(v.target.color)
            .chain(v.target.extra_color_formats())
            .map(|f| (f, BlendMode::Replace))
            .collect(),
    };
    // The wireframe pass adds zero to the analysis targets: they keep what
    // the fill pass wrote.
    let analysis_blend = if v.wireframe {
        BlendMode::Add
    } else {
        BlendMode::Replace
    };
    // The analysis targets (landed, base uv, cost, shading normal) belong
    // to the first (or only) pass.
    if v.analysis && v.pass.unwrap_or(0) == 0 {
        for _ in 0..4 {
            color_formats.push((Format::Rgba32Float, analysis_blend));
        }
    }
    color_formats
}

/// The depth test of `v` (in `pass`, if a pass): equal for a pass that
/// draws on `main`'s depth, less-or-equal without writing for the
/// wireframe overlay, else less with writing.
fn depth_desc(v: &Variant, pass: Option<&PassDesc>) -> DepthDesc {
    let depth_equal = pass.is_some_and(|p| p.depth == PassDepth::Equal);
    match (depth_equal, v.wireframe) {
        (true, _) => DepthDesc {
            test: true,
            write: false,
            compare: CompareOp::Equal,
        },
        (false, true) => DepthDesc {
            test: true,
            write: false,
            compare: CompareOp::LessOrEqual,
        },
        (false, false) => DepthDesc {
            test: true,
            write: true,
            compare: CompareOp::Less,
        },
    }
}

/// The pipeline description of `v`: its stages compiled with its defines.
fn graphics_desc(
    shaders: &ShaderCompiler,
    v: &Variant,
    report: &mut RenderReport,
) -> Result<GraphicsPipelineDesc, RenderError> {
    let t = technique::find(v.technique)
        .ok_or_else(|| RenderError::Input(format!("unknown technique '{}'", v.technique)))?;
    let hook = v.target.hook.map(define_value);
    let defines = variant_defines(v, hook.as_deref());
    let mut label = define_words(&defines);
    if v.inside {
        label.push_str(" (inside the shell)");
    }
    if v.skirt {
        label.push_str(" (skirt)");
    }
    if v.walls {
        label.push_str(" (side walls)");
    }
    let pass = match v.pass {
        Some(i) => Some(t.passes.get(i).ok_or_else(|| {
            RenderError::Input(format!("technique '{}' has no pass {i}", t.name))
        })?),
        None => None,
    };
    // A pass runs the technique's one vertex stage (the same SPIR-V for
    // every pass: same file, same defines) with the pass's fragment stage.
    let mut files = match pass {
        _ if v.skirt => vec![SKIRT_STAGES[0], SKIRT_STAGES[1]],
        Some(p) => vec![t.stages.vertex, p.fragment],
        None => t.stage_files(),
    };
    // A depth-only variant of a technique that draws its base (or its
    // displaced geometry) as rasterised: no fragment stage, no colour.
    if v.depth_only.is_some_and(|d| !d.fragment) {
        files.retain(|f| !f.ends_with(".frag"));
    }
    let stages = compile_stages(shaders, t, v, files, &defines, report)?;
    let color_formats = match v.depth_only {
        Some(_) => Vec::new(),
        None => color_attachments(v, pass),
    };
    let depth = depth_desc(v, pass);
    let depth_bias = match v.depth_only {
        Some(DepthOnly {
            bias_bits: (c, s), ..
        }) if (c, s) != (0, 0) => Some(DepthBias::new(f32::from_bits(c), f32::from_bits(s))),
        Some(_) => None,
        // Lines pulled towards the eye so the filled triangles they outline
        // do not hide them.
        None => v.wireframe.then(|| DepthBias::new(-4.0, -1.0)),
    };
    Ok(GraphicsPipelineDesc {
        name: format!(
            "{}{}{label}",
            t.name,
            match pass {
                Some(p) => format!(" pass {} ({})", v.pass.unwrap_or(0) + 1, p.name),
                None => String::new(),
            }
        ),
        stages,
        vertex: vertex_layout(&v.vertex),
        topology: if t.stages.tess_control.is_some() && !v.skirt {
            Topology::PatchList(v.patch_points)
        } else {
            Topology::TriangleList
        },
        polygon_mode: if v.wireframe {
            PolygonMode::Line
        } else {
            PolygonMode::Fill
        },
        cull: if v.flag_back_faces || v.inside || v.skirt || v.double_sided {
            CullMode::None
        } else {
            CullMode::Back
        },
        front_face: FrontFace::CounterClockwise,
        depth: Some(depth),
        depth_bias,
        color_formats,
        depth_format: Some(v.target.depth),
        samples: v.target.samples,
        render_pass: v.target.subpass.map(|s| {
            use ash::vk::Handle;
            (ash::vk::RenderPass::from_raw(s.render_pass), s.subpass)
        }),
        set_layouts: shared_set_layouts(),
        host_set_layout: v.target.host_set_layout.map(|raw| {
            use ash::vk::Handle;
            ash::vk::DescriptorSetLayout::from_raw(raw)
        }),
        push_constants: None,
    })
}
