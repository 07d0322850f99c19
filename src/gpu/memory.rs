//! Buffers, images and samplers, with memory from gpu-allocator.
//!
//! gpu-allocator's `Allocation` has no `Drop`; each resource frees its own in
//! `Drop`, through the context's allocator (behind a `Mutex`). Every
//! allocation carries the resource's name, so a leak report says which.

use super::context::DeviceShared;
use super::map::{Format, ImageLayout};
use super::{Context, GpuError, GpuResult, vk_err};
use ash::vk;
use gpu_allocator::MemoryLocation;
use gpu_allocator::vulkan::{Allocation, AllocationCreateDesc, AllocationScheme};
use std::sync::Arc;

macro_rules! flag_set {
    ($name:ident, $vk:ty, { $($flag:ident = $value:expr),* $(,)? }) => {
        #[doc = concat!("A set of usage bits, each mapped to its `", stringify!($vk), "` bit; combine with `|`; `Default` is empty.")]
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
        pub struct $name(u32);
        impl $name {
            $(
                #[doc = concat!("The `", stringify!($flag), "` usage bit.")]
                pub const $flag: $name = $name(1 << ($value as u32));
            )*
            /// Whether every bit of `other` is also set in `self`.
            pub fn contains(self, other: $name) -> bool { self.0 & other.0 == other.0 }
        }
        impl std::ops::BitOr for $name {
            type Output = $name;
            fn bitor(self, rhs: $name) -> $name { $name(self.0 | rhs.0) }
        }
    };
}

flag_set!(BufferUsage, vk::BufferUsageFlags, {
    VERTEX = 0, INDEX = 1, UNIFORM = 2, STORAGE = 3, TRANSFER_SRC = 4, TRANSFER_DST = 5,
});

flag_set!(ImageUsage, vk::ImageUsageFlags, {
    COLOR_ATTACHMENT = 0, DEPTH_ATTACHMENT = 1, SAMPLED = 2, STORAGE = 3,
    TRANSFER_SRC = 4, TRANSFER_DST = 5,
});

impl BufferUsage {
    fn vk(self) -> vk::BufferUsageFlags {
        let pairs = [
            (Self::VERTEX, vk::BufferUsageFlags::VERTEX_BUFFER),
            (Self::INDEX, vk::BufferUsageFlags::INDEX_BUFFER),
            (Self::UNIFORM, vk::BufferUsageFlags::UNIFORM_BUFFER),
            (Self::STORAGE, vk::BufferUsageFlags::STORAGE_BUFFER),
            (Self::TRANSFER_SRC, vk::BufferUsageFlags::TRANSFER_SRC),
            (Self::TRANSFER_DST, vk::BufferUsageFlags::TRANSFER_DST),
        ];
        pairs
            .iter()
            .filter(|(a, _)| self.contains(*a))
            .fold(vk::BufferUsageFlags::empty(), |acc, (_, f)| acc | *f)
    }
}

impl ImageUsage {
    fn vk(self) -> vk::ImageUsageFlags {
        let pairs = [
            (
                Self::COLOR_ATTACHMENT,
                vk::ImageUsageFlags::COLOR_ATTACHMENT,
            ),
            (
                Self::DEPTH_ATTACHMENT,
                vk::ImageUsageFlags::DEPTH_STENCIL_ATTACHMENT,
            ),
            (Self::SAMPLED, vk::ImageUsageFlags::SAMPLED),
            (Self::STORAGE, vk::ImageUsageFlags::STORAGE),
            (Self::TRANSFER_SRC, vk::ImageUsageFlags::TRANSFER_SRC),
            (Self::TRANSFER_DST, vk::ImageUsageFlags::TRANSFER_DST),
        ];
        pairs
            .iter()
            .filter(|(a, _)| self.contains(*a))
            .fold(vk::ImageUsageFlags::empty(), |acc, (_, f)| acc | *f)
    }
}

/// Where a buffer lives: written by the CPU every frame, or read back.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MemoryKind {
    /// Host-visible, written by the CPU, read by the GPU (uniforms, meshes).
    Upload,
    /// Host-visible, written by the GPU, read by the CPU (readback).
    Readback,
}

