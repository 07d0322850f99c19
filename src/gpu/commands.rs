//! One-shot command recording: the only place draws and copies reach ash.

use super::context::DeviceShared;
use super::map::ImageLayout;
use super::memory::{Buffer, Image, subresource_range};
use super::pipeline::{ComputePipeline, DescriptorSet, GraphicsPipeline};
use super::query::{PipelineStatisticsPool, TimestampPool};
use super::{Context, GpuResult, vk_err};
use ash::vk;
use std::sync::Arc;

/// A primary command buffer being recorded. Submit it with
/// [`Context::submit_and_wait`]; dropping it unsubmitted frees it.
pub struct Commands {
    raw: vk::CommandBuffer,
    shared: Arc<DeviceShared>,
    submitted: bool,
    /// Pass-name markers in recording order ([`Commands::mark`]).
    marks: Vec<String>,
}

/// What a colour attachment starts with.
#[derive(Clone, Copy, Debug)]
pub enum ClearValue {
    /// Clear a colour attachment to this linear RGBA value.
    Color([f32; 4]),
    /// Clear a depth attachment to this depth (1.0 is the far plane).
    Depth(f32),
    /// Keep the previous contents (multi-pass techniques).
    Load,
}

/// One attachment of a dynamic-rendering pass.
pub struct RenderTarget<'a> {
    /// The attachment image (a colour or depth format matching the pipeline's).
    pub image: &'a Image,
    /// How the attachment starts; its contents are always stored at the end.
    pub clear: ClearValue,
}

/// The attachments and area of one dynamic-rendering pass.
pub struct RenderingDesc<'a> {
    /// Colour attachments, in the order of the pipeline's `color_formats`.
    pub color: Vec<RenderTarget<'a>>,
    /// The depth attachment, if any.
    pub depth: Option<RenderTarget<'a>>,
    /// Render-area, viewport and scissor width in pixels (from the origin).
    pub width: u32,
    /// Render-area, viewport and scissor height in pixels.
    pub height: u32,
}

fn access_for(layout: ImageLayout) -> (vk::AccessFlags2, vk::PipelineStageFlags2) {
    match layout {
        ImageLayout::Undefined => (vk::AccessFlags2::NONE, vk::PipelineStageFlags2::TOP_OF_PIPE),
        _ => (
            vk::AccessFlags2::MEMORY_READ | vk::AccessFlags2::MEMORY_WRITE,
            vk::PipelineStageFlags2::ALL_COMMANDS,
        ),
    }
}

fn attachment<'a>(
    target: &RenderTarget<'_>,
    layout: vk::ImageLayout,
) -> vk::RenderingAttachmentInfo<'a> {
    let (load, clear) = match target.clear {
        ClearValue::Color(c) => (
            vk::AttachmentLoadOp::CLEAR,
            vk::ClearValue {
                color: vk::ClearColorValue { float32: c },
            },
        ),
        ClearValue::Depth(d) => (
            vk::AttachmentLoadOp::CLEAR,
            vk::ClearValue {
                depth_stencil: vk::ClearDepthStencilValue {
                    depth: d,
                    stencil: 0,
                },
            },
        ),
        ClearValue::Load => (vk::AttachmentLoadOp::LOAD, vk::ClearValue::default()),
    };
    vk::RenderingAttachmentInfo::default()
        .image_view(target.image.view)
        .image_layout(layout)
        .load_op(load)
        .store_op(vk::AttachmentStoreOp::STORE)
        .clear_value(clear)
}

