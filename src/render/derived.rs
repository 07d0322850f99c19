//! Precomputed maps as data: every [`DerivedMapKind`] a technique declares
//! in its `TechniqueInfo.derived` is planned, built, uploaded and bound
//! through the functions here, one `match` arm per kind, and nothing else
//! in src/render/ names a kind or a technique.
//!
//! Each kind provides:
//! - its plan ([`plan`]): parameters decided from the map's header and the
//!   material, and the bytes it will upload ([`uploads`]);
//! - its builder ([`build`]) and cache (the normal map is derived per
//!   render; the VDM table has a per-process memory cache over a disk cache
//!   keyed by the table map's content and parameters; the max-mip pyramid
//!   is built per render, once per material: a few milliseconds, no cache;
//!   the cone map has a per-process memory cache over a disk cache keyed by
//!   the height map's content and address mode), its disk cache in its own
//!   subfolder of the one cache root ([`cache_subdir`]);
//! - its texture formats and its binding slots in set 1 ([`bindings`]);
//!   slots no material of a scene fills get the renderer's 1x1 dummy;
//! - the vec4 slots of the material block it fills ([`uniform_slots`];
//!   glsl/common/bindings.glsl);
//! - what the resource budget counts per height-map texel ([`texel_cost`]).
//!
//! # Adding a technique with a precomputed map of its own
//! 1. `src/technique/<name>.rs` with its `INFO` (and `derived: &[...]`);
//! 2. `glsl/<name>/` with its stages (declaring its textures at the kind's
//!    binding slots);
//! 3. its line in `REGISTRY` (src/technique/mod.rs) and its
//!    `DerivedMapKind` variant beside it;
//! 4. its map builder: the arms of the functions in this file (its
//!    algorithm may live in src/surface/ beside the others).
//!
//! Nothing else: the set layout, the dummy descriptors, the material block,
//! the cache folders (the renderer's one root, the CLI's `asperity cache`),
//! the budget's items and `--explain` follow from [`KINDS`]. The test-only
//! kind `TestDummy` (the tests below) shows it. `tests/architecture.rs` checks
//! that src/render/ compares no technique name.

use crate::render::error::input;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use glam::DVec2;
use serde::Serialize;

use crate::gpu::{Format, Image};
use crate::render::error::RenderError;
use crate::render::maps::{MapShape, NormalSource};
use crate::render::report::UploadKind;
use crate::render::tess;
use crate::render::upload::Uploader;
use crate::render::uv_frames;
use crate::render::vdm::{self, VdmPlan, VdmUniform};
use crate::scene::desc::{LoadedScene, MaterialDesc, ObjectDesc};
use crate::surface::cone_map;
use crate::surface::maxmip::{self, MaxMip};
use crate::surface::{AddressMode, BitDepth, HeightMap, NormalMap, NormalParams};
use crate::technique::{DerivedMapKind, ResolvedTunables};

/// Every kind, in binding order.
pub const KINDS: &[DerivedMapKind] = &[
    DerivedMapKind::NormalMap,
    DerivedMapKind::VdmTable,
    DerivedMapKind::MaxMip,
    DerivedMapKind::ConeMap,
    DerivedMapKind::TessBound,
    DerivedMapKind::UvFrames,
    #[cfg(test)]
    DerivedMapKind::TestDummy,
];

/// The define of a fragment stage drawn with the mesh's uv frames
/// (glsl/common/relief.glsl, `asp_relief_follow`): without it no stage
/// declares the map or follows it.
pub const UV_FRAMES_DEFINE: &str = "ASP_UV_FRAMES";

/// The define a planned kind adds to its material's fragment stages.
pub fn define(kind: DerivedMapKind) -> Option<&'static str> {
    match kind {
        DerivedMapKind::UvFrames => Some(UV_FRAMES_DEFINE),
        _ => None,
    }
}

/// Binding slots of set 1 (the material set) a kind's textures fill.
pub fn bindings(kind: DerivedMapKind) -> &'static [u32] {
    match kind {
        DerivedMapKind::NormalMap => &[2],
        // Depth weights, depth eigen-functions, MVM weights, MVM
        // eigen-functions (read with texelFetch).
        DerivedMapKind::VdmTable => &[4, 5, 6, 7],
        // The pyramid's atlas (read with texelFetch).
        DerivedMapKind::MaxMip => &[8],
        // The cone ratios, one per cell (read with texelFetch).
        DerivedMapKind::ConeMap => &[9],
        // The error bound per grid edge and level (read with texelFetch).
        DerivedMapKind::TessBound => &[10],
        // glsl/common/bindings.glsl: uv_frames_map (ASP_UV_FRAMES only).
        DerivedMapKind::UvFrames => &[11],
        // None, so the library's own GPU tests bind the set they ship.
        #[cfg(test)]
        DerivedMapKind::TestDummy => &[],
    }
}

/// Slots (vec4 index) of the material block a kind writes.
pub fn uniform_slots(kind: DerivedMapKind) -> &'static [usize] {
    match kind {
        // `normal_ref`: the reference Jacobian and the map's size.
        DerivedMapKind::NormalMap => &[4],
        // `vdm_size`, `vdm_layers`, `vdm_scale`.
        DerivedMapKind::VdmTable => &[9, 10, 11],
        // None: the shader derives cells, side and levels from the address
        // mode and the two texture sizes.
        DerivedMapKind::MaxMip => &[],
        // None: the shader reads the period from the texture's size.
        DerivedMapKind::ConeMap => &[],
        // None: the shader reads the grid from the texture's size and the
        // uv rectangle from the object block.
        DerivedMapKind::TessBound => &[],
        // The map's domain is the object's uv bounds (object.uv_bounds).
        DerivedMapKind::UvFrames => &[],
        #[cfg(test)]
        DerivedMapKind::TestDummy => &[],
    }
}

