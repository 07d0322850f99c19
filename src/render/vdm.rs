//! The VDM table a `vdm` material needs (built only for a scene that draws
//! one): its parameters from the material's tunables and the objects that
//! use it, the downsampling that keeps the precompute small, a per-process
//! memory cache over the disk cache of [`crate::surface::vdm::build`], and
//! the uniforms the shader reads (`material.vdm_*`, glsl/common/bindings.glsl).
//!
//! # Sizes
//! The table's texel grid has at most `table_size` (default 64) texels on
//! its longer side: a larger height map is box-filtered down by the smallest
//! integer factor that fits ([`crate::surface::vdm::downsample`]), and
//! further until the height scale is at most [`MAX_SCALE_TEXELS`] table
//! texels (a deeper slab makes every traced ray cross more cells: the
//! build's cost grows with `S`, see [`crate::surface::vdm::estimate`]).
//! That rule can override `table_size`: the shipped terrain (a 128x128 map
//! 0.6 world units tall on a 4x4 plane) would have `S` = 19.2 table texels
//! on the 128x128 grid `table_size = 128` allows, so it is built on 64x64
//! (`S` = 9.6) whatever `table_size` above 64 asks; [`VdmPlan::line`] says
//! so with those numbers. The depth error this reports is in table texels,
//! which halve as the grid doubles ([`crate::surface::vdm::DepthError`]).
//! The curvature samples cover the normal curvatures
//! of the material's objects, cut to `S |c| <= 0.4` (the table's model needs
//! a shell thinner than half the radius of curvature). The arithmetic is
//! [`VdmParams::for_map`]'s, shared with `asperity vdm build`; this module
//! supplies the material's request. The plan records every such decision
//! (`--explain`).

use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::{Arc, Mutex, OnceLock};

use serde::Serialize;

use crate::io::ProgressSink;
use crate::render::error::RenderError;
use crate::scene::desc::{LoadedScene, MaterialDesc, ObjectDesc};
use crate::scene::surface::BaseSurface;
use crate::scene::vdm_params::{CurvatureSpan, DownsampleReason, TexelSize, VdmRequest};
use crate::surface::HeightMap;
use crate::surface::vdm::{self, BuildOptions, VdmError, VdmParams, VdmTable};
use crate::technique::ResolvedTunables;

/// The largest height scale, in table texels, a table is built for.
pub const MAX_SCALE_TEXELS: f64 = 16.0;
/// The largest `S |c|` of the curvature samples.
pub const MAX_BEND: f64 = 0.4;
/// Tables kept in memory per process (each at most a few MB).
const MEMORY_CACHE: usize = 32;

/// The table a vdm material needs, decided from the map's size before any
/// texel is read (`--explain`).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct VdmPlan {
    /// The height map's size and the table's texel grid.
    pub map: [u32; 2],
    /// The table's texel grid `[W, H]` after downsampling.
    pub table: [u32; 2],
    /// The box filter's integer factor (1: the map itself).
    pub downsample: u32,
    /// The longest side handed to [`vdm::downsample`].
    pub max_side: u32,
    /// Why the grid is smaller than the map: "table_size", "height scale".
    pub downsample_reason: Option<&'static str>,
    /// The `table_size` tunable asked for.
    pub table_size: u32,
    /// The grid `table_size` alone gives, and `S` (table texels) on it:
    /// where `S` there exceeds [`MAX_SCALE_TEXELS`] the grid is filtered
    /// further (`downsample_reason` "height scale"), and `--explain` says
    /// so with these numbers.
    pub asked: ([u32; 2], f64),
    /// The curvature range was cut to `S |c| <= 0.4`.
    pub curvature_cut: bool,
    /// The table's parameters (texel size, sampling, curvatures, ranks).
    pub params: VdmParams,
}

