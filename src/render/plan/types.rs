//! The plan's data: every decision as a value ([`Plan`] and what it
//! holds: materials, instances, objects and their draw modes, pipeline
//! variants, passes), the defines and block sizes the variants and uploads
//! use, and the small queries over a plan.

use crate::render::derived::PlannedDerived;
use crate::render::maps::{MapShape, NormalSource};
use crate::render::options::{TargetFormats, VertexInput};
use crate::render::plan::device::{DeviceLimits, Workaround};
use crate::render::report::{Upload, UploadKind};
use crate::render::tess::TessReport;
use crate::scene::desc::{LoadedScene, ReliefSides, Sampling};
use crate::scene::surface::BaseSurface;
use crate::technique::{self, AccumulationFormat, ResolvedTunables, TechniqueInfo};
use serde::Serialize;

/// The pipelines one material draws with, as indices into [`Plan::variants`].
#[derive(Clone, Debug, PartialEq, Serialize)]
pub enum PipelineSet {
    /// One pipeline draws the material in the main pass.
    Single(usize),
    /// `(pass index, variant)` of every pass that runs for this scene.
    Passes(Vec<(usize, usize)>),
}

/// One material the objects use: its maps, derived maps, tunables and
/// pipelines, decided before any GPU work.
#[derive(Clone, Debug, Serialize)]
pub struct PlannedMaterial {
    /// The key of `[materials.NAME]`.
    pub name: String,
    /// The technique it draws with.
    pub technique: &'static str,
    /// Validated once; every consumer reads these.
    pub tunables: ResolvedTunables,
    /// The height map is loaded or generated (for the shader, or only as the
    /// source of a derived map).
    pub height: bool,
    /// The technique's shaders sample the height map, so it is uploaded; a
    /// height map that only feeds a derived normal map stays on the CPU.
    pub height_sampled: bool,
    /// The height map's size and depth (None: no height map, flat).
    pub height_map: Option<MapShape>,
    /// How its stored texels become heights (`height_range`), with the
    /// map's own extremes.
    pub height_rule: Option<crate::scene::maps::HeightRule>,
    /// Where its normal map comes from (None: its technique reads none).
    pub normal: Option<NormalSource>,
    /// For a derived normal map: the distinct reference Jacobians
    /// `(|P_u|, |P_v|)` of the objects using this material, in object order;
    /// one map is derived for each (see [`reference_jacobian`](crate::scene::maps::reference_jacobian)).
    pub derived_for: Vec<[f64; 2]>,
    /// The precomputed maps its technique declares, with their parameters.
    pub derived: Vec<PlannedDerived>,
    /// An albedo map is decoded and uploaded (from a file or pixels).
    pub albedo_map: bool,
    /// The albedo map's size, from its header.
    pub albedo_size: Option<[u32; 2]>,
    /// The fill pipelines.
    pub pipelines: PipelineSet,
    /// With the eye inside an object's shell, or side walls drawn from
    /// outside by a marcher: the both-faces pipeline.
    pub inside: Option<usize>,
    /// The pipeline of [`DrawMode::OutsideWall`]: the draw modes' stages
    /// with the walls facing away culled (`Variant::walls`) for a
    /// shell-riding technique, the skirt for a true-displacement one.
    pub walls: Option<usize>,
    /// With `--wireframe`: the line overlay.
    pub overlay: Option<usize>,
}

/// The define a material's variants get when every map its shaders address
/// is a power of two a side: texel indices then wrap by a mask
/// (glsl/common/height.glsl, `asp_wrap_texels`).
pub const POW2_MAPS_DEFINE: &str = "ASP_POW2_MAPS";

/// The define every variant gets with `image.sampling = "hardware"`
/// (glsl/common/bindings.glsl, `ASP_HARDWARE`): the sampling mode is chosen
/// at compile time, since llvmpipe runs both sides of a uniform branch.
pub const HARDWARE_SAMPLING_DEFINE: &str = "ASP_HARDWARE_SAMPLING";

/// The define of the pipelines that draw a shell-riding object's other
/// draw modes (the `inside` and skirt variants; glsl/common/relief.glsl,
/// `ASP_RELIEF_MODE`): the outside pipeline's draw mode is the constant 0,
/// so its fragments never run the inside-the-shell and wall paths.
pub const DRAW_MODES_DEFINE: &str = "ASP_DRAW_MODES";

