//! Pipelines described as plain data (`*Desc`) and built here.
//!
//! Techniques never touch Vulkan: they fill a [`GraphicsPipelineDesc`] (stages
//! as SPIR-V, vertex layout, topology, raster, depth, blend, specialization
//! constants, set layouts, push range) and `gpu/` turns it into a pipeline
//! for dynamic rendering.

use super::context::DeviceShared;
use super::map::Format;
use super::memory::{Buffer, Image, Sampler};
use super::pipeline_cache::DevicePipelineCache;
use super::{Context, GpuError, GpuResult, vk_err};
use ash::vk;
use std::sync::Arc;

/// A programmable pipeline stage a SPIR-V module is bound to (entry point `main`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ShaderStage {
    /// Vertex shader.
    Vertex,
    /// Tessellation control (hull) shader; its presence enables the tessellation state.
    TessControl,
    /// Tessellation evaluation (domain) shader.
    TessEvaluation,
    /// Fragment shader.
    Fragment,
    /// Compute shader (only in a [`ComputePipelineDesc`]).
    Compute,
}

impl ShaderStage {
    pub(crate) fn vk(self) -> vk::ShaderStageFlags {
        match self {
            ShaderStage::Vertex => vk::ShaderStageFlags::VERTEX,
            ShaderStage::TessControl => vk::ShaderStageFlags::TESSELLATION_CONTROL,
            ShaderStage::TessEvaluation => vk::ShaderStageFlags::TESSELLATION_EVALUATION,
            ShaderStage::Fragment => vk::ShaderStageFlags::FRAGMENT,
            ShaderStage::Compute => vk::ShaderStageFlags::COMPUTE,
        }
    }

    fn mask(stages: &[ShaderStage]) -> vk::ShaderStageFlags {
        stages
            .iter()
            .fold(vk::ShaderStageFlags::empty(), |acc, s| acc | s.vk())
    }
}

/// A specialization constant: 32-bit values only (bool as 0/1).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SpecConstant {
    /// A boolean, passed to the shader as a 32-bit 0 or 1.
    Bool(bool),
    /// An unsigned 32-bit integer.
    U32(u32),
    /// A signed 32-bit integer.
    I32(i32),
    /// Stored as bits so the desc stays `Eq + Hash`.
    F32Bits(u32),
}

impl SpecConstant {
    /// An f32 constant, stored as [`SpecConstant::F32Bits`] of `v`.
    pub fn f32(v: f32) -> SpecConstant {
        SpecConstant::F32Bits(v.to_bits())
    }
    fn bytes(self) -> [u8; 4] {
        match self {
            SpecConstant::Bool(b) => (b as u32).to_le_bytes(),
            SpecConstant::U32(v) | SpecConstant::F32Bits(v) => v.to_le_bytes(),
            SpecConstant::I32(v) => v.to_le_bytes(),
        }
    }
}

/// One shader stage of a pipeline: its SPIR-V words (entry point `main`) and specialization
/// constants.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct ShaderStageDesc {
    /// The stage the module runs at.
    pub stage: ShaderStage,
    /// The SPIR-V module as 32-bit words (shared, so desc clones are cheap).
    pub spirv: Arc<[u32]>,
    /// (constant_id, value)
    pub specialization: Vec<(u32, SpecConstant)>,
}

/// One f32 vector attribute of an interleaved vertex.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct VertexAttribute {
    /// Shader input `location` the attribute feeds.
    pub location: u32,
    /// The vertex buffer binding it is read from (0, or one of
    /// [`VertexLayout::more_bindings`]).
    pub binding: u32,
    /// Byte offset of the attribute within one vertex.
    pub offset: u32,
    /// 1..=4 f32 components.
    pub components: u32,
}

/// Interleaved vertex input: one buffer at binding 0 (and, for a host's
/// mesh, more at bindings 1..), each advanced per vertex.
#[derive(Clone, Debug, Default, PartialEq, Eq, Hash)]
pub struct VertexLayout {
    /// Bytes per vertex of binding 0; 0 means no vertex input at all
    /// (vertices generated in the shader).
    pub stride: u32,
    /// The attributes read from each vertex.
    pub attributes: Vec<VertexAttribute>,
    /// Bytes per vertex of bindings 1, 2, ... (empty: binding 0 only).
    pub more_bindings: Vec<u32>,
}

/// Primitive topology of the input assembly.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Topology {
    /// Independent triangles, three vertices each.
    TriangleList,
    /// Patches for tessellation, with this many control points.
    PatchList(u32),
}

/// How polygons are rasterised.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum PolygonMode {
    /// Filled triangles.
    Fill,
    /// Triangle edges only, 1 pixel wide (wireframe; needs `fillModeNonSolid`).
    Line,
}

/// Which triangle faces are culled.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum CullMode {
    /// Nothing is culled.
    None,
    /// Back faces are culled.
    Back,
    /// Front faces are culled.
    Front,
}

/// Winding that makes a triangle front-facing, in framebuffer coordinates.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum FrontFace {
    /// Counter-clockwise triangles are front faces.
    CounterClockwise,
    /// Clockwise triangles are front faces.
    Clockwise,
}

