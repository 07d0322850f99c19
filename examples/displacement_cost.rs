//! Cost and accuracy of true displacement on one scene: every
//! tess-displacement `mode`, mesh-displacement at the primitive count of a
//! chosen mode, and `normal` as the baseline, all in one run on one device.
//!
//! Per configuration: median timestamp interval and median wall time of
//! the timed frames (after one warm-up frame, analysis targets off,
//! validation off), clipping primitives (post-tessellation triangles), and
//! the p99 uv error in texels against the ground truth (shaded with the
//! exact normal of P'; the truth is cached under out/cache). Ratios are to
//! `normal`.
//!
//! Run (the figures of docs/results/displacement-cost.md):
//! `LP_NUM_THREADS=2 cargo run --release --example displacement_cost -- assets/scenes/bricks-plane.toml 512 30 5`
//! (scene, image side, camera elevation in degrees, timed frames).

use asperity::accuracy::{AccuracyOptions, measure};
use asperity::gpu::{Context, ContextDesc};
use asperity::io::default_cache_dir;
use asperity::reference::truth::TruthOptions;
use asperity::render::renderer::{RenderOptions, Renderer};
use asperity::scene::desc::SceneDesc;
use asperity::shader::ShaderCompiler;
use asperity::technique::Catalog;

#[path = "support/args.rs"]
mod args;
use args::Args;

fn main() -> anyhow::Result<()> {
    let args = Args::from_env();
    let scene = args.text(0, "assets/scenes/bricks-plane.toml");
    let side: u32 = args.parse(1, "512")?;
    let elevation: f64 = args.parse(2, "30")?;
    let frames: u32 = args.parse(3, "5")?;
    let ctx = Context::new(&ContextDesc {
        validation: false,
        adapter: None,
        ..Default::default()
    })?;
    let renderer = Renderer::new(ctx.clone(), ShaderCompiler::from_env()?);
    let base = [
        format!("image.size=[{side},{side}]"),
        format!("camera.elevation_deg={elevation}"),
    ];
    let tess = |sets: &[&str]| {
        let mut v = vec!["technique=\"tess-displacement\"".to_string()];
        v.extend(sets.iter().map(|s| s.to_string()));
        v
    };
    let mut configs: Vec<(String, Vec<String>)> = vec![
        ("normal".into(), vec!["technique=\"normal\"".into()]),
        (
            "tess fixed 8".into(),
            tess(&[
                "tess-displacement.mode=\"fixed\"",
                "tess-displacement.level=8.0",
            ]),
        ),
        (
            "tess distance 16..1 (1.5..4)".into(),
            tess(&[
                "tess-displacement.mode=\"distance\"",
                "tess-displacement.level=16.0",
                "tess-displacement.near=1.5",
                "tess-displacement.far=4.0",
            ]),
        ),
        (
            "tess screen 4 px".into(),
            tess(&[
                "tess-displacement.mode=\"screen\"",
                "tess-displacement.edge_px=4.0",
            ]),
        ),
        (
            "tess texel 1/texel".into(),
            tess(&[
                "tess-displacement.mode=\"texel\"",
                "tess-displacement.texels_per_segment=1.0",
            ]),
        ),
    ];
    for level in args.list(4, "10,12,24", ',') {
        configs.push((
            format!("mesh level {level}"),
            vec![
                "technique=\"mesh-displacement\"".into(),
                format!("mesh-displacement.level={level}"),
            ],
        ));
    }
    let options = AccuracyOptions {
        truth: TruthOptions {
            exact_normals: true,
            cache_dir: Some(default_cache_dir()),
            ..Default::default()
        },
        timed_frames: 0,
    };
    println!(
        "{scene} at {side}x{side}, elevation {elevation} deg, {frames} timed frames after a warm-up, LP_NUM_THREADS={}",
        std::env::var("LP_NUM_THREADS").unwrap_or_else(|_| "unset".into())
    );
    println!(
        "{:<30} {:>10} {:>10} {:>11} {:>7} {:>7} {:>7} {:>9}",
        "configuration", "gpu ms", "wall ms", "primitives", "gpu x", "wall x", "prim x", "uv p99"
    );
    let mut baseline: Option<(f64, f64, f64)> = None;
    for (name, sets) in configs {
        let mut all: Vec<String> = base.to_vec();
        all.extend(sets);
        let loaded = SceneDesc::load(std::path::Path::new(&scene), &all, &Catalog)?;
        let out = renderer.render(
            &loaded,
            &RenderOptions {
                timed_frames: frames,
                ..Default::default()
            },
        )?;
        let prims = out
            .statistics
            .iter()
            .find(|(n, _)| *n == "clipping_primitives")
            .map_or(0, |(_, v)| *v) as f64;
        let gpu = out.timing.median_gpu_ms().unwrap_or(f64::NAN);
        let wall = out.timing.median_wall_ms().unwrap_or(f64::NAN);
        let acc = measure(&renderer, &loaded, &options)?;
        let (bg, bw, bp) = *baseline.get_or_insert((gpu, wall, prims));
        println!(
            "{name:<30} {gpu:>10.2} {wall:>10.2} {prims:>11} {:>7.2} {:>7.2} {:>7.0} {:>9}",
            gpu / bg,
            wall / bw,
            prims / bp,
            acc.report
                .uv_error_texels
                .p99
                .map_or("n/a".into(), |v| format!("{v:.3}"))
        );
    }
    Ok(())
}
