//! Emboss bump mapping, as the survey describes it: a multi-pass method for
//! fixed-function hardware. Into a linear RGBA8 UNORM accumulation target:
//!
//! 1. the height term `a = g/2 * H(uv)` (Replace);
//! 2. the inverted height at uv shifted toward the light,
//!    `b = 128/255 - g/2 * H(uv + shift_texels * L_t.xy / map_size)` (Add),
//!    so `D = a + b = 128/255 + g/2 * (H - H')`, the emboss term around 1/2;
//! 3. times the base colour times the base surface's diffuse term,
//!    `S = albedo * (ambient + E * max(n.l, 0) / pi)` (DST*SRC*2), so the
//!    result is `(1 + g (H - H')) * S`;
//! 4. only with a coloured light: times the light colour (DST*SRC). A grey
//!    light folds into pass 3's intensity, so the fourth pass runs only
//!    where the first light is not grey, or with `colored_light = true`.
//!
//! then the renderer encodes the target into the sRGB colour target. Every
//! pass runs the same vertex SPIR-V (`invariant gl_Position`); passes 2-4
//! depth-test EQUAL. One light (the scene's first), its tangent-space
//! direction L_t computed per vertex and not renormalised in xy, so the shift
//! vanishes with the light overhead; no specular term.
//!
//! The gain ties the term to the surface: `g = s / t`, t the texel's world
//! size (the geometric mean of |P_u|/W and |P_v|/H), so with a one-texel
//! shift `g (H - H')` is the first-order change of N.L that bump mapping
//! computes. The 8-bit passes can only hold it while `g <= 1` (pass 2 must
//! stay >= 0 for H' = 1); steeper relief is clamped to gain 1, as a height
//! texture's contrast tops out at 1 on the hardware.
//! Shared maths: `glsl/common/emboss.glsl`.

use super::{
    MapKind, ParamBinding, ParamKind, ParamSpec, PassBlend, PassDepth, PassDesc, PassTarget,
    PassWhen, Processing, STANDARD_ANALYSIS, Stages, TechniqueInfo,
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
        doc: "apply the light colour in a fourth pass even for a grey light",
    },
];

pub static INFO: TechniqueInfo = TechniqueInfo {
    name: "emboss",
    summary: "emboss bump mapping: height, shifted inverted height, modulate (+ light colour), blended",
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
    ],
    base_mesh: super::BaseMesh::Scene,
    derived: &[],
};