/// Depth comparison: the fragment passes when `fragment OP stored` holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum CompareOp {
    /// Passes when the fragment's depth is less than the stored depth.
    Less,
    /// Passes when less than or equal.
    LessOrEqual,
    /// Passes when equal (a depth-prepass re-draw).
    Equal,
    /// Always passes.
    Always,
}

/// Depth test and write state; a pipeline with `depth: None` neither tests nor writes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct DepthDesc {
    /// Whether fragments are depth-tested with [`DepthDesc::compare`].
    pub test: bool,
    /// Whether passing fragments write their depth.
    pub write: bool,
    /// The comparison used when `test` is on.
    pub compare: CompareOp,
}

/// Polygon depth offset (also applied in line polygon mode): depth +=
/// constant * r + slope * max|dz/dx, dz/dy|. Stored as f32 bits so the desc
/// stays `Eq + Hash`; build with [`DepthBias::new`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct DepthBias {
    constant_bits: u32,
    slope_bits: u32,
}

impl DepthBias {
    /// A depth offset of `constant` (in units of the format's minimum resolvable difference r) plus
    /// `slope` times the polygon's maximum depth slope.
    pub fn new(constant: f32, slope: f32) -> DepthBias {
        DepthBias {
            constant_bits: constant.to_bits(),
            slope_bits: slope.to_bits(),
        }
    }
    /// The constant factor, in units of the depth format's resolvable difference r.
    pub fn constant(&self) -> f32 {
        f32::from_bits(self.constant_bits)
    }
    /// The slope factor, multiplying max|dz/dx, dz/dy|.
    pub fn slope(&self) -> f32 {
        f32::from_bits(self.slope_bits)
    }
}

/// Fixed-function blending of one colour attachment.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum BlendMode {
    /// Overwrite.
    Replace,
    /// dst + src.
    Add,
    /// dst - src (reverse subtract): UNORM targets cannot hold a negative
    /// source, so a subtracted term must come from the blender.
    Subtract,
    /// dst * src * 2 (the classic modulate-2x).
    Modulate2x,
    /// dst * src.
    Modulate,
    /// max(dst, src) (`VK_BLEND_OP_MAX`, factors ignored).
    Max,
}

/// Descriptor type of one set-layout binding (always one descriptor per binding).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum BindingKind {
    /// A uniform buffer (`UNIFORM_BUFFER`).
    UniformBuffer,
    /// A storage buffer (`STORAGE_BUFFER`).
    StorageBuffer,
    /// A sampled image with its sampler (`COMBINED_IMAGE_SAMPLER`), read in `ShaderRead` layout.
    CombinedImageSampler,
    /// A storage image (`STORAGE_IMAGE`), accessed in `General` layout.
    StorageImage,
}

/// One binding of a descriptor set layout.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct SetLayoutBinding {
    /// The `binding` number in the shader's `layout(set = s, binding = b)`.
    pub binding: u32,
    /// What kind of descriptor the binding holds.
    pub kind: BindingKind,
    /// The stages that may access the binding.
    pub stages: Vec<ShaderStage>,
}

/// A descriptor set layout; its index in a pipeline's `set_layouts` is the set number.
#[derive(Clone, Debug, Default, PartialEq, Eq, Hash)]
pub struct SetLayoutDesc {
    /// The set's bindings, one descriptor each.
    pub bindings: Vec<SetLayoutBinding>,
}

/// The pipeline's push-constant block, starting at byte offset 0.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct PushConstantRange {
    /// The stages that read the block.
    pub stages: Vec<ShaderStage>,
    /// Size in bytes: a multiple of 4 up to the device's `maxPushConstantsSize`, else pipeline
    /// creation fails.
    pub size: u32,
}

/// Everything needed to build a graphics pipeline for dynamic rendering or a
/// render pass's subpass (viewport and scissor are dynamic state).
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct GraphicsPipelineDesc {
    /// Name used in error messages.
    pub name: String,
    /// The shader stages; a tessellation control stage switches tessellation on.
    pub stages: Vec<ShaderStageDesc>,
    /// The vertex input layout.
    pub vertex: VertexLayout,
    /// The primitive topology; a [`Topology::PatchList`] requires tessellation stages.
    pub topology: Topology,
    /// Fill or wireframe rasterisation.
    pub polygon_mode: PolygonMode,
    /// Face culling.
    pub cull: CullMode,
    /// Which winding is front-facing.
    pub front_face: FrontFace,
    /// Depth test/write state (`None`: no depth test or write).
    pub depth: Option<DepthDesc>,
    /// Depth offset of rasterised polygons (None: off).
    pub depth_bias: Option<DepthBias>,
    /// One entry per colour attachment.
    pub color_formats: Vec<(Format, BlendMode)>,
    /// A depth format with a stencil aspect is also the pipeline's stencil
    /// attachment format (a host's D24S8 target binds both).
    pub depth_format: Option<Format>,
    /// Rasterisation samples per pixel (1, 2, 4, 8, ...), the count of the
    /// attachments the pipeline draws into.
    pub samples: u32,
    /// `None`: dynamic rendering (`VkPipelineRenderingCreateInfo` with the
    /// formats above; needs `dynamicRendering`). Some: built for this
    /// render pass and subpass, whose attachments give the formats.
    pub render_pass: Option<(vk::RenderPass, u32)>,
    /// Descriptor set layouts, in set-number order.
    pub set_layouts: Vec<SetLayoutDesc>,
    /// A layout the caller owns (a host engine's), the set after
    /// `set_layouts`: it must outlive the pipeline, which never destroys it.
    pub host_set_layout: Option<vk::DescriptorSetLayout>,
    /// The push-constant range, if any.
    pub push_constants: Option<PushConstantRange>,
}

