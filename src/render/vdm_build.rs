//! A VDM table built on its own, outside a render (`asperity vdm build`):
//! from a height map and explicit parameters ([`MapTable`]), or for a
//! material of a scene as `render` builds it ([`SceneTable`]: the render's
//! plan, under the render's cache key). Each goes in phases (fit or plan,
//! [`check`](MapTable::check) with the cost model's estimate, build) so a
//! caller can report between them; nothing here prints.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use crate::error::UserFault;
use crate::io::ProgressSink;
use crate::render::renderer::RenderError;
use crate::render::vdm::{VdmPlan, scene_materials, scene_table, table_for};
use crate::scene::desc::LoadedScene;
use crate::scene::vdm_params::{CurvatureSpan, TexelSize, VdmRequest};
use crate::surface::vdm::{self, BuildEstimate, BuildOptions, VdmError, VdmParams, VdmTable};
use crate::surface::{AddressMode, HeightMap};

/// The longest side of a table's texel grid a request may ask for.
pub const MAX_TABLE_SIDE: u32 = 256;

/// Why a table was not built.
#[derive(Debug)]
pub enum VdmBuildError {
    /// A request no table can be built from: a parameter out of range or
    /// unreadable, or no material (or no single one) to build it for. The
    /// user's.
    Request(String),
    /// The scene's material gives no table (its tunables or height map).
    Scene(RenderError),
    /// The table's parameters were refused or its build failed; `context`
    /// says for what (the height map, or the material's `params.vdm`).
    Table {
        /// Where: prefixed to the error's message.
        context: String,
        /// What went wrong.
        error: VdmError,
    },
}

impl std::fmt::Display for VdmBuildError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            VdmBuildError::Request(message) => f.write_str(message),
            VdmBuildError::Scene(e) => e.fmt(f),
            VdmBuildError::Table { context, error } => write!(f, "{context}: {error}"),
        }
    }
}

/// The message already holds the wrapped error's, so the source is the
/// wrapped error's own (its message is not repeated down the chain).
impl std::error::Error for VdmBuildError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            VdmBuildError::Request(_) => None,
            VdmBuildError::Scene(e) => e.source(),
            VdmBuildError::Table { error, .. } => error.source(),
        }
    }
}

/// A request is the user's; otherwise whoever the wrapped error blames.
impl UserFault for VdmBuildError {
    fn is_user_error(&self) -> bool {
        match self {
            VdmBuildError::Request(_) => true,
            VdmBuildError::Scene(e) => e.is_user_error(),
            VdmBuildError::Table { error, .. } => error.is_user_error(),
        }
    }
}

/// The parameters of a table built from a height map, as given
/// (`asperity vdm build HEIGHTMAP`'s flags).
#[derive(Clone, Debug)]
pub struct MapRequest<'a> {
    /// Longest side of the table's texel grid (1..=[`MAX_TABLE_SIDE`]).
    pub size: u32,
    /// Polar-angle samples.
    pub theta: u32,
    /// Azimuth samples.
    pub phi: u32,
    /// Curvature samples (1..=[`crate::limits::MAX_CURVATURE_SAMPLES`]).
    pub curvatures: u32,
    /// `MIN:MAX` in texel units, or `None` for [`CurvatureSpan::OneTile`].
    pub curvature_range: Option<&'a str>,
    /// Eigen-functions of the depth.
    pub k: u32,
    /// Eigen-functions of the max-view-angle map.
    pub k_mvm: u32,
    /// Height scale, world units.
    pub height_scale: f64,
    /// World size of one texel of the input map (`None`: 1 / its width).
    pub texel_size: Option<f64>,
    /// `repeat`, `clamp` or `mirror-repeat`.
    pub address: &'a str,
}

/// A height map's table, fitted to a [`MapRequest`] but not built.
#[derive(Debug)]
pub struct MapTable {
    /// The map the table is built from: the input, or its box-filtered copy.
    pub map: HeightMap,
    /// The box filter's integer factor (1: the input itself).
    pub factor: u32,
    /// The table's parameters on `map`'s grid.
    pub params: VdmParams,
    /// What errors name (the input's path).
    context: String,
}

