//! Recording into a host engine's frame: asperity's draws go into the
//! host's command buffer, inside the host's dynamic rendering or a subpass
//! of its `VkRenderPass` ([`HostTarget`], [`HostPass`]), with the host's
//! camera matrices, colour and depth formats and sample count. Nothing is
//! submitted and nothing waits.
//!
//! # The lifetime contract
//! - [`Renderer::prepare_for_host`] builds everything a scene needs once
//!   (pipelines for the host's formats and pass, maps, meshes, and one set
//!   of per-frame uniform buffers per frame in flight and view). Before any
//!   pipeline it checks the plan's device features against what the host
//!   declared it enabled ([`crate::gpu::ExternalDevice::enabled_features`]):
//!   a missing one is refused in one line naming the feature and what
//!   needs it.
//! - Threads: prepare submits its uploads synchronously on the context's
//!   queue (the [`crate::gpu::ExternalDevice::queue`] the host handed in),
//!   through asperity's own command pool, and returns when they are done.
//!   While it runs the host must not submit to that queue from another
//!   thread (Vulkan's external synchronisation of `vkQueueSubmit`); prepare
//!   on a loading thread while the render thread submits on another queue
//!   is fine. Recording never touches a queue.
//! - [`HostScene::record`] takes `&self`: the per-frame state (the uniform
//!   slots, the views recorded this frame) sits behind a lock inside, so a
//!   frame closure needs no `RefCell`. [`HostScene`] is `Send` and `Sync`;
//!   two threads may record it into two command buffers, one after the
//!   other under that lock. It writes the uniforms of slot
//!   `(frame % frames_in_flight) * views_per_frame + view` (host-visible
//!   memory: a plain copy, no allocation, no wait; `view` counts the
//!   records of the same frame) and records binds and draws. The host must
//!   have waited for the frame that last used that slot (its fence) before
//!   it records the slot again: the usual frames-in-flight discipline.
//! - The pass: [`FrameInputs::pass`] says which kind of pass the host is
//!   recording in; one that is not the pass the scene was prepared for is
//!   refused in one line (a scene built for dynamic rendering drawn inside
//!   a render pass is undefined behaviour that only the validation layer
//!   would report, `VUID-vkCmdDrawIndexed-renderPass-02684`). asperity
//!   cannot read a `VkRenderPass`'s attachments back: that the subpass's
//!   formats and sample count are the [`HostTarget`]'s is the host's
//!   word, which the validation layer checks at the first draw.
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

use std::sync::{Arc, Mutex};

use ash::vk;
use glam::{DMat4, Mat4};

use crate::gpu::{Commands, Context, GraphicsPipeline, RequiredFeatures};
use crate::render::error::RenderError;
use crate::render::host_mesh::{self, HostResources};
pub use crate::render::host_target::{ColorOutput, HostPass, HostTarget};
use crate::render::host_world::{self, FrameWorld, ObjectId};
use crate::render::options::RenderOptions;
use crate::render::plan::Plan;
use crate::render::prepare::{FrameView, Prepared};
use crate::render::record::{main_pass_draws, main_pass_draws_with};
use crate::render::renderer::Renderer;
use crate::render::report::RenderReport;
use crate::scene::desc::LoadedScene;

/// A host frame's viewport, in framebuffer pixels (not `vk::Viewport`: no
/// depth range, which is 0..1).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HostViewport {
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
    pub viewport: HostViewport,
    /// The host's frame counter: slot `frame % frames_in_flight` of the
    /// per-frame uniforms is written (the next view's, when the same frame
    /// records the scene again).
    pub frame: u64,
    /// The kind of pass the host is recording in now: it must be the
    /// [`HostTarget::pass`] the scene was prepared for.
    pub pass: HostPass,
}

impl HostViewport {
    /// The whole of a `width` x `height` target, from its top-left corner.
    pub const fn full(width: f32, height: f32) -> HostViewport {
        HostViewport {
            x: 0.0,
            y: 0.0,
            width,
            height,
        }
    }
}

impl FrameInputs {
    /// Frame `frame` seen through `view` and `projection`, drawn over the
    /// whole `width` x `height` target ([`HostViewport::full`]) in `pass`.
    pub const fn full(
        (view, projection): (Mat4, Mat4),
        (width, height): (f32, f32),
        frame: u64,
        pass: HostPass,
    ) -> FrameInputs {
        FrameInputs {
            view,
            projection,
            viewport: HostViewport::full(width, height),
            frame,
            pass,
        }
    }
}

