//! `--shadows`: the engine's own shadow map of the scene's directional
//! light. Each frame, before its main pass, the engine renders its depth-only
//! shadow pass into its own D32_SFLOAT image (SHADOW_MAP x SHADOW_MAP,
//! `directional_shadow_camera` over the scene): its cube with its own
//! vertex-only pipeline, then asperity's floor (pom with depth offset: the
//! relief, marched along the light) and ball (tess-displacement: its
//! displaced triangles) through `HostScene::record_depth`. The main pass
//! draws the cube with a pipeline that samples that map (a comparison
//! sampler, RECEIVER_BIAS), so the cube receives the relief's shadow and its
//! own. asperity's relief receives through a host shading hook
//! ([`relief_hook`]): asperity's own BRDF, its sun's visibility times the
//! map's verdict at `AspSurface`'s landed world position, the map and the
//! light's matrix read from the engine's own set at set 3 (`HOST_SET`).

use asperity::prelude::*;

use gpu_allocator::MemoryLocation;
use gpu_allocator::vulkan::Allocation;

use crate::engine::{
    CUBE_VERT, DEPTH_FORMAT, Engine, Error, FrameHooks, Target, cube_model, cube_pipeline, range,
};

/// The shadow map's side, texels.
pub const SHADOW_MAP: u32 = 1024;
/// Its format: the engine's own depth format.
pub const SHADOW_FORMAT: vk::Format = DEPTH_FORMAT;
/// The light frustum's radius around the scene's origin, world units.
pub const LIGHT_RADIUS: f32 = 1.6;
/// The receiver's compare bias, depth units (0.01 world units along the
/// light over the frustum's 2 LIGHT_RADIUS of depth).
/// The cube and the relief use the same one: about two texels' depth step of
/// flat ground at the sun's 33 degrees (a texel is 2 LIGHT_RADIUS / SHADOW_MAP
/// = 0.0031 world units, its depth step texel / tan 33 = 0.0048).
pub const RECEIVER_BIAS: f32 = 0.01 / (2.0 * LIGHT_RADIUS);

/// The uniform block of the engine's set (binding 1): the light's clip from
/// world, then (sample the map: 1 or 0, the receiver bias, 0, 0).
const SUN_BLOCK: u64 = 80;
/// The second set's block starts here (minUniformBufferOffsetAlignment is
/// at most 256).
const SUN_BLOCK_STRIDE: u64 = 256;

/// The relief's receiver: a host shading hook (docs/embedding.md, "Using
/// your own lighting") that shades with asperity's own BRDF
/// (`asp_default_color`, as glsl/host/brdf.glsl does) with the visibility of
/// light `sun` (its index in the scene's lights) multiplied by the engine's
/// shadow map sampled at the landed point's world position, through the
/// same comparison sampler and bias as the cube. Block `params.x` 0 forces
/// the map's verdict to 1 (the comparison frame).
pub fn relief_hook(sun: usize) -> HostHook {
    HostHook::new(
        "host-engine/shadow-receiver.glsl",
        format!(
            r#"// The engine's shadow map and its light, the engine's set 3.
layout(set = ASP_HOST_SET, binding = 0) uniform sampler2DShadow eng_shadow_map;
layout(std140, set = ASP_HOST_SET, binding = 1) uniform EngineSun {{
    mat4 light_clip;
    vec4 params;
}} eng_sun;
layout(location = 0) out vec4 o_color;

const int ENGINE_SUN = {sun};

void asp_host_shade(AspSurface s) {{
    vec4 c = eng_sun.light_clip * vec4(s.position_world, 1.0);
    vec3 ndc = c.xyz / c.w;
    float lit = 1.0;
    if (eng_sun.params.x > 0.5) {{
        lit = textureLod(eng_shadow_map, vec3(ndc.xy * 0.5 + 0.5, ndc.z - eng_sun.params.y), 0.0);
    }}
    s.visibility[ENGINE_SUN] *= lit;
    vec3 color = asp_default_color(s);
#ifdef ASP_ENCODE_SRGB
    color = asp_encode_srgb(color);
#endif
    o_color = vec4(color, 1.0);
}}
"#
        ),
    )
}

