//! What a host engine draws asperity into: [`HostTarget`], its attachments'
//! formats and sample count, the kind of pass it records in ([`HostPass`]:
//! dynamic rendering or a `VkRenderPass` subpass), how the colour is
//! written ([`ColorOutput`]), its frames in flight and the views it records
//! per frame; checked here into the renderer's [`TargetFormats`].

use ash::vk;
use ash::vk::Handle;

use crate::gpu::Format;
use crate::render::error::RenderError;
use crate::render::options::{MAX_EXTRA_COLORS, SubpassTarget, TargetFormats};
use crate::render::plan::MAX_FRAMES_IN_FLIGHT;

/// Marks a [`HostTarget::color_attachments`] list that was longer than
/// [`MAX_EXTRA_COLORS`] (refused at prepare).
const TOO_MANY_COLORS: vk::Format = vk::Format::from_raw(i32::MAX);

/// The kind of pass the host records asperity's draws in.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum HostPass {
    /// Inside the host's `vkCmdBeginRendering` (the device must have
    /// `dynamicRendering` enabled).
    #[default]
    Dynamic,
    /// Inside subpass `subpass` of `render_pass`, begun by the host with
    /// `VK_SUBPASS_CONTENTS_INLINE`. The pipelines are built against it (no
    /// `VkPipelineRenderingCreateInfo`), so the device needs no
    /// `dynamicRendering`. The render pass must outlive the scene.
    RenderPass {
        /// The host's render pass (or one compatible with those it begins).
        render_pass: vk::RenderPass,
        /// The subpass asperity draws in: exactly one colour attachment
        /// (the [`HostTarget::color_format`]; then each of
        /// [`HostTarget::color_attachments`]) and a depth attachment
        /// ([`HostTarget::depth_format`]), both with
        /// [`HostTarget::samples`].
        subpass: u32,
    },
}

impl HostPass {
    /// The render pass and subpass the pipelines are built against (`None`:
    /// dynamic rendering), refused in one line, starting with `what`, for a
    /// null `VkRenderPass`.
    pub(crate) fn subpass_target(&self, what: &str) -> Result<Option<SubpassTarget>, RenderError> {
        match *self {
            HostPass::Dynamic => Ok(None),
            HostPass::RenderPass {
                render_pass,
                subpass,
            } => {
                if render_pass == vk::RenderPass::null() {
                    return Err(RenderError::Input(format!(
                        "{what}: HostPass::RenderPass with a null VkRenderPass"
                    )));
                }
                Ok(Some(SubpassTarget {
                    render_pass: render_pass.as_raw(),
                    subpass,
                }))
            }
        }
    }

    /// One word for messages: "dynamic rendering" or "render pass 0x.. subpass N".
    pub fn describe(&self) -> String {
        match self {
            HostPass::Dynamic => "dynamic rendering".into(),
            HostPass::RenderPass {
                render_pass,
                subpass,
            } => format!("render pass 0x{:x} subpass {subpass}", render_pass.as_raw()),
        }
    }
}

/// How asperity writes colour into the host's colour attachment.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum ColorOutput {
    /// The default: an 8-bit target ends holding sRGB-encoded (display)
    /// values, as the offscreen path's images do. An `_SRGB` format
    /// encodes in its hardware; an 8-bit `_UNORM` format gets the same
    /// exact encode in asperity's fragment stage (`ASP_ENCODE_SRGB`), so
    /// the two agree within one step of 8 bits. Float targets (RGBA16F,
    /// RGBA32F: HDR) receive linear radiance.
    #[default]
    Display,
    /// Linear radiance into every format: a host that tone-maps or encodes
    /// a UNORM target itself later. An `_SRGB` format still encodes in
    /// hardware (that is what the format does with linear values).
    Linear,
}

/// The host's colour and depth attachments, as its pass begins them, and
/// how it records frames.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct HostTarget {
    /// For example `B8G8R8A8_SRGB` (the hardware encodes linear radiance)
    /// or `B8G8R8A8_UNORM` (see [`ColorOutput`]).
    pub color_format: vk::Format,
    /// `D32_SFLOAT`, `D24_UNORM_S8_UINT`, `D32_SFLOAT_S8_UINT` or `D16_UNORM`.
    pub depth_format: vk::Format,
    /// Samples per pixel of both attachments.
    pub samples: u32,
    /// Frames the host records before it waits for the oldest (1..=8).
    pub frames_in_flight: u32,
    /// Dynamic rendering (the default) or a render pass's subpass.
    pub pass: HostPass,
    /// sRGB-encoded display values (the default) or linear radiance.
    pub color_output: ColorOutput,
    /// How many times one frame may record the scene, each with its own
    /// camera (a main view and a reflection probe): each record of a frame
    /// takes the next of these uniform slots. 1 by default;
    /// `frames_in_flight * views_per_frame` is at most 8.
    pub views_per_frame: u32,
    /// Colour attachments 1, 2, .. after [`HostTarget::color_format`] (a
    /// G-buffer), from the front, `UNDEFINED` ending the list; written by
    /// a host shading hook only (`render::host_shading`). None by default.
    pub color_attachments: [vk::Format; MAX_EXTRA_COLORS],
}

