//! A minimal host engine: its own Vulkan instance, device, queue,
//! gpu-allocator allocator, colour (B8G8R8A8_SRGB by default) and depth
//! (D32_SFLOAT) targets, command buffers and fences, and its own geometry (a
//! lit cube). asperity records its draws into the engine's main pass, with
//! the engine's camera, several frames in flight: a dynamic-rendering pass,
//! or (`EngineDesc::render_pass`) a `VkRenderPass` whose one subpass
//! asperity records into, on a device without `dynamicRendering`. The
//! engine reads back its own image at the end.
//!
//! Shared by the `host-engine` package (src/main.rs) and asperity's
//! `tests/host.rs`, which includes this file as a module.

use std::ffi::c_void;
use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::{Arc, Mutex};

// The package's one import of asperity besides main.rs's (its siblings
// take it from here): the host path and the gpu-allocator types the
// engine's own allocations use.
pub use asperity::prelude::*;

pub type Error = Box<dyn std::error::Error>;

/// Validation errors the engine's messenger saw (process-wide).
pub static VALIDATION_ERRORS: AtomicU32 = AtomicU32::new(0);

/// Warnings it saw (process-wide): the layer's, and the driver's own that
/// reach the messenger (Mesa's SPIR-V front end: "SPIR-V WARNING: ...").
pub static VALIDATION_WARNINGS: AtomicU32 = AtomicU32::new(0);

unsafe extern "system" fn on_message(
    severity: vk::DebugUtilsMessageSeverityFlagsEXT,
    _kind: vk::DebugUtilsMessageTypeFlagsEXT,
    data: *const vk::DebugUtilsMessengerCallbackDataEXT<'_>,
    _user: *mut c_void,
) -> vk::Bool32 {
    let error = severity.contains(vk::DebugUtilsMessageSeverityFlagsEXT::ERROR);
    if error || severity.contains(vk::DebugUtilsMessageSeverityFlagsEXT::WARNING) {
        if error {
            VALIDATION_ERRORS.fetch_add(1, Ordering::SeqCst);
        } else {
            VALIDATION_WARNINGS.fetch_add(1, Ordering::SeqCst);
        }
        // SAFETY: the layer passes a valid callback record.
        let message = unsafe { data.as_ref() }
            .and_then(|d| unsafe { d.message_as_c_str() })
            .map(|m| m.to_string_lossy().into_owned())
            .unwrap_or_default();
        let kind = if error { "error" } else { "warning" };
        eprintln!("host-engine validation {kind}: {message}");
    }
    vk::FALSE
}

/// How to build the engine.
#[derive(Clone, Copy, Debug)]
pub struct EngineDesc {
    pub width: u32,
    pub height: u32,
    pub frames_in_flight: u32,
    /// Enable `tessellationShader` (a scene with tess-displacement needs it).
    pub tessellation: bool,
    /// The Khronos validation layer, synchronization validation included.
    pub validation: bool,
    /// The colour target's format (B8G8R8A8: read back as is, swizzled).
    pub color_format: vk::Format,
    /// The main pass is a `VkRenderPass` (one subpass: colour and depth),
    /// and the device is created without `dynamicRendering`.
    pub render_pass: bool,
    /// Enable `dynamicRendering` (ignored, off, with `render_pass`).
    pub dynamic_rendering: bool,
}

impl Default for EngineDesc {
    fn default() -> EngineDesc {
        EngineDesc {
            width: 64,
            height: 64,
            frames_in_flight: 2,
            tessellation: true,
            validation: true,
            color_format: COLOR_FORMAT,
            render_pass: false,
            dynamic_rendering: true,
        }
    }
}

pub const COLOR_FORMAT: vk::Format = vk::Format::B8G8R8A8_SRGB;
pub const DEPTH_FORMAT: vk::Format = vk::Format::D32_SFLOAT;

/// An image of the engine's, its view and its memory.
pub struct Target {
    pub image: vk::Image,
    pub view: vk::ImageView,
    pub allocation: Option<Allocation>,
}

struct Frame {
    cmd: vk::CommandBuffer,
    fence: vk::Fence,
}

/// What [`Engine::frame_views_hooked`] records besides the main pass.
#[derive(Default)]
pub struct FrameHooks<'a> {
    /// Recorded into the frame's command buffer before the main pass
    /// (with the frame's number): the `--shadows` shadow map.
    #[allow(clippy::type_complexity)]
    pub before: Option<&'a dyn Fn(&ash::Device, vk::CommandBuffer, u64) -> Result<(), Error>>,
    /// The cube's pipeline, its layout and the set 0 it binds, in place of
    /// its own (the same vertex input and push constants).
    pub cube: Option<(vk::Pipeline, vk::PipelineLayout, vk::DescriptorSet)>,
}

/// The engine. Field order is drop order only where noted: see [`Drop`].
pub struct Engine {
    pub desc: EngineDesc,
    _entry: ash::Entry,
    instance: ash::Instance,
    debug: Option<(ash::ext::debug_utils::Instance, vk::DebugUtilsMessengerEXT)>,
    physical: vk::PhysicalDevice,
    device: ash::Device,
    family: u32,
    queue: vk::Queue,
    allocator: Option<Arc<Mutex<Allocator>>>,
    color: Target,
    depth: Target,
    pool: vk::CommandPool,
    frames: Vec<Frame>,
    cube: Option<Cube>,
    /// With `EngineDesc::render_pass`: the main pass and its framebuffer.
    main_pass: Option<(vk::RenderPass, vk::Framebuffer)>,
    frame: u64,
    /// A set of the host's own for asperity's shading hook (set 3,
    /// `HostScene::record_shaded`); `None`: `record_world`.
    pub host_set: Option<vk::DescriptorSet>,
}