/// The define of a material with an albedo map (glsl/common/frame.glsl,
/// `asp_albedo`): without it the map's sampling is not compiled.
pub const ALBEDO_MAP_DEFINE: &str = "ASP_ALBEDO_MAP";

/// The define of a shell-riding technique's fragment stage whose height
/// samples may take one `textureGather` per cell (glsl/common/height.glsl,
/// `asp_red_cell`): set with measurement sampling, `repeat` addressing and
/// a power-of-two map, where the sampler's wrap is the shader's mask.
pub const HEIGHT_GATHER_DEFINE: &str = "ASP_HEIGHT_GATHER";

/// The define of a double-sided material's stages (glsl/common/varyings.glsl:
/// a back face's normal and handedness flipped; the vertex-lit stages light
/// both sides; tess-displacement's TCS culls no patch as facing away).
pub const DOUBLE_SIDED_DEFINE: &str = "ASP_DOUBLE_SIDED";

/// The define of the analysis variant's fragment stage that counts the
/// cost model's texture instructions (glsl/common/cost.glsl) and writes
/// them, with the search's steps, to the cost target (location 3). Set
/// with the analysis targets only: a timed variant's SPIR-V carries no
/// counter.
pub const COST_COUNTERS_DEFINE: &str = "ASP_COST_COUNTERS";

/// The defines only a fragment stage reads (a vertex stage compiled
/// without them keeps one SPIR-V for every pipeline of its material).
pub const FRAGMENT_DEFINES: [&str; 4] = [
    DRAW_MODES_DEFINE,
    HEIGHT_GATHER_DEFINE,
    COST_COUNTERS_DEFINE,
    crate::render::derived::UV_FRAMES_DEFINE,
];

impl PlannedMaterial {
    /// The instances this material's objects bind: one per reference
    /// Jacobian with a derived normal map, else one.
    pub fn instances(&self) -> Vec<[f64; 2]> {
        if matches!(self.normal, Some(NormalSource::Derived)) {
            self.derived_for.clone()
        } else {
            vec![[1.0, 1.0]]
        }
    }
}

/// `object.surface.w`, the draw mode of a shell-riding object
/// (glsl/common/relief.glsl): the outer shell seen from outside, or, with
/// the eye inside the shell, the base facing the eye, the shell from behind
/// and the slab's side walls, each marched from the eye.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum DrawMode {
    /// The outer shell (or the base polygon) seen from outside.
    Outside,
    /// Eye inside the shell: the relief's lowest level, facing the eye.
    InsideBase,
    /// Eye inside the shell: the shell seen from behind.
    InsideShell,
    /// Eye inside a plane's shell: the slab's four side walls.
    InsideWall,
    /// A plane whose `relief_sides` are walls, eye outside the shell: the
    /// side walls facing the eye; a wall point below the surface at its
    /// boundary is the hit (the wall's normal, the boundary's albedo and
    /// uv), above it the march starts there.
    OutsideWall,
}

impl DrawMode {
    /// Its value in `object.surface.w` (0 outside, 1, 2, 3 inside, 4 the
    /// walls from outside).
    pub fn shader_id(self) -> i32 {
        match self {
            DrawMode::Outside => 0,
            DrawMode::InsideBase => 1,
            DrawMode::InsideShell => 2,
            DrawMode::InsideWall => 3,
            DrawMode::OutsideWall => 4,
        }
    }

    /// It draws the slab's side walls (the walls' mesh).
    pub fn is_wall(self) -> bool {
        matches!(self, DrawMode::InsideWall | DrawMode::OutsideWall)
    }
}

/// One object: its mesh, material instance and draws.
#[derive(Clone, Debug, Serialize)]
pub struct PlannedObject {
    /// Its `name`, or `object{index}`.
    pub name: String,
    /// The material key it names.
    pub material: String,
    /// Index into [`Plan::materials`].
    pub material_index: usize,
    /// Index into [`Plan::instances`].
    pub instance: usize,
    /// The base surface's kind (`plane`, `sphere`, ...).
    pub surface: String,
    /// The mesh built: the scene's density, or the technique's patch grid.
    pub density: [u32; 2],
    /// Triangles of the mesh (before any tessellation).
    pub triangles: u64,
    /// Draws in order; the first is always [`DrawMode::Outside`].
    pub draws: Vec<DrawMode>,
    /// The slab's side walls are drawn (eye inside a plane's shell, or from
    /// outside: [`draws_walls_outside`]).
    ///
    /// [`draws_walls_outside`]: super::shell::draws_walls_outside
    pub walls: bool,
    /// A plane's `relief_sides` (`None` on a curved base, which has no
    /// edge).
    pub sides: Option<ReliefSides>,
    /// Patches per draw for tessellated objects (0: one draw for all).
    pub patches_per_draw: u32,
    /// The quad domain's patch grid (lines on texel centres) where the
    /// material asks for quad patches; `None`: the regular `density` grid.
    pub quad_grid: Option<crate::surface::tess_bound::PatchGrid>,
    /// Its technique has tessellation shaders (the mesh is a patch grid).
    pub tessellated: bool,
    /// The adaptive dense mesh's cells (`None`: a uniform grid of `density`).
    pub cell_levels: Option<AdaptiveCells>,
}

