//! View-dependent displacement mapping (Wang, Wang, Tong, Lin, Hu, Guo &
//! Shum 2003), part 2: the per-pixel renderer over the precomputed table of
//! [`crate::surface::vdm`] (built, cached and uploaded by
//! `render::vdm` only for a scene that draws a `vdm` material).
//!
//! Per fragment (`glsl/vdm/main.frag`): the ray `-V` is taken into the
//! table's texel space with the uv Jacobian (tangent texels of the table's
//! grid, depth in units of its texel), giving `(θ_V, φ_V)`; the curvature
//! along the view is the second fundamental form `II(v̂, v̂)` of the unit
//! tangent-plane view direction from the interpolated shape operator (the
//! survey's equation (6) by Euler's theorem, without the sign ambiguity of
//! interpolated principal directions; [`view_curvature`] and
//! [`view_curvature_principal`] are checked against each other below), the
//! mean curvature where `1 - (V·N)^2 < 1e-6`, converted to table texel units
//! along the view. The depth `d` and the max-view angle are reconstructed
//! from the compressed factors with interpolation in x, y (bilinear over
//! texel centres), θ, φ (bilinear over samples) and c (linear between the two
//! curvature layers). `θ_V >= θ_max`: a miss, discarded (the silhouette:
//! status background/miss in the analysis target). A hit lands on
//! `uv0 + σ(d) (cos φ, sin φ)` (σ the arc length of the table's curvature
//! model) and is shaded there; with `shadows` each light is tested by a
//! second lookup from the point where the light ray through the landed point
//! meets the reference surface.
//!
//! Grazing: `V·N` below `1/64` is clamped to `1/64` (status clamped), the
//! family's clamp, so the tangent offset stays below `64 s`; `d` is clamped
//! to the ray's reach of the slab's bottom. Degenerate frames fall back like
//! the marching family (no offset, base normal, status no-tangent).

use super::{
    ErrorBound, MapKind, ParamBinding, ParamKind, ParamSpec, Processing, STANDARD_ANALYSIS, Stages,
    TechniqueInfo,
};

/// The table's defaults, shared by the renderer's tunables and
/// `asperity vdm build`'s flags, so a plain `vdm build` makes the table a
/// render would.
pub const DEFAULT_THETA_SAMPLES: u32 = 8;
/// Azimuth samples (the paper's 32).
pub const DEFAULT_PHI_SAMPLES: u32 = 32;
/// Curvature samples.
pub const DEFAULT_CURVATURES: u32 = 4;
/// Eigen-functions of the depth.
pub const DEFAULT_K: u32 = 8;
/// Eigen-functions of the max-view-angle map.
pub const DEFAULT_K_MVM: u32 = 8;
/// Longest side of the table's texel grid.
pub const DEFAULT_TABLE_SIZE: u32 = 64;

