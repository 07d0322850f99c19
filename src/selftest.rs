//! The engine-room self-test: one triangle through VS → TCS → TES → FS into an
//! offscreen target, timed with timestamps, counted with pipeline statistics
//! and read back. It proves the toolchain, tessellation, dynamic rendering,
//! queries and readback before any technique exists.

use crate::gpu::{
    ClearValue, Context, CullMode, DepthDesc, Format, FrontFace, GpuError, GraphicsPipeline,
    GraphicsPipelineDesc, Image, ImageDesc, ImageLayout, ImageUsage, PipelineStatisticsPool,
    PolygonMode, RenderTarget, RenderingDesc, ShaderStageDesc, SpecConstant, TimestampPool,
    Topology, VertexLayout,
};
use crate::shader::{ShaderCompiler, ShaderError};
use std::time::Duration;

/// Why the self-test could not run.
#[derive(Debug, thiserror::Error)]
pub enum SelfTestError {
    /// A Vulkan, allocation or device failure.
    #[error(transparent)]
    Gpu(#[from] GpuError),
    /// A self-test shader failed to compile.
    #[error(transparent)]
    Shader(#[from] ShaderError),
}

/// What the self-test measured.
pub struct SelfTestResult {
    /// The read-back target (RGBA8 UNORM, background [`CLEAR`]).
    pub image: image::RgbaImage,
    /// Timestamp interval around the draw.
    pub gpu_time: Duration,
    /// Submit-to-fence wall time of the same submission.
    pub wall_time: Duration,
    /// Pipeline statistics of the draw, in flag-bit order.
    pub statistics: Vec<(&'static str, u64)>,
}

/// Background of the self-test image (RGBA8 UNORM).
pub const CLEAR: [f32; 4] = [0.0, 0.0, 0.0, 1.0];

const STAGES: [&str; 4] = [
    "selftest/triangle.vert",
    "selftest/triangle.tesc",
    "selftest/triangle.tese",
    "selftest/triangle.frag",
];

/// Renders the tessellated triangle at `level` into a `width` x `height` RGBA8 UNORM target.
pub fn render_triangle(
    ctx: &Context,
    shaders: &ShaderCompiler,
    width: u32,
    height: u32,
    level: f32,
    wireframe: bool,
) -> Result<SelfTestResult, SelfTestError> {
    let mut stages = Vec::new();
    for path in STAGES {
        let compiled = shaders.compile("selftest", path, &[])?;
        let specialization = if path.ends_with(".tesc") {
            vec![(0, SpecConstant::f32(level))]
        } else {
            Vec::new()
        };
        stages.push(ShaderStageDesc {
            stage: compiled.stage,
            spirv: compiled.spirv,
            specialization,
        });
    }
    let desc = GraphicsPipelineDesc {
        name: "selftest-triangle".into(),
        stages,
        vertex: VertexLayout::default(),
        topology: Topology::PatchList(3),
        polygon_mode: if wireframe {
            PolygonMode::Line
        } else {
            PolygonMode::Fill
        },
        cull: CullMode::None,
        front_face: FrontFace::CounterClockwise,
        depth: Some(DepthDesc {
            test: true,
            write: true,
            compare: crate::gpu::CompareOp::Less,
        }),
        depth_bias: None,
        color_formats: vec![(Format::Rgba8Unorm, crate::gpu::BlendMode::Replace)],
        depth_format: Some(Format::D32Float),
        samples: 1,
        render_pass: None,
        set_layouts: Vec::new(),
        host_set_layout: None,
        push_constants: None,
    };
    let pipeline = GraphicsPipeline::new(ctx, &desc)?;
    let color = Image::new(
        ctx,
        &ImageDesc::new_2d(Format::Rgba8Unorm, width, height)
            .usage(ImageUsage::COLOR_ATTACHMENT | ImageUsage::TRANSFER_SRC)
            .name("selftest-color"),
    )?;
    let depth = Image::new(
        ctx,
        &ImageDesc::new_2d(Format::D32Float, width, height)
            .usage(ImageUsage::DEPTH_ATTACHMENT)
            .name("selftest-depth"),
    )?;
    let timestamps = TimestampPool::new(ctx, 2)?;
    let stats = PipelineStatisticsPool::new(ctx, 1)?;

    let mut cmds = ctx.commands()?;
    cmds.mark("selftest triangle");
    cmds.reset_timestamps(&timestamps);
    cmds.reset_statistics(&stats);
    cmds.transition(&color, ImageLayout::Undefined, ImageLayout::ColorAttachment);
    cmds.transition(&depth, ImageLayout::Undefined, ImageLayout::DepthAttachment);
    cmds.write_timestamp(&timestamps, 0, false);
    cmds.begin_statistics(&stats, 0);
    cmds.begin_rendering(&RenderingDesc {
        color: vec![RenderTarget {
            image: &color,
            clear: ClearValue::Color(CLEAR),
        }],
        depth: Some(RenderTarget {
            image: &depth,
            clear: ClearValue::Depth(1.0),
        }),
        width,
        height,
    });
    cmds.bind_graphics_pipeline(&pipeline);
    cmds.draw(3);
    cmds.end_rendering();
    cmds.end_statistics(&stats, 0);
    cmds.write_timestamp(&timestamps, 1, true);
    let wall_time = ctx.submit_and_wait(cmds)?;
    let gpu_ns = timestamps.interval_ns(0, 1)?;
    let statistics = stats.read(0)?;
    let image = ctx.read_rgba8(&color, ImageLayout::ColorAttachment)?;
    Ok(SelfTestResult {
        image,
        gpu_time: Duration::from_nanos(gpu_ns as u64),
        wall_time,
        statistics,
    })
}
