//! The technique registry: one Rust file and one `glsl/<name>/` folder per
//! technique, each registered by one line in [`REGISTRY`].
//!
//! Each entry records what the survey's Figure 1 classifies (per-vertex or
//! per-pixel processing, view-dependent or not, the maps consumed), its
//! tunables with defaults and ranges, the stages it compiles and the device
//! features it needs. The renderer builds only what a scene's materials name.

use serde::Serialize;

mod bump;
mod cone_step;
mod emboss;
mod emboss_single_pass;
mod maxmip;
mod mesh_displacement;
mod normal;
mod parallax;
mod parallax_offset_limited;
mod pixel_lit;
mod pom;
mod relief;
pub mod relief_extras;
mod steep_parallax;
mod tess_displacement;
pub mod tunables;
pub mod vdm;
mod vertex_lit;

pub use tunables::ResolvedTunables;

/// Every technique asperity ships. Adding one is one line here.
pub static REGISTRY: &[&TechniqueInfo] = &[
    &vertex_lit::INFO,
    &pixel_lit::INFO,
    &bump::INFO,
    &normal::INFO,
    &parallax::INFO,
    &parallax_offset_limited::INFO,
    &steep_parallax::INFO,
    &pom::INFO,
    &relief::INFO,
    &maxmip::INFO,
    &cone_step::INFO,
    &emboss::INFO,
    &emboss_single_pass::INFO,
    &tess_displacement::INFO,
    &mesh_displacement::INFO,
    &vdm::INFO,
];

/// Where a technique does its work (the survey's first axis).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Processing {
    /// Lighting or displacement evaluated per vertex and interpolated.
    PerVertex,
    /// Evaluated per fragment, sampling the maps in the fragment stage.
    PerPixel,
}

/// Maps a technique consumes (the survey's third axis).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum MapKind {
    /// The height map, sampled by the shader.
    Height,
    /// A tangent-space normal map (loaded, or derived from the height map).
    Normal,
    /// A displacement map moving vertices (tessellation, dense mesh).
    Displacement,
}

/// A tunable's type and allowed range, as [`check_param`] enforces it.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(tag = "type", rename_all = "kebab-case")]
pub enum ParamKind {
    /// A whole number written as a TOML integer.
    Int {
        /// Smallest allowed value (inclusive).
        min: i64,
        /// Largest allowed value (inclusive).
        max: i64,
    },
    /// A number written as a TOML float or integer; must be finite.
    Float {
        /// Smallest allowed value (inclusive).
        min: f64,
        /// Largest allowed value (inclusive).
        max: f64,
    },
    /// `true` or `false`, resolved to 1 or 0.
    Bool,
    /// One of these words, written as a string; the value is its index.
    Choice {
        /// The allowed words, in index order.
        options: &'static [&'static str],
    },
}

/// How a tunable reaches the shaders.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum ParamBinding {
    /// Slot `i` of the material's `tunables` (`vec4[4]` → 16 floats): numbers
    /// that vary per material without a new pipeline.
    Uniform(u32),
    /// Specialization constant id: switches whose off value compiles out.
    Specialization(u32),
    /// A preprocessor define `NAME=<value>` (a choice's index): for what
    /// must be a layout qualifier (tessellation spacing). Only the variant
    /// a material uses is compiled.
    Define(&'static str),
    /// Read by the renderer on the CPU (mesh building), not sent to shaders.
    Host,
}

/// The base mesh a technique draws.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum BaseMesh {
    /// The scene's `density` (or the surface's default).
    Scene,
    /// Patches for a tessellation stage: the renderer pre-subdivides so each
    /// patch edge spans at most `render::tess::MAX_PATCH_TEXELS`
    /// texels of the height map.
    Patches {
        /// Where a choice tunable asks for them, quad patches for the quad
        /// domain on a grid whose inner lines lie on texel centres
        /// ([`crate::surface::tess_bound::PatchGrid::aligned`]) instead of
        /// triangle patches (`None`: always triangles).
        quads: Option<ChoiceIs>,
    },
    /// The patch grid of [`BaseMesh::Patches`] with each patch cell cut into
    /// `level x level` quads (the tunable named here), on the CPU.
    DensePatches {
        /// Name of the integer tunable holding the per-cell subdivision level.
        level: &'static str,
        /// Where a choice tunable asks for it, levels chosen per cell by the
        /// error bound instead (`None`: always `level`).
        adaptive: Option<AdaptiveMesh>,
    },
}

