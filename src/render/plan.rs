//! The plan: every decision about a scene, made before any GPU work.
//!
//! [`Plan::new`] reads the scene, the map headers (never their pixels) and
//! the device's limits, and decides: which height, albedo and derived maps
//! each material needs and the parameters of each precompute; the tunables
//! of each material, resolved once; every pipeline variant with its
//! specialization values and defines; each object's mesh density, chord
//! error and draw modes (from outside, or with the eye inside a plane's
//! relief shell the lowest level, the shell from behind and the side walls;
//! a plane with walls also its side walls from outside, or a displacement
//! technique's skirt);
//! the tessellation factors the TCS will choose (its CPU twin); the frame's
//! passes; the device workarounds in force; and the bytes of every upload.
//! It touches no Vulkan object, so `asperity render --explain --dry-run`
//! prints it without a device. The renderer ([`super::prepare`],
//! [`super::record`], [`super::submit`]) builds exactly what the plan names
//! and records what each item cost in a separate [`super::report::RenderReport`].

use crate::gpu::{AdapterInfo, RequiredFeatures};
use crate::render::derived::{self, PlannedDerived};
use crate::render::error::RenderError;
use crate::render::options::RenderOptions;
use crate::render::tess::{self, TessReport};

// The plan's vocabulary that modules before it share, at its old paths.
pub use crate::render::maps::{MapShape, NormalSource, height_texel_bytes};
pub use crate::render::options::TargetFormats;
pub use crate::render::report::{Upload, UploadKind};
pub use crate::render::tess::{default_density, object_density};
use crate::scene::camera::Camera;
use crate::scene::desc::{LightDesc, LoadedScene, MaterialDesc, ObjectDesc, ReliefSides, Sampling};
use crate::scene::maps::reference_jacobian;
use crate::scene::mesh::{Mesh, Vertex, chord_error};
use crate::scene::surface::BaseSurface;
use crate::surface::{AddressMode, BitDepth};
use crate::technique::{
    self, AccumulationFormat, MapKind, ParamKind, PassWhen, ResolvedTunables, TechniqueInfo,
};
use glam::{DMat4, DVec3};
use serde::Serialize;

/// What the plan knows of the device: the limits its decisions use.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DeviceLimits {
    /// The device's name, or what was assumed without one.
    pub device: String,
    /// No device was created (`--dry-run`): these are lavapipe's limits.
    pub assumed: bool,
    /// `maxImageDimension2D`: the largest image side, in pixels.
    pub max_image_dimension_2d: u32,
    /// `maxTessellationGenerationLevel`: factors clamp here.
    pub max_tessellation_level: u32,
    /// The driver is Mesa's llvmpipe (lavapipe), by driver id.
    pub lavapipe: bool,
    /// `maxMemoryAllocationSize`: the largest single image or buffer, in bytes.
    pub max_memory_allocation_size: u64,
    /// The largest device-local heap, in bytes (`u64::MAX`: unknown).
    pub device_memory_bytes: u64,
}

impl DeviceLimits {
    /// The limits of the device `info` describes.
    pub fn of(info: &AdapterInfo) -> DeviceLimits {
        DeviceLimits {
            device: info.name.clone(),
            assumed: false,
            max_image_dimension_2d: info.max_image_dimension_2d,
            max_tessellation_level: info.max_tessellation_generation_level,
            lavapipe: info.is_lavapipe,
            max_memory_allocation_size: info.max_memory_allocation_size,
            device_memory_bytes: info.device_local_heap_bytes,
        }
    }

    /// Lavapipe's limits (Mesa 22.3), for a plan made without a device.
    pub fn assumed_lavapipe() -> DeviceLimits {
        DeviceLimits {
            device: "none created (assumed: lavapipe's limits)".into(),
            assumed: true,
            max_image_dimension_2d: crate::limits::MAX_IMAGE_SIDE,
            max_tessellation_level: 64,
            lavapipe: true,
            max_memory_allocation_size: 1 << 31,
            device_memory_bytes: u64::MAX,
        }
    }
}

/// Patches per tessellated draw under the lavapipe workaround. lavapipe
/// (Mesa 22.3.6) drops and garbles tessellated primitives when one draw
/// emits many (bricks-plane at one segment per texel, 1.25 M of 1.49 M
/// triangles drawn, holes and stray triangles, in one draw; the
/// clipping-primitive count still moves by a few per 100 000 between 8 and
/// 2 patches per draw and is stable from 2 down to 1), and its cost per
/// triangle grows with the draw's size (level 32 on 128 patches at 64x64
/// pixels: 1.9 s in draws of 64 patches, 0.32 s in draws of 8, 0.09 s in
/// draws of 2). Small draws avoid both. The limit is in patches, not
/// triangles: grouping low-level patches up to two level-64 patches' worth
/// of triangles a draw (104 patches at fixed level 8 on bricks-plane) lost
/// 5 % of the clipping primitives (25 056 of 26 462) and saved no time at
/// 64x64. Other drivers draw all of an object's patches at once.
pub const PATCHES_PER_DRAW: u32 = 2;

/// A device-specific workaround the plan applies, and why.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Workaround {
    /// Its stable name (`--explain` prints it).
    pub name: &'static str,
    /// What goes wrong without it, and what it does.
    pub why: &'static str,
}

/// The lavapipe tessellation workaround.
pub const LAVAPIPE_PATCH_SPLIT: Workaround = Workaround {
    name: "lavapipe-patch-split",
    why: "lavapipe drops tessellated primitives and slows down in large tessellated draws: tessellated objects are drawn 2 patches per draw",
};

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
    /// Where its normal map comes from (None: its technique reads none).
    pub normal: Option<NormalSource>,
    /// For a derived normal map: the distinct reference Jacobians
    /// `(|P_u|, |P_v|)` of the objects using this material, in object order;
    /// one map is derived for each (see [`reference_jacobian`]).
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
    /// The pipeline of [`DrawMode::OutsideWall`]: the both-faces one for a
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
/// `asp_red_cell`): see [`height_gather`].
pub const HEIGHT_GATHER_DEFINE: &str = "ASP_HEIGHT_GATHER";

/// The defines only a fragment stage reads (a vertex stage compiled
/// without them keeps one SPIR-V for every pipeline of its material).
pub const FRAGMENT_DEFINES: [&str; 2] = [DRAW_MODES_DEFINE, HEIGHT_GATHER_DEFINE];

/// A shell-riding technique's height samples can be gathered: measurement
/// sampling (the renderer's one sampler then filters nothing and wraps by
/// repeat), the material addressed `repeat`, its sampled height map a power
/// of two a side (the sampler's wrap is then the mask asp_address takes).
fn height_gather(
    rides_shell: bool,
    sampling: Sampling,
    address: AddressMode,
    height_sampled: bool,
    height: Option<MapShape>,
) -> bool {
    rides_shell
        && sampling == Sampling::Measurement
        && address == AddressMode::Repeat
        && height_sampled
        && height.is_some_and(|h| h.width.is_power_of_two() && h.height.is_power_of_two())
}

