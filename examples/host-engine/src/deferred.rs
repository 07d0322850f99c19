//! `--deferred`: the engine as a deferred renderer. asperity writes its
//! relief into the engine's own G-buffer through a shading hook
//! ([`GBUFFER_HOOK`]: linear albedo into `R16G16B16A16_SFLOAT`, the view-space normal
//! octahedral into `R16G16_SNORM`, the material's specular, exponent and
//! ambient into `R16G16B16A16_SFLOAT`, and depth with the pixel depth offset
//! into `D32_SFLOAT`); the engine then lights the G-buffer in its own
//! full-screen pass ([`LIGHTING_FRAG`]: the position from the depth and the
//! inverse projection, asperity's BRDF from `common/lighting.glsl` with the
//! scene's lights in view space). The result is compared with the forward
//! path (asperity's own shading into the engine's target).
//!
//! Shared by the example's `main.rs` and asperity's `tests/host_shading.rs`.

use asperity::prelude::*;
use gpu_allocator::MemoryLocation;
use gpu_allocator::vulkan::{Allocation, AllocationCreateDesc, AllocationScheme};

use crate::engine::{DEPTH_FORMAT, Engine, Error, clear_store_pass};

/// The G-buffer's colour formats: attachment 0 (albedo), then the
/// `HostTarget::color_attachments` (normal, material).
pub const GBUFFER_FORMATS: [vk::Format; 3] = [
    vk::Format::R16G16B16A16_SFLOAT,
    vk::Format::R16G16_SNORM,
    vk::Format::R16G16B16A16_SFLOAT,
];

/// The checks' attachments (RGBA32F, w = 1 where covered): the landed
/// point's view-space position (the fourth attachment of
/// [`GBUFFER_FORMATS_WITH_CHECKS`]) and the shading normal unencoded, view
/// space (the fifth).
pub const CHECK_FORMAT: vk::Format = vk::Format::R32G32B32A32_SFLOAT;

/// [`GBUFFER_FORMATS`] and the position and float-normal attachments (tests).
pub const GBUFFER_FORMATS_WITH_CHECKS: [vk::Format; 5] = [
    GBUFFER_FORMATS[0],
    GBUFFER_FORMATS[1],
    GBUFFER_FORMATS[2],
    CHECK_FORMAT,
    CHECK_FORMAT,
];

/// The shading hook that writes the engine's G-buffer (and, with
/// `GBUFFER_CHECKS` defined at its top, the landed position and the
/// unencoded normal).
pub const GBUFFER_HOOK: &str = "\
layout(location = 0) out vec4 g_albedo;
layout(location = 1) out vec2 g_normal;
layout(location = 2) out vec4 g_material;
#ifdef GBUFFER_CHECKS
layout(location = 3) out vec4 g_position;
layout(location = 4) out vec4 g_normal_f32;
#endif

// Octahedral encoding of a unit vector (Cigolle et al. 2014).
vec2 oct_encode(vec3 n) {
    vec3 a = n / (abs(n.x) + abs(n.y) + abs(n.z));
    vec2 s = vec2(a.x >= 0.0 ? 1.0 : -1.0, a.y >= 0.0 ? 1.0 : -1.0);
    return a.z >= 0.0 ? a.xy : (1.0 - abs(a.yx)) * s;
}

void asp_host_shade(AspSurface s) {
    g_albedo = vec4(s.albedo, 1.0);
    g_normal = oct_encode(s.normal_view);
    g_material = vec4(material.brdf.albedo_ks.a, material.brdf.exponent_ambient_pad.xy, 1.0);
#ifdef GBUFFER_CHECKS
    g_position = vec4(s.position_view, 1.0);
    g_normal_f32 = vec4(s.normal_view, 1.0);
#endif
}
";

const LIGHTING_VERT: &str = "\
#version 450
void main() {
    vec2 p = vec2((gl_VertexIndex << 1) & 2, gl_VertexIndex & 2);
    gl_Position = vec4(p * 2.0 - 1.0, 0.0, 1.0);
}
";

/// The engine's lighting pass: asperity's BRDF on the G-buffer.
const LIGHTING_FRAG: &str = "\
#version 450
#include <common/lighting.glsl>

layout(set = 0, binding = 0) uniform sampler2D g_albedo;
layout(set = 0, binding = 1) uniform sampler2D g_normal;
layout(set = 0, binding = 2) uniform sampler2D g_material;
layout(set = 0, binding = 3) uniform sampler2D g_depth;
layout(std140, set = 0, binding = 4) uniform Frame {
    mat4 inv_proj;
    vec4 background;
    AspLightSet lights;
} f;
layout(location = 0) out vec4 o_color;

vec3 oct_decode(vec2 e) {
    vec3 n = vec3(e, 1.0 - abs(e.x) - abs(e.y));
    if (n.z < 0.0) {
        vec2 s = vec2(n.x >= 0.0 ? 1.0 : -1.0, n.y >= 0.0 ? 1.0 : -1.0);
        n.xy = (1.0 - abs(n.yx)) * s;
    }
    return normalize(n);
}

void main() {
    ivec2 px = ivec2(gl_FragCoord.xy);
    vec4 mat = texelFetch(g_material, px, 0);
    if (mat.w == 0.0) {
        o_color = vec4(f.background.rgb, 1.0);
        return;
    }
    vec2 ndc = (vec2(px) + 0.5) / vec2(textureSize(g_depth, 0)) * 2.0 - 1.0;
    vec4 q = f.inv_proj * vec4(ndc, texelFetch(g_depth, px, 0).r, 1.0);
    vec3 p = q.xyz / q.w;
    AspMaterial m;
    m.albedo_ks = vec4(texelFetch(g_albedo, px, 0).rgb, mat.x);
    m.exponent_ambient_pad = vec4(mat.y, mat.z, 0.0, 0.0);
    vec3 n = oct_decode(texelFetch(g_normal, px, 0).xy);
    o_color = vec4(asp_shade(m, f.lights, p, n, -p), 1.0);
}
";

/// The engine's clear colour (engine.rs clears to it too).
const BACKGROUND: [f32; 4] = [0.02, 0.02, 0.025, 1.0];

