//! True displacement mapping with the tessellation stages (the survey's
//! displacement mapping, its Figure 4): VS → TCS → TES → FS. The TES
//! evaluates the analytic base surface at the interpolated uv (all three
//! `gl_TessCoord` weights) and moves it by `s (h - z0)` along n with the
//! measurement-mode height; the FS shades with the exact normal of the
//! displaced surface at the landed uv.
//!
//! Edge factors (`mode`) come from each edge's two endpoints only, with the
//! same arithmetic on both patches, so the mesh is crack-free by
//! construction; inner factors are the largest outer one. The TCS culls
//! patches outside the frustum widened by the largest displacement and
//! patches whose normal cone, widened by atan(s max|grad h|), is entirely
//! back-facing; on a plane, from the patch's own texels as well (windows of
//! at most 16 texels): the prism of its own height range against the
//! frustum, and, on quads at levels of at most 2, every triangle those
//! levels can emit behind the eye (main.tesc's `asp_own_culled`; the
//! reasoning, docs/results/terrain-quarter.md). The CPU twin of the factors
//! is `render::tess` (it keeps the patches the displaced box puts in the
//! viewport and models neither back-face test nor the own-texel prism).
//!
//! `mode = "error"` reads a precomputed bound (the derived map
//! `TessBound`, built only for materials in that mode): per patch-grid
//! edge and per candidate level 1, 2, 4 .. 64, how far the tessellated
//! surface can stray from the true one; each edge takes the smallest level
//! whose bound, projected at the edge's nearer endpoint, is within
//! `max_error_px`. The table is indexed by the edge's cell in the patch
//! grid (from its endpoints' uv), so both patches sharing an edge read the
//! same entry and pick the same level.
//!
//! `domain = "quads"` draws quad patches (the tessellator's quad domain)
//! on a grid whose inner lines lie on texel centres, where the bilinear
//! height's kinks are, so a level of one segment per texel leaves only each
//! cell's twist; in error mode the inner levels `(Lu, Lv)` are the pair
//! whose anisotropic interior bound is within the target with the fewest
//! triangles the tessellator emits, of equal count the smaller bound
//! (`render::tess::anisotropic_inner`, the TCS's `asp_error_inner_quad`).
//!
//! `max_error_world` (0: off) adds a target in world units to the screen
//! one: every edge and interior then also keeps its bound within it,
//! however small it projects (a view-independent accuracy, as texel mode's
//! one segment per texel is, but only where the relief bends).

use super::{
    BaseMesh, ChoiceIs, DerivedIf, DerivedMapKind, ErrorBound, MapKind, ParamBinding, ParamKind,
    ParamSpec, Processing, STANDARD_ANALYSIS, Stages, TechniqueInfo,
};

/// `mode`'s words, in the order of its index (the TCS's `MODE` constant).
pub const MODES: &[&str] = &["fixed", "distance", "screen", "texel", "error"];
/// `spacing`'s words, in the order of its index (`ASP_SPACING`).
pub const SPACINGS: &[&str] = &["equal", "fractional_even", "fractional_odd"];
/// `domain`'s words, in the order of its index (`ASP_DOMAIN`).
pub const DOMAINS: &[&str] = &["triangles", "quads"];

/// The renderer's pre-subdivision of the base into patches, shared with
/// mesh-displacement (its dense grid cuts the same patches).
pub const PATCH_TEXELS: ParamSpec = ParamSpec {
    name: "patch_texels",
    kind: ParamKind::Float {
        min: 2.0,
        max: 64.0,
    },
    default: 64.0,
    binding: ParamBinding::Host,
    doc: "longest patch edge in height-map texels (the renderer's pre-subdivision, at most 64)",
};

