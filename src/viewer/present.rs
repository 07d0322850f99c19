//! The window's swapchain and the frames in flight that draw into it.
//!
//! Ownership and sync: the presenter owns the surface, the swapchain (its
//! images, views and one "rendered" semaphore per image, so a semaphore is
//! never re-signalled before its present consumed it), one depth image at
//! the swapchain's size, and per frame slot (`frame % FRAMES_IN_FLIGHT`) a
//! command pool and buffer, a fence, an "acquired" semaphore, two
//! timestamps and a pipeline-statistics query. Before a slot is recorded
//! again its fence is waited on; that wait is also what tells the caller
//! which frame has completed (for [`crate::render::host::Retired`]).
//! Recreating the swapchain waits for the device to go idle first (resizes
//! are rare; a frame in flight may still use the old images).
//!
//! The viewer is the one module besides `gpu` that calls ash itself: the
//! window-system objects (surface, swapchain, present) exist only here.

use ash::vk;

use crate::gpu::{
    Buffer, BufferUsage, Commands, Context, Format, GpuError, Image, ImageDesc, ImageUsage,
    MemoryKind, PipelineStatisticsPool, TimestampPool,
};
use crate::viewer::ViewerError;

/// Frames recorded before the oldest is waited on.
pub const FRAMES_IN_FLIGHT: u32 = 2;

/// The depth format of the viewer's depth attachment.
pub const DEPTH_FORMAT: vk::Format = vk::Format::D32_SFLOAT;

fn lost_or(call: &'static str) -> impl Fn(vk::Result) -> ViewerError {
    move |result| {
        if result == vk::Result::ERROR_DEVICE_LOST {
            ViewerError::DeviceLost(call)
        } else {
            ViewerError::Gpu(GpuError::Vk { call, result })
        }
    }
}

/// A pending screenshot: the buffer the frame's scene is copied into.
struct Capture {
    buffer: Buffer,
    name: String,
    width: u32,
    height: u32,
}

struct Slot {
    pool: vk::CommandPool,
    cmd: vk::CommandBuffer,
    fence: vk::Fence,
    acquired: vk::Semaphore,
    timestamps: TimestampPool,
    statistics: Option<PipelineStatisticsPool>,
    /// The frame number last recorded into this slot.
    frame: Option<u64>,
    capture: Option<Capture>,
}

struct Chain {
    raw: vk::SwapchainKHR,
    images: Vec<vk::Image>,
    views: Vec<vk::ImageView>,
    rendered: Vec<vk::Semaphore>,
    extent: vk::Extent2D,
    depth: Image,
}

/// What a finished frame measured, read when its slot is reused.
#[derive(Clone, Debug, Default)]
pub struct FrameResult {
    /// The frame's number.
    pub frame: u64,
    /// GPU time of the scene's draws (between the two timestamps), ms.
    pub gpu_ms: f64,
    /// Clipping primitives (triangles after tessellation) of the scene's draws.
    pub primitives: Option<u64>,
    /// A screenshot it captured: the file name asked for and its pixels.
    pub screenshot: Option<(String, image::RgbaImage)>,
}

/// What one frame draws, given to [`Presenter::frame`].
pub struct FrameWork<'a> {
    /// Linear RGB the scene pass clears to (the plan's background).
    pub clear: [f32; 3],
    /// Records the scene's draws inside the scene pass (viewport: the whole swapchain).
    pub scene: &'a mut dyn FnMut(vk::CommandBuffer, vk::Extent2D) -> Result<(), ViewerError>,
    /// Records the overlay's draws inside a second pass that loads the scene's pixels.
    pub overlay: &'a mut dyn FnMut(vk::CommandBuffer, vk::Extent2D) -> Result<(), ViewerError>,
    /// Copy the frame to a PNG of this name: the scene alone, or with the
    /// overlay drawn over it (`true`).
    pub screenshot: Option<(String, bool)>,
}

/// The surface, swapchain and frames in flight of one window.
pub struct Presenter {
    ctx: Context,
    surface_loader: ash::khr::surface::Instance,
    surface: vk::SurfaceKHR,
    loader: ash::khr::swapchain::Device,
    format: vk::Format,
    chain: Option<Chain>,
    slots: Vec<Slot>,
    /// The next frame's number (also the host's frame counter).
    next_frame: u64,
    stale: bool,
}