/// What one deferred frame produced: the lit image (RGBA8, sRGB) and the
/// G-buffer's attachments read back (raw texels, attachment order), the
/// depth last.
pub struct DeferredFrame {
    pub lit: Vec<u8>,
    pub gbuffer: Vec<Vec<u8>>,
}

struct Image {
    image: vk::Image,
    view: vk::ImageView,
    allocation: Option<Allocation>,
}

/// Every Vulkan object the deferred frame creates, destroyed on drop after
/// the device is idle (also on an early error).
struct Objects {
    device: ash::Device,
    allocator: std::sync::Arc<std::sync::Mutex<gpu_allocator::vulkan::Allocator>>,
    images: Vec<Image>,
    buffers: Vec<(vk::Buffer, Option<Allocation>)>,
    sampler: vk::Sampler,
    set_layout: vk::DescriptorSetLayout,
    pool: vk::DescriptorPool,
    layout: vk::PipelineLayout,
    pipeline: vk::Pipeline,
    framebuffer: vk::Framebuffer,
    command_pool: vk::CommandPool,
    fence: vk::Fence,
}

impl Drop for Objects {
    fn drop(&mut self) {
        let d = &self.device;
        // SAFETY: the device is idle before anything is destroyed; each
        // object was created on it and is destroyed once.
        unsafe {
            let _ = d.device_wait_idle();
            d.destroy_fence(self.fence, None);
            d.destroy_command_pool(self.command_pool, None);
            d.destroy_framebuffer(self.framebuffer, None);
            d.destroy_pipeline(self.pipeline, None);
            d.destroy_pipeline_layout(self.layout, None);
            d.destroy_descriptor_pool(self.pool, None);
            d.destroy_descriptor_set_layout(self.set_layout, None);
            d.destroy_sampler(self.sampler, None);
            let mut allocator = self.allocator.lock().ok();
            for (b, a) in self.buffers.drain(..) {
                d.destroy_buffer(b, None);
                if let (Some(al), Some(a)) = (allocator.as_mut(), a) {
                    let _ = al.free(a);
                }
            }
            for i in self.images.drain(..) {
                d.destroy_image_view(i.view, None);
                d.destroy_image(i.image, None);
                if let (Some(al), Some(a)) = (allocator.as_mut(), i.allocation) {
                    let _ = al.free(a);
                }
            }
        }
    }
}

impl Objects {
    /// No objects yet, on the engine's device and allocator.
    fn new(engine: &Engine) -> Result<Objects, Error> {
        let external = engine.external();
        Ok(Objects {
            device: external.device.clone(),
            allocator: external
                .allocator
                .clone()
                .ok_or("the engine has an allocator")?,
            images: Vec::new(),
            buffers: Vec::new(),
            sampler: vk::Sampler::null(),
            set_layout: vk::DescriptorSetLayout::null(),
            pool: vk::DescriptorPool::null(),
            layout: vk::PipelineLayout::null(),
            pipeline: vk::Pipeline::null(),
            framebuffer: vk::Framebuffer::null(),
            command_pool: vk::CommandPool::null(),
            fence: vk::Fence::null(),
        })
    }

    /// Records `record` into a one-time command buffer of this frame's
    /// pool, submits it on the engine's queue and waits.
    fn submit(
        &mut self,
        engine: &Engine,
        record: impl FnOnce(&Objects, vk::CommandBuffer) -> Result<(), Error>,
    ) -> Result<(), Error> {
        let external = engine.external();
        let d = self.device.clone();
        // SAFETY: objects of the engine's device, used by one submission
        // that this function waits for.
        unsafe {
            self.command_pool = d.create_command_pool(
                &vk::CommandPoolCreateInfo::default()
                    .queue_family_index(external.queue_family_index),
                None,
            )?;
            let cmd = d.allocate_command_buffers(
                &vk::CommandBufferAllocateInfo::default()
                    .command_pool(self.command_pool)
                    .level(vk::CommandBufferLevel::PRIMARY)
                    .command_buffer_count(1),
            )?[0];
            self.fence = d.create_fence(&vk::FenceCreateInfo::default(), None)?;
            d.begin_command_buffer(
                cmd,
                &vk::CommandBufferBeginInfo::default()
                    .flags(vk::CommandBufferUsageFlags::ONE_TIME_SUBMIT),
            )?;
            record(self, cmd)?;
            d.end_command_buffer(cmd)?;
            let cmds = [cmd];
            d.queue_submit(
                external.queue,
                &[vk::SubmitInfo::default().command_buffers(&cmds)],
                self.fence,
            )?;
            d.wait_for_fences(&[self.fence], true, u64::MAX)?;
        }
        Ok(())
    }

    /// A framebuffer of `render_pass` over `attachments` (image indices),
    /// destroyed with the frame.
    fn framebuffer(
        &mut self,
        render_pass: vk::RenderPass,
        attachments: &[usize],
        (width, height): (u32, u32),
    ) -> Result<vk::Framebuffer, Error> {
        let views: Vec<vk::ImageView> = attachments.iter().map(|i| self.images[*i].view).collect();
        // SAFETY: plain object creation on the engine's device; the views
        // live as long as the framebuffer (both this frame's).
        self.framebuffer = unsafe {
            self.device.create_framebuffer(
                &vk::FramebufferCreateInfo::default()
                    .render_pass(render_pass)
                    .attachments(&views)
                    .width(width)
                    .height(height)
                    .layers(1),
                None,
            )?
        };
        Ok(self.framebuffer)
    }

    fn allocate(
        &self,
        name: &str,
        requirements: vk::MemoryRequirements,
        location: MemoryLocation,
        linear: bool,
    ) -> Result<Allocation, Error> {
        Ok(self
            .allocator
            .lock()
            .map_err(|_| "allocator poisoned")?
            .allocate(&AllocationCreateDesc {
                name,
                requirements,
                location,
                linear,
                allocation_scheme: AllocationScheme::GpuAllocatorManaged,
            })?)
    }

