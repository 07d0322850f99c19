//! The one BRDF of the lab, in f64: the twin of `glsl/common/lighting.glsl`.
//!
//! Every technique and the CPU ground truth shade with this, so an image
//! difference measures geometry, never lighting. The formula (normalised
//! Blinn-Phong, linear units):
//!
//! ```text
//! f   = albedo / π + ks · (n_exp + 8) / (8π) · max(N·H, 0)^n_exp
//! L_o = ambient · albedo + Σ_i f · E_i · max(N·L_i, 0)
//! ```
//!
//! with `H = normalize(L + V)` and the specular term only where `N·L > 0`.
//!
//! - `N` is the *shading* normal (normal map or bump-perturbed) for both `N·L`
//!   and `N·H`: not every technique knows a geometric normal, and the ground
//!   truth shades with the same normal map at its landed uv.
//! - `N` and `V` are normalised inside [`shade`], as in the shader.
//! - A directional light (`w = 0`) stores the direction *towards* the light
//!   (normalised when shading); `E = colour · intensity`.
//! - A point light (`w = 1`) stores its world position;
//!   `E = colour · intensity / max(d², D_MIN²)` with [`POINT_D_MIN`] = 1e-3
//!   world units, so a light touching the surface stays finite. At `d = 0`
//!   exactly `L` is undefined and the light adds nothing.
//! - If `L + V = 0`, `H` is undefined and the specular term is zero.
//!
//! Parameters are stored as the GPU sees them ([`Light`], [`LightSet`],
//! [`Material`]: f32, std140, vec4-aligned) and widened to f64 here, so the
//! twin test compares the same inputs bit for bit. Output is linear;
//! [`encode_srgb`] / [`decode_srgb`] are the exact piecewise sRGB OETF / EOTF,
//! both clamping to [0, 1] as UNORM stores and fetches do.

use glam::DVec3;
use std::f64::consts::PI;

/// Lights one [`LightSet`] holds (`ASP_MAX_LIGHTS` in the shader).
pub const MAX_LIGHTS: usize = 4;

/// Distance below which a point light's inverse-square falloff stops growing
/// (`ASP_POINT_D_MIN`), in world units.
pub const POINT_D_MIN: f64 = 1e-3;

/// Why a light set or material was refused.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum LightingError {
    /// More than [`MAX_LIGHTS`] lights were given.
    #[error("{given} lights given, a light set holds at most {MAX_LIGHTS}")]
    TooManyLights {
        /// How many were given.
        given: usize,
    },
    /// The Blinn-Phong exponent given was not finite and > 0.
    #[error("Blinn-Phong exponent must be finite and > 0, got {0}")]
    Exponent(f64),
}

/// `AspLight`: 32 bytes, std140.
///
/// | offset | field |
/// |---|---|
/// | 0 | `position_or_direction` (xyz; w = 0 directional, 1 point) |
/// | 16 | `color_intensity` (rgb linear colour, a intensity) |
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Light {
    /// xyz: direction towards the light (w = 0) or its position (w = 1), in the space shading
    /// happens in (view space on the GPU, world space in the ground truth).
    pub position_or_direction: [f32; 4],
    /// rgb: linear colour; a: intensity (`E = rgb · a`, over `max(d², D_MIN²)` for a point light).
    pub color_intensity: [f32; 4],
}

impl Light {
    /// A light infinitely far away in `towards_light` (need not be unit).
    pub fn directional(towards_light: DVec3, color: DVec3, intensity: f64) -> Light {
        Light {
            position_or_direction: vec4(towards_light, 0.0),
            color_intensity: vec4(color, intensity),
        }
    }

    /// A point light at `position` with inverse-square falloff.
    pub fn point(position: DVec3, color: DVec3, intensity: f64) -> Light {
        Light {
            position_or_direction: vec4(position, 1.0),
            color_intensity: vec4(color, intensity),
        }
    }
}