/// How the table was obtained, once built (the render's report).
#[derive(Clone, Debug, Serialize)]
pub struct VdmBuilt {
    /// The material's name in the scene.
    pub material: String,
    /// "built", "disk cache" or "memory cache".
    pub source: &'static str,
    /// Wall seconds of the build that originally made the table (a cached table reports that
    /// build, not the load).
    pub build_seconds: f64,
    /// Reconstruction against the exact table, through f16: RMSE in
    /// table texels (a texel halves with each doubling of the grid) ...
    pub depth_rmse_texels: f64,
    /// ... in world units ...
    pub depth_rmse_world: f64,
    /// ... and as a fraction of the slab's depth `S`.
    pub depth_rmse_fraction_of_s: f64,
    /// Fraction of entries whose hit/miss the f16 max-view-angle map gets wrong.
    pub hit_miss_disagreement: f64,
    /// The table's cache key ([`vdm::cache_key`]), as `asperity vdm build` prints it.
    pub key: u64,
}

impl VdmBuilt {
    /// One line of the render's report.
    pub fn line(&self) -> String {
        format!(
            "vdm table {}: {} in {:.2} s; f16 depth rmse {:.4} texels ({:.3e} world units, {:.1} % of S), hit/miss disagreement {:.4}; key {:016x}",
            self.material,
            self.source,
            self.build_seconds,
            self.depth_rmse_texels,
            self.depth_rmse_world,
            100.0 * self.depth_rmse_fraction_of_s,
            self.hit_miss_disagreement,
            self.key
        )
    }
}

impl VdmPlan {
    /// Bytes of the four RGBA16F arrays ([`vdm::GpuLayout`]).
    pub fn texture_bytes(&self) -> u64 {
        let p = &self.params;
        let plane = u64::from(self.table[0]) * u64::from(self.table[1]);
        let (g, gm) = (u64::from(p.k.div_ceil(4)), u64::from(p.k_mvm.div_ceil(4)));
        let (nt, np, nc) = (
            u64::from(p.theta_samples),
            u64::from(p.phi_samples),
            u64::from(p.curvatures.count),
        );
        8 * (plane * g + np * nt * nc * g + plane * gm + np * nc * gm)
    }
}

/// The block `material.vdm_*` of glsl/common/bindings.glsl.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct VdmUniform {
    /// Table width, height, θ samples, φ samples.
    pub size: [i32; 4],
    /// Curvature samples, index of c = 0, depth groups, MVM groups.
    pub layers: [i32; 4],
    /// Curvature step (table texel units), world per table texel, S
    /// (table texels), unused.
    pub scale: [f32; 4],
}

impl VdmUniform {
    /// The uniform block for `table`.
    pub fn of(table: &VdmTable) -> VdmUniform {
        let p = &table.params;
        VdmUniform {
            size: [
                table.width as i32,
                table.height as i32,
                p.theta_samples as i32,
                p.phi_samples as i32,
            ],
            layers: [
                p.curvatures.count as i32,
                p.curvatures.zero_index as i32,
                table.compressed.k.div_ceil(4) as i32,
                table.compressed.k_mvm.div_ceil(4) as i32,
            ],
            scale: [
                p.curvatures.step as f32,
                p.world_per_texel as f32,
                p.scale_texels() as f32,
                0.0,
            ],
        }
    }
}

fn memory() -> &'static Mutex<HashMap<u64, Arc<VdmTable>>> {
    static CACHE: OnceLock<Mutex<HashMap<u64, Arc<VdmTable>>>> = OnceLock::new();
    CACHE.get_or_init(|| Mutex::new(HashMap::new()))
}

/// The table of material `m` (tunables `tunables`, a `map`-sized height
/// map) drawn on the scene objects `objects`: [`plan_table`] with each
/// object's surface and uniform scale. The plan's derived map and
/// `asperity vdm build --scene` both call it.
pub fn plan_for_objects(
    tunables: &ResolvedTunables,
    m: &MaterialDesc,
    map: (u32, u32),
    objects: &[&ObjectDesc],
) -> VdmPlan {
    let objects: Vec<_> = objects
        .iter()
        .map(|o| (o.surface.clone(), o.transform.scale.unwrap_or(1.0)))
        .collect();
    plan_table(tunables, m, map, &objects)
}