    /// A `width x height` image of `format`, kept in `self.images`; its index.
    fn image(&mut self, format: vk::Format, (width, height): (u32, u32)) -> Result<usize, Error> {
        let depth = format == DEPTH_FORMAT;
        let (usage, aspect) = if depth {
            (
                vk::ImageUsageFlags::DEPTH_STENCIL_ATTACHMENT,
                vk::ImageAspectFlags::DEPTH,
            )
        } else {
            (
                vk::ImageUsageFlags::COLOR_ATTACHMENT,
                vk::ImageAspectFlags::COLOR,
            )
        };
        let d = self.device.clone();
        // SAFETY: plain object creation on the engine's device.
        unsafe {
            let image = d.create_image(
                &vk::ImageCreateInfo::default()
                    .image_type(vk::ImageType::TYPE_2D)
                    .format(format)
                    .extent(vk::Extent3D {
                        width,
                        height,
                        depth: 1,
                    })
                    .mip_levels(1)
                    .array_layers(1)
                    .samples(vk::SampleCountFlags::TYPE_1)
                    .tiling(vk::ImageTiling::OPTIMAL)
                    .usage(
                        usage | vk::ImageUsageFlags::SAMPLED | vk::ImageUsageFlags::TRANSFER_SRC,
                    ),
                None,
            )?;
            self.images.push(Image {
                image,
                view: vk::ImageView::null(),
                allocation: None,
            });
            let allocation = self.allocate(
                "deferred target",
                d.get_image_memory_requirements(image),
                MemoryLocation::GpuOnly,
                false,
            )?;
            d.bind_image_memory(image, allocation.memory(), allocation.offset())?;
            let view = d.create_image_view(
                &vk::ImageViewCreateInfo::default()
                    .image(image)
                    .view_type(vk::ImageViewType::TYPE_2D)
                    .format(format)
                    .subresource_range(range(aspect)),
                None,
            )?;
            let last = self.images.len() - 1;
            self.images[last].view = view;
            self.images[last].allocation = Some(allocation);
            Ok(last)
        }
    }

    /// A host-visible buffer of `size` bytes with `usage`; its index.
    fn buffer(&mut self, size: u64, usage: vk::BufferUsageFlags) -> Result<usize, Error> {
        let d = self.device.clone();
        // SAFETY: plain object creation on the engine's device.
        unsafe {
            let buffer = d.create_buffer(
                &vk::BufferCreateInfo::default().size(size).usage(usage),
                None,
            )?;
            self.buffers.push((buffer, None));
            let allocation = self.allocate(
                "deferred buffer",
                d.get_buffer_memory_requirements(buffer),
                MemoryLocation::CpuToGpu,
                true,
            )?;
            d.bind_buffer_memory(buffer, allocation.memory(), allocation.offset())?;
            let last = self.buffers.len() - 1;
            self.buffers[last].1 = Some(allocation);
            Ok(last)
        }
    }

    fn mapped(&mut self, buffer: usize) -> Result<&mut [u8], Error> {
        Ok(self.buffers[buffer]
            .1
            .as_mut()
            .and_then(|a| a.mapped_slice_mut())
            .ok_or("buffer not mapped")?)
    }
}

fn range(aspect: vk::ImageAspectFlags) -> vk::ImageSubresourceRange {
    vk::ImageSubresourceRange {
        aspect_mask: aspect,
        base_mip_level: 0,
        level_count: 1,
        base_array_layer: 0,
        layer_count: 1,
    }
}

fn barrier(
    image: vk::Image,
    aspect: vk::ImageAspectFlags,
    (src_stage, src_access, old): (vk::PipelineStageFlags2, vk::AccessFlags2, vk::ImageLayout),
    (dst_stage, dst_access, new): (vk::PipelineStageFlags2, vk::AccessFlags2, vk::ImageLayout),
) -> vk::ImageMemoryBarrier2<'static> {
    vk::ImageMemoryBarrier2::default()
        .src_stage_mask(src_stage)
        .src_access_mask(src_access)
        .dst_stage_mask(dst_stage)
        .dst_access_mask(dst_access)
        .old_layout(old)
        .new_layout(new)
        .image(image)
        .subresource_range(range(aspect))
}

/// Bytes per texel of the formats this module reads back.
fn texel_bytes(format: vk::Format) -> u64 {
    match format {
        vk::Format::R16G16B16A16_SFLOAT => 8,
        vk::Format::R32G32B32A32_SFLOAT => 16,
        _ => 4,
    }
}

/// The host target of the G-buffer pass: attachment 0 and the rest of
/// `formats`, D32 depth, one frame in flight.
pub fn gbuffer_target(formats: &[vk::Format]) -> HostTarget {
    HostTarget::new(formats[0], DEPTH_FORMAT)
        .frames_in_flight(1)
        .color_attachments(&formats[1..])
}

/// The G-buffer hook, with the checks' attachments when `formats` has
/// them.
pub fn gbuffer_hook(formats: &[vk::Format]) -> HostHook {
    let text = if formats.len() > 3 {
        format!("#define GBUFFER_CHECKS\n{GBUFFER_HOOK}")
    } else {
        GBUFFER_HOOK.to_string()
    };
    HostHook::new("host-engine/gbuffer.glsl", text)
}

/// A `VkRenderPass` for the G-buffer pass (or, with no colour formats, a
/// depth-only pass: a depth prepass or a shadow map): one subpass with a
/// colour attachment per format and a D32 depth attachment, each cleared
/// and stored and kept in its attachment layout (the frame's barriers move
/// them there first). A scene is prepared against it
/// (`HostTarget::render_pass`, `HostDepthTarget::render_pass`) and dropped
/// before it.
pub struct GBufferRenderPass {
    device: ash::Device,
    pub render_pass: vk::RenderPass,
}

impl GBufferRenderPass {
    pub fn new(engine: &Engine, formats: &[vk::Format]) -> Result<GBufferRenderPass, Error> {
        let device = engine.external().device;
        // SAFETY: plain object creation on the engine's device.
        let render_pass = unsafe { clear_store_pass(&device, formats)? };
        Ok(GBufferRenderPass {
            device,
            render_pass,
        })
    }
}

impl Drop for GBufferRenderPass {
    fn drop(&mut self) {
        // SAFETY: every frame that used it completed (each waits for its
        // submission) and the scenes prepared against it are dropped first.
        unsafe { self.device.destroy_render_pass(self.render_pass, None) };
    }
}