struct Cube {
    pipeline: vk::Pipeline,
    layout: vk::PipelineLayout,
    vertices: vk::Buffer,
    allocation: Option<Allocation>,
}

/// The cube's world transform: centred at the origin, half-size 0.35,
/// turned 30 degrees about y (it pierces the floor at y = 0).
pub fn cube_model() -> Mat4 {
    Mat4::from_rotation_y(30f32.to_radians()) * Mat4::from_scale(Vec3::splat(0.35))
}

pub const CUBE_VERT: &str = r#"#version 450
layout(location = 0) in vec3 position;
layout(location = 1) in vec3 normal;
layout(push_constant) uniform Push { mat4 clip_from_model; mat4 model; } pc;
layout(location = 0) out vec3 v_normal;
void main() {
    v_normal = mat3(pc.model) * normal;
    gl_Position = pc.clip_from_model * vec4(position, 1.0);
}
"#;

const CUBE_FRAG: &str = r#"#version 450
layout(location = 0) in vec3 v_normal;
layout(location = 0) out vec4 color;
void main() {
    vec3 l = normalize(vec3(0.5, 0.8, 0.3));
    float d = max(dot(normalize(v_normal), l), 0.0);
    // Pure red, lit: the engine's own colour, easy to tell from asperity's.
    color = vec4(0.08 + 0.9 * d, 0.0, 0.0, 1.0);
}
"#;

/// A pipeline drawing the cube's vertices (position, normal): `stages`,
/// `layout`, a colour attachment of `color` (none: depth only, the
/// `--shadows` caster) and [`DEPTH_FORMAT`], for dynamic rendering or
/// subpass 0 of `render_pass`.
///
/// # Safety
/// Plain object creation on the engine's live device.
pub unsafe fn cube_pipeline(
    d: &ash::Device,
    stages: &[vk::PipelineShaderStageCreateInfo],
    layout: vk::PipelineLayout,
    color: Option<vk::Format>,
    render_pass: Option<vk::RenderPass>,
) -> Result<vk::Pipeline, Error> {
    let bindings = [vk::VertexInputBindingDescription::default()
        .binding(0)
        .stride(24)
        .input_rate(vk::VertexInputRate::VERTEX)];
    let attributes = [0, 1].map(|i| {
        vk::VertexInputAttributeDescription::default()
            .location(i)
            .format(vk::Format::R32G32B32_SFLOAT)
            .offset(12 * i)
    });
    let vertex = vk::PipelineVertexInputStateCreateInfo::default()
        .vertex_binding_descriptions(&bindings)
        .vertex_attribute_descriptions(&attributes);
    let assembly = vk::PipelineInputAssemblyStateCreateInfo::default()
        .topology(vk::PrimitiveTopology::TRIANGLE_LIST);
    let viewport = vk::PipelineViewportStateCreateInfo::default()
        .viewport_count(1)
        .scissor_count(1);
    let raster = vk::PipelineRasterizationStateCreateInfo::default()
        .polygon_mode(vk::PolygonMode::FILL)
        .cull_mode(vk::CullModeFlags::BACK)
        .front_face(vk::FrontFace::COUNTER_CLOCKWISE)
        .line_width(1.0);
    let multisample = vk::PipelineMultisampleStateCreateInfo::default()
        .rasterization_samples(vk::SampleCountFlags::TYPE_1);
    let depth = vk::PipelineDepthStencilStateCreateInfo::default()
        .depth_test_enable(true)
        .depth_write_enable(true)
        .depth_compare_op(vk::CompareOp::LESS);
    let blend_attachments: Vec<_> = color
        .iter()
        .map(|_| {
            vk::PipelineColorBlendAttachmentState::default()
                .color_write_mask(vk::ColorComponentFlags::RGBA)
        })
        .collect();
    let blend = vk::PipelineColorBlendStateCreateInfo::default().attachments(&blend_attachments);
    let dynamic_states = [vk::DynamicState::VIEWPORT, vk::DynamicState::SCISSOR];
    let dynamic = vk::PipelineDynamicStateCreateInfo::default().dynamic_states(&dynamic_states);
    let formats: Vec<vk::Format> = color.into_iter().collect();
    let mut rendering = vk::PipelineRenderingCreateInfo::default()
        .color_attachment_formats(&formats)
        .depth_attachment_format(DEPTH_FORMAT);
    let mut info = vk::GraphicsPipelineCreateInfo::default()
        .stages(stages)
        .vertex_input_state(&vertex)
        .input_assembly_state(&assembly)
        .viewport_state(&viewport)
        .rasterization_state(&raster)
        .multisample_state(&multisample)
        .depth_stencil_state(&depth)
        .color_blend_state(&blend)
        .dynamic_state(&dynamic)
        .layout(layout);
    info = match render_pass {
        Some(pass) => info.render_pass(pass).subpass(0),
        None => info.push_next(&mut rendering),
    };
    // SAFETY: the caller's contract; everything `info` points to is alive.
    let pipeline = unsafe { d.create_graphics_pipelines(vk::PipelineCache::null(), &[info], None) }
        .map_err(|(_, e)| e)?[0];
    Ok(pipeline)
}

