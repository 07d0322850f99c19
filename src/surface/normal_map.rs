//! Tangent-space normal maps, derived from a height map or loaded from a PNG,
//! stored as `RG16_SNORM` with z reconstructed.
//!
//! # Storage
//! Each texel keeps the tangent-space `x` (along T, +u) and `y` (along B, +v)
//! as `round(clamp(c, -1, 1) * 32767)`; the decoder (here and in the shader)
//! reads `max(v / 32767, -1)` as Vulkan's SNORM rule does, and rebuilds
//! `z = sqrt(max(0, 1 - x^2 - y^2))`. A flat texel is `(0, 0)` and decodes to
//! exactly `(0, 0, 1)`, which an RGB8 normal map cannot represent (128/255
//! is not 0.5). z is never negative: tangent-space normals point out.
//!
//! # Filter for derived maps
//! Central differences of the texel values, neighbours found with the
//! material's [`AddressMode`] (so repeat wraps, clamp and mirror-repeat reuse
//! the edge texel, which halves the difference there, matching the flat
//! bilinear reconstruction beyond the edge texel centre):
//!
//! ```text
//! dh/du = (h[i+1, j] - h[i-1, j]) * W / 2        (per uv unit)
//! dh/dv = (h[i, j+1] - h[i, j-1]) * H / 2
//! n     = normalize(-s * dh/du / wu, -s * dh/dv / wv, 1)
//! ```
//!
//! with `s` the height scale in world units and `(wu, wv) = (|P_u|, |P_v|)`
//! the base surface's world length per uv, so the normal describes the same
//! relief `P + s * h * n` that displacement builds.

use std::path::Path;

use glam::{DVec2, DVec3};

use super::height_map::{DecodedPng, HeightMap, MapError, read_png};
use super::sample::{AddressMode, TexelSource};

/// What a derived normal map needs to know about the relief it describes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NormalParams {
    /// `s`: world units for a height of 1; finite, >= 0.
    pub height_scale: f64,
    /// `(|P_u|, |P_v|)`: world length of one whole uv unit along u and v;
    /// finite, > 0.
    pub world_per_uv: DVec2,
    /// Neighbour lookup at the map edges; use the material's mode.
    pub address: AddressMode,
}

/// Largest accepted `normal_strength` for loaded maps.
pub const MAX_NORMAL_STRENGTH: f64 = 16.0;

/// Encodes one component as SNORM16 (clamped to [-1, 1], NaN to 0).
pub fn encode_snorm16(x: f64) -> i16 {
    (x.clamp(-1.0, 1.0) * 32767.0).round() as i16
}

/// Decodes one SNORM16 component as Vulkan does: `max(v / 32767, -1)`.
pub fn decode_snorm16(v: i16) -> f64 {
    (f64::from(v) / 32767.0).max(-1.0)
}

/// Rebuilds the unit normal of an RG16 texel, z from x and y.
pub fn decode_normal(texel: [i16; 2]) -> DVec3 {
    let x = decode_snorm16(texel[0]);
    let y = decode_snorm16(texel[1]);
    DVec3::new(x, y, (1.0 - x * x - y * y).max(0.0).sqrt())
}

/// Encodes a unit tangent-space normal's x and y.
fn encode_normal(n: DVec3) -> [i16; 2] {
    [encode_snorm16(n.x), encode_snorm16(n.y)]
}

/// A tangent-space normal map in RG16_SNORM form, row-major like the height
/// map it matches (row `j` at `v = (j + 0.5) / height`: a loaded PNG's top row
/// is the last row, see `crate::surface::height_map`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NormalMap {
    width: u32,
    height: u32,
    data: Vec<[i16; 2]>,
}

impl NormalMap {
    /// Derives normals from `map` with the filter in the module doc.
    pub fn from_height(map: &HeightMap, params: &NormalParams) -> Result<Self, MapError> {
        let s = params.height_scale;
        if !(s.is_finite() && s >= 0.0) {
            return Err(MapError::invalid("height_scale", s, "a finite number >= 0"));
        }
        let world = params.world_per_uv;
        if !(world.is_finite() && world.min_element() > 0.0) {
            return Err(MapError::invalid(
                "world_per_uv",
                world,
                "two finite numbers > 0 (|P_u|, |P_v|)",
            ));
        }
        let (w, h) = (map.width(), map.height());
        let mode = params.address;
        let at = |i: i64, j: i64| map.value(mode.resolve(i, w), mode.resolve(j, h));
        let mut data = Vec::with_capacity(w as usize * h as usize);
        for j in 0..i64::from(h) {
            for i in 0..i64::from(w) {
                let dhdu = (at(i + 1, j) - at(i - 1, j)) * f64::from(w) / 2.0;
                let dhdv = (at(i, j + 1) - at(i, j - 1)) * f64::from(h) / 2.0;
                let n = DVec3::new(-s * dhdu / world.x, -s * dhdv / world.y, 1.0).normalize();
                data.push(encode_normal(n));
            }
        }
        Ok(NormalMap {
            width: w,
            height: h,
            data,
        })
    }