/// Where a pass records: dynamic rendering, or `pass`'s subpass 0.
fn host_pass(pass: Option<&GBufferRenderPass>) -> HostPass {
    match pass {
        Some(p) => HostPass::RenderPass {
            render_pass: p.render_pass,
            subpass: 0,
        },
        None => HostPass::Dynamic,
    }
}

/// The inputs of frame `frame`'s record over the whole `size` with `matrices`.
fn inputs(matrices: (Mat4, Mat4), size: (u32, u32), frame: u64, pass: HostPass) -> FrameInputs {
    FrameInputs::full(matrices, (size.0 as f32, size.1 as f32), frame, pass)
}

/// One deferred frame of `scene_gpu` (prepared with [`gbuffer_target`] and
/// [`gbuffer_hook`] for `formats`, and `render_pass` where it has one) from
/// `camera`, lit with `lights`; the G-buffer pass is dynamic rendering, or
/// `render_pass` begun with `vkCmdBeginRenderPass`.
pub fn frame(
    engine: &Engine,
    shaders: &ShaderCompiler,
    scene_gpu: &HostScene,
    (view, projection): (Mat4, Mat4),
    lights: &[LightDesc],
    formats: &[vk::Format],
    render_pass: Option<&GBufferRenderPass>,
) -> Result<DeferredFrame, Error> {
    let size = (engine.desc.width, engine.desc.height);
    let mut o = Objects::new(engine)?;
    let mut gbuffer = Vec::new();
    for f in formats {
        gbuffer.push(o.image(*f, size)?);
    }
    let depth = o.image(DEPTH_FORMAT, size)?;
    let lit = o.image(vk::Format::R8G8B8A8_SRGB, size)?;
    // The lighting pass's block: inverse projection, background, lights.
    let frame_ubo = o.buffer(64 + 16 + 144, vk::BufferUsageFlags::UNIFORM_BUFFER)?;
    {
        let camera_lights = view_space_lights(lights, view)?;
        let mut bytes: Vec<u8> = projection
            .inverse()
            .to_cols_array()
            .iter()
            .chain(&BACKGROUND)
            .flat_map(|f| f.to_le_bytes())
            .collect();
        bytes.extend_from_slice(&camera_lights);
        o.mapped(frame_ubo)?[..bytes.len()].copy_from_slice(&bytes);
    }
    let mut readbacks = Vec::new();
    for (i, f) in formats
        .iter()
        .chain([&DEPTH_FORMAT, &vk::Format::R8G8B8A8_SRGB])
        .enumerate()
    {
        let bytes = u64::from(size.0) * u64::from(size.1) * texel_bytes(*f);
        readbacks.push((i, o.buffer(bytes, vk::BufferUsageFlags::TRANSFER_DST)?));
    }
    let pass = match render_pass {
        Some(p) => {
            let attachments: Vec<usize> = gbuffer.iter().copied().chain([depth]).collect();
            Some((
                p.render_pass,
                o.framebuffer(p.render_pass, &attachments, size)?,
            ))
        }
        None => None,
    };
    // SAFETY: objects of the engine's device, used by one submission that
    // `submit` waits for; `scene_gpu` belongs to the same device.
    unsafe {
        lighting_pipeline(&mut o, shaders)?;
        let set = lighting_set(&mut o, &gbuffer, depth, frame_ubo)?;
        o.submit(engine, |o, cmd| {
            record_gbuffer_pass(o, cmd, (&gbuffer, depth), size, pass, |cmd| {
                scene_gpu.record(
                    cmd,
                    &inputs((view, projection), size, 0, host_pass(render_pass)),
                )
            })?;
            record_lighting_pass(o, cmd, set, (&gbuffer, depth, lit), size);
            record_readbacks(o, cmd, (&gbuffer, depth, lit), &readbacks, size);
            Ok(())
        })?;
    }
    let mut out: Vec<Vec<u8>> = Vec::new();
    for (_, b) in &readbacks {
        out.push(o.mapped(*b)?.to_vec());
    }
    let lit_bytes = out.pop().ok_or("readback")?;
    Ok(DeferredFrame {
        lit: lit_bytes,
        gbuffer: out,
    })
}

/// The scene's lights in the engine's view space, as asperity's
/// `AspLightSet` (std140, 144 bytes).
fn view_space_lights(lights: &[LightDesc], view: Mat4) -> Result<Vec<u8>, Error> {
    let view = view.as_dmat4();
    let lights = asperity::render::uniforms::view_lights_with(
        lights,
        |p| view.transform_point3(p),
        |d| view.transform_vector3(d).normalize(),
    );
    Ok(asperity::lighting::LightSet::new(&lights)?
        .std140_bytes()
        .to_vec())
}

