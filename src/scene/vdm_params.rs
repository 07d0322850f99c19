//! A table's parameters from a height map and a request: the one place
//! where `asperity vdm build`'s flags and a `vdm` material's tunables
//! (src/render/vdm.rs) become a texel grid and [`VdmParams`]. The two ask
//! differently (a texel size given or taken from a scene surface, a default
//! curvature range or the objects' own, k refused or cut to the rank); the
//! request says which, and the arithmetic is shared.

use std::f64::consts::{PI, TAU};

use crate::scene::surface::BaseSurface;
use crate::scene::vdm::world_per_texel;
use crate::surface::vdm::{CurvatureRange, VdmParams, downsample, downsample_factor};
use crate::surface::{AddressMode, HeightMap};

/// The world size of a texel.
#[derive(Clone, Debug, PartialEq)]
pub enum TexelSize {
    /// Each texel of the input map is this wide; a table texel spans the
    /// box filter's factor of them.
    Input(f64),
    /// The map covers this surface (at this uniform object scale) once per
    /// tile: a texel is the square root of its world area
    /// ([`world_per_texel`]), 1 where that is not a finite number > 0.
    Surface(BaseSurface, f64),
}

/// What the curvature samples cover, in table texel units.
#[derive(Clone, Debug, PartialEq)]
pub enum CurvatureSpan {
    /// `[min, max]` as given (widened to contain 0).
    Range(f64, f64),
    /// `±min(2π/W, 1/(5S))`: a sphere carrying one tile round its equator,
    /// with the shell at most a fifth of the radius of curvature (the grid
    /// may reach twice it on one side, within the 1/2 validation allows).
    /// `asperity vdm build`'s default.
    OneTile,
    /// Every curvature the shader computes along a view over these
    /// `(surface, uniform object scale)` objects ([`texel_curvature_range`]).
    Surfaces(Vec<(BaseSurface, f64)>),
}

/// What a table is asked for, before the map is fitted to it.
#[derive(Clone, Debug, PartialEq)]
pub struct VdmRequest {
    /// `s`, world units.
    pub height_scale: f64,
    /// Address mode of the height map (rays wrap or clamp by it).
    pub address: AddressMode,
    /// How the world size of a texel is given.
    pub texel: TexelSize,
    /// The longest side of the table's texel grid: a larger map is
    /// box-filtered down by the smallest integer factor that fits.
    pub max_side: u32,
    /// Also filter down until `S` is at most this many table texels (a
    /// deeper slab makes every traced ray cross more cells).
    pub max_scale_texels: Option<f64>,
    /// `Nθ`, polar-angle samples (1..=64).
    pub theta_samples: u32,
    /// `Nφ`, azimuth samples (1..=256).
    pub phi_samples: u32,
    /// Curvature samples (1..=64; 1 gives the `c = 0` layer only).
    pub curvature_samples: u32,
    /// What the curvature samples cover.
    pub curvatures: CurvatureSpan,
    /// Cut the curvature samples to `S |c| <= max_bend`.
    pub max_bend: Option<f64>,
    /// Depth eigen-functions (1..=16; cut to the rank with `fit_rank`).
    pub k: u32,
    /// Max-view-angle eigen-functions (1..=16; cut to the rank with `fit_rank`).
    pub k_mvm: u32,
    /// Cut `k` and `k_mvm` to the table's rank; otherwise
    /// [`VdmParams::validate`] refuses a value over it.
    pub fit_rank: bool,
}

/// Why a table's grid is smaller than its map.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DownsampleReason {
    /// [`VdmRequest::max_side`].
    MaxSide,
    /// [`VdmRequest::max_scale_texels`].
    HeightScale,
}

