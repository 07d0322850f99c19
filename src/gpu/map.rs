//! Pure conversions from asperity's plain-data enums to Vulkan's.

use ash::vk;
use serde::Serialize;

/// The image formats asperity renders to and samples from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
pub enum Format {
    Rgba8Srgb,
    Rgba8Unorm,
    Rgba16Float,
    Rgba32Float,
    R8Unorm,
    R16Unorm,
    Rg16Snorm,
    R32Float,
    D32Float,
}

impl Format {
    pub fn bytes_per_texel(self) -> u32 {
        match self {
            Format::R8Unorm => 1,
            Format::R16Unorm => 2,
            Format::Rgba8Srgb
            | Format::Rgba8Unorm
            | Format::Rg16Snorm
            | Format::R32Float
            | Format::D32Float => 4,
            Format::Rgba16Float => 8,
            Format::Rgba32Float => 16,
        }
    }

    pub fn is_depth(self) -> bool {
        matches!(self, Format::D32Float)
    }

    pub(crate) fn vk(self) -> vk::Format {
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
        }
    }

    pub(crate) fn aspect(self) -> vk::ImageAspectFlags {
        if self.is_depth() {
            vk::ImageAspectFlags::DEPTH
        } else {
            vk::ImageAspectFlags::COLOR
        }
    }
}

/// The image layouts asperity transitions between.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ImageLayout {
    Undefined,
    ColorAttachment,
    DepthAttachment,
    ShaderRead,
    General,
    TransferSrc,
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