unsafe fn lighting_pipeline(o: &mut Objects, shaders: &ShaderCompiler) -> Result<(), Error> {
    let d = o.device.clone();
    let vert = shaders.compile_source("deferred-lighting.vert", LIGHTING_VERT)?;
    let frag = shaders.compile_source("deferred-lighting.frag", LIGHTING_FRAG)?;
    // SAFETY: plain object creation on the engine's device.
    unsafe {
        o.sampler = d.create_sampler(
            &vk::SamplerCreateInfo::default()
                .mag_filter(vk::Filter::NEAREST)
                .min_filter(vk::Filter::NEAREST),
            None,
        )?;
        let mut bindings: Vec<vk::DescriptorSetLayoutBinding> = (0..4)
            .map(|b| {
                vk::DescriptorSetLayoutBinding::default()
                    .binding(b)
                    .descriptor_type(vk::DescriptorType::COMBINED_IMAGE_SAMPLER)
                    .descriptor_count(1)
                    .stage_flags(vk::ShaderStageFlags::FRAGMENT)
            })
            .collect();
        bindings.push(
            vk::DescriptorSetLayoutBinding::default()
                .binding(4)
                .descriptor_type(vk::DescriptorType::UNIFORM_BUFFER)
                .descriptor_count(1)
                .stage_flags(vk::ShaderStageFlags::FRAGMENT),
        );
        o.set_layout = d.create_descriptor_set_layout(
            &vk::DescriptorSetLayoutCreateInfo::default().bindings(&bindings),
            None,
        )?;
        let set_layouts = [o.set_layout];
        o.layout = d.create_pipeline_layout(
            &vk::PipelineLayoutCreateInfo::default().set_layouts(&set_layouts),
            None,
        )?;
        let module = |code: &[u32]| {
            d.create_shader_module(&vk::ShaderModuleCreateInfo::default().code(code), None)
        };
        let (vm, fm) = (module(&vert.spirv)?, module(&frag.spirv)?);
        let stages = [
            vk::PipelineShaderStageCreateInfo::default()
                .stage(vk::ShaderStageFlags::VERTEX)
                .module(vm)
                .name(c"main"),
            vk::PipelineShaderStageCreateInfo::default()
                .stage(vk::ShaderStageFlags::FRAGMENT)
                .module(fm)
                .name(c"main"),
        ];
        let vertex = vk::PipelineVertexInputStateCreateInfo::default();
        let assembly = vk::PipelineInputAssemblyStateCreateInfo::default()
            .topology(vk::PrimitiveTopology::TRIANGLE_LIST);
        let viewport = vk::PipelineViewportStateCreateInfo::default()
            .viewport_count(1)
            .scissor_count(1);
        let raster = vk::PipelineRasterizationStateCreateInfo::default()
            .polygon_mode(vk::PolygonMode::FILL)
            .cull_mode(vk::CullModeFlags::NONE)
            .line_width(1.0);
        let multisample = vk::PipelineMultisampleStateCreateInfo::default()
            .rasterization_samples(vk::SampleCountFlags::TYPE_1);
        let blend_attachments = [vk::PipelineColorBlendAttachmentState::default()
            .color_write_mask(vk::ColorComponentFlags::RGBA)];
        let blend =
            vk::PipelineColorBlendStateCreateInfo::default().attachments(&blend_attachments);
        let dynamic_states = [vk::DynamicState::VIEWPORT, vk::DynamicState::SCISSOR];
        let dynamic = vk::PipelineDynamicStateCreateInfo::default().dynamic_states(&dynamic_states);
        let formats = [vk::Format::R8G8B8A8_SRGB];
        let mut rendering =
            vk::PipelineRenderingCreateInfo::default().color_attachment_formats(&formats);
        let info = vk::GraphicsPipelineCreateInfo::default()
            .stages(&stages)
            .vertex_input_state(&vertex)
            .input_assembly_state(&assembly)
            .viewport_state(&viewport)
            .rasterization_state(&raster)
            .multisample_state(&multisample)
            .color_blend_state(&blend)
            .dynamic_state(&dynamic)
            .layout(o.layout)
            .push_next(&mut rendering);
        let created = d.create_graphics_pipelines(vk::PipelineCache::null(), &[info], None);
        d.destroy_shader_module(vm, None);
        d.destroy_shader_module(fm, None);
        o.pipeline = created.map_err(|(_, e)| e)?[0];
    }
    Ok(())
}

unsafe fn lighting_set(
    o: &mut Objects,
    gbuffer: &[usize],
    depth: usize,
    frame_ubo: usize,
) -> Result<vk::DescriptorSet, Error> {
    let d = o.device.clone();
    // SAFETY: plain object creation and descriptor writes on the engine's device.
    unsafe {
        let sizes = [
            vk::DescriptorPoolSize {
                ty: vk::DescriptorType::COMBINED_IMAGE_SAMPLER,
                descriptor_count: 4,
            },
            vk::DescriptorPoolSize {
                ty: vk::DescriptorType::UNIFORM_BUFFER,
                descriptor_count: 1,
            },
        ];
        o.pool = d.create_descriptor_pool(
            &vk::DescriptorPoolCreateInfo::default()
                .max_sets(1)
                .pool_sizes(&sizes),
            None,
        )?;
        let layouts = [o.set_layout];
        let set = d.allocate_descriptor_sets(
            &vk::DescriptorSetAllocateInfo::default()
                .descriptor_pool(o.pool)
                .set_layouts(&layouts),
        )?[0];
        let sampled: Vec<[vk::DescriptorImageInfo; 1]> = [gbuffer[0], gbuffer[1], gbuffer[2]]
            .iter()
            .map(|i| (*i, vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL))
            .chain([(depth, vk::ImageLayout::DEPTH_STENCIL_READ_ONLY_OPTIMAL)])
            .map(|(i, layout)| {
                [vk::DescriptorImageInfo {
                    sampler: o.sampler,
                    image_view: o.images[i].view,
                    image_layout: layout,
                }]
            })
            .collect();
        let ubo = [vk::DescriptorBufferInfo {
            buffer: o.buffers[frame_ubo].0,
            offset: 0,
            range: vk::WHOLE_SIZE,
        }];
        let mut writes: Vec<vk::WriteDescriptorSet> = sampled
            .iter()
            .enumerate()
            .map(|(b, info)| {
                vk::WriteDescriptorSet::default()
                    .dst_set(set)
                    .dst_binding(b as u32)
                    .descriptor_type(vk::DescriptorType::COMBINED_IMAGE_SAMPLER)
                    .image_info(info)
            })
            .collect();
        writes.push(
            vk::WriteDescriptorSet::default()
                .dst_set(set)
                .dst_binding(4)
                .descriptor_type(vk::DescriptorType::UNIFORM_BUFFER)
                .buffer_info(&ubo),
        );
        d.update_descriptor_sets(&writes, &[]);
        Ok(set)
    }
}

fn area((width, height): (u32, u32)) -> vk::Rect2D {
    vk::Rect2D {
        offset: vk::Offset2D::default(),
        extent: vk::Extent2D { width, height },
    }
}

unsafe fn set_viewport(d: &ash::Device, cmd: vk::CommandBuffer, size: (u32, u32)) {
    // SAFETY: `cmd` is recording.
    unsafe {
        d.cmd_set_viewport(
            cmd,
            0,
            &[vk::Viewport {
                x: 0.0,
                y: 0.0,
                width: size.0 as f32,
                height: size.1 as f32,
                min_depth: 0.0,
                max_depth: 1.0,
            }],
        );
        d.cmd_set_scissor(cmd, 0, &[area(size)]);
    }
}