/// An adaptive dense mesh as the plan chose it
/// ([`crate::scene::mesh::Mesh::adaptive`] builds it from this).
#[derive(Clone, Debug, Serialize)]
pub struct AdaptiveCells {
    /// The patch grid `[nu, nv]` the cells lie on.
    pub grid: [u32; 2],
    /// Each cell's level, row-major (`j nu + i`).
    #[serde(skip)]
    pub levels: Vec<u32>,
    /// The screen-error target the levels were chosen for, pixels.
    pub max_error_px: f64,
}

impl AdaptiveCells {
    /// `(level, cells)` by level, ascending.
    pub fn histogram(&self) -> Vec<(u32, u64)> {
        let mut h: std::collections::BTreeMap<u32, u64> = Default::default();
        for l in &self.levels {
            *h.entry(*l).or_default() += 1;
        }
        h.into_iter().collect()
    }
}

/// One material instance: its material and reference Jacobian.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PlannedInstance {
    /// Index into [`Plan::materials`].
    pub material: usize,
    /// `(|P_u|, |P_v|)` its derived normal map is baked for (`[1, 1]` when
    /// the material derives none).
    pub jacobian: [f64; 2],
}

/// One pipeline: a technique's stages (or one pass of them) with this
/// scene's specialization values, defines and renderer flags.
#[derive(Clone, Debug, PartialEq, Eq, Hash, Serialize)]
pub struct Variant {
    /// The technique whose stages it runs.
    pub technique: &'static str,
    /// A multi-pass technique's pass.
    pub pass: Option<usize>,
    /// `(constant id, value bits)` of the specialization-constant tunables.
    pub specialization: Vec<(u32, u32)>,
    /// `(name, value)` preprocessor defines of the define tunables.
    pub defines: Vec<(String, String)>,
    /// Writes the analysis targets (landed uv, distance, status; base uv;
    /// the cost model's counts).
    pub analysis: bool,
    /// Culls nothing and paints back faces magenta.
    pub flag_back_faces: bool,
    /// The line-polygon overlay of every drawn triangle.
    pub wireframe: bool,
    /// The eye is inside the relief shell: both faces rasterised, the
    /// fragment stage keeps the side its draw mode wants.
    pub inside: bool,
    /// The skirt of a true-displacement plane with walls: the walls' mesh
    /// through `glsl/skirt/` instead of the technique's stages (both faces
    /// rasterised, the fragment keeps the wall facing the eye).
    pub skirt: bool,
    /// A shell-riding technique's side walls of a plane seen from outside
    /// ([`DrawMode::OutsideWall`]): the draw modes' stages (as `inside`)
    /// with back faces culled. The walls are wound counter-clockwise seen
    /// from outside (`Mesh::slab_walls`), so only those facing the eye are
    /// rasterised: the fragment stage discarded the others, but llvmpipe
    /// ran the whole stage for them under its execution mask first.
    pub walls: bool,
    /// A double-sided material: culls nothing, back faces shaded with the
    /// flipped normal (`DOUBLE_SIDED_DEFINE`).
    pub double_sided: bool,
    /// The attachments it draws into.
    pub target: TargetFormats,
    /// A pass's accumulation target format (`None` outside a pass).
    pub accumulation: Option<AccumulationFormat>,
    /// Control points of a tessellated technique's patches: 3 (triangles)
    /// or 4 (quads); 0 without tessellation stages.
    pub patch_points: u32,
    /// asperity's own vertices, or a host mesh's buffers.
    pub vertex: VertexInput,
    /// `Some`: the depth-only variant of a host's shadow map or depth
    /// prepass (`render::host_depth`): no colour attachment, `target.depth`
    /// the host's depth format. The plan's own variants are never depth-only.
    pub depth_only: Option<DepthOnly>,
}

