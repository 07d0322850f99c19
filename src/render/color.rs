//! The colour conventions the offscreen path and prepare share: the colour
//! target's format, and the exact sRGB encode and decode on the CPU (the
//! ground truth's, so an image difference measures geometry).

use crate::gpu::Format;
use crate::lighting;

/// The colour target: linear radiance in f32, blended in f32, encoded to
/// sRGB8 on the CPU after readback ([`encode_color`]).
///
/// Not an sRGB8 attachment: lavapipe's float-to-sRGB store is an
/// approximation (a polynomial in `x^0.375` and `x^0.5` with hardware
/// reciprocal square roots) that lands up to about 0.7 LSB from the exact
/// encode, so one colour channel in eight of the bricks plane at s = 0 came
/// out one LSB off the ground truth's `encode_srgb` + `quantize_unorm8`
/// (FLIP mean 7e-3) although the linear values agreed to float precision.
/// Multi-pass blending therefore happens in f32, without the [0, 1] clamp an
/// 8-bit target applies between passes; the final encode clamps.
pub const COLOR_FORMAT: Format = Format::Rgba32Float;

/// Encodes linear RGBA texels (row-major) to sRGB8 exactly as the ground
/// truth does: [`lighting::encode_srgb`] then [`lighting::quantize_unorm8`]
/// per colour channel (in f64), alpha quantised as UNORM.
pub fn encode_color(width: u32, height: u32, texels: &[[f32; 4]]) -> image::RgbaImage {
    let mut img = image::RgbaImage::new(width, height);
    for (px, t) in img.pixels_mut().zip(texels) {
        let c = |v: f32| lighting::quantize_unorm8(lighting::encode_srgb(v as f64));
        *px = image::Rgba([
            c(t[0]),
            c(t[1]),
            c(t[2]),
            lighting::quantize_unorm8(t[3] as f64),
        ]);
    }
    img
}

/// An sRGB8 albedo image decoded to linear RGBA32F texel bytes with
/// [`lighting::decode_srgb`] (alpha as UNORM), the decode the ground truth
/// uses.
///
/// Not an sRGB8 texture: lavapipe decodes sRGB texels on fetch with an
/// approximation that reads slightly bright, so a fifth of the colour channels
/// of the brick photo at s = 0 came out one LSB brighter than the truth.
/// Float texels filter (hardware sampling, mips) in linear as sRGB texels do.
pub fn linear_albedo(img: &image::RgbaImage) -> Vec<u8> {
    let mut out = Vec::with_capacity(img.as_raw().len() * 4);
    for p in img.pixels() {
        for c in 0..4 {
            let v = p.0[c] as f64 / 255.0;
            let v = if c < 3 { lighting::decode_srgb(v) } else { v };
            out.extend_from_slice(&(v as f32).to_le_bytes());
        }
    }
    out
}