/// The subfolder of the cache root (the renderer's
/// [`crate::render::renderer::Renderer::with_cache_dir`]; the CLI's is
/// [`crate::io::default_cache_dir`]) holding a kind's disk cache; `None`: the
/// kind keeps at most a per-process memory cache.
pub fn cache_subdir(kind: DerivedMapKind) -> Option<&'static str> {
    match kind {
        // Derived per render.
        DerivedMapKind::NormalMap => None,
        // `<key>.vdm` ([`crate::surface::vdm::build`]).
        DerivedMapKind::VdmTable => Some("vdm"), // cache folder
        // Built per render in a few milliseconds.
        DerivedMapKind::MaxMip => None,
        // `<key>.cone` ([`cone_map::cone_map_for`]).
        DerivedMapKind::ConeMap => Some("cone"),
        // A per-process memory cache only.
        DerivedMapKind::TessBound => None,
        DerivedMapKind::UvFrames => None,
        #[cfg(test)]
        DerivedMapKind::TestDummy => Some("test-dummy"),
    }
}

/// The folder caching `kind` under the cache root `root`, if the kind has
/// a disk cache ([`cache_subdir`]).
pub fn cache_dir(kind: DerivedMapKind, root: &Path) -> Option<PathBuf> {
    cache_subdir(kind).map(|s| root.join(s))
}

/// The CLI's folder caching `kind`: its [`cache_dir`] under
/// [`crate::io::default_cache_dir`].
pub fn default_cache_dir(kind: DerivedMapKind) -> Option<PathBuf> {
    cache_dir(kind, &crate::io::default_cache_dir())
}

/// Every kind's cache folder under `root`, in binding order.
pub fn cache_dirs(root: &Path) -> Vec<PathBuf> {
    KINDS.iter().filter_map(|k| cache_dir(*k, root)).collect()
}

/// Estimated seconds per texel of a cone map build (cone-step): the worst
/// measured, a 1024² ramp whose cliff makes every cone reach far (16.1 s on
/// 2 threads; bricks at 256²: 1.4 µs a texel). A disk-cached map costs
/// nothing, which the estimate does not know.
pub const CONE_MAP_SECONDS_PER_TEXEL: f64 = 16e-6;

/// What the resource budget ([`crate::budget`]) counts for a kind's build
/// per texel of the material's height map, before anything is read.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TexelCost {
    /// The item's name (`materials.NAME.height: WHAT WxH`).
    pub what: &'static str,
    /// Peak host bytes per texel.
    pub bytes: u64,
    /// Estimated seconds of precompute per texel.
    pub seconds: f64,
}

/// A kind's [`TexelCost`]; `None`: the budget counts it elsewhere, or not.
pub fn texel_cost(kind: DerivedMapKind) -> Option<TexelCost> {
    match kind {
        // In the height map's resident bytes per texel.
        DerivedMapKind::NormalMap => None,
        // Not counted: a table of at most `table_size` texels a side.
        DerivedMapKind::VdmTable => None,
        // In the height map's resident bytes per texel.
        DerivedMapKind::MaxMip => None,
        // The ratios and the build's working copy.
        DerivedMapKind::ConeMap => Some(TexelCost {
            what: "cone map",
            bytes: 4,
            seconds: CONE_MAP_SECONDS_PER_TEXEL,
        }),
        // Per object, on its patch grid (the budget's meshes).
        DerivedMapKind::TessBound => None,
        // Per object, over its uv bounds, where its mesh needs it (the
        // budget's meshes).
        DerivedMapKind::UvFrames => None,
        #[cfg(test)]
        DerivedMapKind::TestDummy => Some(TexelCost {
            what: "test dummy",
            bytes: 1,
            seconds: 0.0,
        }),
    }
}

/// Built once per material instance (per reference Jacobian), or once per
/// material and shared by its instances.
fn per_instance(kind: DerivedMapKind) -> bool {
    match kind {
        DerivedMapKind::NormalMap => true,
        DerivedMapKind::VdmTable => false,
        DerivedMapKind::MaxMip => false,
        DerivedMapKind::ConeMap => false,
        DerivedMapKind::TessBound => false,
        DerivedMapKind::UvFrames => false,
        #[cfg(test)]
        DerivedMapKind::TestDummy => false,
    }
}

/// What [`plan`] reads of a material.
pub struct PlanInput<'a> {
    /// The scene, for its error keys and paths.
    pub scene: &'a LoadedScene,
    /// The material's name in the scene.
    pub material: &'a str,
    /// The material as parsed (address mode, normal map, VDM settings).
    pub desc: &'a MaterialDesc,
    /// The material's tunables for the technique that draws it.
    pub tunables: &'a ResolvedTunables,
    /// Shape of its height map (`None`: no height map; planned as a 1x1 flat map).
    pub height: Option<MapShape>,
    /// Where its normal map comes from (`None`: derived from the height map).
    pub normal: Option<&'a NormalSource>,
    /// The objects drawn with the material (their surfaces and scales size the VDM table).
    pub objects: &'a [&'a ObjectDesc],
}

