//! Analytic base surfaces `P(u, v)` in object space, evaluated in f64.
//!
//! Every technique approximates the relief `P' = P + s (h - z0) n` over one of
//! these surfaces, so this module is the single definition of `P`, `n`, the
//! frame and the curvature that both the CPU ground truth and the GPU
//! (`glsl/common/surface.glsl`, the float twin) use.
//!
//! # Conventions
//! - **Axes**: object space is right-handed and y-up.
//! - **Derivatives**: `pu`, `pv` are the *unnormalised* `dP/du`, `dP/dv` in
//!   world units per uv unit, because the uv Jacobian `[P_u P_v n]` must map
//!   world-unit heights to uv faithfully under tiling and non-square texels.
//! - **Frame**: `T = normalize(pu)`, `B = w * cross(n, T)`, where the
//!   handedness `w = ±1` is chosen so that `B` points along the component of
//!   `pv` orthogonal to `T` ("B points along +v"). Equivalently
//!   `n = w * normalize(cross(pu, pv))`. Every surface here has `w = +1`
//!   except the mirrored plane (`w = -1`).
//! - **Orientation of uv**: seen from outside, on every surface at `w = +1`,
//!   u increases to the right and v upwards, so a texture reads unmirrored.
//! - **Normal**: unit, outward (the plane's is +y).
//! - **Shape**: `shape = (k_TT, k_TB, k_BB)` is the second fundamental form in
//!   the orthonormal `(T, B)` basis with the sign **positive for a surface
//!   convex towards the outward normal** (a sphere gives `1/r`). In that sign
//!   the Weingarten map is `dn(t) = S t` without a minus sign, and the normal
//!   curvature along the unit tangent `a T + b B` is
//!   `a² k_TT + 2ab k_TB + b² k_BB`.
//! - **Singularities**: the sphere's poles (`v = 0`, `v = 1`) have `pu = 0`;
//!   `T` is only defined there as a limit (see `mesh`), and shipped scenes keep
//!   the poles out of view.

use std::f64::consts::{PI, TAU};

use glam::{DVec2, DVec3};
use serde::{Deserialize, Serialize};
use thiserror::Error;

pub use crate::scene::point::SurfacePoint;

/// One analytic base surface, as written in a scene file.
///
/// Fields are documented with their valid range; [`BaseSurface::validate`]
/// enforces it, so nothing downstream divides by zero or meshes a NaN.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum BaseSurface {
    /// The rectangle y = 0, normal +y, centred on the origin.
    ///
    /// `P(u, v) = ((a - 0.5) size_x, 0, -(b - 0.5) size_z)` with
    /// `a = u / tile_u` (`1 - u / tile_u` when `mirror_u` is set) and
    /// `b = v / tile_v` (`1 - v / tile_v` with `mirror_v`). Without mirroring
    /// `T = +x`, `B = -z`, `w = +1`; `mirror_u` gives `T = -x`, `mirror_v`
    /// `B = +z`, each flipping the handedness (`w = -1` with one of them,
    /// `+1` with both), which exercises the tangent-sign path of every
    /// technique.
    Plane {
        /// World extent along x and z, each in 1e-18..=1e18.
        size: [f64; 2],
        /// uv repeats across the plane (uv spans `[0, tile]`), each in
        /// 1e-30..=1e30 with `size / tile` in 1e-32..=1e32.
        #[serde(default = "unit_tile")]
        tile: [f64; 2],
        /// Mirror u (`u -> 1 - u`), flipping the handedness.
        #[serde(default)]
        mirror_u: bool,
        /// Mirror v (`v -> 1 - v`), flipping the handedness.
        #[serde(default)]
        mirror_v: bool,
    },
    /// The sphere of `radius` about the origin.
    ///
    /// u in [0, 1] is one turn of azimuth `phi = 2 pi u` (phi = 0 on +z, going
    /// towards +x), v in [0, 1] runs from the south pole to the north pole
    /// (latitude `pi (v - 0.5)`). `w = +1`, shape `(1/r, 0, 1/r)`.
    Sphere {
        /// Finite and > 0.
        radius: f64,
    },
    /// The open cylinder about the y axis, from `y = -height/2` to `+height/2`.
    ///
    /// u is the azimuth as on the sphere, v runs along +y
    /// (`y = (v - 0.5) height`), so `B = +y` and `w = +1`; shape `(1/r, 0, 0)`.
    Cylinder {
        /// Finite and > 0.
        radius: f64,
        /// Finite and > 0.
        height: f64,
    },
    /// The ring torus about the y axis.
    ///
    /// u goes around the main axis (azimuth as on the sphere), v around the
    /// tube: `psi = 2 pi v`, 0 at the outer equator, rising over the top
    /// (`y = minor sin psi`), the inner equator at `v = 0.5`. `w = +1`; shape
    /// `(cos psi / (R + r cos psi), 0, 1/r)`, negative along u on the inner side.
    Torus {
        /// Distance from the axis to the tube's centre, finite and > minor_radius.
        major_radius: f64,
        /// Tube radius, finite and in (0, major_radius).
        minor_radius: f64,
    },
    /// A mesh imported from a glTF 2.0 file (`scene::gltf`): its triangles
    /// with normals, uvs and the tangent frame interpolated across each.
    /// `eval(uv)` finds the triangle under `uv` (`MeshBase::locate`); the
    /// per-vertex curvature is fitted from the normals.
    Gltf(crate::scene::gltf::GltfSurface),
}

