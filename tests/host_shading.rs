//! The host's shading hook (src/render/host_shading.rs,
//! glsl/common/hook.glsl): asperity's BRDF as a hook draws what the
//! built-in shading draws; a hook that writes the landed uv shows the
//! forward path's landed uv; a hook reading the host's own set (set 3)
//! through `record_shaded`; a broken hook refused in one line naming the
//! host's file and line; a technique without the hook refused by name;
//! each hook its own SPIR-V, disk-cache entry and pipeline; the example's
//! deferred G-buffer (examples/host-engine/src/deferred.rs) against the
//! truth as the forward path is, and its lit image against the forward one.
//!
//! Host frames go through the host-engine example's engine
//! (examples/host-engine/src/engine.rs), validation on: any message fails.

#[path = "../examples/host-engine/src/deferred.rs"]
#[allow(dead_code)]
mod deferred;
#[path = "../examples/host-engine/src/engine.rs"]
#[allow(dead_code)]
mod engine;
mod support;

use std::sync::atomic::Ordering;

use asperity::lighting::{encode_srgb, quantize_unorm8};
use asperity::prelude::*;
use asperity::shader::HookSource;
use asperity::shader::hook::HOOK_DEFINE;
use engine::{DEPTH_FORMAT, Engine, EngineDesc, VALIDATION_ERRORS};
use support::{context, render_analysis, scratch, shaders, shipped_as};

/// A hook that writes the landed uv (fractional part) into red and green
/// and whether the surface is a wall into blue.
const LANDED_UV_HOOK: &str = "\
layout(location = 0) out vec4 o_uv;

void asp_host_shade(AspSurface s) {
    o_uv = vec4(fract(s.landed_uv), s.hit == ASP_SURFACE_WALL ? 1.0 : 0.0, 1.0);
}
";

/// The example's engine at the scene's size, validation on.
fn engine_for(scene: &LoadedScene) -> Engine {
    let [width, height] = scene.desc.image.size;
    Engine::new(EngineDesc {
        width,
        height,
        ..EngineDesc::default()
    })
    .expect("the engine starts")
}

/// One frame of `scene` from its own camera through `prepare` (the
/// engine's target), read back as RGBA8.
fn host_frame(
    scene: &LoadedScene,
    prepare: impl Fn(&Renderer, &HostTarget) -> HostScene,
) -> image::RgbaImage {
    let mut engine = engine_for(scene);
    let image = {
        let renderer = Renderer::new(engine.asperity_context().unwrap(), shaders());
        let prepared = prepare(&renderer, &engine.host_target());
        frame_of(&mut engine, &prepared, scene)
    };
    drop(engine);
    assert_eq!(
        VALIDATION_ERRORS.load(Ordering::SeqCst),
        0,
        "validation messages"
    );
    image
}

fn frame_of(engine: &mut Engine, prepared: &HostScene, scene: &LoadedScene) -> image::RgbaImage {
    let camera = asperity::scene::camera(&scene.desc);
    engine
        .frame(
            prepared,
            camera.view_matrix().as_mat4(),
            camera.projection().as_mat4(),
        )
        .expect("a frame records");
    let [w, h] = scene.desc.image.size;
    image::RgbaImage::from_raw(w, h, engine.read_back().expect("read back")).expect("size")
}

fn pom_bricks(size: u32) -> LoadedScene {
    shipped_as(
        "bricks-plane",
        "pom",
        size,
        &["materials.bricks.params.pom.depth_offset=true"],
    )
}

#[test]
fn asperitys_brdf_as_a_hook_draws_what_the_built_in_shading_draws() {
    for (name, scene) in [
        ("pom", pom_bricks(48)),
        (
            "tess-displacement",
            shipped_as("bricks-plane", "tess-displacement", 48, &[]),
        ),
        ("normal", shipped_as("bricks-plane", "normal", 48, &[])),
    ] {
        let built_in = host_frame(&scene, |r, t| r.prepare_for_host(&scene, t).unwrap().0);
        let hooked = host_frame(&scene, |r, t| {
            r.prepare_for_host_shaded(&scene, t, &HostShading::new(HostHook::brdf()))
                .unwrap()
                .0
        });
        let differing = built_in
            .as_raw()
            .iter()
            .zip(hooked.as_raw())
            .filter(|(a, b)| a != b)
            .count();
        assert_eq!(
            differing, 0,
            "{name}: bytes that differ from the built-in shading"
        );
    }
}