fn cube_vertices() -> Vec<f32> {
    let mut out = Vec::new();
    // Six faces, two triangles each, counter-clockwise seen from outside.
    let faces: [([f32; 3], [f32; 3], [f32; 3]); 6] = [
        ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]),
        ([-1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]),
        ([0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]),
        ([0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]),
        ([0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]),
        ([0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]),
    ];
    for (n, a, b) in faces {
        let n = Vec3::from(n);
        let (a, b) = (Vec3::from(a), Vec3::from(b));
        let corner = |s: f32, t: f32| n + a * s + b * t;
        let quad = [
            corner(-1.0, -1.0),
            corner(1.0, -1.0),
            corner(1.0, 1.0),
            corner(-1.0, 1.0),
        ];
        for i in [0, 1, 2, 0, 2, 3] {
            out.extend_from_slice(&quad[i].to_array());
            out.extend_from_slice(&n.to_array());
        }
    }
    out
}

impl Engine {
    pub fn new(desc: EngineDesc) -> Result<Engine, Error> {
        // SAFETY: plain Vulkan set-up; every handle is destroyed in Drop.
        unsafe {
            let entry = ash::Entry::load()?;
            let app = vk::ApplicationInfo::default().api_version(vk::API_VERSION_1_3);
            let layers = [c"VK_LAYER_KHRONOS_validation".as_ptr()];
            let extensions = [ash::ext::debug_utils::NAME.as_ptr()];
            let enables = [vk::ValidationFeatureEnableEXT::SYNCHRONIZATION_VALIDATION];
            let mut features =
                vk::ValidationFeaturesEXT::default().enabled_validation_features(&enables);
            let messenger = || {
                vk::DebugUtilsMessengerCreateInfoEXT::default()
                    .message_severity(
                        vk::DebugUtilsMessageSeverityFlagsEXT::ERROR
                            | vk::DebugUtilsMessageSeverityFlagsEXT::WARNING,
                    )
                    .message_type(
                        vk::DebugUtilsMessageTypeFlagsEXT::GENERAL
                            | vk::DebugUtilsMessageTypeFlagsEXT::VALIDATION,
                    )
                    .pfn_user_callback(Some(on_message))
            };
            // One for instance creation and destruction (chained), one for
            // the messenger itself (its own pNext must stay empty).
            let mut messenger_info = messenger();
            let mut info = vk::InstanceCreateInfo::default().application_info(&app);
            if desc.validation {
                info = info
                    .enabled_layer_names(&layers)
                    .enabled_extension_names(&extensions)
                    .push_next(&mut features)
                    .push_next(&mut messenger_info);
            }
            let instance = entry.create_instance(&info, None)?;
            let debug = if desc.validation {
                let loader = ash::ext::debug_utils::Instance::new(&entry, &instance);
                let m = loader.create_debug_utils_messenger(&messenger(), None)?;
                Some((loader, m))
            } else {
                None
            };
            let physical = instance
                .enumerate_physical_devices()?
                .into_iter()
                .next()
                .ok_or("no Vulkan device")?;
            let family = instance
                .get_physical_device_queue_family_properties(physical)
                .iter()
                .position(|f| f.queue_flags.contains(vk::QueueFlags::GRAPHICS))
                .ok_or("no graphics queue")? as u32;
            let priorities = [1.0];
            let queues = [vk::DeviceQueueCreateInfo::default()
                .queue_family_index(family)
                .queue_priorities(&priorities)];
            // Only what this engine's scenes need: no pipeline statistics,
            // no wireframe, no anisotropy; tessellation only when asked.
            let core = vk::PhysicalDeviceFeatures::default().tessellation_shader(desc.tessellation);
            let mut f13 = vk::PhysicalDeviceVulkan13Features::default()
                .dynamic_rendering(desc.dynamic_rendering && !desc.render_pass)
                .synchronization2(true)
                .maintenance4(true);
            let device = instance.create_device(
                physical,
                &vk::DeviceCreateInfo::default()
                    .queue_create_infos(&queues)
                    .enabled_features(&core)
                    .push_next(&mut f13),
                None,
            )?;
            let queue = device.get_device_queue(family, 0);
            let allocator = Allocator::new(&AllocatorCreateDesc {
                instance: instance.clone(),
                device: device.clone(),
                physical_device: physical,
                debug_settings: Default::default(),
                buffer_device_address: false,
                allocation_sizes: Default::default(),
            })?;
            let allocator = Arc::new(Mutex::new(allocator));
            let pool = device.create_command_pool(
                &vk::CommandPoolCreateInfo::default()
                    .queue_family_index(family)
                    .flags(vk::CommandPoolCreateFlags::RESET_COMMAND_BUFFER),
                None,
            )?;
            let cmds = device.allocate_command_buffers(
                &vk::CommandBufferAllocateInfo::default()
                    .command_pool(pool)
                    .level(vk::CommandBufferLevel::PRIMARY)
                    .command_buffer_count(desc.frames_in_flight),
            )?;
            let mut frames = Vec::new();
            for cmd in cmds {
                let fence = device.create_fence(
                    &vk::FenceCreateInfo::default().flags(vk::FenceCreateFlags::SIGNALED),
                    None,
                )?;
                frames.push(Frame { cmd, fence });
            }
            let mut engine = Engine {
                desc,
                _entry: entry,
                instance,
                debug,
                physical,
                device,
                family,
                queue,
                allocator: Some(allocator),
                color: Target {
                    image: vk::Image::null(),
                    view: vk::ImageView::null(),
                    allocation: None,
                },
                depth: Target {
                    image: vk::Image::null(),
                    view: vk::ImageView::null(),
                    allocation: None,
                },
                pool,
                frames,
                cube: None,
                main_pass: None,
                frame: 0,
                host_set: None,
            };
            engine.color = engine.target(
                desc.color_format,
                vk::ImageUsageFlags::COLOR_ATTACHMENT | vk::ImageUsageFlags::TRANSFER_SRC,
                vk::ImageAspectFlags::COLOR,
            )?;
            engine.depth = engine.target(
                DEPTH_FORMAT,
                vk::ImageUsageFlags::DEPTH_STENCIL_ATTACHMENT,
                vk::ImageAspectFlags::DEPTH,
            )?;
            if desc.render_pass {
                engine.main_pass = Some(engine.create_main_pass()?);
            }
            Ok(engine)
        }
    }