impl MapTable {
    /// Checks `request`'s parameters and fits `map` to them; `context`
    /// names the map in later errors.
    pub fn fit(
        map: &HeightMap,
        request: &MapRequest,
        context: impl Into<String>,
    ) -> Result<MapTable, VdmBuildError> {
        use crate::limits::MAX_CURVATURE_SAMPLES;
        let bad = VdmBuildError::Request;
        if !(1..=MAX_TABLE_SIDE).contains(&request.size) {
            return Err(bad(format!(
                "--size {}: allowed 1..={MAX_TABLE_SIDE}",
                request.size
            )));
        }
        if !(1..=MAX_CURVATURE_SAMPLES).contains(&request.curvatures) {
            return Err(bad(format!(
                "--curvatures {}: allowed 1..={MAX_CURVATURE_SAMPLES}",
                request.curvatures
            )));
        }
        let address: AddressMode =
            serde_json::from_value(serde_json::Value::String(request.address.to_string()))
                .map_err(|_| {
                    bad(format!(
                        "--address {}: allowed repeat, clamp, mirror-repeat",
                        request.address
                    ))
                })?;
        let curvatures = match request.curvature_range {
            None => CurvatureSpan::OneTile,
            Some(text) => {
                let (lo, hi) = parse_range(text).ok_or_else(|| {
                    bad(format!(
                        "--curvature-range {text}: expected MIN:MAX, two finite numbers with MIN <= MAX"
                    ))
                })?;
                CurvatureSpan::Range(lo, hi)
            }
        };
        let fit = VdmParams::for_map(
            map,
            &VdmRequest {
                height_scale: request.height_scale,
                address,
                texel: TexelSize::Input(request.texel_size.unwrap_or(1.0 / f64::from(map.width()))),
                max_side: request.size,
                max_scale_texels: None,
                theta_samples: request.theta,
                phi_samples: request.phi,
                curvature_samples: request.curvatures,
                curvatures,
                max_bend: None,
                k: request.k,
                k_mvm: request.k_mvm,
                fit_rank: false,
            },
        );
        Ok(MapTable {
            map: fit.map,
            factor: fit.factor,
            params: fit.params,
            context: context.into(),
        })
    }

    /// Refuses parameters no table can be built with, before the build
    /// starts; then the cost model's estimate of the build (`None`: the
    /// cache in `cache_dir` holds the table).
    pub fn check(&self, cache_dir: Option<&Path>) -> Result<Option<BuildEstimate>, VdmBuildError> {
        self.params
            .validate(self.map.width(), self.map.height())
            .and_then(|()| self.params.check_scale_texels())
            .map_err(|error| self.at(error))?;
        Ok(estimate(&self.map, &self.params, cache_dir))
    }

    /// Builds the table (or loads it from `cache_dir`), reporting to
    /// `progress`.
    pub fn build(
        &self,
        cache_dir: Option<PathBuf>,
        progress: ProgressSink,
    ) -> Result<VdmTable, VdmBuildError> {
        let options = BuildOptions {
            cache_dir,
            progress,
        };
        vdm::build(&self.map, &self.params, &options).map_err(|error| self.at(error))
    }

    fn at(&self, error: VdmError) -> VdmBuildError {
        VdmBuildError::Table {
            context: self.context.clone(),
            error,
        }
    }
}

/// `MIN:MAX`, two finite numbers with `MIN <= MAX`.
fn parse_range(text: &str) -> Option<(f64, f64)> {
    text.split_once(':')
        .and_then(|(l, h)| Some((l.trim().parse::<f64>().ok()?, h.trim().parse::<f64>().ok()?)))
        .filter(|(l, h)| l.is_finite() && h.is_finite() && l <= h)
}