impl HostTarget {
    /// A dynamic-rendering target with these formats: one sample, two
    /// frames in flight, display colour, one view per frame.
    pub fn new(color_format: vk::Format, depth_format: vk::Format) -> HostTarget {
        HostTarget {
            color_format,
            depth_format,
            samples: 1,
            frames_in_flight: 2,
            pass: HostPass::Dynamic,
            color_output: ColorOutput::Display,
            views_per_frame: 1,
            color_attachments: [vk::Format::UNDEFINED; MAX_EXTRA_COLORS],
        }
    }

    /// With colour attachments 1, 2, .. of `formats` (at most 7; more are
    /// refused at prepare) after attachment 0: a G-buffer a shading hook
    /// writes.
    pub fn color_attachments(self, formats: &[vk::Format]) -> HostTarget {
        let mut color_attachments = [vk::Format::UNDEFINED; MAX_EXTRA_COLORS];
        for (slot, f) in color_attachments.iter_mut().zip(formats) {
            *slot = *f;
        }
        if formats.len() > MAX_EXTRA_COLORS {
            // Kept visible to formats(), which refuses it in one line.
            color_attachments[MAX_EXTRA_COLORS - 1] = TOO_MANY_COLORS;
        }
        HostTarget {
            color_attachments,
            ..self
        }
    }

    /// Records into `subpass` of the host's `render_pass` instead.
    pub fn render_pass(self, render_pass: vk::RenderPass, subpass: u32) -> HostTarget {
        HostTarget {
            pass: HostPass::RenderPass {
                render_pass,
                subpass,
            },
            ..self
        }
    }

    /// With `samples` per pixel.
    pub fn samples(self, samples: u32) -> HostTarget {
        HostTarget { samples, ..self }
    }

    /// With `frames` in flight.
    pub fn frames_in_flight(self, frames: u32) -> HostTarget {
        HostTarget {
            frames_in_flight: frames,
            ..self
        }
    }

    /// With colour written as `output`.
    pub fn color_output(self, output: ColorOutput) -> HostTarget {
        HostTarget {
            color_output: output,
            ..self
        }
    }

    /// With `views` records per frame.
    pub fn views_per_frame(self, views: u32) -> HostTarget {
        HostTarget {
            views_per_frame: views,
            ..self
        }
    }

    /// The uniform slots the scene needs: `frames_in_flight *
    /// views_per_frame`, refused in one line outside 1..=8.
    pub(crate) fn slots(&self) -> Result<u32, RenderError> {
        let (f, v) = (self.frames_in_flight, self.views_per_frame);
        if f == 0 || v == 0 || f.saturating_mul(v) > MAX_FRAMES_IN_FLIGHT {
            return Err(RenderError::Input(format!(
                "host target: {f} frames in flight x {v} views per frame: expected both at least 1 and their product at most {MAX_FRAMES_IN_FLIGHT}"
            )));
        }
        Ok(f * v)
    }

    /// The attachments the pipelines are built for, refused in one line: a
    /// format asperity does not render to, or a bad sample count.
    pub(crate) fn formats(&self) -> Result<TargetFormats, RenderError> {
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
        let unorm8 = matches!(color, Format::Bgra8Unorm | Format::Rgba8Unorm);
        let subpass = self.pass.subpass_target("host target")?;
        Ok(TargetFormats {
            color,
            depth,
            samples: self.samples,
            encode_srgb: unorm8 && self.color_output == ColorOutput::Display,
            subpass,
            extra_colors: self.extra_formats()?,
            ..TargetFormats::OFFSCREEN
        })
    }

    /// [`HostTarget::color_attachments`] checked: each a colour format
    /// asperity renders to (a G-buffer's too: RG16 SNORM, R32F, R8, R16).
    fn extra_formats(&self) -> Result<[Option<Format>; MAX_EXTRA_COLORS], RenderError> {
        let mut out = [None; MAX_EXTRA_COLORS];
        let used = self
            .color_attachments
            .iter()
            .take_while(|f| **f != vk::Format::UNDEFINED);
        for (i, (slot, f)) in out.iter_mut().zip(used).enumerate() {
            if *f == TOO_MANY_COLORS {
                return Err(RenderError::Input(format!(
                    "host target: more than {MAX_EXTRA_COLORS} colour attachments after attachment 0"
                )));
            }
            let format = Format::from_vk(*f).filter(|g| !g.is_depth()).ok_or_else(|| {
                RenderError::Input(format!(
                    "host target colour attachment {} format {f:?}: expected one asperity renders to (R8G8B8A8_UNORM, R8G8B8A8_SRGB, B8G8R8A8_UNORM, B8G8R8A8_SRGB, R16G16B16A16_SFLOAT, R32G32B32A32_SFLOAT, R16G16_SNORM, R32_SFLOAT, R8_UNORM, R16_UNORM)",
                    i + 1
                ))
            })?;
            *slot = Some(format);
        }
        Ok(out)
    }
}
