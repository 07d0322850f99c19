//! What a VDM table needs from the base surfaces it is drawn on: their
//! normal curvatures and the world size of one texel. The table itself
//! ([`crate::surface::vdm`]) knows only texel units; these bring a scene's
//! geometry into them. `CurvatureRange::from_surfaces` is defined here, next
//! to the curvatures it reads.

use std::f64::consts::{PI, TAU};

use crate::scene::surface::BaseSurface;
use crate::surface::vdm::CurvatureRange;

impl CurvatureRange {
    /// The range the scene's surfaces need: every normal curvature of each
    /// `(surface, object scale)` ([`world_curvature_range`]) in texel units
    /// of `world_per_texel`, on `count` samples ([`CurvatureRange::covering`]).
    pub fn from_surfaces(
        surfaces: &[(BaseSurface, f64)],
        world_per_texel: f64,
        count: u32,
    ) -> CurvatureRange {
        let (lo, hi) = world_curvature_range(surfaces);
        CurvatureRange::covering(lo * world_per_texel, hi * world_per_texel, count)
    }
}

/// The smallest and largest normal curvature (world units, positive convex)
/// over the given surfaces, each `(surface, uniform object scale)`; every
/// normal curvature lies between the principal ones, so these are exact:
/// plane 0, sphere `1/r`, cylinder `[0, 1/r]`, torus `[-1/(R - r), 1/r]`
/// (the inner equator is saddle-shaped).
pub fn world_curvature_range(surfaces: &[(BaseSurface, f64)]) -> (f64, f64) {
    let mut range = (0.0f64, 0.0f64);
    for (surface, scale) in surfaces {
        let (lo, hi) = match *surface {
            BaseSurface::Plane { .. } => (0.0, 0.0),
            BaseSurface::Sphere { radius } => (1.0 / radius, 1.0 / radius),
            BaseSurface::Cylinder { radius, .. } => (0.0, 1.0 / radius),
            BaseSurface::Torus {
                major_radius,
                minor_radius,
            } => (-1.0 / (major_radius - minor_radius), 1.0 / minor_radius),
            // The fitted per-vertex principal curvatures' extremes.
            BaseSurface::Gltf(ref g) => g.base.as_ref().map_or((0.0, 0.0), |b| b.curvature_range()),
        };
        if scale.is_finite() && *scale > 0.0 && lo.is_finite() && hi.is_finite() {
            range = (range.0.min(lo / scale), range.1.max(hi / scale));
        }
    }
    range
}