/// One planned precompute.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum PlannedDerived {
    /// A normal map of `size` texels, loaded or derived per instance.
    NormalMap {
        /// Loaded from the material's `normal_map`, or derived from the height map.
        source: NormalSource,
        /// `[width, height]` in texels: the loaded PNG's, or the height map's when derived.
        size: [u32; 2],
    },
    /// The view-dependent displacement table, planned once per material.
    VdmTable(VdmPlan),
    /// The max-mip pyramid of a `map` texel height map in `address`:
    /// `cells` per period, a padded level 0 of `side` a side, packed into
    /// one `atlas` texture of `bits` per texel (src/surface/maxmip.rs).
    MaxMip {
        /// Height-map size `[width, height]`, texels.
        map: [u32; 2],
        /// The material's address mode, which decides the cells per period.
        address: AddressMode,
        /// Cells per period `[x, y]` ([`crate::surface::maxmip::cells`]).
        cells: [u32; 2],
        /// Padded level-0 side `Q`, a power of two covering both cell counts.
        side: u32,
        /// Pyramid levels, root included: `log2 Q + 1`.
        levels: u32,
        /// Atlas texture size `[3 Q / 2, Q]`, texels (at least 2 x 1).
        atlas: [u32; 2],
        /// Bits per atlas texel: 16 for a deeper-than-8-bit height map, else 8 (R16/R8 UNORM).
        bits: u32,
    },
    /// The relaxed cone map of a `map` texel height map in `address`: one
    /// R16 cone ratio per cell, `cells` per period
    /// (src/surface/cone_map.rs).
    ConeMap {
        /// Height-map size `[width, height]`, texels.
        map: [u32; 2],
        /// The material's address mode, which decides the cells per period.
        address: AddressMode,
        /// Cells per period `[x, y]`: the texture's size.
        cells: [u32; 2],
    },
    /// tess-displacement's error bound (`mode = "error"`) on the patch
    /// grid of the material's objects (src/surface/tess_bound.rs): one
    /// RGBA32F texel per grid vertex and level, in object units.
    TessBound {
        /// Height-map size `[width, height]`, texels.
        map: [u32; 2],
        /// The patch grid every object of the material shares (regular for
        /// triangle patches, on texel centres for quads).
        grid: crate::surface::tess_bound::PatchGrid,
        /// The base surface the objects share (its uv rectangle and chord error).
        surface: crate::scene::surface::BaseSurface,
        /// Twice the sampled chord error of the base at each level 1 .. 64, object units.
        chord: [f64; crate::surface::tess_bound::LEVELS],
        /// Texture size `[nu + 1, (nv + 1) levels]`.
        texture: [u32; 2],
    },
    /// The mesh's uv frames over its uv bounds (src/render/uv_frames.rs):
    /// `cells` of two RGBA32F texels each.
    UvFrames {
        /// The base surface the material's objects share (an imported mesh).
        surface: crate::scene::surface::BaseSurface,
        /// Its adjacent-triangle texel-density ratio
        /// ([`crate::render::uv_frames::variation`]).
        variation: f64,
        /// Cells `[u, v]` over the uv bounds; the texture is `2 u x v`.
        cells: [u32; 2],
    },
    /// The test-only kind over a `map` texel height map.
    #[cfg(test)]
    TestDummy {
        /// Height-map size `[width, height]`, texels.
        map: [u32; 2],
    },
}

impl PlannedDerived {
    /// The derived-map kind this plan builds.
    pub fn kind(&self) -> DerivedMapKind {
        match self {
            PlannedDerived::NormalMap { .. } => DerivedMapKind::NormalMap,
            PlannedDerived::VdmTable(_) => DerivedMapKind::VdmTable,
            PlannedDerived::MaxMip { .. } => DerivedMapKind::MaxMip,
            PlannedDerived::ConeMap { .. } => DerivedMapKind::ConeMap,
            PlannedDerived::TessBound { .. } => DerivedMapKind::TessBound,
            PlannedDerived::UvFrames { .. } => DerivedMapKind::UvFrames,
            #[cfg(test)]
            PlannedDerived::TestDummy { .. } => DerivedMapKind::TestDummy,
        }
    }
}

fn flat() -> MapShape {
    MapShape {
        width: 1,
        height: 1,
        bits: 16,
        channels: 1,
    }
}

/// Whether the material needs `kind` for its objects: every kind a
/// technique declares, except [`DerivedMapKind::UvFrames`], which only
/// objects sharing one imported mesh whose texel density varies need
/// ([`uv_frames::needed`]).
pub fn applies(kind: DerivedMapKind, objects: &[&ObjectDesc]) -> bool {
    match kind {
        DerivedMapKind::UvFrames => objects.first().is_some_and(|first| {
            objects.iter().all(|o| o.surface == first.surface)
                && uv_frames::needed(&first.surface).is_some()
        }),
        _ => true,
    }
}