const RECEIVER_VERT: &str = r#"#version 450
layout(location = 0) in vec3 position;
layout(location = 1) in vec3 normal;
layout(push_constant) uniform Push { mat4 clip_from_model; mat4 model; } pc;
layout(location = 0) out vec3 v_normal;
layout(location = 1) out vec3 v_world;
void main() {
    v_normal = mat3(pc.model) * normal;
    v_world = (pc.model * vec4(position, 1.0)).xyz;
    gl_Position = pc.clip_from_model * vec4(position, 1.0);
}
"#;

/// The cube's lit red (the engine's own cube shader), times the shadow
/// map's verdict at the fragment (`sampled`; else 1: the same light
/// unshadowed, the comparison).
fn receiver_frag(light_clip: Mat4, towards_light: Vec3, sampled: bool) -> String {
    let m: Vec<String> = light_clip
        .to_cols_array()
        .iter()
        .map(|x| format!("{x:e}"))
        .collect();
    format!(
        r#"#version 450
layout(location = 0) in vec3 v_normal;
layout(location = 1) in vec3 v_world;
layout(set = 0, binding = 0) uniform sampler2DShadow shadow_map;
layout(location = 0) out vec4 color;
const mat4 LIGHT_CLIP = mat4({});
const vec3 L = vec3({:e}, {:e}, {:e});
void main() {{
    vec4 c = LIGHT_CLIP * vec4(v_world, 1.0);
    vec3 ndc = c.xyz / c.w;
    float lit = {} ? texture(shadow_map, vec3(ndc.xy * 0.5 + 0.5, ndc.z - {:e})) : 1.0;
    float d = max(dot(normalize(v_normal), L), 0.0) * lit;
    color = vec4(0.08 + 0.9 * d, 0.0, 0.0, 1.0);
}}
"#,
        m.join(", "),
        towards_light.x,
        towards_light.y,
        towards_light.z,
        sampled,
        RECEIVER_BIAS
    )
}

/// The engine's shadow map and the two cube pipelines around it.
pub struct Shadows {
    map: Target,
    sampler: vk::Sampler,
    set_layout: vk::DescriptorSetLayout,
    pool: vk::DescriptorPool,
    set: vk::DescriptorSet,
    /// The same map with the relief's verdict forced to 1 (the hook's block
    /// `params.x` 0).
    flat_set: vk::DescriptorSet,
    /// The two sets' sun blocks.
    sun: (vk::Buffer, Option<Allocation>),
    caster: (vk::Pipeline, vk::PipelineLayout),
    receiver: (vk::Pipeline, vk::PipelineLayout),
    /// The receiver's pipeline without the map (same layout).
    unshadowed: vk::Pipeline,
    /// The light's view and orthographic projection.
    pub light: (Mat4, Mat4),
}

/// The receivers' set layout (binding 0: the map with its comparison
/// sampler; binding 1: the sun block), its pool, and its two sets: the
/// map's and the unshadowed one (its sun block says "don't sample"), over
/// the sun blocks' buffer.
///
/// # Safety
/// Plain object creation on the engine's device; the caller destroys them.
#[allow(clippy::type_complexity)]
unsafe fn shadow_sets(
    engine: &Engine,
    sampler: vk::Sampler,
    map_view: vk::ImageView,
    light_clip: Mat4,
) -> Result<
    (
        vk::DescriptorSetLayout,
        vk::DescriptorPool,
        (vk::DescriptorSet, vk::DescriptorSet),
        (vk::Buffer, Option<Allocation>),
    ),
    Error,