/// A map's size fitted to a request, before any texel is read: the grid
/// the table is built on and its parameters.
#[derive(Clone, Debug, PartialEq)]
pub struct VdmFitPlan {
    /// The longest side handed to [`downsample`].
    pub max_side: u32,
    /// The table's texel grid.
    pub table: (u32, u32),
    /// The box filter's integer factor (1: the map itself).
    pub factor: u32,
    /// Why the grid is smaller than the map (`None` when `factor` is 1).
    pub reason: Option<DownsampleReason>,
    /// The table's parameters on that grid (texel size and curvatures in its units).
    pub params: VdmParams,
    /// The curvature range was cut to [`VdmRequest::max_bend`].
    pub curvature_cut: bool,
}

/// A map fitted to a request: the grid the table is built on and its
/// parameters.
#[derive(Clone, Debug)]
pub struct VdmFit {
    /// The map the table is built from: the input, or its box-filtered copy.
    pub map: HeightMap,
    /// The box filter's integer factor (1: the map itself).
    pub factor: u32,
    /// Why the map was filtered down (`None` when `factor` is 1).
    pub reason: Option<DownsampleReason>,
    /// The table's parameters on `map`'s grid.
    pub params: VdmParams,
    /// The curvature range was cut to [`VdmRequest::max_bend`].
    pub curvature_cut: bool,
}

impl VdmParams {
    /// Fits `map` to `request`: the table's grid (the map box-filtered as
    /// [`VdmParams::fit`] says), the world size of its texels, its
    /// curvature samples and its `k`s.
    pub fn for_map(map: &HeightMap, request: &VdmRequest) -> VdmFit {
        let plan = VdmParams::fit((map.width(), map.height()), request);
        let (table_map, factor) = downsample(map, plan.max_side);
        debug_assert_eq!(factor, plan.factor);
        VdmFit {
            map: table_map,
            factor,
            reason: plan.reason,
            params: plan.params,
            curvature_cut: plan.curvature_cut,
        }
    }

    /// Fits a `size` map to `request` from its size alone.
    pub fn fit(size: (u32, u32), request: &VdmRequest) -> VdmFitPlan {
        let r = request;
        let side = size.0.max(size.1);
        let by_scale = match r.max_scale_texels {
            Some(max_s) => {
                let full_wpt = match &r.texel {
                    TexelSize::Input(w) => *w,
                    TexelSize::Surface(surface, scale) => {
                        world_per_texel(surface, *scale, size.0, size.1)
                    }
                };
                let full_s = if full_wpt > 0.0 && full_wpt.is_finite() {
                    r.height_scale / full_wpt
                } else {
                    0.0
                };
                (full_s / max_s).ceil().max(1.0).min(f64::from(side)) as u32
            }
            None => 1,
        };
        let max_side = r.max_side.max(1);
        let fitted_side = max_side.min(side / by_scale).max(1);
        let factor = downsample_factor(size, fitted_side);
        let reason = if factor == 1 {
            None
        } else if side.div_ceil(max_side) >= by_scale {
            Some(DownsampleReason::MaxSide)
        } else {
            Some(DownsampleReason::HeightScale)
        };
        let (width, height) = (size.0.div_ceil(factor), size.1.div_ceil(factor));
        let wpt = match &r.texel {
            TexelSize::Input(w) => w * f64::from(factor),
            TexelSize::Surface(surface, scale) => {
                let w = world_per_texel(surface, *scale, width, height);
                if w.is_finite() && w > 0.0 { w } else { 1.0 }
            }
        };
        let mut params = VdmParams::new(r.height_scale, wpt);
        params.address = r.address;
        params.theta_samples = r.theta_samples;
        params.phi_samples = r.phi_samples;
        let s_tex = params.scale_texels();
        let count = r.curvature_samples;
        let (lo, hi) = match &r.curvatures {
            CurvatureSpan::Range(lo, hi) => (*lo, *hi),
            CurvatureSpan::OneTile => {
                let c = (TAU / f64::from(width)).min(0.2 / s_tex);
                (-c, c)
            }
            CurvatureSpan::Surfaces(objects) => texel_curvature_range(objects, width, height, wpt),
        };
        let mut curvatures = CurvatureRange::covering(lo, hi, count);
        let mut curvature_cut = false;
        if let Some(max_bend) = r.max_bend {
            let bend = s_tex * curvatures.min().abs().max(curvatures.max().abs());
            if bend > max_bend {
                let limit = max_bend / s_tex;
                curvatures = CurvatureRange::covering(lo.max(-limit), hi.min(limit), count);
                // The grid may overshoot one side; scale the step back within.
                let reach = curvatures.min().abs().max(curvatures.max().abs());
                if reach * s_tex > max_bend && reach > 0.0 {
                    curvatures.step *= max_bend / (reach * s_tex);
                }
                curvature_cut = true;
            }
        }
        params.curvatures = curvatures;
        (params.k, params.k_mvm) = if r.fit_rank {
            let rows = u64::from(width) * u64::from(height);
            let fit =
                |k: u32, columns: usize| u64::from(k).min(rows).min(columns as u64).max(1) as u32;
            (
                fit(r.k, params.columns()),
                fit(r.k_mvm, params.mvm_columns()),
            )
        } else {
            (r.k, r.k_mvm)
        };
        VdmFitPlan {
            max_side: fitted_side,
            table: (width, height),
            factor,
            reason,
            params,
            curvature_cut,
        }
    }
}