    /// The main pass as a `VkRenderPass` ([`clear_store_pass`] of the
    /// colour format); and its framebuffer.
    unsafe fn create_main_pass(&self) -> Result<(vk::RenderPass, vk::Framebuffer), Error> {
        let d = &self.device;
        // SAFETY: plain object creation on the engine's device.
        unsafe {
            let pass = clear_store_pass(d, &[self.desc.color_format])?;
            let views = [self.color.view, self.depth.view];
            let framebuffer = d.create_framebuffer(
                &vk::FramebufferCreateInfo::default()
                    .render_pass(pass)
                    .attachments(&views)
                    .width(self.desc.width)
                    .height(self.desc.height)
                    .layers(1),
                None,
            )?;
            Ok((pass, framebuffer))
        }
    }

    /// Where the engine records asperity: its dynamic rendering, or its
    /// main render pass's subpass 0.
    pub fn host_pass(&self) -> HostPass {
        match self.main_pass {
            Some((render_pass, _)) => HostPass::RenderPass {
                render_pass,
                subpass: 0,
            },
            None => HostPass::Dynamic,
        }
    }

    /// The target asperity prepares for: the engine's formats, frames in
    /// flight and pass.
    pub fn host_target(&self) -> HostTarget {
        HostTarget {
            pass: self.host_pass(),
            ..HostTarget::new(self.desc.color_format, DEPTH_FORMAT)
                .frames_in_flight(self.desc.frames_in_flight)
        }
    }

    /// Hands the engine's device, queue and allocator to asperity.
    pub fn asperity_context(&self) -> Result<Context, Error> {
        // SAFETY: the device was created from this physical device and
        // instance with the features `external` declares (Vulkan 1.3); the
        // engine submits on the queue only from this thread, and destroys
        // nothing before asperity's objects are dropped (see Drop).
        Ok(unsafe { Context::from_external(self.external()) }?)
    }

    /// What the engine tells asperity about its device: what it enabled.
    pub fn external(&self) -> ExternalDevice {
        ExternalDevice {
            entry: self._entry.clone(),
            instance: self.instance.clone(),
            api_version: vk::API_VERSION_1_3,
            physical_device: self.physical,
            device: self.device.clone(),
            queue_family_index: self.family,
            queue: self.queue,
            enabled_features: RequiredFeatures {
                tessellation_shader: self.desc.tessellation,
                dynamic_rendering: self.desc.dynamic_rendering && !self.desc.render_pass,
                ..RequiredFeatures::BASE
            },
            allocator: self.allocator.clone(),
        }
    }

    /// The allocator's live allocations and their bytes (asperity's and the
    /// engine's own).
    pub fn live_allocations(&self) -> (usize, u64) {
        let report = self
            .allocator()
            .lock()
            .expect("allocator lock")
            .generate_report();
        (report.allocations.len(), report.total_allocated_bytes)
    }

    /// The engine's device (src/shadows.rs and src/host_mesh.rs build their own objects on it).
    pub fn device(&self) -> &ash::Device {
        &self.device
    }

    /// The cube's vertex buffer (36 vertices: position, normal), once built.
    pub fn cube_vertices(&self) -> Option<vk::Buffer> {
        self.cube.as_ref().map(|c| c.vertices)
    }

    /// The engine's allocator (what asperity allocates from too).
    pub fn allocator(&self) -> Arc<Mutex<Allocator>> {
        self.allocator.clone().expect("allocator lives until drop")
    }

    /// Records `record` into a one-time command buffer, submits it on the
    /// engine's queue and waits (the engine's own uploads).
    pub fn submit_once(&self, record: impl FnOnce(vk::CommandBuffer)) -> Result<(), Error> {
        self.wait_idle()?;
        let Frame { cmd, fence } = self.frames[0];
        let d = &self.device;
        // SAFETY: every frame is done (waited above); the engine's own queue.
        unsafe {
            d.reset_fences(&[fence])?;
            d.reset_command_buffer(cmd, vk::CommandBufferResetFlags::empty())?;
            d.begin_command_buffer(cmd, &vk::CommandBufferBeginInfo::default())?;
            record(cmd);
            d.end_command_buffer(cmd)?;
            let cmds = [cmd];
            d.queue_submit(
                self.queue,
                &[vk::SubmitInfo::default().command_buffers(&cmds)],
                fence,
            )?;
            d.wait_for_fences(&[fence], true, u64::MAX)?;
        }
        Ok(())
    }

    pub fn allocate(
        &self,
        name: &str,
        requirements: vk::MemoryRequirements,
        location: MemoryLocation,
        linear: bool,
    ) -> Result<Allocation, Error> {
        let allocation = self
            .allocator()
            .lock()
            .map_err(|_| "allocator poisoned")?
            .allocate(&AllocationCreateDesc {
                name,
                requirements,
                location,
                linear,
                allocation_scheme: AllocationScheme::GpuAllocatorManaged,
            })?;
        Ok(allocation)
    }

