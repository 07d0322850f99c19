//! Relief mapping (Policarpo, Oliveira & Comba 2005): `linear_steps` of a
//! linear search from the outer shell, then `binary_steps` bisections of the
//! bracket (or, with `max_error_px > 0`, as many as take each pixel's
//! bracket below that many screen pixels), landing on its inner end. See `glsl/relief/main.frag` and
//! `glsl/common/relief.glsl`.

use super::{
    DerivedMapKind, ErrorBound, MapKind, ParamBinding, ParamKind, ParamSpec, Processing,
    STANDARD_ANALYSIS, Stages, TechniqueInfo, relief_extras,
};

/// The technique's own tunables, then the shared extras
/// ([`relief_extras::PARAMS`]).
static PARAMS: [ParamSpec; 4 + relief_extras::COUNT] = relief_extras::with_extras([
    ParamSpec {
        name: "linear_steps",
        kind: ParamKind::Int { min: 1, max: 256 },
        default: 32.0,
        binding: ParamBinding::Uniform(0),
        doc: "linear search steps through the slab (loop bound 256)",
    },
    ParamSpec {
        name: "binary_steps",
        kind: ParamKind::Int { min: 0, max: 32 },
        default: 6.0,
        binding: ParamBinding::Uniform(1),
        doc: "bisections of the bracket the linear search found (max_error_px = 0)",
    },
    relief_extras::max_error_px(
        2,
        0.0,
        "> 0: bisect each pixel's bracket until it spans at most this many screen pixels (up to 32; binary_steps unused); 0: binary_steps",
    ),
    ParamSpec {
        name: "shading",
        kind: ParamKind::Int { min: 0, max: 1 },
        default: 1.0,
        binding: ParamBinding::Specialization(0),
        doc: "shading normal at the landed uv: 0 the bilinear patch's gradient normal, 1 the derived normal map's filter (central differences at texel centres, as the ground truth shades)",
    },
]);

pub static INFO: TechniqueInfo = TechniqueInfo {
    name: "relief",
    summary: "relief mapping: linear search, then binary refinement",
    source: "survey: relief mapping (Policarpo, Oliveira & Comba 2005)",
    processing: Processing::PerPixel,
    view_dependent: true,
    maps: &[MapKind::Height],
    params: &PARAMS,
    stages: Stages {
        vertex: "relief/main.vert",
        tess_control: None,
        tess_evaluation: None,
        fragment: "relief/main.frag",
    },
    features: &[],
    analysis: STANDARD_ANALYSIS,
    rides_shell: true,
    marches_from_inside: true,
    passes: &[],
    base_mesh: super::BaseMesh::Scene,
    derived: &[DerivedMapKind::UvFrames],
    derived_if: &[],
    accumulation: None,
    error_bound: ErrorBound::Within {
        param: "max_error_px",
        choice: None,
    },
};