/// The range of the curvature the shader computes along a view, in table
/// texel units: `c = kappa / (w_t alpha^2)` with `kappa = II(t, t)` the
/// normal curvature along the unit tangent `t` and `alpha` the table texels
/// per world unit along it (`w_t` the table's texel size). On a non-square
/// texel footprint (a square map on a sphere: twice as wide as tall at the
/// equator) it spreads well beyond `kappa w_t`, so the range is sampled over
/// each surface (16 x 16 uv, poles excluded, 32 directions) rather than taken
/// from the principal curvatures alone.
pub fn texel_curvature_range(
    objects: &[(BaseSurface, f64)],
    width: u32,
    height: u32,
    world_per_texel: f64,
) -> (f64, f64) {
    let mut range = (0.0f64, 0.0f64);
    for (surface, scale) in objects {
        if matches!(surface, BaseSurface::Plane { .. }) || !(scale.is_finite() && *scale > 0.0) {
            continue;
        }
        let (lo, hi) = surface.uv_bounds();
        for i in 0..16 {
            for j in 0..16 {
                let u = lo[0] + (hi[0] - lo[0]) * (f64::from(i) + 0.5) / 16.0;
                let v = lo[1] + (hi[1] - lo[1]) * (0.05 + 0.9 * (f64::from(j) + 0.5) / 16.0);
                let p = surface.eval(glam::DVec2::new(u, v));
                let au = p.pu.length() * scale / f64::from(width);
                let av = p.pv.length() * scale / f64::from(height);
                if au.is_nan() || av.is_nan() || au <= 0.0 || av <= 0.0 {
                    continue;
                }
                let (t, b) = (p.tangent(), p.bitangent());
                for k in 0..32 {
                    let psi = f64::from(k) * PI / 32.0;
                    let dir = psi.cos() * t + psi.sin() * b;
                    let kappa = p.normal_curvature(psi.cos(), psi.sin()) / scale;
                    // Texel offsets of the world tangent `dir`: through the
                    // inverse Jacobian (P_u, P_v need not be orthogonal).
                    let (pu, pv) = (p.pu * scale, p.pv * scale);
                    let (guu, guv, gvv) = (pu.dot(pu), pu.dot(pv), pv.dot(pv));
                    let det = guu * gvv - guv * guv;
                    if det.is_nan() || det <= 0.0 {
                        continue;
                    }
                    let (xu, xv) = (dir.dot(pu), dir.dot(pv));
                    let du = (gvv * xu - guv * xv) / det;
                    let dv = (guu * xv - guv * xu) / det;
                    let alpha2 = (du * f64::from(width)).powi(2) + (dv * f64::from(height)).powi(2);
                    let c = kappa / (world_per_texel * alpha2);
                    if c.is_finite() {
                        range = (range.0.min(c), range.1.max(c));
                    }
                }
            }
        }
    }
    range
}
