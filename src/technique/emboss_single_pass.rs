//! Emboss bump mapping in one fragment stage: the mathematics of `emboss`
//! in either mode (the same tunables), evaluated in the shader and written
//! once, so the two can be compared pixel for pixel and their costs side by
//! side. `survey-8bit` reproduces the 8-bit quantisation of each pass's
//! output and of each blend; `float` computes in f32 where `emboss` blends
//! in RGBA16F.

use super::{ErrorBound, MapKind, Processing, STANDARD_ANALYSIS, Stages, TechniqueInfo};

pub static INFO: TechniqueInfo = TechniqueInfo {
    name: "emboss-single-pass",
    summary: "emboss bump mapping's passes and blends evaluated in one fragment shader",
    source: "survey: emboss bump mapping (single-pass form)",
    processing: Processing::PerPixel,
    view_dependent: false,
    maps: &[MapKind::Height],
    params: super::emboss::PARAMS,
    stages: Stages {
        vertex: "emboss-single-pass/main.vert",
        tess_control: None,
        tess_evaluation: None,
        fragment: "emboss-single-pass/main.frag",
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