/// A choice tunable's option that switches something on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct ChoiceIs {
    /// The choice tunable.
    pub param: &'static str,
    /// The option (one of its words) that does.
    pub option: &'static str,
}

/// A dense mesh whose cells are refined by the tessellation error bound
/// ([`crate::surface::tess_bound`]) projected through the scene's camera,
/// crack-free ([`crate::scene::mesh::Mesh::adaptive`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct AdaptiveMesh {
    /// The choice tunable that switches it on.
    pub param: &'static str,
    /// The option (one of its words) that does.
    pub option: &'static str,
    /// The float tunable holding the screen-error target, pixels.
    pub max_error_px: &'static str,
}

/// One tunable, set as `[materials.M.params.TECHNIQUE] name = value` or
/// `--set TECHNIQUE.name=value`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ParamSpec {
    /// The key in `params.TECHNIQUE`, snake_case, unique within the technique.
    pub name: &'static str,
    /// Type and allowed range.
    #[serde(flatten)]
    pub kind: ParamKind,
    /// Value used when the material does not set it (a bool is 0 or 1, a choice its index).
    pub default: f64,
    /// How the resolved value reaches the shaders or the renderer.
    pub binding: ParamBinding,
    /// One-line description for `asperity techniques` and the docs.
    pub doc: &'static str,
}

/// The shader files of one technique, relative to `glsl/`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Stages {
    /// Vertex stage file.
    pub vertex: &'static str,
    /// Tessellation-control stage file, if the technique tessellates.
    pub tess_control: Option<&'static str>,
    /// Tessellation-evaluation stage file, if the technique tessellates.
    pub tess_evaluation: Option<&'static str>,
    /// Fragment stage file (the first pass's, for a multi-pass technique).
    pub fragment: &'static str,
}

/// What the analysis targets record for a technique.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum AnalysisOutput {
    /// Landed uv, ray distance and status (RGBA32F).
    LandedUv,
    /// The rasterised base uv (RGBA32F).
    BaseUv,
}

/// How a pass combines its fragment colour with the target (fixed-function
/// blending; UNORM targets clamp source and result to [0, 1]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum PassBlend {
    /// Overwrite.
    Replace,
    /// dst + src.
    Add,
    /// dst - src.
    Subtract,
    /// dst * src.
    Modulate,
    /// dst * src * 2 (DST_COLOR * SRC + SRC_COLOR * DST).
    Modulate2x,
    /// max(dst, src) (`VK_BLEND_OP_MAX`): with src 0 on a float target, a
    /// clamp of the sum so far at 0.
    Max,
}

/// The depth test of a pass.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum PassDepth {
    /// LESS with depth writes: the first pass.
    Less,
    /// EQUAL without writes: later passes touch exactly the first pass's
    /// fragments (the shared vertex stage computes its position `precise`).
    Equal,
}

/// The colour target a pass draws into.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum PassTarget {
    /// The linear accumulation target (an sRGB attachment would blend after
    /// decoding, changing the sum), in the format
    /// [`TechniqueInfo::accumulation`] picks (RGBA8 UNORM without one); the
    /// renderer encodes it into the colour target after the last pass.
    Accumulation,
}

/// The format of a multi-pass technique's accumulation target.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum AccumulationFormat {
    /// Linear RGBA8 UNORM: every pass's output and every blend result is
    /// clamped to [0, 1] and rounded to 1/255, as on fixed-function hardware.
    Unorm8,
    /// RGBA16F (`R16G16B16A16_SFLOAT`, blendable on every Vulkan device):
    /// signed, unclamped, 11 significant bits.
    Float16,
}

/// How a multi-pass technique's tunables pick its accumulation format.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct AccumulationChoice {
    /// The choice tunable that picks it.
    pub param: &'static str,
    /// The format for each of its options, in index order.
    pub formats: &'static [AccumulationFormat],
}

/// When a pass runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum PassWhen {
    /// Runs for every scene.
    Always,
    /// The scene's first light is not grey (r, g, b not all equal), or the
    /// technique's bool tunable `colored_light` is set.
    ColoredLight,
    /// The technique's choice tunable `param` resolves to `option`.
    Choice {
        /// The choice tunable.
        param: &'static str,
        /// The option (one of its words) for which the pass runs.
        option: &'static str,
    },
}

