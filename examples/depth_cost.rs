//! The cost of a host's depth-only pass (`HostScene::record_depth`,
//! src/render/host_depth.rs) against its colour pass (`HostScene::record`),
//! on bricks-plane at 30 degrees with its light at 35 degrees of elevation:
//! per technique, the colour pass from the camera (SIZE x SIZE, RGBA8 sRGB
//! and D32), the depth pass from the same camera at the same size (a depth
//! prepass: the like-for-like figure) and the light's shadow map (MAP x MAP
//! D32, orthographic, `directional_shadow_camera`). Each is its own
//! submission; one warm-up, then the median over FRAMES of the GPU
//! timestamp interval and of the process's CPU time across the submit and
//! its fence (`CLOCK_PROCESS_CPUTIME_ID`: on lavapipe the pass's work,
//! whatever else the machine runs).
//!
//! Run (prints markdown, docs/results/depth-cost.md is one run):
//! `LP_NUM_THREADS=2 cargo run --release --example depth_cost -- 512 1024 10`
//! (arguments: SIZE, MAP, FRAMES; these are the defaults).

use asperity::glam::Vec3;
use asperity::gpu::{
    ClearValue, Context, ContextDesc, Format, Image, ImageDesc, ImageLayout, ImageUsage,
    RenderTarget, RenderingDesc, TimestampPool,
};
use asperity::prelude::*;
use std::path::Path;
use std::time::Duration;

#[path = "support/args.rs"]
mod args;
use args::Args;

/// (label, technique, overrides): pom and maxmip with their depth offset
/// on (as the colour pass would draw them beside host geometry), and
/// tess-displacement at its defaults.
const CONFIGS: [(&str, &str, &[&str]); 3] = [
    ("pom, depth offset", "pom", &["pom.depth_offset=true"]),
    (
        "maxmip, depth offset",
        "maxmip",
        &["maxmip.depth_offset=true"],
    ),
    ("tess-displacement", "tess-displacement", &[]),
];

fn cpu_time() -> Duration {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: a valid out pointer.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut ts) };
    assert_eq!(rc, 0, "clock_gettime");
    Duration::new(ts.tv_sec as u64, ts.tv_nsec as u32)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// One pass's targets and how it records.
struct Pass<'a> {
    color: Option<&'a Image>,
    depth: &'a Image,
    view: (Mat4, Mat4),
    depth_only: bool,
}

/// Records and submits `pass` once; (GPU ms, CPU ms).
fn run(
    ctx: &Context,
    scene: &HostScene,
    pass: &Pass,
    frame: u64,
    pool: &TimestampPool,
) -> anyhow::Result<(f64, f64)> {
    let side = pass.depth.width();
    let mut cmds = ctx.commands()?;
    cmds.reset_timestamps(pool);
    if let Some(c) = pass.color {
        cmds.transition(c, ImageLayout::Undefined, ImageLayout::ColorAttachment);
    }
    cmds.transition(
        pass.depth,
        ImageLayout::Undefined,
        ImageLayout::DepthAttachment,
    );
    cmds.write_timestamp(pool, 0, false);
    cmds.begin_rendering(&RenderingDesc {
        color: pass
            .color
            .map(|image| RenderTarget {
                image,
                clear: ClearValue::Color([0.0, 0.0, 0.0, 1.0]),
            })
            .into_iter()
            .collect(),
        depth: Some(RenderTarget {
            image: pass.depth,
            clear: ClearValue::Depth(1.0),
        }),
        width: side,
        height: side,
    });
    let inputs = FrameInputs {
        view: pass.view.0,
        projection: pass.view.1,
        viewport: HostViewport {
            x: 0.0,
            y: 0.0,
            width: side as f32,
            height: side as f32,
        },
        frame,
        pass: HostPass::Dynamic,
    };
    // SAFETY: our own command buffer, recording, inside dynamic rendering
    // with the attachments the scene was prepared for; every earlier
    // submission has completed (submit_and_wait).
    unsafe {
        if pass.depth_only {
            scene.record_depth(cmds.raw(), &inputs)?;
        } else {
            scene.record(cmds.raw(), &inputs)?;
        }
    }
    cmds.end_rendering();
    cmds.write_timestamp(pool, 1, true);
    let before = cpu_time();
    ctx.submit_and_wait(cmds)?;
    let cpu = (cpu_time() - before).as_secs_f64() * 1e3;
    Ok((pool.interval_ns(0, 1)? * 1e-6, cpu))
}