/// A GPU buffer in host-visible memory (see [`MemoryKind`]), persistently mapped; freed on drop.
pub struct Buffer {
    pub(crate) raw: vk::Buffer,
    allocation: Option<Allocation>,
    size: u64,
    shared: Arc<DeviceShared>,
}

impl Buffer {
    /// Creates a `size`-byte buffer (at least 4 bytes are allocated) named `name` for debug labels
    /// and leak reports.
    /// Errors on a failing Vulkan call or an allocation failure ([`GpuError::Allocation`]).
    pub fn new(
        ctx: &Context,
        size: u64,
        usage: BufferUsage,
        kind: MemoryKind,
        name: &str,
    ) -> GpuResult<Buffer> {
        let device = ctx.device();
        let info = vk::BufferCreateInfo::default()
            .size(size.max(4))
            .usage(usage.vk())
            .sharing_mode(vk::SharingMode::EXCLUSIVE);
        // SAFETY: plain creation on a live device.
        let raw = unsafe { device.create_buffer(&info, None) }.map_err(vk_err("vkCreateBuffer"))?;
        let requirements = unsafe { device.get_buffer_memory_requirements(raw) };
        let location = match kind {
            MemoryKind::Upload => MemoryLocation::CpuToGpu,
            MemoryKind::Readback => MemoryLocation::GpuToCpu,
        };
        let allocation =
            allocate(ctx, name, requirements, location, true).inspect_err(|_| unsafe {
                device.destroy_buffer(raw, None);
            })?;
        // SAFETY: memory and offset come from an allocation made for this buffer.
        if let Err(e) =
            unsafe { device.bind_buffer_memory(raw, allocation.memory(), allocation.offset()) }
        {
            unsafe { device.destroy_buffer(raw, None) };
            free(&ctx.shared, Some(allocation));
            return Err(vk_err("vkBindBufferMemory")(e));
        }
        set_name(ctx, raw, name);
        Ok(Buffer {
            raw,
            allocation: Some(allocation),
            size,
            shared: ctx.shared.clone(),
        })
    }

    /// A host-visible buffer filled with `bytes`.
    pub fn with_data(
        ctx: &Context,
        bytes: &[u8],
        usage: BufferUsage,
        name: &str,
    ) -> GpuResult<Buffer> {
        let mut b = Buffer::new(ctx, bytes.len() as u64, usage, MemoryKind::Upload, name)?;
        b.write(0, bytes)?;
        Ok(b)
    }

    /// Size in bytes as requested (the allocation may be larger).
    pub fn size(&self) -> u64 {
        self.size
    }

    /// Copies `bytes` into the mapped buffer at `offset`.
    pub fn write(&mut self, offset: u64, bytes: &[u8]) -> GpuResult<()> {
        let size = self.size;
        let slice = self
            .allocation
            .as_mut()
            .and_then(|a| a.mapped_slice_mut())
            .ok_or_else(|| GpuError::Invalid("buffer is not host-visible".into()))?;
        let end = offset as usize + bytes.len();
        if end as u64 > size {
            return Err(GpuError::Invalid(format!(
                "write of {} bytes at {offset} overflows a {size}-byte buffer",
                bytes.len()
            )));
        }
        slice[offset as usize..end].copy_from_slice(bytes);
        Ok(())
    }

    /// [`Buffer::write`] through a shared reference: the per-frame blocks a
    /// host scene rewrites while its other parts are shared.
    ///
    /// # Safety
    /// Nothing else reads or writes this buffer's mapped memory on the CPU
    /// meanwhile (the caller serialises; a slice from [`Buffer::read`] must
    /// not be alive).
    pub(crate) unsafe fn write_shared(&self, offset: u64, bytes: &[u8]) -> GpuResult<()> {
        let ptr = self
            .allocation
            .as_ref()
            .and_then(|a| a.mapped_ptr())
            .ok_or_else(|| GpuError::Invalid("buffer is not host-visible".into()))?;
        let end = offset + bytes.len() as u64;
        if end > self.size {
            return Err(GpuError::Invalid(format!(
                "write of {} bytes at {offset} overflows a {}-byte buffer",
                bytes.len(),
                self.size
            )));
        }
        // SAFETY: in bounds of the mapped allocation (at least `size` bytes);
        // the caller rules out any other CPU access meanwhile.
        unsafe {
            std::ptr::copy_nonoverlapping(
                bytes.as_ptr(),
                ptr.as_ptr().cast::<u8>().add(offset as usize),
                bytes.len(),
            );
        }
        Ok(())
    }