/// Everything needed to build a compute pipeline.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct ComputePipelineDesc {
    /// Name used in error messages.
    pub name: String,
    /// The compute stage.
    pub stage: ShaderStageDesc,
    /// Descriptor set layouts, in set-number order.
    pub set_layouts: Vec<SetLayoutDesc>,
    /// The push-constant range, if any.
    pub push_constants: Option<PushConstantRange>,
}

/// The Vulkan sample-count flag of `n` samples (a power of two up to 64).
fn sample_count(n: u32) -> GpuResult<vk::SampleCountFlags> {
    Ok(match n {
        1 => vk::SampleCountFlags::TYPE_1,
        2 => vk::SampleCountFlags::TYPE_2,
        4 => vk::SampleCountFlags::TYPE_4,
        8 => vk::SampleCountFlags::TYPE_8,
        16 => vk::SampleCountFlags::TYPE_16,
        32 => vk::SampleCountFlags::TYPE_32,
        64 => vk::SampleCountFlags::TYPE_64,
        _ => {
            return Err(GpuError::Invalid(format!(
                "{n} samples per pixel: expected 1, 2, 4, 8, 16, 32 or 64"
            )));
        }
    })
}

fn descriptor_type(kind: BindingKind) -> vk::DescriptorType {
    match kind {
        BindingKind::UniformBuffer => vk::DescriptorType::UNIFORM_BUFFER,
        BindingKind::StorageBuffer => vk::DescriptorType::STORAGE_BUFFER,
        BindingKind::CombinedImageSampler => vk::DescriptorType::COMBINED_IMAGE_SAMPLER,
        BindingKind::StorageImage => vk::DescriptorType::STORAGE_IMAGE,
    }
}

/// Owns a pipeline layout and its set layouts.
struct Layout {
    raw: vk::PipelineLayout,
    sets: Vec<vk::DescriptorSetLayout>,
    push_stages: vk::ShaderStageFlags,
}

fn check_push(ctx: &Context, name: &str, push: &Option<PushConstantRange>) -> GpuResult<()> {
    if let Some(p) = push {
        let max = ctx.info().max_push_constants_size;
        if p.size > max || p.size % 4 != 0 {
            return Err(GpuError::Invalid(format!(
                "pipeline '{name}': push-constant range of {} bytes; the device allows a multiple of 4 up to {max}",
                p.size
            )));
        }
    }
    Ok(())
}

fn create_layout(
    ctx: &Context,
    name: &str,
    (sets, host): (&[SetLayoutDesc], Option<vk::DescriptorSetLayout>),
    push: &Option<PushConstantRange>,
) -> GpuResult<Layout> {
    check_push(ctx, name, push)?;
    let device = ctx.device();
    let mut layouts = Vec::new();
    let destroy = |layouts: &[vk::DescriptorSetLayout]| {
        for l in layouts {
            unsafe { device.destroy_descriptor_set_layout(*l, None) };
        }
    };
    for set in sets {
        let bindings: Vec<vk::DescriptorSetLayoutBinding> = set
            .bindings
            .iter()
            .map(|b| {
                vk::DescriptorSetLayoutBinding::default()
                    .binding(b.binding)
                    .descriptor_type(descriptor_type(b.kind))
                    .descriptor_count(1)
                    .stage_flags(ShaderStage::mask(&b.stages))
            })
            .collect();
        let info = vk::DescriptorSetLayoutCreateInfo::default().bindings(&bindings);
        match unsafe { device.create_descriptor_set_layout(&info, None) } {
            Ok(l) => layouts.push(l),
            Err(e) => {
                destroy(&layouts);
                return Err(vk_err("vkCreateDescriptorSetLayout")(e));
            }
        }
    }
    let ranges: Vec<vk::PushConstantRange> = push
        .iter()
        .map(|p| vk::PushConstantRange {
            stage_flags: ShaderStage::mask(&p.stages),
            offset: 0,
            size: p.size,
        })
        .collect();
    // The caller's layout joins the pipeline layout, not `sets` (destroyed
    // with it).
    let all: Vec<vk::DescriptorSetLayout> = layouts.iter().copied().chain(host).collect();
    let info = vk::PipelineLayoutCreateInfo::default()
        .set_layouts(&all)
        .push_constant_ranges(&ranges);
    match unsafe { device.create_pipeline_layout(&info, None) } {
        Ok(raw) => Ok(Layout {
            raw,
            sets: layouts,
            push_stages: ranges
                .first()
                .map_or(vk::ShaderStageFlags::empty(), |r| r.stage_flags),
        }),
        Err(e) => {
            destroy(&layouts);
            Err(vk_err("vkCreatePipelineLayout")(e))
        }
    }
}