impl Presenter {
    /// A presenter for `surface` (created on `ctx`'s instance; the
    /// presenter destroys it).
    pub fn new(ctx: &Context, surface: vk::SurfaceKHR) -> Result<Presenter, ViewerError> {
        let shared = &ctx.shared;
        let surface_loader = ash::khr::surface::Instance::new(&shared._entry, &shared.instance);
        let loader = ash::khr::swapchain::Device::new(&shared.instance, &shared.device);
        let destroy_surface = || unsafe { surface_loader.destroy_surface(surface, None) };
        // SAFETY: the surface and physical device belong to this instance.
        let supported = unsafe {
            surface_loader.get_physical_device_surface_support(
                shared.physical,
                shared.queue_family,
                surface,
            )
        };
        if supported != Ok(true) {
            destroy_surface();
            return Err(ViewerError::Window(format!(
                "the device '{}' cannot present to this window from queue family {}",
                ctx.info().name,
                shared.queue_family
            )));
        }
        let formats =
            unsafe { surface_loader.get_physical_device_surface_formats(shared.physical, surface) }
                .map_err(lost_or("vkGetPhysicalDeviceSurfaceFormatsKHR"))
                .inspect_err(|_| destroy_surface())?;
        let format = [vk::Format::B8G8R8A8_SRGB, vk::Format::R8G8B8A8_SRGB]
            .into_iter()
            .find(|f| {
                formats
                    .iter()
                    .any(|s| s.format == *f && s.color_space == vk::ColorSpaceKHR::SRGB_NONLINEAR)
            });
        let Some(format) = format else {
            destroy_surface();
            return Err(ViewerError::Window(format!(
                "the window offers no sRGB swapchain format (B8G8R8A8_SRGB or R8G8B8A8_SRGB); it has {:?}",
                formats.iter().map(|f| f.format).collect::<Vec<_>>()
            )));
        };
        let mut slots = Vec::new();
        for i in 0..FRAMES_IN_FLIGHT {
            match Slot::new(ctx, i) {
                Ok(s) => slots.push(s),
                Err(e) => {
                    for s in slots {
                        s.destroy(&shared.device);
                    }
                    destroy_surface();
                    return Err(e);
                }
            }
        }
        Ok(Presenter {
            ctx: ctx.clone(),
            surface_loader,
            surface,
            loader,
            format,
            chain: None,
            slots,
            next_frame: 0,
            stale: true,
        })
    }

    /// The swapchain's colour format (what the scene's pipelines draw into).
    pub fn format(&self) -> vk::Format {
        self.format
    }

    /// The swapchain's size, `None` before the first or while minimised.
    pub fn extent(&self) -> Option<vk::Extent2D> {
        self.chain.as_ref().map(|c| c.extent)
    }

    /// Marks the swapchain for recreation before the next frame (a resize).
    pub fn invalidate(&mut self) {
        self.stale = true;
    }

    /// The next frame's number.
    pub fn next_frame(&self) -> u64 {
        self.next_frame
    }