/// Plans the precompute `kind` for a material.
pub fn plan(kind: DerivedMapKind, i: &PlanInput) -> Result<PlannedDerived, RenderError> {
    let height = i.height.unwrap_or_else(flat);
    match kind {
        DerivedMapKind::NormalMap => {
            let source = i.normal.cloned().unwrap_or(NormalSource::Derived);
            let size = match &source {
                NormalSource::Derived => [height.width, height.height],
                NormalSource::Loaded(path) => {
                    let (key, origin) = i
                        .desc
                        .map_source(i.material, crate::scene::desc::MapRole::Normal);
                    let s = crate::surface::probe_png(path)
                        .map_err(|e| input(i.scene.error(&key, format!("{origin}{e}"))))?;
                    [s.width, s.height]
                }
                NormalSource::Pixels(size) => *size,
            };
            Ok(PlannedDerived::NormalMap { source, size })
        }
        DerivedMapKind::VdmTable => Ok(PlannedDerived::VdmTable(vdm::plan_for_objects(
            i.tunables,
            i.desc,
            height.size(),
            i.objects,
        ))),
        DerivedMapKind::MaxMip => {
            let address = i.desc.address;
            let side = maxmip::side(address, height.width, height.height);
            Ok(PlannedDerived::MaxMip {
                map: [height.width, height.height],
                address,
                cells: [
                    maxmip::cells(address, height.width),
                    maxmip::cells(address, height.height),
                ],
                side,
                levels: maxmip::levels(side),
                atlas: maxmip::atlas_size(side),
                bits: if height.bits > 8 { 16 } else { 8 },
            })
        }
        DerivedMapKind::ConeMap => {
            let address = i.desc.address;
            Ok(PlannedDerived::ConeMap {
                map: [height.width, height.height],
                address,
                cells: [
                    maxmip::cells(address, height.width),
                    maxmip::cells(address, height.height),
                ],
            })
        }
        DerivedMapKind::TessBound => {
            let key = format!("materials.{}.params.tess-displacement.mode", i.material);
            let Some(first) = i.objects.first() else {
                return Err(input(i.scene.error(&key, "no object draws the material")));
            };
            let grid = tess::patch_layout(
                i.tunables.technique(),
                i.tunables,
                first,
                Some(height.size()),
            );
            if let Some(o) = i.objects.iter().find(|o| o.surface != first.surface) {
                return Err(input(i.scene.error(
                    &key,
                    format!(
                        "'error' lays its bound on one patch grid, but objects {} and {} of the material have different base surfaces; give each its own material",
                        first.name.as_deref().unwrap_or("?"),
                        o.name.as_deref().unwrap_or("?")
                    ),
                )));
            }
            // The bound is for evenly spaced segments at the power-of-two
            // levels the TCS picks: equal spacing gives exactly those, and
            // fractional_even too (an even level is evenly split; level 1
            // becomes 2, finer than the bound assumes). fractional_odd
            // rounds each level up to an odd count with two short
            // segments, which the bound does not cover.
            let spacing = i.tunables.get("spacing") as usize;
            if crate::technique::tess_spacings().get(spacing) == Some(&"fractional_odd") {
                return Err(input(i.scene.error(
                    &format!("materials.{}.params.tess-displacement.spacing", i.material),
                    "mode 'error' bounds evenly spaced segments: use spacing 'equal' or 'fractional_even' ('fractional_odd' splits a level into unequal segments)",
                )));
            }
            let chord = tess::level_chords(&first.surface, grid.nu, grid.nv)
                .map_err(|e| input(i.scene.error(&key, e.to_string())))?;
            Ok(PlannedDerived::TessBound {
                map: [height.width, height.height],
                grid,
                surface: first.surface.clone(),
                chord,
                texture: tess::bound_texture_size([grid.nu, grid.nv], grid.quads),
            })
        }
        DerivedMapKind::UvFrames => {
            let key = format!("materials.{}.technique", i.material);
            let needed = i
                .objects
                .first()
                .and_then(|o| uv_frames::needed(&o.surface).map(|(_, v)| (o, v)));
            let Some((first, variation)) = needed else {
                return Err(input(i.scene.error(
                    &key,
                    "the mesh's uv frames are planned only for an imported mesh whose texel density varies",
                )));
            };
            Ok(PlannedDerived::UvFrames {
                surface: first.surface.clone(),
                variation,
                cells: uv_frames::cells(&first.surface, [height.width, height.height]),
            })
        }
        #[cfg(test)]
        DerivedMapKind::TestDummy => Ok(PlannedDerived::TestDummy {
            map: [height.width, height.height],
        }),
    }
}

fn address_name(address: AddressMode) -> &'static str {
    match address {
        AddressMode::Repeat => "repeat",
        AddressMode::MirrorRepeat => "mirror-repeat",
        AddressMode::Clamp => "clamp",
    }
}