/// The `vdm` registry entry: per-pixel, view-dependent, sampling the
/// [`super::DerivedMapKind::VdmTable`].
pub static INFO: TechniqueInfo = TechniqueInfo {
    name: "vdm",
    summary: "view-dependent displacement mapping: a lookup in the precomputed 5D table d(x, y, θ, φ, c)",
    source: "survey: view-dependent displacement mapping (Wang et al. 2003), equation (6)",
    processing: Processing::PerPixel,
    view_dependent: true,
    maps: &[MapKind::Displacement],
    params: &[
        ParamSpec {
            name: "theta_samples",
            kind: ParamKind::Int { min: 1, max: 32 },
            default: DEFAULT_THETA_SAMPLES as f64,
            binding: ParamBinding::Host,
            doc: "polar-angle samples of the table (the paper's 8)",
        },
        ParamSpec {
            name: "phi_samples",
            kind: ParamKind::Int { min: 4, max: 128 },
            default: DEFAULT_PHI_SAMPLES as f64,
            binding: ParamBinding::Host,
            doc: "azimuth samples of the table (the paper's 32)",
        },
        ParamSpec {
            name: "curvatures",
            kind: ParamKind::Int { min: 1, max: 16 },
            default: DEFAULT_CURVATURES as f64,
            binding: ParamBinding::Host,
            doc: "curvature samples covering the curvatures along the view on the material's surfaces, in table texel units (one layer, c = 0, on planes whatever is set)",
        },
        ParamSpec {
            name: "k",
            kind: ParamKind::Int { min: 1, max: 16 },
            default: DEFAULT_K as f64,
            binding: ParamBinding::Host,
            doc: "eigen-functions of the depth (cut to the table's rank)",
        },
        ParamSpec {
            name: "k_mvm",
            kind: ParamKind::Int { min: 1, max: 16 },
            default: DEFAULT_K_MVM as f64,
            binding: ParamBinding::Host,
            doc: "eigen-functions of the max-view-angle map (cut to its rank; 8: the silhouettes need more than the paper's 4 at a 64x64 grid)",
        },
        ParamSpec {
            name: "table_size",
            kind: ParamKind::Int { min: 1, max: 256 },
            default: DEFAULT_TABLE_SIZE as f64,
            binding: ParamBinding::Host,
            doc: "longest side of the table's texel grid: a larger height map is box-filtered down by an integer factor (further, until S <= 16 table texels: --explain then says table_size was overridden, with S on the grid asked for and on the one built)",
        },
        ParamSpec {
            name: "shading",
            kind: ParamKind::Int { min: 0, max: 1 },
            default: 1.0,
            binding: ParamBinding::Specialization(0),
            doc: "shading normal at the landed uv: 0 the bilinear patch's gradient normal, 1 the derived normal map's filter (as the ground truth shades)",
        },
        ParamSpec {
            name: "curvature",
            kind: ParamKind::Bool,
            default: 1.0,
            binding: ParamBinding::Specialization(1),
            doc: "use the curvature along the view; false forces c = 0 (the plane's layer: no silhouettes), the ablation",
        },
        ParamSpec {
            name: "shadows",
            kind: ParamKind::Bool,
            default: 0.0,
            binding: ParamBinding::Specialization(10),
            doc: "self-shadowing per light by a second table lookup from where the light ray through the landed point meets the reference surface",
        },
        ParamSpec {
            name: "shadow_bias",
            kind: ParamKind::Float { min: 0.0, max: 8.0 },
            default: 2.0,
            binding: ParamBinding::Uniform(0),
            doc: "shadows: a light is blocked where the second lookup hits more than shadow_bias table texels plus shadow_bias x 10 % of the way before the landed point (the table's reconstruction error)",
        },
        ParamSpec {
            name: "depth_offset",
            kind: ParamKind::Bool,
            default: 0.0,
            binding: ParamBinding::Specialization(11),
            doc: "pixel depth offset: gl_FragDepth from the landed point (declared depth_greater)",
        },
    ],
    stages: Stages {
        vertex: "vdm/main.vert",
        tess_control: None,
        tess_evaluation: None,
        fragment: "vdm/main.frag",
    },
    features: &[],
    analysis: STANDARD_ANALYSIS,
    rides_shell: true,
    marches_from_inside: false,
    passes: &[],
    base_mesh: super::BaseMesh::Scene,
    derived: &[super::DerivedMapKind::VdmTable],
    derived_if: &[],
    accumulation: None,
    error_bound: ErrorBound::None,
};

/// Below this `1 - (V·N)^2` the view has no tangent direction: the mean
/// curvature is used (the threshold, also in the shader).
pub const NORMAL_VIEW_EPS: f64 = 1e-6;

/// The curvature along the view as the shader computes it: the second
/// fundamental form `II(v̂, v̂) = a² k_TT + 2ab k_TB + b² k_BB` of the unit
/// tangent-plane direction `v̂ = a T + b B` of `v` (any length; `t`, `b_`,
/// `n` the orthonormal frame), or the mean curvature `(k_TT + k_BB) / 2`
/// where `1 - (v̂·n)^2 < 1e-6`. Positive convex, as `shape`.
pub fn view_curvature(
    shape: [f64; 3],
    t: glam::DVec3,
    b: glam::DVec3,
    n: glam::DVec3,
    v: glam::DVec3,
) -> f64 {
    let v = v.normalize();
    let vn = v.dot(n);
    let [ktt, ktb, kbb] = shape;
    if 1.0 - vn * vn < NORMAL_VIEW_EPS {
        return 0.5 * (ktt + kbb);
    }
    let tangent = v - vn * n;
    let (x, y) = (tangent.dot(t), tangent.dot(b));
    let len2 = x * x + y * y;
    (x * x * ktt + 2.0 * x * y * ktb + y * y * kbb) / len2
}