    /// Recreates the swapchain for the surface's current size (`window`:
    /// the size to use when the surface leaves it to the swapchain).
    /// Returns false when the window has no area (minimised): no swapchain
    /// then, and nothing to draw.
    fn recreate(&mut self, window: [u32; 2]) -> Result<bool, ViewerError> {
        let shared = &self.ctx.shared;
        // SAFETY: every frame that used the old chain is done after the wait.
        unsafe { shared.device.device_wait_idle() }.map_err(lost_or("vkDeviceWaitIdle"))?;
        let caps = unsafe {
            self.surface_loader
                .get_physical_device_surface_capabilities(shared.physical, self.surface)
        }
        .map_err(lost_or("vkGetPhysicalDeviceSurfaceCapabilitiesKHR"))?;
        let extent = if caps.current_extent.width != u32::MAX {
            caps.current_extent
        } else {
            vk::Extent2D {
                width: window[0].clamp(caps.min_image_extent.width, caps.max_image_extent.width),
                height: window[1].clamp(caps.min_image_extent.height, caps.max_image_extent.height),
            }
        };
        let old = self.chain.take();
        if extent.width == 0 || extent.height == 0 {
            if let Some(c) = old {
                self.destroy_chain(c, true);
            }
            return Ok(false);
        }
        if !caps
            .supported_usage_flags
            .contains(vk::ImageUsageFlags::TRANSFER_SRC)
        {
            return Err(ViewerError::Window(
                "the swapchain images cannot be copied from (no TRANSFER_SRC usage): screenshots are impossible".into(),
            ));
        }
        let mut count = caps.min_image_count + 1;
        if caps.max_image_count > 0 {
            count = count.min(caps.max_image_count);
        }
        let info = vk::SwapchainCreateInfoKHR::default()
            .surface(self.surface)
            .min_image_count(count)
            .image_format(self.format)
            .image_color_space(vk::ColorSpaceKHR::SRGB_NONLINEAR)
            .image_extent(extent)
            .image_array_layers(1)
            .image_usage(vk::ImageUsageFlags::COLOR_ATTACHMENT | vk::ImageUsageFlags::TRANSFER_SRC)
            .image_sharing_mode(vk::SharingMode::EXCLUSIVE)
            .pre_transform(caps.current_transform)
            .composite_alpha(vk::CompositeAlphaFlagsKHR::OPAQUE)
            .present_mode(vk::PresentModeKHR::FIFO)
            .clipped(true)
            .old_swapchain(old.as_ref().map_or(vk::SwapchainKHR::null(), |c| c.raw));
        let created = unsafe { self.loader.create_swapchain(&info, None) };
        if let Some(c) = old {
            self.destroy_chain(c, true);
        }
        let raw = created.map_err(lost_or("vkCreateSwapchainKHR"))?;
        let chain = self.build_chain(raw, extent);
        match chain {
            Ok(c) => {
                self.chain = Some(c);
                Ok(true)
            }
            Err(e) => {
                unsafe { self.loader.destroy_swapchain(raw, None) };
                Err(e)
            }
        }
    }

    fn build_chain(
        &self,
        raw: vk::SwapchainKHR,
        extent: vk::Extent2D,
    ) -> Result<Chain, ViewerError> {
        let device = &self.ctx.shared.device;
        let images = unsafe { self.loader.get_swapchain_images(raw) }
            .map_err(lost_or("vkGetSwapchainImagesKHR"))?;
        let depth = Image::new(
            &self.ctx,
            &ImageDesc::new_2d(Format::D32Float, extent.width, extent.height)
                .usage(ImageUsage::DEPTH_ATTACHMENT)
                .name("viewer depth"),
        )?;
        let mut chain = Chain {
            raw: vk::SwapchainKHR::null(),
            images: Vec::new(),
            views: Vec::new(),
            rendered: Vec::new(),
            extent,
            depth,
        };
        for &image in &images {
            let view_info = vk::ImageViewCreateInfo::default()
                .image(image)
                .view_type(vk::ImageViewType::TYPE_2D)
                .format(self.format)
                .subresource_range(color_range());
            let made = unsafe { device.create_image_view(&view_info, None) }
                .map_err(lost_or("vkCreateImageView"))
                .and_then(|v| {
                    chain.views.push(v);
                    unsafe { device.create_semaphore(&vk::SemaphoreCreateInfo::default(), None) }
                        .map_err(lost_or("vkCreateSemaphore"))
                });
            match made {
                Ok(s) => chain.rendered.push(s),
                Err(e) => {
                    self.destroy_chain(chain, false);
                    return Err(e);
                }
            }
        }
        chain.images = images;
        chain.raw = raw;
        Ok(chain)
    }

    fn destroy_chain(&self, c: Chain, swapchain: bool) {
        let device = &self.ctx.shared.device;
        // SAFETY: callers waited for the device to go idle.
        unsafe {
            for v in c.views {
                device.destroy_image_view(v, None);
            }
            for s in c.rendered {
                device.destroy_semaphore(s, None);
            }
            if swapchain && c.raw != vk::SwapchainKHR::null() {
                self.loader.destroy_swapchain(c.raw, None);
            }
        }
        drop(c.depth);
    }

