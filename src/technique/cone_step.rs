//! Relaxed cone stepping (Policarpo & Oliveira, GPU Gems 3 ch. 18, 2007):
//! the view ray steps through relaxed cones read from a precomputed cone map
//! (the derived map [`DerivedMapKind::ConeMap`], [`crate::surface::cone_map`],
//! built only for materials drawn with it), then a short binary refinement
//! finds the one crossing a relaxed step may make. The corrections of the
//! robust cone step mapping work are in the map (cones per cell between
//! texel centres, every cell tested so thin features count, bounds that only
//! narrow a cone) and in the walk (a cone read only at the cell the ray
//! stands over; below the cell's apex its bilinear patch is solved exactly
//! instead of stepping). Walk, address modes, sampling and the extras:
//! `glsl/cone-step/main.frag`. Hard shadows (`shadows = 1`) are traced by the
//! same walk down the light ray (`shadow_steps` is then unused); soft
//! shadows keep the family's penumbra estimate; depth offset, silhouettes,
//! the fade and the draws from inside a plane's shell are the family's.

use super::{
    DerivedMapKind, ErrorBound, MapKind, ParamBinding, ParamKind, ParamSpec, Processing,
    STANDARD_ANALYSIS, Stages, TechniqueInfo, relief_extras,
};

/// The technique's own tunables, then the shared extras
/// ([`relief_extras::PARAMS`]).
static PARAMS: [ParamSpec; 4 + relief_extras::COUNT] = relief_extras::with_extras([
    ParamSpec {
        name: "cone_steps",
        kind: ParamKind::Int { min: 1, max: 256 },
        default: 256.0,
        binding: ParamBinding::Uniform(0),
        doc: "steps of the walk per ray, view and shadow alike: cone steps, and the cell steps below a cell's apex (each solves that cell's patch exactly); a ray out of steps whose span ends inside the relief refines that bracket (a crossing, maybe not the first), else lands where it stands. Default 256, the loop bound: a ray stops at its hit, so only the rays that need the steps take them (64 ran out among cliffs)",
    },
    ParamSpec {
        name: "binary_steps",
        kind: ParamKind::Int { min: 0, max: 32 },
        default: 6.0,
        binding: ParamBinding::Uniform(1),
        doc: "bisections of the bracket a relaxed cone step crossed, then a secant between its ends",
    },
    relief_extras::max_error_px(
        2,
        0.0,
        "> 0: bisect the view ray's bracket until it spans at most this many screen pixels (up to 32; binary_steps unused there); 0: binary_steps",
    ),
    ParamSpec {
        name: "shading",
        kind: ParamKind::Int { min: 0, max: 1 },
        default: 1.0,
        binding: ParamBinding::Specialization(0),
        doc: "shading normal at the landed uv: 0 the bilinear patch's gradient normal, 1 the derived normal map's filter (central differences at texel centres, as the ground truth shades)",
    },
]);

pub static INFO: TechniqueInfo = TechniqueInfo {
    name: "cone-step",
    summary: "relaxed cone stepping with a precomputed cone map, then binary refinement",
    source: "Policarpo & Oliveira 2007 (relaxed cone stepping, GPU Gems 3 ch. 18); Dummer 2006 (cone step mapping)",
    processing: Processing::PerPixel,
    view_dependent: true,
    maps: &[MapKind::Height],
    params: &PARAMS,
    stages: Stages {
        vertex: "cone-step/main.vert",
        tess_control: None,
        tess_evaluation: None,
        fragment: "cone-step/main.frag",
    },
    features: &[],
    analysis: STANDARD_ANALYSIS,
    rides_shell: true,
    marches_from_inside: true,
    passes: &[],
    base_mesh: super::BaseMesh::Scene,
    derived: &[DerivedMapKind::ConeMap],
    derived_if: &[],
    accumulation: None,
    error_bound: ErrorBound::Within {
        param: "max_error_px",
        choice: None,
    },
};