/// `AspLightSet`: 144 bytes, std140.
///
/// | offset | field |
/// |---|---|
/// | 0 | `lights[4]` (array stride 32) |
/// | 128 | `count` |
/// | 132, 136, 140 | `_pad`: std140 rounds a struct up to 16 bytes |
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LightSet {
    /// The lights; only the first `count` are used, the rest are zero.
    pub lights: [Light; MAX_LIGHTS],
    /// Lights used, from the front; the shader clamps it to [`MAX_LIGHTS`].
    pub count: u32,
    /// Padding to the struct's 16-byte std140 size.
    pub _pad: [u32; 3],
}

impl LightSet {
    /// Size in bytes of the std140 (and std430) layout.
    pub const STD140_SIZE: usize = 144;

    /// A set of the given lights (at most [`MAX_LIGHTS`], else [`LightingError::TooManyLights`]).
    pub fn new(lights: &[Light]) -> Result<LightSet, LightingError> {
        if lights.len() > MAX_LIGHTS {
            return Err(LightingError::TooManyLights {
                given: lights.len(),
            });
        }
        let mut set = LightSet {
            count: lights.len() as u32,
            ..LightSet::default()
        };
        set.lights[..lights.len()].copy_from_slice(lights);
        Ok(set)
    }

    /// The lights in use.
    pub fn active(&self) -> &[Light] {
        &self.lights[..(self.count as usize).min(MAX_LIGHTS)]
    }

    /// The std140 bytes for a uniform (or std430 storage) buffer.
    pub fn std140_bytes(&self) -> [u8; Self::STD140_SIZE] {
        let mut out = [0u8; Self::STD140_SIZE];
        for (i, light) in self.lights.iter().enumerate() {
            put_vec4(&mut out, 32 * i, light.position_or_direction);
            put_vec4(&mut out, 32 * i + 16, light.color_intensity);
        }
        out[128..132].copy_from_slice(&self.count.to_le_bytes());
        out
    }
}

/// `AspMaterial`: 32 bytes, std140.
///
/// | offset | field |
/// |---|---|
/// | 0 | `albedo_ks` (rgb linear albedo, a = ks) |
/// | 16 | `exponent_ambient_pad` (x = n_exp, y = ambient, zw padding to vec4) |
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Material {
    /// rgb: linear albedo in 0..=1; a: specular coefficient `ks`.
    pub albedo_ks: [f32; 4],
    /// x: Blinn-Phong exponent `n_exp` (> 0); y: ambient factor; z, w: zero padding.
    pub exponent_ambient_pad: [f32; 4],
}

impl Material {
    /// Size in bytes of the std140 (and std430) layout.
    pub const STD140_SIZE: usize = 32;

    /// `albedo` is linear (decode sRGB texels with [`decode_srgb`] first).
    pub fn new(
        albedo: DVec3,
        ks: f64,
        n_exp: f64,
        ambient: f64,
    ) -> Result<Material, LightingError> {
        if !(n_exp.is_finite() && n_exp > 0.0) {
            return Err(LightingError::Exponent(n_exp));
        }
        Ok(Material {
            albedo_ks: vec4(albedo, ks),
            exponent_ambient_pad: [n_exp as f32, ambient as f32, 0.0, 0.0],
        })
    }

    /// The std140 (and std430) bytes for a uniform or storage buffer.
    pub fn std140_bytes(&self) -> [u8; Self::STD140_SIZE] {
        let mut out = [0u8; Self::STD140_SIZE];
        put_vec4(&mut out, 0, self.albedo_ks);
        put_vec4(&mut out, 16, self.exponent_ambient_pad);
        out
    }
}

fn vec4(xyz: DVec3, w: f64) -> [f32; 4] {
    [xyz.x as f32, xyz.y as f32, xyz.z as f32, w as f32]
}

fn put_vec4(out: &mut [u8], offset: usize, v: [f32; 4]) {
    for (k, c) in v.iter().enumerate() {
        out[offset + 4 * k..offset + 4 * k + 4].copy_from_slice(&c.to_le_bytes());
    }
}