    /// Waits for slot `frame % FRAMES_IN_FLIGHT`'s last frame and returns
    /// what it measured (`None` if the slot was never used).
    fn reclaim(&mut self, slot: usize) -> Result<Option<FrameResult>, ViewerError> {
        let device = &self.ctx.shared.device;
        let s = &mut self.slots[slot];
        let Some(frame) = s.frame.take() else {
            return Ok(None);
        };
        unsafe { device.wait_for_fences(&[s.fence], true, u64::MAX) }
            .map_err(lost_or("vkWaitForFences"))?;
        let gpu_ms = s.timestamps.interval_ns(0, 1)? / 1e6;
        let primitives = match &s.statistics {
            Some(p) => p
                .read(0)?
                .iter()
                .find(|(n, _)| *n == "clipping_primitives")
                .map(|(_, v)| *v),
            None => None,
        };
        let screenshot = match s.capture.take() {
            Some(c) => Some((c.name.clone(), capture_image(&c, self.format)?)),
            None => None,
        };
        Ok(Some(FrameResult {
            frame,
            gpu_ms,
            primitives,
            screenshot,
        }))
    }

    /// Draws and presents one frame. Returns `Ok(None)` without drawing
    /// when the window has no area (minimised), else the result of the
    /// frame that last used this slot (now complete) and this frame's number.
    pub fn frame(
        &mut self,
        window: [u32; 2],
        work: FrameWork<'_>,
    ) -> Result<Option<(u64, Option<FrameResult>)>, ViewerError> {
        if self.stale || self.chain.is_none() {
            if !self.recreate(window)? {
                return Ok(None);
            }
            self.stale = false;
        }
        let frame = self.next_frame;
        let si = (frame % u64::from(FRAMES_IN_FLIGHT)) as usize;
        let done = self.reclaim(si)?;
        let Some(index) = self.acquire(si)? else {
            return Ok(Some((frame, done)));
        };
        let capture = self.record(si, index, work)?;
        self.submit_and_present(si, index, frame, capture)?;
        Ok(Some((frame, done)))
    }

    /// Acquires the next swapchain image for slot `si` (signalling its
    /// "acquired" semaphore) and returns its index; `None` when the
    /// swapchain is out of date. Out of date or suboptimal, the chain is
    /// marked stale and recreated before the next frame.
    fn acquire(&mut self, si: usize) -> Result<Option<usize>, ViewerError> {
        let chain = self.chain.as_ref().expect("a chain after recreate");
        let acquired = unsafe {
            self.loader.acquire_next_image(
                chain.raw,
                u64::MAX,
                self.slots[si].acquired,
                vk::Fence::null(),
            )
        };
        match acquired {
            Ok((i, suboptimal)) => {
                if suboptimal {
                    self.stale = true;
                }
                Ok(Some(i as usize))
            }
            Err(vk::Result::ERROR_OUT_OF_DATE_KHR) => {
                self.stale = true;
                Ok(None)
            }
            Err(e) => Err(lost_or("vkAcquireNextImageKHR")(e)),
        }
    }