#[test]
fn a_hook_writing_the_landed_uv_shows_the_forward_paths_landed_uv() {
    let scene = pom_bricks(64);
    let forward = {
        let ctx = context();
        let r = Renderer::new(ctx.clone(), shaders());
        let out = render_analysis(&r, &scene);
        support::assert_clean(&ctx);
        out.landed.expect("analysis targets")
    };
    let hooked = host_frame(&scene, |r, t| {
        let hook = HostHook::new("engine/landed_uv.glsl", LANDED_UV_HOOK);
        r.prepare_for_host_shaded(&scene, t, &HostShading::new(hook))
            .unwrap()
            .0
    });
    let (mut covered, mut uv_ok, mut wall_ok, mut walls) = (0, 0, 0, 0);
    for (px, landed) in hooked.pixels().zip(&forward) {
        if landed[3] == 0.0 {
            continue;
        }
        covered += 1;
        let want = [landed[0], landed[1]].map(|x| quantize_unorm8(encode_srgb(x.fract() as f64)));
        if (0..2).all(|c| (i32::from(px[c]) - i32::from(want[c])).abs() <= 2) {
            uv_ok += 1;
        }
        let wall = landed[3] == 7.0;
        walls += u32::from(wall);
        if (px[2] == 255) == wall {
            wall_ok += 1;
        }
    }
    assert!(covered > 1500, "covered pixels {covered}");
    eprintln!("{covered} covered pixels, {walls} on a side wall");
    // The host's f32 matrices against the offscreen path's f64 eye-relative
    // ones move a landing across a brick's edge on a few pixels.
    assert!(
        uv_ok * 100 >= covered * 99,
        "landed uv within 2 LSB on {uv_ok} of {covered} pixels"
    );
    assert!(
        wall_ok * 100 >= covered * 99,
        "wall flag right on {wall_ok} of {covered} pixels"
    );
}

/// A hook scaling asperity's BRDF by a colour from the host's own uniform
/// buffer at set 3, binding 0.
const TINT_HOOK: &str = "\
layout(set = ASP_HOST_SET, binding = 0) uniform HostTint { vec4 tint; } host;
layout(location = 0) out vec4 o_color;

void asp_host_shade(AspSurface s) {
    o_color = vec4(asp_default_color(s) * host.tint.rgb, 1.0);
}
";

/// The host's set for [`TINT_HOOK`]: its layout, pool, set and buffer.
struct TintSet {
    layout: vk::DescriptorSetLayout,
    pool: vk::DescriptorPool,
    set: vk::DescriptorSet,
    buffer: vk::Buffer,
    allocation: Option<gpu_allocator::vulkan::Allocation>,
}

impl TintSet {
    fn new(engine: &Engine, tint: [f32; 4]) -> TintSet {
        use gpu_allocator::MemoryLocation;
        use gpu_allocator::vulkan::{AllocationCreateDesc, AllocationScheme};
        let d = engine.external().device;
        // SAFETY: objects of the engine's device, destroyed in `destroy`
        // after the frames that used them completed.
        unsafe {
            let bindings = [vk::DescriptorSetLayoutBinding::default()
                .binding(0)
                .descriptor_type(vk::DescriptorType::UNIFORM_BUFFER)
                .descriptor_count(1)
                .stage_flags(vk::ShaderStageFlags::FRAGMENT)];
            let layout = d
                .create_descriptor_set_layout(
                    &vk::DescriptorSetLayoutCreateInfo::default().bindings(&bindings),
                    None,
                )
                .unwrap();
            let sizes = [vk::DescriptorPoolSize {
                ty: vk::DescriptorType::UNIFORM_BUFFER,
                descriptor_count: 1,
            }];
            let pool = d
                .create_descriptor_pool(
                    &vk::DescriptorPoolCreateInfo::default()
                        .max_sets(1)
                        .pool_sizes(&sizes),
                    None,
                )
                .unwrap();
            let layouts = [layout];
            let set = d
                .allocate_descriptor_sets(
                    &vk::DescriptorSetAllocateInfo::default()
                        .descriptor_pool(pool)
                        .set_layouts(&layouts),
                )
                .unwrap()[0];
            let buffer = d
                .create_buffer(
                    &vk::BufferCreateInfo::default()
                        .size(16)
                        .usage(vk::BufferUsageFlags::UNIFORM_BUFFER),
                    None,
                )
                .unwrap();
            let allocation = engine
                .allocator()
                .lock()
                .unwrap()
                .allocate(&AllocationCreateDesc {
                    name: "host tint",
                    requirements: d.get_buffer_memory_requirements(buffer),
                    location: MemoryLocation::CpuToGpu,
                    linear: true,
                    allocation_scheme: AllocationScheme::GpuAllocatorManaged,
                })
                .unwrap();
            d.bind_buffer_memory(buffer, allocation.memory(), allocation.offset())
                .unwrap();
            let bytes: Vec<u8> = tint.iter().flat_map(|f| f.to_le_bytes()).collect();
            let mapped = allocation.mapped_ptr().unwrap().as_ptr() as *mut u8;
            std::ptr::copy_nonoverlapping(bytes.as_ptr(), mapped, bytes.len());
            let info = [vk::DescriptorBufferInfo {
                buffer,
                offset: 0,
                range: 16,
            }];
            d.update_descriptor_sets(
                &[vk::WriteDescriptorSet::default()
                    .dst_set(set)
                    .dst_binding(0)
                    .descriptor_type(vk::DescriptorType::UNIFORM_BUFFER)
                    .buffer_info(&info)],
                &[],
            );
            TintSet {
                layout,
                pool,
                set,
                buffer,
                allocation: Some(allocation),
            }
        }
    }