fn destroy_layout(device: &ash::Device, layout: &Layout) {
    unsafe {
        device.destroy_pipeline_layout(layout.raw, None);
        for l in &layout.sets {
            device.destroy_descriptor_set_layout(*l, None);
        }
    }
}

/// Shader modules for one pipeline build; destroyed right after.
struct Modules<'d> {
    device: &'d ash::Device,
    raw: Vec<vk::ShaderModule>,
}

impl Drop for Modules<'_> {
    fn drop(&mut self) {
        for m in &self.raw {
            unsafe { self.device.destroy_shader_module(*m, None) };
        }
    }
}

struct SpecData {
    entries: Vec<vk::SpecializationMapEntry>,
    data: Vec<u8>,
}

fn spec_data(stage: &ShaderStageDesc) -> SpecData {
    let mut entries = Vec::new();
    let mut data = Vec::new();
    for (id, value) in &stage.specialization {
        entries.push(vk::SpecializationMapEntry {
            constant_id: *id,
            offset: data.len() as u32,
            size: 4,
        });
        data.extend_from_slice(&value.bytes());
    }
    SpecData { entries, data }
}

fn modules<'d>(device: &'d ash::Device, stages: &[&ShaderStageDesc]) -> GpuResult<Modules<'d>> {
    let mut m = Modules {
        device,
        raw: Vec::new(),
    };
    for s in stages {
        let info = vk::ShaderModuleCreateInfo::default().code(&s.spirv);
        m.raw.push(
            unsafe { device.create_shader_module(&info, None) }
                .map_err(vk_err("vkCreateShaderModule"))?,
        );
    }
    Ok(m)
}

/// A built graphics pipeline, owning its layout and set layouts; destroyed on drop.
pub struct GraphicsPipeline {
    pub(crate) raw: vk::Pipeline,
    pub(crate) layout: vk::PipelineLayout,
    pub(crate) push_stages: vk::ShaderStageFlags,
    set_layouts: Vec<vk::DescriptorSetLayout>,
    desc: GraphicsPipelineDesc,
    shared: Arc<DeviceShared>,
}

impl GraphicsPipeline {
    /// Builds the pipeline described by `desc`.
    /// Errors ([`GpuError::Invalid`]) on a sample count that is not a power of two up to 64, a
    /// patch list without tessellation stages or with 0 or more than `maxTessellationPatchSize`
    /// control points, or a bad push-constant size; otherwise a Vulkan error from layout, module or
    /// pipeline creation.
    pub fn new(ctx: &Context, desc: &GraphicsPipelineDesc) -> GpuResult<GraphicsPipeline> {
        GraphicsPipeline::with_cache(ctx, desc, None)
    }

    /// [`GraphicsPipeline::new`] through `cache` (a `VkPipelineCache` of the
    /// same device; one of another device is refused).
    pub fn with_cache(
        ctx: &Context,
        desc: &GraphicsPipelineDesc,
        cache: Option<&DevicePipelineCache>,
    ) -> GpuResult<GraphicsPipeline> {
        if cache.is_some_and(|c| !c.is_for(ctx)) {
            return Err(GpuError::Invalid(format!(
                "pipeline '{}': the pipeline cache belongs to another device",
                desc.name
            )));
        }
        let cache = cache.map_or(vk::PipelineCache::null(), |c| c.raw);
        let samples = sample_count(desc.samples)?;
        // Checked here, before any Vulkan call, for every pipeline (the
        // renderer's plan refuses it first, naming what needs it).
        if desc.render_pass.is_none() && !ctx.info().features.dynamic_rendering {
            return Err(GpuError::MissingFeatures {
                device: format!(
                    "{} (pipeline '{}', dynamic rendering)",
                    ctx.info().name,
                    desc.name
                ),
                missing: vec!["dynamicRendering".into()],
            });
        }
        let device = ctx.device();
        let has_tess = check_patch_list(ctx, desc)?;
        let layout = create_layout(
            ctx,
            &desc.name,
            (&desc.set_layouts, desc.host_set_layout),
            &desc.push_constants,
        )?;
        let stage_refs: Vec<&ShaderStageDesc> = desc.stages.iter().collect();
        let mods = match modules(device, &stage_refs) {
            Ok(m) => m,
            Err(e) => {
                destroy_layout(device, &layout);
                return Err(e);
            }
        };
        let specs: Vec<SpecData> = desc.stages.iter().map(spec_data).collect();
        let spec_infos: Vec<vk::SpecializationInfo> = specs
            .iter()
            .map(|s| {
                vk::SpecializationInfo::default()
                    .map_entries(&s.entries)
                    .data(&s.data)
            })
            .collect();
        let stage_infos: Vec<vk::PipelineShaderStageCreateInfo> = desc
            .stages
            .iter()
            .zip(&mods.raw)
            .zip(&spec_infos)
            .map(|((s, m), spec)| {
                vk::PipelineShaderStageCreateInfo::default()
                    .stage(s.stage.vk())
                    .module(*m)
                    .name(c"main")
                    .specialization_info(spec)
            })
            .collect();
        let fixed = FixedState {
            cache,
            samples,
            layout: layout.raw,
            has_tess,
        };
        let result = create_graphics(device, desc, &stage_infos, &fixed);
        drop(mods);
        match result {
            Ok(p) => Ok(GraphicsPipeline {
                raw: p[0],
                layout: layout.raw,
                push_stages: layout.push_stages,
                set_layouts: layout.sets,
                desc: desc.clone(),
                shared: ctx.shared.clone(),
            }),
            Err((_, e)) => {
                destroy_layout(device, &layout);
                Err(vk_err("vkCreateGraphicsPipelines")(e))
            }
        }
    }