/// The materials of `scene` a `vdm` table can be built for: those an
/// object draws that have a height map (a file, a generator or pixels),
/// sorted by name.
pub fn scene_materials(scene: &LoadedScene) -> Vec<String> {
    let mut out: Vec<String> = scene
        .desc
        .materials
        .iter()
        .filter(|(name, m)| {
            scene.desc.objects.iter().any(|o| &o.material == *name)
                && (m.height_map.is_some()
                    || m.height.is_some()
                    || scene.memory_maps().heights.contains_key(*name))
        })
        .map(|(name, _)| name.clone())
        .collect();
    out.sort();
    out
}

/// The table `render` builds for material `name` of `scene` drawn with
/// `vdm` (as `--technique vdm` or `technique = "vdm"` draws it: the
/// material's `params.vdm` tunables, its height scale, address mode and
/// objects), and the height map it is built from. [`table_for`] then
/// builds it under the render's own cache key.
pub fn scene_table(scene: &LoadedScene, name: &str) -> Result<(VdmPlan, HeightMap), RenderError> {
    let input = |e: String| RenderError::Input(e);
    let Some(m) = scene.desc.materials.get(name) else {
        return Err(input(
            scene
                .error("materials", format!("no material '{name}'"))
                .to_string(),
        ));
    };
    // The technique that draws with the table (the renderer names none).
    let info = crate::technique::REGISTRY
        .iter()
        .find(|t| {
            t.derived
                .contains(&crate::technique::DerivedMapKind::VdmTable)
        })
        .ok_or_else(|| RenderError::Internal("no registered technique draws a VDM table".into()))?;
    let tunables = ResolvedTunables::resolve(info, name, m).map_err(input)?;
    let map = crate::scene::maps::material_height(scene, name, m)
        .map_err(|e| input(e.to_string()))?
        .ok_or_else(|| {
            input(
                scene
                    .error(
                        &format!("materials.{name}"),
                        "has no height map (height_map or height); a vdm table needs one",
                    )
                    .to_string(),
            )
        })?;
    let objects: Vec<&ObjectDesc> = scene
        .desc
        .objects
        .iter()
        .filter(|o| o.material == name)
        .collect();
    let plan = plan_for_objects(&tunables, m, (map.width(), map.height()), &objects);
    Ok((plan, map))
}

/// The table's parameters for a `map`-sized height map under material `m`
/// drawn on `objects` (`(surface, uniform scale)`, the first sets the
/// texel size), with tunables `tunables`.
pub fn plan_table(
    tunables: &ResolvedTunables,
    m: &MaterialDesc,
    map: (u32, u32),
    objects: &[(BaseSurface, f64)],
) -> VdmPlan {
    let param = |name: &str| tunables.get(name);
    let (surface, scale) = objects.first().cloned().unwrap_or((
        BaseSurface::Plane {
            size: [1.0, 1.0],
            tile: [1.0, 1.0],
            mirror_u: false,
            mirror_v: false,
        },
        1.0,
    ));
    let request = VdmRequest {
        height_scale: m.height_scale,
        address: m.address,
        texel: TexelSize::Surface(surface, scale),
        max_side: param("table_size") as u32,
        max_scale_texels: Some(MAX_SCALE_TEXELS),
        theta_samples: param("theta_samples") as u32,
        phi_samples: param("phi_samples") as u32,
        curvature_samples: param("curvatures") as u32,
        curvatures: CurvatureSpan::Surfaces(objects.to_vec()),
        max_bend: Some(MAX_BEND),
        k: param("k") as u32,
        k_mvm: param("k_mvm") as u32,
        fit_rank: true,
    };
    let fit = VdmParams::fit(map, &request);
    let asked = VdmParams::fit(
        map,
        &VdmRequest {
            max_scale_texels: None,
            ..request
        },
    );
    VdmPlan {
        map: [map.0, map.1],
        table: [fit.table.0, fit.table.1],
        downsample: fit.factor,
        max_side: fit.max_side,
        downsample_reason: fit.reason.map(|r| match r {
            DownsampleReason::MaxSide => "table_size",
            DownsampleReason::HeightScale => "height scale",
        }),
        curvature_cut: fit.curvature_cut,
        params: fit.params,
        table_size: param("table_size") as u32,
        asked: ([asked.table.0, asked.table.1], asked.params.scale_texels()),
    }
}

