//! The viewer's own small passes, drawn after asperity's: the text overlay
//! (a bitmap font, [`font`]) and the difference-image mode (the last
//! measurement's FLIP map drawn full-screen instead of the frame).
//!
//! Each frame slot has its own text buffer and descriptor set (host-visible
//! memory written while the slot's previous frame is known complete, as
//! the host path's uniforms are). Replacing the FLIP map waits for the
//! device to go idle first (a frame in flight may still sample the old one;
//! measurements are rare).

use std::sync::Arc;

use ash::vk;

use crate::gpu::{
    AddressModeGpu, BindingKind, BlendMode, Buffer, BufferUsage, Commands, Context, CullMode,
    DescriptorPool, DescriptorSet, DescriptorWrite, FilterGpu, Format, FrontFace, GraphicsPipeline,
    GraphicsPipelineDesc, Image, ImageDesc, ImageUsage, MemoryKind, PolygonMode, PushConstantRange,
    Sampler, SamplerDesc, SetLayoutBinding, SetLayoutDesc, ShaderStage, ShaderStageDesc, Topology,
    VertexLayout,
};
use crate::shader::ShaderCompiler;
use crate::viewer::ViewerError;
use crate::viewer::font;
use crate::viewer::present::FRAMES_IN_FLIGHT;

/// The text grid's size in characters.
const COLS: usize = 100;
const ROWS: usize = 12;
/// Screen pixels per font pixel.
const SCALE: f32 = 2.0;
/// The grid's top-left corner, framebuffer pixels.
const ORIGIN: [f32; 2] = [6.0, 6.0];

struct Flip {
    _image: Image,
    set: DescriptorSet,
}

/// The overlay's pipelines and buffers.
pub struct Overlay {
    ctx: Context,
    text: Arc<GraphicsPipeline>,
    flip: Arc<GraphicsPipeline>,
    pool: DescriptorPool,
    _font: Buffer,
    slots: Vec<(Buffer, DescriptorSet)>,
    sampler: Sampler,
    flip_map: Option<Flip>,
    measure: Option<String>,
}

#[allow(clippy::too_many_arguments)]
fn pipeline(
    ctx: &Context,
    shaders: &ShaderCompiler,
    name: &str,
    fragment: &str,
    format: Format,
    depth: Option<Format>,
    bindings: Vec<SetLayoutBinding>,
    push: u32,
) -> Result<Arc<GraphicsPipeline>, ViewerError> {
    let compile = |path: &str| {
        shaders
            .compile("viewer", path, &[])
            .map(|c| ShaderStageDesc {
                stage: c.stage,
                spirv: c.spirv,
                specialization: Vec::new(),
            })
            .map_err(|e| ViewerError::Render(e.into()))
    };
    let desc = GraphicsPipelineDesc {
        name: name.to_string(),
        stages: vec![compile("viewer/fullscreen.vert")?, compile(fragment)?],
        vertex: VertexLayout::default(),
        topology: Topology::TriangleList,
        polygon_mode: PolygonMode::Fill,
        cull: CullMode::None,
        front_face: FrontFace::CounterClockwise,
        depth: None,
        depth_bias: None,
        color_formats: vec![(format, BlendMode::Replace)],
        depth_format: depth,
        samples: 1,
        render_pass: None,
        set_layouts: vec![SetLayoutDesc { bindings }],
        host_set_layout: None,
        push_constants: Some(PushConstantRange {
            stages: vec![ShaderStage::Fragment],
            size: push,
        }),
    };
    Ok(Arc::new(GraphicsPipeline::new(ctx, &desc)?))
}

impl Overlay {
    /// The overlay's pipelines for a swapchain of `format`.
    pub fn new(
        ctx: &Context,
        shaders: &ShaderCompiler,
        format: vk::Format,
    ) -> Result<Overlay, ViewerError> {
        let format = Format::from_vk(format).ok_or_else(|| {
            ViewerError::Window(format!(
                "swapchain format {format:?} has no asperity format"
            ))
        })?;
        let storage = |binding| SetLayoutBinding {
            binding,
            kind: BindingKind::StorageBuffer,
            stages: vec![ShaderStage::Fragment],
        };
        let text = pipeline(
            ctx,
            shaders,
            "viewer text",
            "viewer/text.frag",
            format,
            None,
            vec![storage(0), storage(1)],
            20,
        )?;
        let flip = pipeline(
            ctx,
            shaders,
            "viewer flip map",
            "viewer/flip.frag",
            format,
            // Drawn in the scene's pass, in place of asperity's draws.
            Some(Format::D32Float),
            vec![SetLayoutBinding {
                binding: 0,
                kind: BindingKind::CombinedImageSampler,
                stages: vec![ShaderStage::Fragment],
            }],
            8,
        )?;
        let rows = font::table();
        let font_bytes: Vec<u8> = rows.iter().flat_map(|r| r.to_le_bytes()).collect();
        let font = Buffer::with_data(ctx, &font_bytes, BufferUsage::STORAGE, "viewer font")?;
        let pool = DescriptorPool::new(ctx, FRAMES_IN_FLIGHT + 4)?;
        let mut slots = Vec::new();
        for i in 0..FRAMES_IN_FLIGHT {
            let buffer = Buffer::new(
                ctx,
                (COLS * ROWS * 4) as u64,
                BufferUsage::STORAGE,
                MemoryKind::Upload,
                &format!("viewer text {i}"),
            )?;
            let set = pool.allocate_for_graphics(
                &text,
                0,
                &[
                    DescriptorWrite::Storage(0, &font),
                    DescriptorWrite::Storage(1, &buffer),
                ],
            )?;
            slots.push((buffer, set));
        }
        let sampler = Sampler::new(
            ctx,
            &SamplerDesc {
                filter: FilterGpu::Nearest,
                mipmaps: false,
                address: AddressModeGpu::ClampToEdge,
                anisotropy: None,
            },
        )?;
        Ok(Overlay {
            ctx: ctx.clone(),
            text,
            flip,
            pool,
            _font: font,
            slots,
            sampler,
            flip_map: None,
            measure: None,
        })
    }