    /// Records slot `si`'s command buffer for swapchain image `index`: the
    /// scene pass between the two timestamps (and the statistics query),
    /// then the overlay pass, the screenshot's copy, and the transition to
    /// present. Returns the pending screenshot.
    fn record(
        &self,
        si: usize,
        index: usize,
        work: FrameWork<'_>,
    ) -> Result<Option<Capture>, ViewerError> {
        let device = &self.ctx.shared.device;
        let chain = self.chain.as_ref().expect("a chain after recreate");
        let extent = chain.extent;
        let slot = &self.slots[si];
        let image = chain.images[index];
        let view = chain.views[index];
        let cmd = slot.cmd;
        unsafe {
            device
                .reset_command_pool(slot.pool, vk::CommandPoolResetFlags::empty())
                .map_err(lost_or("vkResetCommandPool"))?;
            device
                .begin_command_buffer(
                    cmd,
                    &vk::CommandBufferBeginInfo::default()
                        .flags(vk::CommandBufferUsageFlags::ONE_TIME_SUBMIT),
                )
                .map_err(lost_or("vkBeginCommandBuffer"))?;
        }
        // SAFETY: `cmd` is recording and used by nothing else.
        let mut cmds = unsafe { Commands::external(&self.ctx, cmd) };
        cmds.reset_timestamps(&slot.timestamps);
        if let Some(p) = &slot.statistics {
            cmds.reset_statistics(p);
        }
        to_attachments(device, cmd, image, chain.depth.raw);
        cmds.write_timestamp(&slot.timestamps, 0, false);
        if let Some(p) = &slot.statistics {
            cmds.begin_statistics(p, 0);
        }
        let c = work.clear;
        begin(
            device,
            cmd,
            view,
            Some(chain.depth.view),
            extent,
            Some([c[0], c[1], c[2], 1.0]),
        );
        (work.scene)(cmd, extent)?;
        unsafe { device.cmd_end_rendering(cmd) };
        if let Some(p) = &slot.statistics {
            cmds.end_statistics(p, 0);
        }
        cmds.write_timestamp(&slot.timestamps, 1, true);
        let capture = self.overlay_pass(cmd, image, view, extent, work)?;
        barrier(
            device,
            cmd,
            image,
            color_range(),
            (
                vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL,
                vk::PipelineStageFlags2::COLOR_ATTACHMENT_OUTPUT,
                vk::AccessFlags2::COLOR_ATTACHMENT_WRITE,
            ),
            (
                vk::ImageLayout::PRESENT_SRC_KHR,
                vk::PipelineStageFlags2::BOTTOM_OF_PIPE,
                vk::AccessFlags2::NONE,
            ),
        );
        drop(cmds);
        unsafe { device.end_command_buffer(cmd) }.map_err(lost_or("vkEndCommandBuffer"))?;
        Ok(capture)
    }

    /// Records the overlay pass over the scene's pixels in `image`, and the
    /// screenshot's copy before it (the scene alone) or after it (with the
    /// overlay), as `work` asks.
    fn overlay_pass(
        &self,
        cmd: vk::CommandBuffer,
        image: vk::Image,
        view: vk::ImageView,
        extent: vk::Extent2D,
        work: FrameWork<'_>,
    ) -> Result<Option<Capture>, ViewerError> {
        let device = &self.ctx.shared.device;
        let (shot, with_overlay) = match work.screenshot {
            Some((name, overlay)) => (Some(name), overlay),
            None => (None, false),
        };
        let mut capture = None;
        if !with_overlay {
            if let Some(name) = shot.clone() {
                capture = Some(copy_out(&self.ctx, device, cmd, image, extent, name)?);
            }
        }
        begin(device, cmd, view, None, extent, None);
        (work.overlay)(cmd, extent)?;
        unsafe { device.cmd_end_rendering(cmd) };
        if with_overlay {
            if let Some(name) = shot {
                capture = Some(copy_out(&self.ctx, device, cmd, image, extent, name)?);
            }
        }
        Ok(capture)
    }