/// One pass of a multi-pass technique: the technique's vertex stage (the
/// same SPIR-V for every pass) with this fragment stage.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PassDesc {
    /// Human-readable label (`height`, `light colour`) shown in pipeline and plan descriptions.
    pub name: &'static str,
    /// Fragment stage file, relative to `glsl/`.
    pub fragment: &'static str,
    /// How its colour combines with the accumulation target.
    pub blend: PassBlend,
    /// Its depth test.
    pub depth: PassDepth,
    /// The colour target it draws into.
    pub target: PassTarget,
    /// Whether it runs for the scene at hand.
    pub when: PassWhen,
}

/// A registered technique: the survey's classification of it, its tunables, its shader stages and
/// what the renderer must build for it.
#[derive(Debug, Serialize)]
pub struct TechniqueInfo {
    /// Name materials use (`technique = "pom"`), kebab-case, unique in [`REGISTRY`].
    pub name: &'static str,
    /// One-line description.
    pub summary: &'static str,
    /// Where the survey (or the paper it cites) defines it.
    pub source: &'static str,
    /// Per-vertex or per-pixel (the survey's first axis).
    pub processing: Processing,
    /// Whether its result depends on the view direction (the survey's second axis).
    pub view_dependent: bool,
    /// The maps it consumes (the survey's third axis).
    pub maps: &'static [MapKind],
    /// Its tunables, in the order the resolved values and uniform slots follow.
    pub params: &'static [ParamSpec],
    /// The shader files it compiles.
    pub stages: Stages,
    /// Device features beyond what every technique needs.
    pub features: &'static [&'static str],
    /// The analysis targets it can write; [`STANDARD_ANALYSIS`] for single-pass techniques.
    pub analysis: &'static [AnalysisOutput],
    /// Rasterise the outer shell of the relief (the base pushed out by
    /// `s (1 - z0)` along n) instead of the base: techniques that march the
    /// relief from above. With `z0 = 1` the shell is the base itself.
    pub rides_shell: bool,
    /// With the eye inside the relief's shell, the renderer also draws the
    /// relief's lowest level and the shell from behind, and the technique
    /// marches from the eye (glsl/common/relief.glsl's draw modes). A
    /// shell-riding technique without it draws only the shell from outside.
    pub marches_from_inside: bool,
    /// Empty: one draw per object with `stages` into the sRGB colour
    /// target. Otherwise one draw per object per pass, in order; the first
    /// pass's fragment stage is `stages.fragment` and writes the analysis
    /// targets.
    pub passes: &'static [PassDesc],
    /// Which mesh the renderer builds for it.
    pub base_mesh: BaseMesh,
    /// The precomputed maps its shaders sample, built by the renderer only
    /// for materials drawn with it (src/render/derived.rs).
    pub derived: &'static [DerivedMapKind],
    /// Precomputed maps built only for materials whose choice tunable
    /// `param` is `option` (tess-displacement's error bound in `mode =
    /// "error"`); [`TechniqueInfo::derived_kinds`] lists both.
    pub derived_if: &'static [DerivedIf],
    /// Multi-pass techniques: the choice tunable that picks the
    /// accumulation target's format; `None`: RGBA8 UNORM (or single-pass).
    pub accumulation: Option<AccumulationChoice>,
    /// Whether, and with which tunables, its screen error is bounded by
    /// construction (what `technique = "auto"` falls back to outside the
    /// views its profile measured).
    pub error_bound: ErrorBound,
}

/// How a technique bounds its screen error by construction, if it does.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum ErrorBound {
    /// It does not: its error is what a measurement finds.
    None,
    /// It finds the exact first intersection with the bilinear relief,
    /// unless the iteration cap `cap` is set below its default.
    Exact {
        /// The iteration cap tunable.
        cap: &'static str,
    },
    /// Each pixel's error is within the float tunable `param`, pixels,
    /// when it is above 0 (and `choice`, if any, picks its option).
    Within {
        /// The screen-error tunable, pixels.
        param: &'static str,
        /// The choice that switches the bound on, if one must.
        choice: Option<ChoiceIs>,
    },
}

