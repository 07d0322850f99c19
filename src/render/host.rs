//! Recording into a host engine's frame: asperity's draws go into the
//! host's command buffer, inside the host's dynamic rendering, with the
//! host's camera matrices, colour and depth formats and sample count.
//! Nothing is submitted and nothing waits.
//!
//! # The lifetime contract
//! - [`Renderer::prepare_for_host`] builds everything a scene needs once
//!   (pipelines for the host's formats, maps, meshes, and one set of
//!   per-frame uniform buffers per frame in flight). It submits its uploads
//!   synchronously on asperity's own command pool and returns when they are
//!   done.
//! - [`HostScene::record`] writes the uniforms of slot
//!   `frame % frames_in_flight` (host-visible memory: a plain copy, no
//!   allocation, no wait) and records binds and draws. The host must have
//!   waited for the frame that last used that slot (its fence) before it
//!   records the slot again: the usual frames-in-flight discipline.
//!   [`HostScene::record_world`] also places objects and gives the frame's
//!   lights, into the same slot ([`crate::render::host_world`]).
//! - Dropping a [`HostScene`] destroys its buffers, images and pipelines at
//!   once. Drop it only after every frame that recorded it has completed on
//!   the GPU (for example after waiting on those frames' fences); asperity
//!   never waits on the host's device for you.
//!
//! [`Retired`] is the frames-in-flight helper for the last rule: hand it a
//! scene (or anything else) with the last frame that recorded it, and
//! collect once the host knows that frame completed.
//!
//! Depth: the relief techniques' pixel depth offset writes the host's depth
//! attachment through the host's projection, so host geometry and relief
//! intersect where the relief's landed point is. The viewport's depth range
//! is 0..1.

use ash::vk;
use glam::{DMat4, Mat4};

use crate::gpu::{Commands, Context, Format, RequiredFeatures};
use crate::render::error::RenderError;
use crate::render::host_world::{self, FrameWorld, ObjectId};
use crate::render::options::{RenderOptions, TargetFormats};
use crate::render::plan::Plan;
use crate::render::prepare::{FrameView, Prepared};
use crate::render::record::main_pass_draws;
use crate::render::renderer::Renderer;
use crate::render::report::RenderReport;
use crate::scene::desc::LoadedScene;

/// The host's attachments, as its dynamic rendering begins them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct HostTarget {
    /// For example `B8G8R8A8_SRGB` (the hardware encodes linear radiance).
    pub color_format: vk::Format,
    /// `D32_SFLOAT`, `D24_UNORM_S8_UINT`, `D32_SFLOAT_S8_UINT` or `D16_UNORM`.
    pub depth_format: vk::Format,
    /// Samples per pixel of both attachments.
    pub samples: u32,
    /// Frames the host records before it waits for the oldest (1..=8).
    pub frames_in_flight: u32,
}

impl HostTarget {
    fn formats(&self) -> Result<TargetFormats, RenderError> {
        let bad = |what: &str, f: vk::Format| {
            RenderError::Input(format!(
                "host target {what} format {f:?}: expected one asperity renders to (colour: B8G8R8A8_SRGB, B8G8R8A8_UNORM, R8G8B8A8_SRGB, R8G8B8A8_UNORM, R16G16B16A16_SFLOAT, R32G32B32A32_SFLOAT; depth: D32_SFLOAT, D24_UNORM_S8_UINT, D32_SFLOAT_S8_UINT, D16_UNORM)"
            ))
        };
        let color = Format::from_vk(self.color_format)
            .filter(|f| {
                matches!(
                    f,
                    Format::Bgra8Srgb
                        | Format::Bgra8Unorm
                        | Format::Rgba8Srgb
                        | Format::Rgba8Unorm
                        | Format::Rgba16Float
                        | Format::Rgba32Float
                )
            })
            .ok_or_else(|| bad("colour", self.color_format))?;
        let depth = Format::from_vk(self.depth_format)
            .filter(|f| f.is_depth())
            .ok_or_else(|| bad("depth", self.depth_format))?;
        if !self.samples.is_power_of_two() || self.samples > 64 {
            return Err(RenderError::Input(format!(
                "host target: {} samples per pixel; expected 1, 2, 4, 8, 16, 32 or 64",
                self.samples
            )));
        }
        Ok(TargetFormats {
            color,
            depth,
            samples: self.samples,
        })
    }
}