/// What a depth-only [`Variant`] keeps of its technique (see
/// `render::host_depth`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
pub struct DepthOnly {
    /// Runs the fragment stage (compiled with `ASP_DEPTH_ONLY`): a
    /// technique that moves depth or discards (the marchers, the skirt).
    /// Without it the pipeline has no fragment stage at all.
    pub fragment: bool,
    /// The host's depth bias, constant and slope factors as f32 bits
    /// (`(0, 0)`: none).
    pub bias_bits: (u32, u32),
}

impl Variant {
    /// `--explain`'s words for it.
    pub fn label(&self) -> String {
        let mut s = self.technique.to_string();
        if let (Some(k), Some(t)) = (self.pass, technique::find(self.technique))
            && let Some(p) = t.passes.get(k)
        {
            s.push_str(&format!(" pass {} ({})", k + 1, p.name));
        }
        if let Some(f) = self.accumulation {
            s.push_str(&format!(" into {}", accumulation_words(f)));
        }
        for (n, v) in &self.defines {
            s.push_str(&format!(" {n}={v}"));
        }
        if !self.specialization.is_empty() {
            let spec: Vec<String> = self
                .specialization
                .iter()
                .map(|(id, bits)| format!("{id}:{bits:#x}"))
                .collect();
            s.push_str(&format!(" spec [{}]", spec.join(" ")));
        }
        for (on, word) in [
            (self.analysis, " +analysis"),
            (self.flag_back_faces, " +back-face flag"),
            (self.wireframe, " (wireframe)"),
            (self.inside, " (both faces: inside the shell, side walls)"),
            (self.skirt, " (skirt: side walls)"),
            (self.walls, " (side walls from outside, back faces culled)"),
            (self.double_sided, " (double-sided)"),
            (
                matches!(self.vertex, VertexInput::Host(_)),
                " (the host's vertex buffers)",
            ),
        ] {
            if on {
                s.push_str(word);
            }
        }
        if let Some(d) = self.depth_only {
            s.push_str(if d.fragment {
                " (depth only)"
            } else {
                " (depth only, no fragment stage)"
            });
        }
        if self.target.is_host() {
            let t = self.target;
            s.push_str(&format!(
                " (host target {:?}/{:?} x{}{}{})",
                t.color,
                t.depth,
                t.samples,
                if t.encode_srgb { ", sRGB-encoded" } else { "" },
                t.subpass
                    .map(|p| format!(", render pass 0x{:x} subpass {}", p.render_pass, p.subpass))
                    .unwrap_or_default()
            ));
        }
        s
    }
}

/// Which pass of the frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum PassKind {
    /// Every single-pass object, and the clears.
    Main,
    /// Pass `k` of every multi-pass material that runs one.
    Material(usize),
    /// The accumulation target into the colour target.
    Encode,
}

/// One pass of the frame.
#[derive(Clone, Debug, Serialize)]
pub struct PlannedPass {
    /// `main`, `pass K (NAME)` or `encode`.
    pub name: String,
    /// What draws in it.
    pub kind: PassKind,
    /// The techniques that draw in it (empty for `encode`).
    pub techniques: Vec<&'static str>,
}

/// Bytes of the std140 blocks the renderer writes (glsl/common/bindings.glsl).
pub const MATERIAL_UBO_BYTES: u64 = 12 * 16;
/// Bytes of the object block: two matrices and four vec4s.
pub const OBJECT_UBO_BYTES: u64 = 2 * 64 + 5 * 16;
/// The frame block before the lights.
pub const FRAME_UBO_HEAD_BYTES: u64 = 64 + 3 * 16;

