//! Parallax occlusion mapping (Brawley & Tatarchuk 2004; Tatarchuk 2006): a
//! linear search whose layer count per pixel lies between `min_layers` and
//! `max_layers`, by view angle (`layer_mode = 0`, the SDK's) or by the
//! texels the ray crosses (`layer_mode = 1`, `steps_per_texel` samples per
//! texel) or by the screen pixels it crosses (`layer_mode = 2`, layers of at
//! most `max_error_px` pixels each), then one secant step between the last two samples. See
//! `glsl/pom/main.frag` and `glsl/common/relief.glsl`.

use super::{
    DerivedMapKind, ErrorBound, MapKind, ParamBinding, ParamKind, ParamSpec, Processing,
    STANDARD_ANALYSIS, Stages, TechniqueInfo, relief_extras,
};

/// The technique's own tunables, then the shared extras
/// ([`relief_extras::PARAMS`]).
static PARAMS: [ParamSpec; 6 + relief_extras::COUNT] = relief_extras::with_extras([
    ParamSpec {
        name: "min_layers",
        kind: ParamKind::Int { min: 1, max: 256 },
        default: 8.0,
        binding: ParamBinding::Uniform(0),
        doc: "fewest layers (head-on view, or few texels crossed)",
    },
    ParamSpec {
        name: "max_layers",
        kind: ParamKind::Int { min: 1, max: 256 },
        default: 48.0,
        binding: ParamBinding::Uniform(1),
        doc: "most layers (grazing view, or many texels crossed); loop bound 256",
    },
    ParamSpec {
        name: "steps_per_texel",
        kind: ParamKind::Float {
            min: 0.125,
            max: 16.0,
        },
        default: 2.0,
        binding: ParamBinding::Uniform(2),
        doc: "layer_mode 1: layers per texel the ray crosses over the slab",
    },
    ParamSpec {
        name: "shading",
        kind: ParamKind::Int { min: 0, max: 1 },
        default: 1.0,
        binding: ParamBinding::Specialization(0),
        doc: "shading normal at the landed uv: 0 the bilinear patch's gradient normal, 1 the derived normal map's filter (central differences at texel centres, as the ground truth shades)",
    },
    ParamSpec {
        name: "layer_mode",
        kind: ParamKind::Int { min: 0, max: 2 },
        default: 0.0,
        binding: ParamBinding::Specialization(1),
        doc: "0: layers by view angle, mix(max, min, V.n); 1: by texels crossed x steps_per_texel; 2: by screen pixels crossed / max_error_px",
    },
    relief_extras::max_error_px(
        3,
        1.0,
        "layer_mode 2: layers so that each spans at most this many screen pixels (the secant's bracket), clamped to [min_layers, max_layers]",
    ),
]);

pub static INFO: TechniqueInfo = TechniqueInfo {
    name: "pom",
    summary: "parallax occlusion mapping: adaptive layer count, then secant refinement",
    source: "survey: parallax's modified forms (Brawley & Tatarchuk 2004, Tatarchuk 2006)",
    processing: Processing::PerPixel,
    view_dependent: true,
    maps: &[MapKind::Height],
    params: &PARAMS,
    stages: Stages {
        vertex: "pom/main.vert",
        tess_control: None,
        tess_evaluation: None,
        fragment: "pom/main.frag",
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
    error_bound: ErrorBound::None,
};
