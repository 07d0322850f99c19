//! A host's depth-only pass: the scene recorded into a depth target with
//! no colour attachment, with the light's view and projection (a shadow
//! map) or the camera's (a depth prepass). [`Renderer::prepare_depth`]
//! builds a depth-only pipeline for each of a [`HostScene`]'s pipelines;
//! [`HostScene::record_depth`] records them into the host's pass.
//!
//! What each technique casts is the shape it draws:
//! - the marchers (`steep-parallax`, `pom`, `relief`, `maxmip`,
//!   `cone-step`, `vdm`) keep their fragment stage, compiled with
//!   `ASP_DEPTH_ONLY`: the march runs along the depth view's own ray (for
//!   an orthographic projection, a directional light's, the one direction
//!   +z of its view space; `asp_view_dir` in `glsl/common/relief.glsl`) and
//!   writes the landed point's depth through the depth view's projection
//!   (the pixel depth offset, on in every depth-only variant of a marcher
//!   whatever the material's `depth_offset`), with no shading, no
//!   self-shadow march and no colour output. Their silhouette and closed
//!   block discards cast as they draw.
//! - `tess-displacement` and `mesh-displacement` cast their displaced
//!   geometry (tessellated for the depth view's projection and viewport),
//!   with no fragment stage; a plane's skirt keeps its fragment stage (it
//!   discards above the surface).
//! - every other technique (`normal`, `bump`, `parallax`, ...) casts its
//!   base as it rasterises it, with no fragment stage.
//!
//! Depth bias is the host's: [`HostDepthTarget::depth_bias`] (constant and
//! slope factors of the rasterised depth; the marchers' written depth is
//! not biased by it, `gl_FragDepth` bypasses the polygon offset), or a bias
//! in the comparison where the host samples its map.
//!
//! The depth view takes a uniform slot of the frame like any view: a host
//! that records its camera and one shadow map per frame prepares with
//! [`crate::render::host::HostTarget::views_per_frame`] 2. The scene's
//! inside-the-shell draws are planned from the scene's camera; the depth
//! view's eye (a directional light's view origin) must be outside every
//! relief's shell.

use std::sync::Arc;

use ash::vk;
use glam::{Mat4, Vec3};

use crate::gpu::{Format, GraphicsPipeline};
use crate::render::error::RenderError;
use crate::render::host::{FrameInputs, HostScene};
use crate::render::host_target::HostPass;
use crate::render::host_world::FrameWorld;
use crate::render::options::SubpassTarget;
use crate::render::plan::{DepthOnly, Variant};
use crate::render::renderer::Renderer;
use crate::render::report::RenderReport;
use crate::technique;

/// The host's depth-only target: its depth format and pass (one sample),
/// and the depth bias its pipelines apply.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HostDepthTarget {
    /// `D32_SFLOAT`, `D24_UNORM_S8_UINT`, `D32_SFLOAT_S8_UINT` or `D16_UNORM`.
    pub depth_format: vk::Format,
    /// Dynamic rendering (the default) or a render pass's subpass with a
    /// depth attachment and no colour attachment.
    pub pass: HostPass,
    /// `(constant, slope)` depth bias factors of the rasterised depth
    /// (`vkCmdSetDepthBias`'s meaning; `(0, 0)`: none, the default).
    pub depth_bias: (f32, f32),
}

impl HostDepthTarget {
    /// A dynamic-rendering depth target of `depth_format`, no bias.
    pub fn new(depth_format: vk::Format) -> HostDepthTarget {
        HostDepthTarget {
            depth_format,
            pass: HostPass::Dynamic,
            depth_bias: (0.0, 0.0),
        }
    }

    /// Records into `subpass` of the host's `render_pass` instead.
    pub fn render_pass(self, render_pass: vk::RenderPass, subpass: u32) -> HostDepthTarget {
        HostDepthTarget {
            pass: HostPass::RenderPass {
                render_pass,
                subpass,
            },
            ..self
        }
    }

    /// With `constant` and `slope` depth bias factors.
    pub fn depth_bias(self, constant: f32, slope: f32) -> HostDepthTarget {
        HostDepthTarget {
            depth_bias: (constant, slope),
            ..self
        }
    }

    /// The depth format and subpass, refused in one line: a format that is
    /// not a depth format asperity renders to, a null render pass, a
    /// non-finite bias.
    fn checked(&self) -> Result<(Format, Option<SubpassTarget>), RenderError> {
        let depth = Format::from_vk(self.depth_format)
            .filter(|f| f.is_depth())
            .ok_or_else(|| {
                RenderError::Input(format!(
                    "host depth target format {:?}: expected D32_SFLOAT, D24_UNORM_S8_UINT, D32_SFLOAT_S8_UINT or D16_UNORM",
                    self.depth_format
                ))
            })?;
        let (c, s) = self.depth_bias;
        if !(c.is_finite() && s.is_finite()) {
            return Err(RenderError::Input(format!(
                "host depth target depth_bias ({c}, {s}): expected finite factors"
            )));
        }
        let subpass = self.pass.subpass_target("host depth target")?;
        Ok((depth, subpass))
    }
}