fn unit_tile() -> [f64; 2] {
    [1.0, 1.0]
}

/// A surface parameter outside its allowed range.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum SurfaceError {
    /// `key` (as spelled in the scene file) holds `value`, outside `allowed`.
    #[error("{key} = {} is out of range: must be {allowed}", crate::scene::numbers::show(*value))]
    OutOfRange {
        /// The key as spelled in the scene file, e.g. `"radius"`.
        key: &'static str,
        /// The rejected value.
        value: f64,
        /// The allowed range, in words (e.g. `"finite and > 0"`), quoted after "must be".
        allowed: &'static str,
    },
}

/// GPU surface kinds, matching the `ASP_SURFACE_*` defines in `surface.glsl`.
pub const GPU_PLANE: i32 = 0;
/// See [`GPU_PLANE`].
pub const GPU_SPHERE: i32 = 1;
/// See [`GPU_PLANE`].
pub const GPU_CYLINDER: i32 = 2;
/// See [`GPU_PLANE`].
pub const GPU_TORUS: i32 = 3;
/// An imported mesh: the frame comes from the vertices, not from `uv`.
pub const GPU_MESH: i32 = 4;

/// A plane's uv tile, and its world size per uv (size / tile), as the GPU
/// can hold them in f32.
const TILE_RANGE: (f64, f64) = (1e-30, 1e30);
/// See [`TILE_RANGE`].
const PER_UV_RANGE: (f64, f64) = (1e-32, 1e32);

const POSITIVE: &str = "finite and in 1e-18..=1e18 (f32 on the GPU)";

/// A length or tile the GPU gets as f32: finite and in
/// [`MIN_LENGTH`](crate::scene::numbers::MIN_LENGTH)..=[`MAX_MAGNITUDE`](crate::scene::numbers::MAX_MAGNITUDE).
fn positive(key: &'static str, value: f64) -> Result<(), SurfaceError> {
    use crate::scene::numbers::{MAX_MAGNITUDE, MIN_LENGTH};
    if value.is_finite() && (MIN_LENGTH..=MAX_MAGNITUDE).contains(&value) {
        Ok(())
    } else {
        Err(SurfaceError::OutOfRange {
            key,
            value,
            allowed: POSITIVE,
        })
    }
}

impl BaseSurface {
    /// Checks every parameter, naming the first offending key and its range.
    pub fn validate(&self) -> Result<(), SurfaceError> {
        match *self {
            BaseSurface::Plane { size, tile, .. } => {
                positive("plane.size[0]", size[0])?;
                positive("plane.size[1]", size[1])?;
                // uv spans [0, tile] and P_u = size / tile: both must stay
                // f32 (tests/extremes.rs draws tile 1e30, where the frame
                // degenerates and the no-tangent fallback reports it, and
                // tile 1e-30, healthy).
                for (key, size, tile) in [
                    ("plane.tile[0]", size[0], tile[0]),
                    ("plane.tile[1]", size[1], tile[1]),
                ] {
                    let ok = tile.is_finite()
                        && (TILE_RANGE.0..=TILE_RANGE.1).contains(&tile)
                        && (PER_UV_RANGE.0..=PER_UV_RANGE.1).contains(&(size / tile));
                    if !ok {
                        return Err(SurfaceError::OutOfRange {
                            key,
                            value: tile,
                            allowed: "finite and in 1e-30..=1e30, and size / tile in 1e-32..=1e32 (f32 on the GPU)",
                        });
                    }
                }
                Ok(())
            }
            BaseSurface::Sphere { radius } => positive("sphere.radius", radius),
            BaseSurface::Cylinder { radius, height } => {
                positive("cylinder.radius", radius)?;
                positive("cylinder.height", height)
            }
            BaseSurface::Torus {
                major_radius,
                minor_radius,
            } => {
                positive("torus.major_radius", major_radius)?;
                positive("torus.minor_radius", minor_radius)?;
                // A horn or spindle torus self-intersects and has a singular
                // normal on the axis, which no technique can ride.
                if minor_radius < major_radius {
                    Ok(())
                } else {
                    Err(SurfaceError::OutOfRange {
                        key: "torus.minor_radius",
                        value: minor_radius,
                        allowed: "finite and in (0, major_radius)",
                    })
                }
            }
            BaseSurface::Gltf(ref g) => match &g.base {
                None => Ok(()),
                Some(b) => {
                    let r = b.bounding_radius();
                    if r.is_finite() && r <= crate::scene::numbers::MAX_MAGNITUDE {
                        Ok(())
                    } else {
                        Err(SurfaceError::OutOfRange {
                            key: "gltf.positions",
                            value: r,
                            allowed: "finite and within 1e18 of the origin (f32 on the GPU)",
                        })
                    }
                }
            },
        }
    }