/// The planned table of `map` for material `name`: from the process's
/// memory cache, else [`vdm::build`] with `cache_dir` (reporting to
/// `progress`).
pub fn table_for(
    plan: &VdmPlan,
    name: &str,
    map: &HeightMap,
    cache_dir: Option<PathBuf>,
    progress: ProgressSink,
) -> Result<(Arc<VdmTable>, VdmBuilt), VdmError> {
    let (table_map, factor) = vdm::downsample(map, plan.max_side);
    debug_assert_eq!(factor, plan.downsample);
    let params = plan.params;
    let key = vdm::cache_key(&table_map, &params);
    let cached = memory()
        .lock()
        .ok()
        .and_then(|c| c.get(&key).cloned())
        .filter(|t| t.params == params);
    let (table, source) = match cached {
        Some(t) => (t, "memory cache"),
        None => {
            let table = Arc::new(vdm::build(
                &table_map,
                &params,
                &BuildOptions {
                    cache_dir,
                    progress,
                },
            )?);
            let source = if table.cache_hit {
                "disk cache"
            } else {
                "built"
            };
            if let Ok(mut c) = memory().lock() {
                if c.len() >= MEMORY_CACHE {
                    c.clear();
                }
                c.insert(key, table.clone());
            }
            (table, source)
        }
    };
    let built = VdmBuilt {
        material: name.to_string(),
        source,
        build_seconds: table.stats.seconds,
        depth_rmse_texels: table.stats.f16.depth.rmse,
        depth_rmse_world: table.stats.f16.depth.rmse * table.params.world_per_texel,
        depth_rmse_fraction_of_s: table.stats.f16.depth.rmse
            / table.params.scale_texels().max(f64::MIN_POSITIVE),
        hit_miss_disagreement: table.stats.f16.hit_miss_disagreement,
        key: table.key,
    };
    Ok((table, built))
}

impl VdmPlan {
    /// One line of `--explain`.
    pub fn line(&self, material: &str) -> String {
        let grid = if self.downsample > 1 {
            format!(
                "{}x{} map box-filtered by {} to {}x{} ({})",
                self.map[0],
                self.map[1],
                self.downsample,
                self.table[0],
                self.table[1],
                match self.downsample_reason {
                    Some("height scale") => format!(
                        "table_size {} overridden: the {}x{} grid it allows would make S {:.2} table texels, over the limit of {MAX_SCALE_TEXELS} (a deeper slab: every traced ray crosses more cells), so the map is filtered further, to S = {:.2}",
                        self.table_size,
                        self.asked.0[0],
                        self.asked.0[1],
                        self.asked.1,
                        self.params.scale_texels()
                    ),
                    _ => format!("table_size {}", self.table_size),
                }
            )
        } else {
            format!("{}x{} (the map's own grid)", self.table[0], self.table[1])
        };
        let p = &self.params;
        let c = &p.curvatures;
        format!(
            "vdm table {material}: {grid}, {} theta x {} phi x {} curvatures [{:.4}, {:.4}] texel units{}, k {} k_mvm {}, S {:.3} texels, texel {:.4e} world units; {} bytes RGBA16F",
            p.theta_samples,
            p.phi_samples,
            c.count,
            c.min(),
            c.max(),
            if self.curvature_cut {
                format!(" (cut to S|c| <= {MAX_BEND})")
            } else {
                String::new()
            },
            p.k,
            p.k_mvm,
            p.scale_texels(),
            p.world_per_texel,
            self.texture_bytes(),
        )
    }
}

/// A landing further than this from the exact relief's, in screen pixels
/// (the budget auto and the accuracy reports count in), is off in
/// [`view_check`].
pub const VIEW_CHECK_PX: f64 = 1.0;
/// The hit/miss disagreement, or the share of off pixels, above which
/// [`ViewCheck::warning`] warns.
pub const VIEW_CHECK_LIMIT: f64 = 0.1;
/// Most pixels [`view_check`] traces (a stride over the shell's pixels
/// beyond it).
const VIEW_CHECK_PIXELS: usize = 16_384;

