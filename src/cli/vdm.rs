//! `asperity vdm build`: a VDM table from a height map or for a scene's
//! material ([`asperity::render::vdm_build`]), with the estimate before
//! the build and the table's sizes and errors after it.

use std::borrow::Borrow;
use std::path::{Path, PathBuf};

use asperity::io::ProgressSink;
use asperity::render::vdm_build::{MapRequest, MapTable, SceneTable, VdmBuildError};
use asperity::surface::vdm::{self, BuildEstimate, VdmTable};

use super::args::{VdmBuildArgs, VdmCommand};
use super::common::{bad, check_outputs, load_scene, user};
use super::progress::cli_progress;

/// Runs `asperity vdm build`: from a height map, or with `--scene` for a
/// material of a scene.
pub fn run(command: &VdmCommand) -> anyhow::Result<()> {
    let VdmCommand::Build(args) = command;
    match (&args.heightmap, &args.scene) {
        (Some(heightmap), _) => build_map(heightmap, args),
        (None, Some(scene)) => build_scene(scene, args),
        (None, None) => Err(bad("vdm build: give HEIGHTMAP.png or --scene SCENE.toml")),
    }
}

/// `vdm build HEIGHTMAP`: the table of a height map with the flags'
/// parameters.
fn build_map(heightmap: &Path, a: &VdmBuildArgs) -> anyhow::Result<()> {
    let map = asperity::surface::HeightMap::load(heightmap).map_err(|e| bad(e.to_string()))?;
    check_outputs(&[a.output.as_path()], &[heightmap.to_path_buf()])?;
    let request = MapRequest {
        size: a.size,
        theta: a.theta,
        phi: a.phi,
        curvatures: a.curvatures,
        curvature_range: a.curvature_range.as_deref(),
        k: a.k,
        k_mvm: a.k_mvm,
        height_scale: a.height_scale,
        texel_size: a.texel_size,
        address: &a.address,
    };
    let job = MapTable::fit(&map, &request, heightmap.display().to_string()).map_err(user)?;
    if job.factor > 1 {
        println!(
            "downsampled {}x{} to {}x{} (box filter, factor {}); a texel is now {} world units",
            map.width(),
            map.height(),
            job.map.width(),
            job.map.height(),
            job.factor,
            job.params.world_per_texel
        );
    }
    build_and_save(
        a,
        |dir| job.check(dir),
        |dir, progress| job.build(dir, progress),
    )
}

/// The VDM tables' cache folder, the renderer's (its kind's subfolder of the
/// cache root).
fn vdm_cache_dir() -> Option<std::path::PathBuf> {
    asperity::render::derived::default_cache_dir(asperity::technique::DerivedMapKind::VdmTable)
}

/// `vdm build --scene`: the table `render` builds for a material of the
/// scene, under the render's cache key.
fn build_scene(scene: &Path, a: &VdmBuildArgs) -> anyhow::Result<()> {
    let loaded = load_scene(scene, &None, &None, &a.set)?;
    check_outputs(&[a.output.as_path()], &loaded.input_files())?;
    let job = SceneTable::plan(&loaded, a.material.as_deref()).map_err(user)?;
    println!("{}", job.plan_line());
    build_and_save(
        a,
        |dir| job.check(dir),
        |dir, progress| job.build(dir, progress),
    )
}

/// The steps both kinds of table share: the parameters checked and the
/// estimate printed before the build (a table that cannot be built is
/// refused before either), the build (or the cache's table), the file
/// written and the table's report.
fn build_and_save<T: Borrow<VdmTable>>(
    a: &VdmBuildArgs,
    check: impl FnOnce(Option<&Path>) -> Result<Option<BuildEstimate>, VdmBuildError>,
    build: impl FnOnce(Option<PathBuf>, ProgressSink) -> Result<T, VdmBuildError>,
) -> anyhow::Result<()> {
    let cache_dir = if a.no_cache { None } else { vdm_cache_dir() };
    let estimate = check(cache_dir.as_deref()).map_err(user)?;
    print_estimate(estimate.as_ref());
    let table = build(cache_dir, cli_progress()).map_err(user)?;
    let table = table.borrow();
    table.save(&a.output).map_err(user)?;
    print_table_report(table, &a.output);
    Ok(())
}

