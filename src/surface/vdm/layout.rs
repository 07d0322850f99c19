//! The GPU-ready description of a compressed table: plain data and byte
//! buffers in the layout a renderer uploads without bindless (2D array
//! textures of `R16G16B16A16_SFLOAT`, four factors per texel).

use serde::{Deserialize, Serialize};

use super::CurvatureRange;
use crate::surface::sample::AddressMode;

/// The texel format of every texture here: `VK_FORMAT_R16G16B16A16_SFLOAT`.
pub const TEXEL_FORMAT: &str = "R16G16B16A16_SFLOAT";
/// Bytes per texel (four f16).
pub const TEXEL_BYTES: usize = 8;

/// One 2D array texture: `layers` images of `width x height` RGBA16F
/// texels, tightly packed layer by layer, row by row (row 0 first), texel by
/// texel, channels R, G, B, A, each an IEEE half in little-endian order: the
/// layout of a `vkCmdCopyBufferToImage` with `bufferRowLength = 0` over
/// `layerCount = layers`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TextureArray {
    /// Width of each layer in texels (W for weights, `Nφ` for eigen images).
    pub width: u32,
    /// Height of each layer in texels (H for weights, `Nθ` for depth eigen images, 1 for MVM eigen
    /// images).
    pub height: u32,
    /// Array layers (`G` for weights, `Nc G` for eigen images).
    pub layers: u32,
    /// Addressing along the width (x or φ) and the height (y or θ).
    pub address_u: AddressMode,
    /// Addressing along the height (y or θ; θ always clamps).
    pub address_v: AddressMode,
    /// The packed texels, `width * height * layers * TEXEL_BYTES` bytes (not serialised).
    #[serde(skip)]
    pub bytes: Vec<u8>,
}

impl TextureArray {
    /// The four f16 values of texel `(x, y)` of `layer`, decoded to f32.
    pub fn texel(&self, x: u32, y: u32, layer: u32) -> [f32; 4] {
        let i = (((layer * self.height + y) * self.width + x) as usize) * TEXEL_BYTES;
        std::array::from_fn(|c| {
            f16_to_f32(u16::from_le_bytes([
                self.bytes[i + 2 * c],
                self.bytes[i + 2 * c + 1],
            ]))
        })
    }
}

/// Everything a renderer needs to reconstruct `d(x, y, θ, φ, c)` and the
/// max-view angle on the GPU.
///
/// # Reconstruction
/// With `G = ceil(k / 4)` groups of four factors:
/// ```text
/// d(x, y, θ, φ, c) = Σ_g dot(d_weights[layer g](x, y),
///                            lerp(d_eigen[layer c0 G + g](φ, θ), d_eigen[layer c1 G + g](φ, θ), fc))
/// ```
/// with `(c0, c1, fc)` from [`CurvatureRange::locate`] (by hand: the
/// curvature layers are not filtered by the sampler). The same formula with
/// `mvm_*` and the one-row eigen images gives the largest polar angle that
/// still hits (radians); a ray hits when `θ < θ_max`. Unused channels of the
/// last group are zero.
///
/// # Coordinates
/// - Weights: texel `(x, y)` of the height map's grid (texel centres at
///   `(i + 0.5) / W` in uv), addressed like the height map.
/// - Eigen-functions: `u = φ / 2π` (φ sample `j` at the texel centre
///   `(j + 0.5) / Nφ`, repeat), `v = θ / (π/2)` (θ sample `i` at
///   `(i + 0.5) / Nθ`, clamp); bilinear filtering in (φ, θ) is exact
///   interpolation of the factors because the reconstruction is linear in
///   them. The MVM eigen images are `Nφ x 1`.
/// - d is in texels of the height map, θ and φ as in the table's conventions
///   (φ the uv azimuth of the ray's travel, `-V`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GpuLayout {
    /// Texel format of all four textures, [`TEXEL_FORMAT`].
    pub format: String,
    /// Depth eigen-functions `k` (1..=16; `ceil(k / 4)` layers per curvature).
    pub k: u32,
    /// Max-view-angle eigen-functions (1..=16).
    pub k_mvm: u32,
    /// `Nθ`, the depth eigen images' height.
    pub theta_samples: u32,
    /// `Nφ`, the eigen images' width.
    pub phi_samples: u32,
    /// The curvature samples (texel units) the eigen layers are indexed by.
    pub curvatures: CurvatureRange,
    /// Depth weights: `W x H`, `G` layers, addressed like the height map.
    pub d_weights: TextureArray,
    /// Depth eigen-functions: `Nφ x Nθ`, `Nc G` layers (curvature `c`, group `g` at layer `c G +
    /// g`); repeat in φ, clamp in θ.
    pub d_eigen: TextureArray,
    /// MVM weights: `W x H`, `ceil(k_mvm / 4)` layers.
    pub mvm_weights: TextureArray,
    /// MVM eigen-functions: `Nφ x 1`, `Nc ceil(k_mvm / 4)` layers.
    pub mvm_eigen: TextureArray,
}