    fn destroy(mut self, engine: &Engine) {
        engine.wait_idle().unwrap();
        let d = engine.external().device;
        if let Some(a) = self.allocation.take() {
            engine.allocator().lock().unwrap().free(a).unwrap();
        }
        // SAFETY: the device is idle; nothing uses these any more.
        unsafe {
            d.destroy_buffer(self.buffer, None);
            d.destroy_descriptor_pool(self.pool, None);
            d.destroy_descriptor_set_layout(self.layout, None);
        }
    }
}

#[test]
fn a_hook_reads_the_hosts_own_set_and_record_refuses_a_missing_one() {
    let scene = pom_bricks(48);
    let plain = host_frame(&scene, |r, t| r.prepare_for_host(&scene, t).unwrap().0);
    let mut engine = engine_for(&scene);
    let tint = TintSet::new(&engine, [1.0, 0.0, 0.0, 1.0]);
    let tinted = {
        let renderer = Renderer::new(engine.asperity_context().unwrap(), shaders());
        let shading =
            HostShading::new(HostHook::new("engine/tint.glsl", TINT_HOOK)).set_layout(tint.layout);
        let (prepared, _) = renderer
            .prepare_for_host_shaded(&scene, &engine.host_target(), &shading)
            .unwrap();
        // Without the host's set: refused in one line before the command
        // buffer is touched (a null one here).
        let inputs = FrameInputs {
            view: Mat4::IDENTITY,
            projection: Mat4::perspective_rh(1.0, 1.0, 0.1, 10.0),
            viewport: HostViewport {
                x: 0.0,
                y: 0.0,
                width: 48.0,
                height: 48.0,
            },
            frame: 0,
            pass: HostPass::Dynamic,
        };
        // SAFETY: refused before any use of the command buffer.
        let refused = unsafe { prepared.record(vk::CommandBuffer::null(), &inputs) }
            .unwrap_err()
            .to_string();
        assert!(
            refused.contains("record_shaded") && !refused.contains('\n'),
            "{refused}"
        );
        engine.host_set = Some(tint.set);
        let image = frame_of(&mut engine, &prepared, &scene);
        engine.wait_idle().unwrap();
        drop(prepared);
        image
    };
    tint.destroy(&engine);
    drop(engine);
    assert_eq!(
        VALIDATION_ERRORS.load(Ordering::SeqCst),
        0,
        "validation messages"
    );
    // Red kept (the same BRDF), green and blue zeroed by the host's tint,
    // on every pixel asperity drew (not the engine's clear colour).
    let bg = [0.02, 0.02, 0.025].map(|c| quantize_unorm8(encode_srgb(c)));
    let (mut red_same, mut lit) = (0, 0);
    for (a, b) in plain.pixels().zip(tinted.pixels()) {
        if a.0[..3] != bg {
            lit += 1;
            assert_eq!((b[1], b[2]), (0, 0), "green and blue tinted away");
            if a[0] == b[0] {
                red_same += 1;
            }
        }
    }
    assert!(lit > 500, "lit pixels {lit}");
    assert_eq!(red_same, lit, "red channel as asperity's own BRDF");
}