> {
    let d = engine.device();
    // SAFETY: the caller's contract.
    unsafe {
        let binding = [
            vk::DescriptorSetLayoutBinding::default()
                .binding(0)
                .descriptor_type(vk::DescriptorType::COMBINED_IMAGE_SAMPLER)
                .descriptor_count(1)
                .stage_flags(vk::ShaderStageFlags::FRAGMENT),
            vk::DescriptorSetLayoutBinding::default()
                .binding(1)
                .descriptor_type(vk::DescriptorType::UNIFORM_BUFFER)
                .descriptor_count(1)
                .stage_flags(vk::ShaderStageFlags::FRAGMENT),
        ];
        let set_layout = d.create_descriptor_set_layout(
            &vk::DescriptorSetLayoutCreateInfo::default().bindings(&binding),
            None,
        )?;
        let sizes = [
            vk::DescriptorPoolSize::default()
                .ty(vk::DescriptorType::COMBINED_IMAGE_SAMPLER)
                .descriptor_count(2),
            vk::DescriptorPoolSize::default()
                .ty(vk::DescriptorType::UNIFORM_BUFFER)
                .descriptor_count(2),
        ];
        let pool = d.create_descriptor_pool(
            &vk::DescriptorPoolCreateInfo::default()
                .max_sets(2)
                .pool_sizes(&sizes),
            None,
        )?;
        let layouts = [set_layout, set_layout];
        let sets = d.allocate_descriptor_sets(
            &vk::DescriptorSetAllocateInfo::default()
                .descriptor_pool(pool)
                .set_layouts(&layouts),
        )?;
        let (set, flat_set) = (sets[0], sets[1]);
        let sun = sun_blocks(engine, light_clip)?;
        let info = [vk::DescriptorImageInfo::default()
            .sampler(sampler)
            .image_view(map_view)
            .image_layout(vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL)];
        for (i, s) in [set, flat_set].into_iter().enumerate() {
            let block = [vk::DescriptorBufferInfo::default()
                .buffer(sun.0)
                .offset(i as u64 * SUN_BLOCK_STRIDE)
                .range(SUN_BLOCK)];
            d.update_descriptor_sets(
                &[
                    vk::WriteDescriptorSet::default()
                        .dst_set(s)
                        .dst_binding(0)
                        .descriptor_type(vk::DescriptorType::COMBINED_IMAGE_SAMPLER)
                        .image_info(&info),
                    vk::WriteDescriptorSet::default()
                        .dst_set(s)
                        .dst_binding(1)
                        .descriptor_type(vk::DescriptorType::UNIFORM_BUFFER)
                        .buffer_info(&block),
                ],
                &[],
            );
        }
        Ok((set_layout, pool, (set, flat_set), sun))
    }
}

