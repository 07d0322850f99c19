//! Measurement-mode reconstruction: bilinear over four integer fetches.
//!
//! The shader never lets the sampler filter in measurement mode: it fetches
//! the four texels around `uv` at mip 0 and weights them itself
//! (`glsl/common/height.glsl`), so the CPU can evaluate the very same surface:
//!
//! ```text
//! x  = u * W - 0.5          (texel centres at (i + 0.5) / W)
//! i0 = floor(x), tx = x - i0
//! h  = lerp(lerp(h[i0, j0], h[i0+1, j0], tx), lerp(h[i0, j0+1], h[i0+1, j0+1], tx), ty)
//! ```
//!
//! with the [`AddressMode`] applied to the integer indices `i0`, `i0 + 1`.
//! [`sample_bilinear`] is the f64 ground truth; [`sample_bilinear_f32`] and
//! [`gradient_bilinear_f32`] repeat the GLSL operation by operation (same
//! order, no fused multiply-add: the GLSL marks them `precise`), so a GPU test
//! can demand bit-equal results.
//!
//! Between texel centres the reconstruction is a bilinear patch, so its
//! derivatives are piecewise linear and jump across the lines through texel
//! centres; on such a line the functions here return the derivative of the
//! patch on the +u / +v side (the cell that `floor` selects).

use glam::{DVec2, Vec2};
use serde::{Deserialize, Serialize};

use super::height_map::HeightMap;

/// How integer texel indices outside `0..n` are brought back in.
///
/// The numeric ids match `ASP_ADDRESS_*` in `glsl/common/height.glsl`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AddressMode {
    /// Index modulo `n`: texel `n - 1` neighbours texel 0 (tiling).
    #[default]
    Repeat,
    /// Index clamped to `0..=n-1`: the edge texel extends forever.
    Clamp,
    /// Period `2n`, reflected: `.. 1 0 | 0 1 .. n-1 | n-1 n-2 ..`, as Vulkan's
    /// `MIRRORED_REPEAT` on texel coordinates.
    MirrorRepeat,
}

impl AddressMode {
    /// The id passed to the shader (`ASP_ADDRESS_REPEAT` = 0, `CLAMP` = 1,
    /// `MIRROR_REPEAT` = 2).
    pub fn shader_id(self) -> i32 {
        match self {
            AddressMode::Repeat => 0,
            AddressMode::Clamp => 1,
            AddressMode::MirrorRepeat => 2,
        }
    }

    /// Maps any integer texel index into `0..n` (`n >= 1`).
    pub fn resolve(self, i: i64, n: u32) -> u32 {
        let n = i64::from(n.max(1));
        let r = match self {
            AddressMode::Repeat => i.rem_euclid(n),
            AddressMode::Clamp => i.clamp(0, n - 1),
            AddressMode::MirrorRepeat => {
                let r = i.rem_euclid(2 * n);
                if r < n { r } else { 2 * n - 1 - r }
            }
        };
        // r is in 0..n and n fits in u32.
        r as u32
    }
}

/// Anything that can be reconstructed bilinearly: one scalar channel on a
/// `width x height` grid. Height maps implement it directly; a
/// multi-channel map exposes one channel at a time.
pub trait TexelSource {
    /// Columns (texels along u).
    fn width(&self) -> u32;
    /// Rows (texels along v).
    fn height(&self) -> u32;
    /// The decoded texel value at column `i < width`, row `j < height`, as the
    /// shader's `texelFetch` returns it (UNORM `v / max`, SNORM `v / max`...).
    fn fetch(&self, i: u32, j: u32) -> f64;
}

impl TexelSource for HeightMap {
    fn width(&self) -> u32 {
        HeightMap::width(self)
    }

    fn height(&self) -> u32 {
        HeightMap::height(self)
    }

    fn fetch(&self, i: u32, j: u32) -> f64 {
        self.value(i, j)
    }
}