    /// The imported mesh of a glTF surface (`None` for the analytic ones,
    /// and for a glTF surface before its scene is loaded).
    pub fn mesh_base(&self) -> Option<&std::sync::Arc<crate::scene::gltf::MeshBase>> {
        match self {
            BaseSurface::Gltf(g) => g.base.as_ref(),
            _ => None,
        }
    }

    /// Evaluates `P`, `n`, `P_u`, `P_v`, `w` and the shape at `uv`.
    ///
    /// Periodic surfaces accept any u (and the torus any v); the formulas are
    /// written in the same order as `asp_surface_eval` in `surface.glsl`.
    pub fn eval(&self, uv: DVec2) -> SurfacePoint {
        let (u, v) = (uv.x, uv.y);
        match *self {
            BaseSurface::Plane {
                size,
                tile,
                mirror_u,
                mirror_v,
            } => {
                let a = if mirror_u {
                    1.0 - u / tile[0]
                } else {
                    u / tile[0]
                };
                let b = if mirror_v {
                    1.0 - v / tile[1]
                } else {
                    v / tile[1]
                };
                let su = if mirror_u { -1.0 } else { 1.0 };
                let sv = if mirror_v { -1.0 } else { 1.0 };
                SurfacePoint {
                    p: DVec3::new((a - 0.5) * size[0], 0.0, -(b - 0.5) * size[1]),
                    n: DVec3::Y,
                    pu: DVec3::new(su * size[0] / tile[0], 0.0, 0.0),
                    pv: DVec3::new(0.0, 0.0, -sv * size[1] / tile[1]),
                    w: su * sv,
                    shape: [0.0; 3],
                }
            }
            BaseSurface::Sphere { radius } => {
                let phi = TAU * u;
                let theta = PI * (v - 0.5);
                let (sp, cp) = phi.sin_cos();
                let (st, ct) = theta.sin_cos();
                let n = DVec3::new(ct * sp, st, ct * cp);
                let k = 1.0 / radius;
                SurfacePoint {
                    p: radius * n,
                    n,
                    pu: (TAU * radius * ct) * DVec3::new(cp, 0.0, -sp),
                    pv: (PI * radius) * DVec3::new(-st * sp, ct, -st * cp),
                    w: 1.0,
                    shape: [k, 0.0, k],
                }
            }
            BaseSurface::Cylinder { radius, height } => {
                let phi = TAU * u;
                let (sp, cp) = phi.sin_cos();
                let n = DVec3::new(sp, 0.0, cp);
                SurfacePoint {
                    p: DVec3::new(radius * sp, (v - 0.5) * height, radius * cp),
                    n,
                    pu: (TAU * radius) * DVec3::new(cp, 0.0, -sp),
                    pv: DVec3::new(0.0, height, 0.0),
                    w: 1.0,
                    shape: [1.0 / radius, 0.0, 0.0],
                }
            }
            BaseSurface::Torus {
                major_radius,
                minor_radius,
            } => {
                let phi = TAU * u;
                let psi = TAU * v;
                let (sp, cp) = phi.sin_cos();
                let (ss, cs) = psi.sin_cos();
                let rho = major_radius + minor_radius * cs;
                SurfacePoint {
                    p: DVec3::new(rho * sp, minor_radius * ss, rho * cp),
                    n: DVec3::new(cs * sp, ss, cs * cp),
                    pu: (TAU * rho) * DVec3::new(cp, 0.0, -sp),
                    pv: (TAU * minor_radius) * DVec3::new(-ss * sp, cs, -ss * cp),
                    w: 1.0,
                    shape: [cs / rho, 0.0, 1.0 / minor_radius],
                }
            }
            BaseSurface::Gltf(ref g) => {
                let located = g.base.as_ref().and_then(|b| b.locate(uv).map(|l| (b, l)));
                match located {
                    Some((b, (k, w))) => b.point(k, w),
                    // Off every triangle (or not imported): no surface there.
                    None => SurfacePoint {
                        p: DVec3::ZERO,
                        n: DVec3::ZERO,
                        pu: DVec3::ZERO,
                        pv: DVec3::ZERO,
                        w: 0.0,
                        shape: [0.0; 3],
                    },
                }
            }
        }
    }

    /// The uv rectangle `(min, max)` the surface is parameterised over:
    /// `[0, tile]` for the plane, the unit square otherwise.
    pub fn uv_bounds(&self) -> ([f64; 2], [f64; 2]) {
        match *self {
            BaseSurface::Plane { tile, .. } => ([0.0, 0.0], tile),
            BaseSurface::Gltf(ref g) => g
                .base
                .as_ref()
                .map_or(([0.0, 0.0], [1.0, 1.0]), |b| b.uv_bounds()),
            _ => ([0.0, 0.0], [1.0, 1.0]),
        }
    }