    /// The mapped contents (after the GPU wrote them and the submit finished).
    pub fn read(&self) -> GpuResult<&[u8]> {
        self.allocation
            .as_ref()
            .and_then(|a| a.mapped_slice())
            .map(|s| &s[..self.size as usize])
            .ok_or_else(|| GpuError::Invalid("buffer is not host-visible".into()))
    }
}

impl Drop for Buffer {
    fn drop(&mut self) {
        // SAFETY: the owner has waited for the GPU before dropping (submits are
        // synchronous); the buffer and its memory are ours.
        unsafe { self.shared.device.destroy_buffer(self.raw, None) };
        free(&self.shared, self.allocation.take());
    }
}

/// Plain description of a 2D image or 2D array image; also its cache key.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct ImageDesc {
    /// Texel format.
    pub format: Format,
    /// Width of mip 0 in texels (1..=`maxImageDimension2D`).
    pub width: u32,
    /// Height of mip 0 in texels (1..=`maxImageDimension2D`).
    pub height: u32,
    /// Mip levels (at least 1); more than 1 only for single-layer images when uploaded.
    pub mip_levels: u32,
    /// Array layers (1 for a plain 2D image).
    pub layers: u32,
    /// Viewed as a 2D array (`sampler2DArray`), even with one layer.
    pub array: bool,
    /// How the image may be used; [`ImageDesc::new_2d`] gives `SAMPLED` only.
    pub usage: ImageUsage,
    /// Debug name, used in labels, errors and leak reports.
    pub name: String,
}

impl ImageDesc {
    /// A single-layer 2D image of `width x height` texels: one mip, `SAMPLED` usage, named "image".
    pub fn new_2d(format: Format, width: u32, height: u32) -> ImageDesc {
        ImageDesc {
            format,
            width,
            height,
            mip_levels: 1,
            layers: 1,
            array: false,
            usage: ImageUsage::SAMPLED,
            name: String::from("image"),
        }
    }
    /// A 2D array of `layers` images of `width x height`, viewed as
    /// `VK_IMAGE_VIEW_TYPE_2D_ARRAY` (a `sampler2DArray` in GLSL).
    pub fn new_2d_array(format: Format, width: u32, height: u32, layers: u32) -> ImageDesc {
        ImageDesc {
            layers: layers.max(1),
            array: true,
            ..ImageDesc::new_2d(format, width, height)
        }
    }
    /// Bytes of the tightly packed texels of mip 0 over every layer.
    pub fn level0_bytes(&self) -> usize {
        self.width as usize
            * self.height as usize
            * self.layers as usize
            * self.format.bytes_per_texel() as usize
    }
    /// Replaces the usage flags.
    pub fn usage(mut self, usage: ImageUsage) -> Self {
        self.usage = usage;
        self
    }
    /// Sets the mip level count (clamped to at least 1).
    pub fn mip_levels(mut self, levels: u32) -> Self {
        self.mip_levels = levels.max(1);
        self
    }
    /// Sets the full chain down to 1x1: floor(log2(max(width, height))) + 1 levels.
    pub fn full_mip_chain(self) -> Self {
        let levels = 32 - self.width.max(self.height).max(1).leading_zeros();
        self.mip_levels(levels)
    }
    /// Sets the debug name.
    pub fn name(mut self, name: impl Into<String>) -> Self {
        self.name = name.into();
        self
    }
}

/// A device-local 2D (array) image with one view over all its mips and layers; freed on drop.
pub struct Image {
    pub(crate) raw: vk::Image,
    pub(crate) view: vk::ImageView,
    allocation: Option<Allocation>,
    desc: ImageDesc,
    shared: Arc<DeviceShared>,
}