#[test]
fn a_broken_hook_or_a_technique_without_one_is_refused_in_one_line() {
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    let target = HostTarget::new(vk::Format::B8G8R8A8_SRGB, DEPTH_FORMAT);
    let broken = "layout(location = 0) out vec4 o;\n\nvoid asp_host_shade(AspSurface s) {\n    o = vec4(s.no_such_field, 1.0);\n}\n";
    let scene = pom_bricks(32);
    let shading = HostShading::new(HostHook::new("engine/broken_hook.glsl", broken));
    let e = renderer
        .prepare_for_host_shaded(&scene, &target, &shading)
        .err()
        .expect("refused")
        .to_string();
    eprintln!("{e}");
    assert!(!e.contains('\n'), "one line: {e}");
    assert!(
        e.starts_with("host shading hook engine/broken_hook.glsl:4:"),
        "names the host's file and line 4: {e}"
    );
    let vertex_lit = shipped_as("bricks-plane", "vertex-lit", 32, &[]);
    let shading = HostShading::new(HostHook::brdf());
    let e = renderer
        .prepare_for_host_shaded(&vertex_lit, &target, &shading)
        .err()
        .expect("refused")
        .to_string();
    assert!(!e.contains('\n'), "one line: {e}");
    assert!(
        e.contains("technique 'vertex-lit' takes no host shading hook"),
        "{e}"
    );
    support::assert_clean(&ctx);
}

#[test]
fn each_hook_is_its_own_spirv_disk_entry_and_pipeline() {
    let dir = scratch("hook-keys");
    let compiler = shaders().with_disk_cache(Some(dir.clone()));
    let a = compiler.register_hook(HookSource {
        file: "a.glsl".into(),
        text: LANDED_UV_HOOK.into(),
    });
    let b = compiler.register_hook(HookSource {
        file: "b.glsl".into(),
        text: LANDED_UV_HOOK.replace("fract(s.landed_uv)", "fract(s.base_uv)"),
    });
    assert_ne!(a, b);
    let stage = "pom/main.frag";
    let spirv = |v: &str| compiler.compile("t", stage, &[(HOOK_DEFINE, v)]).unwrap();
    let (sa, sb) = (spirv(&a), spirv(&b));
    assert_ne!(sa.spirv, sb.spirv, "two hooks, two modules");
    let entry = |v: &str| compiler.disk_entry(stage, &[(HOOK_DEFINE, v)]).unwrap();
    assert_ne!(entry(&a), entry(&b));
    assert!(entry(&a).is_file() && entry(&b).is_file(), "both written");
    let before = compiler.stats();
    assert_eq!(spirv(&a).spirv, sa.spirv);
    let after = compiler.stats();
    assert_eq!(
        after.compiles, before.compiles,
        "the same hook again compiles nothing"
    );
    assert_eq!(after.cache_hits, before.cache_hits + 1);

    // Pipelines: a new hook builds new ones; the first hook again reuses its own.
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    let target = HostTarget::new(vk::Format::B8G8R8A8_SRGB, DEPTH_FORMAT);
    let scene = pom_bricks(32);
    let prepare = |text: &str| {
        let hook = HostHook::new("engine/hook.glsl", text);
        let (s, report) = renderer
            .prepare_for_host_shaded(&scene, &target, &HostShading::new(hook))
            .unwrap();
        drop(s);
        report
    };
    let first = prepare(LANDED_UV_HOOK);
    let second = prepare(&LANDED_UV_HOOK.replace("1.0);", "0.5);"));
    let again = prepare(LANDED_UV_HOOK);
    assert!(!first.pipelines.is_empty() && !second.pipelines.is_empty());
    assert!(
        second.compiled.iter().any(|s| s.starts_with(stage)),
        "{:?}",
        second.compiled
    );
    assert!(again.pipelines.is_empty(), "{:?}", again.pipelines);
    assert!(again.compiled.is_empty(), "{:?}", again.compiled);
    support::assert_clean(&ctx);
    let _ = std::fs::remove_dir_all(dir);
}

/// Octahedral decoding of an R16G16_SNORM texel (deferred.rs's encoding).
fn oct_decode(texel: &[u8]) -> [f64; 3] {
    let c = |i: usize| {
        (f64::from(i16::from_le_bytes([texel[2 * i], texel[2 * i + 1]])) / 32767.0).max(-1.0)
    };
    let (x, y) = (c(0), c(1));
    let z = 1.0 - x.abs() - y.abs();
    let (x, y) = if z < 0.0 {
        ((1.0 - y.abs()) * x.signum(), (1.0 - x.abs()) * y.signum())
    } else {
        (x, y)
    };
    let l = (x * x + y * y + z * z).sqrt();
    [x / l, y / l, z / l]
}