    /// Submits slot `si`'s recorded commands (waiting on its "acquired"
    /// semaphore, signalling image `index`'s "rendered" one and the slot's
    /// fence) and presents the image; the slot then holds `frame` and its
    /// pending screenshot.
    fn submit_and_present(
        &mut self,
        si: usize,
        index: usize,
        frame: u64,
        capture: Option<Capture>,
    ) -> Result<(), ViewerError> {
        let device = &self.ctx.shared.device;
        let chain = self.chain.as_ref().expect("a chain after recreate");
        let rendered = chain.rendered[index];
        let slot = &mut self.slots[si];
        let cmd = slot.cmd;
        let waits = [vk::SemaphoreSubmitInfo::default()
            .semaphore(slot.acquired)
            .stage_mask(vk::PipelineStageFlags2::COLOR_ATTACHMENT_OUTPUT)];
        let signals = [vk::SemaphoreSubmitInfo::default()
            .semaphore(rendered)
            .stage_mask(vk::PipelineStageFlags2::ALL_COMMANDS)];
        let buffers = [vk::CommandBufferSubmitInfo::default().command_buffer(cmd)];
        let submit = vk::SubmitInfo2::default()
            .wait_semaphore_infos(&waits)
            .command_buffer_infos(&buffers)
            .signal_semaphore_infos(&signals);
        let swapchains = [chain.raw];
        let indices = [index as u32];
        let wait_present = [rendered];
        let present = vk::PresentInfoKHR::default()
            .wait_semaphores(&wait_present)
            .swapchains(&swapchains)
            .image_indices(&indices);
        if self.ctx.next_submission().1 {
            // ASPERITY_FAULT: this frame is failed as a lost device, unsubmitted.
            return Err(ViewerError::DeviceLost(
                "vkQueueSubmit2 (injected by ASPERITY_FAULT)",
            ));
        }
        let presented = {
            let _q = self.ctx.shared.queue_lock.lock();
            let queue = self.ctx.shared.queue;
            unsafe {
                device
                    .reset_fences(&[slot.fence])
                    .map_err(lost_or("vkResetFences"))?;
                device
                    .queue_submit2(queue, &[submit], slot.fence)
                    .map_err(lost_or("vkQueueSubmit2"))?;
                self.loader.queue_present(queue, &present)
            }
        };
        slot.frame = Some(frame);
        slot.capture = capture;
        self.next_frame += 1;
        match presented {
            Ok(false) => {}
            Ok(true) | Err(vk::Result::ERROR_OUT_OF_DATE_KHR) => self.stale = true,
            Err(e) => return Err(lost_or("vkQueuePresentKHR")(e)),
        }
        Ok(())
    }

    /// Waits for every frame in flight and returns their results (the
    /// screenshots of the last frames among them).
    pub fn finish(&mut self) -> Result<Vec<FrameResult>, ViewerError> {
        let mut out = Vec::new();
        let first = self.next_frame;
        for k in 0..u64::from(FRAMES_IN_FLIGHT) {
            let si = ((first + k) % u64::from(FRAMES_IN_FLIGHT)) as usize;
            if let Some(r) = self.reclaim(si)? {
                out.push(r);
            }
        }
        Ok(out)
    }
}

impl Slot {
    fn new(ctx: &Context, i: u32) -> Result<Slot, ViewerError> {
        let device = &ctx.shared.device;
        let pool = unsafe {
            device.create_command_pool(
                &vk::CommandPoolCreateInfo::default().queue_family_index(ctx.shared.queue_family),
                None,
            )
        }
        .map_err(lost_or("vkCreateCommandPool"))?;
        let made = (|| -> Result<Slot, ViewerError> {
            let cmd = unsafe {
                device.allocate_command_buffers(
                    &vk::CommandBufferAllocateInfo::default()
                        .command_pool(pool)
                        .level(vk::CommandBufferLevel::PRIMARY)
                        .command_buffer_count(1),
                )
            }
            .map_err(lost_or("vkAllocateCommandBuffers"))?[0];
            let fence = unsafe {
                device.create_fence(
                    &vk::FenceCreateInfo::default().flags(vk::FenceCreateFlags::SIGNALED),
                    None,
                )
            }
            .map_err(lost_or("vkCreateFence"))?;
            let acquired =
                match unsafe { device.create_semaphore(&vk::SemaphoreCreateInfo::default(), None) }
                {
                    Ok(s) => s,
                    Err(e) => {
                        unsafe { device.destroy_fence(fence, None) };
                        return Err(lost_or("vkCreateSemaphore")(e));
                    }
                };
            let pools = TimestampPool::new(ctx, 2).and_then(|t| {
                let stats = if ctx.info().features.pipeline_statistics_query {
                    Some(PipelineStatisticsPool::new(ctx, 1)?)
                } else {
                    None
                };
                Ok((t, stats))
            });
            match pools {
                Ok((timestamps, statistics)) => Ok(Slot {
                    pool,
                    cmd,
                    fence,
                    acquired,
                    timestamps,
                    statistics,
                    frame: None,
                    capture: None,
                }),
                Err(e) => {
                    unsafe {
                        device.destroy_fence(fence, None);
                        device.destroy_semaphore(acquired, None);
                    }
                    Err(ViewerError::Gpu(e))
                }
            }
        })();
        if made.is_err() {
            unsafe { device.destroy_command_pool(pool, None) };
        } else {
            log::debug!("viewer frame slot {i} ready");
        }
        made
    }