impl Shadows {
    /// The shadow map, its sampler and set, and the cube's caster and
    /// receiver pipelines for the light `towards_light` (the engine's
    /// dynamic rendering; its cube built).
    pub fn new(
        engine: &Engine,
        shaders: &ShaderCompiler,
        towards_light: Vec3,
    ) -> Result<Shadows, Error> {
        let d = engine.device();
        let light = directional_shadow_camera(towards_light, Vec3::ZERO, LIGHT_RADIUS);
        let l = towards_light.normalize();
        let caster_vert = shaders.compile_source("cube.vert", CUBE_VERT)?;
        let receiver_vert = shaders.compile_source("cube-shadowed.vert", RECEIVER_VERT)?;
        let light_clip = light.1 * light.0;
        let receiver_fs =
            shaders.compile_source("cube-shadowed.frag", &receiver_frag(light_clip, l, true))?;
        let unshadowed_fs =
            shaders.compile_source("cube-unshadowed.frag", &receiver_frag(light_clip, l, false))?;
        // SAFETY: plain object creation on the engine's device; every
        // handle is destroyed in Shadows::destroy.
        unsafe {
            let map = engine.image_target(
                SHADOW_FORMAT,
                (SHADOW_MAP, SHADOW_MAP),
                vk::ImageUsageFlags::DEPTH_STENCIL_ATTACHMENT | vk::ImageUsageFlags::SAMPLED,
                vk::ImageAspectFlags::DEPTH,
            )?;
            let sampler = d.create_sampler(
                &vk::SamplerCreateInfo::default()
                    .mag_filter(vk::Filter::NEAREST)
                    .min_filter(vk::Filter::NEAREST)
                    .address_mode_u(vk::SamplerAddressMode::CLAMP_TO_BORDER)
                    .address_mode_v(vk::SamplerAddressMode::CLAMP_TO_BORDER)
                    .address_mode_w(vk::SamplerAddressMode::CLAMP_TO_BORDER)
                    .border_color(vk::BorderColor::FLOAT_OPAQUE_WHITE)
                    .compare_enable(true)
                    .compare_op(vk::CompareOp::LESS_OR_EQUAL),
                None,
            )?;
            let (set_layout, pool, (set, flat_set), sun) =
                shadow_sets(engine, sampler, map.view, light_clip)?;
            let layouts = [set_layout];
            let push = [vk::PushConstantRange::default()
                .stage_flags(vk::ShaderStageFlags::VERTEX)
                .size(128)];
            let caster_layout = d.create_pipeline_layout(
                &vk::PipelineLayoutCreateInfo::default().push_constant_ranges(&push),
                None,
            )?;
            let receiver_layout = d.create_pipeline_layout(
                &vk::PipelineLayoutCreateInfo::default()
                    .set_layouts(&layouts)
                    .push_constant_ranges(&push),
                None,
            )?;
            let module = |code: &[u32]| {
                d.create_shader_module(&vk::ShaderModuleCreateInfo::default().code(code), None)
            };
            let (cv, rv, rf, uf) = (
                module(&caster_vert.spirv)?,
                module(&receiver_vert.spirv)?,
                module(&receiver_fs.spirv)?,
                module(&unshadowed_fs.spirv)?,
            );
            let stage = |stage, module| {
                vk::PipelineShaderStageCreateInfo::default()
                    .stage(stage)
                    .module(module)
                    .name(c"main")
            };
            // The caster: depth only, no fragment stage.
            let caster = cube_pipeline(
                d,
                &[stage(vk::ShaderStageFlags::VERTEX, cv)],
                caster_layout,
                None,
                None,
            )?;
            let receiver = cube_pipeline(
                d,
                &[
                    stage(vk::ShaderStageFlags::VERTEX, rv),
                    stage(vk::ShaderStageFlags::FRAGMENT, rf),
                ],
                receiver_layout,
                Some(engine.desc.color_format),
                None,
            )?;
            let unshadowed = cube_pipeline(
                d,
                &[
                    stage(vk::ShaderStageFlags::VERTEX, rv),
                    stage(vk::ShaderStageFlags::FRAGMENT, uf),
                ],
                receiver_layout,
                Some(engine.desc.color_format),
                None,
            )?;
            for m in [cv, rv, rf, uf] {
                d.destroy_shader_module(m, None);
            }
            Ok(Shadows {
                map,
                sampler,
                set_layout,
                pool,
                set,
                flat_set,
                sun,
                caster: (caster, caster_layout),
                receiver: (receiver, receiver_layout),
                unshadowed,
                light,
            })
        }
    }

    /// The cube's receiving pipeline, its layout and set, for
    /// [`FrameHooks::cube`].
    pub fn receiver(&self) -> (vk::Pipeline, vk::PipelineLayout, vk::DescriptorSet) {
        (self.receiver.0, self.receiver.1, self.set)
    }

    /// The engine's set for the relief's hook ([`relief_hook`], set 3): its
    /// layout, the set that samples the map and the one that does not.
    pub fn relief_sets(
        &self,
    ) -> (
        vk::DescriptorSetLayout,
        vk::DescriptorSet,
        vk::DescriptorSet,
    ) {
        (self.set_layout, self.set, self.flat_set)
    }

    /// The same cube and light without the map.
    pub fn unshadowed(&self) -> (vk::Pipeline, vk::PipelineLayout, vk::DescriptorSet) {
        (self.unshadowed, self.receiver.1, self.set)
    }