/// The uploads of `d` for instance `instance` of `material` (`item`, kind,
/// bytes), in upload order.
pub fn uploads(
    d: &PlannedDerived,
    material: &str,
    instance: usize,
    hardware: bool,
) -> Vec<(String, UploadKind, u64)> {
    if !per_instance(d.kind()) && instance > 0 {
        return Vec::new();
    }
    match d {
        PlannedDerived::NormalMap { size, .. } => vec![(
            format!("{material}-normal"),
            UploadKind::Texture { mips: hardware },
            u64::from(size[0]) * u64::from(size[1]) * 4,
        )],
        PlannedDerived::VdmTable(p) => {
            let w = u64::from(p.table[0]) * u64::from(p.table[1]);
            let q = &p.params;
            let (g, gm) = (u64::from(q.k.div_ceil(4)), u64::from(q.k_mvm.div_ceil(4)));
            let (nt, np, nc) = (
                u64::from(q.theta_samples),
                u64::from(q.phi_samples),
                u64::from(q.curvatures.count),
            );
            let tex = UploadKind::Texture { mips: false };
            [
                ("d-weights", w * g),
                ("d-eigen", np * nt * nc * g),
                ("mvm-weights", w * gm),
                ("mvm-eigen", np * nc * gm),
            ]
            .into_iter()
            .map(|(part, texels)| (format!("{material}-vdm-{part}"), tex, 8 * texels))
            .collect()
        }
        PlannedDerived::MaxMip { atlas, bits, .. } => vec![(
            format!("{material}-maxmip"),
            UploadKind::Texture { mips: false },
            u64::from(atlas[0]) * u64::from(atlas[1]) * u64::from(bits / 8),
        )],
        PlannedDerived::ConeMap { cells, .. } => vec![(
            format!("{material}-cone"),
            UploadKind::Texture { mips: false },
            u64::from(cells[0]) * u64::from(cells[1]) * 2,
        )],
        PlannedDerived::TessBound { texture, .. } => vec![(
            format!("{material}-tess-bound"),
            UploadKind::Texture { mips: false },
            u64::from(texture[0]) * u64::from(texture[1]) * 16,
        )],
        PlannedDerived::UvFrames { cells, .. } => vec![(
            format!("{material}-uv-frames"),
            UploadKind::Texture { mips: false },
            u64::from(cells[0]) * u64::from(cells[1]) * uv_frames::BYTES_PER_CELL,
        )],
        #[cfg(test)]
        PlannedDerived::TestDummy { .. } => Vec::new(),
    }
}

/// The sizes of the textures of `d` the shaders address with
/// `asp_address` (glsl/common/height.glsl), which decide whether a material
/// gets the power-of-two mask (`ASP_POW2_MAPS`).
pub fn addressed_sizes(d: &PlannedDerived) -> Vec<[u32; 2]> {
    match d {
        PlannedDerived::NormalMap { size, .. } => vec![*size],
        PlannedDerived::VdmTable(p) => vec![p.table],
        // Read with texelFetch at computed nodes; its leaf addresses the
        // height map, whose size counts on its own.
        PlannedDerived::MaxMip { .. } => Vec::new(),
        // Wrapped by the period of cells (W or 2W: a power of two when the
        // height map is) or clamped; its leaf addresses the height map.
        PlannedDerived::ConeMap { .. } => Vec::new(),
        // Read with texelFetch at the edge's grid cell.
        PlannedDerived::TessBound { .. } => Vec::new(),
        // Read with texelFetch at the uv's cell, clamped to the bounds.
        PlannedDerived::UvFrames { .. } => Vec::new(),
        #[cfg(test)]
        PlannedDerived::TestDummy { .. } => Vec::new(),
    }
}

/// `--explain`'s line for `d`.
pub fn explain(d: &PlannedDerived, material: &str) -> String {
    match d {
        PlannedDerived::NormalMap { source, size } => format!(
            "normal map: {} {}x{} RG16 snorm",
            match source {
                NormalSource::Derived => "derived from the height map,",
                NormalSource::Loaded(_) => "loaded,",
                NormalSource::Pixels(_) => "given as pixels,",
            },
            size[0],
            size[1]
        ),
        PlannedDerived::VdmTable(p) => p.line(material),
        PlannedDerived::MaxMip {
            map,
            address,
            cells,
            side,
            levels,
            atlas,
            bits,
        } => format!(
            "max-mip pyramid: over the {}x{} cells between texel centres of the {}x{} height map ({}), padded to {side}x{side}, {levels} levels in one {}x{} R{bits} unorm atlas, {} bytes",
            cells[0],
            cells[1],
            map[0],
            map[1],
            address_name(*address),
            atlas[0],
            atlas[1],
            u64::from(atlas[0]) * u64::from(atlas[1]) * u64::from(bits / 8)
        ),
        PlannedDerived::ConeMap {
            map,
            address,
            cells,
        } => format!(
            "cone map: relaxed cones over the {}x{} cells between texel centres of the {}x{} height map ({}), one R16 unorm texture, {} bytes (built once per map and address mode, cached by content)",
            cells[0],
            cells[1],
            map[0],
            map[1],
            address_name(*address),
            u64::from(cells[0]) * u64::from(cells[1]) * 2
        ),
        PlannedDerived::TessBound {
            map,
            grid,
            chord,
            texture,
            ..
        } => format!(
            "tessellation error bound: per edge and patch of the {}x{} {} patch grid, levels 1..64, from the {}x{} height map (the level's regular-grid interpolant's largest deviation from the bilinear height, times s, plus the base's chord error, {:.2e} at level 1), one {}x{} RGBA32F texture, {} bytes (built once per material, kept in a per-process memory cache)",
            grid.nu,
            grid.nv,
            if grid.quads {
                "quad (lines on texel centres)"
            } else {
                "triangle"
            },
            map[0],
            map[1],
            chord[0],
            texture[0],
            texture[1],
            u64::from(texture[0]) * u64::from(texture[1]) * 16
        ),
        PlannedDerived::UvFrames {
            variation, cells, ..
        } => format!(
            "uv frames: the mesh's inverse Jacobian per uv cell ({}x{} cells over its uv bounds, one {}x{} RGBA32F texture, {} bytes), since its texel density changes {variation:.2}-fold between neighbouring triangles (over {}): the march follows the mesh's uv past its first triangle",
            cells[0],
            cells[1],
            2 * cells[0],
            cells[1],
            u64::from(cells[0]) * u64::from(cells[1]) * uv_frames::BYTES_PER_CELL,
            uv_frames::VARIATION
        ),
        #[cfg(test)]
        PlannedDerived::TestDummy { map } => {
            format!("test dummy: over the {}x{} height map", map[0], map[1])
        }
    }
}