impl GpuLayout {
    /// Bytes of all four textures together.
    pub fn total_bytes(&self) -> usize {
        [
            &self.d_weights,
            &self.d_eigen,
            &self.mvm_weights,
            &self.mvm_eigen,
        ]
        .iter()
        .map(|t| t.bytes.len())
        .sum()
    }

    /// `ceil(k / 4)`.
    pub fn groups(k: u32) -> u32 {
        k.div_ceil(4)
    }
}

/// Packs `values` (`n x k` row-major: per texel, `k` factors) into `G`
/// layers of `width x height` RGBA16F, `n = width * height`: group `g` of
/// row `row` goes to the layer and texel index within it that
/// `place(row, g)` returns.
pub(super) fn pack(
    values: &[f32],
    k: usize,
    width: u32,
    height: u32,
    layers: u32,
    place: impl Fn(usize, usize) -> (u32, u32),
) -> Vec<u8> {
    let plane = (width * height) as usize;
    let mut bytes = vec![0u8; plane * layers as usize * TEXEL_BYTES];
    let groups = k.div_ceil(4);
    for (row, factors) in values.chunks(k.max(1)).enumerate() {
        for g in 0..groups {
            let (layer, texel) = place(row, g);
            let base = (layer as usize * plane + texel as usize) * TEXEL_BYTES;
            for ch in 0..4 {
                let m = 4 * g + ch;
                let v = if m < k { factors[m] } else { 0.0 };
                bytes[base + 2 * ch..base + 2 * ch + 2]
                    .copy_from_slice(&f32_to_f16(v).to_le_bytes());
            }
        }
    }
    bytes
}

/// IEEE 754 binary16 from f32, round to nearest even (overflow to ±inf,
/// NaN kept NaN, subnormals rounded).
pub fn f32_to_f16(x: f32) -> u16 {
    let bits = x.to_bits();
    let sign = ((bits >> 16) & 0x8000) as u16;
    let exp = ((bits >> 23) & 0xff) as i32;
    let man = bits & 0x7f_ffff;
    if exp == 0xff {
        return sign | 0x7c00 | if man != 0 { 0x200 } else { 0 };
    }
    let e = exp - 127 + 15;
    if e >= 0x1f {
        return sign | 0x7c00;
    }
    if e <= 0 {
        if e < -10 {
            return sign;
        }
        // Subnormal: shift the full significand (with its hidden bit).
        let m = man | 0x80_0000;
        let shift = (14 - e) as u32;
        let half = 1u32 << (shift - 1);
        let rest = m & ((1 << shift) - 1);
        let mut h = m >> shift;
        if rest > half || (rest == half && h & 1 == 1) {
            h += 1;
        }
        return sign | h as u16;
    }
    let mut h = ((e as u32) << 10) | (man >> 13);
    let rest = man & 0x1fff;
    if rest > 0x1000 || (rest == 0x1000 && h & 1 == 1) {
        // A carry into the exponent is the correct rounding (up to inf).
        h += 1;
    }
    sign | h as u16
}

/// f32 from IEEE 754 binary16 (exact).
pub fn f16_to_f32(h: u16) -> f32 {
    let sign = u32::from(h & 0x8000) << 16;
    let exp = u32::from((h >> 10) & 0x1f);
    let man = u32::from(h & 0x3ff);
    let bits = match (exp, man) {
        (0, 0) => sign,
        (0, m) => {
            // Subnormal: value m * 2^-24.
            let v = m as f32 * (1.0 / 16_777_216.0);
            return if sign != 0 { -v } else { v };
        }
        (0x1f, 0) => sign | 0x7f80_0000,
        (0x1f, m) => sign | 0x7f80_0000 | (m << 13),
        (e, m) => sign | ((e + 127 - 15) << 23) | (m << 13),
    };
    f32::from_bits(bits)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn f16_round_trip_and_rounding() {
        // Every half converts to f32 and back unchanged (NaN payloads aside).
        for h in 0..=u16::MAX {
            let f = f16_to_f32(h);
            if f.is_nan() {
                assert!(f32_to_f16(f) & 0x7c00 == 0x7c00 && f32_to_f16(f) & 0x3ff != 0);
            } else {
                assert_eq!(f32_to_f16(f), h, "h = {h:#06x}, f = {f}");
            }
        }
        assert_eq!(f32_to_f16(1.0), 0x3c00);
        assert_eq!(f32_to_f16(-2.0), 0xc000);
        assert_eq!(f32_to_f16(65504.0), 0x7bff);
        assert_eq!(f32_to_f16(65520.0), 0x7c00);
        // 1 + 2^-11 is halfway between 1 and the next half: ties to even (1).
        assert_eq!(f32_to_f16(1.0 + 1.0 / 2048.0), 0x3c00);
        assert_eq!(f32_to_f16(1.0 + 3.0 / 2048.0), 0x3c02);
        // Smallest subnormal and half of it (ties to even: zero).
        assert_eq!(f32_to_f16(2f32.powi(-24)), 0x0001);
        assert_eq!(f32_to_f16(2f32.powi(-25)), 0x0000);
        assert_eq!(f32_to_f16(1.5 * 2f32.powi(-24)), 0x0002);
    }
}
