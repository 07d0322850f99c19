//! Tangent-space normal mapping: the map's normal replaces the interpolated
//! one, in the frame (T, B, n) with B = w (n x T), so mirrored uvs work. A
//! derived map stores slopes for a reference uv Jacobian; the shader rescales
//! them by the pixel's own |P_u|, |P_v|, so tiling and non-square texel
//! footprints keep world-unit heights.

use super::{BaseMesh, ErrorBound, MapKind, Processing, STANDARD_ANALYSIS, Stages, TechniqueInfo};

pub static INFO: TechniqueInfo = TechniqueInfo {
    name: "normal",
    summary: "tangent-space normal map (derived or loaded) replaces the normal",
    source: "survey: normal mapping",
    processing: Processing::PerPixel,
    view_dependent: false,
    maps: &[MapKind::Normal],
    params: &[],
    stages: Stages {
        vertex: "normal/main.vert",
        tess_control: None,
        tess_evaluation: None,
        fragment: "normal/main.frag",
    },
    features: &[],
    analysis: STANDARD_ANALYSIS,
    rides_shell: false,
    marches_from_inside: false,
    passes: &[],
    base_mesh: BaseMesh::Scene,
    derived: &[super::DerivedMapKind::NormalMap],
    derived_if: &[],
    accumulation: None,
    error_bound: ErrorBound::None,
};