impl Commands {
    pub(crate) fn begin(ctx: &Context) -> GpuResult<Commands> {
        let device = ctx.device();
        let pool = *ctx
            .shared
            .command_pool
            .lock()
            .map_err(|_| super::GpuError::Invalid("command pool lock poisoned".into()))?;
        let info = vk::CommandBufferAllocateInfo::default()
            .command_pool(pool)
            .level(vk::CommandBufferLevel::PRIMARY)
            .command_buffer_count(1);
        // SAFETY: the pool is locked only for allocation; recording uses the buffer alone.
        let raw = unsafe { device.allocate_command_buffers(&info) }
            .map_err(vk_err("vkAllocateCommandBuffers"))?[0];
        let begin = vk::CommandBufferBeginInfo::default()
            .flags(vk::CommandBufferUsageFlags::ONE_TIME_SUBMIT);
        unsafe { device.begin_command_buffer(raw, &begin) }
            .map_err(vk_err("vkBeginCommandBuffer"))?;
        Ok(Commands {
            raw,
            shared: ctx.shared.clone(),
            submitted: false,
            marks: Vec::new(),
        })
    }

    /// Wraps a host engine's command buffer: asperity records into it and
    /// never ends, submits or frees it (the wrapper's drop leaves it alone).
    ///
    /// # Safety
    /// `raw` is a primary command buffer of `ctx`'s device in the recording
    /// state, used by nothing else while the wrapper lives.
    pub unsafe fn external(ctx: &Context, raw: vk::CommandBuffer) -> Commands {
        Commands {
            raw,
            shared: ctx.shared.clone(),
            // Not ours: drop must neither end nor free it.
            submitted: true,
            marks: Vec::new(),
        }
    }

    /// The Vulkan handle, for a recording API that takes a host's command
    /// buffer (`HostScene::record`, `record_depth`) fed from asperity's own
    /// commands (tests, tools).
    pub fn raw(&self) -> vk::CommandBuffer {
        self.raw
    }

    /// Sets the viewport (depth range 0..1) and a scissor covering it.
    pub fn set_viewport(&mut self, x: f32, y: f32, width: f32, height: f32) {
        let viewport = [vk::Viewport {
            x,
            y,
            width,
            height,
            min_depth: 0.0,
            max_depth: 1.0,
        }];
        let scissor = vk::Rect2D {
            offset: vk::Offset2D {
                x: x.max(0.0) as i32,
                y: y.max(0.0) as i32,
            },
            extent: vk::Extent2D {
                width: width.max(0.0) as u32,
                height: height.max(0.0) as u32,
            },
        };
        // SAFETY: the buffer is recording; viewport and scissor are dynamic
        // in every asperity pipeline.
        unsafe {
            self.device().cmd_set_viewport(self.raw, 0, &viewport);
            self.device().cmd_set_scissor(self.raw, 0, &[scissor]);
        }
    }

    pub(crate) fn finish(mut self) -> GpuResult<vk::CommandBuffer> {
        self.submitted = true;
        // SAFETY: recording is complete.
        unsafe { self.shared.device.end_command_buffer(self.raw) }
            .map_err(vk_err("vkEndCommandBuffer"))?;
        Ok(self.raw)
    }

    fn device(&self) -> &ash::Device {
        &self.shared.device
    }

    /// Names the pass about to be recorded (a crash marker, as kajiya keeps
    /// one per pass): when a submission fails with a lost device, the error
    /// names the last pass recorded into it. Host-side only: it says what the
    /// failed submission held, not how far the GPU got through it.
    pub fn mark(&mut self, pass: impl Into<String>) {
        self.marks.push(pass.into());
    }

    /// Every marker so far, in recording order.
    pub fn marks(&self) -> &[String] {
        &self.marks
    }

    /// A full barrier moving every mip of `image` from one layout to another.
    pub fn transition(&mut self, image: &Image, from: ImageLayout, to: ImageLayout) {
        let (src_access, src_stage) = access_for(from);
        let (dst_access, dst_stage) = access_for(to);
        let barrier = [vk::ImageMemoryBarrier2::default()
            .src_stage_mask(src_stage)
            .src_access_mask(src_access)
            .dst_stage_mask(dst_stage)
            .dst_access_mask(dst_access)
            .old_layout(from.vk())
            .new_layout(to.vk())
            .src_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
            .dst_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
            .image(image.raw)
            .subresource_range(subresource_range(
                image.format(),
                image.desc().mip_levels,
                image.layers(),
            ))];
        let dep = vk::DependencyInfo::default().image_memory_barriers(&barrier);
        // SAFETY: recording into our own command buffer.
        unsafe { self.device().cmd_pipeline_barrier2(self.raw, &dep) };
    }