pub static INFO: TechniqueInfo = TechniqueInfo {
    name: "tess-displacement",
    summary: "hardware tessellation displaced by the height map, factors per edge",
    source: "survey: displacement mapping (Fig. 4); Niessner et al. 2015",
    processing: Processing::PerVertex,
    view_dependent: false,
    maps: &[MapKind::Displacement],
    params: &[
        ParamSpec {
            name: "mode",
            kind: ParamKind::Choice { options: MODES },
            default: 2.0,
            binding: ParamBinding::Specialization(0),
            doc: "edge factor: fixed level, by distance, by projected edge size, by texels per edge, by the precomputed error bound projected to the screen",
        },
        ParamSpec {
            name: "spacing",
            kind: ParamKind::Choice { options: SPACINGS },
            default: 0.0,
            binding: ParamBinding::Define("ASP_SPACING"),
            doc: "tessellation spacing (a layout qualifier: one compile per spacing used)",
        },
        ParamSpec {
            name: "domain",
            kind: ParamKind::Choice { options: DOMAINS },
            default: 0.0,
            binding: ParamBinding::Define("ASP_DOMAIN"),
            doc: "patch shape: triangles (each grid quad cut in two) or quads (the quad domain, one patch a grid quad, on a grid whose inner lines lie on texel centres so the bilinear height's kinks lie on its segments; not on imported meshes)",
        },
        ParamSpec {
            name: "cull",
            kind: ParamKind::Bool,
            default: 1.0,
            binding: ParamBinding::Specialization(1),
            doc: "TCS frustum and normal-cone back-face culling",
        },
        ParamSpec {
            name: "level",
            kind: ParamKind::Float {
                min: 1.0,
                max: 64.0,
            },
            default: 16.0,
            binding: ParamBinding::Uniform(0),
            doc: "fixed: the level; distance: the level at `near` and closer",
        },
        ParamSpec {
            name: "near",
            kind: ParamKind::Float { min: 0.0, max: 1e6 },
            default: 1.0,
            binding: ParamBinding::Uniform(1),
            doc: "distance: where the level starts to fall (world units)",
        },
        ParamSpec {
            name: "far",
            kind: ParamKind::Float { min: 0.0, max: 1e6 },
            default: 10.0,
            binding: ParamBinding::Uniform(2),
            doc: "distance: where the level reaches 1 (world units, > near)",
        },
        ParamSpec {
            name: "edge_px",
            kind: ParamKind::Float {
                min: 0.25,
                max: 4096.0,
            },
            default: 4.0,
            binding: ParamBinding::Uniform(3),
            doc: "screen: target segment length in pixels (projected edge sphere)",
        },
        ParamSpec {
            name: "texels_per_segment",
            kind: ParamKind::Float {
                min: 0.125,
                max: 64.0,
            },
            default: 1.0,
            binding: ParamBinding::Uniform(4),
            doc: "texel: height-map texels each segment may span",
        },
        ParamSpec {
            name: "max_error_px",
            kind: ParamKind::Float {
                min: 0.05,
                max: 64.0,
            },
            default: 1.0,
            binding: ParamBinding::Uniform(5),
            doc: "error: the largest screen deviation (pixels) the bound may project to; each edge takes the smallest power-of-two level meeting it",
        },
        ParamSpec {
            name: "max_error_world",
            kind: ParamKind::Float { min: 0.0, max: 1e6 },
            default: 0.0,
            binding: ParamBinding::Uniform(6),
            doc: "error: also keep the bound within this many world units wherever it projects (0: off; the screen target holds either way)",
        },
        PATCH_TEXELS,
    ],
    stages: Stages {
        vertex: "tess-displacement/main.vert",
        tess_control: Some("tess-displacement/main.tesc"),
        tess_evaluation: Some("tess-displacement/main.tese"),
        fragment: "tess-displacement/main.frag",
    },
    features: &["tessellationShader"],
    analysis: STANDARD_ANALYSIS,
    rides_shell: false,
    marches_from_inside: false,
    base_mesh: BaseMesh::Patches {
        quads: Some(ChoiceIs {
            param: "domain",
            option: "quads",
        }),
    },
    derived: &[],
    derived_if: &[DerivedIf {
        kind: DerivedMapKind::TessBound,
        param: "mode",
        option: "error",
    }],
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