/// `barriers`, then dynamic rendering into `colors` (and `depth`) over the
/// whole `size`, with the viewport and scissor set.
unsafe fn begin_pass(
    d: &ash::Device,
    cmd: vk::CommandBuffer,
    barriers: &[vk::ImageMemoryBarrier2],
    colors: &[vk::RenderingAttachmentInfo],
    depth: Option<&vk::RenderingAttachmentInfo>,
    size: (u32, u32),
) {
    let mut info = vk::RenderingInfo::default()
        .render_area(area(size))
        .layer_count(1)
        .color_attachments(colors);
    if let Some(depth) = depth {
        info = info.depth_attachment(depth);
    }
    // SAFETY: `cmd` is recording, outside any pass.
    unsafe {
        d.cmd_pipeline_barrier2(
            cmd,
            &vk::DependencyInfo::default().image_memory_barriers(barriers),
        );
        d.cmd_begin_rendering(cmd, &info);
        set_viewport(d, cmd, size);
    }
}

/// The G-buffer pass: every attachment cleared (coverage 0), asperity's
/// draws recorded by `record` inside; dynamic rendering, or `pass` (a
/// render pass and its framebuffer over `gbuffer` and `depth`).
unsafe fn record_gbuffer_pass(
    o: &Objects,
    cmd: vk::CommandBuffer,
    (gbuffer, depth): (&[usize], usize),
    size: (u32, u32),
    pass: Option<(vk::RenderPass, vk::Framebuffer)>,
    record: impl FnOnce(vk::CommandBuffer) -> Result<(), RenderError>,
) -> Result<(), Error> {
    let d = &o.device;
    let none = (
        vk::PipelineStageFlags2::TOP_OF_PIPE,
        vk::AccessFlags2::NONE,
        vk::ImageLayout::UNDEFINED,
    );
    let mut barriers: Vec<vk::ImageMemoryBarrier2> = gbuffer
        .iter()
        .map(|i| {
            barrier(
                o.images[*i].image,
                vk::ImageAspectFlags::COLOR,
                none,
                (
                    vk::PipelineStageFlags2::COLOR_ATTACHMENT_OUTPUT,
                    vk::AccessFlags2::COLOR_ATTACHMENT_WRITE,
                    vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL,
                ),
            )
        })
        .collect();
    barriers.push(barrier(
        o.images[depth].image,
        vk::ImageAspectFlags::DEPTH,
        none,
        (
            vk::PipelineStageFlags2::EARLY_FRAGMENT_TESTS
                | vk::PipelineStageFlags2::LATE_FRAGMENT_TESTS,
            vk::AccessFlags2::DEPTH_STENCIL_ATTACHMENT_WRITE
                | vk::AccessFlags2::DEPTH_STENCIL_ATTACHMENT_READ,
            vk::ImageLayout::DEPTH_STENCIL_ATTACHMENT_OPTIMAL,
        ),
    ));
    let colors: Vec<vk::RenderingAttachmentInfo> = gbuffer
        .iter()
        .map(|i| {
            vk::RenderingAttachmentInfo::default()
                .image_view(o.images[*i].view)
                .image_layout(vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL)
                .load_op(vk::AttachmentLoadOp::CLEAR)
                .store_op(vk::AttachmentStoreOp::STORE)
                .clear_value(vk::ClearValue {
                    color: vk::ClearColorValue { float32: [0.0; 4] },
                })
        })
        .collect();
    let depth_attachment = vk::RenderingAttachmentInfo::default()
        .image_view(o.images[depth].view)
        .image_layout(vk::ImageLayout::DEPTH_STENCIL_ATTACHMENT_OPTIMAL)
        .load_op(vk::AttachmentLoadOp::CLEAR)
        .store_op(vk::AttachmentStoreOp::STORE)
        .clear_value(vk::ClearValue {
            depth_stencil: vk::ClearDepthStencilValue {
                depth: 1.0,
                stencil: 0,
            },
        });
    // SAFETY: `cmd` is recording; the images are this frame's.
    unsafe {
        match pass {
            Some((render_pass, framebuffer)) => {
                let clears: Vec<vk::ClearValue> = colors
                    .iter()
                    .chain([&depth_attachment])
                    .map(|a| a.clear_value)
                    .collect();
                begin_render_pass(d, cmd, &barriers, (render_pass, framebuffer), &clears, size);
                let recorded = record(cmd);
                d.cmd_end_render_pass(cmd);
                recorded?;
            }
            None => {
                begin_pass(d, cmd, &barriers, &colors, Some(&depth_attachment), size);
                let recorded = record(cmd);
                d.cmd_end_rendering(cmd);
                recorded?;
            }
        }
    }
    Ok(())
}

/// `barriers`, then `render_pass` over `framebuffer` cleared to `clears`
/// (attachment order), the whole `size`, with the viewport and scissor set.
unsafe fn begin_render_pass(
    d: &ash::Device,
    cmd: vk::CommandBuffer,
    barriers: &[vk::ImageMemoryBarrier2],
    (render_pass, framebuffer): (vk::RenderPass, vk::Framebuffer),
    clears: &[vk::ClearValue],
    size: (u32, u32),
) {
    // SAFETY: `cmd` is recording, outside any pass; the framebuffer is
    // `render_pass`'s.
    unsafe {
        d.cmd_pipeline_barrier2(
            cmd,
            &vk::DependencyInfo::default().image_memory_barriers(barriers),
        );
        d.cmd_begin_render_pass(
            cmd,
            &vk::RenderPassBeginInfo::default()
                .render_pass(render_pass)
                .framebuffer(framebuffer)
                .render_area(area(size))
                .clear_values(clears),
            vk::SubpassContents::INLINE,
        );
        set_viewport(d, cmd, size);
    }
}

