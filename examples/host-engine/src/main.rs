//! host-engine: a small Vulkan "engine" that embeds asperity as a library.
//!
//! It creates its own instance, device, allocator, B8G8R8A8_SRGB colour and
//! D32_SFLOAT depth targets, command buffers and fences, draws its own lit
//! cube, and lets asperity record a scene's draws (a pom floor with pixel
//! depth offset and a tessellation-displaced ball) into the same pass, with
//! the engine's camera, two frames in flight. Then it reads back its own
//! image. The pass is the engine's dynamic rendering, or with
//! `--render-pass` a `VkRenderPass` (on a device created without
//! `dynamicRendering`) whose subpass asperity records into.
//!
//! Run: `cargo run --release --manifest-path examples/host-engine/Cargo.toml -- [SCENE] [OUT.png] [--frames N] [--render-pass] [--animate N] [--host-mesh] [--shadows] [--deferred]`
//! (defaults: the package's scene.toml, host-engine.png, 8 frames, dynamic
//! rendering). Exits non-zero on any error or validation message.
//!
//! `--shadows`: the engine renders its own shadow map of the scene's
//! directional light each frame (its cube and, through
//! `HostScene::record_depth`, asperity's relief: src/shadows.rs); its cube
//! and asperity's relief (a shading hook sampling the map at the landed
//! point) receive it; dynamic rendering only. The summary counts the
//! pixels the map darkens on the cube and on the relief, the relief's
//! split into its own shadow and the cube's; a count of 0 exits non-zero.
//!
//! `--animate N`: N frames in which asperity's objects move and turn and the
//! lights circle, given per frame to one prepared scene (src/animate.rs);
//! the last frame is compared with the scene prepared afresh at that state
//! (FLIP mean at most 1e-3, else a non-zero exit).
//!
//! `--host-mesh`: a pom material on the engine's own cube vertex and index
//! buffers with the engine's own height image (src/host_mesh.rs; SCENE is
//! not read).
//!
//! `--deferred`: asperity writes the scene into the engine's G-buffer
//! through a shading hook, the engine lights it in its own full-screen pass
//! with asperity's BRDF, and the result is compared with the forward path
//! (FLIP mean at most 0.01, else a non-zero exit; src/deferred.rs).

mod animate;
// tests/host_shading.rs also reads the G-buffer's position attachment back.
#[allow(dead_code)]
mod deferred;
mod host_mesh;
mod shadows;
// tests/host.rs uses the rest of the engine (frame counters for `Retired`).
#[allow(dead_code)]
mod engine;

use asperity::prelude::*;
use engine::{Engine, EngineDesc, Error, VALIDATION_ERRORS, VALIDATION_WARNINGS};

fn run() -> Result<(), Error> {
    let mut scene_path = concat!(env!("CARGO_MANIFEST_DIR"), "/scene.toml").to_string();
    let mut out = "host-engine.png".to_string();
    let mut frames = 8u32;
    let mut render_pass = false;
    let mut animated = None;
    let mut host_mesh = false;
    let mut shadowed = false;
    let mut deferred_mode = false;
    let mut positional = 0;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        if a == "--animate" {
            animated = Some(
                args.next()
                    .and_then(|n| n.parse().ok())
                    .filter(|n| (1..=1000).contains(n))
                    .ok_or("--animate: expected a frame count 1..=1000")?,
            );
        } else if a == "--frames" {
            frames = args
                .next()
                .and_then(|n| n.parse().ok())
                .filter(|n| (1..=1000).contains(n))
                .ok_or("--frames: expected a count 1..=1000")?;
        } else if a == "--shadows" {
            shadowed = true;
        } else if a == "--render-pass" {
            render_pass = true;
        } else if a == "--host-mesh" {
            host_mesh = true;
        } else if a == "--deferred" {
            deferred_mode = true;
        } else {
            match positional {
                0 => scene_path = a,
                1 => out = a,
                _ => return Err(format!("unexpected argument '{a}'").into()),
            }
            positional += 1;
        }
    }
    if host_mesh {
        // Its own scene, built in code around the engine's cube (src/host_mesh.rs).
        return host_mesh::main(frames, &out);
    }
    // --shadows moves the sun low over the ball (src/shadows.rs).
    let overrides: Vec<String> = if shadowed {
        vec![shadows::SUN.to_string()]
    } else {
        Vec::new()
    };
    let scene = SceneDesc::load(scene_path.as_ref(), &overrides, &Catalog)?;
    let [width, height] = scene.desc.image.size;
    let mut engine = Engine::new(EngineDesc {
        width,
        height,
        render_pass,
        ..EngineDesc::default()
    })?;
    if deferred_mode {
        return deferred::run(engine, &scene, &out, validation_messages);
    }
    if shadowed {
        if render_pass || animated.is_some() {
            return Err("--shadows: not with --render-pass or --animate".into());
        }
        return run_shadowed(engine, &scene, frames, &out);
    }
    if let Some(n) = animated {
        let target = engine.host_target();
        return run_animated(engine, &scene, &target, n, &out);
    }
    let rgba = {
        let renderer = Renderer::new(engine.asperity_context()?, ShaderCompiler::from_env()?);
        engine.build_cube(renderer.shaders())?;
        let (prepared, _report) = renderer.prepare_for_host(&scene, &engine.host_target())?;
        let camera = asperity::scene::camera(&scene.desc);
        let view = camera.view_matrix().as_mat4();
        let projection = camera.projection().as_mat4();
        for f in 0..frames {
            // The camera swings towards the scene's own view, which the
            // last frame shows.
            let turn = Mat4::from_axis_angle(Vec3::Y, (frames - 1 - f) as f32 * 4f32.to_radians());
            engine.frame(&prepared, view * turn, projection)?;
        }
        let rgba = engine.read_back()?;
        // The engine's frames are done (read_back waited): asperity's
        // resources may go, before the engine's device.
        drop(prepared);
        rgba
    };
    let image = asperity::image::RgbaImage::from_raw(width, height, rgba).ok_or("readback size")?;
    asperity::io::write_png_atomic(out.as_ref(), &image)?;
    drop(engine);
    let errors = validation_messages();
    let pass = if render_pass {
        "a VkRenderPass subpass"
    } else {
        "dynamic rendering"
    };
    println!(
        "host-engine: {frames} frames, 2 in flight, {width}x{height}, {pass}; wrote {out}; validation messages {errors}"
    );
    if errors > 0 {
        return Err(format!("{errors} validation messages").into());
    }
    Ok(())
}