fn xyz(v: [f32; 4]) -> DVec3 {
    DVec3::new(v[0] as f64, v[1] as f64, v[2] as f64)
}

/// Outgoing linear radiance at world point `p` with shading normal `n`
/// towards `v` (from the surface to the eye); the twin of `asp_shade`.
pub fn shade(material: &Material, lights: &LightSet, p: DVec3, n: DVec3, v: DVec3) -> DVec3 {
    shade_visible(material, lights, p, n, v, [1.0; MAX_LIGHTS])
}

/// [`shade`] with light `i`'s contribution scaled by `visibility[i]`
/// (clamped to [0, 1]; self-shadowing: 0 blocked, 1 unoccluded); the twin of
/// `asp_shade_visible`. The ambient term is never scaled. A factor of exactly
/// 1 leaves the light's term as [`shade`] computes it and exactly 0 is the
/// same as leaving the light out of the set, bit for bit.
pub fn shade_visible(
    material: &Material,
    lights: &LightSet,
    p: DVec3,
    n: DVec3,
    v: DVec3,
    visibility: [f64; MAX_LIGHTS],
) -> DVec3 {
    let n = n.normalize();
    let v = v.normalize();
    let albedo = xyz(material.albedo_ks);
    let ks = material.albedo_ks[3] as f64;
    let n_exp = material.exponent_ambient_pad[0] as f64;
    let ambient = material.exponent_ambient_pad[1] as f64;
    let diffuse = albedo / PI;
    let spec_norm = (n_exp + 8.0) / (8.0 * PI);
    let mut lo = ambient * albedo;
    for (light, vis) in lights.active().iter().zip(visibility) {
        let pd = light.position_or_direction;
        let mut e = xyz(light.color_intensity) * light.color_intensity[3] as f64;
        let l = if pd[3] == 0.0 {
            xyz(pd).normalize()
        } else {
            let to_light = xyz(pd) - p;
            let d2 = to_light.dot(to_light);
            let d = d2.sqrt();
            e /= d2.max(POINT_D_MIN * POINT_D_MIN);
            if d > 0.0 { to_light / d } else { DVec3::ZERO }
        };
        let n_dot_l = n.dot(l);
        if n_dot_l <= 0.0 {
            continue;
        }
        let h_sum = l + v;
        let h_len = h_sum.length();
        let n_dot_h = if h_len > 0.0 {
            n.dot(h_sum / h_len).max(0.0)
        } else {
            0.0
        };
        let spec = ks * spec_norm * n_dot_h.powf(n_exp);
        let f = diffuse + DVec3::splat(spec);
        lo += f * e * n_dot_l * vis.clamp(0.0, 1.0);
    }
    lo
}

/// The sRGB OETF (linear → encoded), input clamped to [0, 1].
pub fn encode_srgb(linear: f64) -> f64 {
    let x = linear.clamp(0.0, 1.0);
    if x <= 0.0031308 {
        12.92 * x
    } else {
        1.055 * x.powf(1.0 / 2.4) - 0.055
    }
}

/// The sRGB EOTF (encoded → linear), input clamped to [0, 1].
pub fn decode_srgb(encoded: f64) -> f64 {
    let x = encoded.clamp(0.0, 1.0);
    if x <= 0.04045 {
        x / 12.92
    } else {
        ((x + 0.055) / 1.055).powf(2.4)
    }
}

/// Quantises an encoded value in [0, 1] to 8 bits, round to nearest (what a
/// UNORM8 store does), so the CPU reference writes the same bytes.
pub fn quantize_unorm8(encoded: f64) -> u8 {
    (encoded.clamp(0.0, 1.0) * 255.0).round() as u8
}

#[cfg(test)]
mod tests {
    use super::*;

    fn one_light(light: Light) -> LightSet {
        LightSet::new(&[light]).unwrap()
    }