/// The four texels and fractions of the cell containing `uv`, in f64.
struct Cell {
    h00: f64,
    h10: f64,
    h01: f64,
    h11: f64,
    t: DVec2,
}

fn cell<M: TexelSource + ?Sized>(map: &M, uv: DVec2, mode: AddressMode) -> Cell {
    let (w, h) = (map.width(), map.height());
    let x = uv * DVec2::new(f64::from(w), f64::from(h)) - 0.5;
    let f = x.floor();
    // Saturating casts: NaN lands on 0, huge uv on the extreme texels.
    let (i0, j0) = (f.x as i64, f.y as i64);
    let (ia, ib) = (mode.resolve(i0, w), mode.resolve(i0.saturating_add(1), w));
    let (ja, jb) = (mode.resolve(j0, h), mode.resolve(j0.saturating_add(1), h));
    Cell {
        h00: map.fetch(ia, ja),
        h10: map.fetch(ib, ja),
        h01: map.fetch(ia, jb),
        h11: map.fetch(ib, jb),
        t: x - f,
    }
}

/// The reconstructed value at `uv` (f64 ground truth).
pub fn sample_bilinear<M: TexelSource + ?Sized>(map: &M, uv: DVec2, mode: AddressMode) -> f64 {
    let c = cell(map, uv, mode);
    let s = 1.0 - c.t;
    let top = c.h00 * s.x + c.h10 * c.t.x;
    let bottom = c.h01 * s.x + c.h11 * c.t.x;
    top * s.y + bottom * c.t.y
}

/// `(dh/du, dh/dv)` of the bilinear patch at `uv`, in per-uv units (a rise
/// of one full unit over one texel is a slope of `W`).
pub fn gradient_bilinear<M: TexelSource + ?Sized>(map: &M, uv: DVec2, mode: AddressMode) -> DVec2 {
    let c = cell(map, uv, mode);
    let s = 1.0 - c.t;
    let du = ((c.h10 - c.h00) * s.y + (c.h11 - c.h01) * c.t.y) * f64::from(map.width());
    let dv = ((c.h01 - c.h00) * s.x + (c.h11 - c.h10) * c.t.x) * f64::from(map.height());
    DVec2::new(du, dv)
}

/// The four texels and fractions in f32, computed exactly as the GLSL does.
struct CellF32 {
    h00: f32,
    h10: f32,
    h01: f32,
    h11: f32,
    t: Vec2,
    size: Vec2,
}

fn cell_f32<M: TexelSource + ?Sized>(map: &M, uv: Vec2, mode: AddressMode) -> CellF32 {
    // GLSL: ivec2 n = textureSize(tex, 0); vec2 size = vec2(n);
    let (w, h) = (map.width(), map.height());
    let size = Vec2::new(w as f32, h as f32);
    // GLSL: precise vec2 x = uv * size - 0.5; vec2 f = floor(x); ivec2 i0 = ivec2(f);
    let x = Vec2::new(uv.x * size.x - 0.5, uv.y * size.y - 0.5);
    let f = Vec2::new(x.x.floor(), x.y.floor());
    let (i0, j0) = (f.x as i32, f.y as i32);
    // GLSL: precise vec2 t = x - f;
    let t = Vec2::new(x.x - f.x, x.y - f.y);
    let (ia, ib) = (
        mode.resolve(i64::from(i0), w),
        mode.resolve(i64::from(i0) + 1, w),
    );
    let (ja, jb) = (
        mode.resolve(i64::from(j0), h),
        mode.resolve(i64::from(j0) + 1, h),
    );
    // Vulkan defines a UNORM fetch as v / max. The f64 quotient rounded to
    // f32 is the correctly rounded f32 quotient (tested exhaustively), so
    // this matches any driver that divides exactly; one that multiplies by
    // a rounded reciprocal may differ by an ulp in the fetch itself.
    let fetch = |i, j| map.fetch(i, j) as f32;
    CellF32 {
        h00: fetch(ia, ja),
        h10: fetch(ib, ja),
        h01: fetch(ia, jb),
        h11: fetch(ib, jb),
        t,
        size,
    }
}