/// The depth map of `scene_gpu` (its depth-only variant, `prepare_depth`
/// with a D32 target of `render_pass` where it has one) from `matrices`,
/// the engine's size, recorded as frame `frame` and read back (row-major
/// f32 texels): dynamic rendering, or `render_pass` (no colour attachment)
/// begun with `vkCmdBeginRenderPass`.
pub fn depth_map(
    engine: &Engine,
    scene_gpu: &HostScene,
    (matrices, frame): ((Mat4, Mat4), u64),
    render_pass: Option<&GBufferRenderPass>,
) -> Result<Vec<f32>, Error> {
    let size = (engine.desc.width, engine.desc.height);
    let mut o = Objects::new(engine)?;
    let depth = o.image(DEPTH_FORMAT, size)?;
    let readback = o.buffer(
        u64::from(size.0) * u64::from(size.1) * 4,
        vk::BufferUsageFlags::TRANSFER_DST,
    )?;
    let pass = match render_pass {
        Some(p) => Some((p.render_pass, o.framebuffer(p.render_pass, &[depth], size)?)),
        None => None,
    };
    let layout = vk::ImageLayout::DEPTH_STENCIL_ATTACHMENT_OPTIMAL;
    let written = (
        vk::PipelineStageFlags2::EARLY_FRAGMENT_TESTS
            | vk::PipelineStageFlags2::LATE_FRAGMENT_TESTS,
        vk::AccessFlags2::DEPTH_STENCIL_ATTACHMENT_WRITE,
    );
    let to_depth = [barrier(
        o.images[depth].image,
        vk::ImageAspectFlags::DEPTH,
        (
            vk::PipelineStageFlags2::TOP_OF_PIPE,
            vk::AccessFlags2::NONE,
            vk::ImageLayout::UNDEFINED,
        ),
        (
            written.0,
            written.1 | vk::AccessFlags2::DEPTH_STENCIL_ATTACHMENT_READ,
            layout,
        ),
    )];
    let clear = vk::ClearValue {
        depth_stencil: vk::ClearDepthStencilValue {
            depth: 1.0,
            stencil: 0,
        },
    };
    let attachment = vk::RenderingAttachmentInfo::default()
        .image_view(o.images[depth].view)
        .image_layout(layout)
        .load_op(vk::AttachmentLoadOp::CLEAR)
        .store_op(vk::AttachmentStoreOp::STORE)
        .clear_value(clear);
    o.submit(engine, |o, cmd| {
        let d = &o.device;
        let inputs = inputs(matrices, size, frame, host_pass(render_pass));
        // SAFETY: `cmd` is recording; the image and framebuffer are this
        // map's, `scene_gpu` the engine device's.
        unsafe {
            let recorded = match pass {
                Some(rp) => {
                    begin_render_pass(d, cmd, &to_depth, rp, &[clear], size);
                    let r = scene_gpu.record_depth(cmd, &inputs);
                    d.cmd_end_render_pass(cmd);
                    r
                }
                None => {
                    begin_pass(d, cmd, &to_depth, &[], Some(&attachment), size);
                    let r = scene_gpu.record_depth(cmd, &inputs);
                    d.cmd_end_rendering(cmd);
                    r
                }
            };
            recorded?;
            let source = [(depth, vk::ImageAspectFlags::DEPTH, layout, written)];
            copy_out(o, cmd, &source, &[readback], size);
        }
        Ok(())
    })?;
    Ok(o.mapped(readback)?
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect())
}

/// The lighting pass: the G-buffer and depth to shader reads, the lit
/// image written by the full-screen triangle.
unsafe fn record_lighting_pass(
    o: &Objects,
    cmd: vk::CommandBuffer,
    set: vk::DescriptorSet,
    (gbuffer, depth, lit): (&[usize], usize, usize),
    size: (u32, u32),
) {
    let d = &o.device;
    let read = |aspect, stage, access, old, new, i: usize| {
        barrier(
            o.images[i].image,
            aspect,
            (stage, access, old),
            (
                vk::PipelineStageFlags2::FRAGMENT_SHADER,
                vk::AccessFlags2::SHADER_SAMPLED_READ,
                new,
            ),
        )
    };
    let mut barriers: Vec<vk::ImageMemoryBarrier2> = gbuffer
        .iter()
        .map(|i| {
            read(
                vk::ImageAspectFlags::COLOR,
                vk::PipelineStageFlags2::COLOR_ATTACHMENT_OUTPUT,
                vk::AccessFlags2::COLOR_ATTACHMENT_WRITE,
                vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL,
                vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL,
                *i,
            )
        })
        .collect();
    barriers.push(read(
        vk::ImageAspectFlags::DEPTH,
        vk::PipelineStageFlags2::EARLY_FRAGMENT_TESTS
            | vk::PipelineStageFlags2::LATE_FRAGMENT_TESTS,
        vk::AccessFlags2::DEPTH_STENCIL_ATTACHMENT_WRITE,
        vk::ImageLayout::DEPTH_STENCIL_ATTACHMENT_OPTIMAL,
        vk::ImageLayout::DEPTH_STENCIL_READ_ONLY_OPTIMAL,
        depth,
    ));
    barriers.push(barrier(
        o.images[lit].image,
        vk::ImageAspectFlags::COLOR,
        (
            vk::PipelineStageFlags2::TOP_OF_PIPE,
            vk::AccessFlags2::NONE,
            vk::ImageLayout::UNDEFINED,
        ),
        (
            vk::PipelineStageFlags2::COLOR_ATTACHMENT_OUTPUT,
            vk::AccessFlags2::COLOR_ATTACHMENT_WRITE,
            vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL,
        ),
    ));
    let colors = [vk::RenderingAttachmentInfo::default()
        .image_view(o.images[lit].view)
        .image_layout(vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL)
        .load_op(vk::AttachmentLoadOp::DONT_CARE)
        .store_op(vk::AttachmentStoreOp::STORE)];
    // SAFETY: `cmd` is recording; the set and pipeline are this frame's.
    unsafe {
        begin_pass(d, cmd, &barriers, &colors, None, size);
        d.cmd_bind_pipeline(cmd, vk::PipelineBindPoint::GRAPHICS, o.pipeline);
        d.cmd_bind_descriptor_sets(
            cmd,
            vk::PipelineBindPoint::GRAPHICS,
            o.layout,
            0,
            &[set],
            &[],
        );
        d.cmd_draw(cmd, 3, 1, 0, 0);
        d.cmd_end_rendering(cmd);
    }
}