    #[test]
    fn white_furnace_lambert_with_intensity_pi_gives_one() {
        let m = Material::new(DVec3::ONE, 0.0, 16.0, 0.0).unwrap();
        let ls = one_light(Light::directional(DVec3::Z, DVec3::ONE, PI));
        let lo = shade(&m, &ls, DVec3::ZERO, DVec3::Z, DVec3::new(0.3, 0.1, 1.0));
        // π is stored as f32 in the light: the error is f32 rounding of π.
        let expected = (PI as f32) as f64 / PI;
        for c in lo.to_array() {
            assert!((c - expected).abs() < 1e-15, "{lo}");
            assert!((c - 1.0).abs() < 1e-7, "{lo}");
        }
    }

    #[test]
    fn light_behind_the_surface_leaves_only_ambient() {
        let m = Material::new(DVec3::new(0.5, 0.25, 1.0), 1.0, 8.0, 0.1).unwrap();
        let ls = one_light(Light::directional(-DVec3::Z, DVec3::ONE, 10.0));
        let lo = shade(&m, &ls, DVec3::ZERO, DVec3::Z, DVec3::Z);
        assert_eq!(lo, DVec3::new(0.5, 0.25, 1.0) * (0.1f32 as f64));
    }

    #[test]
    fn point_light_falloff_is_inverse_square_and_clamped_at_d_min() {
        let m = Material::new(DVec3::ONE, 0.0, 1.0, 0.0).unwrap();
        let at = |d: f64| {
            let ls = one_light(Light::point(DVec3::new(0.0, 0.0, d), DVec3::ONE, 1.0));
            shade(&m, &ls, DVec3::ZERO, DVec3::Z, DVec3::Z).x
        };
        let ratio = at(1.0) / at(2.0);
        assert!((ratio - 4.0).abs() < 1e-6, "{ratio}");
        // Below d_min the irradiance stays at 1 / d_min² = 1e6 (times 1/π).
        let near = at(1e-4) * PI;
        assert!((near / 1e6 - 1.0).abs() < 1e-6, "{near}");
        assert_eq!(at(0.0), 0.0);
    }

    #[test]
    fn too_many_lights_and_bad_exponent_are_errors() {
        let l = Light::directional(DVec3::Z, DVec3::ONE, 1.0);
        assert_eq!(
            LightSet::new(&[l; 5]),
            Err(LightingError::TooManyLights { given: 5 })
        );
        assert_eq!(
            Material::new(DVec3::ONE, 0.5, 0.0, 0.0),
            Err(LightingError::Exponent(0.0))
        );
        assert!(Material::new(DVec3::ONE, 0.5, f64::NAN, 0.0).is_err());
    }

    #[test]
    fn srgb_round_trips_and_matches_known_values() {
        for i in 0..=1000 {
            let x = i as f64 / 1000.0;
            assert!((decode_srgb(encode_srgb(x)) - x).abs() < 1e-12, "{x}");
        }
        for k in 0..=255u8 {
            assert_eq!(
                quantize_unorm8(encode_srgb(decode_srgb(k as f64 / 255.0))),
                k
            );
        }
        assert!((encode_srgb(0.5) - 0.735_356_983_052_449).abs() < 1e-12);
        assert!((decode_srgb(0.5) - 0.214_041_140_482_232_5).abs() < 1e-12);
        // 1.055 - 0.055 is one ulp below 1 in f64; the byte is still 255.
        assert!((encode_srgb(2.0) - 1.0).abs() < 1e-15);
        assert_eq!(quantize_unorm8(encode_srgb(2.0)), 255);
        assert_eq!(encode_srgb(-1.0), 0.0);
    }