/// f32 twin of `asp_bilinear` in `glsl/common/height.glsl`, operation for
/// operation, for bit-exact CPU/GPU comparisons. Valid while `|uv * size|`
/// stays below 2^31 (GLSL's float-to-int conversion is undefined beyond).
pub fn sample_bilinear_f32<M: TexelSource + ?Sized>(map: &M, uv: Vec2, mode: AddressMode) -> f32 {
    let c = cell_f32(map, uv, mode);
    // GLSL: precise vec2 s = 1.0 - t;
    let s = Vec2::new(1.0 - c.t.x, 1.0 - c.t.y);
    // GLSL: precise vec4 top = h00 * s.x + h10 * t.x; (and bottom likewise)
    let top = c.h00 * s.x + c.h10 * c.t.x;
    let bottom = c.h01 * s.x + c.h11 * c.t.x;
    // GLSL: precise vec4 r = top * s.y + bottom * t.y;
    top * s.y + bottom * c.t.y
}

/// f32 twin of `asp_height_gradient` in `glsl/common/height.glsl`.
pub fn gradient_bilinear_f32<M: TexelSource + ?Sized>(
    map: &M,
    uv: Vec2,
    mode: AddressMode,
) -> Vec2 {
    let c = cell_f32(map, uv, mode);
    let s = Vec2::new(1.0 - c.t.x, 1.0 - c.t.y);
    // GLSL: precise float du = ((h10 - h00) * s.y + (h11 - h01) * t.y) * size.x;
    let du = ((c.h10 - c.h00) * s.y + (c.h11 - c.h01) * c.t.y) * c.size.x;
    let dv = ((c.h01 - c.h00) * s.x + (c.h11 - c.h10) * c.t.x) * c.size.y;
    Vec2::new(du, dv)
}

/// The largest `|dh/du|` and `|dh/dv|` anywhere on the reconstructed
/// surface, in per-uv units, for Lipschitz bounds in the ground truth.
///
/// Inside a cell `dh/du` is linear in `ty`, so its extremes sit on the cell's
/// rows: the maximum is `W * max |h[i+1, j] - h[i, j]|` over every pair of
/// neighbours the address mode creates (the wrap pair `W-1, 0` for repeat;
/// for clamp and mirror-repeat the pair across the edge is a texel with
/// itself, slope 0). The bound is attained, not just an upper estimate.
pub fn max_slope<M: TexelSource + ?Sized>(map: &M, mode: AddressMode) -> DVec2 {
    let (w, h) = (map.width(), map.height());
    let mut du = 0.0f64;
    let mut dv = 0.0f64;
    for j in 0..h {
        for i in 0..w {
            let here = map.fetch(i, j);
            let right = map.fetch(mode.resolve(i64::from(i) + 1, w), j);
            let down = map.fetch(i, mode.resolve(i64::from(j) + 1, h));
            du = du.max((right - here).abs());
            dv = dv.max((down - here).abs());
        }
    }
    DVec2::new(du * f64::from(w), dv * f64::from(h))
}