    fn destroy(self, device: &ash::Device) {
        // SAFETY: the device is idle (callers wait) or the slot never ran.
        unsafe {
            device.destroy_fence(self.fence, None);
            device.destroy_semaphore(self.acquired, None);
            device.destroy_command_pool(self.pool, None);
        }
    }
}

impl Drop for Presenter {
    fn drop(&mut self) {
        let device = self.ctx.shared.device.clone();
        // SAFETY: after the wait nothing recorded here is in flight.
        unsafe {
            let _ = device.device_wait_idle();
        }
        if let Some(c) = self.chain.take() {
            self.destroy_chain(c, true);
        }
        for s in self.slots.drain(..) {
            s.destroy(&device);
        }
        unsafe { self.surface_loader.destroy_surface(self.surface, None) };
    }
}

/// Records a copy of swapchain `image` (in `COLOR_ATTACHMENT_OPTIMAL`, and
/// left so) into a new readback buffer.
fn copy_out(
    ctx: &Context,
    device: &ash::Device,
    cmd: vk::CommandBuffer,
    image: vk::Image,
    extent: vk::Extent2D,
    name: String,
) -> Result<Capture, ViewerError> {
    let bytes = u64::from(extent.width) * u64::from(extent.height) * 4;
    let buffer = Buffer::new(
        ctx,
        bytes,
        BufferUsage::TRANSFER_DST,
        MemoryKind::Readback,
        "viewer screenshot",
    )?;
    barrier(
        device,
        cmd,
        image,
        color_range(),
        (
            vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL,
            vk::PipelineStageFlags2::COLOR_ATTACHMENT_OUTPUT,
            vk::AccessFlags2::COLOR_ATTACHMENT_WRITE,
        ),
        (
            vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
            vk::PipelineStageFlags2::COPY,
            vk::AccessFlags2::TRANSFER_READ,
        ),
    );
    let region = vk::BufferImageCopy::default()
        .image_subresource(
            vk::ImageSubresourceLayers::default()
                .aspect_mask(vk::ImageAspectFlags::COLOR)
                .layer_count(1),
        )
        .image_extent(vk::Extent3D {
            width: extent.width,
            height: extent.height,
            depth: 1,
        });
    // SAFETY: `cmd` is recording; the image is in TRANSFER_SRC_OPTIMAL.
    unsafe {
        device.cmd_copy_image_to_buffer(
            cmd,
            image,
            vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
            buffer.raw,
            &[region],
        )
    };
    barrier(
        device,
        cmd,
        image,
        color_range(),
        (
            vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
            vk::PipelineStageFlags2::COPY,
            vk::AccessFlags2::TRANSFER_READ,
        ),
        (
            vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL,
            vk::PipelineStageFlags2::COLOR_ATTACHMENT_OUTPUT,
            vk::AccessFlags2::COLOR_ATTACHMENT_READ | vk::AccessFlags2::COLOR_ATTACHMENT_WRITE,
        ),
    );
    // SAFETY: `cmd` is recording (a full barrier towards host reads).
    let mut cmds = unsafe { Commands::external(ctx, cmd) };
    cmds.host_read_barrier();
    Ok(Capture {
        buffer,
        name,
        width: extent.width,
        height: extent.height,
    })
}

fn capture_image(c: &Capture, format: vk::Format) -> Result<image::RgbaImage, ViewerError> {
    let bytes = c.buffer.read()?;
    let n = (c.width * c.height * 4) as usize;
    let mut rgba = bytes[..n].to_vec();
    if format == vk::Format::B8G8R8A8_SRGB {
        for px in rgba.chunks_exact_mut(4) {
            px.swap(0, 2);
        }
    }
    image::RgbaImage::from_raw(c.width, c.height, rgba)
        .ok_or_else(|| ViewerError::Window("screenshot buffer size".into()))
}

fn color_range() -> vk::ImageSubresourceRange {
    vk::ImageSubresourceRange::default()
        .aspect_mask(vk::ImageAspectFlags::COLOR)
        .level_count(1)
        .layer_count(1)
}

fn depth_range() -> vk::ImageSubresourceRange {
    vk::ImageSubresourceRange::default()
        .aspect_mask(vk::ImageAspectFlags::DEPTH)
        .level_count(1)
        .layer_count(1)
}