    /// Records frame `frame`'s shadow pass into `cmd`: the cube (where
    /// `cube` is given: its vertex buffer), then asperity's `scene` through
    /// `record_depth`, into the shadow map, which ends ready for the main
    /// pass's sampling.
    pub fn record(
        &self,
        d: &ash::Device,
        cmd: vk::CommandBuffer,
        frame: u64,
        scene: &HostScene,
        cube: Option<vk::Buffer>,
    ) -> Result<(), Error> {
        let area = vk::Rect2D {
            offset: vk::Offset2D::default(),
            extent: vk::Extent2D {
                width: SHADOW_MAP,
                height: SHADOW_MAP,
            },
        };
        // SAFETY: `cmd` is recording, outside any pass; the shadow map is
        // ours and its previous frame's sampling is ordered before this
        // write by the first barrier.
        unsafe {
            // The last frame's sampling done, the contents discarded.
            let to_depth = [vk::ImageMemoryBarrier2::default()
                .src_stage_mask(vk::PipelineStageFlags2::FRAGMENT_SHADER)
                .src_access_mask(vk::AccessFlags2::NONE)
                .dst_stage_mask(
                    vk::PipelineStageFlags2::EARLY_FRAGMENT_TESTS
                        | vk::PipelineStageFlags2::LATE_FRAGMENT_TESTS,
                )
                .dst_access_mask(
                    vk::AccessFlags2::DEPTH_STENCIL_ATTACHMENT_READ
                        | vk::AccessFlags2::DEPTH_STENCIL_ATTACHMENT_WRITE,
                )
                .old_layout(vk::ImageLayout::UNDEFINED)
                .new_layout(vk::ImageLayout::DEPTH_ATTACHMENT_OPTIMAL)
                .image(self.map.image)
                .subresource_range(range(vk::ImageAspectFlags::DEPTH))];
            d.cmd_pipeline_barrier2(
                cmd,
                &vk::DependencyInfo::default().image_memory_barriers(&to_depth),
            );
            let depth = vk::RenderingAttachmentInfo::default()
                .image_view(self.map.view)
                .image_layout(vk::ImageLayout::DEPTH_ATTACHMENT_OPTIMAL)
                .load_op(vk::AttachmentLoadOp::CLEAR)
                .store_op(vk::AttachmentStoreOp::STORE)
                .clear_value(vk::ClearValue {
                    depth_stencil: vk::ClearDepthStencilValue {
                        depth: 1.0,
                        stencil: 0,
                    },
                });
            d.cmd_begin_rendering(
                cmd,
                &vk::RenderingInfo::default()
                    .render_area(area)
                    .layer_count(1)
                    .depth_attachment(&depth),
            );
            d.cmd_set_viewport(
                cmd,
                0,
                &[vk::Viewport {
                    x: 0.0,
                    y: 0.0,
                    width: SHADOW_MAP as f32,
                    height: SHADOW_MAP as f32,
                    min_depth: 0.0,
                    max_depth: 1.0,
                }],
            );
            d.cmd_set_scissor(cmd, 0, &[area]);
            if let Some(cube) = cube {
                let model = cube_model();
                let mut push = Vec::with_capacity(128);
                for m in [self.light.1 * self.light.0 * model, model] {
                    push.extend(m.to_cols_array().iter().flat_map(|f| f.to_le_bytes()));
                }
                d.cmd_bind_pipeline(cmd, vk::PipelineBindPoint::GRAPHICS, self.caster.0);
                d.cmd_push_constants(cmd, self.caster.1, vk::ShaderStageFlags::VERTEX, 0, &push);
                d.cmd_bind_vertex_buffers(cmd, 0, &[cube], &[0]);
                d.cmd_draw(cmd, 36, 1, 0, 0);
            }
            scene.record_depth(
                cmd,
                &FrameInputs::full(
                    self.light,
                    (SHADOW_MAP as f32, SHADOW_MAP as f32),
                    frame,
                    HostPass::Dynamic,
                ),
            )?;
            d.cmd_end_rendering(cmd);
            let to_sampled = [vk::ImageMemoryBarrier2::default()
                .src_stage_mask(vk::PipelineStageFlags2::LATE_FRAGMENT_TESTS)
                .src_access_mask(vk::AccessFlags2::DEPTH_STENCIL_ATTACHMENT_WRITE)
                .dst_stage_mask(vk::PipelineStageFlags2::FRAGMENT_SHADER)
                .dst_access_mask(vk::AccessFlags2::SHADER_SAMPLED_READ)
                .old_layout(vk::ImageLayout::DEPTH_ATTACHMENT_OPTIMAL)
                .new_layout(vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL)
                .image(self.map.image)
                .subresource_range(range(vk::ImageAspectFlags::DEPTH))];
            d.cmd_pipeline_barrier2(
                cmd,
                &vk::DependencyInfo::default().image_memory_barriers(&to_sampled),
            );
        }
        Ok(())
    }