    /// Makes earlier writes (transfers, shaders) visible to later reads of any kind.
    pub fn memory_barrier(&mut self) {
        let barrier = [vk::MemoryBarrier2::default()
            .src_stage_mask(vk::PipelineStageFlags2::ALL_COMMANDS)
            .src_access_mask(vk::AccessFlags2::MEMORY_WRITE)
            .dst_stage_mask(vk::PipelineStageFlags2::ALL_COMMANDS)
            .dst_access_mask(vk::AccessFlags2::MEMORY_READ | vk::AccessFlags2::MEMORY_WRITE)];
        let dep = vk::DependencyInfo::default().memory_barriers(&barrier);
        unsafe { self.device().cmd_pipeline_barrier2(self.raw, &dep) };
    }

    /// Makes earlier device writes (shader stores, copies) visible to the host,
    /// so a [`Buffer::read`] after the submit sees them. A fence alone makes
    /// writes available only within the device domain.
    pub fn host_read_barrier(&mut self) {
        let barrier = [vk::MemoryBarrier2::default()
            .src_stage_mask(vk::PipelineStageFlags2::ALL_COMMANDS)
            .src_access_mask(vk::AccessFlags2::MEMORY_WRITE)
            .dst_stage_mask(vk::PipelineStageFlags2::HOST)
            .dst_access_mask(vk::AccessFlags2::HOST_READ)];
        let dep = vk::DependencyInfo::default().memory_barriers(&barrier);
        unsafe { self.device().cmd_pipeline_barrier2(self.raw, &dep) };
    }

    fn region(image: &Image, level: u32, layers: u32) -> vk::BufferImageCopy {
        vk::BufferImageCopy {
            buffer_offset: 0,
            buffer_row_length: 0,
            buffer_image_height: 0,
            image_subresource: vk::ImageSubresourceLayers {
                aspect_mask: image.format().aspect(),
                mip_level: level,
                base_array_layer: 0,
                layer_count: layers,
            },
            image_offset: vk::Offset3D::default(),
            image_extent: vk::Extent3D {
                width: image.width(),
                height: image.height(),
                depth: 1,
            },
        }
    }

    /// Copies a tightly packed buffer into mip 0 of every layer, layer by
    /// layer (image in `TransferDst`).
    pub fn copy_buffer_to_image(&mut self, buffer: &Buffer, image: &Image) {
        let region = [Self::region(image, 0, image.layers())];
        unsafe {
            self.device().cmd_copy_buffer_to_image(
                self.raw,
                buffer.raw,
                image.raw,
                vk::ImageLayout::TRANSFER_DST_OPTIMAL,
                &region,
            )
        };
    }

    /// Copies mip 0 of layer 0 into a buffer, tightly packed (image in
    /// `TransferSrc`).
    pub fn copy_image_to_buffer(&mut self, image: &Image, buffer: &Buffer) {
        let region = [Self::region(image, 0, 1)];
        unsafe {
            self.device().cmd_copy_image_to_buffer(
                self.raw,
                image.raw,
                vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
                buffer.raw,
                &region,
            )
        };
    }

