//! Height maps: exact 8- or 16-bit UNORM texels, PNG load and save.
//!
//! The integers from the file are kept as they are (not converted to floats
//! on load), so the CPU ground truth reads exactly the value a `R8_UNORM` or
//! `R16_UNORM` texture upload of the same data gives the shader.
//!
//! Orientation: a map's row `j` holds `v = (j + 0.5) / height`, so texel
//! rows run the way v does. A PNG (like every image) is stored top row
//! first; loading reverses the rows, so the image's top row lands at `v`
//! near 1, the far edge of a plane seen from above at azimuth 0: the map
//! reads as in an image viewer. Saving reverses them back.
//!
//! Accepted files: PNG, greyscale 8 or 16 bits (1-, 2- and 4-bit greyscale
//! and palette images arrive expanded to 8 bits by the decoder), and JPEG
//! (8-bit grey or RGB: glTF 2.0's core allows both formats for textures). Grey+alpha
//! drops the alpha. RGB and RGBA are converted to one height with Rec.709
//! luma `Y = 0.2126 R + 0.7152 G + 0.0722 B` applied to the *encoded* values
//! (no sRGB decoding, because a height map stores heights, not light) and
//! rounded to the file's bit depth; alpha is dropped. Anything else is
//! refused with [`MapError::UnsupportedFormat`].

use std::io::Cursor;
use std::path::{Path, PathBuf};

use image::codecs::png::PngEncoder;
use image::{ColorType, ExtendedColorType, ImageDecoder, ImageEncoder, ImageFormat, ImageReader};
use thiserror::Error;

/// Largest accepted side of a loaded map, in texels
/// ([`crate::limits::MAX_IMAGE_SIDE`]).
pub const MAX_SIDE: u32 = crate::limits::MAX_IMAGE_SIDE;

/// What the loaders accept, quoted by every format error.
const ALLOWED_FORMATS: &str =
    "8- or 16-bit PNG, grey, grey+alpha, RGB or RGBA, or an 8-bit JPEG, grey or RGB";

/// Everything that can go wrong while reading, writing or building a map.
///
/// The file variants name the file and what would have been accepted, so a
/// scene author can fix the input without reading the source.
#[derive(Debug, Error)]
pub enum MapError {
    /// The path does not exist.
    #[error("{}: file not found (expected an {ALLOWED_FORMATS})", .path.display())]
    NotFound {
        /// The path as given.
        path: PathBuf,
    },
    /// The path exists but reading it failed (permissions, a directory...).
    #[error("{}: cannot read ({source}); expected an {ALLOWED_FORMATS}", .path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// Not a regular file (a FIFO, a device, a folder) or over the size
    /// limit ([`crate::io::max_input_bytes`]); refused before reading.
    #[error("{}: {reason}; expected an {ALLOWED_FORMATS}", .path.display())]
    Refused {
        /// The file.
        path: PathBuf,
        /// What it is or how large, and the limit.
        reason: String,
    },
    /// Not an image, neither a PNG nor a JPEG, or one that is truncated or
    /// corrupt.
    #[error("{}: not a readable PNG or JPEG ({reason}); expected an {ALLOWED_FORMATS}", .path.display())]
    Undecodable {
        /// The file.
        path: PathBuf,
        /// The decoder's message, or the format found instead.
        reason: String,
    },
    /// A PNG whose pixel format the loader does not take.
    #[error("{}: unsupported pixel format {found}; allowed: {allowed}", .path.display())]
    UnsupportedFormat {
        /// The file.
        path: PathBuf,
        /// The decoder's colour type, e.g. `"Rgb32F"`.
        found: String,
        /// The accepted formats.
        allowed: &'static str,
    },
    /// A side of zero texels.
    #[error("{}: image is {width}x{height}; both sides must be at least 1 texel", .path.display())]
    ZeroSize {
        /// The file.
        path: PathBuf,
        /// Width in texels.
        width: u32,
        /// Height in texels.
        height: u32,
    },
    /// A side larger than [`MAX_SIDE`].
    #[error("{}: image is {width}x{height}; at most {MAX_SIDE} texels per side are allowed", .path.display())]
    TooLarge {
        /// The file.
        path: PathBuf,
        /// Width in texels.
        width: u32,
        /// Height in texels.
        height: u32,
    },
    /// Writing a map to disk failed.
    #[error("{}: cannot write ({source})", .path.display())]
    Write {
        /// The file being written.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The PNG encoder refused the data.
    #[error("PNG encoding failed: {reason}")]
    Encode {
        /// The encoder's message.
        reason: String,
    },
    /// A numeric parameter (size, generator setting, strength) out of range.
    #[error("`{key}` = {value}: allowed {allowed}")]
    InvalidParameter {
        /// The parameter's name.
        key: String,
        /// The rejected value, as written.
        value: String,
        /// What would have been accepted.
        allowed: String,
    },
}

impl MapError {
    /// Shorthand for [`MapError::InvalidParameter`].
    pub(crate) fn invalid(key: &str, value: impl std::fmt::Display, allowed: &str) -> Self {
        MapError::InvalidParameter {
            key: key.to_string(),
            value: value.to_string(),
            allowed: allowed.to_string(),
        }
    }
}

/// Bits per texel of the UNORM storage.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum BitDepth {
    /// Values 0..=255, read as `v / 255`.
    Eight,
    /// Values 0..=65535, read as `v / 65535`.
    Sixteen,
}

