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
//! texels (a deeper slab makes every traced ray cross more cells; only the
//! extremes reach it). The curvature samples cover the normal curvatures
//! of the material's objects, cut to `S |c| <= 0.4` (the table's model needs
//! a shell thinner than half the radius of curvature). The arithmetic is
//! [`VdmParams::for_map`]'s, shared with `asperity vdm build`; this module
//! supplies the material's request. The plan records every such decision
//! (`--explain`).

use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::{Arc, Mutex, OnceLock};

use serde::Serialize;

use crate::scene::desc::MaterialDesc;
use crate::scene::surface::BaseSurface;
use crate::surface::HeightMap;
use crate::surface::vdm::{
    self, BuildOptions, CurvatureRange, CurvatureSpan, DownsampleReason, TexelSize, VdmError,
    VdmParams, VdmRequest, VdmTable,
};
use crate::technique::TechniqueInfo;

/// The largest height scale, in table texels, a table is built for.
pub const MAX_SCALE_TEXELS: f64 = 16.0;
/// The largest `S |c|` of the curvature samples.
pub const MAX_BEND: f64 = 0.4;
/// Tables kept in memory per process (each at most a few MB).
const MEMORY_CACHE: usize = 32;

/// What the renderer built for one vdm material (`--explain`).
#[derive(Clone, Debug, Serialize)]
pub struct VdmReport {
    pub material: String,
    /// The height map's size and the table's texel grid.
    pub map: [u32; 2],
    pub table: [u32; 2],
    /// The box filter's integer factor (1: the map itself).
    pub downsample: u32,
    /// Why the grid is smaller than the map: "table_size", "height scale".
    pub downsample_reason: Option<&'static str>,
    pub theta_samples: u32,
    pub phi_samples: u32,
    pub curvatures: CurvatureRange,
    /// The curvature range was cut to `S |c| <= 0.4`.
    pub curvature_cut: bool,
    pub k: u32,
    pub k_mvm: u32,
    /// `S`, table texels, and the world size of a table texel.
    pub scale_texels: f64,
    pub world_per_texel: f64,
    /// The four RGBA16F arrays.
    pub texture_bytes: u64,
    /// "built", "disk cache" or "memory cache".
    pub source: &'static str,
    pub build_seconds: f64,
    /// Reconstruction against the exact table, through f16.
    pub depth_rmse_texels: f64,
    pub hit_miss_disagreement: f64,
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

/// The parameters and table map for `map` under material `m` drawn on
/// `objects` (`(surface, uniform scale)`, the first sets the texel size):
/// the material's tunables as a [`VdmRequest`] for [`VdmParams::for_map`].
pub fn params_for(
    t: &TechniqueInfo,
    m: &MaterialDesc,
    map: &HeightMap,
    objects: &[(BaseSurface, f64)],
) -> (HeightMap, VdmParams, VdmReport) {
    let param = |name: &str| crate::render::tess::param(t, m, name);
    let (surface, scale) = objects.first().cloned().unwrap_or((
        BaseSurface::Plane {
            size: [1.0, 1.0],
            tile: [1.0, 1.0],
            mirror_u: false,
        },
        1.0,
    ));
    let fit = VdmParams::for_map(
        map,
        &VdmRequest {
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
        },
    );
    let params = fit.params;
    let report = VdmReport {
        material: String::new(),
        map: [map.width(), map.height()],
        table: [fit.map.width(), fit.map.height()],
        downsample: fit.factor,
        downsample_reason: fit.reason.map(|r| match r {
            DownsampleReason::MaxSide => "table_size",
            DownsampleReason::HeightScale => "height scale",
        }),
        theta_samples: params.theta_samples,
        phi_samples: params.phi_samples,
        curvatures: params.curvatures,
        curvature_cut: fit.curvature_cut,
        k: params.k,
        k_mvm: params.k_mvm,
        scale_texels: params.scale_texels(),
        world_per_texel: params.world_per_texel,
        texture_bytes: 0,
        source: "built",
        build_seconds: 0.0,
        depth_rmse_texels: 0.0,
        hit_miss_disagreement: 0.0,
    };
    (fit.map, params, report)
}

/// The table of `map` for material `name` (see [`params_for`]): from the
/// process's memory cache, else [`vdm::build`] with `cache_dir`.
pub fn table_for(
    t: &TechniqueInfo,
    name: &str,
    m: &MaterialDesc,
    map: &HeightMap,
    objects: &[(BaseSurface, f64)],
    cache_dir: Option<PathBuf>,
) -> Result<(Arc<VdmTable>, VdmReport), VdmError> {
    let (table_map, params, mut report) = params_for(t, m, map, objects);
    report.material = name.to_string();
    let key = vdm::cache_key(&table_map, &params);
    let cached = memory()
        .lock()
        .ok()
        .and_then(|c| c.get(&key).cloned())
        .filter(|t| t.params == params);
    let table = match cached {
        Some(t) => {
            report.source = "memory cache";
            t
        }
        None => {
            let table = Arc::new(vdm::build(
                &table_map,
                &params,
                &BuildOptions {
                    cache_dir,
                    progress: false,
                },
            )?);
            report.source = if table.cache_hit {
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
            table
        }
    };
    report.build_seconds = table.stats.seconds;
    report.texture_bytes = table.stats.compressed_bytes;
    report.depth_rmse_texels = table.stats.f16.depth.rmse;
    report.hit_miss_disagreement = table.stats.f16.hit_miss_disagreement;
    Ok((table, report))
}

impl VdmReport {
    /// One line of `--explain`.
    pub fn line(&self) -> String {
        let grid = if self.downsample > 1 {
            format!(
                "{}x{} map box-filtered by {} to {}x{} ({})",
                self.map[0],
                self.map[1],
                self.downsample,
                self.table[0],
                self.table[1],
                match self.downsample_reason {
                    Some("height scale") => format!("S <= {MAX_SCALE_TEXELS} table texels"),
                    _ => "table_size".to_string(),
                }
            )
        } else {
            format!("{}x{} (the map's own grid)", self.table[0], self.table[1])
        };
        let c = &self.curvatures;
        format!(
            "{}: table {grid}, {} theta x {} phi x {} curvatures [{:.4}, {:.4}] texel units{}, k {} k_mvm {}, S {:.3} texels, texel {:.4e} world units; {} bytes RGBA16F; {} in {:.2} s; f16 depth rmse {:.4} texels, hit/miss disagreement {:.4}",
            self.material,
            self.theta_samples,
            self.phi_samples,
            c.count,
            c.min(),
            c.max(),
            if self.curvature_cut {
                format!(" (cut to S|c| <= {MAX_BEND})")
            } else {
                String::new()
            },
            self.k,
            self.k_mvm,
            self.scale_texels,
            self.world_per_texel,
            self.texture_bytes,
            self.source,
            self.build_seconds,
            self.depth_rmse_texels,
            self.hit_miss_disagreement,
        )
    }
}