    /// The description the pipeline was built from.
    pub fn desc(&self) -> &GraphicsPipelineDesc {
        &self.desc
    }

    /// The layout of descriptor set `index`, to allocate sets from.
    pub(crate) fn set_layout(&self, index: usize) -> Option<vk::DescriptorSetLayout> {
        self.set_layouts.get(index).copied()
    }
}

/// A patch list needs tessellation stages and `1..=maxTessellationPatchSize`
/// control points. Returns whether the pipeline has tessellation stages.
fn check_patch_list(ctx: &Context, desc: &GraphicsPipelineDesc) -> GpuResult<bool> {
    let has_tess = desc
        .stages
        .iter()
        .any(|s| s.stage == ShaderStage::TessControl);
    if let Topology::PatchList(n) = desc.topology {
        let max = ctx.info().max_tessellation_patch_size;
        if !has_tess || n == 0 || n > max {
            return Err(GpuError::Invalid(format!(
                "pipeline '{}': a patch list needs tessellation stages and 1..={max} control points (got {n})",
                desc.name
            )));
        }
    }
    Ok(has_tess)
}

/// What [`create_graphics`] takes besides the description and its stages:
/// the checked cache, sample count and tessellation, and the made layout.
struct FixedState {
    cache: vk::PipelineCache,
    samples: vk::SampleCountFlags,
    layout: vk::PipelineLayout,
    has_tess: bool,
}

/// The vertex attributes, each a 1- to 4-component f32 vector.
fn vertex_attributes(vertex: &VertexLayout) -> Vec<vk::VertexInputAttributeDescription> {
    vertex
        .attributes
        .iter()
        .map(|a| vk::VertexInputAttributeDescription {
            location: a.location,
            binding: a.binding,
            format: match a.components {
                1 => vk::Format::R32_SFLOAT,
                2 => vk::Format::R32G32_SFLOAT,
                3 => vk::Format::R32G32B32_SFLOAT,
                _ => vk::Format::R32G32B32A32_SFLOAT,
            },
            offset: a.offset,
        })
        .collect()
}

/// Polygon mode, culling, winding and depth bias of `desc`.
fn rasterization_state(
    desc: &GraphicsPipelineDesc,
) -> vk::PipelineRasterizationStateCreateInfo<'static> {
    let raster = vk::PipelineRasterizationStateCreateInfo::default()
        .polygon_mode(match desc.polygon_mode {
            PolygonMode::Fill => vk::PolygonMode::FILL,
            PolygonMode::Line => vk::PolygonMode::LINE,
        })
        .cull_mode(match desc.cull {
            CullMode::None => vk::CullModeFlags::NONE,
            CullMode::Back => vk::CullModeFlags::BACK,
            CullMode::Front => vk::CullModeFlags::FRONT,
        })
        .front_face(match desc.front_face {
            FrontFace::CounterClockwise => vk::FrontFace::COUNTER_CLOCKWISE,
            FrontFace::Clockwise => vk::FrontFace::CLOCKWISE,
        })
        .line_width(1.0);
    match desc.depth_bias {
        Some(b) => raster
            .depth_bias_enable(true)
            .depth_bias_constant_factor(b.constant())
            .depth_bias_slope_factor(b.slope()),
        None => raster,
    }
}

/// The depth test of `desc` (none without a [`DepthDesc`]).
fn depth_stencil_state(
    desc: &GraphicsPipelineDesc,
) -> vk::PipelineDepthStencilStateCreateInfo<'static> {
    let depth = desc.depth.unwrap_or(DepthDesc {
        test: false,
        write: false,
        compare: CompareOp::Always,
    });
    vk::PipelineDepthStencilStateCreateInfo::default()
        .depth_test_enable(depth.test)
        .depth_write_enable(depth.write)
        .depth_compare_op(match depth.compare {
            CompareOp::Less => vk::CompareOp::LESS,
            CompareOp::LessOrEqual => vk::CompareOp::LESS_OR_EQUAL,
            CompareOp::Equal => vk::CompareOp::EQUAL,
            CompareOp::Always => vk::CompareOp::ALWAYS,
        })
}

