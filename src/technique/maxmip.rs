//! Maximum-mipmap traversal (Tevs, Ihrke & Seidel 2008; Drobot's quadtree
//! displacement mapping 2009): the exact first intersection of the view ray
//! with the bilinear relief, by walking a max pyramid over the cells between
//! texel centres (the ground truth's cells; [`crate::surface::maxmip`]) down
//! and across levels in the local frame `[P_u P_v n]`, and solving each
//! reached cell's bilinear patch exactly. On planes it lands where the truth
//! does to float precision, not to a step size. The pyramid is the derived
//! map [`DerivedMapKind::MaxMip`], built only for materials drawn with it.
//! Address modes, uv tiling, sampling and the extras: `glsl/maxmip/main.frag`.
//! Of the shared extras, hard shadows (`shadows = 1`) are traced by the same
//! traversal toward each light (`shadow_steps` is then unused); soft shadows
//! keep the family's penumbra estimate; depth offset, silhouettes, the fade
//! and the draws from inside a plane's shell are the family's.

use super::{
    DerivedMapKind, ErrorBound, MapKind, ParamBinding, ParamKind, ParamSpec, Processing,
    STANDARD_ANALYSIS, Stages, TechniqueInfo, relief_extras,
};

/// The technique's own tunables, then the shared extras
/// ([`relief_extras::PARAMS`]).
static PARAMS: [ParamSpec; 4 + relief_extras::COUNT] = relief_extras::with_extras([
    ParamSpec {
        name: "max_iterations",
        kind: ParamKind::Int { min: 1, max: 1024 },
        default: 256.0,
        binding: ParamBinding::Uniform(0),
        doc: "cap on the traversal's steps (node tests) per ray, view and shadow alike; a ray out of steps lands where it stands (loop bound 1024)",
    },
    ParamSpec {
        name: "shading",
        kind: ParamKind::Int { min: 0, max: 1 },
        default: 1.0,
        binding: ParamBinding::Specialization(0),
        doc: "shading normal at the landed uv: 0 the bilinear patch's gradient normal, 1 the derived normal map's filter (central differences at texel centres, as the ground truth shades)",
    },
    ParamSpec {
        name: "walk",
        kind: ParamKind::Int { min: 0, max: 1 },
        default: 0.0,
        binding: ParamBinding::Specialization(1),
        doc: "0: the pyramid's descent (down and across levels, each reached cell solved after the loop); 1: the fixed-level skip walk, every step one cell and its node at skip_level (a node above the ray skipped whole, a cell above it or with no root passed), for SIMD blocks that pay their slowest ray; both exact",
    },
    ParamSpec {
        name: "skip_level",
        kind: ParamKind::Int { min: 0, max: 12 },
        default: 2.0,
        binding: ParamBinding::Uniform(1),
        doc: "walk 1: the pyramid level whose nodes (2^level cells a side) a step may skip whole; clamped to the pyramid's top",
    },
]);

pub static INFO: TechniqueInfo = TechniqueInfo {
    name: "maxmip",
    summary: "maximum-mipmap traversal: exact ray vs bilinear relief in O(log n) node steps",
    source: "Tevs, Ihrke & Seidel 2008 (maximum mipmaps); Drobot 2009 (quadtree displacement mapping)",
    processing: Processing::PerPixel,
    view_dependent: true,
    maps: &[MapKind::Height],
    params: &PARAMS,
    stages: Stages {
        vertex: "maxmip/main.vert",
        tess_control: None,
        tess_evaluation: None,
        fragment: "maxmip/main.frag",
    },
    features: &[],
    analysis: STANDARD_ANALYSIS,
    rides_shell: true,
    marches_from_inside: true,
    passes: &[],
    base_mesh: super::BaseMesh::Scene,
    derived: &[DerivedMapKind::MaxMip],
    derived_if: &[],
    accumulation: None,
    error_bound: ErrorBound::Exact {
        cap: "max_iterations",
    },
};