    unsafe fn target(
        &self,
        format: vk::Format,
        usage: vk::ImageUsageFlags,
        aspect: vk::ImageAspectFlags,
    ) -> Result<Target, Error> {
        let size = (self.desc.width, self.desc.height);
        // SAFETY: the same contract.
        unsafe { self.image_target(format, size, usage, aspect) }
    }

    /// A `width x height` single-sampled image with its view, in the
    /// engine's memory (the `--shadows` map is one).
    ///
    /// # Safety
    /// Plain object creation on the engine's live device.
    pub unsafe fn image_target(
        &self,
        format: vk::Format,
        (width, height): (u32, u32),
        usage: vk::ImageUsageFlags,
        aspect: vk::ImageAspectFlags,
    ) -> Result<Target, Error> {
        let d = &self.device;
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
                    .usage(usage),
                None,
            )?;
            let allocation = self.allocate(
                "engine target",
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
            Ok(Target {
                image,
                view,
                allocation: Some(allocation),
            })
        }
    }

    /// Builds the cube's pipeline with asperity's shader compiler.
    pub fn build_cube(&mut self, shaders: &ShaderCompiler) -> Result<(), Error> {
        let d = &self.device;
        let vert = shaders.compile_source("cube.vert", CUBE_VERT)?;
        let frag = shaders.compile_source("cube.frag", CUBE_FRAG)?;
        // SAFETY: plain object creation on the engine's device.
        unsafe {
            let module = |code: &[u32]| {
                d.create_shader_module(&vk::ShaderModuleCreateInfo::default().code(code), None)
            };
            let (vm, fm) = (module(&vert.spirv)?, module(&frag.spirv)?);
            let push = [vk::PushConstantRange::default()
                .stage_flags(vk::ShaderStageFlags::VERTEX)
                .size(128)];
            let layout = d.create_pipeline_layout(
                &vk::PipelineLayoutCreateInfo::default().push_constant_ranges(&push),
                None,
            )?;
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
            let pipeline = cube_pipeline(
                d,
                &stages,
                layout,
                Some(self.desc.color_format),
                self.main_pass.map(|(pass, _)| pass),
            )?;
            d.destroy_shader_module(vm, None);
            d.destroy_shader_module(fm, None);
            let bytes: Vec<u8> = cube_vertices()
                .iter()
                .flat_map(|f| f.to_le_bytes())
                .collect();
            let vertices = d.create_buffer(
                &vk::BufferCreateInfo::default()
                    .size(bytes.len() as u64)
                    .usage(vk::BufferUsageFlags::VERTEX_BUFFER),
                None,
            )?;
            let mut allocation = self.allocate(
                "cube vertices",
                d.get_buffer_memory_requirements(vertices),
                MemoryLocation::CpuToGpu,
                true,
            )?;
            d.bind_buffer_memory(vertices, allocation.memory(), allocation.offset())?;
            allocation
                .mapped_slice_mut()
                .ok_or("cube vertices not mapped")?[..bytes.len()]
                .copy_from_slice(&bytes);
            self.cube = Some(Cube {
                pipeline,
                layout,
                vertices,
                allocation: Some(allocation),
            });
        }
        Ok(())
    }

    /// Records and submits one frame: the engine clears, draws its cube,
    /// asperity records `scene` into the same pass, the engine ends the
    /// pass and submits. Waits only on the fence of the frame that last
    /// used this frame's command buffer.
    pub fn frame(&mut self, scene: &HostScene, view: Mat4, projection: Mat4) -> Result<(), Error> {
        let full = HostViewport::full(self.desc.width as f32, self.desc.height as f32);
        self.frame_views(scene, &[(view, projection, full)], &FrameWorld::default())
    }

    /// [`Engine::frame`] with the frame's placements of asperity's objects
    /// and its lights.
    pub fn frame_world(
        &mut self,
        scene: &HostScene,
        view: Mat4,
        projection: Mat4,
        world: &FrameWorld,
    ) -> Result<(), Error> {
        let full = HostViewport::full(self.desc.width as f32, self.desc.height as f32);
        self.frame_views(scene, &[(view, projection, full)], world)
    }

    /// [`Engine::frame`] with asperity recording `scene` once per view
    /// (camera and viewport) into the same pass: a main view and a probe.
    /// The cube is drawn with the first view's camera, over the whole target.
    pub fn frame_views(
        &mut self,
        scene: &HostScene,
        views: &[(Mat4, Mat4, HostViewport)],
        world: &FrameWorld,
    ) -> Result<(), Error> {
        self.frame_views_hooked(scene, views, world, &FrameHooks::default())
    }

    /// Orders the previous frame's attachment writes before this frame's
    /// clears, begins the main pass (the engine's render pass or dynamic
    /// rendering) and sets the viewport and scissor to the whole target.
    ///
    /// # Safety
    /// `cmd` is recording, outside any pass.
    unsafe fn begin_main_pass(&self, cmd: vk::CommandBuffer, depth_layout: vk::ImageLayout) {
        let d = &self.device;
        let (w, h) = (self.desc.width, self.desc.height);
        // SAFETY: the caller's contract.
        unsafe {
            // The previous frame's attachment writes finish before this
            // frame clears them (both frames render into the same images).
            let barriers = [
                discard_barrier(
                    self.color.image,
                    vk::ImageAspectFlags::COLOR,
                    vk::PipelineStageFlags2::COLOR_ATTACHMENT_OUTPUT,
                    (
                        vk::AccessFlags2::COLOR_ATTACHMENT_WRITE,
                        vk::AccessFlags2::COLOR_ATTACHMENT_READ,
                    ),
                    vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL,
                ),
                discard_barrier(
                    self.depth.image,
                    vk::ImageAspectFlags::DEPTH,
                    vk::PipelineStageFlags2::EARLY_FRAGMENT_TESTS
                        | vk::PipelineStageFlags2::LATE_FRAGMENT_TESTS,
                    (
                        vk::AccessFlags2::DEPTH_STENCIL_ATTACHMENT_WRITE,
                        vk::AccessFlags2::DEPTH_STENCIL_ATTACHMENT_READ,
                    ),
                    depth_layout,
                ),
            ];
            d.cmd_pipeline_barrier2(
                cmd,
                &vk::DependencyInfo::default().image_memory_barriers(&barriers),
            );
            let clears = [
                vk::ClearValue {
                    color: vk::ClearColorValue {
                        float32: [0.02, 0.02, 0.025, 1.0],
                    },
                },
                vk::ClearValue {
                    depth_stencil: vk::ClearDepthStencilValue {
                        depth: 1.0,
                        stencil: 0,
                    },
                },
            ];
            let color = [vk::RenderingAttachmentInfo::default()
                .image_view(self.color.view)
                .image_layout(vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL)
                .load_op(vk::AttachmentLoadOp::CLEAR)
                .store_op(vk::AttachmentStoreOp::STORE)
                .clear_value(clears[0])];
            let depth = vk::RenderingAttachmentInfo::default()
                .image_view(self.depth.view)
                .image_layout(vk::ImageLayout::DEPTH_ATTACHMENT_OPTIMAL)
                .load_op(vk::AttachmentLoadOp::CLEAR)
                .store_op(vk::AttachmentStoreOp::STORE)
                .clear_value(clears[1]);
            let area = vk::Rect2D {
                offset: vk::Offset2D::default(),
                extent: vk::Extent2D {
                    width: w,
                    height: h,
                },
            };
            match self.main_pass {
                Some((pass, framebuffer)) => d.cmd_begin_render_pass(
                    cmd,
                    &vk::RenderPassBeginInfo::default()
                        .render_pass(pass)
                        .framebuffer(framebuffer)
                        .render_area(area)
                        .clear_values(&clears),
                    vk::SubpassContents::INLINE,
                ),
                None => d.cmd_begin_rendering(
                    cmd,
                    &vk::RenderingInfo::default()
                        .render_area(area)
                        .layer_count(1)
                        .color_attachments(&color)
                        .depth_attachment(&depth),
                ),
            }
            d.cmd_set_viewport(
                cmd,
                0,
                &[vk::Viewport {
                    x: 0.0,
                    y: 0.0,
                    width: w as f32,
                    height: h as f32,
                    min_depth: 0.0,
                    max_depth: 1.0,
                }],
            );
            d.cmd_set_scissor(cmd, 0, &[area]);
        }
    }

    /// Draws the engine's cube (once built) with `view_projection`, through
    /// `hooks.cube`'s pipeline where given.
    ///
    /// # Safety
    /// `cmd` is recording inside the main pass.
    unsafe fn draw_cube(&self, cmd: vk::CommandBuffer, view_projection: Mat4, hooks: &FrameHooks) {
        let d = &self.device;
        // SAFETY: the caller's contract.
        unsafe {
            if let Some(cube) = &self.cube {
                let model = cube_model();
                let mut push = Vec::with_capacity(128);
                for m in [view_projection * model, model] {
                    push.extend(m.to_cols_array().iter().flat_map(|f| f.to_le_bytes()));
                }
                let (pipeline, layout) = match hooks.cube {
                    Some((pipeline, layout, set)) => {
                        d.cmd_bind_descriptor_sets(
                            cmd,
                            vk::PipelineBindPoint::GRAPHICS,
                            layout,
                            0,
                            &[set],
                            &[],
                        );
                        (pipeline, layout)
                    }
                    None => (cube.pipeline, cube.layout),
                };
                d.cmd_bind_pipeline(cmd, vk::PipelineBindPoint::GRAPHICS, pipeline);
                d.cmd_push_constants(cmd, layout, vk::ShaderStageFlags::VERTEX, 0, &push);
                d.cmd_bind_vertex_buffers(cmd, 0, &[cube.vertices], &[0]);
                d.cmd_draw(cmd, 36, 1, 0, 0);
            }
        }
    }

    /// [`Engine::frame_views`] with `hooks`: passes recorded before the
    /// main pass and the cube drawn with another pipeline (`--shadows`,
    /// src/shadows.rs).
    pub fn frame_views_hooked(
        &mut self,
        scene: &HostScene,
        views: &[(Mat4, Mat4, HostViewport)],
        world: &FrameWorld,
        hooks: &FrameHooks,
    ) -> Result<(), Error> {
        let (view, projection) = (views[0].0, views[0].1);
        let d = &self.device;
        let slot = (self.frame % self.frames.len() as u64) as usize;
        let Frame { cmd, fence } = self.frames[slot];
        // A render pass's depth attachment uses the combined layout (the
        // separate one needs separateDepthStencilLayouts).
        let depth_layout = match self.main_pass {
            Some(_) => vk::ImageLayout::DEPTH_STENCIL_ATTACHMENT_OPTIMAL,
            None => vk::ImageLayout::DEPTH_ATTACHMENT_OPTIMAL,
        };
        // SAFETY: the fence guards this command buffer's previous use.
        unsafe {
            d.wait_for_fences(&[fence], true, u64::MAX)?;
            d.reset_fences(&[fence])?;
            d.reset_command_buffer(cmd, vk::CommandBufferResetFlags::empty())?;
            d.begin_command_buffer(
                cmd,
                &vk::CommandBufferBeginInfo::default()
                    .flags(vk::CommandBufferUsageFlags::ONE_TIME_SUBMIT),
            )?;
            if let Some(before) = hooks.before {
                before(d, cmd, self.frame)?;
            }
            self.begin_main_pass(cmd, depth_layout);
            self.draw_cube(cmd, projection * view, hooks);
            // asperity's draws, into the same pass, with each view's camera.
            for &(view, projection, viewport) in views {
                let inputs = FrameInputs {
                    view,
                    projection,
                    viewport,
                    frame: self.frame,
                    pass: self.host_pass(),
                };
                match self.host_set {
                    Some(set) => scene.record_shaded(cmd, &inputs, world, set)?,
                    None => scene.record_world(cmd, &inputs, world)?,
                }
            }
            match self.main_pass {
                Some(_) => d.cmd_end_render_pass(cmd),
                None => d.cmd_end_rendering(cmd),
            }
            d.end_command_buffer(cmd)?;
            let cmds = [cmd];
            d.queue_submit(
                self.queue,
                &[vk::SubmitInfo::default().command_buffers(&cmds)],
                fence,
            )?;
        }
        self.frame += 1;
        Ok(())
    }

    /// The newest frame known to have completed on the GPU: `frame` waits for
    /// the fence of the frame `frames_in_flight` back before recording, so
    /// after frame `f` every frame up to `f - frames_in_flight` is done.
    pub fn completed_frame(&self) -> Option<u64> {
        self.frame.checked_sub(1 + self.frames.len() as u64)
    }

    /// Frames submitted so far (the next frame's number).
    pub fn frames_submitted(&self) -> u64 {
        self.frame
    }

    /// Waits for every frame in flight (the engine's own device: its call).
    pub fn wait_idle(&self) -> Result<(), Error> {
        let fences: Vec<vk::Fence> = self.frames.iter().map(|f| f.fence).collect();
        // SAFETY: the engine's own fences.
        unsafe { self.device.wait_for_fences(&fences, true, u64::MAX)? };
        Ok(())
    }

    /// Reads the colour target back as RGBA8 (sRGB-encoded), row-major.
    pub fn read_back(&mut self) -> Result<Vec<u8>, Error> {
        self.wait_idle()?;
        let d = &self.device;
        let (w, h) = (self.desc.width, self.desc.height);
        let size = u64::from(w) * u64::from(h) * 4;
        // SAFETY: one synchronous copy on the engine's own queue.
        unsafe {
            let buffer = d.create_buffer(
                &vk::BufferCreateInfo::default()
                    .size(size)
                    .usage(vk::BufferUsageFlags::TRANSFER_DST),
                None,
            )?;
            let allocation = self.allocate(
                "engine readback",
                d.get_buffer_memory_requirements(buffer),
                MemoryLocation::GpuToCpu,
                true,
            )?;
            d.bind_buffer_memory(buffer, allocation.memory(), allocation.offset())?;
            self.submit_once(|cmd| {
                let barrier = [vk::ImageMemoryBarrier2::default()
                    .src_stage_mask(vk::PipelineStageFlags2::COLOR_ATTACHMENT_OUTPUT)
                    .src_access_mask(vk::AccessFlags2::COLOR_ATTACHMENT_WRITE)
                    .dst_stage_mask(vk::PipelineStageFlags2::COPY)
                    .dst_access_mask(vk::AccessFlags2::TRANSFER_READ)
                    .old_layout(vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL)
                    .new_layout(vk::ImageLayout::TRANSFER_SRC_OPTIMAL)
                    .image(self.color.image)
                    .subresource_range(range(vk::ImageAspectFlags::COLOR))];
                d.cmd_pipeline_barrier2(
                    cmd,
                    &vk::DependencyInfo::default().image_memory_barriers(&barrier),
                );
                let region = color_copy(vk::Extent3D {
                    width: w,
                    height: h,
                    depth: 1,
                });
                d.cmd_copy_image_to_buffer(
                    cmd,
                    self.color.image,
                    vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
                    buffer,
                    &[region],
                );
                let host = [vk::MemoryBarrier2::default()
                    .src_stage_mask(vk::PipelineStageFlags2::COPY)
                    .src_access_mask(vk::AccessFlags2::TRANSFER_WRITE)
                    .dst_stage_mask(vk::PipelineStageFlags2::HOST)
                    .dst_access_mask(vk::AccessFlags2::HOST_READ)];
                d.cmd_pipeline_barrier2(cmd, &vk::DependencyInfo::default().memory_barriers(&host));
            })?;
            let bgra = allocation.mapped_slice().ok_or("readback not mapped")?;
            let mut rgba = bgra[..size as usize].to_vec();
            for px in rgba.chunks_exact_mut(4) {
                px.swap(0, 2);
            }
            d.destroy_buffer(buffer, None);
            self.allocator()
                .lock()
                .map_err(|_| "allocator poisoned")?
                .free(allocation)?;
            Ok(rgba)
        }
    }
}