/// The material's shaders address at least one texture with `asp_address`
/// (the sampled height map, the albedo map, the derived maps') and every
/// one is a power of two along both axes (a material with none, vertex-lit,
/// keeps its variant as it was).
fn pow2_maps(
    height_sampled: bool,
    height: Option<MapShape>,
    albedo: Option<[u32; 2]>,
    derived: &[PlannedDerived],
) -> bool {
    let mut sizes: Vec<[u32; 2]> = derived.iter().flat_map(derived::addressed_sizes).collect();
    if height_sampled && let Some(h) = height {
        sizes.push([h.width, h.height]);
    }
    sizes.extend(albedo);
    !sizes.is_empty()
        && sizes
            .iter()
            .all(|s| s[0].is_power_of_two() && s[1].is_power_of_two())
}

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
    /// Writes the analysis targets (landed uv, distance, status; base uv).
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
    /// The attachments it draws into.
    pub target: TargetFormats,
    /// A pass's accumulation target format (`None` outside a pass).
    pub accumulation: Option<AccumulationFormat>,
    /// Control points of a tessellated technique's patches: 3 (triangles)
    /// or 4 (quads); 0 without tessellation stages.
    pub patch_points: u32,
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
        ] {
            if on {
                s.push_str(word);
            }
        }
        if self.target.is_host() {
            let t = self.target;
            s.push_str(&format!(
                " (host target {:?}/{:?} x{})",
                t.color, t.depth, t.samples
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

fn input(e: impl std::fmt::Display) -> RenderError {
    RenderError::Input(e.to_string())
}

/// The size and depth of the height map material `m` describes.
fn height_shape(
    scene: &LoadedScene,
    name: &str,
    m: &MaterialDesc,
) -> Result<Option<MapShape>, RenderError> {
    crate::scene::maps::material_height_shape(scene, name, m)
        .map(|s| s.map(MapShape::of))
        .map_err(input)
}

/// Whether a pass runs for material `m` (its tunables `tunables`) in a
/// scene lit by `lights`.
fn pass_runs(
    pass: &technique::PassDesc,
    tunables: &ResolvedTunables,
    lights: &[LightDesc],
) -> bool {
    match pass.when {
        PassWhen::Always => true,
        PassWhen::ColoredLight => {
            let Some(first) = lights.first() else {
                return false;
            };
            let c = match first {
                LightDesc::Directional { color, .. } | LightDesc::Point { color, .. } => *color,
            };
            let grey = c[0] == c[1] && c[1] == c[2];
            !grey || tunables.get("colored_light") != 0.0
        }
        PassWhen::Choice { param, option } => {
            let Some(ParamKind::Choice { options }) =
                tunables.technique().param(param).map(|p| p.kind)
            else {
                return false;
            };
            options
                .iter()
                .position(|o| *o == option)
                .is_some_and(|i| tunables.get(param) == i as f64)
        }
    }
}

/// `--explain`'s words for an accumulation format.
pub fn accumulation_words(f: AccumulationFormat) -> &'static str {
    match f {
        AccumulationFormat::Unorm8 => "RGBA8 UNORM",
        AccumulationFormat::Float16 => "RGBA16F",
    }
}

/// Whether the renderer draws `o` from inside its relief shell: the eye
/// lies between the lowest relief (s z0 below the base) and the outer shell
/// (s (1 - z0) above it), `o`'s technique can march from inside, and the
/// base is a plane. On a curved base the march's local plane is no model of
/// a ray that runs from a distant eye through the curved slab (a sphere with
/// the eye in its shell: uv p99 40 texels at 128 steps), so there the shell
/// is drawn from outside only.
pub fn eye_inside_shell(camera: &Camera, o: &ObjectDesc, m: &MaterialDesc) -> bool {
    if !technique::find(&m.technique).is_some_and(|t| t.marches_from_inside)
        || !matches!(o.surface, BaseSurface::Plane { .. })
    {
        return false;
    }
    let eye = object_model_view(camera, o)
        .inverse()
        .transform_point3(DVec3::ZERO);
    let scale = o.transform.scale.unwrap_or(1.0);
    o.surface.offset_along_normal(eye).is_some_and(|d| {
        let d = d * scale;
        d > -m.height_scale * m.z0 && d < m.height_scale * (1.0 - m.z0)
    })
}

/// Whether the renderer draws `o`'s side walls from outside
/// ([`DrawMode::OutsideWall`], with the both-faces pipeline): a plane whose
/// `relief_sides` are walls, with a relief (height scale above 0), under a
/// single-pass shell-riding technique (the per-pixel marchers and vdm). A
/// marcher goes on from a wall point above the surface; vdm, which does not
/// march, draws the wall's own hits only. A host frame draws them too (the
/// fragment stage keeps the walls that face its moving camera).
pub fn draws_walls_outside(o: &ObjectDesc, m: &MaterialDesc) -> bool {
    technique::find(&m.technique).is_some_and(|t| t.rides_shell && !t.is_multi_pass())
        && has_walls(o, m)
}

/// A plane whose relief is a closed block with walls to draw.
fn has_walls(o: &ObjectDesc, m: &MaterialDesc) -> bool {
    matches!(o.surface, BaseSurface::Plane { .. })
        && o.relief_sides == ReliefSides::Walls
        && m.height_scale > 0.0
}

/// Whether the renderer draws a skirt for `o` ([`DrawMode::OutsideWall`]
/// through `glsl/skirt/`): a plane with walls under a single-pass
/// technique that displaces its vertices (tess- and mesh-displacement).
pub fn draws_skirt(o: &ObjectDesc, m: &MaterialDesc) -> bool {
    technique::find(&m.technique).is_some_and(|t| {
        !t.is_multi_pass()
            && matches!(
                t.base_mesh,
                technique::BaseMesh::Patches { .. } | technique::BaseMesh::DensePatches { .. }
            )
    }) && has_walls(o, m)
}

/// Where uv up to `max_uv` is held in f32 coarser than 1/16 texel of a
/// map `side` texels across: the spacing there in texels, and the power of
/// two the tile must stay below for 1/16 texel. `None` where it is finer.
pub fn f32_uv_spacing(max_uv: f64, side: u32) -> Option<(f64, f64)> {
    if !(max_uv.is_finite() && max_uv > 0.0) {
        return None;
    }
    // f32's spacing at |u| in [2^e, 2^(e+1)) is 2^(e-23).
    let e = max_uv.log2().floor();
    let spacing = (e - 23.0).exp2() * f64::from(side);
    if spacing <= 1.0 / 16.0 {
        return None;
    }
    let below = (20.0 - f64::from(side).log2().ceil()).exp2();
    Some((spacing, below))
}

/// Area of a simple polygon (vertices in order), square pixels.
fn polygon_area(p: &[glam::DVec2]) -> f64 {
    let n = p.len();
    (0..n)
        .map(|i| p[i].perp_dot(p[(i + 1) % n]))
        .sum::<f64>()
        .abs()
        * 0.5
}

/// Convex hull of `points` (Andrew's monotone chain), in order.
fn convex_hull(mut points: Vec<glam::DVec2>) -> Vec<glam::DVec2> {
    points.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    if points.len() < 3 {
        return points;
    }
    let turn = |o: glam::DVec2, a: glam::DVec2, b: glam::DVec2| (a - o).perp_dot(b - o);
    let mut hull: Vec<glam::DVec2> = Vec::new();
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &glam::DVec2>> = if pass == 0 {
            Box::new(points.iter())
        } else {
            Box::new(points.iter().rev())
        };
        for &q in iter {
            while hull.len() >= start + 2
                && turn(hull[hull.len() - 2], hull[hull.len() - 1], q) <= 0.0
            {
                hull.pop();
            }
            hull.push(q);
        }
        hull.pop();
    }
    hull
}

/// Where the eye sits in an object's relief slab (see [`eye_in_slab`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EyeInSlab {
    /// The eye's offset from the base along its normal, world units.
    pub offset: f64,
    /// The slab's range of offsets: the lowest relief `-s z0` and the
    /// outer shell `s (1 - z0)`.
    pub range: (f64, f64),
    /// On a plane: the eye lies outside the plane's rectangle, beside the
    /// slab rather than over it.
    pub beside: bool,
}

