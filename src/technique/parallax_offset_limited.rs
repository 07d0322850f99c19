//! Parallax mapping with offset limiting (Welsh 2004): Kaneko's offset
//! without the division by V.n, `uv' = uv + J^-1 s (h - z0) V_perp`, so the
//! tangent offset never exceeds `s |h - z0|` world units and nothing needs a
//! clamp; the surface flattens by cos(theta) (lands too shallow). See
//! `glsl/parallax-offset-limited/main.frag`.

use super::{
    ErrorBound, MapKind, ParamBinding, ParamKind, ParamSpec, Processing, STANDARD_ANALYSIS, Stages,
    TechniqueInfo,
};

pub static INFO: TechniqueInfo = TechniqueInfo {
    name: "parallax-offset-limited",
    summary: "Welsh's offset limiting: parallax offset s(h-z0) V_t.xy, no division by V_t.z",
    source: "survey: parallax mapping's modified forms (Welsh 2004)",
    processing: Processing::PerPixel,
    view_dependent: true,
    maps: &[MapKind::Height],
    params: &[ParamSpec {
        name: "shading",
        kind: ParamKind::Int { min: 0, max: 1 },
        default: 1.0,
        binding: ParamBinding::Specialization(0),
        doc: "shading normal at the landed uv: 0 the bilinear patch's gradient normal, 1 the derived normal map's filter (central differences at texel centres, as the ground truth shades)",
    }],
    stages: Stages {
        vertex: "parallax-offset-limited/main.vert",
        tess_control: None,
        tess_evaluation: None,
        fragment: "parallax-offset-limited/main.frag",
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