/// An attachment's previous writes (at `stage`) finish before this frame's
/// (the contents are discarded: the pass clears them), moving it to `layout`.
fn discard_barrier(
    image: vk::Image,
    aspect: vk::ImageAspectFlags,
    stage: vk::PipelineStageFlags2,
    (write, read): (vk::AccessFlags2, vk::AccessFlags2),
    layout: vk::ImageLayout,
) -> vk::ImageMemoryBarrier2<'static> {
    vk::ImageMemoryBarrier2::default()
        .src_stage_mask(stage)
        .src_access_mask(write)
        .dst_stage_mask(stage)
        .dst_access_mask(write | read)
        .old_layout(vk::ImageLayout::UNDEFINED)
        .new_layout(layout)
        .image(image)
        .subresource_range(range(aspect))
}

/// A buffer-image copy of mip 0, layer 0 of a colour image, `extent` big.
pub fn color_copy(extent: vk::Extent3D) -> vk::BufferImageCopy {
    vk::BufferImageCopy::default()
        .image_subresource(vk::ImageSubresourceLayers {
            aspect_mask: vk::ImageAspectFlags::COLOR,
            mip_level: 0,
            base_array_layer: 0,
            layer_count: 1,
        })
        .image_extent(extent)
}

pub fn range(aspect: vk::ImageAspectFlags) -> vk::ImageSubresourceRange {
    vk::ImageSubresourceRange {
        aspect_mask: aspect,
        base_mip_level: 0,
        level_count: 1,
        base_array_layer: 0,
        layer_count: 1,
    }
}