    /// Fills mips 1.. by successive linear blits from mip 0 (every level in
    /// `TransferDst` on entry); leaves the whole chain in `ShaderRead`.
    pub fn generate_mips(&mut self, image: &Image) {
        let levels = image.desc().mip_levels;
        let (mut w, mut h) = (image.width() as i32, image.height() as i32);
        for level in 1..levels {
            self.level_barrier(
                image,
                level - 1,
                vk::ImageLayout::TRANSFER_DST_OPTIMAL,
                vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
            );
            let (nw, nh) = ((w / 2).max(1), (h / 2).max(1));
            let sub = |mip_level| vk::ImageSubresourceLayers {
                aspect_mask: vk::ImageAspectFlags::COLOR,
                mip_level,
                base_array_layer: 0,
                layer_count: 1,
            };
            let blit = [vk::ImageBlit {
                src_subresource: sub(level - 1),
                src_offsets: [vk::Offset3D::default(), vk::Offset3D { x: w, y: h, z: 1 }],
                dst_subresource: sub(level),
                dst_offsets: [vk::Offset3D::default(), vk::Offset3D { x: nw, y: nh, z: 1 }],
            }];
            unsafe {
                self.device().cmd_blit_image(
                    self.raw,
                    image.raw,
                    vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
                    image.raw,
                    vk::ImageLayout::TRANSFER_DST_OPTIMAL,
                    &blit,
                    vk::Filter::LINEAR,
                )
            };
            self.level_barrier(
                image,
                level - 1,
                vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
                vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL,
            );
            (w, h) = (nw, nh);
        }
        self.level_barrier(
            image,
            levels - 1,
            vk::ImageLayout::TRANSFER_DST_OPTIMAL,
            vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL,
        );
    }

    fn level_barrier(
        &mut self,
        image: &Image,
        level: u32,
        from: vk::ImageLayout,
        to: vk::ImageLayout,
    ) {
        let all = vk::PipelineStageFlags2::ALL_COMMANDS;
        let rw = vk::AccessFlags2::MEMORY_READ | vk::AccessFlags2::MEMORY_WRITE;
        let barrier = [vk::ImageMemoryBarrier2::default()
            .src_stage_mask(all)
            .src_access_mask(rw)
            .dst_stage_mask(all)
            .dst_access_mask(rw)
            .old_layout(from)
            .new_layout(to)
            .src_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
            .dst_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
            .image(image.raw)
            .subresource_range(vk::ImageSubresourceRange {
                aspect_mask: vk::ImageAspectFlags::COLOR,
                base_mip_level: level,
                level_count: 1,
                base_array_layer: 0,
                layer_count: 1,
            })];
        let dep = vk::DependencyInfo::default().image_memory_barriers(&barrier);
        unsafe { self.device().cmd_pipeline_barrier2(self.raw, &dep) };
    }

    /// Begins dynamic rendering; colour targets must be in `ColorAttachment`
    /// and depth in `DepthAttachment`. Sets a full viewport and scissor.
    pub fn begin_rendering(&mut self, desc: &RenderingDesc<'_>) {
        let colors: Vec<vk::RenderingAttachmentInfo> = desc
            .color
            .iter()
            .map(|t| attachment(t, vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL))
            .collect();
        let depth = desc
            .depth
            .as_ref()
            .map(|t| attachment(t, vk::ImageLayout::DEPTH_ATTACHMENT_OPTIMAL));
        let extent = vk::Extent2D {
            width: desc.width,
            height: desc.height,
        };
        // SAFETY: the buffer is recording and the targets are in the
        // layouts `attachment` names.
        unsafe { begin_rendering_raw(self.device(), self.raw, &colors, depth.as_ref(), extent) };
    }

    /// Ends the pass begun by [`Commands::begin_rendering`].
    pub fn end_rendering(&mut self) {
        unsafe { self.device().cmd_end_rendering(self.raw) };
    }

    /// Binds a graphics pipeline for the following draws.
    pub fn bind_graphics_pipeline(&mut self, pipeline: &GraphicsPipeline) {
        unsafe {
            self.device()
                .cmd_bind_pipeline(self.raw, vk::PipelineBindPoint::GRAPHICS, pipeline.raw)
        };
    }

    /// Binds a compute pipeline for the following dispatches.
    pub fn bind_compute_pipeline(&mut self, pipeline: &ComputePipeline) {
        unsafe {
            self.device()
                .cmd_bind_pipeline(self.raw, vk::PipelineBindPoint::COMPUTE, pipeline.raw)
        };
    }