    /// Whether `u = max` meets `u = min` (the mesh then duplicates the seam).
    pub fn closed_u(&self) -> bool {
        !matches!(self, BaseSurface::Plane { .. } | BaseSurface::Gltf(_))
    }

    /// Whether `v = max` meets `v = min` (only the torus's tube).
    pub fn closed_v(&self) -> bool {
        matches!(self, BaseSurface::Torus { .. })
    }

    /// The handedness `w`, constant over each analytic surface (a mesh's
    /// is per vertex: its first vertex's here).
    pub fn handedness(&self) -> f64 {
        match *self {
            BaseSurface::Plane {
                mirror_u, mirror_v, ..
            } if mirror_u != mirror_v => -1.0,
            BaseSurface::Gltf(ref g) => g
                .base
                .as_ref()
                .and_then(|b| b.w.first().copied())
                .unwrap_or(1.0),
            _ => 1.0,
        }
    }

    /// The smallest of the surface's lengths (a plane's sides, a radius, a
    /// cylinder's height), world units before the object's scale.
    pub fn smallest_length(&self) -> f64 {
        match *self {
            BaseSurface::Plane { size, .. } => size[0].min(size[1]),
            BaseSurface::Sphere { radius } => radius,
            BaseSurface::Cylinder { radius, height } => radius.min(height),
            BaseSurface::Torus { minor_radius, .. } => minor_radius,
            BaseSurface::Gltf(ref g) => g.base.as_ref().map_or(1.0, |b| b.smallest_length()),
        }
    }

    /// Radius of a sphere about the object origin enclosing the base surface
    /// (relief displacement not included: add `s * max(z0, 1 - z0)`).
    pub fn bounding_radius(&self) -> f64 {
        match *self {
            BaseSurface::Plane { size, .. } => 0.5 * size[0].hypot(size[1]),
            BaseSurface::Sphere { radius } => radius,
            BaseSurface::Cylinder { radius, height } => radius.hypot(0.5 * height),
            BaseSurface::Torus {
                major_radius,
                minor_radius,
            } => major_radius + minor_radius,
            BaseSurface::Gltf(ref g) => g.base.as_ref().map_or(1.0, |b| b.bounding_radius()),
        }
    }

    /// Signed distance of object-space point `p` from the base surface along
    /// its outward normal, where `p` lies over the surface's patch (on the
    /// normal line of a point of it); `None` beyond a plane's or cylinder's
    /// edge, on a sphere's centre or a torus's axis circle. The renderer
    /// asks it whether the eye is inside an object's relief shell.
    pub fn offset_along_normal(&self, p: DVec3) -> Option<f64> {
        match *self {
            BaseSurface::Plane { size, .. } => {
                (p.x.abs() <= 0.5 * size[0] && p.z.abs() <= 0.5 * size[1]).then_some(p.y)
            }
            BaseSurface::Sphere { radius } => {
                let r = p.length();
                (r > 0.0).then_some(r - radius)
            }
            BaseSurface::Cylinder { radius, height } => {
                let r = p.x.hypot(p.z);
                (r > 0.0 && p.y.abs() <= 0.5 * height).then_some(r - radius)
            }
            BaseSurface::Torus {
                major_radius,
                minor_radius,
            } => {
                let rho = p.x.hypot(p.z) - major_radius;
                let d = rho.hypot(p.y);
                (d > 0.0).then_some(d - minor_radius)
            }
            // The renderer's eye-inside-the-shell draws are for planes only.
            BaseSurface::Gltf(_) => None,
        }
    }