/// Copies of every G-buffer attachment, the depth and the lit image into
/// their readback buffers (each image to a transfer source first).
unsafe fn record_readbacks(
    o: &Objects,
    cmd: vk::CommandBuffer,
    (gbuffer, depth, lit): (&[usize], usize, usize),
    readbacks: &[(usize, usize)],
    size: (u32, u32),
) {
    let sampled = (
        vk::PipelineStageFlags2::FRAGMENT_SHADER,
        vk::AccessFlags2::SHADER_SAMPLED_READ,
    );
    let sources: Vec<(usize, vk::ImageAspectFlags, vk::ImageLayout, _)> = gbuffer
        .iter()
        .map(|i| {
            (
                *i,
                vk::ImageAspectFlags::COLOR,
                vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL,
                sampled,
            )
        })
        .chain([
            (
                depth,
                vk::ImageAspectFlags::DEPTH,
                vk::ImageLayout::DEPTH_STENCIL_READ_ONLY_OPTIMAL,
                sampled,
            ),
            (
                lit,
                vk::ImageAspectFlags::COLOR,
                vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL,
                (
                    vk::PipelineStageFlags2::COLOR_ATTACHMENT_OUTPUT,
                    vk::AccessFlags2::COLOR_ATTACHMENT_WRITE,
                ),
            ),
        ])
        .collect();
    let buffers: Vec<usize> = readbacks.iter().map(|(_, b)| *b).collect();
    // SAFETY: the same contract.
    unsafe { copy_out(o, cmd, &sources, &buffers, size) };
}

/// Each of `sources` (image index, aspect, layout, the stage and access
/// that wrote or read it last) moved to a transfer source and copied into
/// the buffer of `buffers` beside it, then made visible to the host.
unsafe fn copy_out(
    o: &Objects,
    cmd: vk::CommandBuffer,
    sources: &[(
        usize,
        vk::ImageAspectFlags,
        vk::ImageLayout,
        (vk::PipelineStageFlags2, vk::AccessFlags2),
    )],
    buffers: &[usize],
    size: (u32, u32),
) {
    let d = &o.device;
    let barriers: Vec<vk::ImageMemoryBarrier2> = sources
        .iter()
        .map(|(i, aspect, layout, (stage, access))| {
            barrier(
                o.images[*i].image,
                *aspect,
                (*stage, *access, *layout),
                (
                    vk::PipelineStageFlags2::COPY,
                    vk::AccessFlags2::TRANSFER_READ,
                    vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
                ),
            )
        })
        .collect();
    // SAFETY: `cmd` is recording; every source is a transfer source now.
    unsafe {
        d.cmd_pipeline_barrier2(
            cmd,
            &vk::DependencyInfo::default().image_memory_barriers(&barriers),
        );
        for ((image, aspect, _, _), buffer) in sources.iter().zip(buffers) {
            let region = vk::BufferImageCopy::default()
                .image_subresource(vk::ImageSubresourceLayers {
                    aspect_mask: *aspect,
                    mip_level: 0,
                    base_array_layer: 0,
                    layer_count: 1,
                })
                .image_extent(vk::Extent3D {
                    width: size.0,
                    height: size.1,
                    depth: 1,
                });
            d.cmd_copy_image_to_buffer(
                cmd,
                o.images[*image].image,
                vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
                o.buffers[*buffer].0,
                &[region],
            );
        }
        let host = [vk::MemoryBarrier2::default()
            .src_stage_mask(vk::PipelineStageFlags2::COPY)
            .src_access_mask(vk::AccessFlags2::TRANSFER_WRITE)
            .dst_stage_mask(vk::PipelineStageFlags2::HOST)
            .dst_access_mask(vk::AccessFlags2::HOST_READ)];
        d.cmd_pipeline_barrier2(cmd, &vk::DependencyInfo::default().memory_barriers(&host));
    }
}

/// The largest FLIP mean between the deferred frame and the forward one.
pub const FLIP_LIMIT: f64 = 0.01;

/// `--deferred`: the scene drawn forward (asperity's shading into the
/// engine's target) and deferred (asperity's G-buffer, the engine's
/// lighting pass), from the scene's camera; the deferred image written to
/// `out`, one summary line, an error past [`FLIP_LIMIT`] or on any
/// validation message (`messages` counts them).
pub fn run(
    mut engine: Engine,
    scene: &LoadedScene,
    out: &str,
    messages: impl Fn() -> u32,
) -> Result<(), Error> {
    let [width, height] = scene.desc.image.size;
    let camera = asperity::scene::camera(&scene.desc);
    let matrices = (
        camera.view_matrix().as_mat4(),
        camera.projection().as_mat4(),
    );
    let (forward, lit) = {
        let renderer = Renderer::new(engine.asperity_context()?, ShaderCompiler::from_env()?);
        let forward = {
            let (scene_gpu, _) = renderer.prepare_for_host(scene, &engine.host_target())?;
            engine.frame(&scene_gpu, matrices.0, matrices.1)?;
            let rgba = engine.read_back()?;
            drop(scene_gpu);
            rgba
        };
        let shading = HostShading::new(gbuffer_hook(&GBUFFER_FORMATS));
        let (scene_gpu, _) =
            renderer.prepare_for_host_shaded(scene, &gbuffer_target(&GBUFFER_FORMATS), &shading)?;
        let deferred = frame(
            &engine,
            renderer.shaders(),
            &scene_gpu,
            matrices,
            &scene.desc.lights,
            &GBUFFER_FORMATS,
            None,
        )?;
        drop(scene_gpu);
        (forward, deferred.lit)
    };
    drop(engine);
    let image = |rgba: Vec<u8>| {
        asperity::image::RgbaImage::from_raw(width, height, rgba).ok_or("readback size")
    };
    let (forward, lit) = (image(forward)?, image(lit)?);
    asperity::io::write_png_atomic(out.as_ref(), &lit)?;
    let flip = asperity::metrics::image::compare(&lit, &forward, None)?
        .metrics
        .flip
        .mean;
    let errors = messages();
    println!(
        "host-engine: deferred, {width}x{height}, G-buffer albedo R16G16B16A16_SFLOAT, normal R16G16_SNORM octahedral, material R16G16B16A16_SFLOAT, depth D32_SFLOAT with the pixel depth offset; the engine's lighting pass vs the forward path: FLIP mean {flip:.6}; wrote {out}; validation messages {errors}"
    );
    if errors > 0 {
        return Err(format!("{errors} validation messages").into());
    }
    if flip > FLIP_LIMIT {
        return Err(format!(
            "--deferred: the deferred frame differs from the forward one (FLIP mean {flip} > {FLIP_LIMIT})"
        )
        .into());
    }
    Ok(())
}