    /// Binds `set` at index `index` of a graphics pipeline's layout.
    pub fn bind_graphics_set(
        &mut self,
        pipeline: &GraphicsPipeline,
        index: u32,
        set: &DescriptorSet,
    ) {
        self.bind_graphics_raw_set(pipeline, index, set.raw);
    }

    /// Binds a set the caller owns (a host engine's) at index `index` of a
    /// graphics pipeline's layout.
    pub fn bind_graphics_raw_set(
        &mut self,
        pipeline: &GraphicsPipeline,
        index: u32,
        set: vk::DescriptorSet,
    ) {
        unsafe {
            self.device().cmd_bind_descriptor_sets(
                self.raw,
                vk::PipelineBindPoint::GRAPHICS,
                pipeline.layout,
                index,
                &[set],
                &[],
            )
        };
    }

    /// Binds `set` at index `index` of a compute pipeline's layout.
    pub fn bind_compute_set(
        &mut self,
        pipeline: &ComputePipeline,
        index: u32,
        set: &DescriptorSet,
    ) {
        unsafe {
            self.device().cmd_bind_descriptor_sets(
                self.raw,
                vk::PipelineBindPoint::COMPUTE,
                pipeline.layout,
                index,
                &[set.raw],
                &[],
            )
        };
    }

    /// Push constants for the stages of the pipeline's push range.
    pub fn push_constants(&mut self, pipeline: &GraphicsPipeline, bytes: &[u8]) {
        let stages = pipeline.push_stages;
        unsafe {
            self.device()
                .cmd_push_constants(self.raw, pipeline.layout, stages, 0, bytes)
        };
    }

    /// Binds `buffer` as vertex binding 0 from byte offset 0.
    pub fn bind_vertex_buffer(&mut self, buffer: &Buffer) {
        unsafe {
            self.device()
                .cmd_bind_vertex_buffers(self.raw, 0, &[buffer.raw], &[0])
        };
    }

    /// Binds `buffers` as vertex bindings 0.. from their `offsets` (a host
    /// mesh's buffers, then asperity's own).
    pub fn bind_vertex_buffers_at(&mut self, buffers: &[vk::Buffer], offsets: &[u64]) {
        unsafe {
            self.device()
                .cmd_bind_vertex_buffers(self.raw, 0, buffers, offsets)
        };
    }

    /// Binds `buffer` as the index buffer from byte `offset`: `u16` or `u32`
    /// indices.
    pub fn bind_index_buffer_at(&mut self, buffer: vk::Buffer, offset: u64, u16_indices: bool) {
        let kind = if u16_indices {
            vk::IndexType::UINT16
        } else {
            vk::IndexType::UINT32
        };
        unsafe {
            self.device()
                .cmd_bind_index_buffer(self.raw, buffer, offset, kind)
        };
    }

    /// Binds `buffer` as a `u32` index buffer from byte offset 0.
    pub fn bind_index_buffer_u32(&mut self, buffer: &Buffer) {
        unsafe {
            self.device()
                .cmd_bind_index_buffer(self.raw, buffer.raw, 0, vk::IndexType::UINT32)
        };
    }

    /// Draws `vertex_count` vertices from vertex 0, one instance.
    pub fn draw(&mut self, vertex_count: u32) {
        unsafe { self.device().cmd_draw(self.raw, vertex_count, 1, 0, 0) };
    }

    /// Draws `index_count` indices from index 0, one instance, vertex offset 0.
    pub fn draw_indexed(&mut self, index_count: u32) {
        unsafe {
            self.device()
                .cmd_draw_indexed(self.raw, index_count, 1, 0, 0, 0)
        };
    }

