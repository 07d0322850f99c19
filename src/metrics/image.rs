//! Image error between a reference and a test image, both sRGB8 RGBA of equal
//! size, optionally restricted to a mask.
//!
//! - **FLIP** (NVIDIA LDR-FLIP through `nv-flip`) at [`PIXELS_PER_DEGREE`] =
//!   67, the crate's default viewing setup (about a 0.7 m wide 3840-pixel
//!   monitor seen from 0.7 m). Mean, p95 and p99 are computed exactly from the
//!   per-pixel map over the masked pixels (`FlipPool` is a histogram and takes
//!   no mask). Percentiles are nearest-rank: the smallest value with at least
//!   p of the pixels at or below it. FLIP itself filters over a neighbourhood,
//!   so a pixel near the mask edge still sees its unmasked neighbours.
//! - **PSNR** over the RGB channels of the masked pixels, peak 255, in dB;
//!   identical pixels give `f64::INFINITY`, serialised as JSON `null` (and
//!   `null` reads back as infinity).
//! - **SSIM**: `image-compare`'s `MSSIMSimple` on each of R, G, B (8×8
//!   non-overlapping windows, area-weighted mean), the minimum of the three.
//!   It always covers the whole image: the crate takes no mask. Its window
//!   statistics are sums rather than means, so the value ranks images but is
//!   not comparable with other SSIM implementations.
//! - **max_abs_lsb** and **pixels_over_1lsb** over the RGB channels of the
//!   masked pixels.
//!
//! Alpha is ignored everywhere: techniques write opaque colour and FLIP has
//! no alpha.

use ::image::{RgbImage, RgbaImage};
use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// nv-flip's default viewing condition, used for every FLIP figure here.
pub const PIXELS_PER_DEGREE: f32 = nv_flip::DEFAULT_PIXELS_PER_DEGREE;

/// Why two images could not be compared.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum MetricsError {
    /// The two images differ in size.
    #[error("image sizes differ: reference {reference:?}, test {test:?}")]
    SizeMismatch {
        /// Reference size, (width, height) in pixels.
        reference: (u32, u32),
        /// Test size, (width, height) in pixels.
        test: (u32, u32),
    },
    /// The images have no pixels.
    #[error("images are empty (0 pixels)")]
    Empty,
    /// The mask's length is not the images' pixel count.
    #[error("mask has {mask} entries, the images have {pixels} pixels")]
    MaskSize {
        /// Entries in the mask.
        mask: usize,
        /// Pixels in each image (`width * height`).
        pixels: usize,
    },
    /// The mask marks no pixel `true`.
    #[error("mask selects no pixel")]
    EmptyMask,
    /// `image-compare` refused the SSIM computation (its message).
    #[error("SSIM failed: {0}")]
    Ssim(String),
}

/// Statistics of the per-pixel FLIP map (each value in [0, 1]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FlipStats {
    /// Mean FLIP over the masked pixels.
    pub mean: f64,
    /// 95th percentile (nearest rank) over the masked pixels.
    pub p95: f64,
    /// 99th percentile (nearest rank) over the masked pixels.
    pub p99: f64,
}

/// Image-error figures of a test image against a reference (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ImageMetrics {
    /// FLIP statistics over the masked pixels.
    pub flip: FlipStats,
    /// dB; `f64::INFINITY` when the masked pixels are identical (JSON `null`).
    #[serde(serialize_with = "psnr_out", deserialize_with = "psnr_in")]
    pub psnr: f64,
    /// Whole image, mask not applied (see the module docs).
    pub ssim: f64,
    /// Largest |reference − test| of any RGB channel, in 8-bit steps.
    pub max_abs_lsb: u8,
    /// Pixels with some RGB channel differing by more than 1 step.
    pub pixels_over_1lsb: u64,
}

/// The figures plus the FLIP map drawn with the magma colour map, for the
/// `difference` PNG written beside a failing `actual` image.
#[derive(Clone, Debug)]
pub struct ImageComparison {
    /// The scalar figures.
    pub metrics: ImageMetrics,
    /// The per-pixel FLIP map in the magma colour map, same size as the inputs.
    pub flip_map: RgbaImage,
    /// Per-pixel FLIP values, row-major (for binned statistics).
    pub flip_values: Vec<f32>,
}

fn psnr_out<S: Serializer>(psnr: &f64, s: S) -> Result<S::Ok, S::Error> {
    if psnr.is_finite() {
        s.serialize_some(psnr)
    } else {
        s.serialize_none()
    }
}

fn psnr_in<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::INFINITY))
}