    /// A measurement's FLIP map, shown in the difference-image mode.
    pub fn set_flip(&mut self, ctx: &Context, map: &image::RgbaImage) -> Result<(), ViewerError> {
        ctx.wait_idle()?;
        let image = Image::new(
            ctx,
            &ImageDesc::new_2d(Format::Rgba8Srgb, map.width(), map.height())
                .usage(ImageUsage::SAMPLED | ImageUsage::TRANSFER_DST)
                .name("viewer FLIP map"),
        )?;
        ctx.upload_image(&image, map.as_raw())?;
        let set = self.pool.allocate_for_graphics(
            &self.flip,
            0,
            &[DescriptorWrite::Sampled(0, &image, &self.sampler)],
        )?;
        self.flip_map = Some(Flip { _image: image, set });
        Ok(())
    }

    /// Whether a FLIP map has been measured.
    pub fn has_flip(&self) -> bool {
        self.flip_map.is_some()
    }

    /// The last measurement's line for the overlay.
    pub fn set_measure(&mut self, line: String) {
        self.measure = Some(line);
    }

    /// The last measurement's line.
    pub fn measure(&self) -> Option<&str> {
        self.measure.as_deref()
    }

    /// Draws the FLIP map over the whole frame (inside the scene pass).
    pub fn record_flip(
        &self,
        cmd: vk::CommandBuffer,
        extent: vk::Extent2D,
    ) -> Result<(), ViewerError> {
        let Some(f) = &self.flip_map else {
            return Ok(());
        };
        // SAFETY: `cmd` is recording inside a pass of the overlay's format.
        let mut cmds = unsafe { Commands::external(&self.ctx, cmd) };
        let (w, h) = (extent.width as f32, extent.height as f32);
        cmds.bind_graphics_pipeline(&self.flip);
        cmds.bind_graphics_set(&self.flip, 0, &f.set);
        let bytes: Vec<u8> = [w, h].iter().flat_map(|v| v.to_le_bytes()).collect();
        cmds.push_constants(&self.flip, &bytes);
        cmds.draw(3);
        Ok(())
    }

    /// Writes `lines` into frame slot `frame`'s text buffer and draws them.
    pub fn record_text(
        &mut self,
        cmd: vk::CommandBuffer,
        frame: u64,
        lines: &[String],
    ) -> Result<(), ViewerError> {
        let rows = lines.len().min(ROWS);
        let cols = lines
            .iter()
            .take(rows)
            .map(|l| l.chars().count())
            .max()
            .unwrap_or(0)
            .min(COLS);
        if rows == 0 || cols == 0 {
            return Ok(());
        }
        let mut grid = vec![b' ' as u32; cols * rows];
        for (r, line) in lines.iter().take(rows).enumerate() {
            for (c, ch) in line.chars().take(cols).enumerate() {
                grid[r * cols + c] = if ch.is_ascii() { ch as u32 } else { '?' as u32 };
            }
        }
        let bytes: Vec<u8> = grid.iter().flat_map(|v| v.to_le_bytes()).collect();
        let slot = (frame % u64::from(FRAMES_IN_FLIGHT)) as usize;
        let (buffer, set) = &mut self.slots[slot];
        buffer.write(0, &bytes)?;
        // SAFETY: `cmd` is recording inside a pass of the overlay's format.
        let mut cmds = unsafe { Commands::external(&self.ctx, cmd) };
        cmds.bind_graphics_pipeline(&self.text);
        cmds.bind_graphics_set(&self.text, 0, set);
        let mut push = Vec::with_capacity(20);
        for v in [ORIGIN[0], ORIGIN[1], SCALE] {
            push.extend_from_slice(&v.to_le_bytes());
        }
        push.extend_from_slice(&(cols as u32).to_le_bytes());
        push.extend_from_slice(&(rows as u32).to_le_bytes());
        cmds.push_constants(&self.text, &push);
        cmds.draw(3);
        Ok(())
    }
}