/// A map precomputed from a material's inputs for the techniques that
/// declare it: each kind has one builder, cache key, texture format and
/// binding slot in src/render/derived.rs, and nothing else in the renderer
/// names it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum DerivedMapKind {
    /// The tangent-space normal map: the material's `normal_map`, or
    /// derived from the height map once per reference Jacobian of its
    /// objects.
    NormalMap,
    /// The view-dependent displacement table (Wang et al. 2003), four
    /// RGBA16F array textures.
    VdmTable,
    /// The maximum-mipmap pyramid of the height map over the cells between
    /// texel centres (src/surface/maxmip.rs), one R8/R16 atlas texture.
    MaxMip,
    /// The relaxed cone map of the height map over the cells between texel
    /// centres (src/surface/cone_map.rs), one R16 texture.
    ConeMap,
    /// tess-displacement's error bound (`mode = "error"`): per patch-grid
    /// edge and patch, per candidate level 1, 2, 4 .. 64, how far the
    /// tessellated surface can stray from the true one, world units
    /// (src/surface/tess_bound.rs), one RGBA32F texture.
    TessBound,
    /// The mesh's own inverse Jacobian in uv space (`grad u`, `grad v` in
    /// the tangent plane, object units; src/render/uv_frames.rs), built only
    /// for an imported mesh whose texel density changes from triangle to
    /// triangle by more than [`crate::render::uv_frames::VARIATION`], so a
    /// march follows the mesh's uv past the starting triangle; one RGBA32F
    /// texture.
    UvFrames,
    /// A test-only kind (src/render/derived.rs's tests): what a new kind
    /// adds, and where.
    #[cfg(test)]
    TestDummy,
}

/// A derived map a technique needs for one option of a choice tunable.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct DerivedIf {
    /// The map.
    pub kind: DerivedMapKind,
    /// The choice tunable.
    pub param: &'static str,
    /// The option (one of its words) for which the map is built.
    pub option: &'static str,
}

/// The analysis outputs every single-pass technique supports.
pub const STANDARD_ANALYSIS: &[AnalysisOutput] =
    &[AnalysisOutput::LandedUv, AnalysisOutput::BaseUv];

impl TechniqueInfo {
    /// Whether its error is bounded by construction within `budget_px`
    /// with these tunables (`params`, over the defaults; a name it does
    /// not have reads as unset).
    pub fn bounds_error(
        &self,
        params: &std::collections::BTreeMap<String, serde_json::Value>,
        budget_px: f64,
    ) -> bool {
        let number = |name: &str| -> Option<f64> {
            let spec = self.params.iter().find(|p| p.name == name)?;
            Some(
                params
                    .get(name)
                    .and_then(|v| v.as_f64())
                    .unwrap_or(spec.default),
            )
        };
        match self.error_bound {
            ErrorBound::None => false,
            ErrorBound::Exact { cap } => {
                let default = self
                    .params
                    .iter()
                    .find(|p| p.name == cap)
                    .map(|p| p.default);
                match (number(cap), default) {
                    (Some(v), Some(d)) => v >= d,
                    _ => false,
                }
            }
            ErrorBound::Within { param, choice } => {
                let on = choice.is_none_or(|c| match params.get(c.param) {
                    Some(serde_json::Value::String(s)) => s == c.option,
                    _ => self
                        .param(c.param)
                        .and_then(|p| match p.kind {
                            ParamKind::Choice { options } => options.get(p.default as usize),
                            _ => None,
                        })
                        .is_some_and(|o| *o == c.option),
                });
                on && number(param).is_some_and(|v| v > 0.0 && v <= budget_px)
            }
        }
    }

    /// The derived maps a material drawn with these tunables needs:
    /// `derived`, then each of `derived_if` whose option is chosen.
    pub fn derived_kinds(&self, tunables: &ResolvedTunables) -> Vec<DerivedMapKind> {
        let mut v = self.derived.to_vec();
        for d in self.derived_if {
            let Some(ParamKind::Choice { options }) = self.param(d.param).map(|p| p.kind) else {
                continue;
            };
            let chosen = options
                .iter()
                .position(|o| *o == d.option)
                .is_some_and(|i| tunables.get(d.param) == i as f64);
            if chosen && !v.contains(&d.kind) {
                v.push(d.kind);
            }
        }
        v
    }