/// Compares `test` against `reference`; `mask` (row-major, one entry per
/// pixel) restricts every figure but SSIM to the pixels marked `true`.
pub fn compare(
    reference: &RgbaImage,
    test: &RgbaImage,
    mask: Option<&[bool]>,
) -> Result<ImageComparison, MetricsError> {
    if reference.dimensions() != test.dimensions() {
        return Err(MetricsError::SizeMismatch {
            reference: reference.dimensions(),
            test: test.dimensions(),
        });
    }
    let (width, height) = reference.dimensions();
    let pixels = width as usize * height as usize;
    if pixels == 0 {
        return Err(MetricsError::Empty);
    }
    if let Some(m) = mask {
        if m.len() != pixels {
            return Err(MetricsError::MaskSize {
                mask: m.len(),
                pixels,
            });
        }
        if !m.contains(&true) {
            return Err(MetricsError::EmptyMask);
        }
    }
    let counts = |i: usize| mask.is_none_or(|m| m[i]);

    let ref_rgb = to_rgb(reference);
    let test_rgb = to_rgb(test);
    let flip_values = flip_map(&ref_rgb, &test_rgb);
    let mut selected: Vec<f32> = flip_values
        .values
        .iter()
        .enumerate()
        .filter(|(i, _)| counts(*i))
        .map(|(_, v)| *v)
        .collect();
    let mean = selected.iter().map(|v| *v as f64).sum::<f64>() / selected.len() as f64;
    selected.sort_by(f32::total_cmp);
    let flip = FlipStats {
        mean,
        p95: percentile(&selected, 0.95),
        p99: percentile(&selected, 0.99),
    };

    let mut squared = 0u64;
    let mut samples = 0u64;
    let mut max_abs_lsb = 0u8;
    let mut pixels_over_1lsb = 0u64;
    for (i, (a, b)) in reference.pixels().zip(test.pixels()).enumerate() {
        if !counts(i) {
            continue;
        }
        let mut pixel_max = 0u8;
        for c in 0..3 {
            let d = a.0[c].abs_diff(b.0[c]);
            squared += d as u64 * d as u64;
            pixel_max = pixel_max.max(d);
        }
        samples += 3;
        max_abs_lsb = max_abs_lsb.max(pixel_max);
        pixels_over_1lsb += (pixel_max > 1) as u64;
    }
    let psnr = if squared == 0 {
        f64::INFINITY
    } else {
        let mse = squared as f64 / samples as f64;
        10.0 * (255.0 * 255.0 / mse).log10()
    };

    let ssim = image_compare::rgb_similarity_structure(
        &image_compare::Algorithm::MSSIMSimple,
        &ref_rgb,
        &test_rgb,
    )
    .map_err(|e| MetricsError::Ssim(e.to_string()))?
    .score;

    Ok(ImageComparison {
        metrics: ImageMetrics {
            flip,
            psnr,
            ssim,
            max_abs_lsb,
            pixels_over_1lsb,
        },
        flip_map: flip_values.visual,
        flip_values: flip_values.values,
    })
}

struct FlipMap {
    values: Vec<f32>,
    visual: RgbaImage,
}

fn to_rgb(image: &RgbaImage) -> RgbImage {
    let (w, h) = image.dimensions();
    RgbImage::from_fn(w, h, |x, y| {
        let p = image.get_pixel(x, y).0;
        ::image::Rgb([p[0], p[1], p[2]])
    })
}

/// Runs LDR-FLIP (sizes already checked equal and non-zero, which is all
/// `nv_flip::flip` asserts).
fn flip_map(reference: &RgbImage, test: &RgbImage) -> FlipMap {
    let (w, h) = reference.dimensions();
    let r = nv_flip::FlipImageRgb8::with_data(w, h, reference.as_raw());
    let t = nv_flip::FlipImageRgb8::with_data(w, h, test.as_raw());
    let error = nv_flip::flip(r, t, PIXELS_PER_DEGREE);
    let magma = error.apply_color_lut(&nv_flip::magma_lut()).to_vec();
    let visual = RgbaImage::from_fn(w, h, |x, y| {
        let i = 3 * (y as usize * w as usize + x as usize);
        ::image::Rgba([magma[i], magma[i + 1], magma[i + 2], 255])
    });
    FlipMap {
        values: error.to_vec(),
        visual,
    }
}