/// Largest FLIP mean between the animation's last frame and the scene
/// prepared afresh at that state.
const ANIMATE_FLIP_LIMIT: f64 = 1e-3;

/// `--animate N`: the animation, its last frame written to `out`, and the
/// comparison with the scene prepared at the last frame's state.
fn run_animated(
    mut engine: Engine,
    scene: &asperity::scene::desc::LoadedScene,
    target: &HostTarget,
    frames: u32,
    out: &str,
) -> Result<(), Error> {
    let [width, height] = scene.desc.image.size;
    let result = {
        let renderer = Renderer::new(engine.asperity_context()?, ShaderCompiler::from_env()?);
        engine.build_cube(renderer.shaders())?;
        animate::animate(&mut engine, &renderer, scene, target, frames)?
    };
    drop(engine);
    let image = |rgba: Vec<u8>| {
        asperity::image::RgbaImage::from_raw(width, height, rgba).ok_or("readback size")
    };
    let (last, fresh) = (image(result.last)?, image(result.fresh)?);
    asperity::io::write_png_atomic(out.as_ref(), &last)?;
    let flip = asperity::metrics::image::compare(&last, &fresh, None)?
        .metrics
        .flip
        .mean;
    let differing = last
        .pixels()
        .zip(fresh.pixels())
        .filter(|(a, b)| a != b)
        .count();
    let errors = validation_messages();
    println!(
        "host-engine: animate {frames} frames, 2 in flight, {width}x{height}, wrote {out}; last frame vs the scene prepared at its state: FLIP mean {flip:.6}, {differing} pixels differ; validation messages {errors}"
    );
    if errors > 0 {
        return Err(format!("{errors} validation messages").into());
    }
    if flip > ANIMATE_FLIP_LIMIT {
        return Err(format!(
            "--animate: the last frame differs from the scene prepared at its state (FLIP mean {flip} > {ANIMATE_FLIP_LIMIT})"
        )
        .into());
    }
    Ok(())
}

/// `--shadows`: `frames` frames with the engine's shadow map, the last one
/// written to `out`.
fn run_shadowed(
    mut engine: Engine,
    scene: &asperity::scene::desc::LoadedScene,
    frames: u32,
    out: &str,
) -> Result<(), Error> {
    let [width, height] = scene.desc.image.size;
    let (rgba, received) = shadows::run_shadows(&mut engine, scene, frames)?;
    drop(engine);
    let image = asperity::image::RgbaImage::from_raw(width, height, rgba).ok_or("readback size")?;
    asperity::io::write_png_atomic(out.as_ref(), &image)?;
    let errors = validation_messages();
    let side = shadows::SHADOW_MAP;
    println!(
        "host-engine: shadows, {frames} frames, 2 in flight, {width}x{height}; the engine's {side}x{side} D32_SFLOAT shadow map of the directional light holds its cube and asperity's relief (record_depth: pom with depth offset, tess-displacement); the cube receives it on {} pixels (against the cube unshadowed), asperity's relief on {} (a shading hook sampling it at the landed point, against the map's verdict forced to 1): the relief's own shadow on {} (a map without the cube), the cube's shadow on {} more; wrote {out}; validation messages {errors}",
        received.cube, received.relief, received.relief_by_relief, received.relief_by_cube
    );
    if errors > 0 {
        return Err(format!("{errors} validation messages").into());
    }
    if received.cube == 0 {
        return Err("--shadows: the cube received no shadow".into());
    }
    if received.relief_by_relief == 0 {
        return Err("--shadows: asperity's relief received no shadow of its own".into());
    }
    if received.relief_by_cube == 0 {
        return Err("--shadows: asperity's relief received no shadow of the cube".into());
    }
    Ok(())
}

/// The validation layer's errors and warnings so far (the driver's SPIR-V
/// warnings among them).
fn validation_messages() -> u32 {
    VALIDATION_ERRORS.load(std::sync::atomic::Ordering::SeqCst)
        + VALIDATION_WARNINGS.load(std::sync::atomic::Ordering::SeqCst)
}

fn main() {
    if let Err(e) = run() {
        eprintln!("host-engine: {}", engine::describe(e.as_ref()));
        std::process::exit(1);
    }
}
