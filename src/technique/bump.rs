//! Blinn's bump mapping (1978), the survey's equations 1-4: the normal of
//! P' = P + F n with F = s (h - z0), to first order
//! N' = N + F_u (n x P_v) + F_v (P_u x n), from the height map's analytic
//! bilinear derivatives and the surface's unnormalised P_u, P_v.

use super::{BaseMesh, ErrorBound, MapKind, Processing, STANDARD_ANALYSIS, Stages, TechniqueInfo};

pub static INFO: TechniqueInfo = TechniqueInfo {
    name: "bump",
    summary: "Blinn's perturbed normal from the height map's derivatives (eq. 4)",
    source: "survey eq. 1-4 (Blinn 1978)",
    processing: Processing::PerPixel,
    view_dependent: false,
    maps: &[MapKind::Height],
    params: &[],
    stages: Stages {
        vertex: "bump/main.vert",
        tess_control: None,
        tess_evaluation: None,
        fragment: "bump/main.frag",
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