/// A host frame's viewport, in framebuffer pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Viewport {
    /// Left edge, framebuffer pixels.
    pub x: f32,
    /// Top edge, framebuffer pixels (Vulkan's y down).
    pub y: f32,
    /// Width in pixels (positive and finite, else the frame is refused).
    pub width: f32,
    /// Height in pixels (positive and finite, else the frame is refused).
    pub height: f32,
}

/// What one host frame gives asperity.
#[derive(Clone, Copy, Debug)]
pub struct FrameInputs {
    /// World to view (right-handed view space, looking down -z).
    pub view: Mat4,
    /// View to Vulkan clip space (y down, depth 0..1), as the host's own
    /// draws use it.
    pub projection: Mat4,
    /// Where in the host's targets asperity draws (viewport and scissor).
    pub viewport: Viewport,
    /// The host's frame counter: slot `frame % frames_in_flight` of the
    /// per-frame uniforms is written.
    pub frame: u64,
}

/// A scene prepared for a host's targets: record it into the host's frames.
pub struct HostScene {
    ctx: Context,
    prepared: Prepared,
    /// Its [`ObjectId`]s' key.
    key: u64,
}

/// The renderer's diagnostic variants a host frame may draw (both off by
/// default): what `render --wireframe` and `--flag-back-faces` draw.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct HostDiagnostics {
    /// Overlay every drawn triangle's edges (needs `fillModeNonSolid`).
    pub wireframe: bool,
    /// Cull nothing and paint back faces magenta.
    pub flag_back_faces: bool,
}

impl Renderer {
    /// Plans and prepares `scene` for the host's `target`: pipelines for its
    /// formats and sample count, and `target.frames_in_flight` sets of
    /// per-frame uniforms. Refused in one line: a multi-pass technique (it
    /// needs its own accumulation target), a format asperity does not
    /// render to, or a device feature the scene needs and the device lacks.
    pub fn prepare_for_host(
        &self,
        scene: &LoadedScene,
        target: &HostTarget,
    ) -> Result<(HostScene, RenderReport), RenderError> {
        self.prepare_for_host_with(scene, target, HostDiagnostics::default())
    }

    /// [`Renderer::prepare_for_host`] with the wireframe overlay or the
    /// back-face flag (a viewer's toggles).
    pub fn prepare_for_host_with(
        &self,
        scene: &LoadedScene,
        target: &HostTarget,
        diagnostics: HostDiagnostics,
    ) -> Result<(HostScene, RenderReport), RenderError> {
        let options = RenderOptions {
            target: target.formats()?,
            frames_in_flight: target.frames_in_flight,
            wireframe: diagnostics.wireframe,
            flag_back_faces: diagnostics.flag_back_faces,
            ..RenderOptions::default()
        };
        if target.frames_in_flight == 0 {
            return Err(RenderError::Input(
                "host target: 0 frames in flight; expected 1..=8".into(),
            ));
        }
        let plan = self.plan(scene, &options)?;
        let mut report = RenderReport::default();
        let prepared = self.prepare(scene, plan, &mut report)?;
        Ok((
            HostScene {
                ctx: self.context().clone(),
                prepared,
                key: host_world::scene_key(),
            },
            report,
        ))
    }
}

impl HostScene {
    /// Every decision the preparation followed.
    pub fn plan(&self) -> &Plan {
        &self.prepared.plan
    }

    /// The device features this scene uses (what the host's device must
    /// have enabled; checked at prepare).
    pub fn required_features(&self) -> RequiredFeatures {
        self.prepared.plan.required_features()
    }

    /// The handle of the scene's object `name` (`[[objects]]`'s `name`,
    /// else `object{index}`), for placing it per frame ([`FrameWorld`]).
    pub fn object(&self, name: &str) -> Option<ObjectId> {
        host_world::object_id(&self.prepared, self.key, name)
    }

    /// Slots of per-frame uniforms.
    pub fn frames_in_flight(&self) -> u32 {
        self.prepared.plan.frames_in_flight
    }