/// The eye's place in `o`'s relief slab when its offset along the base's
/// normal lies between the lowest relief and the outer shell, inside the
/// slab (on any base) or beside it (off a plane's edges, within its range
/// of heights); `None` when the eye is above or below the slab. A
/// shell-riding technique draws the shell from outside, which an eye there
/// sees from behind: the renderer draws such an object from inside only
/// for a marching technique over a plane with the eye over it
/// ([`eye_inside_shell`]); otherwise the plan warns (the relief is taller
/// than the camera's distance allows).
pub fn eye_in_slab(camera: &Camera, o: &ObjectDesc, m: &MaterialDesc) -> Option<EyeInSlab> {
    let eye = object_model_view(camera, o)
        .inverse()
        .transform_point3(DVec3::ZERO);
    let scale = o.transform.scale.unwrap_or(1.0);
    let (offset, beside) = match (&o.surface, o.surface.offset_along_normal(eye)) {
        (_, Some(d)) => (d, false),
        (BaseSurface::Plane { .. }, None) => (eye.y, true),
        (_, None) => return None,
    };
    let offset = offset * scale;
    // `+ 0.0`: no "-0" printed for z0 = 0.
    let range = (-m.height_scale * m.z0 + 0.0, m.height_scale * (1.0 - m.z0));
    (m.height_scale > 0.0 && offset > range.0 && offset < range.1).then_some(EyeInSlab {
        offset,
        range,
        beside,
    })
}

/// The warning of an eye in the slab of object `name` ([`eye_in_slab`]),
/// with the height scale below which the eye is out of it.
fn slab_warning(
    name: &str,
    material: &str,
    m: &MaterialDesc,
    t: &TechniqueInfo,
    o: &ObjectDesc,
    eye: &EyeInSlab,
) -> String {
    let place = if eye.beside {
        "beside the plane (off its edges, within the slab's heights)".to_string()
    } else if matches!(o.surface, BaseSurface::Plane { .. }) {
        format!(
            "inside the slab over the plane ({} is not drawn from inside)",
            t.name
        )
    } else {
        format!(
            "inside the slab of the {} (a curved base is drawn from outside only)",
            surface_kind(&o.surface)
        )
    };
    let limit = if eye.offset >= 0.0 {
        (m.z0 < 1.0).then(|| eye.offset / (1.0 - m.z0))
    } else {
        (m.z0 > 0.0).then(|| -eye.offset / m.z0)
    };
    format!(
        "{name}: the relief is taller than the camera's distance allows: the eye is {:.4} world units from the base, {place}, and the slab spans {:.4}..{:.4} (materials.{material}.height_scale {}, z0 {}); {} draws the relief's shell from outside, which the eye sees from behind, so the object may draw nothing{}",
        eye.offset,
        eye.range.0,
        eye.range.1,
        m.height_scale,
        m.z0,
        t.name,
        limit.map_or(String::new(), |l| format!(
            " (a height_scale below {l:.4} keeps the eye out of the slab)"
        ))
    )
}

/// Camera-relative model-view of an object (f64), as its UBO holds it.
pub fn object_model_view(camera: &Camera, o: &ObjectDesc) -> DMat4 {
    let rotation = crate::scene::rotation(&o.transform);
    let scale = o.transform.scale.unwrap_or(1.0);
    camera.view_from_offset(DVec3::from(o.transform.translation))
        * DMat4::from_mat3(rotation)
        * DMat4::from_scale(DVec3::splat(scale))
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

fn mesh_bytes(surface: &BaseSurface, density: [u32; 2]) -> (u64, u64) {
    let (vertices, triangles) = crate::scene::mesh::planned_size(surface, density);
    (vertices * u64::from(Vertex::STRIDE), 3 * triangles * 4)
}

/// The slab walls' vertex and index bytes (four quads).
const WALL_BYTES: u64 = 16 * Vertex::STRIDE as u64 + 24 * 4;

struct Builder<'a> {
    scene: &'a LoadedScene,
    options: &'a RenderOptions,
    plan: Plan,
    /// The first multi-pass material and its accumulation format.
    accumulation_of: Option<(String, AccumulationFormat)>,
}