impl Image {
    /// Creates the image and its view (single-sampled, optimal tiling, initial layout `Undefined`).
    /// Errors ([`GpuError::Invalid`]) on a side of 0 or above `maxImageDimension2D`, on 0 or more
    /// than 256 layers, or more than one layer without `array`; else on a Vulkan or allocation
    /// failure.
    pub fn new(ctx: &Context, desc: &ImageDesc) -> GpuResult<Image> {
        let max = ctx.info().max_image_dimension_2d;
        if desc.width == 0 || desc.height == 0 || desc.width > max || desc.height > max {
            return Err(GpuError::Invalid(format!(
                "image '{}' is {}x{}; the device allows 1..={max} on a side",
                desc.name, desc.width, desc.height
            )));
        }
        // Vulkan guarantees maxImageArrayLayers >= 256.
        if desc.layers == 0 || desc.layers > 256 || (desc.layers > 1 && !desc.array) {
            return Err(GpuError::Invalid(format!(
                "image '{}' has {} layers; allowed 1..=256, more than one only as an array",
                desc.name, desc.layers
            )));
        }
        let device = ctx.device();
        let info = vk::ImageCreateInfo::default()
            .image_type(vk::ImageType::TYPE_2D)
            .format(desc.format.vk())
            .extent(vk::Extent3D {
                width: desc.width,
                height: desc.height,
                depth: 1,
            })
            .mip_levels(desc.mip_levels)
            .array_layers(desc.layers)
            .samples(vk::SampleCountFlags::TYPE_1)
            .tiling(vk::ImageTiling::OPTIMAL)
            .usage(desc.usage.vk())
            .sharing_mode(vk::SharingMode::EXCLUSIVE)
            .initial_layout(vk::ImageLayout::UNDEFINED);
        // SAFETY: plain creation on a live device.
        let raw = unsafe { device.create_image(&info, None) }.map_err(vk_err("vkCreateImage"))?;
        let requirements = unsafe { device.get_image_memory_requirements(raw) };
        let allocation = allocate(
            ctx,
            &desc.name,
            requirements,
            MemoryLocation::GpuOnly,
            false,
        )
        .inspect_err(|_| unsafe { device.destroy_image(raw, None) })?;
        let view_info = vk::ImageViewCreateInfo::default()
            .image(raw)
            .view_type(if desc.array {
                vk::ImageViewType::TYPE_2D_ARRAY
            } else {
                vk::ImageViewType::TYPE_2D
            })
            .format(desc.format.vk())
            .subresource_range(subresource_range(desc.format, desc.mip_levels, desc.layers));
        // SAFETY: the allocation was made for this image's requirements.
        let view =
            unsafe { device.bind_image_memory(raw, allocation.memory(), allocation.offset()) }
                .map_err(vk_err("vkBindImageMemory"))
                .and_then(|_| {
                    unsafe { device.create_image_view(&view_info, None) }
                        .map_err(vk_err("vkCreateImageView"))
                });
        let view = match view {
            Ok(v) => v,
            Err(e) => {
                unsafe { device.destroy_image(raw, None) };
                free(&ctx.shared, Some(allocation));
                return Err(e);
            }
        };
        set_name(ctx, raw, &desc.name);
        Ok(Image {
            raw,
            view,
            allocation: Some(allocation),
            desc: desc.clone(),
            shared: ctx.shared.clone(),
        })
    }

    /// The description it was created from.
    pub fn desc(&self) -> &ImageDesc {
        &self.desc
    }
    /// Width of mip 0 in texels.
    pub fn width(&self) -> u32 {
        self.desc.width
    }
    /// Height of mip 0 in texels.
    pub fn height(&self) -> u32 {
        self.desc.height
    }
    /// Texel format.
    pub fn format(&self) -> Format {
        self.desc.format
    }
    /// Array layers (1 for a plain 2D image).
    pub fn layers(&self) -> u32 {
        self.desc.layers
    }
}

impl Drop for Image {
    fn drop(&mut self) {
        // SAFETY: submits are synchronous, so the GPU no longer uses the image.
        unsafe {
            self.shared.device.destroy_image_view(self.view, None);
            self.shared.device.destroy_image(self.raw, None);
        }
        free(&self.shared, self.allocation.take());
    }
}

pub(crate) fn subresource_range(
    format: Format,
    levels: u32,
    layers: u32,
) -> vk::ImageSubresourceRange {
    vk::ImageSubresourceRange {
        aspect_mask: format.aspect(),
        base_mip_level: 0,
        level_count: levels,
        base_array_layer: 0,
        layer_count: layers,
    }
}