/// vdm's table checked on the frame's own views: every pixel of the frame
/// whose camera ray enters one plane object's shell from above inside its
/// uv bounds (and that no other object covers), the exact trace of the
/// full-resolution height map along that ray from that shell point against
/// what the table drew there (the analysis targets: a hit, or nothing where
/// the table said miss and the fragment was discarded). A ray that meets
/// the shell's plane past the uv bounds may enter the slab through a side:
/// it is traced from there too (the map's address mode stands for the
/// relief beyond the bounds, where the plane has none: a landing there is a
/// miss), and the table's side-wall hits count as hits on both sides (the
/// wall rule is the truth's). The hit/miss disagreement is `accuracy`'s
/// figure over those pixels; where both hit, the landed points are
/// compared reprojected by the camera.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ViewCheck {
    /// The object's name in the plan.
    pub object: String,
    /// Its material.
    pub material: String,
    /// Pixels checked: rays where the table or the exact trace hits.
    pub pixels: u64,
    /// Of them, the share where exactly one of the table and the exact
    /// trace hits (`accuracy`'s `hit_miss_disagreement` on these pixels).
    pub hit_miss_disagreement: f64,
    /// Pixels where both hit.
    pub both_hit: u64,
    /// Of those, the share landing over [`VIEW_CHECK_PX`] from the exact
    /// relief point on screen.
    pub off_fraction: f64,
    /// The 99th percentile of the landing error where both hit, screen
    /// pixels (0 where none did).
    pub p99_px: f64,
    /// The same in height-map texels.
    pub p99_texels: f64,
}

impl ViewCheck {
    /// One line of `--explain`.
    pub fn line(&self) -> String {
        format!(
            "vdm view check {} ({}): {} of the frame's pixels checked against the exact relief: hit/miss disagreement {:.3}; of the {} both hit, {:.3} land over {VIEW_CHECK_PX} px from the relief, p99 {:.2} px, {:.2} texels",
            self.object,
            self.material,
            self.pixels,
            self.hit_miss_disagreement,
            self.both_hit,
            self.off_fraction,
            self.p99_px,
            self.p99_texels
        )
    }

    /// The warning where the hit/miss disagreement or the share of off
    /// pixels is over [`VIEW_CHECK_LIMIT`]: the table cannot represent
    /// this relief at these views.
    pub fn warning(&self, table: &str) -> Option<String> {
        (self.hit_miss_disagreement > VIEW_CHECK_LIMIT || self.off_fraction > VIEW_CHECK_LIMIT)
            .then(|| {
                format!(
                    "{}: vdm's table disagrees with the exact relief on hit or miss at {:.3} of its {} pixels and lands {:.3} of the {} both hit over {VIEW_CHECK_PX} px off (p99 {:.2} px, {:.2} texels; {table}): the table cannot represent this relief at these views; draw it with maxmip, or relief or cone-step with max_error_px, or lower height_scale",
                    self.object,
                    self.hit_miss_disagreement,
                    self.pixels,
                    self.off_fraction,
                    self.both_hit,
                    self.p99_px,
                    self.p99_texels
                )
            })
    }
}

/// The line `--explain` prints for a vdm object [`view_check`] does not
/// check (a base other than a plane).
pub fn unchecked_line(name: &str, material: &str) -> String {
    format!(
        "vdm view check {name} ({material}): not checked: its base is not a plane (the exact check traces a plane's straight rays only); measure it with `asperity accuracy`"
    )
}

fn p99(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * 0.99).round() as usize]
}

