//! Emboss bump mapping: the survey's multi-pass method for fixed-function
//! hardware, in two modes (tunable `mode`). Both blend their terms into a
//! linear accumulation target, which the renderer then encodes into the
//! colour target. Every pass runs the same vertex SPIR-V (`invariant
//! gl_Position`); passes after the first depth-test EQUAL. One light (the
//! scene's first), its tangent-space direction L_t computed per vertex and
//! not renormalised in xy, so the shift vanishes with the light overhead;
//! no specular term. H' is the height at uv shifted toward the light,
//! `uv + shift_texels * L_t.xy / map_size`.
//!
//! The gain ties the term to the surface: `g = s / t`, t the texel's world
//! size (the geometric mean of |P_u|/W and |P_v|/H), so with a one-texel
//! shift `g (H - H')` is the first-order change of N.L that bump mapping
//! computes, `delta = -s grad(H) . L_t.xy`.
//!
//! `mode = "float"` (the default): an RGBA16F accumulation target
//! (blendable on every Vulkan device), where no pass clips, so the gain is
//! not capped. Five passes, six with a coloured light:
//!
//! 1. `a = g/2 (H - 1/2)` (Replace; centred so that the two terms that
//!    cancel stay small next to RGBA16F's 11 significant bits);
//! 2. `b = 1/2 - g/2 (H' - 1/2)` (Add), so `D = 1/2 + g/2 (H - H')`;
//! 3. `max(D, 0)` (Max with 0): a slope facing away from the light stops at
//!    no direct light, as bump's `max(N'.L, 0)` does;
//! 4. times the base colour times the direct diffuse term,
//!    `S_d = albedo E max(n.l, 0) / pi` (DST*SRC*2);
//! 5. only with a coloured light: times the light colour (DST*SRC);
//! 6. plus the ambient term `albedo * ambient` (Add), outside the emboss
//!    factor as in every other technique's lighting.
//!
//! The result is `albedo (ambient + E/pi max(n.l, 0) max(1 + g (H - H'), 0))`:
//! to first order bump's `albedo (ambient + E/pi (n.l + delta))` with the
//! relief term scaled by the base surface's n.l. So emboss's relief
//! contrast is bump's times n.l (0.74 to 0.81 under the shipped scenes'
//! lights; measured in tests/emboss.rs), and a pixel is black only where
//! bump's is (the ambient term is never multiplied away).
//!
//! `mode = "survey-8bit"`: the survey's passes, into a linear RGBA8 UNORM
//! target, where every pass's output and every blend result is clamped to
//! [0, 1] and rounded to 1/255:
//!
//! 1. `a = g/2 H` (Replace);
//! 2. `b = 128/255 - g/2 H'` (Add), so `D = a + b = 128/255 + g/2 (H - H')`;
//! 3. times `S = albedo (ambient + E max(n.l, 0) / pi)` (DST*SRC*2), so the
//!    result is `(1 + g (H - H')) S`;
//! 4. only with a coloured light: times the light colour (DST*SRC).
//!
//! Three passes with a grey light (it folds into pass 3's intensity), four
//! with a coloured one or `colored_light = true`. Its limit, in numbers:
//! pass 2 must stay >= 0 for H' = 1, so the gain is clamped to 1, i.e. the
//! relief is exact only while the height scale is at most one texel's
//! world size. The shipped maps need g = 10.2 (bricks-plane), 19.2
//! (terrain), 5.1 (brick-photo) and 2.6 (the grass photo of
//! tests/emboss.rs), so this mode draws their relief 10.2x, 19.2x, 5.1x and
//! 2.6x too faint. Passes 1 and 2 round `g/2 H` to 1/255, so a height
//! difference under 2/(255 g) (two levels of an 8-bit map at gain 1) can
//! vanish, and where `1 + g (H - H')` nears 0 (a one-texel step of nearly the full
//! height range, common in a photo) the ambient term is multiplied away
//! with the rest: pure black pixels where bump has none.
//!
//! Shared maths: `glsl/common/emboss.glsl`; the one-shader twin:
//! `emboss-single-pass`.