impl Drop for Engine {
    /// The engine's order: wait for its own device, free its own
    /// resources, drop its allocator (asperity's objects and context were
    /// dropped before: the caller's job), destroy its device and instance.
    fn drop(&mut self) {
        // SAFETY: the engine's own handles; asperity's are gone.
        unsafe {
            let d = self.device.clone();
            let _ = d.device_wait_idle();
            let allocator = self.allocator.clone();
            let free = |a: Option<Allocation>| {
                if let (Some(a), Some(alloc)) = (a, allocator.as_ref())
                    && let Ok(mut alloc) = alloc.lock()
                {
                    let _ = alloc.free(a);
                }
            };
            if let Some((pass, framebuffer)) = self.main_pass.take() {
                d.destroy_framebuffer(framebuffer, None);
                d.destroy_render_pass(pass, None);
            }
            if let Some(mut cube) = self.cube.take() {
                d.destroy_pipeline(cube.pipeline, None);
                d.destroy_pipeline_layout(cube.layout, None);
                d.destroy_buffer(cube.vertices, None);
                free(cube.allocation.take());
            }
            for t in [&mut self.color, &mut self.depth] {
                d.destroy_image_view(t.view, None);
                d.destroy_image(t.image, None);
                free(t.allocation.take());
            }
            for f in &self.frames {
                d.destroy_fence(f.fence, None);
            }
            d.destroy_command_pool(self.pool, None);
            drop(allocator);
            self.allocator.take();
            d.destroy_device(None);
            if let Some((loader, m)) = self.debug.take() {
                loader.destroy_debug_utils_messenger(m, None);
            }
            self.instance.destroy_instance(None);
        }
    }
}

