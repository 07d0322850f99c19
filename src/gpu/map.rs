//! Pure conversions from asperity's plain-data enums to Vulkan's.

use ash::vk;
use serde::Serialize;

/// The image formats asperity renders to and samples from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
pub enum Format {
    /// 8-bit RGBA, sRGB-encoded (shaders read and write linear values); 4 bytes per texel.
    Rgba8Srgb,
    /// 8-bit RGBA, linear UNORM in 0..=1; 4 bytes per texel.
    Rgba8Unorm,
    /// 16-bit float RGBA; 8 bytes per texel.
    Rgba16Float,
    /// 32-bit float RGBA; 16 bytes per texel (measurement targets, read back with `read_rgba32f`).
    Rgba32Float,
    /// One 8-bit UNORM channel in 0..=1.
    R8Unorm,
    /// One 16-bit UNORM channel in 0..=1 (height maps).
    R16Unorm,
    /// Two 16-bit SNORM channels in -1..=1 (tangent-space normal x, y).
    Rg16Snorm,
    /// One 32-bit float channel.
    R32Float,
    /// 32-bit float depth, no stencil; asperity's own depth format.
    D32Float,
    /// A host engine's swapchain formats ([`Format::from_vk`]): colour
    /// attachments only.
    Bgra8Srgb,
    /// A host's B8G8R8A8 UNORM swapchain format: colour attachments only.
    Bgra8Unorm,
    /// Host depth formats: depth attachments only.
    D16Unorm,
    /// A host's 24-bit UNORM depth with 8-bit stencil: depth attachments only.
    D24UnormS8Uint,
    /// A host's 32-bit float depth with 8-bit stencil (8 bytes per texel here): depth attachments
    /// only.
    D32FloatS8Uint,
}

impl Format {
    /// Bytes of one texel as asperity packs it for upload and readback (D24S8 counts 4, D32S8 8).
    pub fn bytes_per_texel(self) -> u32 {
        match self {
            Format::R8Unorm => 1,
            Format::R16Unorm => 2,
            Format::D16Unorm => 2,
            Format::Rgba8Srgb
            | Format::Rgba8Unorm
            | Format::Bgra8Srgb
            | Format::Bgra8Unorm
            | Format::Rg16Snorm
            | Format::R32Float
            | Format::D24UnormS8Uint
            | Format::D32Float => 4,
            Format::D32FloatS8Uint => 8,
            Format::Rgba16Float => 8,
            Format::Rgba32Float => 16,
        }
    }

    /// Whether this is a depth (or depth-stencil) format.
    pub fn is_depth(self) -> bool {
        matches!(
            self,
            Format::D32Float | Format::D16Unorm | Format::D24UnormS8Uint | Format::D32FloatS8Uint
        )
    }

    /// A depth format with a stencil aspect.
    pub fn has_stencil(self) -> bool {
        matches!(self, Format::D24UnormS8Uint | Format::D32FloatS8Uint)
    }

    /// The asperity format of a Vulkan format, for the formats asperity
    /// renders to or samples from (`None` for any other).
    pub fn from_vk(format: vk::Format) -> Option<Format> {
        ALL_FORMATS.iter().copied().find(|f| f.vk() == format)
    }

    /// The Vulkan format.
    pub fn vk(self) -> vk::Format {
        match self {
            Format::Rgba8Srgb => vk::Format::R8G8B8A8_SRGB,
            Format::Rgba8Unorm => vk::Format::R8G8B8A8_UNORM,
            Format::Rgba16Float => vk::Format::R16G16B16A16_SFLOAT,
            Format::Rgba32Float => vk::Format::R32G32B32A32_SFLOAT,
            Format::R8Unorm => vk::Format::R8_UNORM,
            Format::R16Unorm => vk::Format::R16_UNORM,
            Format::Rg16Snorm => vk::Format::R16G16_SNORM,
            Format::R32Float => vk::Format::R32_SFLOAT,
            Format::D32Float => vk::Format::D32_SFLOAT,
            Format::Bgra8Srgb => vk::Format::B8G8R8A8_SRGB,
            Format::Bgra8Unorm => vk::Format::B8G8R8A8_UNORM,
            Format::D16Unorm => vk::Format::D16_UNORM,
            Format::D24UnormS8Uint => vk::Format::D24_UNORM_S8_UINT,
            Format::D32FloatS8Uint => vk::Format::D32_SFLOAT_S8_UINT,
        }
    }

    pub(crate) fn aspect(self) -> vk::ImageAspectFlags {
        if self.has_stencil() {
            vk::ImageAspectFlags::DEPTH | vk::ImageAspectFlags::STENCIL
        } else if self.is_depth() {
            vk::ImageAspectFlags::DEPTH
        } else {
            vk::ImageAspectFlags::COLOR
        }
    }
}

const ALL_FORMATS: [Format; 14] = [
    Format::Rgba8Srgb,
    Format::Rgba8Unorm,
    Format::Rgba16Float,
    Format::Rgba32Float,
    Format::R8Unorm,
    Format::R16Unorm,
    Format::Rg16Snorm,
    Format::R32Float,
    Format::D32Float,
    Format::Bgra8Srgb,
    Format::Bgra8Unorm,
    Format::D16Unorm,
    Format::D24UnormS8Uint,
    Format::D32FloatS8Uint,
];

/// The image layouts asperity transitions between.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ImageLayout {
    /// Contents undefined (the old contents may be discarded).
    Undefined,
    /// `COLOR_ATTACHMENT_OPTIMAL`: being rendered to as a colour attachment.
    ColorAttachment,
    /// `DEPTH_ATTACHMENT_OPTIMAL`: being rendered to as a depth attachment.
    DepthAttachment,
    /// `SHADER_READ_ONLY_OPTIMAL`: sampled by shaders.
    ShaderRead,
    /// `GENERAL`: storage-image access from compute.
    General,
    /// `TRANSFER_SRC_OPTIMAL`: source of a copy or blit.
    TransferSrc,
    /// `TRANSFER_DST_OPTIMAL`: destination of a copy, blit or clear.
    TransferDst,
}

impl ImageLayout {
    pub(crate) fn vk(self) -> vk::ImageLayout {
        match self {
            ImageLayout::Undefined => vk::ImageLayout::UNDEFINED,
            ImageLayout::ColorAttachment => vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL,
            ImageLayout::DepthAttachment => vk::ImageLayout::DEPTH_ATTACHMENT_OPTIMAL,
            ImageLayout::ShaderRead => vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL,
            ImageLayout::General => vk::ImageLayout::GENERAL,
            ImageLayout::TransferSrc => vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
            ImageLayout::TransferDst => vk::ImageLayout::TRANSFER_DST_OPTIMAL,
        }
    }
}
