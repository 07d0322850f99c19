//! tess-displacement's `error` mode against `texel` mode at one segment
//! per texel, on one scene view: per configuration the median timestamp
//! interval of the timed frames (after a warm-up, analysis off, validation
//! off), the clipping primitives (post-tessellation triangles), the p99
//! uv error in texels and in screen pixels against the ground truth
//! (shaded with the exact normals of P', cached under out/cache), and the
//! FLIP mean of its image against texel mode's.
//!
//! Run (the figures of docs/results/error-tess.md and
//! docs/results/quads-error.md):
//! `LP_NUM_THREADS=2 cargo run --release --example error_tess_cost -- assets/scenes/bricks-plane.toml 512 30 5 16,32,64 0.25,0.5,1`
//! (scene, image side, camera elevation in degrees or `-` for the
//! scene's, timed frames, `patch_texels` list, `max_error_px` list, and
//! optionally a `domain` list, default `triangles`: with `quads`, texel
//! mode in the quad domain is measured too; then optionally further
//! `KEY=VALUE` overrides for every error-mode row, `;`-separated).

use asperity::accuracy::{AccuracyOptions, measure};
use asperity::gpu::{Context, ContextDesc};
use asperity::io::default_cache_dir;
use asperity::metrics::image::compare;
use asperity::reference::truth::TruthOptions;
use asperity::render::renderer::{RenderOptions, Renderer};
use asperity::scene::desc::SceneDesc;
use asperity::shader::ShaderCompiler;
use asperity::technique::Catalog;

#[path = "support/args.rs"]
mod args;
use args::{Args, view_sets};

fn main() -> anyhow::Result<()> {
    let args = Args::from_env();
    let scene = args.text(0, "assets/scenes/bricks-plane.toml");
    let side: u32 = args.parse(1, "512")?;
    let elevation = args.text(2, "30");
    let frames: u32 = args.parse(3, "5")?;
    let pts = args.list(4, "16,32,64", ',');
    let errs = args.list(5, "0.5,1", ',');
    let domains = args.list(6, "triangles", ',');
    // Further `KEY=VALUE` overrides for every error-mode row, `;`-separated.
    let extra = args.list(7, "", ';');
    let ctx = Context::new(&ContextDesc {
        validation: false,
        adapter: None,
        ..Default::default()
    })?;
    let renderer = Renderer::new(ctx.clone(), ShaderCompiler::from_env()?);
    let mut base = view_sets(side, &elevation);
    base.push("technique=\"tess-displacement\"".to_string());
    let mut configs: Vec<(String, Vec<String>)> = vec![(
        "texel 1/texel".into(),
        vec![
            "tess-displacement.mode=\"texel\"".into(),
            "tess-displacement.texels_per_segment=1.0".into(),
        ],
    )];
    if domains.iter().any(|d| d == "quads") {
        configs.push((
            "texel 1/texel, quads".into(),
            vec![
                "tess-displacement.mode=\"texel\"".into(),
                "tess-displacement.texels_per_segment=1.0".into(),
                "tess-displacement.domain=\"quads\"".into(),
            ],
        ));
    }
    for d in &domains {
        for pt in &pts {
            for e in &errs {
                let mut sets = vec![
                    "tess-displacement.mode=\"error\"".into(),
                    format!("tess-displacement.max_error_px={e}"),
                    format!("tess-displacement.patch_texels={pt}"),
                    format!("tess-displacement.domain=\"{d}\""),
                ];
                sets.extend(extra.iter().cloned());
                configs.push((format!("error {e} px, patch_texels {pt}, {d}"), sets));
            }
        }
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
        "{scene} at {side}x{side}, elevation {elevation}, {frames} timed frames after a warm-up, LP_NUM_THREADS={}",
        std::env::var("LP_NUM_THREADS").unwrap_or_else(|_| "unset".into())
    );
    println!(
        "| configuration | gpu ms | primitives | primitives / texel's | uv p99 texels | px p99 | FLIP mean vs texel |"
    );
    println!("|---|---|---|---|---|---|---|");
    let mut texel: Option<(f64, image::RgbaImage)> = None;
    for (name, sets) in configs {
        let mut all = base.clone();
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
        let acc = measure(&renderer, &loaded, &options)?;
        let image = acc.render.color.clone();
        let (tp, timage) = texel.get_or_insert((prims, image.clone()));
        let flip = compare(timage, &image, None)?.metrics.flip.mean;
        let fmt = |v: Option<f64>| v.map_or("n/a".into(), |v| format!("{v:.3}"));
        println!(
            "| {name} | {gpu:.2} | {prims} | {:.3} | {} | {} | {flip:.4} |",
            prims / *tp,
            fmt(acc.report.uv_error_texels.p99),
            fmt(acc.report.uv_error_pixels.p99),
        );
    }
    Ok(())
}