    /// Whether the choice tunable `param` resolves to `option`.
    pub fn chose(&self, tunables: &ResolvedTunables, param: &str, option: &str) -> bool {
        let Some(ParamKind::Choice { options }) = self.param(param).map(|p| p.kind) else {
            return false;
        };
        options
            .iter()
            .position(|o| *o == option)
            .is_some_and(|i| tunables.get(param) == i as f64)
    }

    /// Whether these tunables ask for quad patches (the quad domain).
    pub fn quad_patches(&self, tunables: &ResolvedTunables) -> bool {
        match self.base_mesh {
            BaseMesh::Patches { quads: Some(q) } => self.chose(tunables, q.param, q.option),
            _ => false,
        }
    }

    /// The adaptive dense mesh's settings when these tunables ask for it.
    pub fn adaptive_mesh(&self, tunables: &ResolvedTunables) -> Option<AdaptiveMesh> {
        match self.base_mesh {
            BaseMesh::DensePatches {
                adaptive: Some(a), ..
            } if self.chose(tunables, a.param, a.option) => Some(a),
            _ => None,
        }
    }

    /// Whether the technique consumes `map`.
    pub fn uses(&self, map: MapKind) -> bool {
        self.maps.contains(&map)
    }

    /// The tunable spec named `name`, if the technique has one.
    pub fn param(&self, name: &str) -> Option<&ParamSpec> {
        self.params.iter().find(|p| p.name == name)
    }

    /// Every shader file this technique compiles.
    pub fn stage_files(&self) -> Vec<&'static str> {
        let s = &self.stages;
        let mut files: Vec<&'static str> = [
            Some(s.vertex),
            s.tess_control,
            s.tess_evaluation,
            Some(s.fragment),
        ]
        .into_iter()
        .flatten()
        .collect();
        for p in self.passes {
            if !files.contains(&p.fragment) {
                files.push(p.fragment);
            }
        }
        files
    }

    /// Whether it draws in several passes (non-empty `passes`).
    pub fn is_multi_pass(&self) -> bool {
        !self.passes.is_empty()
    }

    /// The accumulation format a multi-pass material with `tunables` draws
    /// into; `None` for a single-pass technique.
    pub fn accumulation_format(&self, tunables: &ResolvedTunables) -> Option<AccumulationFormat> {
        if !self.is_multi_pass() {
            return None;
        }
        Some(match self.accumulation {
            Some(c) => {
                let i = tunables.get(c.param);
                c.formats
                    .get(i.max(0.0) as usize)
                    .copied()
                    .unwrap_or(AccumulationFormat::Unorm8)
            }
            None => AccumulationFormat::Unorm8,
        })
    }
}

/// The words of tess-displacement's `mode`, by index.
pub fn tess_modes() -> &'static [&'static str] {
    tess_displacement::MODES
}

/// The words of tess-displacement's `spacing`, by index.
pub fn tess_spacings() -> &'static [&'static str] {
    tess_displacement::SPACINGS
}

/// Looks a technique up by name.
pub fn find(name: &str) -> Option<&'static TechniqueInfo> {
    REGISTRY.iter().copied().find(|t| t.name == name)
}

/// Every registered name, in registry order.
pub fn names() -> Vec<&'static str> {
    REGISTRY.iter().map(|t| t.name).collect()
}

/// Checks a tunable's value against its spec; `Err` says what is allowed.
pub fn check_param(technique: &str, key: &str, value: &toml::Value) -> Result<f64, String> {
    let t = find(technique).ok_or_else(|| format!("unknown technique '{technique}'"))?;
    let spec = t.param(key).ok_or_else(|| {
        let known: Vec<&str> = t.params.iter().map(|p| p.name).collect();
        if known.is_empty() {
            format!("'{technique}' has no tunables; allowed: none")
        } else {
            format!(
                "'{technique}' has no tunable '{key}'; allowed: {}",
                known.join(", ")
            )
        }
    })?;
    match spec.kind {
        ParamKind::Bool => value
            .as_bool()
            .map(|b| b as u8 as f64)
            .ok_or_else(|| "expected true or false".to_string()),
        ParamKind::Choice { options } => {
            let allowed = || format!("expected one of {}", options.join(", "));
            let word = value.as_str().ok_or_else(allowed)?;
            options
                .iter()
                .position(|o| *o == word)
                .map(|i| i as f64)
                .ok_or_else(|| format!("'{word}': {}", allowed()))
        }
        ParamKind::Int { min, max } => {
            let v = value
                .as_integer()
                .ok_or_else(|| format!("expected a whole number in {min}..={max}"))?;
            if v < min || v > max {
                Err(format!("{v}: allowed {min}..={max}"))
            } else {
                Ok(v as f64)
            }
        }
        ParamKind::Float { min, max } => {
            let v = value
                .as_float()
                .or_else(|| value.as_integer().map(|i| i as f64))
                .ok_or_else(|| format!("expected a number in {min}..={max}"))?;
            if !v.is_finite() || v < min || v > max {
                Err(format!("{v}: allowed {min}..={max}"))
            } else {
                Ok(v)
            }
        }
    }
}

