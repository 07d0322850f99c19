//! `--shadows`: the engine's own shadow map of the scene's directional
//! light. Each frame, before its main pass, the engine renders its depth-only
//! shadow pass into its own D32_SFLOAT image (SHADOW_MAP x SHADOW_MAP,
//! `directional_shadow_camera` over the scene): its cube with its own
//! vertex-only pipeline, then asperity's floor (pom with depth offset: the
//! relief, marched along the light) and ball (tess-displacement: its
//! displaced triangles) through `HostScene::record_depth`. The main pass
//! draws the cube with a pipeline that samples that map (a comparison
//! sampler, RECEIVER_BIAS), so the cube receives the relief's shadow and its
//! own. asperity's relief receives nothing here: sampling the host's map at
//! the landed point is the host shading hook's job (issue 35, item 1), not
//! built on this branch.

use asperity::prelude::*;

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
const RECEIVER_BIAS: f32 = 0.01 / (2.0 * LIGHT_RADIUS);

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
    caster: (vk::Pipeline, vk::PipelineLayout),
    receiver: (vk::Pipeline, vk::PipelineLayout),
    /// The receiver's pipeline without the map (same layout).
    unshadowed: vk::Pipeline,
    /// The light's view and orthographic projection.
    pub light: (Mat4, Mat4),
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
            let binding = [vk::DescriptorSetLayoutBinding::default()
                .binding(0)
                .descriptor_type(vk::DescriptorType::COMBINED_IMAGE_SAMPLER)
                .descriptor_count(1)
                .stage_flags(vk::ShaderStageFlags::FRAGMENT)];
            let set_layout = d.create_descriptor_set_layout(
                &vk::DescriptorSetLayoutCreateInfo::default().bindings(&binding),
                None,
            )?;
            let sizes = [vk::DescriptorPoolSize::default()
                .ty(vk::DescriptorType::COMBINED_IMAGE_SAMPLER)
                .descriptor_count(1)];
            let pool = d.create_descriptor_pool(
                &vk::DescriptorPoolCreateInfo::default()
                    .max_sets(1)
                    .pool_sizes(&sizes),
                None,
            )?;
            let layouts = [set_layout];
            let set = d.allocate_descriptor_sets(
                &vk::DescriptorSetAllocateInfo::default()
                    .descriptor_pool(pool)
                    .set_layouts(&layouts),
            )?[0];
            let info = [vk::DescriptorImageInfo::default()
                .sampler(sampler)
                .image_view(map.view)
                .image_layout(vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL)];
            d.update_descriptor_sets(
                &[vk::WriteDescriptorSet::default()
                    .dst_set(set)
                    .dst_binding(0)
                    .descriptor_type(vk::DescriptorType::COMBINED_IMAGE_SAMPLER)
                    .image_info(&info)],
                &[],
            );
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

    /// The same cube and light without the map.
    pub fn unshadowed(&self) -> (vk::Pipeline, vk::PipelineLayout, vk::DescriptorSet) {
        (self.unshadowed, self.receiver.1, self.set)
    }

    /// Records frame `frame`'s shadow pass into `cmd`: the cube, then
    /// asperity's `scene` through `record_depth`, into the shadow map,
    /// which ends ready for the main pass's sampling.
    pub fn record(
        &self,
        d: &ash::Device,
        cmd: vk::CommandBuffer,
        frame: u64,
        scene: &HostScene,
        cube: vk::Buffer,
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
            let model = cube_model();
            let mut push = Vec::with_capacity(128);
            for m in [self.light.1 * self.light.0 * model, model] {
                push.extend(m.to_cols_array().iter().flat_map(|f| f.to_le_bytes()));
            }
            d.cmd_bind_pipeline(cmd, vk::PipelineBindPoint::GRAPHICS, self.caster.0);
            d.cmd_push_constants(cmd, self.caster.1, vk::ShaderStageFlags::VERTEX, 0, &push);
            d.cmd_bind_vertex_buffers(cmd, 0, &[cube], &[0]);
            d.cmd_draw(cmd, 36, 1, 0, 0);
            scene.record_depth(
                cmd,
                &FrameInputs {
                    view: self.light.0,
                    projection: self.light.1,
                    viewport: HostViewport {
                        x: 0.0,
                        y: 0.0,
                        width: SHADOW_MAP as f32,
                        height: SHADOW_MAP as f32,
                    },
                    frame,
                    pass: HostPass::Dynamic,
                },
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
            d.destroy_descriptor_set_layout(self.set_layout, None);
            d.destroy_sampler(self.sampler, None);
            d.destroy_image_view(self.map.view, None);
            d.destroy_image(self.map.image, None);
        }
        let allocator = engine.allocator();
        if let Some(a) = self.map.allocation.take()
            && let Ok(mut alloc) = allocator.lock()
        {
            let _ = alloc.free(a);
        }
    }
}

