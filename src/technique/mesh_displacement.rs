//! The survey's pre-tessellated displacement: the base surface cut on the
//! CPU into a dense grid (the tessellation path's patch grid with each cell
//! split `level x level`, so `level` here and a fixed tessellation `level`
//! give the same triangle count), each vertex moved in the vertex shader by
//! `s (h - z0)` along the analytic normal at its uv. Shading as
//! tess-displacement: the displaced surface's exact normal at the landed uv.
//!
//! With `mode = "error"` the cells are cut adaptively instead: each at the
//! smallest power of two (up to 64) whose precomputed error bound (the
//! table tess-displacement's error mode reads) projects within
//! `max_error_px` through the scene's camera, and a shared edge at the finer
//! of its two cells' levels, fanned on the coarser side so there is no
//! T-junction (`scene::mesh::Mesh::adaptive`). The mesh is built for the
//! scene's camera; a host whose camera moves keeps it.

use super::{
    AdaptiveMesh, BaseMesh, ChoiceIs, ErrorBound, MapKind, ParamBinding, ParamKind, ParamSpec,
    Processing, STANDARD_ANALYSIS, Stages, TechniqueInfo,
};

/// `mode`'s options.
pub const MODES: &[&str] = &["uniform", "error"];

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
        ParamSpec {
            name: "mode",
            kind: ParamKind::Choice { options: MODES },
            default: 0.0,
            binding: ParamBinding::Host,
            doc: "uniform: every patch cell cut level x level; error: each cell cut at the smallest power of two whose error bound (tess-displacement's, projected through the scene's camera) is within max_error_px, crack-free",
        },
        ParamSpec {
            name: "max_error_px",
            kind: ParamKind::Float {
                min: 0.05,
                max: 64.0,
            },
            default: 1.0,
            binding: ParamBinding::Host,
            doc: "error: the largest screen deviation (pixels) a cell's bound may project to",
        },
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
    base_mesh: BaseMesh::DensePatches {
        level: "level",
        adaptive: Some(AdaptiveMesh {
            param: "mode",
            option: "error",
            max_error_px: "max_error_px",
        }),
    },
    derived: &[],
    derived_if: &[],
    passes: &[],
    accumulation: None,
    error_bound: ErrorBound::Within {
        param: "max_error_px",
        choice: Some(ChoiceIs {
            param: "mode",
            option: "error",
        }),
    },
};