/// The local world size of one texel of a `width x height` map on
/// `surface` at uniform object scale `scale`: the square root of the world
/// area per texel (tiles included on the plane).
pub fn world_per_texel(surface: &BaseSurface, scale: f64, width: u32, height: u32) -> f64 {
    let area = match *surface {
        BaseSurface::Plane { size, tile, .. } => size[0] * size[1] / (tile[0] * tile[1]),
        BaseSurface::Sphere { radius } => 4.0 * PI * radius * radius,
        BaseSurface::Cylinder { radius, height } => TAU * radius * height,
        BaseSurface::Torus {
            major_radius,
            minor_radius,
        } => 4.0 * PI * PI * major_radius * minor_radius,
        BaseSurface::Gltf(ref g) => g.base.as_ref().map_or(1.0, |b| b.area()),
    };
    scale * (area / (f64::from(width) * f64::from(height))).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::surface::HeightMap;
    use crate::surface::vdm::{BuildOptions, VdmParams, build};

    const N: u32 = 32;

    fn bricks() -> HeightMap {
        // bricks-plane's bricks at 32 texels.
        crate::surface::generators::fixtures::bricks(N)
    }

    fn cobbles() -> HeightMap {
        crate::surface::generators::fixtures::cobbles(N)
    }

    /// bricks-plane and cobble-sphere geometry with 32-texel maps.
    fn scene_params(map_surface: &BaseSurface, s_world: f64) -> VdmParams {
        let wpt = world_per_texel(map_surface, 1.0, N, N);
        VdmParams {
            theta_samples: 4,
            phi_samples: 16,
            curvatures: CurvatureRange::from_surfaces(&[(map_surface.clone(), 1.0)], wpt, 4),
            ..VdmParams::new(s_world, wpt)
        }
    }

    #[test]
    fn default_k_meets_the_error_budget() {
        let plane = BaseSurface::Plane {
            size: [2.0, 2.0],
            tile: [2.0, 2.0],
            mirror_u: false,
            mirror_v: false,
        };
        let mut bricks_p = scene_params(&plane, 0.04);
        // The plane needs no curvature: take cobble-sphere's so that four
        // layers are exercised (the wall wrapped on a unit sphere).
        let sphere = BaseSurface::Sphere { radius: 1.0 };
        bricks_p.curvatures =
            CurvatureRange::from_surfaces(&[(sphere.clone(), 1.0)], bricks_p.world_per_texel, 4);
        let cobble_p = scene_params(&sphere, 0.03);
        for (name, map, p) in [
            ("bricks", bricks(), bricks_p),
            ("cobbles", cobbles(), cobble_p),
        ] {
            let table = build(&map, &p, &BuildOptions::default()).unwrap();
            let st = &table.stats;
            println!(
                "{name}: S = {:.3} texels, c = {:?}, misses {:.3}, f32 {:?}, f16 {:?}",
                p.scale_texels(),
                p.curvatures.values(),
                st.miss_fraction,
                st.f32,
                st.f16
            );
            // Measured (k = 8, k_mvm = 4, f16): bricks S = 1.28 p95 0.345 texel,
            // no disagreement; cobbles S = 0.27 p95 0.120, disagreement 0.15 %.
            assert!(st.f16.depth.p95 <= 0.5, "{name}: {:?}", st.f16);
            assert!(st.f16.hit_miss_disagreement <= 0.01, "{name}: {:?}", st.f16);
        }
    }

    #[test]
    fn curvature_range_from_surfaces() {
        let torus = BaseSurface::Torus {
            major_radius: 1.0,
            minor_radius: 0.4,
        };
        let sphere = BaseSurface::Sphere { radius: 0.5 };
        let (lo, hi) = world_curvature_range(&[(torus.clone(), 2.0), (sphere.clone(), 1.0)]);
        assert!((lo + 1.0 / (0.6 * 2.0)).abs() < 1e-12 && (hi - 2.0).abs() < 1e-12);
        let r = CurvatureRange::from_surfaces(&[(torus, 2.0), (sphere, 1.0)], 0.01, 16);
        let v = r.values();
        assert_eq!(v[r.zero_index as usize], 0.0);
        assert!(r.min() <= lo * 0.01 && r.max() >= hi * 0.01, "{v:?}");
        assert!(r.min() < 0.0);
        // Convex only still gets one layer below zero.
        let r =
            CurvatureRange::from_surfaces(&[(BaseSurface::Sphere { radius: 1.0 }, 1.0)], 0.1, 4);
        assert_eq!(r.zero_index, 1);
        assert!((r.max() - 0.1).abs() < 1e-15 && r.min() < 0.0);
        // Planes need one layer.
        let plane = BaseSurface::Plane {
            size: [1.0, 1.0],
            tile: [1.0, 1.0],
            mirror_u: false,
            mirror_v: false,
        };
        assert_eq!(
            CurvatureRange::from_surfaces(&[(plane.clone(), 1.0)], 0.1, 8),
            CurvatureRange::zero()
        );
        assert!((world_per_texel(&plane, 2.0, 4, 4) - 0.5).abs() < 1e-15);
        let (c0, c1, f) = r.locate(0.025);
        assert_eq!((c0, c1), (1, 2));
        assert!((f - 0.5).abs() < 1e-12);
    }
}