/// The frame's pixels whose camera ray meets the plane of a plane object's
/// shell from above, with the uv there (inside the uv bounds or past them,
/// where the ray may enter the slab through a side); in object space the plane is
/// `p(uv) = p0 + u pu + v pv` (`pu`, `pv` orthogonal), the shell `off`
/// along its normal.
fn shell_pixels(
    o: &ObjectDesc,
    off: f64,
    camera: &crate::scene::camera::Camera,
    base: &[[f32; 4]],
    id: f32,
) -> Vec<(usize, glam::DVec2)> {
    use glam::DVec2;
    let to_local = crate::scene::object_to_world(&o.transform).inverse();
    let p = o.surface.eval(DVec2::ZERO);
    let eye = to_local.transform_point3(camera.eye);
    let top = p.p + p.n * off;
    let width = camera.width as usize;
    let mut out = Vec::new();
    for (k, b) in base.iter().enumerate() {
        // Another object drew this pixel: it covers the shell there.
        if b[2] != 0.0 && b[2] != id {
            continue;
        }
        let ray = camera.pixel_ray((k % width) as u32, (k / width) as u32);
        let d = to_local.transform_vector3(ray.dir);
        let (above, towards) = ((eye - top).dot(p.n), d.dot(p.n));
        if !(above > 0.0 && towards < 0.0) {
            continue;
        }
        let q = eye + d * (-above / towards) - p.p;
        let uv = DVec2::new(
            q.dot(p.pu) / p.pu.length_squared(),
            q.dot(p.pv) / p.pv.length_squared(),
        );
        out.push((k, uv));
    }
    out
}

/// The smallest `t >= 0` where `start + t along` lies in the box
/// `[lo, hi]` (0 inside it), `None` where the line never enters it.
fn entry_param(
    start: glam::DVec2,
    along: glam::DVec2,
    (lo, hi): (glam::DVec2, glam::DVec2),
) -> Option<f64> {
    let (mut t0, mut t1) = (0.0_f64, f64::INFINITY);
    for (s, d, a, b) in [
        (start.x, along.x, lo.x, hi.x),
        (start.y, along.y, lo.y, hi.y),
    ] {
        if d == 0.0 {
            if s < a || s > b {
                return None;
            }
            continue;
        }
        let (ta, tb) = ((a - s) / d, (b - s) / d);
        t0 = t0.max(ta.min(tb));
        t1 = t1.min(ta.max(tb));
    }
    (t0 <= t1).then_some(t0)
}

/// Whether a uv lies inside a plane object's uv bounds.
fn uv_inside(o: &ObjectDesc) -> impl Fn(glam::DVec2) -> bool {
    let (lo, hi) = o.surface.uv_bounds();
    let (u0, u1) = (lo[0].min(hi[0]), lo[0].max(hi[0]));
    let (v0, v1) = (lo[1].min(hi[1]), lo[1].max(hi[1]));
    move |uv| (u0..=u1).contains(&uv.x) && (v0..=v1).contains(&uv.y)
}