impl BitDepth {
    /// The integer that stands for 1.0.
    pub fn max_value(self) -> u16 {
        match self {
            BitDepth::Eight => u8::MAX as u16,
            BitDepth::Sixteen => u16::MAX,
        }
    }

    /// Rounds `x` in [0, 1] to the nearest UNORM integer. Values outside are
    /// clamped and NaN becomes 0, so a buggy generator cannot wrap around.
    pub fn quantize(self, x: f64) -> u16 {
        let max = f64::from(self.max_value());
        (x.clamp(0.0, 1.0) * max).round() as u16
    }
}

/// A decoded PNG with every channel widened to u16 but not rescaled; shared
/// by the height and normal map loaders so both refuse the same bad files in
/// the same words.
pub(crate) struct DecodedPng {
    pub width: u32,
    pub height: u32,
    pub channels: usize,
    pub bits: BitDepth,
    /// Row-major, `channels` samples per texel, the image's bottom row
    /// first (row `j` at `v = (j + 0.5) / height`; see the module doc).
    pub samples: Vec<u16>,
}

/// `data` (row-major, `row_len` values a row) with its rows in reverse order.
pub(crate) fn reverse_rows<T: Copy>(data: &[T], row_len: usize) -> Vec<T> {
    if row_len == 0 {
        return data.to_vec();
    }
    data.chunks_exact(row_len)
        .rev()
        .flatten()
        .copied()
        .collect()
}

/// Reads and decodes `path`; see [`decode_png`].
pub(crate) fn read_png(path: &Path) -> Result<DecodedPng, MapError> {
    let bytes = read_file(path)?;
    decode_png(&bytes, path)
}

fn read_file(path: &Path) -> Result<Vec<u8>, MapError> {
    use crate::io::InputFault;
    crate::io::read_binary_input(path).map_err(|e| match e.fault {
        InputFault::NotFound => MapError::NotFound { path: e.path },
        InputFault::Io(source) => MapError::Io {
            path: e.path,
            source,
        },
        fault => MapError::Refused {
            path: e.path,
            reason: fault.to_string(),
        },
    })
}