#[cfg(feature = "reference")]
#[test]
fn the_deferred_gbuffer_meets_the_truth_as_the_forward_path_does_and_lights_alike() {
    let scene = pom_bricks(64);
    let cache = scratch("hook-gbuffer-truth");
    let truth = support::truth(&scene, &cache, false);
    let forward_landed = {
        let ctx = context();
        let r = Renderer::new(ctx.clone(), shaders());
        let out = render_analysis(&r, &scene);
        support::assert_clean(&ctx);
        out.landed.expect("analysis targets")
    };
    let camera = asperity::scene::camera(&scene.desc);
    let matrices = (
        camera.view_matrix().as_mat4(),
        camera.projection().as_mat4(),
    );
    let formats = deferred::GBUFFER_FORMATS_WITH_POSITION;
    let mut engine = engine_for(&scene);
    let (forward, gbuffer) = {
        let renderer = Renderer::new(engine.asperity_context().unwrap(), shaders());
        let (fwd, _) = renderer
            .prepare_for_host(&scene, &engine.host_target())
            .unwrap();
        let forward = frame_of(&mut engine, &fwd, &scene);
        drop(fwd);
        let shading = HostShading::new(deferred::gbuffer_hook(&formats));
        let (gb, _) = renderer
            .prepare_for_host_shaded(&scene, &deferred::gbuffer_target(&formats), &shading)
            .unwrap();
        let frame = deferred::frame(
            &engine,
            renderer.shaders(),
            &gb,
            matrices,
            &scene.desc.lights,
            &formats,
        )
        .unwrap();
        drop(gb);
        (forward, frame)
    };
    drop(engine);
    assert_eq!(
        VALIDATION_ERRORS.load(Ordering::SeqCst),
        0,
        "validation messages"
    );

    // Distance to the landed point (the forward path's analysis target,
    // the G-buffer's position) and the shading normal, against the truth.
    let world_from_view = camera.view_matrix().inverse();
    let (mut n, mut err_forward, mut err_gbuffer, mut normal_deg) = (0u32, 0.0, 0.0, 0.0);
    for (i, truth_px) in truth.pixels.iter().enumerate() {
        let position = &gbuffer.gbuffer[3][16 * i..16 * i + 16];
        let f = |k: usize| {
            f64::from(f32::from_le_bytes(
                position[4 * k..4 * k + 4].try_into().unwrap(),
            ))
        };
        let (Some(t), true, true) = (truth_px, f(3) == 1.0, forward_landed[i][3] != 0.0) else {
            continue;
        };
        n += 1;
        let d_gbuffer = (f(0) * f(0) + f(1) * f(1) + f(2) * f(2)).sqrt();
        err_forward += (f64::from(forward_landed[i][2]) - t.sample.distance).abs();
        err_gbuffer += (d_gbuffer - t.sample.distance).abs();
        let nv = oct_decode(&gbuffer.gbuffer[1][4 * i..4 * i + 4]);
        let nw = world_from_view.transform_vector3(asperity::glam::DVec3::from(nv));
        normal_deg += nw
            .normalize()
            .dot(t.normal.normalize())
            .clamp(-1.0, 1.0)
            .acos()
            .to_degrees();
    }
    assert!(n > 1500, "pixels covered by all three: {n}");
    let (err_forward, err_gbuffer, normal_deg) = (
        err_forward / f64::from(n),
        err_gbuffer / f64::from(n),
        normal_deg / f64::from(n),
    );
    eprintln!(
        "pom bricks-plane 64x64, {n} px: mean distance error vs truth forward {err_forward:.6}, G-buffer {err_gbuffer:.6}; G-buffer normal vs truth mean {normal_deg:.4} deg"
    );
    assert!(
        (err_forward - err_gbuffer).abs() <= 1e-4,
        "distance error: forward {err_forward}, G-buffer {err_gbuffer}"
    );

    // The engine's lighting pass on the G-buffer against the forward frame.
    let [w, h] = scene.desc.image.size;
    let lit = image::RgbaImage::from_raw(w, h, gbuffer.lit).unwrap();
    let flip = asperity::metrics::image::compare(&lit, &forward, None)
        .unwrap()
        .metrics
        .flip
        .mean;
    eprintln!("deferred vs forward FLIP mean {flip:.6}");
    assert!(flip <= deferred::FLIP_LIMIT, "FLIP mean {flip}");
    let _ = std::fs::remove_dir_all(cache);
}