/// What [`build`] reads.
pub struct BuildInput<'a> {
    /// The scene, for its error keys.
    pub scene: &'a LoadedScene,
    /// The material's name in the scene.
    pub material: &'a str,
    /// The material as parsed.
    pub desc: &'a MaterialDesc,
    /// The material's height map (a 1x1 flat map where it has none).
    pub height: &'a HeightMap,
    /// The instance's reference Jacobian.
    pub jacobian: [f64; 2],
    /// The cache root, each kind's disk cache in its [`cache_subdir`]
    /// (`None`: memory caches only).
    pub cache_root: Option<&'a Path>,
}

impl BuildInput<'_> {
    /// The folder caching `kind` on disk, if any.
    fn cache_dir(&self, kind: DerivedMapKind) -> Option<PathBuf> {
        self.cache_root.and_then(|r| cache_dir(kind, r))
    }
}

/// A built precompute: textures at binding slots, values for the material
/// block's slots.
#[derive(Clone, Default)]
pub struct BuiltMap {
    /// `(binding slot, texture)` pairs for the material's descriptor set.
    pub textures: Vec<(u32, Arc<Image>)>,
    /// `(material-block vec4 slot, raw 32-bit words)`: floats as their bits, ints as two's
    /// complement.
    pub uniforms: Vec<(usize, [u32; 4])>,
}

fn floats(v: [f32; 4]) -> [u32; 4] {
    v.map(f32::to_bits)
}

fn ints(v: [i32; 4]) -> [u32; 4] {
    v.map(|x| x as u32)
}

/// Builds `d` for one instance, or returns `shared` (the material's first
/// instance's build) for a kind built once per material.
pub fn build(
    d: &PlannedDerived,
    i: &BuildInput,
    shared: Option<&BuiltMap>,
    up: &mut Uploader,
) -> Result<BuiltMap, RenderError> {
    if let (false, Some(s)) = (per_instance(d.kind()), shared) {
        return Ok(s.clone());
    }
    match d {
        PlannedDerived::NormalMap { source, .. } => build_normal(source, i, up),
        PlannedDerived::VdmTable(p) => build_vdm(p, i, up),
        PlannedDerived::MaxMip { .. } => build_maxmip(i, up),
        PlannedDerived::ConeMap { .. } => build_cone(i, up),
        PlannedDerived::TessBound { .. } => build_tess_bound(d, i, up),
        PlannedDerived::UvFrames { .. } => build_uv_frames(d, i, up),
        #[cfg(test)]
        PlannedDerived::TestDummy { .. } => Ok(BuiltMap::default()),
    }
}

/// Seconds to build `d` afresh from `height`, as after a height edit: no
/// cache is read or written, and a derived normal map is derived once per
/// Jacobian in `jacobians` (a loaded one does not follow the heights and
/// costs nothing here). What `asperity bench` times for the claims study's
/// rows (`rebuild_ms`).
pub fn rebuild_seconds(
    d: &PlannedDerived,
    desc: &MaterialDesc,
    height: &HeightMap,
    jacobians: &[[f64; 2]],
) -> Result<f64, RenderError> {
    let internal = |e: String| RenderError::Internal(format!("rebuild: {e}"));
    let start = Instant::now();
    match d {
        PlannedDerived::NormalMap {
            source: NormalSource::Derived,
            ..
        } => {
            for j in jacobians {
                NormalMap::from_height(
                    height,
                    &NormalParams {
                        height_scale: desc.height_scale,
                        world_per_uv: DVec2::from(*j),
                        address: desc.address,
                    },
                )
                .map_err(|e| internal(e.to_string()))?;
            }
        }
        PlannedDerived::NormalMap { .. } => {}
        PlannedDerived::VdmTable(p) => {
            let (map, _) = crate::surface::vdm::downsample(height, p.max_side);
            let options = crate::surface::vdm::BuildOptions {
                cache_dir: None,
                progress: None,
            };
            crate::surface::vdm::build(&map, &p.params, &options)
                .map_err(|e| internal(e.to_string()))?;
        }
        PlannedDerived::MaxMip { .. } => {
            MaxMip::build(height, desc.address);
        }
        PlannedDerived::ConeMap { .. } => {
            cone_map::ConeMap::build(height, desc.address);
        }
        PlannedDerived::TessBound { .. } => {
            tess_error_table(d, height, desc);
        }
        // Follows the mesh, not the heights.
        PlannedDerived::UvFrames { .. } => {}
        #[cfg(test)]
        PlannedDerived::TestDummy { .. } => {}
    }
    Ok(start.elapsed().as_secs_f64())
}

/// Builds the table a `TessBound` plan names from the material's height map.
pub fn tess_error_table(
    d: &PlannedDerived,
    map: &HeightMap,
    m: &MaterialDesc,
) -> Option<tess::ErrorTable> {
    let PlannedDerived::TessBound {
        grid,
        surface,
        chord,
        texture,
        ..
    } = d
    else {
        return None;
    };
    Some(tess::error_table(surface, grid, chord, *texture, map, m))
}