impl Builder<'_> {
    fn variant(&mut self, v: Variant) -> usize {
        match self.plan.variants.iter().position(|x| *x == v) {
            Some(i) => i,
            None => {
                self.plan.variants.push(v);
                self.plan.variants.len() - 1
            }
        }
    }

    fn upload(&mut self, item: impl Into<String>, kind: UploadKind, bytes: u64) {
        self.plan.uploads.push(Upload {
            item: item.into(),
            kind,
            bytes,
        });
    }

    /// The materials the objects name, sorted, with their maps, derived
    /// maps and pipelines.
    fn materials(&mut self, camera: &Camera) -> Result<(), RenderError> {
        let desc = &self.scene.desc;
        let mut used: Vec<&String> = desc.objects.iter().map(|o| &o.material).collect();
        used.sort();
        used.dedup();
        for name in used {
            let Some(m) = desc.materials.get(name) else {
                continue;
            };
            let Some(t) = technique::find(&m.technique) else {
                continue;
            };
            let pm = self.material(name, m, t, camera)?;
            self.plan.materials.push(pm);
        }
        Ok(())
    }

    fn material(
        &mut self,
        name: &str,
        m: &MaterialDesc,
        t: &'static TechniqueInfo,
        camera: &Camera,
    ) -> Result<PlannedMaterial, RenderError> {
        let desc = &self.scene.desc;
        let tunables = ResolvedTunables::resolve(t, name, m).map_err(input)?;
        let needs_height = t.uses(MapKind::Height) || t.uses(MapKind::Displacement);
        let given = self.scene.memory_maps().normals.get(name);
        let normal = t
            .uses(MapKind::Normal)
            .then(|| match (given, &m.normal_map) {
                (Some(img), _) => NormalSource::Pixels([img.width(), img.height()]),
                (None, Some(p)) => NormalSource::Loaded(self.scene.resolve(p)),
                (None, None) => NormalSource::Derived,
            });
        let objects: Vec<&ObjectDesc> =
            desc.objects.iter().filter(|o| o.material == name).collect();
        let mut derived_for: Vec<[f64; 2]> = Vec::new();
        if matches!(normal, Some(NormalSource::Derived)) {
            for o in &objects {
                let j = reference_jacobian(o);
                if !derived_for.contains(&j) {
                    derived_for.push(j);
                }
            }
        }
        let height = needs_height || matches!(normal, Some(NormalSource::Derived));
        let height_map = if height {
            height_shape(self.scene, name, m)?
        } else {
            None
        };
        let albedo_size =
            crate::scene::maps::material_albedo_size(self.scene, name, m).map_err(input)?;
        let input_of = derived::PlanInput {
            scene: self.scene,
            material: name,
            desc: m,
            tunables: &tunables,
            height: height_map,
            normal: normal.as_ref(),
            objects: &objects,
        };
        let planned: Vec<PlannedDerived> = t
            .derived_kinds(&tunables)
            .iter()
            .map(|k| derived::plan(*k, &input_of))
            .collect::<Result<_, _>>()?;
        let mut defines = tunables.defines();
        if pow2_maps(needs_height, height_map, albedo_size, &planned) {
            defines.push((POW2_MAPS_DEFINE.to_string(), "1".to_string()));
        }
        if self.plan.sampling == Sampling::Hardware {
            defines.push((HARDWARE_SAMPLING_DEFINE.to_string(), "1".to_string()));
        }
        if albedo_size.is_some() {
            defines.push((ALBEDO_MAP_DEFINE.to_string(), "1".to_string()));
        }
        if height_gather(
            t.rides_shell,
            self.plan.sampling,
            m.address,
            needs_height,
            height_map,
        ) {
            defines.push((HEIGHT_GATHER_DEFINE.to_string(), "1".to_string()));
        }
        let base = Variant {
            technique: t.name,
            pass: None,
            specialization: tunables.specialization(),
            defines,
            analysis: self.options.analysis,
            flag_back_faces: self.options.flag_back_faces,
            wireframe: false,
            inside: false,
            skirt: false,
            target: self.options.target,
            accumulation: None,
            patch_points: match (t.stages.tess_control, t.quad_patches(&tunables)) {
                (None, _) => 0,
                (Some(_), false) => 3,
                (Some(_), true) => 4,
            },
        };
        let host = self.options.target.is_host();
        if host && t.is_multi_pass() {
            return Err(input(format!(
                "materials.{name}.technique: '{}' draws in {} passes into its own accumulation target; a host frame records single-pass techniques only",
                t.name,
                t.passes.len()
            )));
        }
        let accumulation = t.accumulation_format(&tunables);
        if let Some(f) = accumulation {
            // One accumulation target per frame: every multi-pass material
            // of the scene must draw into the same format.
            match self.accumulation_of {
                Some((ref other, g)) if g != f => {
                    return Err(input(format!(
                        "materials.{name}: '{}' draws into an {} accumulation target, but materials.{other} into {}; a frame has one (give both the same mode)",
                        t.name,
                        accumulation_words(f),
                        accumulation_words(g)
                    )));
                }
                Some(_) => {}
                None => self.accumulation_of = Some((name.to_string(), f)),
            }
        }
        let pipelines = if t.is_multi_pass() {
            let mut passes = Vec::new();
            for (i, pass) in t.passes.iter().enumerate() {
                if pass_runs(pass, &tunables, &desc.lights) {
                    let v = self.variant(Variant {
                        pass: Some(i),
                        accumulation,
                        ..base.clone()
                    });
                    passes.push((i, v));
                }
            }
            PipelineSet::Passes(passes)
        } else {
            PipelineSet::Single(self.variant(base.clone()))
        };
        // A host frame's camera moves: it records the outside draws only.
        let held = !host && objects.iter().any(|o| eye_inside_shell(camera, o, m));
        // The walls from outside: the fragment stage picks the faces, so a
        // host frame's moving camera draws them too.
        let walled = objects.iter().any(|o| draws_walls_outside(o, m));
        let mut mode_defines = base.defines.clone();
        mode_defines.push((DRAW_MODES_DEFINE.to_string(), "1".to_string()));
        let inside = ((held || walled) && !t.is_multi_pass()).then(|| {
            self.variant(Variant {
                inside: true,
                defines: mode_defines.clone(),
                ..base.clone()
            })
        });
        let skirt = objects.iter().any(|o| draws_skirt(o, m)).then(|| {
            self.variant(Variant {
                skirt: true,
                defines: mode_defines,
                ..base.clone()
            })
        });
        let walls = skirt.or(inside.filter(|_| walled));
        let overlay = self.options.wireframe.then(|| {
            self.variant(Variant {
                wireframe: true,
                ..base.clone()
            })
        });
        Ok(PlannedMaterial {
            name: name.to_string(),
            technique: t.name,
            tunables,
            height,
            height_sampled: needs_height,
            height_map,
            normal,
            derived_for,
            derived: planned,
            albedo_map: albedo_size.is_some(),
            albedo_size,
            pipelines,
            inside,
            walls,
            overlay,
        })
    }

    /// Every material's uploads and instances, in the order the renderer
    /// makes them: height, albedo, then per instance its derived maps and
    /// its material block.
    fn material_uploads(&mut self) {
        let hardware = self.plan.sampling == Sampling::Hardware;
        self.upload("dummy", UploadKind::Texture { mips: false }, 4);
        for (mi, pm) in self.plan.materials.clone().iter().enumerate() {
            if pm.height_sampled {
                let shape = pm.height_map.unwrap_or(MapShape {
                    width: 1,
                    height: 1,
                    bits: 16,
                    channels: 1,
                });
                self.upload(
                    format!("{}-height", pm.name),
                    UploadKind::Texture { mips: hardware },
                    height_texel_bytes(&shape),
                );
            }
            if let Some([w, h]) = pm.albedo_size {
                self.upload(
                    format!("{}-albedo", pm.name),
                    UploadKind::Texture { mips: hardware },
                    u64::from(w) * u64::from(h) * 16,
                );
            }
            for (k, jacobian) in pm.instances().into_iter().enumerate() {
                for d in &pm.derived {
                    for (item, kind, bytes) in derived::uploads(d, &pm.name, k, hardware) {
                        self.upload(item, kind, bytes);
                    }
                }
                self.upload(
                    format!("{}-material", pm.name),
                    UploadKind::Uniform,
                    MATERIAL_UBO_BYTES,
                );
                self.plan.instances.push(PlannedInstance {
                    material: mi,
                    jacobian,
                });
            }
        }
    }

    fn objects(&mut self, camera: &Camera) -> Result<(), RenderError> {
        let desc = &self.scene.desc;
        let max_level = self.plan.device.max_tessellation_level;
        for (i, o) in desc.objects.iter().enumerate() {
            let name = o.name.clone().unwrap_or_else(|| format!("object{i}"));
            let Some(mi) = self
                .plan
                .materials
                .iter()
                .position(|pm| pm.name == o.material)
            else {
                return Err(input(format!(
                    "objects[{i}].material: unknown material '{}'",
                    o.material
                )));
            };
            let pm = self.plan.materials[mi].clone();
            let m = &desc.materials[&o.material];
            let t = pm.tunables.technique();
            let map = pm.height_map.map(|s| s.size());
            let [nu, nv] = tess::base_density(t, &pm.tunables, o, map);
            let mut triangles = crate::scene::mesh::planned_size(&o.surface, [nu, nv]).1;
            if triangles > crate::scene::mesh::MAX_TRIANGLES {
                return Err(input(format!(
                    "{name}: [{nu}, {nv}] quads ({triangles} triangles) exceed {}; lower the technique's level",
                    crate::scene::mesh::MAX_TRIANGLES
                )));
            }
            let mesh_error = |e: crate::scene::mesh::MeshError| input(format!("{name}: {e}"));
            let chord = chord_error(&o.surface, nu, nv).map_err(mesh_error)?;
            let s = o.transform.scale.unwrap_or(1.0);
            self.plan
                .chord_errors
                .push((name.clone(), chord.max * s, chord.rms * s));
            if let Some(shape) = pm.height_map {
                self.map_checks(&name, o, m, &shape, camera);
            }
            let tessellated = t.stages.tess_control.is_some();
            if o.surface.mesh_base().is_some()
                && pm
                    .derived
                    .iter()
                    .any(|d| matches!(d, PlannedDerived::TessBound { .. }))
            {
                // The bound is laid on an analytic base's regular patch grid
                // (surface/tess_bound.rs); a mesh's triangles are no grid.
                return Err(input(format!(
                    "{name}: material '{}' ({}) needs the tessellation error bound, which is laid on an analytic base's regular patch grid; an imported glTF mesh has none: pick another mode of the technique",
                    o.material, t.name
                )));
            }
            if o.surface.mesh_base().is_some() && t.quad_patches(&pm.tunables) {
                // Quad patches are the cells of an analytic base's grid.
                return Err(input(format!(
                    "{name}: material '{}' ({}) asks for quad patches, which are the cells of an analytic base's patch grid; an imported glTF mesh's patches are its triangles: use the triangle domain",
                    o.material, t.name
                )));
            }
            if o.surface.mesh_base().is_some() && t.adaptive_mesh(&pm.tunables).is_some() {
                // The adaptive mesh's cells are the analytic base's patch grid.
                return Err(input(format!(
                    "{name}: material '{}' ({}) asks for the adaptive mesh, whose cells are an analytic base's regular patch grid; an imported glTF mesh has none: pick another mode of the technique",
                    o.material, t.name
                )));
            }
            // The bound's table and the error mode's view need the height
            // map's pixels (the one prediction that reads them).
            let height = || -> Result<crate::surface::HeightMap, RenderError> {
                match crate::scene::maps::material_height(self.scene, &pm.name, m).map_err(input)? {
                    Some(h) => Ok(h),
                    None => crate::surface::HeightMap::from_fn(1, 1, BitDepth::Sixteen, |_, _| 0.0)
                        .map_err(input),
                }
            };
            let error_view = || {
                let (lo, hi) = o.surface.uv_bounds();
                let viewport = glam::DVec2::new(camera.width as f64, camera.height as f64);
                tess::ErrorView {
                    uv_bounds: [lo[0] as f32, lo[1] as f32, hi[0] as f32, hi[1] as f32],
                    px_per_unit: tess::pixels_per_unit(&camera.projection(), viewport, s),
                    pad: (s * m.height_scale.abs() * m.z0.max(1.0 - m.z0)) as f32,
                }
            };
            let mut cell_levels = None;
            let quad_grid = t
                .quad_patches(&pm.tunables)
                .then(|| tess::patch_layout(t, &pm.tunables, o, map));
            let mut mesh_size = mesh_bytes(&o.surface, [nu, nv]);
            if quad_grid.is_some() {
                // Four indices a patch, not six a grid quad.
                mesh_size.1 = mesh_size.1 / 6 * 4;
            }
            if let Some(a) = t.adaptive_mesh(&pm.tunables) {
                let g = {
                    let texels = pm.tunables.get("patch_texels");
                    let (w, h) = map.unwrap_or((1, 1));
                    tess::patch_density(&o.surface, w, h, texels)
                };
                let table =
                    tess::error_table_for(&o.surface, g, &height()?, m).map_err(mesh_error)?;
                let levels = tess::adaptive_levels(
                    &table,
                    &error_view(),
                    pm.tunables.get(a.max_error_px) as f32,
                    &o.surface,
                    &object_model_view(camera, o),
                );
                let mesh = Mesh::adaptive(&o.surface, g[0], g[1], &levels).map_err(mesh_error)?;
                triangles = mesh.triangle_count() as u64;
                mesh_size = (
                    (mesh.vertices.len() * Vertex::STRIDE as usize) as u64,
                    (mesh.indices.len() * 4) as u64,
                );
                cell_levels = Some(AdaptiveCells {
                    grid: g,
                    levels,
                    max_error_px: pm.tunables.get(a.max_error_px),
                });
            }
            if tessellated {
                let mesh = match &quad_grid {
                    Some(g) => Mesh::quad_patches(&o.surface, g),
                    None => Mesh::tessellate(&o.surface, nu, nv),
                }
                .map_err(mesh_error)?;
                let p = tess::FactorParams::of(&pm.tunables, map.unwrap_or((1, 1)));
                let mv = object_model_view(camera, o);
                let table = match pm
                    .derived
                    .iter()
                    .find(|d| matches!(d, PlannedDerived::TessBound { .. }))
                {
                    Some(d) => derived::tess_error_table(d, &height()?, m),
                    None => None,
                };
                let view = table.as_ref().map(|t| (t, error_view()));
                self.plan.tessellation.push(tess::predict(
                    &name,
                    &p,
                    &mesh,
                    &mv,
                    camera,
                    max_level,
                    view,
                    quad_grid.is_some(),
                ));
            }
            let (vb, ib) = mesh_size;
            self.upload(format!("{name}-vertices"), UploadKind::Buffer, vb);
            self.upload(format!("{name}-indices"), UploadKind::Buffer, ib);
            let mut draws = vec![DrawMode::Outside];
            let mut walls = false;
            let inside = !self.options.target.is_host()
                && pm.inside.is_some()
                && eye_inside_shell(camera, o, m);
            let outside_walls =
                !inside && pm.walls.is_some() && (draws_walls_outside(o, m) || draws_skirt(o, m));
            // Where the walls are drawn the slab's sides are too.
            if !inside && !outside_walls && t.base_mesh == technique::BaseMesh::Scene {
                self.grazing_check(&name, o, m, camera);
            }
            if inside {
                self.plan.inside_shell.push(name.clone());
                draws.extend([
                    DrawMode::InsideBase,
                    DrawMode::InsideShell,
                    DrawMode::InsideWall,
                ]);
            } else {
                if outside_walls {
                    draws.push(DrawMode::OutsideWall);
                }
                // Beside a plane's edges its walls face the eye.
                if t.rides_shell
                    && let Some(eye) = eye_in_slab(camera, o, m)
                    && !(eye.beside && outside_walls)
                {
                    self.plan
                        .warnings
                        .push(slab_warning(&name, &o.material, m, t, o, &eye));
                }
            }
            for slot in 0..self.plan.frames_in_flight {
                for mode in &draws {
                    self.upload(
                        object_block_item(&name, *mode, slot),
                        UploadKind::Uniform,
                        OBJECT_UBO_BYTES,
                    );
                }
            }
            if draws.len() > 1 && matches!(o.surface, BaseSurface::Plane { .. }) {
                walls = true;
                self.upload(format!("{name}-walls"), UploadKind::Buffer, WALL_BYTES);
            }
            let jacobian = if matches!(pm.normal, Some(NormalSource::Derived)) {
                reference_jacobian(o)
            } else {
                [1.0, 1.0]
            };
            let Some(instance) = self
                .plan
                .instances
                .iter()
                .position(|x| x.material == mi && x.jacobian == jacobian)
            else {
                return Err(input(format!(
                    "objects[{i}].material: unknown material '{}'",
                    o.material
                )));
            };
            let split = tessellated && self.plan.device.lavapipe;
            if split && !self.plan.workarounds.contains(&LAVAPIPE_PATCH_SPLIT) {
                self.plan.workarounds.push(LAVAPIPE_PATCH_SPLIT);
            }
            self.plan.objects.push(PlannedObject {
                name,
                material: o.material.clone(),
                material_index: mi,
                instance,
                surface: surface_kind(&o.surface).to_string(),
                density: cell_levels.as_ref().map_or([nu, nv], |c| c.grid),
                triangles,
                draws,
                walls,
                sides: matches!(o.surface, BaseSurface::Plane { .. }).then_some(o.relief_sides),
                patches_per_draw: if split { PATCHES_PER_DRAW } else { 0 },
                quad_grid,
                tessellated,
                cell_levels,
            });
        }
        Ok(())
    }

    /// World units per texel of `o`'s height map, and the warnings a map
    /// deserves on this object: a plane whose aspect differs from its
    /// map's by more than 1 % (the map is stretched), an 8-bit map whose
    /// height step exceeds a pixel at the object's distance (it terraces).
    fn map_checks(
        &mut self,
        name: &str,
        o: &ObjectDesc,
        m: &MaterialDesc,
        shape: &MapShape,
        camera: &Camera,
    ) {
        let [ju, jv] = reference_jacobian(o);
        let texel = [ju / f64::from(shape.width), jv / f64::from(shape.height)];
        self.plan.texel_sizes.push((name.to_string(), texel));
        if let BaseSurface::Plane { size, tile, .. } = o.surface {
            let world = (size[0] / tile[0]) / (size[1] / tile[1]);
            let map = f64::from(shape.width) / f64::from(shape.height);
            let off = (world / map - 1.0).abs();
            if off > 0.01 {
                self.plan.warnings.push(format!(
                    "{name}: the plane's tile is {:.4}x{:.4} world units but its height map is {}x{} texels: the map is stretched {:.1} % along one side",
                    size[0] / tile[0],
                    size[1] / tile[1],
                    shape.width,
                    shape.height,
                    100.0 * off
                ));
            }
        }
        if let BaseSurface::Plane { tile, .. } = o.surface {
            let side = shape.width.max(shape.height);
            if let Some((spacing, below)) = f32_uv_spacing(tile[0].abs().max(tile[1].abs()), side) {
                self.plan.warnings.push(format!(
                    "{name}: its uv reaches {:e}, where f32 holds uv to {spacing:.3} texels of its {}x{} map: the relief is quantised (every technique, the analysis targets; the truth is f64); keep the tile below {below} for 1/16-texel uv",
                    tile[0].abs().max(tile[1].abs()),
                    shape.width,
                    shape.height
                ));
            }
        }
        if shape.bits == 8 && m.height_scale > 0.0 {
            let step = m.height_scale / 255.0;
            let centre = object_model_view(camera, o).transform_point3(DVec3::ZERO);
            let distance = centre.length().max(camera.near);
            let pixel = 2.0 * distance * (0.5 * camera.fov_y_deg.to_radians()).tan()
                / f64::from(camera.height);
            if step > pixel {
                self.plan.warnings.push(format!(
                    "{name}: its 8-bit height map steps {step:.4e} world units ({:.2} pixels at its distance): the relief terraces; a 16-bit map steps 257x finer",
                    step / pixel
                ));
            }
        }
    }

    /// Warns where a plane's relief top covers less than half the pixels
    /// its slab spans (a view within a fraction of a degree of the plane,
    /// from outside the shell): a technique that draws on the base mesh
    /// shades only where the top rasterises, while the truth also sees the
    /// slab's sides.
    fn grazing_check(&mut self, name: &str, o: &ObjectDesc, m: &MaterialDesc, camera: &Camera) {
        let BaseSurface::Plane { size, .. } = o.surface else {
            return;
        };
        if m.height_scale <= 0.0 {
            return;
        }
        let scale = o.transform.scale.unwrap_or(1.0);
        let rotation = crate::scene::rotation(&o.transform);
        let origin = DVec3::from(o.transform.translation);
        let (lo, hi) = (-m.height_scale * m.z0, m.height_scale * (1.0 - m.z0));
        let mut top = Vec::new();
        let mut all = Vec::new();
        for (y, is_top) in [(hi, true), (lo, false)] {
            for [x, z] in [[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]] {
                let local = DVec3::new(x * size[0] * scale, y, z * size[1] * scale);
                let Some((px, _)) = camera.project(origin + rotation * local) else {
                    return;
                };
                all.push(px);
                if is_top {
                    top.push(px);
                }
            }
        }
        let slab = polygon_area(&convex_hull(all));
        let covered = polygon_area(&top);
        if slab >= 4.0 && covered < 0.5 * slab {
            let normal = rotation * DVec3::Y;
            let to_eye = (camera.eye - origin).normalize_or_zero();
            let elevation = normal.dot(to_eye).abs().asin().to_degrees();
            self.plan.warnings.push(format!(
                "{name}: seen {elevation:.3} degrees off its plane, its relief's top covers {covered:.1} pixels of the {slab:.0} its slab spans: {} draws only where the top rasterises, while the truth also sees the slab's sides",
                m.technique
            ));
        }
    }

    /// The frame's passes: main, then pass k of every multi-pass material
    /// that runs one, then encode.
    fn passes(&mut self) {
        let techniques_in = |plan: &Plan, kind: PassKind| -> Vec<&'static str> {
            let mut names: Vec<&'static str> = Vec::new();
            for o in &plan.objects {
                let pm = &plan.materials[o.material_index];
                let draws = match (&pm.pipelines, kind) {
                    (PipelineSet::Single(_), PassKind::Main) => true,
                    (PipelineSet::Passes(v), PassKind::Material(k)) => {
                        v.iter().any(|(i, _)| *i == k)
                    }
                    _ => false,
                };
                if draws && !names.contains(&pm.technique) {
                    names.push(pm.technique);
                }
            }
            names
        };
        let mut passes = vec![PlannedPass {
            name: "main".into(),
            kind: PassKind::Main,
            techniques: techniques_in(&self.plan, PassKind::Main),
        }];
        let pass_count = self
            .plan
            .materials
            .iter()
            .filter_map(|pm| match &pm.pipelines {
                PipelineSet::Passes(v) => v.last().map(|(i, _)| i + 1),
                PipelineSet::Single(_) => None,
            })
            .max()
            .unwrap_or(0);
        for k in 0..pass_count {
            let techniques = techniques_in(&self.plan, PassKind::Material(k));
            if techniques.is_empty() {
                continue;
            }
            let label: Vec<String> = techniques
                .iter()
                .filter_map(|t| technique::find(t))
                .filter_map(|t| t.passes.get(k).map(|p| format!("{}: {}", t.name, p.name)))
                .collect();
            passes.push(PlannedPass {
                name: label.join(", "),
                kind: PassKind::Material(k),
                techniques,
            });
        }
        if self.plan.multi_pass() {
            passes.push(PlannedPass {
                name: "encode".into(),
                kind: PassKind::Encode,
                techniques: vec![],
            });
        }
        self.plan.passes = passes;
    }
}