    /// `index_count` indices starting at `first_index` of the bound buffer.
    pub fn draw_indexed_range(&mut self, first_index: u32, index_count: u32) {
        unsafe {
            self.device()
                .cmd_draw_indexed(self.raw, index_count, 1, first_index, 0, 0)
        };
    }

    /// Dispatches `x * y * z` workgroups of the bound compute pipeline.
    pub fn dispatch(&mut self, x: u32, y: u32, z: u32) {
        unsafe { self.device().cmd_dispatch(self.raw, x, y, z) };
    }

    /// Resets a timestamp pool (must precede its first write in this buffer).
    pub fn reset_timestamps(&mut self, pool: &TimestampPool) {
        unsafe {
            self.device()
                .cmd_reset_query_pool(self.raw, pool.raw, 0, pool.capacity())
        };
    }

    /// Writes timestamp `index` once all earlier work has finished (`end`) or
    /// before any later work begins (`!end`).
    pub fn write_timestamp(&mut self, pool: &TimestampPool, index: u32, end: bool) {
        let stage = if end {
            vk::PipelineStageFlags2::ALL_COMMANDS
        } else {
            vk::PipelineStageFlags2::NONE
        };
        unsafe {
            self.device()
                .cmd_write_timestamp2(self.raw, stage, pool.raw, index)
        };
    }

    /// Resets every query of a statistics pool (must precede its first use in this buffer; outside
    /// a rendering pass).
    pub fn reset_statistics(&mut self, pool: &PipelineStatisticsPool) {
        unsafe {
            self.device()
                .cmd_reset_query_pool(self.raw, pool.raw, 0, pool.capacity())
        };
    }

    /// Starts counting statistics query `index` (the pool must have been reset).
    pub fn begin_statistics(&mut self, pool: &PipelineStatisticsPool, index: u32) {
        unsafe {
            self.device()
                .cmd_begin_query(self.raw, pool.raw, index, vk::QueryControlFlags::empty())
        };
    }

    /// Stops counting statistics query `index`.
    pub fn end_statistics(&mut self, pool: &PipelineStatisticsPool, index: u32) {
        unsafe { self.device().cmd_end_query(self.raw, pool.raw, index) };
    }
}

impl Drop for Commands {
    fn drop(&mut self) {
        if self.submitted {
            return;
        }
        if let Ok(pool) = self.shared.command_pool.lock() {
            // SAFETY: never submitted, so the GPU never saw it.
            unsafe {
                let _ = self.shared.device.end_command_buffer(self.raw);
                self.shared.device.free_command_buffers(*pool, &[self.raw]);
            }
        }
    }
}

/// Begins dynamic rendering over the whole `extent` with these attachments
/// and sets a full viewport (depth 0..1) and scissor: what
/// [`Commands::begin_rendering`] records, for a caller whose attachments are
/// views it owns (a window's swapchain images).
///
/// # Safety
/// `cmd` is a command buffer of `device` in the recording state, and every
/// attachment's view is in the layout its info names.
pub unsafe fn begin_rendering_raw(
    device: &ash::Device,
    cmd: vk::CommandBuffer,
    colors: &[vk::RenderingAttachmentInfo],
    depth: Option<&vk::RenderingAttachmentInfo>,
    extent: vk::Extent2D,
) {
    let area = vk::Rect2D {
        offset: vk::Offset2D::default(),
        extent,
    };
    let mut info = vk::RenderingInfo::default()
        .render_area(area)
        .layer_count(1)
        .color_attachments(colors);
    if let Some(d) = depth {
        info = info.depth_attachment(d);
    }
    let viewport = [vk::Viewport {
        x: 0.0,
        y: 0.0,
        width: extent.width as f32,
        height: extent.height as f32,
        min_depth: 0.0,
        max_depth: 1.0,
    }];
    // SAFETY: the caller's contract.
    unsafe {
        device.cmd_begin_rendering(cmd, &info);
        device.cmd_set_viewport(cmd, 0, &viewport);
        device.cmd_set_scissor(cmd, 0, &[area]);
    }
}