fn allocate(
    ctx: &Context,
    name: &str,
    requirements: vk::MemoryRequirements,
    location: MemoryLocation,
    linear: bool,
) -> GpuResult<Allocation> {
    let mut allocator = ctx
        .shared
        .allocator
        .lock()
        .map_err(|_| GpuError::Invalid("allocator lock poisoned".into()))?;
    ctx.shared
        .allocations_made
        .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    allocator
        .allocate(&AllocationCreateDesc {
            name,
            requirements,
            location,
            linear,
            allocation_scheme: AllocationScheme::GpuAllocatorManaged,
        })
        .map_err(|source| GpuError::Allocation {
            name: name.to_string(),
            source,
        })
}

fn free(shared: &DeviceShared, allocation: Option<Allocation>) {
    if let Some(a) = allocation
        && !a.is_null()
        && let Ok(mut allocator) = shared.allocator.lock()
    {
        let _ = allocator.free(a);
    }
}

fn set_name<H: vk::Handle>(ctx: &Context, handle: H, name: &str) {
    if !ctx.info().validation {
        return;
    }
    let Ok(cname) = std::ffi::CString::new(name) else {
        return;
    };
    let loader = ash::ext::debug_utils::Device::new(&ctx.shared.instance, &ctx.shared.device);
    let info = vk::DebugUtilsObjectNameInfoEXT::default()
        .object_handle(handle)
        .object_name(&cname);
    // SAFETY: debug utils is enabled whenever validation is.
    let _ = unsafe { loader.set_debug_utils_object_name(&info) };
}

/// Address modes of a hardware sampler.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum AddressModeGpu {
    /// Wraps around (texture coordinates taken modulo 1).
    Repeat,
    /// Clamps to the edge texel.
    ClampToEdge,
    /// Repeats, mirrored every other tile.
    MirroredRepeat,
}

/// Texel filter of a hardware sampler (also picks the mip filter).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum FilterGpu {
    /// Nearest texel (and nearest mip).
    Nearest,
    /// Bilinear within a mip, linear between mips (trilinear with mipmaps).
    Linear,
}

/// A hardware sampler; measurement mode uses `texelFetch` and ignores it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SamplerDesc {
    /// Magnification, minification and mip filter.
    pub filter: FilterGpu,
    /// Whether all mips are sampled (`maxLod` unclamped); false pins sampling to mip 0.
    pub mipmaps: bool,
    /// Address mode on u, v and w.
    pub address: AddressModeGpu,
    /// Maximum anisotropy (e.g. 16.0), or `None` for isotropic filtering.
    pub anisotropy: Option<f32>,
}

/// A hardware sampler object; destroyed on drop.
pub struct Sampler {
    pub(crate) raw: vk::Sampler,
    shared: Arc<DeviceShared>,
}

impl Sampler {
    /// Creates the sampler (`minLod` 0); errors only if `vkCreateSampler` fails.
    pub fn new(ctx: &Context, desc: &SamplerDesc) -> GpuResult<Sampler> {
        let filter = match desc.filter {
            FilterGpu::Nearest => vk::Filter::NEAREST,
            FilterGpu::Linear => vk::Filter::LINEAR,
        };
        let address = match desc.address {
            AddressModeGpu::Repeat => vk::SamplerAddressMode::REPEAT,
            AddressModeGpu::ClampToEdge => vk::SamplerAddressMode::CLAMP_TO_EDGE,
            AddressModeGpu::MirroredRepeat => vk::SamplerAddressMode::MIRRORED_REPEAT,
        };
        let mip_mode = if desc.filter == FilterGpu::Linear {
            vk::SamplerMipmapMode::LINEAR
        } else {
            vk::SamplerMipmapMode::NEAREST
        };
        let info = vk::SamplerCreateInfo::default()
            .mag_filter(filter)
            .min_filter(filter)
            .mipmap_mode(mip_mode)
            .address_mode_u(address)
            .address_mode_v(address)
            .address_mode_w(address)
            .anisotropy_enable(desc.anisotropy.is_some())
            .max_anisotropy(desc.anisotropy.unwrap_or(1.0))
            .min_lod(0.0)
            .max_lod(if desc.mipmaps {
                vk::LOD_CLAMP_NONE
            } else {
                0.0
            });
        // SAFETY: plain creation; anisotropy is enabled on every asperity device.
        let raw = unsafe { ctx.device().create_sampler(&info, None) }
            .map_err(vk_err("vkCreateSampler"))?;
        Ok(Sampler {
            raw,
            shared: ctx.shared.clone(),
        })
    }
}