/// The sun of `--shadows` (towards the light, world): low over the ball,
/// so that the ball's displaced shadow falls on the cube's lit faces.
pub const SUN: &str = "lights.0.direction=[-0.6,0.5,0.5]";

/// `--shadows`: `frames` frames of `scene` (its first directional light
/// casting) with the engine's shadow map, the last one read back; then the
/// same view once more with the cube unshadowed (the same light), and the
/// number of pixels where the two differ (where the cube receives a
/// shadow: nothing else samples the map).
pub fn run_shadows(
    engine: &mut Engine,
    scene: &LoadedScene,
    frames: u32,
) -> Result<(Vec<u8>, usize), Error> {
    let towards_light = scene
        .desc
        .lights
        .iter()
        .find_map(|l| match l {
            LightDesc::Directional { direction: d, .. } => {
                Some(Vec3::new(d[0] as f32, d[1] as f32, d[2] as f32))
            }
            _ => None,
        })
        .ok_or("--shadows: the scene has no directional light")?;
    let renderer = Renderer::new(engine.asperity_context()?, ShaderCompiler::from_env()?);
    engine.build_cube(renderer.shaders())?;
    let shadows = Shadows::new(engine, renderer.shaders(), towards_light)?;
    // Two records per frame: the shadow map's and the camera's.
    let target = engine.host_target().views_per_frame(2);
    let (mut prepared, _) = renderer.prepare_for_host(scene, &target)?;
    renderer.prepare_depth(&mut prepared, &HostDepthTarget::new(SHADOW_FORMAT))?;
    let camera = asperity::scene::camera(&scene.desc);
    let view = camera.view_matrix().as_mat4();
    let projection = camera.projection().as_mat4();
    let cube = engine.cube_vertices().ok_or("the cube is built")?;
    let full = HostViewport {
        x: 0.0,
        y: 0.0,
        width: engine.desc.width as f32,
        height: engine.desc.height as f32,
    };
    let before = |d: &ash::Device, cmd: vk::CommandBuffer, frame: u64| {
        shadows.record(d, cmd, frame, &prepared, cube)
    };
    let hooks = FrameHooks {
        before: Some(&before),
        cube: Some(shadows.receiver()),
    };
    for _ in 0..frames {
        engine.frame_views_hooked(
            &prepared,
            &[(view, projection, full)],
            &FrameWorld::default(),
            &hooks,
        )?;
    }
    let rgba = engine.read_back()?;
    let unshadowed = FrameHooks {
        before: None,
        cube: Some(shadows.unshadowed()),
    };
    engine.frame_views_hooked(
        &prepared,
        &[(view, projection, full)],
        &FrameWorld::default(),
        &unshadowed,
    )?;
    let plain = engine.read_back()?;
    drop(prepared);
    shadows.destroy(engine);
    let received = rgba
        .chunks_exact(4)
        .zip(plain.chunks_exact(4))
        .filter(|(a, b)| a != b)
        .count();
    Ok((rgba, received))
}