/// The registry as the scene parser sees it.
pub struct Catalog;

impl crate::scene::desc::TechniqueCatalog for Catalog {
    fn names(&self) -> Vec<&'static str> {
        names()
    }
    fn check_param(&self, technique: &str, key: &str, value: &toml::Value) -> Result<(), String> {
        check_param(technique, key, value).map(|_| ())
    }
}

/// The survey's Figure 1 as a table, generated from the registry.
pub fn classification_table() -> String {
    let mut rows = vec![[
        "technique".to_string(),
        "processing".to_string(),
        "view-dependent".to_string(),
        "maps".to_string(),
        "tunables".to_string(),
        "source".to_string(),
    ]];
    for t in REGISTRY {
        let maps: Vec<String> = t
            .maps
            .iter()
            .map(|m| {
                serde_json::to_value(m)
                    .ok()
                    .and_then(|v| v.as_str().map(str::to_string))
                    .unwrap_or_default()
            })
            .collect();
        rows.push([
            t.name.to_string(),
            match t.processing {
                Processing::PerVertex => "per-vertex".into(),
                Processing::PerPixel => "per-pixel".into(),
            },
            if t.view_dependent {
                "yes".into()
            } else {
                "no".into()
            },
            if maps.is_empty() {
                "-".into()
            } else {
                maps.join(", ")
            },
            if t.params.is_empty() {
                "-".into()
            } else {
                t.params
                    .iter()
                    .map(|p| p.name)
                    .collect::<Vec<_>>()
                    .join(", ")
            },
            t.source.to_string(),
        ]);
    }
    let widths: Vec<usize> = (0..6)
        .map(|c| rows.iter().map(|r| r[c].chars().count()).max().unwrap_or(0))
        .collect();
    let mut out = String::new();
    for (i, r) in rows.iter().enumerate() {
        let line: Vec<String> = r
            .iter()
            .zip(&widths)
            .map(|(cell, w)| format!("{cell:<w$}"))
            .collect();
        out.push_str(line.join("  ").trim_end());
        out.push('\n');
        if i == 0 {
            let rule: Vec<String> = widths.iter().map(|w| "-".repeat(*w)).collect();
            out.push_str(&rule.join("  "));
            out.push('\n');
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_unique_and_folders_match() {
        let mut seen = std::collections::HashSet::new();
        for t in REGISTRY {
            assert!(seen.insert(t.name), "duplicate {}", t.name);
            for f in t.stage_files() {
                assert!(
                    f.starts_with(&format!("{}/", t.name)),
                    "{} uses {f}",
                    t.name
                );
            }
            for p in t.params {
                let ok = match p.kind {
                    ParamKind::Int { min, max } => (min as f64..=max as f64).contains(&p.default),
                    ParamKind::Float { min, max } => (min..=max).contains(&p.default),
                    ParamKind::Bool => p.default == 0.0 || p.default == 1.0,
                    ParamKind::Choice { options } => {
                        p.default.fract() == 0.0 && (p.default as usize) < options.len()
                    }
                };
                assert!(ok, "{}.{} default out of range", t.name, p.name);
            }
        }
    }

    #[test]
    fn tunable_values_are_range_checked() {
        let t = REGISTRY.iter().find(|t| !t.params.is_empty());
        if let Some(t) = t {
            let p = &t.params[0];
            assert!(check_param(t.name, p.name, &toml::Value::Float(f64::NAN)).is_err());
        }
        assert!(check_param("pixel-lit", "nope", &toml::Value::Integer(1)).is_err());
        assert!(check_param("no-such", "x", &toml::Value::Integer(1)).is_err());
    }
}