/// The old name of [`HostViewport`].
#[deprecated(note = "renamed HostViewport (it is not vk::Viewport)")]
pub type Viewport = HostViewport;

/// A scene prepared for a host's targets: record it into the host's frames.
pub struct HostScene {
    ctx: Context,
    prepared: Prepared,
    target: HostTarget,
    /// The frame last recorded and how many views it recorded.
    recorded: Mutex<Option<(u64, u32)>>,
    /// Its [`ObjectId`]s' key.
    key: u64,
    /// The depth-only pipelines of `render::host_depth` (by
    /// [`Prepared::pipelines`] index; `None` for the wireframe overlay)
    /// and the pass they were built for; `None` until prepared.
    pub(crate) depth: Option<(HostPass, Vec<Option<Arc<GraphicsPipeline>>>)>,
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
        self.prepare_for_host_resources(scene, target, diagnostics, &HostResources::new())
    }

    /// [`Renderer::prepare_for_host_with`] drawing the host's own meshes
    /// from its vertex and index buffers and sampling its own images as a
    /// material's maps ([`crate::render::host_mesh`]); refused in one line
    /// where a mesh's layout, a technique, a CPU copy or a texture's format
    /// does not fit.
    pub fn prepare_for_host_resources(
        &self,
        scene: &LoadedScene,
        target: &HostTarget,
        diagnostics: HostDiagnostics,
        resources: &HostResources,
    ) -> Result<(HostScene, RenderReport), RenderError> {
        let options = RenderOptions {
            target: target.formats()?,
            frames_in_flight: target.slots()?,
            wireframe: diagnostics.wireframe,
            flag_back_faces: diagnostics.flag_back_faces,
            ..RenderOptions::default()
        };
        if options.target.extra_color_formats().next().is_some() {
            return Err(RenderError::Input(
                "host target: colour attachments after attachment 0 are written by a host shading hook only (Renderer::prepare_for_host_shaded)".into(),
            ));
        }
        self.prepare_host_scene(scene, target, options, resources)
    }

    /// Plans and prepares `scene` with `options` (made from `target`) into
    /// a [`HostScene`], drawing `resources` (the host's meshes and maps).
    pub(crate) fn prepare_host_scene(
        &self,
        scene: &LoadedScene,
        target: &HostTarget,
        options: RenderOptions,
        resources: &HostResources,
    ) -> Result<(HostScene, RenderReport), RenderError> {
        let mut plan = self.plan(scene, &options)?;
        let host = (*resources != HostResources::new()).then_some(resources);
        if let Some(h) = host {
            host_mesh::apply(&mut plan, scene, h)?;
        }
        let mut report = RenderReport::default();
        let prepared = self.prepare_with_host(scene, plan, &mut report, host)?;
        Ok((
            HostScene {
                ctx: self.context().clone(),
                prepared,
                target: *target,
                recorded: Mutex::new(None),
                key: host_world::scene_key(),
                depth: None,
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

    /// Frames in flight, as the [`HostTarget`] said.
    pub fn frames_in_flight(&self) -> u32 {
        self.target.frames_in_flight
    }

    /// The target the scene was prepared for.
    pub fn target(&self) -> &HostTarget {
        &self.target
    }

    /// The uniform slot of the next record of `frame` and the record count
    /// to keep once the record succeeds (`recorded`: the frame last
    /// recorded and its views so far), refused in one line past
    /// [`HostTarget::views_per_frame`] records of one frame.
    fn next_slot(
        &self,
        recorded: Option<(u64, u32)>,
        frame: u64,
    ) -> Result<(usize, (u64, u32)), RenderError> {
        let views = self.target.views_per_frame;
        let view = match recorded {
            Some((f, n)) if f == frame => n,
            _ => 0,
        };
        if view >= views {
            return Err(RenderError::Input(format!(
                "frame {frame}: record {} of one frame, but the scene was prepared for {views} view(s) per frame (each view needs its own uniform slot: raise HostTarget::views_per_frame)",
                view + 1
            )));
        }
        let fif = u64::from(self.target.frames_in_flight);
        let slot = (frame % fif) as usize * views as usize + view as usize;
        Ok((slot, (frame, view + 1)))
    }

    /// Writes the frame's uniform slot for the host's camera and records
    /// every object's draws into `cmd`, within the host's current pass
    /// ([`FrameInputs::pass`], which must be the prepared one). Sets the
    /// viewport and scissor; binds asperity's pipelines and sets (the host
    /// rebinds its own afterwards). Submits nothing and never waits.
    /// Refused in one line: another kind of pass than the prepared one, a
    /// bad viewport or matrix, more records of one frame than
    /// [`HostTarget::views_per_frame`].
    ///
    /// # Safety
    /// - `cmd` is a primary command buffer of this scene's device, in the
    ///   recording state, inside the pass [`FrameInputs::pass`] names
    ///   (dynamic rendering, or the render pass's subpass begun with inline
    ///   contents) whose colour attachment 0 and depth attachment have the
    ///   [`HostTarget`]'s formats and sample count (and no other colour
    ///   attachments than [`HostTarget::color_attachments`]);
    /// - the GPU has finished the frame that last recorded the same slot.
    pub unsafe fn record(
        &self,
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
        &self,
        cmd: vk::CommandBuffer,
        inputs: &FrameInputs,
        world: &FrameWorld,
    ) -> Result<(), RenderError> {
        // SAFETY: the same contract.
        unsafe { self.record_frame(cmd, inputs, world, false, None) }
    }

    /// [`HostScene::record_world`] with the main pass's pipelines, or with
    /// `depth` the depth-only ones (`render::host_depth`), each checked
    /// against the pass it was prepared for; and for the main pass, the
    /// host's own set bound at set 3 of every draw (`render::host_shading`):
    /// refused in one line where the scene was prepared with a host set
    /// layout and `host_set` is `None`, or the other way round. The
    /// depth-only stages read no host set.
    ///
    /// # Safety
    /// As [`HostScene::record`], with the depth target's pass for `depth`;
    /// `host_set` has the layout handed over at prepare and is valid until
    /// the frame completes.
    pub(crate) unsafe fn record_frame(
        &self,
        cmd: vk::CommandBuffer,
        inputs: &FrameInputs,
        world: &FrameWorld,
        depth: bool,
        host_set: Option<vk::DescriptorSet>,
    ) -> Result<(), RenderError> {
        let wants = self.prepared.plan.target.host_set_layout.is_some();
        if !depth && wants != host_set.is_some() {
            return Err(RenderError::Input(if wants {
                "HostScene::record: the scene was prepared with a host descriptor set layout (HostShading::set_layout): record it with HostScene::record_shaded and the host's set".into()
            } else {
                "HostScene::record_shaded with a host set, but the scene was prepared without a host descriptor set layout (HostShading::set_layout)".into()
            }));
        }
        let (pass, what, pipelines) = match (&self.depth, depth) {
            (_, false) => (self.target.pass, "HostTarget::pass", None),
            (Some((pass, pipelines)), true) => (*pass, "HostDepthTarget::pass", Some(pipelines)),
            (None, true) => {
                return Err(RenderError::Input(
                    "HostScene::record_depth before Renderer::prepare_depth gave the scene its depth-only pipelines".into(),
                ));
            }
        };
        if inputs.pass != pass {
            return Err(RenderError::Input(format!(
                "HostScene::{} inside {}, but the scene was prepared for {} ({what})",
                if depth { "record_depth" } else { "record" },
                inputs.pass.describe(),
                pass.describe()
            )));
        }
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
        // Held until the draws are recorded: one record at a time.
        let mut recorded = self
            .recorded
            .lock()
            .map_err(|_| RenderError::Internal("a host scene's frame lock is poisoned".into()))?;
        let (slot, next) = self.next_slot(*recorded, inputs.frame)?;
        // SAFETY: under the scene's lock, one record writes the slot; the
        // caller's contract says the GPU is done with its previous frame.
        unsafe { host_world::write(&self.prepared, self.key, slot, &view, world) }?;
        // Counted only now: a refused world takes no view of the frame.
        *recorded = Some(next);
        // SAFETY: the caller's contract above.
        let mut cmds = unsafe { Commands::external(&self.ctx, cmd) };
        cmds.set_viewport(v.x, v.y, v.width, v.height);
        let frame_slot = &self.prepared.slots[slot];
        frame_slot.set_host_set(if depth { None } else { host_set });
        match pipelines {
            None => main_pass_draws(&self.prepared, &mut cmds, frame_slot),
            Some(depth) => main_pass_draws_with(&self.prepared, &mut cmds, frame_slot, |k| {
                depth.get(k).and_then(|p| p.as_deref())
            }),
        }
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