    /// Destroys everything (the engine's frames done: after
    /// `Engine::read_back` or `wait_idle`), before the engine.
    pub fn destroy(mut self, engine: &Engine) {
        let d = engine.device();
        // SAFETY: the GPU no longer uses any of these (the caller's word).
        unsafe {
            d.destroy_pipeline(self.unshadowed, None);
            for (p, l) in [self.caster, self.receiver] {
                d.destroy_pipeline(p, None);
                d.destroy_pipeline_layout(l, None);
            }
            d.destroy_descriptor_pool(self.pool, None);
            d.destroy_buffer(self.sun.0, None);
            d.destroy_descriptor_set_layout(self.set_layout, None);
            d.destroy_sampler(self.sampler, None);
            d.destroy_image_view(self.map.view, None);
            d.destroy_image(self.map.image, None);
        }
        let allocator = engine.allocator();
        if let Ok(mut alloc) = allocator.lock() {
            for a in [self.map.allocation.take(), self.sun.1.take()]
                .into_iter()
                .flatten()
            {
                let _ = alloc.free(a);
            }
        }
    }
}

/// The two sun blocks of the engine's set, one host-visible buffer: at 0
/// the map sampled, at SUN_BLOCK_STRIDE its verdict forced to 1.
///
/// # Safety
/// Plain object creation on the engine's live device; the caller destroys
/// the buffer and frees the allocation.
unsafe fn sun_blocks(
    engine: &Engine,
    light_clip: Mat4,
) -> Result<(vk::Buffer, Option<Allocation>), Error> {
    let d = engine.device();
    // SAFETY: the caller's contract.
    unsafe {
        let buffer = d.create_buffer(
            &vk::BufferCreateInfo::default()
                .size(SUN_BLOCK_STRIDE + SUN_BLOCK)
                .usage(vk::BufferUsageFlags::UNIFORM_BUFFER),
            None,
        )?;
        let mut allocation = engine.allocate(
            "sun blocks",
            d.get_buffer_memory_requirements(buffer),
            MemoryLocation::CpuToGpu,
            true,
        )?;
        d.bind_buffer_memory(buffer, allocation.memory(), allocation.offset())?;
        let bytes = allocation
            .mapped_slice_mut()
            .ok_or("the sun blocks are not mapped")?;
        for (i, sampled) in [1.0f32, 0.0].into_iter().enumerate() {
            let mut block: Vec<f32> = light_clip.to_cols_array().to_vec();
            block.extend([sampled, RECEIVER_BIAS, 0.0, 0.0]);
            let at = i * SUN_BLOCK_STRIDE as usize;
            for (j, f) in block.iter().enumerate() {
                bytes[at + 4 * j..at + 4 * j + 4].copy_from_slice(&f.to_le_bytes());
            }
        }
        Ok((buffer, Some(allocation)))
    }
}

/// The sun of `--shadows` (towards the light, world): low over the ball,
/// so that the ball's displaced shadow falls on the cube's lit faces.
pub const SUN: &str = "lights.0.direction=[-0.6,0.5,0.5]";

/// What `--shadows` counts: pixels where the map darkens the cube (against
/// the cube unshadowed) and where it darkens asperity's relief (against the
/// relief with the map's verdict forced to 1), the same light; and of the
/// relief's, those the relief's own shadow darkens (the same count with a
/// map of asperity's relief alone, no cube) and those only the cube's
/// shadow darkens (darkened with the cube in the map, not without it).
#[derive(Clone, Copy, Debug)]
pub struct Received {
    pub cube: usize,
    pub relief: usize,
    pub relief_by_relief: usize,
    pub relief_by_cube: usize,
}