/// A directional light's shadow camera over the sphere of `radius` around
/// `center`: the view from `center + 2 radius * towards_light` looking at
/// `center` (up +y, or +z for a light within 8 degrees of vertical) and an
/// orthographic projection in Vulkan's conventions (y down, depth 0..1)
/// spanning `2 radius` on each side, near `radius` and far `3 radius`
/// (one world unit along the light is `1 / (2 radius)` of depth). For
/// [`HostScene::record_depth`] and for the host's own casters and
/// receivers alike.
pub fn directional_shadow_camera(towards_light: Vec3, center: Vec3, radius: f32) -> (Mat4, Mat4) {
    let d = towards_light.normalize();
    let up = if d.y.abs() > 0.99 { Vec3::Z } else { Vec3::Y };
    let view = Mat4::look_at_rh(center + d * (2.0 * radius), center, up);
    let mut projection =
        Mat4::orthographic_rh(-radius, radius, -radius, radius, radius, 3.0 * radius);
    projection.y_axis.y = -projection.y_axis.y;
    (view, projection)
}

/// The depth-only variant of the plan's `v` for `target`, `None` for the
/// wireframe overlay (it casts nothing).
fn depth_variant(v: &Variant, target: &HostDepthTarget) -> Result<Option<Variant>, RenderError> {
    if v.wireframe {
        return Ok(None);
    }
    let (depth, subpass) = target.checked()?;
    let t = technique::find(v.technique)
        .ok_or_else(|| RenderError::Input(format!("unknown technique '{}'", v.technique)))?;
    // The marchers move depth (and discard misses); the skirt discards.
    let fragment = t.rides_shell || v.skirt;
    let mut specialization = v.specialization.clone();
    if t.rides_shell && !v.skirt {
        // The pixel depth offset on: the relief's landed point is what casts.
        if let Some(param) = t.params.iter().find(|p| p.name == "depth_offset")
            && let technique::ParamBinding::Specialization(id) = param.binding
        {
            specialization.retain(|(i, _)| *i != id);
            specialization.push((id, 1));
            specialization.sort();
        }
    }
    let (c, s) = target.depth_bias;
    Ok(Some(Variant {
        specialization,
        analysis: false,
        flag_back_faces: false,
        target: crate::render::options::TargetFormats {
            depth,
            samples: 1,
            encode_srgb: false,
            subpass,
            // No colour attachment, so no G-buffer, and no host shading
            // hook: the depth-only stages shade nothing.
            extra_colors: [None; crate::render::options::MAX_EXTRA_COLORS],
            hook: None,
            ..v.target
        },
        depth_only: Some(DepthOnly {
            fragment,
            bias_bits: (c.to_bits(), s.to_bits()),
        }),
        ..v.clone()
    }))
}

impl Renderer {
    /// Gives `scene` (prepared by this renderer's
    /// [`Renderer::prepare_for_host`]) a depth-only pipeline for each of
    /// its pipelines, for `target`; [`HostScene::record_depth`] then
    /// records them. Preparing again replaces the previous depth target's.
    /// Refused in one line: a depth format asperity does not render to, a
    /// null render pass, a non-finite bias, a shader that fails to compile.
    pub fn prepare_depth(
        &self,
        scene: &mut HostScene,
        target: &HostDepthTarget,
    ) -> Result<RenderReport, RenderError> {
        let mut report = RenderReport::default();
        let cache = self.pipeline_cache();
        let mut pipelines: Vec<Option<Arc<GraphicsPipeline>>> = Vec::new();
        for v in &scene.plan().variants {
            pipelines.push(match depth_variant(v, target)? {
                Some(d) => Some(cache.get(self.context(), self.shaders(), &d, &mut report)?),
                None => None,
            });
        }
        report.pipeline_cache = self.pipeline_cache().summary(!report.pipelines.is_empty());
        scene.depth = Some((target.pass, pipelines));
        Ok(report)
    }
}

impl HostScene {
    /// Records every object's depth into the host's depth-only pass with
    /// `inputs`' view and projection (a light's: a shadow map; the
    /// camera's: a depth prepass), each technique casting the shape it
    /// draws (see [`crate::render::host_depth`]). Takes the frame's next
    /// uniform slot, as [`HostScene::record`] does. Refused in one line:
    /// no [`Renderer::prepare_depth`] yet, another pass than
    /// [`HostDepthTarget::pass`], and what [`HostScene::record`] refuses.
    ///
    /// # Safety
    /// As [`HostScene::record`], except that the pass has only a depth
    /// attachment, of the [`HostDepthTarget`]'s format and one sample.
    pub unsafe fn record_depth(
        &self,
        cmd: vk::CommandBuffer,
        inputs: &FrameInputs,
    ) -> Result<(), RenderError> {
        // SAFETY: the same contract.
        unsafe { self.record_frame(cmd, inputs, &FrameWorld::default(), true, None) }
    }

    /// [`HostScene::record_depth`] with this frame's placements and lights
    /// ([`HostScene::record_world`]): a shadow map of objects the host
    /// moves this frame.
    ///
    /// # Safety
    /// As [`HostScene::record_depth`].
    pub unsafe fn record_depth_world(
        &self,
        cmd: vk::CommandBuffer,
        inputs: &FrameInputs,
        world: &FrameWorld,
    ) -> Result<(), RenderError> {
        // SAFETY: the same contract.
        unsafe { self.record_frame(cmd, inputs, world, true, None) }
    }
}
