//! Parallax mapping (Kaneko et al. 2001; the survey's equations 7-8) in the
//! surface's terms: one height sample at the base uv, then
//! `uv' = uv + J^-1 s (h - z0) V_perp / max(V.n, eps)` with J = [P_u P_v n].
//! `eps` (`min_cos`) keeps the offset finite for every view: below it the
//! pixel is `clamped` and the tangent offset is at most `s max(z0, 1-z0) /
//! eps` world units. See `glsl/parallax/main.frag` and
//! `glsl/common/relief.glsl` for the shared conventions.

use super::{
    ErrorBound, MapKind, ParamBinding, ParamKind, ParamSpec, Processing, STANDARD_ANALYSIS, Stages,
    TechniqueInfo,
};

pub static INFO: TechniqueInfo = TechniqueInfo {
    name: "parallax",
    summary: "Kaneko's parallax offset: one height sample, offset s(h-z0) V_t.xy / max(V_t.z, eps)",
    source: "survey eq. 7-8 (Kaneko et al. 2001)",
    processing: Processing::PerPixel,
    view_dependent: true,
    maps: &[MapKind::Height],
    params: &[
        ParamSpec {
            name: "min_cos",
            kind: ParamKind::Float {
                min: 0.001,
                max: 1.0,
            },
            default: 0.05,
            binding: ParamBinding::Uniform(0),
            doc: "eps: V.n is clamped to at least this (status clamped); bounds the offset by s max(z0,1-z0)/eps",
        },
        ParamSpec {
            name: "shading",
            kind: ParamKind::Int { min: 0, max: 1 },
            default: 1.0,
            binding: ParamBinding::Specialization(0),
            doc: "shading normal at the landed uv: 0 the bilinear patch's gradient normal, 1 the derived normal map's filter (central differences at texel centres, as the ground truth shades)",
        },
    ],
    stages: Stages {
        vertex: "parallax/main.vert",
        tess_control: None,
        tess_evaluation: None,
        fragment: "parallax/main.frag",
    },
    features: &[],
    analysis: STANDARD_ANALYSIS,
    rides_shell: false,
    marches_from_inside: false,
    passes: &[],
    base_mesh: super::BaseMesh::Scene,
    derived: &[],
    derived_if: &[],
    accumulation: None,
    error_bound: ErrorBound::None,
};