/// Creates the pipeline of `desc` from its shader stages: the fixed-function
/// state (vertex input, topology, rasterisation, depth, blending, dynamic
/// viewport and scissor, dynamic-rendering formats) built here.
fn create_graphics(
    device: &ash::Device,
    desc: &GraphicsPipelineDesc,
    stage_infos: &[vk::PipelineShaderStageCreateInfo],
    fixed: &FixedState,
) -> Result<Vec<vk::Pipeline>, (Vec<vk::Pipeline>, vk::Result)> {
    let bindings: Vec<vk::VertexInputBindingDescription> = std::iter::once(desc.vertex.stride)
        .chain(desc.vertex.more_bindings.iter().copied())
        .enumerate()
        .map(|(binding, stride)| vk::VertexInputBindingDescription {
            binding: binding as u32,
            stride,
            input_rate: vk::VertexInputRate::VERTEX,
        })
        .collect();
    let attributes = vertex_attributes(&desc.vertex);
    let mut vertex_input = vk::PipelineVertexInputStateCreateInfo::default();
    if desc.vertex.stride > 0 {
        vertex_input = vertex_input
            .vertex_binding_descriptions(&bindings)
            .vertex_attribute_descriptions(&attributes);
    }
    let (topology, patch_points) = match desc.topology {
        Topology::TriangleList => (vk::PrimitiveTopology::TRIANGLE_LIST, 0),
        Topology::PatchList(n) => (vk::PrimitiveTopology::PATCH_LIST, n),
    };
    let input_assembly = vk::PipelineInputAssemblyStateCreateInfo::default().topology(topology);
    let tessellation =
        vk::PipelineTessellationStateCreateInfo::default().patch_control_points(patch_points);
    let viewport = vk::PipelineViewportStateCreateInfo::default()
        .viewport_count(1)
        .scissor_count(1);
    let raster = rasterization_state(desc);
    let multisample =
        vk::PipelineMultisampleStateCreateInfo::default().rasterization_samples(fixed.samples);
    let depth_state = depth_stencil_state(desc);
    let blends: Vec<vk::PipelineColorBlendAttachmentState> = desc
        .color_formats
        .iter()
        .map(|(_, mode)| blend_state(*mode))
        .collect();
    let blend = vk::PipelineColorBlendStateCreateInfo::default().attachments(&blends);
    let dynamic_states = [vk::DynamicState::VIEWPORT, vk::DynamicState::SCISSOR];
    let dynamic = vk::PipelineDynamicStateCreateInfo::default().dynamic_states(&dynamic_states);
    let formats: Vec<vk::Format> = desc.color_formats.iter().map(|(f, _)| f.vk()).collect();
    let mut rendering = vk::PipelineRenderingCreateInfo::default()
        .color_attachment_formats(&formats)
        .depth_attachment_format(desc.depth_format.map_or(vk::Format::UNDEFINED, |f| f.vk()))
        .stencil_attachment_format(
            desc.depth_format
                .filter(|f| f.has_stencil())
                .map_or(vk::Format::UNDEFINED, |f| f.vk()),
        );
    let mut info = vk::GraphicsPipelineCreateInfo::default()
        .stages(stage_infos)
        .vertex_input_state(&vertex_input)
        .input_assembly_state(&input_assembly)
        .viewport_state(&viewport)
        .rasterization_state(&raster)
        .multisample_state(&multisample)
        .depth_stencil_state(&depth_state)
        .color_blend_state(&blend)
        .dynamic_state(&dynamic)
        .layout(fixed.layout);
    info = match desc.render_pass {
        Some((pass, subpass)) => info.render_pass(pass).subpass(subpass),
        None => info.push_next(&mut rendering),
    };
    if fixed.has_tess {
        info = info.tessellation_state(&tessellation);
    }
    // SAFETY: every handle in `info` is alive, and all it points to outlives
    // the call.
    unsafe { device.create_graphics_pipelines(fixed.cache, &[info], None) }
}

fn blend_state(mode: BlendMode) -> vk::PipelineColorBlendAttachmentState {
    let base = vk::PipelineColorBlendAttachmentState::default()
        .color_write_mask(vk::ColorComponentFlags::RGBA);
    let (src, dst, op) = match mode {
        BlendMode::Replace => return base,
        BlendMode::Add => (vk::BlendFactor::ONE, vk::BlendFactor::ONE, vk::BlendOp::ADD),
        BlendMode::Subtract => (
            vk::BlendFactor::ONE,
            vk::BlendFactor::ONE,
            vk::BlendOp::REVERSE_SUBTRACT,
        ),
        BlendMode::Modulate2x => (
            vk::BlendFactor::DST_COLOR,
            vk::BlendFactor::SRC_COLOR,
            vk::BlendOp::ADD,
        ),
        BlendMode::Modulate => (
            vk::BlendFactor::DST_COLOR,
            vk::BlendFactor::ZERO,
            vk::BlendOp::ADD,
        ),
        BlendMode::Max => (vk::BlendFactor::ONE, vk::BlendFactor::ONE, vk::BlendOp::MAX),
    };
    base.blend_enable(true)
        .src_color_blend_factor(src)
        .dst_color_blend_factor(dst)
        .color_blend_op(op)
        .src_alpha_blend_factor(vk::BlendFactor::ZERO)
        .dst_alpha_blend_factor(vk::BlendFactor::ONE)
        .alpha_blend_op(vk::BlendOp::ADD)
}