use super::{
    AccumulationChoice, AccumulationFormat, ErrorBound, MapKind, ParamBinding, ParamKind,
    ParamSpec, PassBlend, PassDepth, PassDesc, PassTarget, PassWhen, Processing, STANDARD_ANALYSIS,
    Stages, TechniqueInfo,
};

/// The words of `mode`, by index: the default first.
pub(super) const MODES: &[&str] = &["float", "survey-8bit"];

/// The accumulation format of each mode.
pub(super) const ACCUMULATION: AccumulationChoice = AccumulationChoice {
    param: "mode",
    formats: &[AccumulationFormat::Float16, AccumulationFormat::Unorm8],
};

/// Runs in the float mode only.
const FLOAT_ONLY: PassWhen = PassWhen::Choice {
    param: "mode",
    option: "float",
};

/// The tunables `emboss` and `emboss-single-pass` share.
pub(super) const PARAMS: &[ParamSpec] = &[
    ParamSpec {
        name: "shift_texels",
        kind: ParamKind::Float {
            min: 0.0,
            max: 64.0,
        },
        default: 1.0,
        binding: ParamBinding::Uniform(0),
        doc: "texels the inverted height is shifted toward the light (times |L_t.xy|)",
    },
    ParamSpec {
        name: "colored_light",
        kind: ParamKind::Bool,
        default: 0.0,
        binding: ParamBinding::Uniform(1),
        doc: "apply the light colour in its own pass even for a grey light",
    },
    ParamSpec {
        name: "mode",
        kind: ParamKind::Choice { options: MODES },
        default: 0.0,
        binding: ParamBinding::Uniform(2),
        doc: "float: RGBA16F passes, gain s/t uncapped; survey-8bit: the survey's RGBA8 passes, gain clamped to 1",
    },
];

pub static INFO: TechniqueInfo = TechniqueInfo {
    name: "emboss",
    summary: "emboss bump mapping: height, shifted inverted height, modulate (+ light colour), blended (float or the survey's 8-bit passes)",
    source: "survey: emboss bump mapping (multi-pass)",
    processing: Processing::PerPixel,
    view_dependent: false,
    maps: &[MapKind::Height],
    params: PARAMS,
    stages: Stages {
        vertex: "emboss/main.vert",
        tess_control: None,
        tess_evaluation: None,
        fragment: "emboss/height.frag",
    },
    features: &[],
    analysis: STANDARD_ANALYSIS,
    rides_shell: false,
    marches_from_inside: false,
    passes: &[
        PassDesc {
            name: "height",
            fragment: "emboss/height.frag",
            blend: PassBlend::Replace,
            depth: PassDepth::Less,
            target: PassTarget::Accumulation,
            when: PassWhen::Always,
        },
        PassDesc {
            name: "shifted inverted height",
            fragment: "emboss/shifted.frag",
            blend: PassBlend::Add,
            depth: PassDepth::Equal,
            target: PassTarget::Accumulation,
            when: PassWhen::Always,
        },
        PassDesc {
            name: "clamp at 0",
            fragment: "emboss/clamp.frag",
            blend: PassBlend::Max,
            depth: PassDepth::Equal,
            target: PassTarget::Accumulation,
            when: FLOAT_ONLY,
        },
        PassDesc {
            name: "base colour x diffuse",
            fragment: "emboss/modulate.frag",
            blend: PassBlend::Modulate2x,
            depth: PassDepth::Equal,
            target: PassTarget::Accumulation,
            when: PassWhen::Always,
        },
        PassDesc {
            name: "light colour",
            fragment: "emboss/light_color.frag",
            blend: PassBlend::Modulate,
            depth: PassDepth::Equal,
            target: PassTarget::Accumulation,
            when: PassWhen::ColoredLight,
        },
        PassDesc {
            name: "ambient",
            fragment: "emboss/ambient.frag",
            blend: PassBlend::Add,
            depth: PassDepth::Equal,
            target: PassTarget::Accumulation,
            when: FLOAT_ONLY,
        },
    ],
    base_mesh: super::BaseMesh::Scene,
    derived: &[],
    derived_if: &[],
    accumulation: Some(ACCUMULATION),
    error_bound: ErrorBound::None,
};