/// Nearest-rank percentile of ascending `sorted` (non-empty).
fn percentile(sorted: &[f32], p: f64) -> f64 {
    let rank = (p * sorted.len() as f64).ceil() as usize;
    sorted[rank.clamp(1, sorted.len()) - 1] as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A smooth gradient with some structure, so SSIM windows have variance.
    fn scene(w: u32, h: u32) -> RgbaImage {
        RgbaImage::from_fn(w, h, |x, y| {
            let r = (x * 255 / (w - 1)) as u8;
            let g = (y * 255 / (h - 1)) as u8;
            let b = if (x / 4 + y / 4) % 2 == 0 { 60 } else { 180 };
            ::image::Rgba([r, g, b, 255])
        })
    }

    fn brighten(image: &RgbaImage, by: u8) -> RgbaImage {
        let mut out = image.clone();
        for p in out.pixels_mut() {
            for c in 0..3 {
                p.0[c] = p.0[c].saturating_add(by);
            }
        }
        out
    }

    #[test]
    fn identical_images_are_perfect() {
        let a = scene(32, 24);
        let c = compare(&a, &a, None).unwrap();
        let m = c.metrics;
        assert_eq!(m.flip.mean, 0.0);
        assert_eq!(m.flip.p99, 0.0);
        assert_eq!(m.psnr, f64::INFINITY);
        assert_eq!(m.ssim, 1.0);
        assert_eq!(m.max_abs_lsb, 0);
        assert_eq!(m.pixels_over_1lsb, 0);
        assert_eq!(c.flip_map.dimensions(), (32, 24));
    }

    #[test]
    fn one_lsb_shift_is_max_one_and_not_over_one() {
        let a = scene(32, 32);
        let b = brighten(&a, 1);
        let m = compare(&a, &b, None).unwrap().metrics;
        assert_eq!(m.max_abs_lsb, 1);
        assert_eq!(m.pixels_over_1lsb, 0);
        // Every channel but the saturated ones moved by 1: MSE just under 1.
        assert!(m.psnr > 48.13 && m.psnr < 48.3, "{}", m.psnr);
        // FLIP sees a uniform 1-step shift, but barely (measured 0.039).
        assert!(m.flip.mean > 0.0 && m.flip.mean < 0.05, "{}", m.flip.mean);
    }

    #[test]
    fn mask_ignores_differences_outside_it() {
        let (w, h) = (96u32, 32u32);
        let a = scene(w, h);
        let mut b = a.clone();
        // Wreck the right third; the mask keeps the left 16 columns, 48
        // columns from the damage, beyond the reach of FLIP's filters at 67
        // pixels per degree (measured: they reach 10 columns, to x = 54).
        for y in 0..h {
            for x in 64..w {
                b.put_pixel(x, y, ::image::Rgba([255, 0, 255, 255]));
            }
        }
        let mask: Vec<bool> = (0..w * h).map(|i| i % w < 16).collect();
        let masked = compare(&a, &b, Some(&mask)).unwrap().metrics;
        assert_eq!(masked.max_abs_lsb, 0);
        assert_eq!(masked.pixels_over_1lsb, 0);
        assert_eq!(masked.psnr, f64::INFINITY);
        assert_eq!(masked.flip.mean, 0.0);
        assert_eq!(masked.flip.p99, 0.0);
        let whole = compare(&a, &b, None).unwrap().metrics;
        assert_eq!(whole.max_abs_lsb, 255);
        assert_eq!(whole.pixels_over_1lsb, 32 * 32);
        assert!(whole.flip.p99 > 0.5, "{}", whole.flip.p99);
        // SSIM is whole-image by design: the mask does not change it.
        assert_eq!(masked.ssim, whole.ssim);
        assert!(whole.ssim < 0.9, "{}", whole.ssim);
    }

    #[test]
    fn flip_mean_grows_with_perturbation() {
        let a = scene(48, 48);
        let means: Vec<f64> = [4u8, 16, 64]
            .iter()
            .map(|by| {
                compare(&a, &brighten(&a, *by), None)
                    .unwrap()
                    .metrics
                    .flip
                    .mean
            })
            .collect();
        assert!(
            0.0 < means[0] && means[0] < means[1] && means[1] < means[2],
            "{means:?}"
        );
    }

    #[test]
    fn bad_inputs_are_errors_not_panics() {
        let a = scene(8, 8);
        let b = scene(8, 9);
        assert_eq!(
            compare(&a, &b, None).unwrap_err(),
            MetricsError::SizeMismatch {
                reference: (8, 8),
                test: (8, 9)
            }
        );
        assert_eq!(
            compare(&a, &a, Some(&[true; 10])).unwrap_err(),
            MetricsError::MaskSize {
                mask: 10,
                pixels: 64
            }
        );
        assert_eq!(
            compare(&a, &a, Some(&[false; 64])).unwrap_err(),
            MetricsError::EmptyMask
        );
        let empty = RgbaImage::new(0, 0);
        assert_eq!(
            compare(&empty, &empty, None).unwrap_err(),
            MetricsError::Empty
        );
    }

    #[test]
    fn percentiles_are_nearest_rank() {
        let sorted: Vec<f32> = (1..=100).map(|v| v as f32).collect();
        assert_eq!(percentile(&sorted, 0.95), 95.0);
        assert_eq!(percentile(&sorted, 0.99), 99.0);
        assert_eq!(percentile(&[7.0], 0.99), 7.0);
    }

    #[test]
    fn infinite_psnr_serialises_as_null_and_reads_back() {
        let a = scene(16, 16);
        let m = compare(&a, &a, None).unwrap().metrics;
        let json = serde_json::to_string(&m).unwrap();
        assert!(json.contains("\"psnr\":null"), "{json}");
        let back: ImageMetrics = serde_json::from_str(&json).unwrap();
        assert_eq!(back, m);
        let shifted = compare(&a, &brighten(&a, 1), None).unwrap().metrics;
        let back: ImageMetrics =
            serde_json::from_str(&serde_json::to_string(&shifted).unwrap()).unwrap();
        assert_eq!(back.psnr, shifted.psnr);
    }
}
