//! The marching relief techniques' extras (`steep-parallax`, `pom`,
//! `relief`), shared tunables appended to each one's own: self-shadowing,
//! pixel depth offset, silhouette clipping and distance fade. Each is behind
//! a specialization constant whose off value (the default) compiles the
//! feature out; the numbers they use are uniform slots 8..11, clear of every
//! technique's own (0..2). The GLSL lives in `glsl/common/relief.glsl`
//! (`ASP_RELIEF_EXTRAS`), the tests in `tests/relief_extras.rs`.

use super::{ParamBinding, ParamKind, ParamSpec};

/// The per-pixel error budget of a search that refines a bracket (`pom`'s
/// `layer_mode = 2`, `relief`'s and `cone-step`'s bisections): the bracket
/// is refined until its length, projected to the screen by the pixel's own
/// footprint (the rasterised uv's derivatives), is at most this many pixels
/// (`asp_relief_pixels_per_lambda`, `asp_relief_bisections` in
/// `glsl/common/relief.glsl`). `off` is the value that leaves the search's
/// fixed budget in force (0 for the bisections; `pom` uses it only in
/// `layer_mode = 2`, whose default budget is one pixel).
pub const fn max_error_px(slot: u32, default: f64, doc: &'static str) -> ParamSpec {
    ParamSpec {
        name: "max_error_px",
        kind: ParamKind::Float {
            min: 0.0,
            max: 64.0,
        },
        default,
        binding: ParamBinding::Uniform(slot),
        doc,
    }
}

/// Appended to the params of each technique that has the extras.
pub const PARAMS: [ParamSpec; 8] = [
    ParamSpec {
        name: "shadows",
        kind: ParamKind::Int { min: 0, max: 2 },
        default: 0.0,
        binding: ParamBinding::Specialization(10),
        doc: "self-shadowing toward each light, applied per light (an unoccluded light keeps its full contribution): 0 off, 1 hard (a march toward the light from the landed point, shadow_steps samples), 2 soft (penumbra estimate over soft_shadow_steps samples, shadow_softness wide)",
    },
    ParamSpec {
        name: "shadow_steps",
        kind: ParamKind::Int { min: 1, max: 256 },
        default: 32.0,
        binding: ParamBinding::Uniform(8),
        doc: "shadows = 1: samples of the march from the landed point up to the shell toward each light",
    },
    ParamSpec {
        name: "soft_shadow_steps",
        kind: ParamKind::Int { min: 1, max: 256 },
        default: 16.0,
        binding: ParamBinding::Uniform(9),
        doc: "shadows = 2: samples of the penumbra estimate toward each light (its own budget)",
    },
    ParamSpec {
        name: "shadow_softness",
        kind: ParamKind::Float {
            min: 0.001,
            max: 1.0,
        },
        default: 0.1,
        binding: ParamBinding::Uniform(10),
        doc: "shadows = 2: the occluder's rise over the light ray (height / distance) at which a light is fully blocked; smaller is harder",
    },
    ParamSpec {
        name: "depth_offset",
        kind: ParamKind::Bool,
        default: 0.0,
        binding: ParamBinding::Specialization(11),
        doc: "pixel depth offset: gl_FragDepth from the landed point (clip depth by the frame's projection), so other geometry meets the relief where the relief is; declared depth_greater",
    },
    ParamSpec {
        name: "silhouette",
        kind: ParamKind::Bool,
        default: 0.0,
        binding: ParamBinding::Specialization(12),
        doc: "silhouette clipping: a landed uv outside the object's uv bounds (a plane's u and v, a cylinder's v) is discarded, so a bounded patch's edges show the relief (analysis status background = miss)",
    },
    ParamSpec {
        name: "fade",
        kind: ParamKind::Bool,
        default: 0.0,
        binding: ParamBinding::Specialization(13),
        doc: "distance fade: beyond fade_footprint height texels per pixel blend to normal-map-style shading at the rasterised uv, fully (no march) from twice that (status faded)",
    },
    ParamSpec {
        name: "fade_footprint",
        kind: ParamKind::Float {
            min: 0.125,
            max: 256.0,
        },
        default: 4.0,
        binding: ParamBinding::Uniform(11),
        doc: "fade = true: the footprint (height-map texels per pixel, from the rasterised uv's derivatives) where the fade begins; the march stops at twice it",
    },
];

/// How many tunables [`PARAMS`] adds.
pub const COUNT: usize = PARAMS.len();

/// A technique's own tunables followed by [`PARAMS`] (`C` must be `A + COUNT`;
/// checked at compile time, where the statics are built).
pub const fn with_extras<const A: usize, const C: usize>(own: [ParamSpec; A]) -> [ParamSpec; C] {
    assert!(A > 0 && A + COUNT == C, "with_extras: C must be A + COUNT");
    let mut out = [own[0]; C];
    let mut i = 0;
    while i < A {
        out[i] = own[i];
        i += 1;
    }
    while i < C {
        out[i] = PARAMS[i - A];
        i += 1;
    }
    out
}