impl Plan {
    /// Plans `scene` for a device with `limits`, rendered with `options`.
    /// Reads map headers, never a Vulkan object; a material with
    /// `technique = "auto"` is resolved first ([`crate::render::auto`]:
    /// its object's height map is read for its sharpness), and the plan
    /// is the resolved scene's.
    pub fn new(
        scene: &LoadedScene,
        limits: &DeviceLimits,
        options: &RenderOptions,
    ) -> Result<Plan, RenderError> {
        Plan::new_with_choices(scene, limits, options, &Default::default())
    }

    /// [`Plan::new`] with a previous choice per object index (a viewer's,
    /// for [`crate::render::auto::choose`]'s hysteresis).
    pub fn new_with_choices(
        scene: &LoadedScene,
        limits: &DeviceLimits,
        options: &RenderOptions,
        current: &std::collections::BTreeMap<usize, usize>,
    ) -> Result<Plan, RenderError> {
        if !crate::render::auto::has_auto(scene) {
            return Plan::new_resolved(scene, limits, options);
        }
        let r = crate::render::auto::resolve(scene, current).map_err(input)?;
        let mut plan = Plan::new_resolved(&r.scene, limits, options)?;
        plan.warnings
            .extend(r.decisions.iter().filter_map(|d| d.warning()));
        plan.auto = r.decisions;
        plan.resolved = Some(std::sync::Arc::new(r.scene));
        Ok(plan)
    }