/// What a PNG's header says, checked as the map loaders check it, before
/// any pixel is decoded.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PngShape {
    /// Width in texels (1..=[`MAX_SIDE`]).
    pub width: u32,
    /// Height in texels (1..=[`MAX_SIDE`]).
    pub height: u32,
    /// Samples per texel: 1 grey, 2 grey+alpha, 3 RGB, 4 RGBA.
    pub channels: usize,
    /// Bits per sample (sub-8-bit greyscale and palettes count as 8).
    pub bits: BitDepth,
}

/// Reads `path`'s PNG header with every check [`HeightMap::load`] makes before
/// decoding (signature, size, colour type), in the same words.
pub fn probe_png(path: &Path) -> Result<PngShape, MapError> {
    let bytes = read_file(path)?;
    png_header(&bytes, path).map(|(_, shape)| shape)
}

fn png_header<'a>(
    bytes: &'a [u8],
    path: &Path,
) -> Result<(impl image::ImageDecoder + 'a, PngShape), MapError> {
    let undecodable = |reason: String| MapError::Undecodable {
        path: path.to_path_buf(),
        reason,
    };
    let mut reader = ImageReader::new(Cursor::new(bytes))
        .with_guessed_format()
        .map_err(|e| undecodable(e.to_string()))?;
    match reader.format() {
        Some(ImageFormat::Png | ImageFormat::Jpeg) => {}
        Some(other) => return Err(undecodable(format!("{other:?} data, not PNG or JPEG"))),
        None => return Err(undecodable("unrecognised file signature".to_string())),
    }
    // Our own size check below is the one that matters; the decoder's
    // allocation limit only has to admit the largest map we accept.
    let mut limits = image::Limits::default();
    limits.max_alloc = Some(u64::from(MAX_SIDE) * u64::from(MAX_SIDE) * 8 + (1 << 20));
    reader.limits(limits);
    let decoder = reader
        .into_decoder()
        .map_err(|e| undecodable(e.to_string()))?;
    let (width, height) = decoder.dimensions();
    if width == 0 || height == 0 {
        return Err(MapError::ZeroSize {
            path: path.to_path_buf(),
            width,
            height,
        });
    }
    if width > MAX_SIDE || height > MAX_SIDE {
        return Err(MapError::TooLarge {
            path: path.to_path_buf(),
            width,
            height,
        });
    }
    let (channels, bits) = match decoder.color_type() {
        ColorType::L8 => (1, BitDepth::Eight),
        ColorType::La8 => (2, BitDepth::Eight),
        ColorType::Rgb8 => (3, BitDepth::Eight),
        ColorType::Rgba8 => (4, BitDepth::Eight),
        ColorType::L16 => (1, BitDepth::Sixteen),
        ColorType::La16 => (2, BitDepth::Sixteen),
        ColorType::Rgb16 => (3, BitDepth::Sixteen),
        ColorType::Rgba16 => (4, BitDepth::Sixteen),
        other => {
            return Err(MapError::UnsupportedFormat {
                path: path.to_path_buf(),
                found: format!("{other:?}"),
                allowed: ALLOWED_FORMATS,
            });
        }
    };
    Ok((
        decoder,
        PngShape {
            width,
            height,
            channels,
            bits,
        },
    ))
}

/// Decodes PNG `bytes`; `path` only names the source in errors.
///
/// The header is parsed first and the size checked before any pixel buffer
/// is allocated, so a hostile header cannot make us reserve gigabytes.
pub(crate) fn decode_png(bytes: &[u8], path: &Path) -> Result<DecodedPng, MapError> {
    let undecodable = |reason: String| MapError::Undecodable {
        path: path.to_path_buf(),
        reason,
    };
    let (decoder, shape) = png_header(bytes, path)?;
    let PngShape {
        width,
        height,
        channels,
        bits,
    } = shape;
    let bytes_per_sample = if bits == BitDepth::Eight { 1 } else { 2 };
    let len = width as usize * height as usize * channels * bytes_per_sample;
    let mut buf = vec![0u8; len];
    decoder
        .read_image(&mut buf)
        .map_err(|e| undecodable(e.to_string()))?;
    let samples: Vec<u16> = match bits {
        BitDepth::Eight => buf.iter().map(|&b| u16::from(b)).collect(),
        // The image crate hands 16-bit samples over in native byte order.
        BitDepth::Sixteen => buf
            .chunks_exact(2)
            .map(|c| u16::from_ne_bytes([c[0], c[1]]))
            .collect(),
    };
    // Top row first in the file; row j at v = (j + 0.5) / height here.
    let samples = reverse_rows(&samples, width as usize * channels);
    Ok(DecodedPng {
        width,
        height,
        channels,
        bits,
        samples,
    })
}