    /// Loads a user normal map: an 8- or 16-bit RGB or RGBA PNG (alpha
    /// ignored) with each channel mapped `[0, 1] -> [-1, 1]` as `2 c / max - 1`.
    /// `normal_strength` (0..=16) scales x and y before renormalising, so 0
    /// flattens the map and 1 keeps it. A texel decoding to the zero vector
    /// becomes `(0, 0, 1)`.
    pub fn load(path: impl AsRef<Path>, normal_strength: f64) -> Result<Self, MapError> {
        check_strength(normal_strength)?;
        let path = path.as_ref();
        Self::from_decoded(read_png(path)?, normal_strength, path)
    }

    /// A normal map given as RGBA8 pixels in image order (the top row
    /// first, as a PNG stores them), decoded exactly as a loaded 8-bit RGBA
    /// PNG is (x and y scaled by `normal_strength`, renormalised).
    pub fn from_image(image: &image::RgbaImage, normal_strength: f64) -> Result<Self, MapError> {
        check_strength(normal_strength)?;
        let (width, height) = image.dimensions();
        let path = Path::new("(normal map given as pixels)");
        if width == 0 || height == 0 {
            return Err(MapError::ZeroSize {
                path: path.to_path_buf(),
                width,
                height,
            });
        }
        let samples: Vec<u16> = image.as_raw().iter().map(|&b| u16::from(b)).collect();
        let png = DecodedPng {
            width,
            height,
            channels: 4,
            bits: crate::surface::height_map::BitDepth::Eight,
            samples: crate::surface::height_map::reverse_rows(&samples, width as usize * 4),
        };
        Self::from_decoded(png, normal_strength, path)
    }

    fn from_decoded(png: DecodedPng, strength: f64, path: &Path) -> Result<Self, MapError> {
        if png.channels < 3 {
            return Err(MapError::UnsupportedFormat {
                path: path.to_path_buf(),
                found: format!("{} channel(s) (greyscale)", png.channels),
                allowed: "8- or 16-bit RGB or RGBA PNG",
            });
        }
        let max = f64::from(png.bits.max_value());
        let unit = |c: u16| 2.0 * f64::from(c) / max - 1.0;
        let data = png
            .samples
            .chunks_exact(png.channels)
            .map(|t| {
                let n = DVec3::new(unit(t[0]) * strength, unit(t[1]) * strength, unit(t[2]));
                encode_normal(n.try_normalize().unwrap_or(DVec3::Z))
            })
            .collect();
        Ok(NormalMap {
            width: png.width,
            height: png.height,
            data,
        })
    }

    /// Columns.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Rows.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// The RG16_SNORM texels, row-major, ready for upload.
    pub fn texels(&self) -> &[[i16; 2]] {
        &self.data
    }

    /// The decoded unit normal of texel `(i, j)`.
    ///
    /// # Panics
    /// If `i >= width` or `j >= height`.
    pub fn normal(&self, i: u32, j: u32) -> DVec3 {
        decode_normal(self.texel(i, j))
    }

    fn texel(&self, i: u32, j: u32) -> [i16; 2] {
        assert!(i < self.width && j < self.height, "texel out of range");
        self.data[j as usize * self.width as usize + i as usize]
    }

    /// The decoded x (c = 0) or y (c = 1) channel as a [`TexelSource`], for
    /// the same bilinear reconstruction the shader applies to the RG texture
    /// (z is rebuilt after interpolation, as there).
    ///
    /// # Panics
    /// If `c > 1`.
    pub fn channel(&self, c: usize) -> impl TexelSource + '_ {
        assert!(c < 2, "a normal map has channels 0 (x) and 1 (y)");
        Channel { map: self, c }
    }
}

/// One decoded channel of a [`NormalMap`].
struct Channel<'a> {
    map: &'a NormalMap,
    c: usize,
}

impl TexelSource for Channel<'_> {
    fn width(&self) -> u32 {
        self.map.width
    }

    fn height(&self) -> u32 {
        self.map.height
    }

    fn fetch(&self, i: u32, j: u32) -> f64 {
        decode_snorm16(self.map.texel(i, j)[self.c])
    }
}