    /// Writes frame slot `inputs.frame % frames_in_flight` for the host's
    /// camera and records every object's draws into `cmd`, within the
    /// host's current dynamic rendering. Sets the viewport and scissor;
    /// binds asperity's pipelines and sets (the host rebinds its own
    /// afterwards). Submits nothing and never waits.
    ///
    /// # Safety
    /// - `cmd` is a primary command buffer of this scene's device, in the
    ///   recording state, inside a dynamic rendering instance whose colour
    ///   attachment 0 and depth attachment have the [`HostTarget`]'s formats
    ///   and sample count (and no other colour attachments);
    /// - the GPU has finished the frame that last recorded the same slot.
    pub unsafe fn record(
        &mut self,
        cmd: vk::CommandBuffer,
        inputs: &FrameInputs,
    ) -> Result<(), RenderError> {
        // SAFETY: the same contract.
        unsafe { self.record_world(cmd, inputs, &FrameWorld::default()) }
    }

    /// [`HostScene::record`] with this frame's placements of objects and
    /// its lights (`render::host_world`): written into the same slot, so
    /// nothing is prepared again and nothing waits. A placement or light
    /// the scene cannot take is refused in one line before anything is
    /// written or recorded.
    ///
    /// # Safety
    /// As [`HostScene::record`].
    pub unsafe fn record_world(
        &mut self,
        cmd: vk::CommandBuffer,
        inputs: &FrameInputs,
        world: &FrameWorld,
    ) -> Result<(), RenderError> {
        let slot = (inputs.frame % u64::from(self.frames_in_flight())) as usize;
        let v = inputs.viewport;
        if !(v.width > 0.0 && v.height > 0.0 && v.width.is_finite() && v.height.is_finite()) {
            return Err(RenderError::Input(format!(
                "frame viewport {} x {}: expected a positive, finite size",
                v.width, v.height
            )));
        }
        let view = FrameView::Host {
            view: inputs.view.as_dmat4(),
            projection: inputs.projection.as_dmat4(),
            viewport: [v.width, v.height],
        };
        if !finite(&inputs.view.as_dmat4()) || !finite(&inputs.projection.as_dmat4()) {
            return Err(RenderError::Input(
                "frame view or projection matrix has a non-finite entry".into(),
            ));
        }
        host_world::write(&mut self.prepared, self.key, slot, &view, world)?;
        // SAFETY: the caller's contract above.
        let mut cmds = unsafe { Commands::external(&self.ctx, cmd) };
        cmds.set_viewport(v.x, v.y, v.width, v.height);
        main_pass_draws(&self.prepared, &mut cmds, &self.prepared.slots[slot]);
        Ok(())
    }
}

fn finite(m: &DMat4) -> bool {
    m.to_cols_array().iter().all(|x| x.is_finite())
}

/// Values kept until the GPU is done with the frames that used them: the
/// frames-in-flight helper for dropping a [`HostScene`] (or a renderer, or
/// a host's own resources) mid-run without waiting on the device.
///
/// The host numbers its frames (the same counter as [`FrameInputs::frame`])
/// and knows, from its fences, the newest frame that has completed.
pub struct Retired<T> {
    pending: std::collections::VecDeque<(u64, T)>,
}

impl<T> Default for Retired<T> {
    fn default() -> Self {
        Retired {
            pending: std::collections::VecDeque::new(),
        }
    }
}

impl<T> Retired<T> {
    /// An empty set.
    pub fn new() -> Self {
        Self::default()
    }

    /// Keeps `value` until frame `last_frame` (the last frame that recorded
    /// it) has completed.
    pub fn retire(&mut self, last_frame: u64, value: T) {
        let at = self
            .pending
            .iter()
            .position(|(f, _)| *f > last_frame)
            .unwrap_or(self.pending.len());
        self.pending.insert(at, (last_frame, value));
    }

    /// Drops every value whose last frame is at most `completed` (every
    /// frame up to and including it has finished on the GPU); returns how
    /// many were dropped.
    pub fn collect(&mut self, completed: u64) -> usize {
        let mut n = 0;
        while self.pending.front().is_some_and(|(f, _)| *f <= completed) {
            self.pending.pop_front();
            n += 1;
        }
        n
    }

    /// Values still waiting.
    pub fn len(&self) -> usize {
        self.pending.len()
    }

    /// Nothing is waiting.
    pub fn is_empty(&self) -> bool {
        self.pending.is_empty()
    }
}