/// Checks a requested map size against [`MAX_SIDE`].
fn check_size(width: u32, height: u32) -> Result<(), MapError> {
    if width == 0 || height == 0 || width > MAX_SIDE || height > MAX_SIDE {
        return Err(MapError::invalid(
            "size",
            format!("{width}x{height}"),
            &format!("1..={MAX_SIDE} texels per side"),
        ));
    }
    Ok(())
}

/// A height field of UNORM texels, row-major, row `j` at
/// `v = (j + 0.5) / height` (a PNG's top row is the last row: see the
/// module doc).
///
/// Invariants (kept by every constructor): `texels().len() == width * height`,
/// both sides in 1..=[`MAX_SIDE`], every texel `<= bits.max_value()`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct HeightMap {
    width: u32,
    height: u32,
    bits: BitDepth,
    data: Vec<u16>,
}

impl HeightMap {
    /// Builds a map from `f(i, j)` in [0, 1] evaluated once per texel and
    /// rounded to `bits` (see [`BitDepth::quantize`]). Callers that mean the
    /// texel centre pass `(i + 0.5) / width` to their own function.
    pub fn from_fn(
        width: u32,
        height: u32,
        bits: BitDepth,
        mut f: impl FnMut(u32, u32) -> f64,
    ) -> Result<Self, MapError> {
        check_size(width, height)?;
        let mut data = Vec::with_capacity(width as usize * height as usize);
        for j in 0..height {
            for i in 0..width {
                data.push(bits.quantize(f(i, j)));
            }
        }
        Ok(HeightMap {
            width,
            height,
            bits,
            data,
        })
    }

    /// A map from UNORM texels in image order (row-major, the top row
    /// first, as a PNG stores them; it lands at the far edge, v near 1):
    /// `width * height` values, each at most `bits`' maximum (255 or 65535).
    pub fn from_texels(
        width: u32,
        height: u32,
        bits: BitDepth,
        texels: Vec<u16>,
    ) -> Result<Self, MapError> {
        check_size(width, height)?;
        let expected = width as usize * height as usize;
        if texels.len() != expected {
            return Err(MapError::invalid(
                "texels",
                format!("{} values", texels.len()),
                &format!("{width} x {height} = {expected} values"),
            ));
        }
        if let Some(v) = texels.iter().find(|v| **v > bits.max_value()) {
            return Err(MapError::invalid(
                "texels",
                v,
                &format!("0..={} for {bits:?} maps", bits.max_value()),
            ));
        }
        Ok(HeightMap {
            width,
            height,
            bits,
            data: reverse_rows(&texels, width as usize),
        })
    }

    /// For generators whose sizes were validated already: no second check.
    pub(crate) fn from_parts(width: u32, height: u32, bits: BitDepth, data: Vec<u16>) -> Self {
        debug_assert_eq!(data.len(), width as usize * height as usize);
        HeightMap {
            width,
            height,
            bits,
            data,
        }
    }