/// Destroys a pipeline and the layout objects it owns (both kinds share this).
fn destroy_pipeline(
    device: &ash::Device,
    pipeline: vk::Pipeline,
    layout: vk::PipelineLayout,
    sets: Vec<vk::DescriptorSetLayout>,
) {
    // SAFETY: submits are synchronous, so the GPU no longer uses the pipeline.
    unsafe { device.destroy_pipeline(pipeline, None) };
    destroy_layout(
        device,
        &Layout {
            raw: layout,
            sets,
            push_stages: vk::ShaderStageFlags::empty(),
        },
    );
}

impl Drop for GraphicsPipeline {
    fn drop(&mut self) {
        let sets = std::mem::take(&mut self.set_layouts);
        destroy_pipeline(&self.shared.device, self.raw, self.layout, sets);
    }
}

/// A built compute pipeline, owning its layout and set layouts; destroyed on drop.
pub struct ComputePipeline {
    pub(crate) raw: vk::Pipeline,
    pub(crate) layout: vk::PipelineLayout,
    set_layouts: Vec<vk::DescriptorSetLayout>,
    shared: Arc<DeviceShared>,
}

impl ComputePipeline {
    /// Builds the pipeline described by `desc`; errors on a bad push-constant size or a failing
    /// Vulkan call.
    pub fn new(ctx: &Context, desc: &ComputePipelineDesc) -> GpuResult<ComputePipeline> {
        let device = ctx.device();
        let layout = create_layout(
            ctx,
            &desc.name,
            (&desc.set_layouts, None),
            &desc.push_constants,
        )?;
        let mods = match modules(device, &[&desc.stage]) {
            Ok(m) => m,
            Err(e) => {
                destroy_layout(device, &layout);
                return Err(e);
            }
        };
        let spec = spec_data(&desc.stage);
        let spec_info = vk::SpecializationInfo::default()
            .map_entries(&spec.entries)
            .data(&spec.data);
        let stage = vk::PipelineShaderStageCreateInfo::default()
            .stage(vk::ShaderStageFlags::COMPUTE)
            .module(mods.raw[0])
            .name(c"main")
            .specialization_info(&spec_info);
        let info = vk::ComputePipelineCreateInfo::default()
            .stage(stage)
            .layout(layout.raw);
        let result =
            unsafe { device.create_compute_pipelines(vk::PipelineCache::null(), &[info], None) };
        drop(mods);
        match result {
            Ok(p) => Ok(ComputePipeline {
                raw: p[0],
                layout: layout.raw,
                set_layouts: layout.sets,
                shared: ctx.shared.clone(),
            }),
            Err((_, e)) => {
                destroy_layout(device, &layout);
                Err(vk_err("vkCreateComputePipelines")(e))
            }
        }
    }

    pub(crate) fn set_layout(&self, index: usize) -> Option<vk::DescriptorSetLayout> {
        self.set_layouts.get(index).copied()
    }
}

impl Drop for ComputePipeline {
    fn drop(&mut self) {
        let sets = std::mem::take(&mut self.set_layouts);
        destroy_pipeline(&self.shared.device, self.raw, self.layout, sets);
    }
}

/// A descriptor pool sized for `max_sets` sets of up to 16 bindings each.
pub struct DescriptorPool {
    raw: vk::DescriptorPool,
    shared: Arc<DeviceShared>,
}

/// A set allocated from a [`DescriptorPool`]; freed with the pool.
pub struct DescriptorSet {
    pub(crate) raw: vk::DescriptorSet,
}