impl Drop for Sampler {
    fn drop(&mut self) {
        // SAFETY: submits are synchronous; nothing uses the sampler now.
        unsafe { self.shared.device.destroy_sampler(self.raw, None) };
    }
}

impl Context {
    /// Uploads tightly packed texels into mip 0 of `image` (every layer of
    /// an array, layer by layer) and, when it has a mip chain, fills the
    /// chain by linear blits. Leaves it in `ShaderRead`.
    pub fn upload_image(&self, image: &Image, texels: &[u8]) -> GpuResult<()> {
        let expected = image.desc.level0_bytes();
        if image.desc.mip_levels > 1 && image.desc.layers > 1 {
            return Err(GpuError::Invalid(format!(
                "'{}': mip chains are generated for single-layer images only",
                image.desc.name
            )));
        }
        if texels.len() != expected {
            return Err(GpuError::Invalid(format!(
                "upload to '{}' has {} bytes, expected {expected}",
                image.desc.name,
                texels.len()
            )));
        }
        let staging = Buffer::with_data(self, texels, BufferUsage::TRANSFER_SRC, "staging")?;
        let mut cmds = self.commands()?;
        cmds.mark(format!("upload {}", image.desc.name));
        cmds.transition(image, ImageLayout::Undefined, ImageLayout::TransferDst);
        cmds.copy_buffer_to_image(&staging, image);
        if image.desc.mip_levels > 1 {
            cmds.generate_mips(image);
        } else {
            cmds.transition(image, ImageLayout::TransferDst, ImageLayout::ShaderRead);
        }
        self.submit_and_wait(cmds)?;
        Ok(())
    }

    /// Copies mip 0 of `image` (currently in `layout`) to the CPU, tightly packed.
    /// The image is left in `TransferSrc`.
    pub fn read_image(&self, image: &Image, layout: ImageLayout) -> GpuResult<Vec<u8>> {
        let size =
            image.width() as u64 * image.height() as u64 * image.format().bytes_per_texel() as u64;
        let buffer = Buffer::new(
            self,
            size,
            BufferUsage::TRANSFER_DST,
            MemoryKind::Readback,
            "readback",
        )?;
        let mut cmds = self.commands()?;
        cmds.mark(format!("readback {}", image.desc.name));
        cmds.transition(image, layout, ImageLayout::TransferSrc);
        cmds.copy_image_to_buffer(image, &buffer);
        self.submit_and_wait(cmds)?;
        Ok(buffer.read()?.to_vec())
    }

    /// Reads an 8-bit RGBA image (sRGB or UNORM) into an `image::RgbaImage`.
    pub fn read_rgba8(&self, image: &Image, layout: ImageLayout) -> GpuResult<image::RgbaImage> {
        if !matches!(image.format(), Format::Rgba8Srgb | Format::Rgba8Unorm) {
            return Err(GpuError::Invalid(format!(
                "'{}' is {:?}, not an 8-bit RGBA image",
                image.desc.name,
                image.format()
            )));
        }
        let bytes = self.read_image(image, layout)?;
        image::RgbaImage::from_raw(image.width(), image.height(), bytes)
            .ok_or_else(|| GpuError::Invalid("readback size mismatch".into()))
    }

    /// Reads an RGBA32F image as `[f32; 4]` texels, row-major.
    pub fn read_rgba32f(&self, image: &Image, layout: ImageLayout) -> GpuResult<Vec<[f32; 4]>> {
        if image.format() != Format::Rgba32Float {
            return Err(GpuError::Invalid(format!(
                "'{}' is {:?}, not RGBA32F",
                image.desc.name,
                image.format()
            )));
        }
        let bytes = self.read_image(image, layout)?;
        Ok(bytes
            .chunks_exact(16)
            .map(|c| {
                let f = |i: usize| f32::from_le_bytes([c[i], c[i + 1], c[i + 2], c[i + 3]]);
                [f(0), f(4), f(8), f(12)]
            })
            .collect())
    }
}