/// [`ViewCheck`] of object `index` of `scene` (named `name`, drawn with
/// vdm) seen by `camera`, from the frame's analysis targets `landed` and
/// `base` (the object's pixels carry id `index + 1`); `None` for a base
/// other than a plane (the exact check traces the plane's straight rays
/// only: [`unchecked_line`]) or where no ray entering the shell hits.
pub fn view_check(
    scene: &LoadedScene,
    index: usize,
    name: &str,
    camera: &crate::scene::camera::Camera,
    landed: &[[f32; 4]],
    base: &[[f32; 4]],
) -> Result<Option<ViewCheck>, RenderError> {
    use glam::{DVec2, DVec3};
    let o = &scene.desc.objects[index];
    if !matches!(o.surface, BaseSurface::Plane { .. }) {
        return Ok(None);
    }
    let m = &scene.desc.materials[&o.material];
    let Some(map) = crate::scene::maps::material_height(scene, &o.material, m)
        .map_err(|e| RenderError::Input(e.to_string()))?
    else {
        return Ok(None);
    };
    let (w, h) = (f64::from(map.width()), f64::from(map.height()));
    let texel = crate::scene::vdm::world_per_texel(&o.surface, 1.0, map.width(), map.height());
    let tracer = vdm::Tracer::new(&map, m.address, m.height_scale / texel);
    let to_world = crate::scene::object_to_world(&o.transform);
    let to_local = to_world.inverse();
    // The relief point over texel-centre position q, on screen.
    let screen = |q: DVec2| {
        let uv = DVec2::new((q.x + 0.5) / w, (q.y + 0.5) / h);
        let p = o.surface.eval(uv);
        let local = p.p + p.n * m.height_scale * (tracer.height(q.x, q.y) - m.z0);
        camera
            .project(to_world.transform_point3(local))
            .map(|(px, _)| px)
    };
    let id = (index + 1) as f32;
    // The analysis target's statuses (crate::metrics::geometry::status):
    // 0 background (the table's miss, discarded), 2 miss, 6 no tangent
    // (not the table's: skipped below); every other code the object drew
    // is a hit.
    let drew = |k: usize| base[k][2] == id && !matches!(landed[k][3].round() as u32, 0 | 2);
    let shell = shell_pixels(o, m.height_scale * (1.0 - m.z0), camera, base, id);
    let inside = uv_inside(o);
    let texel_bounds = {
        let (lo, hi) = o.surface.uv_bounds();
        let a = DVec2::new(lo[0].min(hi[0]) * w - 0.5, lo[1].min(hi[1]) * h - 0.5);
        let b = DVec2::new(lo[0].max(hi[0]) * w - 0.5, lo[1].max(hi[1]) * h - 0.5);
        (a, b)
    };
    let stride = shell.len().div_ceil(VIEW_CHECK_PIXELS).max(1);
    let (mut either, mut one) = (0u64, 0u64);
    let (mut pixels, mut texels) = (Vec::new(), Vec::new());
    for &(k, uv) in shell.iter().step_by(stride) {
        if base[k][2] == id && landed[k][3].round() as u32 == 6 {
            // No tangent frame (status 6): the relief family's fallback
            // drew the rasterised uv without the table, so the pixel says
            // nothing of it; and a degenerate frame's texel scale makes
            // the exact trace walk its whole cell limit (minutes a frame).
            continue;
        }
        let top = inside(uv);
        if !top && landed[k][3].round() as u32 == 7 && base[k][2] == id {
            // The table drew a side wall (status 7): the truth's wall hit
            // by the same rule (below the relief at the boundary).
            either += 1;
            continue;
        }
        let p = o.surface.eval(uv);
        let entry = p.p + p.n * m.height_scale * (1.0 - m.z0);
        let d = to_local.transform_vector3(to_world.transform_point3(entry) - camera.eye);
        let dir = DVec3::new(
            w * d.dot(p.pu) / p.pu.length_squared(),
            h * d.dot(p.pv) / p.pv.length_squared(),
            d.dot(p.n) / texel,
        );
        let (theta, phi) = vdm::direction_angles(dir);
        let start = DVec2::new(uv.x * w - 0.5, uv.y * h - 0.5);
        // From where the ray's uv path enters the bounds (the shell point
        // itself inside them; a ray meeting the shell's plane past them
        // enters through a side, or never); a landing past the bounds is
        // the ray leaving through a side (the map's address mode extends
        // the relief there; the plane does not).
        let along = theta.sin() * DVec2::new(phi.cos(), phi.sin());
        let exact = entry_param(start, along, texel_bounds)
            .and_then(|t_in| tracer.depth_from(start.x, start.y, theta, phi, t_in))
            .map(|t| start + t * along)
            .filter(|e| inside(DVec2::new((e.x + 0.5) / w, (e.y + 0.5) / h)));
        // Past the bounds the table draws only walls (counted above).
        let table = top && drew(k);
        if exact.is_none() && !table {
            continue;
        }
        either += 1;
        let Some(e) = exact.filter(|_| table) else {
            one += 1;
            continue;
        };
        let gpu = DVec2::new(
            f64::from(landed[k][0]) * w - 0.5,
            f64::from(landed[k][1]) * h - 0.5,
        );
        pixels.push(match (screen(e), screen(gpu)) {
            (Some(a), Some(b)) => (a - b).length(),
            _ => f64::INFINITY,
        });
        texels.push((gpu - e).length());
    }
    if either == 0 {
        return Ok(None);
    }
    let off = pixels.iter().filter(|e| **e > VIEW_CHECK_PX).count();
    let both = pixels.len();
    Ok(Some(ViewCheck {
        object: name.to_string(),
        material: o.material.clone(),
        pixels: either,
        hit_miss_disagreement: one as f64 / either as f64,
        both_hit: both as u64,
        off_fraction: if both == 0 {
            0.0
        } else {
            off as f64 / both as f64
        },
        p99_px: p99(pixels),
        p99_texels: p99(texels),
    }))
}
