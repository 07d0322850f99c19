//! The one way resources reach the device during a preparation: the
//! [`Uploader`] creates textures and buffers and records each upload and
//! its cost in the [`RenderReport`] (prepare and the derived-map builders
//! both upload through it).

use std::time::Instant;

use crate::gpu::{Buffer, BufferUsage, Context, Format, Image, ImageDesc, ImageUsage};
use crate::render::error::RenderError;
use crate::render::report::{RenderReport, UploadKind};

/// Creates textures and buffers, recording each upload and cost in the
/// report (the derived-map builders upload through it too).
pub struct Uploader<'a> {
    /// The device the resources live on.
    pub(crate) ctx: &'a Context,
    /// Where each upload and cost is recorded.
    pub(crate) report: &'a mut RenderReport,
    /// Hardware sampling: textures get a mip chain.
    pub(crate) hardware: bool,
}

impl Uploader<'_> {
    /// Hardware sampling: textures get a mip chain.
    pub fn hardware(&self) -> bool {
        self.hardware
    }

    /// Records that `item` took from `since` until now in the report.
    pub fn cost(&mut self, item: impl Into<String>, since: Instant) {
        self.report.record(item, since.elapsed());
    }

    /// Records where a precompute came from (built, memory or disk cache).
    pub fn precompute(&mut self, line: String) {
        self.report.precomputes.push(line);
    }

    /// A sampled 2D texture filled with `bytes`.
    pub fn texture(
        &mut self,
        name: &str,
        format: Format,
        w: u32,
        h: u32,
        bytes: &[u8],
        mips: bool,
    ) -> Result<Image, RenderError> {
        self.report
            .record_upload(name, UploadKind::Texture { mips }, bytes.len() as u64);
        let mut desc = ImageDesc::new_2d(format, w, h)
            .usage(ImageUsage::SAMPLED | ImageUsage::TRANSFER_DST | ImageUsage::TRANSFER_SRC)
            .name(name);
        if mips {
            desc = desc.full_mip_chain();
        }
        let image = Image::new(self.ctx, &desc)?;
        self.ctx.upload_image(&image, bytes)?;
        Ok(image)
    }

    /// An RGBA16F 2D array texture of the VDM layout.
    pub fn texture_array(
        &mut self,
        name: &str,
        t: &crate::surface::vdm::TextureArray,
    ) -> Result<Image, RenderError> {
        self.report.record_upload(
            name,
            UploadKind::Texture { mips: false },
            t.bytes.len() as u64,
        );
        let desc = ImageDesc::new_2d_array(Format::Rgba16Float, t.width, t.height, t.layers)
            .usage(ImageUsage::SAMPLED | ImageUsage::TRANSFER_DST)
            .name(name);
        let image = Image::new(self.ctx, &desc)?;
        self.ctx.upload_image(&image, &t.bytes)?;
        Ok(image)
    }

    /// A host-visible buffer filled with `bytes`.
    pub fn buffer(
        &mut self,
        name: &str,
        kind: UploadKind,
        bytes: &[u8],
        usage: BufferUsage,
    ) -> Result<Buffer, RenderError> {
        self.report.record_upload(name, kind, bytes.len() as u64);
        Ok(Buffer::with_data(self.ctx, bytes, usage, name)?)
    }
}