    fn new_resolved(
        scene: &LoadedScene,
        limits: &DeviceLimits,
        options: &RenderOptions,
    ) -> Result<Plan, RenderError> {
        let desc = &scene.desc;
        let [width, height] = desc.image.size;
        let max = limits.max_image_dimension_2d;
        if width > max || height > max {
            return Err(input(scene.error(
                "image.size",
                format!("{width}x{height}: this device allows at most {max} on a side"),
            )));
        }
        if options.target.is_host() && options.analysis {
            return Err(input(
                "the analysis targets belong to the offscreen path; a host frame records colour and depth only",
            ));
        }
        let frames_in_flight = options.frames_in_flight.max(1);
        if frames_in_flight > MAX_FRAMES_IN_FLIGHT {
            return Err(input(format!(
                "{frames_in_flight} frames in flight: at most {MAX_FRAMES_IN_FLIGHT}"
            )));
        }
        let camera = crate::scene::camera(desc);
        let mut b = Builder {
            scene,
            options,
            accumulation_of: None,
            plan: Plan {
                device: limits.clone(),
                target: options.target,
                frames_in_flight,
                sampling: desc.image.sampling,
                image: [width, height],
                background: desc.image.background,
                materials: Vec::new(),
                instances: Vec::new(),
                objects: Vec::new(),
                variants: Vec::new(),
                passes: Vec::new(),
                accumulation: None,
                chord_errors: Vec::new(),
                tessellation: Vec::new(),
                inside_shell: Vec::new(),
                workarounds: Vec::new(),
                warnings: Vec::new(),
                texel_sizes: Vec::new(),
                uploads: Vec::new(),
                auto: Vec::new(),
                resolved: None,
            },
        };
        b.materials(&camera)?;
        b.plan.accumulation = b.accumulation_of.as_ref().map(|(_, f)| *f);
        if b.plan.materials.is_empty() {
            return Err(input("the scene's objects name no usable material"));
        }
        b.material_uploads();
        b.objects(&camera)?;
        b.passes();
        let frame = FRAME_UBO_HEAD_BYTES + crate::lighting::LightSet::STD140_SIZE as u64;
        for slot in 0..frames_in_flight {
            b.upload(
                format!("frame{}", slot_suffix(slot)),
                UploadKind::Uniform,
                frame,
            );
        }
        b.plan.check_device_memory(scene)?;
        Ok(b.plan)
    }