/// The smallest root of `a t² + b t + c` in `[lo, hi]`. An identically zero
/// polynomial (the ray lies in the patch) touches at `max(lo, 0)`. The ray
/// against one bilinear cell is such a quadratic: the ground truth's plane
/// tracer and the VDM precompute both solve it here, so they agree.
/// Inlined as it was in the plane tracer's own module: without the hint,
/// rustc 1.95's loop vectorizer crashed (SIGSEGV) building the unit tests.
#[inline]
pub(crate) fn smallest_root(a: f64, b: f64, c: f64, lo: f64, hi: f64) -> Option<f64> {
    let inside = |t: f64| (lo..=hi).contains(&t);
    if a == 0.0 {
        if b == 0.0 {
            return (c == 0.0).then_some(lo.max(0.0)).filter(|&t| inside(t));
        }
        return Some(-c / b).filter(|&t| inside(t));
    }
    let disc = b * b - 4.0 * a * c;
    // A NaN discriminant is no root either.
    if disc.partial_cmp(&0.0).is_none_or(|o| o.is_lt()) {
        return None;
    }
    let q = -0.5 * (b + disc.sqrt().copysign(b));
    let r1 = q / a;
    let r2 = if q != 0.0 { c / q } else { r1 };
    let (near, far) = (r1.min(r2), r1.max(r2));
    [near, far].into_iter().find(|&t| inside(t))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::surface::height_map::BitDepth;

    /// A 5x3 map of distinct, irregular 16-bit values.
    fn odd_map() -> HeightMap {
        HeightMap::from_fn(5, 3, BitDepth::Sixteen, |i, j| {
            f64::from((i * 7919 + j * 104729 + i * j * 31) % 65536) / 65535.0
        })
        .unwrap()
    }

    #[test]
    fn address_modes_on_integer_indices() {
        let got = |m: AddressMode| (-5..=8).map(|i| m.resolve(i, 4)).collect::<Vec<_>>();
        assert_eq!(
            got(AddressMode::Repeat),
            [3, 0, 1, 2, 3, 0, 1, 2, 3, 0, 1, 2, 3, 0]
        );
        assert_eq!(
            got(AddressMode::Clamp),
            [0, 0, 0, 0, 0, 0, 1, 2, 3, 3, 3, 3, 3, 3]
        );
        assert_eq!(
            got(AddressMode::MirrorRepeat),
            [3, 3, 2, 1, 0, 0, 1, 2, 3, 3, 2, 1, 0, 0]
        );
        assert_eq!(AddressMode::MirrorRepeat.resolve(i64::MIN, 3), 1);
    }

    #[test]
    fn texel_centres_return_the_texel_exactly() {
        let map = odd_map();
        for j in 0..3 {
            for i in 0..5 {
                let uv = DVec2::new((f64::from(i) + 0.5) / 5.0, (f64::from(j) + 0.5) / 3.0);
                let v = sample_bilinear(&map, uv, AddressMode::Repeat);
                assert!((v - map.value(i, j)).abs() < 1e-15, "{i},{j}: {v}");
            }
        }
    }

    #[test]
    fn repeat_wraps_between_last_and_first_texel() {
        let map = odd_map();
        // u = 0 lies halfway between texel 4 (centre 0.9) and texel 0 (0.1).
        let v = sample_bilinear(&map, DVec2::new(0.0, 0.5 / 3.0), AddressMode::Repeat);
        let want = 0.5 * (map.value(4, 0) + map.value(0, 0));
        assert!((v - want).abs() < 1e-15, "{v} vs {want}");
        // Clamp holds the edge texel there instead.
        let v = sample_bilinear(&map, DVec2::new(0.0, 0.5 / 3.0), AddressMode::Clamp);
        assert_eq!(v, map.value(0, 0));
        // A whole period later the repeat sample is the same number.
        let a = sample_bilinear(&map, DVec2::new(0.37, 0.81), AddressMode::Repeat);
        let b = sample_bilinear(&map, DVec2::new(-2.63, 3.81), AddressMode::Repeat);
        assert!((a - b).abs() < 1e-12, "{a} vs {b}");
    }

    #[test]
    fn f32_twin_tracks_the_f64_reference() {
        let map = odd_map();
        let mut worst = 0.0f64;
        for k in 0..2000 {
            let uv = DVec2::new(
                f64::from(k) * 0.001_37 - 0.5,
                f64::from(k * 7 % 2000) * 0.000_91 - 0.3,
            );
            for mode in [
                AddressMode::Repeat,
                AddressMode::Clamp,
                AddressMode::MirrorRepeat,
            ] {
                let a = sample_bilinear(&map, uv, mode);
                let b = sample_bilinear_f32(&map, uv.as_vec2(), mode);
                worst = worst.max((a - f64::from(b)).abs());
            }
        }
        // f32 rounding of uv * size alone moves x by ~1e-7 texels.
        assert!(worst < 2e-6, "worst f32/f64 difference {worst}");
    }

    #[test]
    fn unorm_fetch_in_f32_is_the_correctly_rounded_quotient() {
        // The f32 twin converts the f64 texel value; that must equal the
        // correctly rounded f32 division a GPU UNORM fetch performs.
        for v in 0..=u16::MAX {
            let via_f64 = (f64::from(v) / 65535.0) as f32;
            assert_eq!(via_f64, f32::from(v) / 65535.0, "v = {v}");
        }
        for v in 0..=255u16 {
            assert_eq!((f64::from(v) / 255.0) as f32, f32::from(v) / 255.0);
        }
    }

    #[test]
    fn gradient_matches_finite_differences() {
        let map = odd_map();
        let eps = 1e-7;
        let uv = DVec2::new(0.43, 0.61);
        for mode in [
            AddressMode::Repeat,
            AddressMode::Clamp,
            AddressMode::MirrorRepeat,
        ] {
            let g = gradient_bilinear(&map, uv, mode);
            let du = (sample_bilinear(&map, uv + DVec2::X * eps, mode)
                - sample_bilinear(&map, uv - DVec2::X * eps, mode))
                / (2.0 * eps);
            let dv = (sample_bilinear(&map, uv + DVec2::Y * eps, mode)
                - sample_bilinear(&map, uv - DVec2::Y * eps, mode))
                / (2.0 * eps);
            assert!((g.x - du).abs() < 1e-5 * du.abs().max(1.0), "{g} vs {du}");
            assert!((g.y - dv).abs() < 1e-5 * dv.abs().max(1.0), "{g} vs {dv}");
            let g32 = gradient_bilinear_f32(&map, uv.as_vec2(), mode);
            assert!(
                (g - g32.as_dvec2()).abs().max_element() < 1e-3,
                "{g} vs {g32}"
            );
        }
    }

    #[test]
    fn ramp_gradient_is_one_per_uv_inside() {
        let map =
            HeightMap::from_fn(8, 2, BitDepth::Sixteen, |i, _| (f64::from(i) + 0.5) / 8.0).unwrap();
        let g = gradient_bilinear(&map, DVec2::new(0.5, 0.5), AddressMode::Clamp);
        // (texel step 0.125 within 16-bit rounding) * W = 8.
        assert!((g.x - 1.0).abs() < 8.0 / 65535.0, "{g}");
        assert_eq!(g.y, 0.0);
        // Beyond the last centre, clamp flattens the patch.
        let g = gradient_bilinear(&map, DVec2::new(0.99, 0.5), AddressMode::Clamp);
        assert_eq!(g.x, 0.0);
    }

    #[test]
    fn max_slope_counts_the_wrap_pair_only_when_repeating() {
        // Ramp 0.5/8 .. 7.5/8: interior steps 1/8, wrap step 7/8.
        let map =
            HeightMap::from_fn(8, 2, BitDepth::Sixteen, |i, _| (f64::from(i) + 0.5) / 8.0).unwrap();
        let step = |a: u32, b: u32| (map.value(b, 0) - map.value(a, 0)).abs() * 8.0;
        let repeat = max_slope(&map, AddressMode::Repeat);
        assert_eq!(repeat, DVec2::new(step(7, 0), 0.0));
        assert!((repeat.x - 7.0).abs() < 1e-3, "{repeat}");
        let clamp = max_slope(&map, AddressMode::Clamp);
        let interior = (0..7).map(|i| step(i, i + 1)).fold(0.0, f64::max);
        assert_eq!(clamp, DVec2::new(interior, 0.0));
        assert_eq!(max_slope(&map, AddressMode::MirrorRepeat), clamp);
        // The bound is attained by the gradient in the wrap cell.
        let g = gradient_bilinear(&map, DVec2::new(0.0, 0.25), AddressMode::Repeat);
        assert!((g.x.abs() - repeat.x).abs() < 1e-12, "{g} vs {repeat}");
    }

    #[test]
    fn glsl_twin_compiles_and_forbids_contraction() {
        // Include the file twice to exercise the guard, call every entry
        // point with each address-mode constant.
        let source = r#"#version 450
#include "common/height.glsl"
#include "common/height.glsl"
layout(set = 0, binding = 0) uniform sampler2D h;
layout(location = 0) in vec2 uv;
layout(location = 0) out vec4 colour;
void main() {
    vec2 g = asp_height_gradient(h, uv, ASP_ADDRESS_REPEAT);
    int k = asp_address(-3, 4, ASP_ADDRESS_CLAMP);
    colour = asp_bilinear(h, uv, ASP_ADDRESS_MIRROR_REPEAT) + vec4(g, float(k), 0.0);
}
"#;
        let compiler = shaderc::Compiler::new().unwrap();
        let mut options = shaderc::CompileOptions::new().unwrap();
        options.set_target_env(
            shaderc::TargetEnv::Vulkan,
            shaderc::EnvVersion::Vulkan1_3 as u32,
        );
        options.set_include_callback(|name, _, _, _| {
            let content = crate::shader::embedded_source(name)
                .ok_or_else(|| format!("{name} is not in the embedded glsl/ tree"))?;
            Ok(shaderc::ResolvedInclude {
                resolved_name: name.to_string(),
                content: content.to_string(),
            })
        });
        let asm = compiler
            .compile_into_spirv_assembly(
                source,
                shaderc::ShaderKind::Fragment,
                "height_test.frag",
                "main",
                Some(&options),
            )
            .unwrap_or_else(|e| panic!("{e}"))
            .as_text();
        // `precise` reaches SPIR-V as NoContraction on the float arithmetic:
        // x, t, s and the three lerps of the value, s, du and dv of the
        // gradient, each at least once.
        let decorated = asm.matches("NoContraction").count();
        assert!(decorated >= 10, "{decorated} NoContraction decorations");
    }

    #[test]
    fn address_mode_serde_names() {
        let modes: Vec<AddressMode> =
            serde_json::from_str(r#"["repeat", "clamp", "mirror-repeat"]"#).unwrap();
        assert_eq!(
            modes.iter().map(|m| m.shader_id()).collect::<Vec<_>>(),
            [0, 1, 2]
        );
        assert_eq!(AddressMode::default(), AddressMode::Repeat);
    }

    #[test]
    fn smallest_root_cases() {
        // (t - 1)(t - 3)
        assert_eq!(smallest_root(1.0, -4.0, 3.0, 0.0, 10.0), Some(1.0));
        assert_eq!(smallest_root(1.0, -4.0, 3.0, 2.0, 10.0), Some(3.0));
        // Linear: 2t - 1.
        assert_eq!(smallest_root(0.0, 2.0, -1.0, 0.0, 1.0), Some(0.5));
        // No real roots, identically zero, constant non-zero.
        assert_eq!(smallest_root(1.0, 0.0, 1.0, -9.0, 9.0), None);
        assert_eq!(smallest_root(0.0, 0.0, 0.0, -1.0, 1.0), Some(0.0));
        assert_eq!(smallest_root(0.0, 0.0, 1.0, -1.0, 1.0), None);
        // Tiny a: the stable root stays accurate.
        let t = smallest_root(1e-30, 1.0, -0.25, 0.0, 1.0).unwrap();
        assert!((t - 0.25).abs() < 1e-15);
        assert_eq!(smallest_root(f64::NAN, 1.0, 1.0, 0.0, 1.0), None);
    }
}