/// `--shadows`: `frames` frames of `scene` (its first directional light
/// casting) with the engine's shadow map, the cube and the relief receiving
/// it, the last one read back; then the same view once with the cube
/// unshadowed and once with the relief unshadowed (the same light), and
/// how many pixels each of them differs from the last frame in; then the
/// map redrawn without the cube, the relief again with and without it
/// ([`Received`]).
pub fn run_shadows(
    engine: &mut Engine,
    scene: &LoadedScene,
    frames: u32,
) -> Result<(Vec<u8>, Received), Error> {
    let (sun, towards_light) = scene
        .desc
        .lights
        .iter()
        .enumerate()
        .find_map(|(i, l)| match l {
            LightDesc::Directional { direction: d, .. } => {
                Some((i, Vec3::new(d[0] as f32, d[1] as f32, d[2] as f32)))
            }
            _ => None,
        })
        .ok_or("--shadows: the scene has no directional light")?;
    let renderer = Renderer::new(engine.asperity_context()?, ShaderCompiler::from_env()?);
    engine.build_cube(renderer.shaders())?;
    let shadows = Shadows::new(engine, renderer.shaders(), towards_light)?;
    let (set_layout, set, flat_set) = shadows.relief_sets();
    // Two records per frame: the shadow map's and the camera's.
    let target = engine.host_target().views_per_frame(2);
    let shading = HostShading::new(relief_hook(sun)).set_layout(set_layout);
    let (mut prepared, _) = renderer.prepare_for_host_shaded(scene, &target, &shading)?;
    renderer.prepare_depth(&mut prepared, &HostDepthTarget::new(SHADOW_FORMAT))?;
    let camera = asperity::scene::camera(&scene.desc);
    let view = camera.view_matrix().as_mat4();
    let projection = camera.projection().as_mat4();
    let cube = engine.cube_vertices().ok_or("the cube is built")?;
    let full = HostViewport::full(engine.desc.width as f32, engine.desc.height as f32);
    let views = [(view, projection, full)];
    let before = |d: &ash::Device, cmd: vk::CommandBuffer, frame: u64| {
        shadows.record(d, cmd, frame, &prepared, Some(cube))
    };
    let hooks = FrameHooks {
        before: Some(&before),
        cube: Some(shadows.receiver()),
    };
    engine.host_set = Some(set);
    for _ in 0..frames {
        engine.frame_views_hooked(&prepared, &views, &FrameWorld::default(), &hooks)?;
    }
    let rgba = engine.read_back()?;
    // The map as the last frame left it (sampled, not rewritten) unless
    // `before` redraws it: the cube unshadowed, then the relief; then the
    // map of the relief alone, the relief with and without it.
    type Before<'a> = dyn Fn(&ash::Device, vk::CommandBuffer, u64) -> Result<(), Error> + 'a;
    let mut frame = |before: Option<&Before>, cube, host_set| -> Result<Vec<u8>, Error> {
        engine.host_set = Some(host_set);
        let hooks = FrameHooks { before, cube };
        engine.frame_views_hooked(&prepared, &views, &FrameWorld::default(), &hooks)?;
        engine.read_back()
    };
    let darkened = |a: &[u8], b: &[u8]| -> Vec<bool> {
        a.chunks_exact(4)
            .zip(b.chunks_exact(4))
            .map(|(a, b)| a != b)
            .collect()
    };
    let cube_plain = frame(None, Some(shadows.unshadowed()), set)?;
    let relief_plain = frame(None, Some(shadows.receiver()), flat_set)?;
    let relief_only: &Before = &|d, cmd, frame| shadows.record(d, cmd, frame, &prepared, None);
    let own = frame(Some(relief_only), Some(shadows.receiver()), set)?;
    let own_plain = frame(None, Some(shadows.receiver()), flat_set)?;
    let by_all = darkened(&rgba, &relief_plain);
    let by_relief = darkened(&own, &own_plain);
    let count = |v: &[bool]| v.iter().filter(|d| **d).count();
    let received = Received {
        cube: count(&darkened(&rgba, &cube_plain)),
        relief: count(&by_all),
        relief_by_relief: count(&by_relief),
        relief_by_cube: by_all
            .iter()
            .zip(&by_relief)
            .filter(|(a, r)| **a && !**r)
            .count(),
    };
    engine.host_set = None;
    drop(prepared);
    shadows.destroy(engine);
    Ok((rgba, received))
}