    /// Directional albedo of the specular lobe alone at normal incidence,
    /// ∫ (n+8)/(8π) cos^n(θ/2) cos θ dω: the (n+8)/(8π) factor approximates
    /// the exact normalisation, so it overshoots by at most 7.5 % (n = 8) and
    /// tends to 1 as n grows.
    #[test]
    fn specular_lobe_normalisation_reflects_about_one() {
        let albedo = |n: f64| {
            let steps = 20_000;
            let dt = PI / 2.0 / steps as f64;
            let sum: f64 = (0..steps)
                .map(|i| {
                    let t = (i as f64 + 0.5) * dt;
                    (t / 2.0).cos().powf(n) * t.cos() * t.sin()
                })
                .sum();
            (n + 8.0) / (8.0 * PI) * 2.0 * PI * sum * dt
        };
        let values: Vec<f64> = [1.0, 2.0, 4.0, 8.0, 16.0, 64.0, 512.0]
            .into_iter()
            .map(albedo)
            .collect();
        for v in &values {
            assert!(*v > 1.0 && *v < 1.076, "{values:?}");
        }
        assert!((values[3] - 1.075).abs() < 1e-6, "{values:?}");
        assert!((values[6] - 1.0).abs() < 0.004, "{values:?}");
    }

    #[test]
    fn std140_bytes_put_count_at_128_and_material_fields_at_16() {
        let ls = LightSet::new(&[
            Light::directional(DVec3::Z, DVec3::ONE, 2.0),
            Light::point(DVec3::new(1.0, 2.0, 3.0), DVec3::ONE, 5.0),
        ])
        .unwrap();
        let b = ls.std140_bytes();
        assert_eq!(u32::from_le_bytes(b[128..132].try_into().unwrap()), 2);
        // Second light's position w at 32 + 12, intensity at 32 + 28.
        assert_eq!(f32::from_le_bytes(b[44..48].try_into().unwrap()), 1.0);
        assert_eq!(f32::from_le_bytes(b[60..64].try_into().unwrap()), 5.0);
        assert_eq!(std::mem::size_of::<LightSet>(), LightSet::STD140_SIZE);
        let m = Material::new(DVec3::ONE, 0.5, 32.0, 0.25).unwrap();
        let mb = m.std140_bytes();
        assert_eq!(f32::from_le_bytes(mb[16..20].try_into().unwrap()), 32.0);
        assert_eq!(f32::from_le_bytes(mb[20..24].try_into().unwrap()), 0.25);
        assert_eq!(std::mem::size_of::<Material>(), Material::STD140_SIZE);
    }

    #[test]
    fn visibility_one_is_shade_and_zero_is_the_light_left_out() {
        let m = Material::new(DVec3::new(0.6, 0.4, 0.3), 0.5, 24.0, 0.05).unwrap();
        let a = Light::directional(DVec3::new(0.2, 1.0, 0.1), DVec3::ONE, 2.0);
        let b = Light::point(DVec3::new(-1.0, 2.0, 0.5), DVec3::new(0.5, 0.7, 1.0), 3.0);
        let both = LightSet::new(&[a, b]).unwrap();
        let (p, n, v) = (
            DVec3::ZERO,
            DVec3::new(0.1, 1.0, 0.0),
            DVec3::new(0.3, 0.8, 0.4),
        );
        let full = shade(&m, &both, p, n, v);
        assert_eq!(shade_visible(&m, &both, p, n, v, [1.0; MAX_LIGHTS]), full);
        let only_a = shade(&m, &LightSet::new(&[a]).unwrap(), p, n, v);
        assert_eq!(
            shade_visible(&m, &both, p, n, v, [1.0, 0.0, 1.0, 1.0]),
            only_a
        );
        let only_b = shade(&m, &LightSet::new(&[b]).unwrap(), p, n, v);
        assert_eq!(
            shade_visible(&m, &both, p, n, v, [0.0, 1.0, 1.0, 1.0]),
            only_b
        );
        let half = shade_visible(&m, &both, p, n, v, [1.0, 0.5, 1.0, 1.0]);
        let want = (full + only_a) / 2.0;
        assert!(
            (half - want).abs().max_element() < 1e-15,
            "{half} vs {want}"
        );
    }
}