fn main() -> anyhow::Result<()> {
    let args = Args::from_env();
    let size: u32 = args.parse(0, "512")?;
    let map: u32 = args.parse(1, "1024")?;
    let frames: u32 = args.parse(2, "10")?;
    let ctx = Context::new(&ContextDesc {
        validation: false,
        adapter: std::env::var("ASPERITY_ADAPTER").ok(),
        ..Default::default()
    })?;
    let renderer = Renderer::new(ctx.clone(), ShaderCompiler::from_env()?);
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/scenes/bricks-plane.toml");
    let az = 0.3f32.atan2(0.5);
    let el = 35f32.to_radians();
    let light = Vec3::new(el.cos() * az.cos(), el.sin(), el.cos() * az.sin());
    println!(
        "bricks-plane at 30 degrees, light at 35 degrees; colour and depth prepass {size}x{size}, shadow map {map}x{map}; {frames} timed frames after 1 warm-up, medians; LP_NUM_THREADS={}; device: {}\n",
        std::env::var("LP_NUM_THREADS").unwrap_or_else(|_| "unset".into()),
        ctx.info().name
    );
    println!(
        "| technique | colour pass GPU ms (CPU ms) | depth prepass GPU ms (CPU ms) | x colour (GPU, CPU) | shadow map GPU ms (CPU ms) |"
    );
    println!("|---|---|---|---|---|");
    let image = |format, side, usage, name: &str| {
        Image::new(
            &ctx,
            &ImageDesc::new_2d(format, side, side)
                .usage(usage)
                .name(name),
        )
    };
    let color = image(
        Format::Rgba8Srgb,
        size,
        ImageUsage::COLOR_ATTACHMENT,
        "colour",
    )?;
    let depth = image(
        Format::D32Float,
        size,
        ImageUsage::DEPTH_ATTACHMENT,
        "depth",
    )?;
    let shadow = image(
        Format::D32Float,
        map,
        ImageUsage::DEPTH_ATTACHMENT,
        "shadow map",
    )?;
    let pool = TimestampPool::new(&ctx, 2)?;
    for (label, technique, extra) in CONFIGS {
        let mut overrides = vec![
            format!("technique=\"{technique}\""),
            format!("image.size=[{size},{size}]"),
            "camera.elevation_deg=30".to_string(),
            format!("lights.0.direction=[{},{},{}]", light.x, light.y, light.z),
        ];
        overrides.extend(extra.iter().map(|s| s.to_string()));
        let scene = SceneDesc::load(&path, &overrides, &Catalog)?;
        let target =
            HostTarget::new(vk::Format::R8G8B8A8_SRGB, vk::Format::D32_SFLOAT).frames_in_flight(1);
        let (mut prepared, _) = renderer.prepare_for_host(&scene, &target)?;
        renderer.prepare_depth(&mut prepared, &HostDepthTarget::new(vk::Format::D32_SFLOAT))?;
        let camera = asperity::scene::camera(&scene.desc);
        let eye = (
            camera.view_matrix().as_mat4(),
            camera.projection().as_mat4(),
        );
        let passes = [
            Pass {
                color: Some(&color),
                depth: &depth,
                view: eye,
                depth_only: false,
            },
            Pass {
                color: None,
                depth: &depth,
                view: eye,
                depth_only: true,
            },
            Pass {
                color: None,
                depth: &shadow,
                view: directional_shadow_camera(light, Vec3::ZERO, 1.5),
                depth_only: true,
            },
        ];
        let mut times = vec![(Vec::new(), Vec::new()); passes.len()];
        let mut frame = 0;
        for f in 0..=frames {
            for (k, pass) in passes.iter().enumerate() {
                let (gpu, cpu) = run(&ctx, &prepared, pass, frame, &pool)?;
                frame += 1;
                if f > 0 {
                    times[k].0.push(gpu);
                    times[k].1.push(cpu);
                }
            }
        }
        let m: Vec<(f64, f64)> = times
            .into_iter()
            .map(|(g, c)| (median(g), median(c)))
            .collect();
        println!(
            "| {label} | {:.1} ({:.1}) | {:.1} ({:.1}) | {:.2}, {:.2} | {:.1} ({:.1}) |",
            m[0].0,
            m[0].1,
            m[1].0,
            m[1].1,
            m[1].0 / m[0].0,
            m[1].1 / m[0].1,
            m[2].0,
            m[2].1
        );
    }
    Ok(())
}