/// Every decision of a render, made before any GPU work
/// ([`Plan::new`]); `--explain` prints it.
#[derive(Clone, Debug, Serialize)]
pub struct Plan {
    /// The limits the plan was made for.
    pub device: DeviceLimits,
    /// The attachments every pipeline draws into.
    pub target: TargetFormats,
    /// Sets of per-frame uniform buffers (frame and object blocks), one per
    /// frame a host records before waiting for the oldest; 1 offscreen.
    pub frames_in_flight: u32,
    /// Measurement (texel fetches, the truth's formula) or hardware sampling.
    pub sampling: Sampling,
    /// The offscreen image's `[width, height]`, in pixels.
    pub image: [u32; 2],
    /// Linear RGB behind the objects.
    pub background: [f64; 3],
    /// The materials the objects use, sorted by name.
    pub materials: Vec<PlannedMaterial>,
    /// Material instances (one per reference Jacobian of a derived map).
    pub instances: Vec<PlannedInstance>,
    /// The objects, in scene order.
    pub objects: Vec<PlannedObject>,
    /// Every pipeline, once.
    pub variants: Vec<Variant>,
    /// The frame's passes in recording order.
    pub passes: Vec<PlannedPass>,
    /// The accumulation target's format, where a material draws in passes
    /// (built only then).
    pub accumulation: Option<AccumulationFormat>,
    /// Chord error per object (max, rms), world units.
    pub chord_errors: Vec<(String, f64, f64)>,
    /// Per tessellated object: factor mode, patches, predicted factors and
    /// how many patches clamp at the device's maximum.
    pub tessellation: Vec<TessReport>,
    /// Objects of marching techniques whose relief shell holds the eye:
    /// drawn from inside too.
    pub inside_shell: Vec<String>,
    /// Device workarounds in force.
    pub workarounds: Vec<Workaround>,
    /// One line each: inputs that render, but likely not as meant (the CLI
    /// prints them to stderr).
    pub warnings: Vec<String>,
    /// Per object with a height map: world units per texel along u and v
    /// at its uv centre.
    pub texel_sizes: Vec<(String, [f64; 2])>,
    /// Every texture and buffer the renderer uploads, in upload order.
    pub uploads: Vec<Upload>,
    /// What `technique = "auto"` chose, per object drawn with it
    /// ([`crate::render::auto`]).
    pub auto: Vec<crate::render::auto::Decision>,
    /// The scene as drawn once auto chose (`None`: no material says auto):
    /// what prepare builds from.
    #[serde(skip)]
    pub resolved: Option<std::sync::Arc<LoadedScene>>,
}

/// `--explain`'s words for an accumulation format.
pub fn accumulation_words(f: AccumulationFormat) -> &'static str {
    match f {
        AccumulationFormat::Unorm8 => "RGBA8 UNORM",
        AccumulationFormat::Float16 => "RGBA16F",
    }
}

/// The most frames in flight a host may ask for.
pub const MAX_FRAMES_IN_FLIGHT: u32 = 8;

/// The upload name suffix of per-frame uniform slot `slot` (none for the
/// first, so an offscreen plan names each block once).
pub fn slot_suffix(slot: u32) -> String {
    if slot == 0 {
        String::new()
    } else {
        format!("@{slot}")
    }
}

/// The upload name of an object's block for draw mode `mode` in slot `slot`.
pub fn object_block_item(name: &str, mode: DrawMode, slot: u32) -> String {
    let base = match mode {
        DrawMode::Outside => format!("{name}-object"),
        DrawMode::OutsideWall => format!("{name}-object-walls"),
        m => format!("{name}-object-inside-{}", m.shader_id()),
    };
    base + &slot_suffix(slot)
}

/// The scene-file name of a base surface's kind (`plane`, `sphere`, ...).
pub fn surface_kind(s: &BaseSurface) -> &'static str {
    match s {
        BaseSurface::Plane { .. } => "plane",
        BaseSurface::Sphere { .. } => "sphere",
        BaseSurface::Cylinder { .. } => "cylinder",
        BaseSurface::Torus { .. } => "torus",
        BaseSurface::Gltf(_) => "gltf",
    }
}

impl Plan {
    /// Whether any material draws in passes (then the frame has an
    /// accumulation target and an encode pass).
    pub fn multi_pass(&self) -> bool {
        self.materials
            .iter()
            .any(|m| matches!(m.pipelines, PipelineSet::Passes(_)))
    }

    /// Every technique the plan draws, in material order.
    pub fn techniques(&self) -> Vec<&'static TechniqueInfo> {
        let mut out: Vec<&'static TechniqueInfo> = Vec::new();
        for m in &self.materials {
            let t = m.tunables.technique();
            if !out.iter().any(|o| o.name == t.name) {
                out.push(t);
            }
        }
        out
    }

    /// Bytes of every upload whose kind `pick` accepts.
    pub fn bytes_of(&self, pick: impl Fn(&UploadKind) -> bool) -> u64 {
        self.uploads
            .iter()
            .filter(|u| pick(&u.kind))
            .map(|u| u.bytes)
            .sum()
    }
}
