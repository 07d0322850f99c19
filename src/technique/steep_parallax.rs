//! Steep parallax mapping (McGuire & McGuire 2005): `layers` equal layers
//! from the relief's outer shell down, the first sample inside the relief
//! taken as is (no refinement). See `glsl/steep-parallax/main.frag` and
//! `glsl/common/relief.glsl`.

use super::{
    DerivedMapKind, ErrorBound, MapKind, ParamBinding, ParamKind, ParamSpec, Processing,
    STANDARD_ANALYSIS, Stages, TechniqueInfo, relief_extras,
};

/// The technique's own tunables, then the shared extras
/// ([`relief_extras::PARAMS`]).
static PARAMS: [ParamSpec; 2 + relief_extras::COUNT] = relief_extras::with_extras([
    ParamSpec {
        name: "layers",
        kind: ParamKind::Int { min: 1, max: 256 },
        default: 32.0,
        binding: ParamBinding::Uniform(0),
        doc: "equal layers through the slab (loop bound 256)",
    },
    ParamSpec {
        name: "shading",
        kind: ParamKind::Int { min: 0, max: 1 },
        default: 1.0,
        binding: ParamBinding::Specialization(0),
        doc: "shading normal at the landed uv: 0 the bilinear patch's gradient normal, 1 the derived normal map's filter (central differences at texel centres, as the ground truth shades)",
    },
]);

pub static INFO: TechniqueInfo = TechniqueInfo {
    name: "steep-parallax",
    summary: "linear search through n equal layers from the shell, no refinement",
    source: "survey: parallax's modified forms (McGuire & McGuire 2005)",
    processing: Processing::PerPixel,
    view_dependent: true,
    maps: &[MapKind::Height],
    params: &PARAMS,
    stages: Stages {
        vertex: "steep-parallax/main.vert",
        tess_control: None,
        tess_evaluation: None,
        fragment: "steep-parallax/main.frag",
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