    /// The offscreen frame's targets, `(name, bytes)`: the RGBA32F colour
    /// target, depth, the two RGBA32F analysis targets where asked for, the
    /// RGBA8 accumulation target of multi-pass techniques. A host frame's
    /// targets are the host's.
    pub fn targets(&self, analysis: bool) -> Vec<(&'static str, u64)> {
        if self.target.is_host() {
            return Vec::new();
        }
        let px = u64::from(self.image[0]) * u64::from(self.image[1]);
        let mut t = vec![
            ("colour target (RGBA32F)", px * 16),
            ("depth target (D32)", px * 4),
        ];
        if analysis {
            t.push(("landed target (RGBA32F)", px * 16));
            t.push(("base-uv target (RGBA32F)", px * 16));
        }
        if self.multi_pass() {
            t.push(("accumulation target (RGBA8)", px * 4));
        }
        t
    }

    /// Refuses a plan whose device memory exceeds the device: any one image
    /// or buffer over `maxMemoryAllocationSize`, or the sum over the
    /// largest device-local heap. The analysis targets are counted (the
    /// worst case of the offscreen path).
    fn check_device_memory(&self, scene: &LoadedScene) -> Result<(), RenderError> {
        use crate::io::show_bytes;
        let d = &self.device;
        let [w, h] = self.image;
        let targets = self.targets(true);
        let items = targets
            .iter()
            .map(|(n, b)| (n.to_string(), *b))
            .chain(self.uploads.iter().map(|u| (u.item.clone(), u.bytes)));
        let mut total = 0u64;
        for (item, bytes) in items {
            total = total.saturating_add(bytes);
            if bytes > d.max_memory_allocation_size {
                let key = if targets.iter().any(|(n, _)| *n == item) {
                    "image.size"
                } else {
                    "materials"
                };
                let fit = if key == "image.size" {
                    let side = ((d.max_memory_allocation_size / 16) as f64).sqrt().floor();
                    format!("; at most about {side}x{side} pixels fit")
                } else {
                    String::new()
                };
                return Err(input(scene.error(
                    key,
                    format!(
                        "{w}x{h}: the {item} needs {}, over this device's largest allocation of {} (maxMemoryAllocationSize){fit}",
                        show_bytes(bytes),
                        show_bytes(d.max_memory_allocation_size)
                    ),
                )));
            }
        }
        if total > d.device_memory_bytes {
            return Err(input(scene.error(
                "image.size",
                format!(
                    "{w}x{h}: the frame's targets and uploads need {} of device memory, over this device's {} (its largest device-local heap)",
                    show_bytes(total),
                    show_bytes(d.device_memory_bytes)
                ),
            )));
        }
        Ok(())
    }

    /// The device features beyond [`RequiredFeatures::BASE`] the plan uses,
    /// each with what uses it (one line, naming the material and technique
    /// or the option).
    pub fn feature_needs(&self) -> Vec<(RequiredFeatures, String)> {
        let none = RequiredFeatures {
            dynamic_rendering: false,
            synchronization2: false,
            maintenance4: false,
            ..RequiredFeatures::BASE
        };
        let mut out = Vec::new();
        for m in &self.materials {
            let t = m.tunables.technique();
            if t.stages.tess_control.is_some() {
                out.push((
                    RequiredFeatures {
                        tessellation_shader: true,
                        ..none
                    },
                    format!(
                        "materials.{}: technique '{}' (tessellation shaders)",
                        m.name, t.name
                    ),
                ));
            }
        }
        if self.variants.iter().any(|v| v.wireframe) {
            out.push((
                RequiredFeatures {
                    fill_mode_non_solid: true,
                    ..none
                },
                "the wireframe overlay (line polygons)".to_string(),
            ));
        }
        if self.sampling == Sampling::Hardware {
            out.push((
                RequiredFeatures {
                    sampler_anisotropy: true,
                    ..none
                },
                "image.sampling = \"hardware\" (16x anisotropic filtering)".to_string(),
            ));
        }
        out
    }

    /// Every device feature the plan needs: [`RequiredFeatures::BASE`] and
    /// [`Plan::feature_needs`].
    pub fn required_features(&self) -> RequiredFeatures {
        self.feature_needs()
            .into_iter()
            .fold(RequiredFeatures::BASE, |a, (f, _)| a.union(f))
    }