fn build_tess_bound(
    d: &PlannedDerived,
    i: &BuildInput,
    up: &mut Uploader,
) -> Result<BuiltMap, RenderError> {
    let start = Instant::now();
    let table = tess_error_table(d, i.height, i.desc)
        .ok_or_else(|| RenderError::Internal("a tessellation bound without its plan".into()))?;
    let built = start.elapsed();
    up.cost(format!("tessellation error bound {}", i.material), start);
    let [w, h] = table.texture;
    let bytes: Vec<u8> = table
        .values
        .iter()
        .flat_map(|v| v.iter().flat_map(|x| x.to_le_bytes()))
        .collect();
    up.precompute(format!(
        "tessellation error bound {}: {:.2} ms ({}x{} RGBA32F, {} bytes; per-process memory cache)",
        i.material,
        built.as_secs_f64() * 1e3,
        w,
        h,
        bytes.len()
    ));
    let image = up.texture(
        &format!("{}-tess-bound", i.material),
        Format::Rgba32Float,
        w,
        h,
        &bytes,
        false,
    )?;
    Ok(BuiltMap {
        textures: vec![(bindings(DerivedMapKind::TessBound)[0], Arc::new(image))],
        uniforms: Vec::new(),
    })
}

fn build_uv_frames(
    d: &PlannedDerived,
    i: &BuildInput,
    up: &mut Uploader,
) -> Result<BuiltMap, RenderError> {
    let PlannedDerived::UvFrames { surface, cells, .. } = d else {
        return Err(RenderError::Internal("uv frames without their plan".into()));
    };
    let mesh = surface
        .mesh_base()
        .ok_or_else(|| RenderError::Internal("uv frames of a surface with no mesh".into()))?;
    let start = Instant::now();
    let texels = uv_frames::texels(mesh, *cells);
    let built = start.elapsed();
    up.cost(format!("uv frames {}", i.material), start);
    let bytes: Vec<u8> = texels
        .iter()
        .flat_map(|v| v.iter().flat_map(|x| x.to_le_bytes()))
        .collect();
    up.precompute(format!(
        "uv frames {}: {:.2} ms ({}x{} RGBA32F, {} bytes)",
        i.material,
        built.as_secs_f64() * 1e3,
        2 * cells[0],
        cells[1],
        bytes.len()
    ));
    let image = up.texture(
        &format!("{}-uv-frames", i.material),
        Format::Rgba32Float,
        2 * cells[0],
        cells[1],
        &bytes,
        false,
    )?;
    Ok(BuiltMap {
        textures: vec![(bindings(DerivedMapKind::UvFrames)[0], Arc::new(image))],
        uniforms: Vec::new(),
    })
}

fn build_cone(i: &BuildInput, up: &mut Uploader) -> Result<BuiltMap, RenderError> {
    let start = Instant::now();
    let (m, built) = cone_map::cone_map_for(
        i.height,
        i.desc.address,
        i.cache_dir(DerivedMapKind::ConeMap).as_deref(),
    );
    up.cost(format!("cone map {} ({})", i.material, built.source), start);
    let [w, h] = m.cells;
    let bytes = m.bytes();
    up.precompute(format!(
        "cone map {}: {} in {:.2} ms ({} threads; {}x{} R16, {} bytes; key {:016x})",
        i.material,
        built.source,
        built.seconds * 1e3,
        built.threads,
        w,
        h,
        bytes.len(),
        m.key
    ));
    let image = up.texture(
        &format!("{}-cone", i.material),
        Format::R16Unorm,
        w,
        h,
        &bytes,
        false,
    )?;
    Ok(BuiltMap {
        textures: vec![(bindings(DerivedMapKind::ConeMap)[0], Arc::new(image))],
        uniforms: Vec::new(),
    })
}

fn build_maxmip(i: &BuildInput, up: &mut Uploader) -> Result<BuiltMap, RenderError> {
    let start = Instant::now();
    let m = MaxMip::build(i.height, i.desc.address);
    let built = start.elapsed();
    up.cost(format!("max-mip pyramid {}", i.material), start);
    let [w, h] = m.size();
    let bytes = m.bytes();
    up.precompute(format!(
        "max-mip pyramid {}: built in {:.2} ms ({}x{} atlas, {} bytes; no cache)",
        i.material,
        built.as_secs_f64() * 1e3,
        w,
        h,
        bytes.len()
    ));
    let format = match m.bits {
        BitDepth::Eight => Format::R8Unorm,
        BitDepth::Sixteen => Format::R16Unorm,
    };
    let image = up.texture(
        &format!("{}-maxmip", i.material),
        format,
        w,
        h,
        &bytes,
        false,
    )?;
    Ok(BuiltMap {
        textures: vec![(bindings(DerivedMapKind::MaxMip)[0], Arc::new(image))],
        uniforms: Vec::new(),
    })
}