    /// The `(kind, params)` pair `asp_surface_eval` takes.
    ///
    /// Packing: plane `(size_x, size_z, ±tile_u, ±tile_v)` with a negative
    /// `tile_u` meaning `mirror_u` and a negative `tile_v` `mirror_v`; sphere `(radius, 0, 0, 0)`; cylinder
    /// `(radius, height, 0, 0)`; torus `(major_radius, minor_radius, 0, 0)`.
    pub fn gpu_params(&self) -> (i32, [f32; 4]) {
        match *self {
            BaseSurface::Plane {
                size,
                tile,
                mirror_u,
                mirror_v,
            } => {
                let tile_u = if mirror_u { -tile[0] } else { tile[0] };
                let tile_v = if mirror_v { -tile[1] } else { tile[1] };
                (
                    GPU_PLANE,
                    [size[0] as f32, size[1] as f32, tile_u as f32, tile_v as f32],
                )
            }
            BaseSurface::Sphere { radius } => (GPU_SPHERE, [radius as f32, 0.0, 0.0, 0.0]),
            BaseSurface::Cylinder { radius, height } => {
                (GPU_CYLINDER, [radius as f32, height as f32, 0.0, 0.0])
            }
            BaseSurface::Torus {
                major_radius,
                minor_radius,
            } => (
                GPU_TORUS,
                [major_radius as f32, minor_radius as f32, 0.0, 0.0],
            ),
            BaseSurface::Gltf(_) => (GPU_MESH, [0.0; 4]),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::gltf::tests::{mid_latitudes, sphere};

    fn all_surfaces() -> Vec<BaseSurface> {
        vec![
            BaseSurface::Plane {
                size: [4.0, 3.0],
                tile: [2.0, 3.0],
                mirror_u: false,
                mirror_v: false,
            },
            BaseSurface::Plane {
                size: [4.0, 3.0],
                tile: [2.0, 0.5],
                mirror_u: true,
                mirror_v: false,
            },
            BaseSurface::Sphere { radius: 1.5 },
            BaseSurface::Cylinder {
                radius: 0.7,
                height: 2.5,
            },
            BaseSurface::Torus {
                major_radius: 2.0,
                minor_radius: 0.6,
            },
        ]
    }

    #[test]
    fn offset_along_normal_inverts_the_normal_line() {
        for s in all_surfaces() {
            let (lo, hi) = s.uv_bounds();
            for &(a, b) in &[(0.13, 0.37), (0.5, 0.5), (0.81, 0.66)] {
                let uv = DVec2::new(lo[0] + a * (hi[0] - lo[0]), lo[1] + b * (hi[1] - lo[1]));
                let sp = s.eval(uv);
                for d in [-0.05, 0.0, 0.02, 0.3] {
                    let got = s.offset_along_normal(sp.p + d * sp.n).unwrap();
                    assert!((got - d).abs() < 1e-12, "{s:?} uv {uv} d {d}: {got}");
                }
            }
        }
        let plane = &all_surfaces()[0];
        assert_eq!(plane.offset_along_normal(DVec3::new(2.5, 0.1, 0.0)), None);
    }

    /// uv samples over the surface's bounds, kept off the sphere's poles
    /// where the frame is singular.
    fn samples(s: &BaseSurface) -> Vec<DVec2> {
        let (lo, hi) = s.uv_bounds();
        let mut out = Vec::new();
        for i in 0..=8 {
            for j in 1..8 {
                let fu = i as f64 / 8.0;
                let fv = j as f64 / 8.0;
                out.push(DVec2::new(
                    lo[0] + fu * (hi[0] - lo[0]),
                    lo[1] + fv * (hi[1] - lo[1]),
                ));
            }
        }
        out
    }

    const H: f64 = 1e-5;

    fn central<F: Fn(DVec2) -> DVec3>(f: F, uv: DVec2, d: DVec2) -> DVec3 {
        (f(uv + d * H) - f(uv - d * H)) / (2.0 * H)
    }

    #[test]
    fn derivatives_match_central_differences_of_p() {
        let mut worst = 0.0_f64;
        for s in all_surfaces() {
            for uv in samples(&s) {
                let e = s.eval(uv);
                let du = central(|x| s.eval(x).p, uv, DVec2::X);
                let dv = central(|x| s.eval(x).p, uv, DVec2::Y);
                let scale = e.pu.length().max(e.pv.length());
                worst = worst
                    .max((du - e.pu).length() / scale)
                    .max((dv - e.pv).length() / scale);
            }
        }
        assert!(worst < 1e-8, "relative derivative error {worst:e}");
    }

    #[test]
    fn normal_is_unit_outward_and_matches_the_handed_cross_product() {
        for s in all_surfaces() {
            for uv in samples(&s) {
                let e = s.eval(uv);
                assert!((e.n.length() - 1.0).abs() < 1e-14, "{s:?} {uv}");
                let from_cross = e.w * e.pu.cross(e.pv).normalize();
                assert!((from_cross - e.n).length() < 1e-12, "{s:?} {uv}");
                // Outward: away from the nearest point of the surface's core
                // (origin, axis or the torus's central ring).
                let core = match s {
                    BaseSurface::Plane { .. } => e.p - DVec3::Y,
                    BaseSurface::Sphere { .. } => DVec3::ZERO,
                    BaseSurface::Cylinder { .. } => DVec3::new(0.0, e.p.y, 0.0),
                    BaseSurface::Torus { major_radius, .. } => {
                        DVec3::new(e.p.x, 0.0, e.p.z).normalize() * major_radius
                    }
                    BaseSurface::Gltf(_) => unreachable!("all_surfaces lists analytic ones"),
                };
                assert!(e.n.dot(e.p - core) > 0.0, "{s:?} {uv}");
            }
        }
    }

    #[test]
    fn bitangent_follows_plus_v_and_frame_is_orthonormal() {
        for s in all_surfaces() {
            for uv in samples(&s) {
                let e = s.eval(uv);
                let (t, b) = (e.tangent(), e.bitangent());
                let pv_perp = e.pv - e.pv.dot(t) * t;
                assert!(b.dot(pv_perp.normalize()) > 1.0 - 1e-12, "{s:?} {uv}");
                assert!(t.dot(b).abs() < 1e-14 && t.dot(e.n).abs() < 1e-14);
            }
        }
    }

    /// Weingarten in the positive-for-convex sign: `dn/du = S(P_u)` and
    /// `dn/dv = S(P_v)`, with S given by `shape` in the (T, B) basis.
    #[test]
    fn shape_matches_finite_differences_of_the_normal() {
        let mut worst = 0.0_f64;
        for s in all_surfaces() {
            for uv in samples(&s) {
                let e = s.eval(uv);
                let (t, b) = (e.tangent(), e.bitangent());
                let [k_tt, k_tb, k_bb] = e.shape;
                let apply = |x: DVec3| {
                    let (a, c) = (x.dot(t), x.dot(b));
                    (k_tt * a + k_tb * c) * t + (k_tb * a + k_bb * c) * b
                };
                let dn_du = central(|x| s.eval(x).n, uv, DVec2::X);
                let dn_dv = central(|x| s.eval(x).n, uv, DVec2::Y);
                let scale = e.pu.length().max(e.pv.length()) * e.shape[2].abs().max(1.0);
                worst = worst
                    .max((dn_du - apply(e.pu)).length() / scale)
                    .max((dn_dv - apply(e.pv)).length() / scale);
            }
        }
        assert!(worst < 1e-8, "Weingarten residual {worst:e}");
    }

    /// Normal curvature along a diagonal tangent, from the second derivative
    /// of P along the uv line whose image has that tangent direction.
    #[test]
    fn normal_curvature_along_a_diagonal_matches_second_differences() {
        let s = BaseSurface::Torus {
            major_radius: 2.0,
            minor_radius: 0.6,
        };
        for uv in samples(&s) {
            let e = s.eval(uv);
            // Direction in uv whose image is (T + B)/sqrt(2): pu, pv are
            // orthogonal here, so step each by the inverse of its length.
            let d = DVec2::new(1.0 / e.pu.length(), 1.0 / e.pv.length());
            let p2 = (s.eval(uv + d * 1e-4).p - 2.0 * e.p + s.eval(uv - d * 1e-4).p) / 1e-8;
            // |dP/dt|² = 2 along d; curvature = -P''·n / |P'|² (convex > 0).
            let k_fd = -p2.dot(e.n) / 2.0;
            let s2 = std::f64::consts::FRAC_1_SQRT_2;
            let k = e.normal_curvature(s2, s2);
            assert!((k - k_fd).abs() < 1e-5, "{uv}: {k} vs {k_fd}");
        }
    }

    #[test]
    fn sphere_closed_forms() {
        let s = BaseSurface::Sphere { radius: 1.5 };
        for uv in samples(&s) {
            let e = s.eval(uv);
            assert!((e.p.length() - 1.5).abs() < 1e-14);
            assert_eq!(e.shape, [1.0 / 1.5, 0.0, 1.0 / 1.5]);
            assert_eq!(e.w, 1.0);
        }
        let e = s.eval(DVec2::new(0.0, 0.5));
        assert!((e.p - DVec3::new(0.0, 0.0, 1.5)).length() < 1e-15);
        assert!((e.tangent() - DVec3::X).length() < 1e-15);
        assert!((e.bitangent() - DVec3::Y).length() < 1e-15);
        let north = s.eval(DVec2::new(0.3, 1.0));
        assert!((north.p - DVec3::new(0.0, 1.5, 0.0)).length() < 1e-15);
    }

    #[test]
    fn torus_closed_forms_and_negative_curvature_inside() {
        let (big, small) = (2.0, 0.6);
        let s = BaseSurface::Torus {
            major_radius: big,
            minor_radius: small,
        };
        let outer = s.eval(DVec2::new(0.1, 0.0));
        assert!((outer.shape[0] - 1.0 / (big + small)).abs() < 1e-15);
        assert!((outer.shape[2] - 1.0 / small).abs() < 1e-15);
        let inner = s.eval(DVec2::new(0.1, 0.5));
        assert!((inner.shape[0] + 1.0 / (big - small)).abs() < 1e-14);
        assert!((inner.p.length() - (big - small)).abs() < 1e-14);
        let gauss = inner.shape[0] * inner.shape[2] - inner.shape[1] * inner.shape[1];
        assert!(
            (gauss + 1.0 / ((big - small) * small)).abs() < 1e-13,
            "{gauss}"
        );
        let top = s.eval(DVec2::new(0.1, 0.25));
        assert!((top.p.y - small).abs() < 1e-15 && top.shape[0].abs() < 1e-15);
    }

    #[test]
    fn plane_frame_and_mirror() {
        let plain = BaseSurface::Plane {
            size: [4.0, 2.0],
            tile: [2.0, 1.0],
            mirror_u: false,
            mirror_v: false,
        };
        let e = plain.eval(DVec2::new(0.0, 0.0));
        assert_eq!(e.p, DVec3::new(-2.0, 0.0, 1.0));
        assert_eq!(e.pu, DVec3::new(2.0, 0.0, 0.0));
        assert_eq!(e.pv, DVec3::new(0.0, 0.0, -2.0));
        assert_eq!(
            (e.w, e.tangent(), e.bitangent()),
            (1.0, DVec3::X, -DVec3::Z)
        );
        assert_eq!(
            plain.eval(DVec2::new(2.0, 1.0)).p,
            DVec3::new(2.0, 0.0, -1.0)
        );

        let mirrored = BaseSurface::Plane {
            size: [4.0, 2.0],
            tile: [2.0, 1.0],
            mirror_u: true,
            mirror_v: false,
        };
        let m = mirrored.eval(DVec2::new(0.0, 0.0));
        assert_eq!(m.p, DVec3::new(2.0, 0.0, 1.0));
        assert_eq!(
            (m.w, m.tangent(), m.bitangent()),
            (-1.0, -DVec3::X, -DVec3::Z)
        );
        assert_eq!(m.n, DVec3::Y);
        assert_eq!(mirrored.handedness(), -1.0);
    }

    #[test]
    fn handedness_matches_eval() {
        for s in all_surfaces() {
            for uv in samples(&s) {
                assert_eq!(s.eval(uv).w, s.handedness());
            }
        }
    }

    #[test]
    fn validate_names_the_key_and_range() {
        for s in all_surfaces() {
            assert_eq!(s.validate(), Ok(()));
        }
        let cases = [
            (
                BaseSurface::Plane {
                    size: [1.0, f64::NAN],
                    tile: [1.0, 1.0],
                    mirror_u: false,
                    mirror_v: false,
                },
                "plane.size[1]",
            ),
            (
                BaseSurface::Plane {
                    size: [1.0, 1.0],
                    tile: [0.0, 1.0],
                    mirror_u: false,
                    mirror_v: false,
                },
                "plane.tile[0]",
            ),
            (
                BaseSurface::Sphere {
                    radius: f64::INFINITY,
                },
                "sphere.radius",
            ),
            (
                BaseSurface::Cylinder {
                    radius: 1.0,
                    height: -2.0,
                },
                "cylinder.height",
            ),
            (
                BaseSurface::Torus {
                    major_radius: 1.0,
                    minor_radius: 1.0,
                },
                "torus.minor_radius",
            ),
        ];
        for (s, key) in cases {
            let err = s.validate().unwrap_err();
            let SurfaceError::OutOfRange { key: got, .. } = &err;
            assert_eq!(*got, key);
            assert!(err.to_string().starts_with(key), "{err}");
        }
        let msg = BaseSurface::Torus {
            major_radius: 1.0,
            minor_radius: 1.5,
        }
        .validate()
        .unwrap_err()
        .to_string();
        assert_eq!(
            msg,
            "torus.minor_radius = 1.5 is out of range: must be finite and in (0, major_radius)"
        );
    }

    #[test]
    fn gpu_params_packing() {
        let mirrored = BaseSurface::Plane {
            size: [4.0, 3.0],
            tile: [2.0, 0.5],
            mirror_u: true,
            mirror_v: false,
        };
        assert_eq!(mirrored.gpu_params(), (GPU_PLANE, [4.0, 3.0, -2.0, 0.5]));
        let torus = BaseSurface::Torus {
            major_radius: 2.0,
            minor_radius: 0.6,
        };
        assert_eq!(torus.gpu_params(), (GPU_TORUS, [2.0, 0.6, 0.0, 0.0]));
        let cyl = BaseSurface::Cylinder {
            radius: 0.7,
            height: 2.5,
        };
        assert_eq!(cyl.gpu_params(), (GPU_CYLINDER, [0.7, 2.5, 0.0, 0.0]));
        assert_eq!(
            BaseSurface::Sphere { radius: 1.5 }.gpu_params(),
            (GPU_SPHERE, [1.5, 0.0, 0.0, 0.0])
        );
    }

    #[test]
    fn scene_syntax_round_trips_and_rejects_unknown_keys() {
        let plane: BaseSurface = toml::from_str("kind = \"plane\"\nsize = [4.0, 2.0]\n").unwrap();
        assert_eq!(
            plane,
            BaseSurface::Plane {
                size: [4.0, 2.0],
                tile: [1.0, 1.0],
                mirror_u: false,
                mirror_v: false,
            }
        );
        let torus: BaseSurface =
            toml::from_str("kind = \"torus\"\nmajor_radius = 2.0\nminor_radius = 0.5\n").unwrap();
        let text = toml::to_string(&torus).unwrap();
        assert_eq!(toml::from_str::<BaseSurface>(&text).unwrap(), torus);
        let bad = toml::from_str::<BaseSurface>("kind = \"sphere\"\nradius = 1.0\nradus = 2.0\n");
        assert!(bad.unwrap_err().to_string().contains("radus"));
    }

    const GLSL_TWIN: &str = include_str!("../../glsl/common/surface.glsl");

    /// The include compiles for Vulkan 1.3, twice in one unit (include guard).
    #[test]
    fn glsl_twin_compiles() {
        let source = "#version 460\n\
            #include \"common/surface.glsl\"\n\
            #include \"common/surface.glsl\"\n\
            layout(push_constant) uniform Push { vec4 params; int kind; } pc;\n\
            layout(location = 0) in vec2 uv;\n\
            layout(location = 0) out vec3 frame;\n\
            void main() {\n\
                AspSurfacePoint s = asp_surface_eval(pc.kind, pc.params, uv);\n\
                frame = s.n + s.pu + s.pv + s.shape + vec3(s.w);\n\
                gl_Position = vec4(s.p, 1.0);\n\
            }\n";
        let compiler = shaderc::Compiler::new().unwrap();
        let mut options = shaderc::CompileOptions::new().unwrap();
        options.set_target_env(
            shaderc::TargetEnv::Vulkan,
            shaderc::EnvVersion::Vulkan1_3 as u32,
        );
        options.set_warnings_as_errors();
        options.set_include_callback(|name, _, _, _| {
            assert_eq!(name, "common/surface.glsl");
            Ok(shaderc::ResolvedInclude {
                resolved_name: name.to_string(),
                content: GLSL_TWIN.to_string(),
            })
        });
        let spirv = compiler
            .compile_into_spirv(
                source,
                shaderc::ShaderKind::Vertex,
                "surface_twin.vert",
                "main",
                Some(&options),
            )
            .unwrap();
        assert_eq!(spirv.get_num_warnings(), 0);
        assert_eq!(spirv.as_binary()[0], 0x0723_0203, "SPIR-V magic");
    }

    #[test]
    fn bounds_and_closure() {
        let plane = &all_surfaces()[0];
        assert_eq!(plane.uv_bounds(), ([0.0, 0.0], [2.0, 3.0]));
        assert!(!plane.closed_u() && !plane.closed_v());
        assert!((plane.bounding_radius() - 2.5).abs() < 1e-15);
        let torus = &all_surfaces()[4];
        assert!(torus.closed_u() && torus.closed_v());
        assert_eq!(torus.bounding_radius(), 2.6);
        let cyl = &all_surfaces()[3];
        assert!(cyl.closed_u() && !cyl.closed_v());
        // Every sampled point lies inside the bounding sphere.
        for s in all_surfaces() {
            for uv in samples(&s) {
                assert!(s.eval(uv).p.length() <= s.bounding_radius() + 1e-12);
            }
        }
    }

    // The exported glTF sphere against the analytic sphere it samples.
    #[test]
    fn the_exported_sphere_lies_on_the_analytic_sphere_at_its_uv() {
        let b = sphere();
        assert_eq!(b.tangents, crate::scene::gltf::TangentSource::Mikktspace);
        let analytic = BaseSurface::Sphere { radius: 1.0 };
        let mut worst = 0.0_f64;
        for i in 0..b.positions.len() {
            worst = worst.max((analytic.eval(b.uvs[i]).p - b.positions[i]).length());
        }
        // f32 positions and uvs.
        assert!(worst < 1e-6, "{worst:e}");
    }

    /// MikkTSpace's T against the analytic `normalize(P_u)` at the vertex's
    /// uv, away from the poles (|latitude| < 60 degrees). Each triangle's
    /// own P_u runs along its chord of the latitude ring, pi / 64 = 2.81
    /// degrees off the tangent at its corners; the two sides' chords cancel
    /// (measured: 1.4e-5 degrees). Without pooling the seam's two vertex
    /// columns, each saw one side only: 2.34 degrees and |P_u| 5.2 % off.
    #[test]
    fn mikktspace_tangents_follow_the_analytic_pu_within_a_hundredth_of_a_degree() {
        let b = sphere();
        let analytic = BaseSurface::Sphere { radius: 1.0 };
        let mut worst = 0.0_f64;
        for i in mid_latitudes(&b) {
            let t = b.pu[i].normalize();
            let a = analytic.eval(b.uvs[i]).tangent();
            worst = worst.max(t.dot(a).clamp(-1.0, 1.0).acos().to_degrees());
            assert_eq!(b.w[i], 1.0);
        }
        assert!(worst < 0.01, "largest angle {worst} degrees");
        // |P_u| is the mean of the corner triangles' uv Jacobians, whose
        // chords sit on the latitude rings above and below: 2 pi cos(lat)
        // within 1 % (measured 0.40 %).
        let mut off = 0.0_f64;
        for i in mid_latitudes(&b) {
            let want = analytic.eval(b.uvs[i]).pu.length();
            off = off.max((b.pu[i].length() / want - 1.0).abs());
        }
        assert!(off < 0.01, "|P_u| off by {off}");
    }
}