type Access = (vk::ImageLayout, vk::PipelineStageFlags2, vk::AccessFlags2);

/// Records the transitions of a frame's start: swapchain `image` and the
/// `depth` image from undefined (their old contents are dropped) to
/// attachments.
fn to_attachments(
    device: &ash::Device,
    cmd: vk::CommandBuffer,
    image: vk::Image,
    depth: vk::Image,
) {
    barrier(
        device,
        cmd,
        image,
        color_range(),
        (
            vk::ImageLayout::UNDEFINED,
            vk::PipelineStageFlags2::COLOR_ATTACHMENT_OUTPUT,
            vk::AccessFlags2::NONE,
        ),
        (
            vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL,
            vk::PipelineStageFlags2::COLOR_ATTACHMENT_OUTPUT,
            vk::AccessFlags2::COLOR_ATTACHMENT_WRITE,
        ),
    );
    barrier(
        device,
        cmd,
        depth,
        depth_range(),
        (
            vk::ImageLayout::UNDEFINED,
            vk::PipelineStageFlags2::LATE_FRAGMENT_TESTS,
            vk::AccessFlags2::DEPTH_STENCIL_ATTACHMENT_WRITE,
        ),
        (
            vk::ImageLayout::DEPTH_ATTACHMENT_OPTIMAL,
            vk::PipelineStageFlags2::EARLY_FRAGMENT_TESTS
                | vk::PipelineStageFlags2::LATE_FRAGMENT_TESTS,
            vk::AccessFlags2::DEPTH_STENCIL_ATTACHMENT_READ
                | vk::AccessFlags2::DEPTH_STENCIL_ATTACHMENT_WRITE,
        ),
    );
}

fn barrier(
    device: &ash::Device,
    cmd: vk::CommandBuffer,
    image: vk::Image,
    range: vk::ImageSubresourceRange,
    from: Access,
    to: Access,
) {
    let b = [vk::ImageMemoryBarrier2::default()
        .old_layout(from.0)
        .src_stage_mask(from.1)
        .src_access_mask(from.2)
        .new_layout(to.0)
        .dst_stage_mask(to.1)
        .dst_access_mask(to.2)
        .src_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
        .dst_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
        .image(image)
        .subresource_range(range)];
    // SAFETY: `cmd` is recording.
    unsafe {
        device.cmd_pipeline_barrier2(
            cmd,
            &vk::DependencyInfo::default().image_memory_barriers(&b),
        )
    };
}

/// Begins dynamic rendering on `view` (cleared to `clear`, else loaded)
/// with `depth` cleared to 1, and sets a full viewport and scissor.
fn begin(
    device: &ash::Device,
    cmd: vk::CommandBuffer,
    view: vk::ImageView,
    depth: Option<vk::ImageView>,
    extent: vk::Extent2D,
    clear: Option<[f32; 4]>,
) {
    let color = [vk::RenderingAttachmentInfo::default()
        .image_view(view)
        .image_layout(vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL)
        .load_op(if clear.is_some() {
            vk::AttachmentLoadOp::CLEAR
        } else {
            vk::AttachmentLoadOp::LOAD
        })
        .store_op(vk::AttachmentStoreOp::STORE)
        .clear_value(vk::ClearValue {
            color: vk::ClearColorValue {
                float32: clear.unwrap_or_default(),
            },
        })];
    let depth_info = depth.map(|d| {
        vk::RenderingAttachmentInfo::default()
            .image_view(d)
            .image_layout(vk::ImageLayout::DEPTH_ATTACHMENT_OPTIMAL)
            .load_op(vk::AttachmentLoadOp::CLEAR)
            .store_op(vk::AttachmentStoreOp::DONT_CARE)
            .clear_value(vk::ClearValue {
                depth_stencil: vk::ClearDepthStencilValue {
                    depth: 1.0,
                    stencil: 0,
                },
            })
    });
    // SAFETY: `cmd` is recording; the views are in the named layouts.
    unsafe { crate::gpu::begin_rendering_raw(device, cmd, &color, depth_info.as_ref(), extent) };
}