fn build_normal(
    source: &NormalSource,
    i: &BuildInput,
    up: &mut Uploader,
) -> Result<BuiltMap, RenderError> {
    let start = Instant::now();
    let mut normal_ref = [0.0f32; 4];
    let map = match source {
        NormalSource::Derived => {
            normal_ref[0] = i.jacobian[0] as f32;
            normal_ref[1] = i.jacobian[1] as f32;
            NormalMap::from_height(
                i.height,
                &NormalParams {
                    height_scale: i.desc.height_scale,
                    world_per_uv: DVec2::from(i.jacobian),
                    address: i.desc.address,
                },
            )
        }
        NormalSource::Loaded(path) => NormalMap::load(path, i.desc.normal_strength),
        NormalSource::Pixels(_) => match i.scene.memory_maps().normals.get(i.material) {
            Some(img) => NormalMap::from_image(img, i.desc.normal_strength),
            None => Err(crate::surface::MapError::invalid(
                "normal_map",
                "none",
                "the pixels the plan found",
            )),
        },
    }
    .map_err(|e| {
        let key = match source {
            NormalSource::Loaded(_) | NormalSource::Pixels(_) => "normal_map",
            NormalSource::Derived => "height_scale",
        };
        input(
            i.scene
                .error(&format!("materials.{}.{key}", i.material), e.to_string()),
        )
    })?;
    up.cost(
        match source {
            NormalSource::Derived => format!(
                "normal map {} (derived for {:.4}x{:.4})",
                i.material, i.jacobian[0], i.jacobian[1]
            ),
            NormalSource::Loaded(_) => format!("normal map {} (loaded)", i.material),
            NormalSource::Pixels(_) => format!("normal map {} (given as pixels)", i.material),
        },
        start,
    );
    normal_ref[2] = map.width() as f32;
    normal_ref[3] = map.height() as f32;
    let bytes: Vec<u8> = map
        .texels()
        .iter()
        .flat_map(|[x, y]| x.to_le_bytes().into_iter().chain(y.to_le_bytes()))
        .collect();
    let image = up.texture(
        &format!("{}-normal", i.material),
        Format::Rg16Snorm,
        map.width(),
        map.height(),
        &bytes,
        up.hardware(),
    )?;
    Ok(BuiltMap {
        textures: vec![(bindings(DerivedMapKind::NormalMap)[0], Arc::new(image))],
        uniforms: vec![(
            uniform_slots(DerivedMapKind::NormalMap)[0],
            floats(normal_ref),
        )],
    })
}

fn build_vdm(p: &VdmPlan, i: &BuildInput, up: &mut Uploader) -> Result<BuiltMap, RenderError> {
    let start = Instant::now();
    let (table, built) = vdm::table_for(
        p,
        i.material,
        i.height,
        i.cache_dir(DerivedMapKind::VdmTable),
        None,
    )
    .map_err(|e| {
        input(i.scene.error(
            &format!("materials.{}.params.vdm", i.material),
            e.to_string(),
        ))
    })?;
    up.cost(
        format!("vdm table {} ({})", i.material, built.source),
        start,
    );
    up.precompute(built.line());
    let start = Instant::now();
    let layout = table.gpu_layout();
    let slots = bindings(DerivedMapKind::VdmTable);
    let mut textures = Vec::new();
    for ((part, array), slot) in [
        ("d-weights", &layout.d_weights),
        ("d-eigen", &layout.d_eigen),
        ("mvm-weights", &layout.mvm_weights),
        ("mvm-eigen", &layout.mvm_eigen),
    ]
    .into_iter()
    .zip(slots)
    {
        let image = up.texture_array(&format!("{}-vdm-{part}", i.material), array)?;
        textures.push((*slot, Arc::new(image)));
    }
    up.cost(format!("upload vdm table {}", i.material), start);
    let u = VdmUniform::of(&table);
    let s = uniform_slots(DerivedMapKind::VdmTable);
    Ok(BuiltMap {
        textures,
        uniforms: vec![
            (s[0], ints(u.size)),
            (s[1], ints(u.layers)),
            (s[2], floats(u.scale)),
        ],
    })
}

/// A new kind is its `DerivedMapKind` variant (src/technique/mod.rs) and
/// one arm in each function of this file: `TestDummy` here has no more,
/// and the generic consumers (the cache folders, the budget's per-texel
/// items, `--explain`) see it.
#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_kind_is_its_arms() {
        let k = DerivedMapKind::TestDummy;
        assert!(KINDS.contains(&k));
        let root = Path::new("root");
        let dirs = cache_dirs(root);
        assert_eq!(dirs.last(), Some(&root.join("test-dummy")));
        assert_eq!(texel_cost(k).map(|c| c.what), Some("test dummy"));
        let d = PlannedDerived::TestDummy { map: [4, 2] };
        assert_eq!(d.kind(), k);
        assert!(uploads(&d, "m", 0, false).is_empty());
        assert!(addressed_sizes(&d).is_empty());
        assert_eq!(explain(&d, "m"), "test dummy: over the 4x2 height map");
    }

    /// Kinds share no binding slot, no material-block slot and no cache
    /// folder (the shaders' is the CLI's `shaders/`).
    #[test]
    fn kinds_do_not_overlap() {
        let mut slots: Vec<u32> = KINDS.iter().flat_map(|k| bindings(*k)).copied().collect();
        let mut block: Vec<usize> = KINDS
            .iter()
            .flat_map(|k| uniform_slots(*k))
            .copied()
            .collect();
        let mut dirs: Vec<&str> = KINDS.iter().filter_map(|k| cache_subdir(*k)).collect();
        dirs.push("shaders");
        let n = (slots.len(), block.len(), dirs.len());
        slots.sort();
        slots.dedup();
        block.sort();
        block.dedup();
        dirs.sort();
        dirs.dedup();
        assert_eq!((slots.len(), block.len(), dirs.len()), n);
    }
}
