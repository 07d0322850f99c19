//! The per-pixel relief family's accuracy and cost, in one run: every
//! technique of the family, `maxmip` and `cone-step` (and `normal`, the cost baseline) on
//! `bricks-plane` at each elevation, p99 uv error against the ground truth
//! and the median GPU timestamp interval of N timed frames after one warm-up
//! (wall time and the process's CPU time per frame beside it), as a ratio
//! to `normal` at the same elevation. On lavapipe the CPU time is the
//! frame's work whatever else the machine runs: the ratio to trust on a
//! shared machine.
//!
//! Run (LP_NUM_THREADS is recorded in the output; scripts/env.sh sets 2):
//! `LP_NUM_THREADS=2 cargo run --release --example relief_costs -- 512 10 30 15`
//! (arguments: size, timed frames, elevations in degrees; these are the
//! defaults). The same figures for one technique come from
//! `asperity accuracy assets/scenes/bricks-plane.toml --technique pom --size 512x512
//! --set camera.elevation_deg=30 --timed 10`.

use asperity::accuracy::{AccuracyOptions, measure};
use asperity::gpu::{Context, ContextDesc};
use asperity::reference::truth::TruthOptions;
use asperity::render::renderer::Renderer;
use asperity::scene::desc::SceneDesc;
use asperity::shader::ShaderCompiler;
use std::path::Path;

/// (label, technique, tunables): every technique at its defaults, and the
/// configurations that decompose pom's cost: one layer (the fixed cost every
/// marcher pays: setup, one height sample, shading) with each shading
/// normal, and 16 fixed layers (the cheapest pom within 1 texel p99 at 15
/// degrees, issue 19).
const CONFIGS: [(&str, &str, &[&str]); 11] = [
    ("normal", "normal", &[]),
    ("parallax", "parallax", &[]),
    ("parallax-offset-limited", "parallax-offset-limited", &[]),
    ("steep-parallax", "steep-parallax", &[]),
    ("pom", "pom", &[]),
    (
        "pom 1 layer, gradient",
        "pom",
        &["min_layers=1", "max_layers=1", "shading=0"],
    ),
    (
        "pom 1 layer, texel normals",
        "pom",
        &["min_layers=1", "max_layers=1"],
    ),
    ("pom 16 layers", "pom", &["min_layers=16", "max_layers=16"]),
    ("relief", "relief", &[]),
    ("maxmip", "maxmip", &[]),
    ("cone-step", "cone-step", &[]),
];

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let size: u32 = args.first().map_or(Ok(512), |a| a.parse())?;
    let frames: u32 = args.get(1).map_or(Ok(10), |a| a.parse())?;
    let elevations: Vec<f64> = if args.len() > 2 {
        args[2..]
            .iter()
            .map(|a| a.parse())
            .collect::<Result<_, _>>()?
    } else {
        vec![30.0, 15.0]
    };
    let ctx = Context::new(&ContextDesc {
        validation: false,
        adapter: std::env::var("ASPERITY_ADAPTER").ok(),
        ..Default::default()
    })?;
    let renderer = Renderer::new(ctx.clone(), ShaderCompiler::from_env()?);
    let scene_path = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/scenes/bricks-plane.toml");
    println!(
        "bricks-plane {size}x{size}, {frames} timed frames after 1 warm-up, LP_NUM_THREADS={}, device: {}",
        std::env::var("LP_NUM_THREADS").unwrap_or_else(|_| "unset".into()),
        ctx.info().name
    );
    println!(
        "{:>5}  {:<28} {:>10} {:>10} {:>9} {:>10} {:>9} {:>10} {:>9} {:>10} {:>8} {:>7}",
        "elev",
        "technique",
        "p99 texel",
        "GPU ms",
        "GPU x",
        "wall ms",
        "wall x",
        "CPU ms",
        "CPU x",
        "FS calls",
        "CPU ns/FS",
        "steps"
    );
    for el in elevations {
        let mut base: Option<(f64, f64, f64)> = None;
        for (label, t, sets) in CONFIGS {
            let mut overrides = vec![
                format!("technique=\"{t}\""),
                format!("image.size=[{size},{size}]"),
                format!("camera.elevation_deg={el}"),
            ];
            overrides.extend(
                sets.iter()
                    .map(|kv| format!("materials.bricks.params.{t}.{kv}")),
            );
            let scene = SceneDesc::load(&scene_path, &overrides, &asperity::technique::Catalog)?;
            let acc = measure(
                &renderer,
                &scene,
                &AccuracyOptions {
                    truth: TruthOptions {
                        cache_dir: Some(asperity::io::default_cache_dir()),
                        ..Default::default()
                    },
                    timed_frames: frames,
                },
            )?;
            let r = &acc.report;
            let gpu = r.gpu_ms_median.unwrap_or(f64::NAN);
            let wall = r.wall_ms_median.unwrap_or(f64::NAN);
            let cpu = r.cpu_ms_median.unwrap_or(f64::NAN);
            let (g0, w0, c0) = *base.get_or_insert((gpu, wall, cpu));
            // Fragment shader invocations of the frame (pipeline
            // statistics) and the mean loop count per drawn pixel (the
            // analysis target's o_base.w).
            let fs = acc
                .render
                .statistics
                .iter()
                .find(|(name, _)| *name == "fragment_shader_invocations")
                .map_or(0, |(_, v)| *v);
            let mean_steps = acc.render.mean_steps().unwrap_or(f64::NAN);
            println!(
                "{el:>5}  {label:<28} {:>10} {gpu:>10.3} {:>9.2} {wall:>10.3} {:>9.2} {cpu:>10.3} {:>9.2} {fs:>10} {:>8.1} {mean_steps:>7.2}",
                r.uv_error_texels
                    .p99
                    .map_or("n/a".into(), |v| format!("{v:.4}")),
                gpu / g0,
                wall / w0,
                cpu / c0,
                cpu * 1e6 / fs.max(1) as f64,
            );
        }
    }
    Ok(())
}