/// The cost model's estimate ([`asperity::surface::vdm::estimate`]), one
/// line before the build starts, or that the cache holds the table (`None`).
fn print_estimate(estimate: Option<&BuildEstimate>) {
    let Some(e) = estimate else {
        println!("estimate: in the cache, no build");
        return;
    };
    println!(
        "estimate: {:.1} s on {} threads (cost model, per thread: {} rays x {:.1e} s + {:.2} cells a ray x ({} flat rays x {:.1e} s + {} curved rays x {:.1e} s) + {:.2e} factor multiply-adds x {:.1e} s)",
        e.seconds,
        e.threads,
        e.flat_rays + e.curved_rays,
        vdm::SECONDS_PER_RAY,
        e.cells_per_ray,
        e.flat_rays,
        vdm::SECONDS_PER_FLAT_CELL,
        e.curved_rays,
        vdm::SECONDS_PER_CURVED_CELL,
        e.factor_flops,
        vdm::SECONDS_PER_FACTOR_FLOP
    );
}

/// The table's grid, time, sizes and errors, and where it was written.
fn print_table_report(table: &VdmTable, output: &Path) {
    let params = &table.params;
    let st = &table.stats;
    let mb = |b: u64| b as f64 / (1024.0 * 1024.0);
    println!(
        "table: {}x{} texels x {} theta x {} phi x {} curvatures {:?} (texel units), S = {:.4} texels",
        table.width,
        table.height,
        params.theta_samples,
        params.phi_samples,
        params.curvatures.count,
        params
            .curvatures
            .values()
            .iter()
            .map(|c| (c * 1e4).round() / 1e4)
            .collect::<Vec<_>>(),
        params.scale_texels()
    );
    println!(
        "time: {:.2} s ({} threads){}",
        st.seconds,
        st.threads,
        if table.cache_hit {
            ", loaded from the cache"
        } else {
            ""
        }
    );
    println!(
        "raw: {} entries = {} bytes ({:.2} MB at one byte an entry) + max-view map {} bytes ({:.2} MB); {:.2} MB as f32",
        st.entries,
        st.raw_bytes,
        mb(st.raw_bytes),
        st.raw_mvm_bytes,
        mb(st.raw_mvm_bytes),
        mb(st.raw_f32_bytes)
    );
    println!(
        "compressed: {} bytes ({:.3} MB) in RGBA16F: k = {}, k_mvm = {}; ratio {:.1}:1 against the raw bytes",
        st.compressed_bytes,
        mb(st.compressed_bytes),
        table.compressed.k,
        table.compressed.k_mvm,
        (st.raw_bytes + st.raw_mvm_bytes) as f64 / st.compressed_bytes.max(1) as f64
    );
    println!("misses: {:.2} % of entries", 100.0 * st.miss_fraction);
    for (name, r) in [("f32 factors", &st.f32), ("f16 textures", &st.f16)] {
        // In world units and as a share of the slab too: a texel halves
        // with each doubling of the grid, so texels alone do not compare
        // tables of different sizes (docs/techniques.md, "Depth error and table size").
        println!(
            "error ({name}): |dd| RMSE {:.4} texels ({:.3e} world units, {:.1} % of S), p95 {:.4}, max {:.3}; hit/miss disagreement {:.3} %; max-view RMSE {:.3} deg",
            r.depth.rmse,
            r.depth.rmse * params.world_per_texel,
            100.0 * r.depth.rmse / params.scale_texels().max(f64::MIN_POSITIVE),
            r.depth.p95,
            r.depth.max,
            100.0 * r.hit_miss_disagreement,
            r.mvm_rmse_deg
        );
    }
    println!("wrote {} (key {:016x})", output.display(), table.key);
}