/// The message of an asperity error, for the engine's one-line reports.
pub fn describe(e: &dyn std::error::Error) -> String {
    let mut s = e.to_string();
    let mut source = e.source();
    while let Some(inner) = source {
        s.push_str(&format!(": {inner}"));
        source = inner.source();
    }
    s
}

/// A `VkRenderPass` of one subpass: a colour attachment per format of
/// `colors` (none: a depth-only pass) and a [`DEPTH_FORMAT`] depth
/// attachment after them, each cleared and stored and kept in its
/// attachment layout (the frame's barriers move them there first).
///
/// # Safety
/// `device` is a live device; the caller destroys the pass.
pub unsafe fn clear_store_pass(
    device: &ash::Device,
    colors: &[vk::Format],
) -> Result<vk::RenderPass, Error> {
    let attachment = |format, layout| {
        vk::AttachmentDescription::default()
            .format(format)
            .samples(vk::SampleCountFlags::TYPE_1)
            .load_op(vk::AttachmentLoadOp::CLEAR)
            .store_op(vk::AttachmentStoreOp::STORE)
            .stencil_load_op(vk::AttachmentLoadOp::DONT_CARE)
            .stencil_store_op(vk::AttachmentStoreOp::DONT_CARE)
            .initial_layout(layout)
            .final_layout(layout)
    };
    let mut attachments: Vec<vk::AttachmentDescription> = colors
        .iter()
        .map(|f| attachment(*f, vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL))
        .collect();
    attachments.push(attachment(
        DEPTH_FORMAT,
        vk::ImageLayout::DEPTH_STENCIL_ATTACHMENT_OPTIMAL,
    ));
    let color: Vec<vk::AttachmentReference> = (0..colors.len() as u32)
        .map(|attachment| vk::AttachmentReference {
            attachment,
            layout: vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL,
        })
        .collect();
    let depth = vk::AttachmentReference {
        attachment: colors.len() as u32,
        layout: vk::ImageLayout::DEPTH_STENCIL_ATTACHMENT_OPTIMAL,
    };
    let subpasses = [vk::SubpassDescription::default()
        .pipeline_bind_point(vk::PipelineBindPoint::GRAPHICS)
        .color_attachments(&color)
        .depth_stencil_attachment(&depth)];
    // SAFETY: plain object creation on the caller's live device.
    Ok(unsafe {
        device.create_render_pass(
            &vk::RenderPassCreateInfo::default()
                .attachments(&attachments)
                .subpasses(&subpasses),
            None,
        )?
    })
}
