//! Per-pixel lighting of the base surface, no relief: the proper fix the
//! survey names for Gouraud's missed highlights.

use super::{BaseMesh, ErrorBound, Processing, STANDARD_ANALYSIS, Stages, TechniqueInfo};

pub static INFO: TechniqueInfo = TechniqueInfo {
    name: "pixel-lit",
    summary: "the BRDF evaluated per pixel with the interpolated base normal",
    source: "survey: per-vertex vs per-pixel lighting",
    processing: Processing::PerPixel,
    view_dependent: false,
    maps: &[],
    params: &[],
    stages: Stages {
        vertex: "pixel-lit/main.vert",
        tess_control: None,
        tess_evaluation: None,
        fragment: "pixel-lit/main.frag",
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
