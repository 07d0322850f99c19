//! Per-vertex (Gouraud) lighting, no relief: the survey's baseline. A pixel
//! inside a triangle can never be lit more than its brightest vertex. With
//! an albedo map, light per vertex and texture per pixel, as fixed-function
//! hardware did: the interpolated ambient and diffuse lighting of a white
//! surface is modulated by the map sampled per pixel, the per-vertex
//! specular added after (`glsl/vertex-lit/`); without a map the colour is
//! the per-vertex BRDF, as before.

use super::{BaseMesh, ErrorBound, Processing, STANDARD_ANALYSIS, Stages, TechniqueInfo};

pub static INFO: TechniqueInfo = TechniqueInfo {
    name: "vertex-lit",
    summary: "Gouraud shading: the BRDF evaluated per vertex and interpolated",
    source: "survey: per-vertex vs per-pixel lighting",
    processing: Processing::PerVertex,
    view_dependent: false,
    maps: &[],
    params: &[],
    stages: Stages {
        vertex: "vertex-lit/main.vert",
        tess_control: None,
        tess_evaluation: None,
        fragment: "vertex-lit/main.frag",
    },
    features: &[],
    analysis: STANDARD_ANALYSIS,
    rides_shell: false,
    marches_from_inside: false,
    passes: &[],
    base_mesh: BaseMesh::Scene,
    derived: &[],
    derived_if: &[],
    accumulation: None,
    error_bound: ErrorBound::None,
};