/// The table `render` builds for a material of a scene, planned but not
/// built: [`scene_table`], then [`table_for`] as the render's derived map
/// does, so its cache key is the render's.
#[derive(Debug)]
pub struct SceneTable {
    /// The material the table is for.
    pub material: String,
    /// The render's plan of the table.
    pub plan: VdmPlan,
    /// The material's height map.
    map: HeightMap,
    /// `map` box-filtered to the table's grid.
    table_map: HeightMap,
    /// What errors name (the scene and the material's `params.vdm`).
    context: String,
}

impl SceneTable {
    /// The table of `material` of `scene` (`None`: the one material with
    /// a height map the scene draws, if there is only one).
    pub fn plan(scene: &LoadedScene, material: Option<&str>) -> Result<SceneTable, VdmBuildError> {
        let name = choose_material(scene, material)?;
        let (plan, map) = scene_table(scene, &name).map_err(VdmBuildError::Scene)?;
        let (table_map, _) = vdm::downsample(&map, plan.max_side);
        Ok(SceneTable {
            context: format!("{}: materials.{name}.params.vdm", scene.file.display()),
            material: name,
            plan,
            map,
            table_map,
        })
    }

    /// The plan's line, as `render --explain` prints it.
    pub fn plan_line(&self) -> String {
        self.plan.line(&self.material)
    }

    /// Refuses parameters no table can be built with, before the build
    /// starts; then the cost model's estimate of the build (`None`: the
    /// cache in `cache_dir` holds the table).
    pub fn check(&self, cache_dir: Option<&Path>) -> Result<Option<BuildEstimate>, VdmBuildError> {
        self.plan
            .params
            .validate(self.table_map.width(), self.table_map.height())
            .map_err(|error| self.at(error))?;
        Ok(estimate(&self.table_map, &self.plan.params, cache_dir))
    }

    /// Builds the table (or takes it from the process's or `cache_dir`'s
    /// cache), reporting to `progress`.
    pub fn build(
        &self,
        cache_dir: Option<PathBuf>,
        progress: ProgressSink,
    ) -> Result<Arc<VdmTable>, VdmBuildError> {
        let (table, _) = table_for(&self.plan, &self.material, &self.map, cache_dir, progress)
            .map_err(|error| self.at(error))?;
        Ok(table)
    }

    fn at(&self, error: VdmError) -> VdmBuildError {
        VdmBuildError::Table {
            context: self.context.clone(),
            error,
        }
    }
}

/// `material` if the scene draws it with a height map, or with `None` the
/// only such material.
fn choose_material(scene: &LoadedScene, material: Option<&str>) -> Result<String, VdmBuildError> {
    let names = scene_materials(scene);
    let allowed = if names.is_empty() {
        "none (no object draws a material with a height map)".to_string()
    } else {
        names.join(", ")
    };
    let file = scene.file.display();
    match (material, names.as_slice()) {
        (Some(m), _) if names.iter().any(|n| n == m) => Ok(m.to_string()),
        (Some(m), _) => Err(VdmBuildError::Request(format!(
            "{file}: --material {m}: not a material with a height map that an object draws; allowed: {allowed}"
        ))),
        (None, [one]) => Ok(one.clone()),
        (None, []) => Err(VdmBuildError::Request(format!(
            "{file}: materials: no object draws a material with a height map; a vdm table needs one"
        ))),
        (None, _) => Err(VdmBuildError::Request(format!(
            "{file}: --material: the scene draws several materials with a height map; choose one of: {allowed}"
        ))),
    }
}

/// The cost model's estimate of building `map`'s table, or `None` when
/// the cache in `cache_dir` holds it.
fn estimate(
    map: &HeightMap,
    params: &VdmParams,
    cache_dir: Option<&Path>,
) -> Option<BuildEstimate> {
    let options = BuildOptions {
        cache_dir: cache_dir.map(Path::to_path_buf),
        progress: None,
    };
    (!vdm::is_cached(map, params, &options)).then(|| vdm::estimate(map, params))
}
