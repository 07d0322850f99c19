//! How to render and into what: [`RenderOptions`] and the attachments the
//! pipelines are built for ([`TargetFormats`]).

use crate::gpu::Format;
use crate::render::color::COLOR_FORMAT;
use serde::Serialize;

/// How to render: analysis targets, timed frames, diagnostics, the
/// attachments the pipelines are built for.
#[derive(Clone, Copy, Debug, Default)]
pub struct RenderOptions {
    /// Also write the RGBA32F analysis targets (landed uv, distance, status; base uv).
    pub analysis: bool,
    /// Timed frames after one warm-up frame (0: render once, untimed warm-up).
    pub timed_frames: u32,
    /// Diagnostic: cull nothing and paint back faces in a flag colour
    /// (magenta, `ASP_BACK_FACE_FLAG`), so a hole in a closed surface shows.
    pub flag_back_faces: bool,
    /// Overlay every drawn triangle's edges (a line pass after the fill).
    pub wireframe: bool,
    /// The attachments the pipelines are built for (the offscreen path's by
    /// default; a host engine's through [`crate::render::host`]).
    pub target: TargetFormats,
    /// Frames the host records before it waits for the oldest: one set of
    /// per-frame uniform buffers each (0 and 1 both mean one).
    pub frames_in_flight: u32,
}

/// The attachments a frame's pipelines draw into: the offscreen path's
/// ([`COLOR_FORMAT`], D32F depth, one sample, plus
/// the analysis and accumulation targets it owns) or a host engine's colour
/// and depth formats and sample count (see [`crate::render::host`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
pub struct TargetFormats {
    /// Colour attachment 0's format.
    pub color: Format,
    /// The depth (or depth-stencil) attachment's format.
    pub depth: Format,
    /// Samples per pixel of both.
    pub samples: u32,
    /// The fragment stages encode their linear colour to sRGB before they
    /// write it (`ASP_ENCODE_SRGB`): a host's 8-bit UNORM target that is to
    /// hold display values. Off for the offscreen path (the CPU encodes).
    pub encode_srgb: bool,
    /// `None`: dynamic rendering. Some: the pipelines are built against a
    /// host's `VkRenderPass` and subpass (no `VkPipelineRenderingCreateInfo`).
    pub subpass: Option<SubpassTarget>,
    /// Colour attachments 1, 2, .. after attachment 0 (a host's G-buffer,
    /// written by its shading hook), from the front; `None` ends the list.
    pub extra_colors: [Option<Format>; MAX_EXTRA_COLORS],
    /// A host's shading hook: its content key
    /// ([`crate::shader::HookSource::key`]); the fragment stages compile
    /// with it (`ASP_HOST_HOOK`, glsl/common/hook.glsl).
    pub hook: Option<u64>,
    /// The host's descriptor set layout, set 3 of every pipeline layout
    /// (its raw handle, `ash::vk::Handle::as_raw`).
    pub host_set_layout: Option<u64>,
}

/// Colour attachments a target may have besides attachment 0.
pub const MAX_EXTRA_COLORS: usize = 7;

/// A host's render pass and the subpass asperity draws in.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
pub struct SubpassTarget {
    /// The `VkRenderPass` handle's raw value (`ash::vk::Handle::as_raw`).
    pub render_pass: u64,
    /// The subpass index within it.
    pub subpass: u32,
}

impl TargetFormats {
    /// What the offscreen path renders into.
    pub const OFFSCREEN: TargetFormats = TargetFormats {
        color: COLOR_FORMAT,
        depth: Format::D32Float,
        samples: 1,
        encode_srgb: false,
        subpass: None,
        extra_colors: [None; MAX_EXTRA_COLORS],
        hook: None,
        host_set_layout: None,
    };

    /// A host engine's targets (not the offscreen path's own).
    pub fn is_host(&self) -> bool {
        *self != TargetFormats::OFFSCREEN
    }

    /// Colour attachments 1, 2, .. (see [`TargetFormats::extra_colors`]).
    pub fn extra_color_formats(&self) -> impl Iterator<Item = Format> + '_ {
        self.extra_colors.iter().map_while(|f| *f)
    }
}

impl Default for TargetFormats {
    fn default() -> TargetFormats {
        TargetFormats::OFFSCREEN
    }
}

/// Where a pipeline's vertex stage reads its attributes.
#[derive(Clone, Debug, Default, PartialEq, Eq, Hash, Serialize)]
pub enum VertexInput {
    /// asperity's own interleaved vertices (`scene::mesh::Vertex`, binding 0).
    #[default]
    Own,
    /// A host's mesh ([`crate::render::host_mesh`]): position, normal and
    /// uv from the host's buffers, the frame (`P_u`, `P_v`, handedness,
    /// shape) from asperity's per-vertex buffer after them.
    Host(HostVertexInput),
}

/// A host mesh's vertex input as the pipeline sees it.
#[derive(Clone, Debug, PartialEq, Eq, Hash, Serialize)]
pub struct HostVertexInput {
    /// Bytes per vertex of the host's buffers, bindings `0..`; asperity's
    /// frame buffer is binding `strides.len()`.
    pub strides: Vec<u32>,
    /// `[binding, byte offset]` of the position (3 x f32).
    pub position: [u32; 2],
    /// `[binding, byte offset]` of the normal (3 x f32).
    pub normal: [u32; 2],
    /// `[binding, byte offset]` of the uv (2 x f32).
    pub uv: [u32; 2],
}
