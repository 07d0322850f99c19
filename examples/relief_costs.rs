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

const TECHNIQUES: [&str; 8] = [
    "normal",
    "parallax",
    "parallax-offset-limited",
    "steep-parallax",
    "pom",
    "relief",
    "maxmip",
    "cone-step",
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
        "{:>5}  {:<24} {:>10} {:>10} {:>9} {:>10} {:>9} {:>10} {:>9}",
        "elev", "technique", "p99 texel", "GPU ms", "GPU x", "wall ms", "wall x", "CPU ms", "CPU x"
    );
    for el in elevations {
        let mut base: Option<(f64, f64, f64)> = None;
        for t in TECHNIQUES {
            let overrides = vec![
                format!("technique=\"{t}\""),
                format!("image.size=[{size},{size}]"),
                format!("camera.elevation_deg={el}"),
            ];
            let scene = SceneDesc::load(&scene_path, &overrides, &asperity::technique::Catalog)?;
            let acc = measure(
                &renderer,
                &scene,
                &AccuracyOptions {
                    truth: TruthOptions {
                        cache_dir: None,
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
            println!(
                "{el:>5}  {t:<24} {:>10} {gpu:>10.3} {:>9.2} {wall:>10.3} {:>9.2} {cpu:>10.3} {:>9.2}",
                r.uv_error_texels
                    .p99
                    .map_or("n/a".into(), |v| format!("{v:.4}")),
                gpu / g0,
                wall / w0,
                cpu / c0
            );
        }
    }
    Ok(())
}