fn check_strength(strength: f64) -> Result<(), MapError> {
    if strength.is_finite() && (0.0..=MAX_NORMAL_STRENGTH).contains(&strength) {
        Ok(())
    } else {
        Err(MapError::invalid(
            "normal_strength",
            strength,
            &format!("a number in 0..={MAX_NORMAL_STRENGTH}"),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::surface::height_map::BitDepth;
    use crate::surface::sample::sample_bilinear;
    use image::codecs::png::PngEncoder;
    use image::{ExtendedColorType, ImageEncoder};

    /// Decodes normal-map PNG bytes without touching the disk.
    fn from_png_bytes(bytes: &[u8], strength: f64) -> Result<NormalMap, MapError> {
        check_strength(strength)?;
        let path = Path::new("normals.png");
        let png = crate::surface::height_map::decode_png(bytes, path)?;
        NormalMap::from_decoded(png, strength, path)
    }

    fn params(s: f64, wu: f64, wv: f64, address: AddressMode) -> NormalParams {
        NormalParams {
            height_scale: s,
            world_per_uv: DVec2::new(wu, wv),
            address,
        }
    }

    #[test]
    fn flat_map_is_exactly_zero_and_decodes_to_z() {
        let flat = HeightMap::from_fn(7, 5, BitDepth::Sixteen, |_, _| 0.3).unwrap();
        for mode in [
            AddressMode::Repeat,
            AddressMode::Clamp,
            AddressMode::MirrorRepeat,
        ] {
            let n = NormalMap::from_height(&flat, &params(2.0, 1.0, 3.0, mode)).unwrap();
            assert!(n.texels().iter().all(|&t| t == [0, 0]));
            assert_eq!(n.normal(6, 4), DVec3::new(0.0, 0.0, 1.0));
        }
    }

    #[test]
    fn ramp_normals_match_the_analytic_slope() {
        // h = u at texel centres: dh/du = 1 per uv, world slope s / wu.
        let along_u =
            HeightMap::from_fn(16, 4, BitDepth::Sixteen, |i, _| (f64::from(i) + 0.5) / 16.0)
                .unwrap();
        let along_v =
            HeightMap::from_fn(4, 16, BitDepth::Sixteen, |_, j| (f64::from(j) + 0.5) / 16.0)
                .unwrap();
        for (s, wu) in [(1.0, 1.0), (0.5, 2.0), (3.0, 1.5), (0.1, 0.4)] {
            let k: f64 = s / wu;
            let want = -k / (1.0 + k * k).sqrt();
            let nu =
                NormalMap::from_height(&along_u, &params(s, wu, 7.0, AddressMode::Clamp)).unwrap();
            let nv =
                NormalMap::from_height(&along_v, &params(s, 7.0, wu, AddressMode::Clamp)).unwrap();
            for t in 1..15 {
                let a = nu.normal(t, 2);
                assert!((a.x - want).abs() < 1e-4, "s {s} wu {wu} i {t}: {a}");
                assert_eq!(a.y, 0.0);
                let b = nv.normal(2, t);
                assert!((b.y - want).abs() < 1e-4, "s {s} wv {wu} j {t}: {b}");
                assert_eq!(b.x, 0.0);
            }
        }
    }

    #[test]
    fn edges_follow_the_address_mode() {
        let ramp = HeightMap::from_fn(16, 1, BitDepth::Sixteen, |i, _| (f64::from(i) + 0.5) / 16.0)
            .unwrap();
        let slope = |mode| {
            let n = NormalMap::from_height(&ramp, &params(1.0, 16.0, 1.0, mode)).unwrap();
            let n = n.normal(0, 0);
            -n.x / n.z // = s * dh/du / wu
        };
        // Clamp: (h1 - h0) * 16 / 2 = 0.5 per uv, world slope 0.5 / 16.
        assert!((slope(AddressMode::Clamp) - 0.5 / 16.0).abs() < 1e-4);
        assert!((slope(AddressMode::MirrorRepeat) - 0.5 / 16.0).abs() < 1e-4);
        // Repeat: (h1 - h15) * 8 = (1.5 - 15.5) / 16 * 8 = -7 per uv.
        assert!((slope(AddressMode::Repeat) + 7.0 / 16.0).abs() < 1e-4);
    }

    #[test]
    fn snorm16_round_trip() {
        for v in -32767..=32767i16 {
            assert_eq!(encode_snorm16(decode_snorm16(v)), v);
        }
        assert_eq!(decode_snorm16(-32768), -1.0);
        assert_eq!([encode_snorm16(1.0), encode_snorm16(-7.0)], [32767, -32767]);
        assert_eq!(encode_snorm16(f64::NAN), 0);
        let mut worst = 0.0f64;
        for k in 0..=2000 {
            let x = f64::from(k) / 1000.0 - 1.0;
            worst = worst.max((decode_snorm16(encode_snorm16(x)) - x).abs());
        }
        assert!(worst <= 0.5 / 32767.0 + 1e-15, "{worst}");
        let n = decode_normal([encode_snorm16(0.6), encode_snorm16(0.0)]);
        assert!((n - DVec3::new(0.6, 0.0, 0.8)).length() < 3e-5, "{n}");
    }

    fn rgb16_png(texels: &[[u16; 3]], w: u32, h: u32) -> Vec<u8> {
        let bytes: Vec<u8> = texels
            .iter()
            .flatten()
            .flat_map(|v| v.to_ne_bytes())
            .collect();
        let mut out = Vec::new();
        PngEncoder::new(&mut out)
            .write_image(&bytes, w, h, ExtendedColorType::Rgb16)
            .unwrap();
        out
    }

    #[test]
    fn loaded_maps_apply_strength_and_renormalise() {
        // (0.6, ~0, 0.8) in 16 bit: (x + 1) / 2 * 65535 = 52428 exactly.
        let png = rgb16_png(&[[52428, 32768, 58982], [32768, 32768, 0]], 2, 1);
        let one = from_png_bytes(&png, 1.0).unwrap();
        let n = one.normal(0, 0);
        assert!((n - DVec3::new(0.6, 0.0, 0.8)).length() < 1e-4, "{n}");
        let two = from_png_bytes(&png, 2.0).unwrap();
        let n = two.normal(0, 0);
        // normalize(1.2, 0, 0.8) = (0.83205, 0, 0.55470).
        assert!(
            (n - DVec3::new(1.2, 0.0, 0.8).normalize()).length() < 1e-4,
            "{n}"
        );
        // Strength 0 flattens to exactly (0, 0, 1) even for a texel that
        // points sideways; z = -1 in the file still reconstructs upwards.
        let zero = from_png_bytes(&png, 0.0).unwrap();
        assert_eq!(zero.texels(), &[[0, 0], [0, 0]]);
    }

    #[test]
    fn loaded_maps_refuse_greyscale_and_bad_strength() {
        let mut grey = Vec::new();
        PngEncoder::new(&mut grey)
            .write_image(&[1, 2], 2, 1, ExtendedColorType::L8)
            .unwrap();
        let err = from_png_bytes(&grey, 1.0).unwrap_err().to_string();
        assert!(
            err.contains("normals.png") && err.contains("RGB or RGBA"),
            "{err}"
        );
        let err = NormalMap::load("missing.png", f64::NAN)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("normal_strength` = NaN: allowed a number in 0..=16"),
            "{err}"
        );
        let err = NormalMap::load("/nonexistent/n.png", 1.0).unwrap_err();
        assert!(matches!(err, MapError::NotFound { .. }), "{err}");
    }

    #[test]
    fn bad_relief_parameters_are_refused() {
        let map = HeightMap::from_fn(2, 2, BitDepth::Eight, |_, _| 0.0).unwrap();
        let err = NormalMap::from_height(&map, &params(-1.0, 1.0, 1.0, AddressMode::Repeat));
        assert!(err.unwrap_err().to_string().contains("height_scale` = -1"));
        let err = NormalMap::from_height(&map, &params(1.0, 0.0, 1.0, AddressMode::Repeat));
        assert!(err.unwrap_err().to_string().contains("world_per_uv"));
    }

    #[test]
    fn channels_reconstruct_bilinearly() {
        let ramp = HeightMap::from_fn(16, 2, BitDepth::Sixteen, |i, _| (f64::from(i) + 0.5) / 16.0)
            .unwrap();
        let n = NormalMap::from_height(&ramp, &params(1.0, 1.0, 1.0, AddressMode::Clamp)).unwrap();
        // Between two interior texels x is constant: -1 / sqrt(2).
        let x = sample_bilinear(&n.channel(0), DVec2::new(0.5, 0.5), AddressMode::Clamp);
        assert!((x + 0.5f64.sqrt()).abs() < 1e-4, "{x}");
        let y = sample_bilinear(&n.channel(1), DVec2::new(0.5, 0.5), AddressMode::Clamp);
        assert_eq!(y, 0.0);
    }
}