    /// Loads an 8- or 16-bit PNG; see the module doc for how colour input is
    /// reduced to one height.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, MapError> {
        let png = read_png(path.as_ref())?;
        Ok(Self::from_decoded(png))
    }

    /// Decodes PNG `bytes` exactly as [`HeightMap::load`] decodes a file;
    /// `name` stands for the file in errors.
    pub fn from_png_bytes(bytes: &[u8], name: impl AsRef<Path>) -> Result<Self, MapError> {
        decode_png(bytes, name.as_ref()).map(Self::from_decoded)
    }

    fn from_decoded(png: DecodedPng) -> Self {
        let DecodedPng {
            width,
            height,
            channels,
            bits,
            samples,
        } = png;
        let data = match channels {
            1 => samples,
            2 => samples.chunks_exact(2).map(|t| t[0]).collect(),
            _ => samples
                .chunks_exact(channels)
                .map(|t| {
                    let y = 0.2126 * f64::from(t[0])
                        + 0.7152 * f64::from(t[1])
                        + 0.0722 * f64::from(t[2]);
                    // The weights sum to 1, so y never exceeds the maximum.
                    y.round() as u16
                })
                .collect(),
        };
        HeightMap {
            width,
            height,
            bits,
            data,
        }
    }

    /// Width in texels (number of columns).
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height in texels (number of rows).
    pub fn height(&self) -> u32 {
        self.height
    }

    /// Storage depth; also the depth written by [`HeightMap::save`].
    pub fn bits(&self) -> BitDepth {
        self.bits
    }

    /// The UNORM integers, row-major: texel `(i, j)` is at `j * width + i`.
    pub fn texels(&self) -> &[u16] {
        &self.data
    }

    /// The stored integer of column `i`, row `j`.
    ///
    /// # Panics
    /// If `i >= width` or `j >= height`; apply an
    /// [`AddressMode`](super::AddressMode) first.
    pub fn raw(&self, i: u32, j: u32) -> u16 {
        assert!(i < self.width && j < self.height, "texel out of range");
        self.data[j as usize * self.width as usize + i as usize]
    }

    /// The height of texel `(i, j)` in [0, 1]: `v / 255` or `v / 65535`.
    ///
    /// # Panics
    /// As [`HeightMap::raw`].
    pub fn value(&self, i: u32, j: u32) -> f64 {
        f64::from(self.raw(i, j)) / f64::from(self.bits.max_value())
    }

    /// The smallest and largest stored integer.
    pub fn value_range(&self) -> (u16, u16) {
        self.data
            .iter()
            .fold((u16::MAX, 0), |(lo, hi), &t| (lo.min(t), hi.max(t)))
    }

    /// The map with stored value `lo` as h = 0 and `hi` as h = 1: each
    /// texel becomes `(t - lo) / (hi - lo)`, clamped to [0, 1], rounded to
    /// 16 bits (a stretched 8-bit map keeps its steps apart). `lo < hi`.
    pub fn remapped(&self, lo: u16, hi: u16) -> HeightMap {
        debug_assert!(lo < hi);
        let span = f64::from(hi) - f64::from(lo);
        let data = self
            .data
            .iter()
            .map(|&t| BitDepth::Sixteen.quantize((f64::from(t) - f64::from(lo)) / span))
            .collect();
        HeightMap::from_parts(self.width, self.height, BitDepth::Sixteen, data)
    }

    /// Encodes as a greyscale PNG of the map's own depth (L8 or L16).
    pub fn to_png_bytes(&self) -> Result<Vec<u8>, MapError> {
        // Image order: the top row (v near 1) first.
        let rows = reverse_rows(&self.data, self.width as usize);
        let (bytes, colour) = match self.bits {
            BitDepth::Eight => (
                rows.iter().map(|&v| v as u8).collect::<Vec<u8>>(),
                ExtendedColorType::L8,
            ),
            // PngEncoder takes native byte order and swaps to big endian.
            BitDepth::Sixteen => (
                rows.iter().flat_map(|v| v.to_ne_bytes()).collect(),
                ExtendedColorType::L16,
            ),
        };
        let mut out = Vec::new();
        PngEncoder::new(&mut out)
            .write_image(&bytes, self.width, self.height, colour)
            .map_err(|e| MapError::Encode {
                reason: e.to_string(),
            })?;
        Ok(out)
    }

    /// Writes [`HeightMap::to_png_bytes`] to `path`.
    pub fn save(&self, path: impl AsRef<Path>) -> Result<(), MapError> {
        let path = path.as_ref();
        let bytes = self.to_png_bytes()?;
        std::fs::write(path, bytes).map_err(|source| MapError::Write {
            path: path.to_path_buf(),
            source,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn encode(bytes: &[u8], w: u32, h: u32, colour: ExtendedColorType) -> Vec<u8> {
        let mut out = Vec::new();
        PngEncoder::new(&mut out)
            .write_image(bytes, w, h, colour)
            .expect("test PNG encodes");
        out
    }

    fn decode_map(bytes: &[u8]) -> Result<HeightMap, MapError> {
        decode_png(bytes, Path::new("test.png")).map(HeightMap::from_decoded)
    }

    #[test]
    fn sixteen_bit_round_trip_keeps_every_integer() {
        // 5x3: non-power-of-two on both sides, values spread over the range.
        let map = HeightMap::from_fn(5, 3, BitDepth::Sixteen, |i, j| {
            f64::from(i * 13107 + j * 7) / 65535.0
        })
        .unwrap();
        let back = decode_map(&map.to_png_bytes().unwrap()).unwrap();
        assert_eq!(back, map);
        assert_eq!(back.raw(4, 2), 4 * 13107 + 14);
        assert_eq!(back.value(4, 0), 52428.0 / 65535.0);
    }

    #[test]
    fn eight_bit_round_trip_through_a_file() {
        let map =
            HeightMap::from_fn(7, 2, BitDepth::Eight, |i, j| f64::from(i + 7 * j) / 13.0).unwrap();
        let path = std::env::temp_dir().join(format!("asperity-h8-{}.png", std::process::id()));
        map.save(&path).unwrap();
        let back = HeightMap::load(&path);
        std::fs::remove_file(&path).unwrap();
        let back = back.unwrap();
        assert_eq!(back.bits(), BitDepth::Eight);
        assert_eq!(back, map);
        // 13/13 * 255 on the last texel.
        assert_eq!(back.raw(6, 1), 255);
        assert_eq!(back.value(6, 1), 1.0);
    }

    #[test]
    fn rgb_uses_rec709_luma_of_encoded_values_and_drops_alpha() {
        let rgba = [255u8, 0, 0, 7, 0, 255, 0, 9, 0, 0, 255, 11, 10, 20, 30, 0];
        let map = decode_map(&encode(&rgba, 4, 1, ExtendedColorType::Rgba8)).unwrap();
        // round(0.2126*255) = 54, round(0.7152*255) = 182, round(0.0722*255) = 18,
        // round(2.126 + 14.304 + 2.166) = round(18.596) = 19.
        assert_eq!(map.texels(), &[54, 182, 18, 19]);
        let la = [200u8, 1, 100, 255];
        let map = decode_map(&encode(&la, 2, 1, ExtendedColorType::La8)).unwrap();
        assert_eq!(map.texels(), &[200, 100]);
        let rgb16: Vec<u8> = [65535u16, 65535, 65535]
            .iter()
            .flat_map(|v| v.to_ne_bytes())
            .collect();
        let map = decode_map(&encode(&rgb16, 1, 1, ExtendedColorType::Rgb16)).unwrap();
        assert_eq!((map.bits(), map.raw(0, 0)), (BitDepth::Sixteen, 65535));
    }

    #[test]
    fn missing_file_names_the_path() {
        let err = HeightMap::load("/nonexistent/dir/bumps.png").unwrap_err();
        assert!(matches!(err, MapError::NotFound { .. }));
        let msg = err.to_string();
        assert!(msg.contains("/nonexistent/dir/bumps.png"), "{msg}");
        assert!(msg.contains("16-bit PNG"), "{msg}");
    }

    #[test]
    fn oversized_header_is_refused_before_decoding() {
        // A valid 1x1 PNG whose IHDR claims 20000x3: the size check must fire
        // from the header alone (the pixel data could never fill it).
        let mut png = encode(&[0], 1, 1, ExtendedColorType::L8);
        // IHDR data starts at byte 16: width (4 bytes BE), height (4 bytes BE).
        png[16..20].copy_from_slice(&20000u32.to_be_bytes());
        png[20..24].copy_from_slice(&3u32.to_be_bytes());
        let crc = png_crc(&png[12..29]);
        png[29..33].copy_from_slice(&crc.to_be_bytes());
        let err = decode_map(&png).unwrap_err();
        assert!(
            matches!(
                err,
                MapError::TooLarge {
                    width: 20000,
                    height: 3,
                    ..
                }
            ),
            "{err}"
        );
        assert!(err.to_string().contains("at most 16384"), "{err}");
    }

    /// CRC-32 as used by PNG chunks (needed to forge a valid header).
    fn png_crc(bytes: &[u8]) -> u32 {
        let mut crc = 0xFFFF_FFFFu32;
        for &b in bytes {
            crc ^= u32::from(b);
            for _ in 0..8 {
                crc = if crc & 1 != 0 {
                    0xEDB8_8320 ^ (crc >> 1)
                } else {
                    crc >> 1
                };
            }
        }
        !crc
    }

    #[test]
    fn truncated_and_random_bytes_give_errors_not_panics() {
        let map =
            HeightMap::from_fn(9, 7, BitDepth::Sixteen, |i, j| f64::from(i * j) / 63.0).unwrap();
        let png = map.to_png_bytes().unwrap();
        // Cutting anywhere before the end of the pixel data must fail; a
        // file missing only its IEND trailer may still decode, correctly.
        let iend = png.len() - 12;
        assert_eq!(&png[iend + 4..iend + 8], b"IEND");
        let mut failures = 0;
        for len in 0..png.len() {
            match decode_map(&png[..len]) {
                Err(MapError::Undecodable { .. }) => failures += 1,
                Ok(back) if len >= iend => assert_eq!(back, map),
                other => panic!("truncated to {len} bytes: {other:?}"),
            }
        }
        assert!(failures >= iend, "{failures} of {} cuts failed", png.len());
        // Deterministic pseudo-random junk, with and without a PNG signature.
        let mut state = 0x1234_5678_9abc_def0u64;
        for round in 0..200 {
            let mut junk: Vec<u8> = (0..(round * 7 % 300))
                .map(|_| {
                    state = state
                        .wrapping_mul(6364136223846793005)
                        .wrapping_add(1442695040888963407);
                    (state >> 56) as u8
                })
                .collect();
            if round % 2 == 0 {
                let mut with_sig = png[..33.min(png.len())].to_vec();
                with_sig.append(&mut junk);
                junk = with_sig;
            }
            assert!(decode_map(&junk).is_err(), "round {round} decoded");
        }
        let err = decode_map(b"GIF89a not really").unwrap_err();
        assert!(err.to_string().contains("test.png"), "{err}");
    }

    #[test]
    fn from_fn_refuses_zero_and_oversized_sizes() {
        for (w, h) in [(0, 4), (4, 0), (16385, 1)] {
            let err = HeightMap::from_fn(w, h, BitDepth::Eight, |_, _| 0.0).unwrap_err();
            assert!(err.to_string().contains("1..=16384"), "{err}");
        }
    }

    #[test]
    fn quantize_clamps_and_maps_nan_to_zero() {
        let q = |x| BitDepth::Sixteen.quantize(x);
        assert_eq!([q(-1.0), q(2.0), q(f64::NAN), q(0.5)], [0, 65535, 0, 32768]);
        assert_eq!(BitDepth::Eight.quantize(0.5), 128);
    }
}
