//! Which diagonal the device's tessellator splits a quad patch along at
//! level 1.
//!
//! With every inner and outer level 1, the quad domain is emitted as its
//! four corners and one pair of triangles; Vulkan leaves the diagonal to
//! the implementation. tess-displacement's error mode draws such a patch
//! along the diagonal its relief prefers, turning the domain a quarter
//! where the device would draw the other one (`glsl/tess-displacement/`),
//! so it must know the device's: [`probe`] draws one patch at level 1 into
//! a 2 x 2 target and reads which triangles it made. A plan that draws
//! quad patches in error mode asks for it once per renderer
//! (`Renderer`'s cache); nothing else runs it.

use crate::gpu::{
    BlendMode, ClearValue, Context, CullMode, Format, FrontFace, GraphicsPipeline,
    GraphicsPipelineDesc, Image, ImageDesc, ImageLayout, ImageUsage, PolygonMode, RenderTarget,
    RenderingDesc, ShaderStageDesc, Topology, VertexLayout,
};
use crate::render::error::RenderError;
use crate::shader::ShaderCompiler;
use serde::Serialize;

/// The diagonal a level-1 quad patch is split along, in the domain's
/// coordinates (`gl_TessCoord`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum QuadDiagonal {
    /// From the domain's `(0, 0)` to `(1, 1)`.
    Main,
    /// From `(1, 0)` to `(0, 1)` (lavapipe's, Mesa 22.3).
    Anti,
}

impl QuadDiagonal {
    /// The value the TCS reads (`frame.counts.w`): 0 [`QuadDiagonal::Main`],
    /// 1 [`QuadDiagonal::Anti`].
    pub fn shader_value(self) -> i32 {
        match self {
            QuadDiagonal::Main => 0,
            QuadDiagonal::Anti => 1,
        }
    }

    /// The other diagonal.
    pub fn other(self) -> QuadDiagonal {
        match self {
            QuadDiagonal::Main => QuadDiagonal::Anti,
            QuadDiagonal::Anti => QuadDiagonal::Main,
        }
    }
}

/// The probe's stages (`glsl/probe/`).
const STAGES: [&str; 4] = [
    "probe/quad-diagonal.vert",
    "probe/quad-diagonal.tesc",
    "probe/quad-diagonal.tese",
    "probe/quad-diagonal.frag",
];

/// What each diagonal leaves in the 2 x 2 target's red channel, pixels in
/// row order: the weight of the domain's corner `(1, 1)` at the pixel
/// centres `(0.25 | 0.75, 0.25 | 0.75)`, interpolated over the triangle
/// each lies in (a centre on the shared diagonal reads the same from both).
/// Along the main diagonal: 0.25, 0.25, 0.25, 0.75; along the other: 0, 0,
/// 0 and 0.5 (the far triangle's weight `u + v - 1`).
pub const EXPECTED: [(QuadDiagonal, [u8; 4]); 2] = [
    (QuadDiagonal::Main, [64, 64, 64, 191]),
    (QuadDiagonal::Anti, [0, 0, 0, 128]),
];

/// Which diagonal `red` (the probe's four pixels, row order) shows: the
/// pattern of [`EXPECTED`] within 2 levels in every pixel, else `None`.
pub fn classify(red: [u8; 4]) -> Option<QuadDiagonal> {
    EXPECTED
        .iter()
        .find(|(_, want)| {
            want.iter()
                .zip(red)
                .all(|(w, r)| (i16::from(*w) - i16::from(r)).abs() <= 2)
        })
        .map(|(d, _)| *d)
}

/// Draws one quad patch at level 1 on `ctx` and reads the diagonal its
/// tessellator split it along (the pixel values, [`classify`]). An
/// implementation that drew anything else is refused: error mode could not
/// say what it draws.
pub fn probe(ctx: &Context, shaders: &ShaderCompiler) -> Result<QuadDiagonal, RenderError> {
    let red = probe_pixels(ctx, shaders)?;
    classify(red).ok_or_else(|| {
        RenderError::Internal(format!(
            "the tessellator split a level-1 quad patch along neither diagonal (probe pixels {red:?}, expected {:?} or {:?})",
            EXPECTED[0].1, EXPECTED[1].1
        ))
    })
}

/// The probe's four red values, row order.
pub fn probe_pixels(ctx: &Context, shaders: &ShaderCompiler) -> Result<[u8; 4], RenderError> {
    let mut stages = Vec::new();
    for path in STAGES {
        let compiled = shaders.compile("quad-diagonal probe", path, &[])?;
        stages.push(ShaderStageDesc {
            stage: compiled.stage,
            spirv: compiled.spirv,
            specialization: Vec::new(),
        });
    }
    let desc = GraphicsPipelineDesc {
        name: "quad-diagonal-probe".into(),
        stages,
        vertex: VertexLayout::default(),
        topology: Topology::PatchList(4),
        polygon_mode: PolygonMode::Fill,
        cull: CullMode::None,
        front_face: FrontFace::CounterClockwise,
        depth: None,
        depth_bias: None,
        color_formats: vec![(Format::Rgba8Unorm, BlendMode::Replace)],
        depth_format: None,
        samples: 1,
        render_pass: None,
        set_layouts: Vec::new(),
        host_set_layout: None,
        push_constants: None,
    };
    let pipeline = GraphicsPipeline::new(ctx, &desc)?;
    let color = Image::new(
        ctx,
        &ImageDesc::new_2d(Format::Rgba8Unorm, 2, 2)
            .usage(ImageUsage::COLOR_ATTACHMENT | ImageUsage::TRANSFER_SRC)
            .name("quad-diagonal-probe"),
    )?;
    let mut cmds = ctx.commands()?;
    cmds.mark("quad-diagonal probe");
    cmds.transition(&color, ImageLayout::Undefined, ImageLayout::ColorAttachment);
    cmds.begin_rendering(&RenderingDesc {
        color: vec![RenderTarget {
            image: &color,
            clear: ClearValue::Color([1.0, 1.0, 1.0, 1.0]),
        }],
        depth: None,
        width: 2,
        height: 2,
    });
    cmds.bind_graphics_pipeline(&pipeline);
    cmds.draw(4);
    cmds.end_rendering();
    ctx.submit_and_wait(cmds)?;
    let image = ctx.read_rgba8(&color, ImageLayout::ColorAttachment)?;
    let px = |x: u32, y: u32| image.get_pixel(x, y).0[0];
    Ok([px(0, 0), px(1, 0), px(0, 1), px(1, 1)])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_diagonal_has_its_own_pattern_and_nothing_else_passes() {
        assert_eq!(classify([64, 64, 64, 191]), Some(QuadDiagonal::Main));
        assert_eq!(classify([63, 65, 64, 190]), Some(QuadDiagonal::Main));
        assert_eq!(classify([0, 0, 1, 128]), Some(QuadDiagonal::Anti));
        // The clear colour (nothing drawn), one triangle missing, a
        // bilinear patch (no triangles at all: 0.0625, 0.1875, .., 0.5625).
        assert_eq!(classify([255; 4]), None);
        assert_eq!(classify([64, 64, 255, 191]), None);
        assert_eq!(classify([16, 48, 48, 143]), None);
        assert_eq!(QuadDiagonal::Main.other(), QuadDiagonal::Anti);
        assert_eq!(QuadDiagonal::Anti.shader_value(), 1);
    }
}