/// What to write into one binding of a set.
pub enum DescriptorWrite<'a> {
    /// A uniform buffer at this binding number (the whole buffer).
    Uniform(u32, &'a Buffer),
    /// A storage buffer at this binding number (the whole buffer).
    Storage(u32, &'a Buffer),
    /// Image in `ShaderRead` layout.
    Sampled(u32, &'a Image, &'a Sampler),
    /// A view of an image someone else owns (a host engine's), in
    /// `SHADER_READ_ONLY_OPTIMAL` layout.
    SampledView(u32, vk::ImageView, &'a Sampler),
    /// Image in `General` layout.
    StorageImage(u32, &'a Image),
}

impl DescriptorPool {
    /// A pool for `max_sets` sets (at least 1), with 16 descriptors of each [`BindingKind`] per
    /// set.
    pub fn new(ctx: &Context, max_sets: u32) -> GpuResult<DescriptorPool> {
        let n = max_sets.max(1) * 16;
        let sizes = [
            vk::DescriptorPoolSize {
                ty: vk::DescriptorType::UNIFORM_BUFFER,
                descriptor_count: n,
            },
            vk::DescriptorPoolSize {
                ty: vk::DescriptorType::STORAGE_BUFFER,
                descriptor_count: n,
            },
            vk::DescriptorPoolSize {
                ty: vk::DescriptorType::COMBINED_IMAGE_SAMPLER,
                descriptor_count: n,
            },
            vk::DescriptorPoolSize {
                ty: vk::DescriptorType::STORAGE_IMAGE,
                descriptor_count: n,
            },
        ];
        let info = vk::DescriptorPoolCreateInfo::default()
            .max_sets(max_sets.max(1))
            .pool_sizes(&sizes);
        let raw = unsafe { ctx.device().create_descriptor_pool(&info, None) }
            .map_err(vk_err("vkCreateDescriptorPool"))?;
        Ok(DescriptorPool {
            raw,
            shared: ctx.shared.clone(),
        })
    }

    fn allocate_raw(
        &self,
        layout: vk::DescriptorSetLayout,
        writes: &[DescriptorWrite<'_>],
    ) -> GpuResult<DescriptorSet> {
        let layouts = [layout];
        let info = vk::DescriptorSetAllocateInfo::default()
            .descriptor_pool(self.raw)
            .set_layouts(&layouts);
        let device = &self.shared.device;
        let raw = unsafe { device.allocate_descriptor_sets(&info) }
            .map_err(vk_err("vkAllocateDescriptorSets"))?[0];
        let buffer_infos: Vec<[vk::DescriptorBufferInfo; 1]> = writes
            .iter()
            .map(|w| match w {
                DescriptorWrite::Uniform(_, b) | DescriptorWrite::Storage(_, b) => {
                    [vk::DescriptorBufferInfo {
                        buffer: b.raw,
                        offset: 0,
                        range: vk::WHOLE_SIZE,
                    }]
                }
                _ => [vk::DescriptorBufferInfo::default()],
            })
            .collect();
        let image_infos: Vec<[vk::DescriptorImageInfo; 1]> = writes
            .iter()
            .map(|w| match w {
                DescriptorWrite::Sampled(_, img, s) => [vk::DescriptorImageInfo {
                    sampler: s.raw,
                    image_view: img.view,
                    image_layout: vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL,
                }],
                DescriptorWrite::SampledView(_, view, s) => [vk::DescriptorImageInfo {
                    sampler: s.raw,
                    image_view: *view,
                    image_layout: vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL,
                }],
                DescriptorWrite::StorageImage(_, img) => [vk::DescriptorImageInfo {
                    sampler: vk::Sampler::null(),
                    image_view: img.view,
                    image_layout: vk::ImageLayout::GENERAL,
                }],
                _ => [vk::DescriptorImageInfo::default()],
            })
            .collect();
        let vk_writes: Vec<vk::WriteDescriptorSet> = writes
            .iter()
            .enumerate()
            .map(|(i, w)| {
                let base = vk::WriteDescriptorSet::default().dst_set(raw);
                match w {
                    DescriptorWrite::Uniform(b, _) => base
                        .dst_binding(*b)
                        .descriptor_type(vk::DescriptorType::UNIFORM_BUFFER)
                        .buffer_info(&buffer_infos[i]),
                    DescriptorWrite::Storage(b, _) => base
                        .dst_binding(*b)
                        .descriptor_type(vk::DescriptorType::STORAGE_BUFFER)
                        .buffer_info(&buffer_infos[i]),
                    DescriptorWrite::Sampled(b, _, _) | DescriptorWrite::SampledView(b, _, _) => {
                        base.dst_binding(*b)
                            .descriptor_type(vk::DescriptorType::COMBINED_IMAGE_SAMPLER)
                            .image_info(&image_infos[i])
                    }
                    DescriptorWrite::StorageImage(b, _) => base
                        .dst_binding(*b)
                        .descriptor_type(vk::DescriptorType::STORAGE_IMAGE)
                        .image_info(&image_infos[i]),
                }
            })
            .collect();
        unsafe { device.update_descriptor_sets(&vk_writes, &[]) };
        Ok(DescriptorSet { raw })
    }

    /// Allocates and fills set `index` of a graphics pipeline's layout.
    pub fn allocate_for_graphics(
        &self,
        pipeline: &GraphicsPipeline,
        index: usize,
        writes: &[DescriptorWrite<'_>],
    ) -> GpuResult<DescriptorSet> {
        let layout = pipeline.set_layout(index).ok_or_else(|| {
            GpuError::Invalid(format!(
                "pipeline '{}' has no set {index}",
                pipeline.desc.name
            ))
        })?;
        self.allocate_raw(layout, writes)
    }

    /// Allocates and fills set `index` of a compute pipeline's layout.
    pub fn allocate_for_compute(
        &self,
        pipeline: &ComputePipeline,
        index: usize,
        writes: &[DescriptorWrite<'_>],
    ) -> GpuResult<DescriptorSet> {
        let layout = pipeline
            .set_layout(index)
            .ok_or_else(|| GpuError::Invalid(format!("compute pipeline has no set {index}")))?;
        self.allocate_raw(layout, writes)
    }
}

impl Drop for DescriptorPool {
    fn drop(&mut self) {
        unsafe { self.shared.device.destroy_descriptor_pool(self.raw, None) };
    }
}
