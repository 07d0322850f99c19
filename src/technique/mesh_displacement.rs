//! The survey's pre-tessellated displacement: the base surface cut on the
//! CPU into a dense grid (the tessellation path's patch grid with each cell
//! split `level x level`, so `level` here and a fixed tessellation `level`
//! give the same triangle count), each vertex moved in the vertex shader by
//! `s (h - z0)` along the analytic normal at its uv. Shading as
//! tess-displacement: the displaced surface's exact normal at the landed uv.

use super::{
    BaseMesh, MapKind, ParamBinding, ParamKind, ParamSpec, Processing, STANDARD_ANALYSIS, Stages,
    TechniqueInfo,
};

pub static INFO: TechniqueInfo = TechniqueInfo {
    name: "mesh-displacement",
    summary: "a dense CPU mesh displaced in the vertex shader",
    source: "survey: displacement mapping (pre-tessellated mesh)",
    processing: Processing::PerVertex,
    view_dependent: false,
    maps: &[MapKind::Displacement],
    params: &[
        ParamSpec {
            name: "level",
            kind: ParamKind::Int { min: 1, max: 64 },
            default: 8.0,
            binding: ParamBinding::Uniform(0),
            doc: "quads per patch edge (same triangles as tess-displacement fixed at this level)",
        },
        super::tess_displacement::PATCH_TEXELS,
    ],
    stages: Stages {
        vertex: "mesh-displacement/main.vert",
        tess_control: None,
        tess_evaluation: None,
        fragment: "mesh-displacement/main.frag",
    },
    features: &[],
    analysis: STANDARD_ANALYSIS,
    rides_shell: false,
    marches_from_inside: false,
    base_mesh: BaseMesh::DensePatches { level: "level" },
    derived: &[],
    derived_if: &[],
    passes: &[],
    accumulation: None,
};