/// The principal curvatures `(c_max, c_min)` and their unit directions (in
/// the `(T, B)` basis) of the shape operator `(k_TT, k_TB, k_BB)`.
pub fn principal(shape: [f64; 3]) -> ((f64, [f64; 2]), (f64, [f64; 2])) {
    let [a, b, c] = shape;
    let mean = 0.5 * (a + c);
    let r = (0.25 * (a - c) * (a - c) + b * b).sqrt();
    // The eigenvector of the larger eigenvalue: angle 0.5 atan2(2b, a - c).
    let ang = 0.5 * (2.0 * b).atan2(a - c);
    let (s, co) = ang.sin_cos();
    ((mean + r, [co, s]), (mean - r, [-s, co]))
}

/// The survey's equation (6): `c_V = (c_max (V·C_max)² + c_min (V·C_min)²) /
/// (1 - (V·N)²)` with the principal directions `C_max`, `C_min` as world
/// vectors; the mean curvature where `1 - (V·N)² < 1e-6`.
pub fn view_curvature_principal(
    shape: [f64; 3],
    t: glam::DVec3,
    b: glam::DVec3,
    n: glam::DVec3,
    v: glam::DVec3,
) -> f64 {
    let v = v.normalize();
    let vn = v.dot(n);
    let ((c_max, d_max), (c_min, d_min)) = principal(shape);
    if 1.0 - vn * vn < NORMAL_VIEW_EPS {
        return 0.5 * (c_max + c_min);
    }
    let cmax = d_max[0] * t + d_max[1] * b;
    let cmin = d_min[0] * t + d_min[1] * b;
    (c_max * v.dot(cmax).powi(2) + c_min * v.dot(cmin).powi(2)) / (1.0 - vn * vn)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::surface::BaseSurface;
    use glam::{DVec2, DVec3};

    /// On every analytic surface, at many points and view directions, the
    /// second fundamental form and equation (6) agree (and both bound the
    /// principal curvatures).
    #[test]
    fn second_fundamental_form_agrees_with_equation_6_on_the_analytic_surfaces() {
        let surfaces = [
            BaseSurface::Plane {
                size: [2.0, 3.0],
                tile: [2.0, 1.0],
                mirror_u: true,
                mirror_v: false,
            },
            BaseSurface::Sphere { radius: 1.5 },
            BaseSurface::Cylinder {
                radius: 0.7,
                height: 2.0,
            },
            BaseSurface::Torus {
                major_radius: 2.0,
                minor_radius: 0.6,
            },
        ];
        let mut checked = 0;
        let mut worst: f64 = 0.0;
        for s in &surfaces {
            for i in 0..7 {
                for j in 1..7 {
                    let uv = DVec2::new((i as f64 + 0.3) / 7.0, j as f64 / 7.3);
                    let p = s.eval(uv);
                    let (t, b, n) = (p.tangent(), p.bitangent(), p.n);
                    let ((kmax, _), (kmin, _)) = principal(p.shape);
                    for k in 0..24 {
                        let a = k as f64 * 0.71;
                        let elev = 0.05 + 1.4 * (k as f64 / 24.0);
                        let v = (a.cos() * t + a.sin() * b) * elev.cos() + n * elev.sin();
                        let c2 = view_curvature(p.shape, t, b, n, v);
                        let c6 = view_curvature_principal(p.shape, t, b, n, v);
                        let scale = kmax.abs().max(kmin.abs()).max(1.0);
                        worst = worst.max((c2 - c6).abs() / scale);
                        assert!(
                            (c2 - c6).abs() <= 1e-12 * scale,
                            "{s:?} uv {uv}: II {c2} vs eq. (6) {c6}"
                        );
                        assert!(c2 <= kmax + 1e-12 && c2 >= kmin - 1e-12);
                        checked += 1;
                    }
                    // Straight down the normal: the mean curvature.
                    let mean = 0.5 * (kmax + kmin);
                    assert!((view_curvature(p.shape, t, b, n, n) - mean).abs() < 1e-12);
                    assert!((view_curvature_principal(p.shape, t, b, n, n) - mean).abs() < 1e-12);
                }
            }
        }
        assert_eq!(checked, 4 * 7 * 6 * 24);
        assert!(worst < 1e-12, "{worst}");
        // The sign of a principal direction does not matter in equation (6)
        // and the form has none: a view and its opposite tangent agree.
        let p = surfaces[3].eval(DVec2::new(0.2, 0.45));
        let (t, b, n) = (p.tangent(), p.bitangent(), p.n);
        let v = DVec3::new(0.3, 0.8, -0.2).normalize();
        let opposite = 2.0 * v.dot(n) * n - v;
        assert!(
            (view_curvature(p.shape, t, b, n, v) - view_curvature(p.shape, t, b, n, opposite))
                .abs()
                < 1e-12
        );
    }
}