    /// Refuses the plan on a device with `enabled` features when it needs one
    /// more: one line naming the feature and what needs it.
    pub fn check_features(&self, enabled: RequiredFeatures) -> Result<(), RenderError> {
        for (need, why) in self.feature_needs() {
            if let Some(missing) = enabled.lacks(need).first() {
                return Err(input(format!(
                    "{why} needs the device feature {missing}, which {} was created without",
                    self.device.device
                )));
            }
        }
        Ok(())
    }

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

    /// The human-readable plan.
    pub fn explain(&self) -> String {
        let mut s = String::new();
        s.push_str(&format!(
            "plan (sampling: {:?}, {}x{})\n",
            self.sampling, self.image[0], self.image[1]
        ));
        s.push_str(&format!(
            "  device: {} (max image side {}, max tessellation level {})\n",
            self.device.device,
            self.device.max_image_dimension_2d,
            self.device.max_tessellation_level
        ));
        for w in &self.workarounds {
            s.push_str(&format!("  workaround {}: {}\n", w.name, w.why));
        }
        for d in &self.auto {
            for line in d.explain(6) {
                s.push_str(&format!("  {line}\n"));
            }
        }
        s.push_str("  objects:\n");
        for o in &self.objects {
            let chord = self
                .chord_errors
                .iter()
                .find(|(n, _, _)| n == &o.name)
                .map(|(_, max, rms)| format!(", chord error max {max:.3e} rms {rms:.3e}"))
                .unwrap_or_default();
            s.push_str(&format!(
                "    {}: {} [{}x{}] = {} triangles, material {}{chord}\n",
                o.name, o.surface, o.density[0], o.density[1], o.triangles, o.material
            ));
            if let Some(c) = &o.cell_levels {
                s.push_str(&format!(
                    "      adaptive mesh over the {}x{} patch cells for {} px at the scene's camera (levels: {}), shared edges at the finer side's level, fanned on the coarser\n",
                    c.grid[0],
                    c.grid[1],
                    c.max_error_px,
                    c.histogram()
                        .iter()
                        .map(|(l, n)| format!("{l}: {n} cells"))
                        .collect::<Vec<_>>()
                        .join(", ")
                ));
            }
            if let Some(sides) = o.sides {
                let skirt = self.materials[o.material_index]
                    .walls
                    .is_some_and(|k| self.variants[k].skirt);
                let how = if o.draws.contains(&DrawMode::OutsideWall) && skirt {
                    ": a skirt drawn on the boundary (the side walls from the lowest level up to the exact bilinear h there, per pixel)"
                } else if o.draws.contains(&DrawMode::OutsideWall) {
                    ": the side walls drawn from outside too (a wall point below the surface at its boundary is a wall hit, above it the march starts there)"
                } else if o.draws.contains(&DrawMode::InsideWall) {
                    ": the side walls drawn from inside the shell"
                } else {
                    ""
                };
                s.push_str(&format!("      relief_sides {}{how}\n", sides.word()));
            }
            if let Some(g) = &o.quad_grid {
                s.push_str(&format!(
                    "      drawn as {} quad patches (the quad domain) on a grid whose inner lines lie on texel centres, {} x {} texels apart\n",
                    u64::from(g.nu) * u64::from(g.nv),
                    g.texels[0],
                    g.texels[1],
                ));
            }
            if o.patches_per_draw > 0 {
                s.push_str(&format!(
                    "      drawn {} patches per draw ({})\n",
                    o.patches_per_draw, LAVAPIPE_PATCH_SPLIT.name
                ));
            }
        }
        for (name, [u, v]) in &self.texel_sizes {
            s.push_str(&format!(
                "  {name}: a height texel spans {u:.4e} x {v:.4e} world units (u x v)\n"
            ));
        }
        for w in &self.warnings {
            s.push_str(&format!("  warning: {w}\n"));
        }
        if !self.inside_shell.is_empty() {
            s.push_str(&format!(
                "  eye inside the relief shell of: {} (marches start at the eye: the lowest level drawn facing it, the shell from behind, the side walls)\n",
                self.inside_shell.join(", ")
            ));
        }
        if !self.tessellation.is_empty() {
            s.push_str("  tessellation (CPU twin of the TCS factors, before culling):\n");
            for t in &self.tessellation {
                s.push_str(&format!(
                    "    {}: mode {}, {} patches, edge factors {:.2}..{:.2}, {} patches clamped at the device maximum {}\n",
                    t.object, t.mode, t.patches, t.min_factor, t.max_factor, t.clamped, t.max_level
                ));
                if let Some(n) = t.triangles {
                    s.push_str(&format!(
                        "      {n} triangles from the tessellator, every patch drawn\n"
                    ));
                }
                if !t.edge_levels.is_empty() {
                    let bins: Vec<String> = t
                        .edge_levels
                        .iter()
                        .map(|(l, n)| format!("{l}: {n}"))
                        .collect();
                    s.push_str(&format!(
                        "      edge levels (patch edges): {}\n",
                        bins.join(", ")
                    ));
                }
            }
        }
        s.push_str("  materials:\n");
        for m in &self.materials {
            let normal = match &m.normal {
                None => "none".to_string(),
                Some(NormalSource::Derived) => {
                    let js: Vec<String> = m
                        .derived_for
                        .iter()
                        .map(|[u, v]| format!("{u:.4}x{v:.4}"))
                        .collect();
                    format!("derived from height for |P_u|x|P_v| {}", js.join(", "))
                }
                Some(NormalSource::Loaded(p)) => format!("loaded {}", p.display()),
                Some(NormalSource::Pixels([w, h])) => format!("given as {w}x{h} pixels"),
            };
            s.push_str(&format!(
                "    {}: technique {}, height map {}, normal map {normal}, albedo map {}\n",
                m.name,
                m.technique,
                match (m.height, m.height_sampled) {
                    (true, true) => "yes",
                    (true, false) => "only as a derived map's source",
                    _ => "no",
                },
                if m.albedo_map { "yes" } else { "no" },
            ));
            let set = m.tunables.describe_explicit();
            if !set.is_empty() {
                s.push_str(&format!("      tunables set: {}\n", set.join(", ")));
            }
            if let Some(h) = &m.height_map {
                s.push_str(&format!(
                    "      height map: {}x{} texels, {}-bit, {} channel(s), {}\n",
                    h.width,
                    h.height,
                    h.bits,
                    h.channels,
                    h.height_rule()
                ));
            }
            if let Some([w, h]) = m.albedo_size {
                s.push_str(&format!("      albedo map: {w}x{h} texels, sRGB 8-bit\n"));
            }
            for d in &m.derived {
                s.push_str(&format!("      {}\n", derived::explain(d, &m.name)));
            }
        }
        s.push_str("  variants:\n");
        for v in &self.variants {
            s.push_str(&format!("    {}\n", v.label()));
        }
        s.push_str("  passes:\n");
        for p in &self.passes {
            s.push_str(&format!("    {} [{}]\n", p.name, p.techniques.join(", ")));
        }
        if let Some(f) = self.accumulation {
            s.push_str(&format!(
                "  accumulation target: {} (the multi-pass materials blend into it)\n",
                accumulation_words(f)
            ));
        }
        s.push_str("  uploads:\n");
        for u in &self.uploads {
            s.push_str(&format!("    {:<48} {:>9} bytes\n", u.item, u.bytes));
        }
        s
    }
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
