//! The host's shading hook (src/render/host_shading.rs,
//! glsl/common/hook.glsl): asperity's BRDF as a hook draws what the
//! built-in shading draws; a hook that writes the landed uv shows the
//! forward path's landed uv; a hook reading the host's own set (set 3)
//! through `record_shaded`; a broken hook refused in one line naming the
//! host's file and line; a technique without the hook refused by name;
//! each hook its own SPIR-V, disk-cache entry and pipeline; the example's
//! deferred G-buffer (examples/host-engine/src/deferred.rs) against the
//! truth with the forward path's accuracy figures (distance and normal
//! error), its lit image against the forward one, and the G-buffer and a
//! depth prepass through a `VkRenderPass` against dynamic rendering. Each
//! test shares one engine and one renderer (its SPIR-V and pipelines)
//! across its frames.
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

use asperity::glam::DVec3;
use asperity::lighting::{encode_srgb, quantize_unorm8};
use asperity::metrics::geometry::{Percentiles, normal_error_deg};
use asperity::prelude::*;
use asperity::shader::HookSource;
use asperity::shader::hook::HOOK_DEFINE;
use engine::{DEPTH_FORMAT, Engine, EngineDesc, VALIDATION_ERRORS};
use support::{context, scratch, shaders, shipped_as};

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
/// engine's target), read back as RGBA8; the prepared scene dropped after.
fn host_frame(
    engine: &mut Engine,
    renderer: &Renderer,
    scene: &LoadedScene,
    prepare: impl Fn(&Renderer, &HostTarget) -> HostScene,
) -> image::RgbaImage {
    let prepared = prepare(renderer, &engine.host_target());
    let image = frame_of(engine, &prepared, scene);
    engine.wait_idle().unwrap();
    image
}

fn assert_no_validation_messages() {
    assert_eq!(
        VALIDATION_ERRORS.load(Ordering::SeqCst),
        0,
        "validation messages"
    );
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

/// Bytes of `a` and `b` that differ.
fn differing(a: &[u8], b: &[u8]) -> usize {
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).filter(|(x, y)| x != y).count()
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

/// asperity's BRDF as a hook against the built-in shading (pom with depth
/// offset, tess-displacement, normal: byte for byte); a hook reading the
/// host's own set (set 3) through `record_shaded`, and `record` refusing a
/// scene whose hook wants one; a broken hook, and a technique that takes
/// none, refused in one line. One engine and one renderer at 48 x 48.
#[test]
fn hooks_shade_as_the_built_in_path_read_the_hosts_set_and_refuse_in_one_line() {
    let pom = pom_bricks(48);
    let mut engine = engine_for(&pom);
    let tint = TintSet::new(&engine, [1.0, 0.0, 0.0, 1.0]);
    {
        let renderer = Renderer::new(engine.asperity_context().unwrap(), shaders());
        let mut plain_pom = None;
        for (name, scene) in [
            ("pom", pom_bricks(48)),
            (
                "tess-displacement",
                shipped_as("bricks-plane", "tess-displacement", 48, &[]),
            ),
            ("normal", shipped_as("bricks-plane", "normal", 48, &[])),
        ] {
            let built_in = host_frame(&mut engine, &renderer, &scene, |r, t| {
                r.prepare_for_host(&scene, t).unwrap().0
            });
            let hooked = host_frame(&mut engine, &renderer, &scene, |r, t| {
                r.prepare_for_host_shaded(&scene, t, &HostShading::new(HostHook::brdf()))
                    .unwrap()
                    .0
            });
            assert_eq!(
                differing(built_in.as_raw(), hooked.as_raw()),
                0,
                "{name}: bytes that differ from the built-in shading"
            );
            plain_pom.get_or_insert(built_in);
        }
        let plain = plain_pom.unwrap();
        let tinted = tinted_frame(&mut engine, &renderer, &tint, &pom);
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
        refusals(&renderer, &pom);
    }
    tint.destroy(&engine);
    drop(engine);
    assert_no_validation_messages();
}

/// `scene` through [`TINT_HOOK`] with the host's set bound; first `record`
/// without it, refused in one line before the command buffer is touched.
fn tinted_frame(
    engine: &mut Engine,
    renderer: &Renderer,
    tint: &TintSet,
    scene: &LoadedScene,
) -> image::RgbaImage {
    let shading =
        HostShading::new(HostHook::new("engine/tint.glsl", TINT_HOOK)).set_layout(tint.layout);
    let (prepared, _) = renderer
        .prepare_for_host_shaded(scene, &engine.host_target(), &shading)
        .unwrap();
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
    // SAFETY: refused before any use of the command buffer (a null one).
    let refused = unsafe { prepared.record(vk::CommandBuffer::null(), &inputs) }
        .unwrap_err()
        .to_string();
    assert!(
        refused.contains("record_shaded") && !refused.contains('\n'),
        "{refused}"
    );
    engine.host_set = Some(tint.set);
    let image = frame_of(engine, &prepared, scene);
    engine.wait_idle().unwrap();
    engine.host_set = None;
    image
}

/// A broken hook refused naming the host's file and line; vertex-lit,
/// which takes no hook, refused by name; each in one line.
fn refusals(renderer: &Renderer, pom: &LoadedScene) {
    let target = HostTarget::new(vk::Format::B8G8R8A8_SRGB, DEPTH_FORMAT);
    let broken = "layout(location = 0) out vec4 o;\n\nvoid asp_host_shade(AspSurface s) {\n    o = vec4(s.no_such_field, 1.0);\n}\n";
    let shading = HostShading::new(HostHook::new("engine/broken_hook.glsl", broken));
    let e = renderer
        .prepare_for_host_shaded(pom, &target, &shading)
        .err()
        .expect("refused")
        .to_string();
    eprintln!("{e}");
    assert!(!e.contains('\n'), "one line: {e}");
    assert!(
        e.starts_with("host shading hook engine/broken_hook.glsl:4:"),
        "names the host's file and line 4: {e}"
    );
    let vertex_lit = shipped_as("bricks-plane", "vertex-lit", 48, &[]);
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

/// The G-buffer's texels of pixel `i` in attachment `k` (`bytes` each).
fn texel(frame: &deferred::DeferredFrame, k: usize, i: usize, bytes: usize) -> &[u8] {
    &frame.gbuffer[k][bytes * i..bytes * (i + 1)]
}

/// p50, p95, p99 and max, 6 decimals.
fn show(p: &Percentiles) -> String {
    let v = |x: Option<f64>| x.map_or("n/a".into(), |v| format!("{v:.6}"));
    format!(
        "p50 {} p95 {} p99 {} max {} ({} px)",
        v(p.p50),
        v(p.p95),
        v(p.p99),
        v(p.max),
        p.count
    )
}

/// Float `c` of an RGBA32F texel.
fn f32_at(texel: &[u8], c: usize) -> f64 {
    f64::from(f32::from_le_bytes(
        texel[4 * c..4 * c + 4].try_into().unwrap(),
    ))
}

/// pom with depth offset on bricks-plane, 64 x 64, one engine and one
/// renderer: the forward path's accuracy against the exact truth (the
/// relief's exact normals: `exact_normals`) and, through the engine,
///
/// - a hook writing the landed uv shows the forward path's landed uv;
/// - the deferred G-buffer's landed position and normal meet the truth
///   with the forward path's distance and normal error figures (within
///   1e-4; the octahedral normal decoded within 0.005 degrees), and the
///   engine's lighting pass on it matches the forward frame (FLIP mean
///   <= 0.01);
/// - the same G-buffer through a `VkRenderPass` (`HostTarget::render_pass`)
///   is byte for byte the dynamic-rendering one, and so is a depth prepass
///   into a render-pass depth target (`HostDepthTarget::render_pass`).
#[cfg(feature = "reference")]
#[test]
fn the_deferred_gbuffer_meets_the_truth_as_the_forward_path_does_in_either_pass_kind() {
    let scene = pom_bricks(64);
    let cache = scratch("hook-gbuffer-truth");
    let mut options = support::truth_options(&cache);
    options.truth.exact_normals = true;
    let camera = asperity::scene::camera(&scene.desc);
    let matrices = (
        camera.view_matrix().as_mat4(),
        camera.projection().as_mat4(),
    );
    let formats = deferred::GBUFFER_FORMATS_WITH_CHECKS;
    let mut engine = engine_for(&scene);
    let (accuracy, hooked_uv, forward, gbuffer, passes) = {
        let renderer = Renderer::new(engine.asperity_context().unwrap(), shaders());
        let accuracy = asperity::accuracy::measure(&renderer, &scene, &options).unwrap();
        let hooked_uv = host_frame(&mut engine, &renderer, &scene, |r, t| {
            let hook = HostHook::new("engine/landed_uv.glsl", LANDED_UV_HOOK);
            r.prepare_for_host_shaded(&scene, t, &HostShading::new(hook))
                .unwrap()
                .0
        });
        let (mut fwd, _) = renderer
            .prepare_for_host(&scene, &engine.host_target())
            .unwrap();
        let forward = frame_of(&mut engine, &fwd, &scene);
        let gbuffer_frame = |pass: Option<&deferred::GBufferRenderPass>| {
            let mut target = deferred::gbuffer_target(&formats);
            if let Some(p) = pass {
                target = target.render_pass(p.render_pass, 0);
            }
            let shading = HostShading::new(deferred::gbuffer_hook(&formats));
            let (gb, _) = renderer
                .prepare_for_host_shaded(&scene, &target, &shading)
                .unwrap();
            deferred::frame(
                &engine,
                renderer.shaders(),
                &gb,
                matrices,
                &scene.desc.lights,
                &formats,
                pass,
            )
            .unwrap()
        };
        let gbuffer = gbuffer_frame(None);
        let gbuffer_pass = deferred::GBufferRenderPass::new(&engine, &formats).unwrap();
        let through_pass = gbuffer_frame(Some(&gbuffer_pass));
        let depth_pass = deferred::GBufferRenderPass::new(&engine, &[]).unwrap();
        let mut depth_map = |pass: Option<&deferred::GBufferRenderPass>, frame: u64| {
            let mut target = HostDepthTarget::new(DEPTH_FORMAT);
            if let Some(p) = pass {
                target = target.render_pass(p.render_pass, 0);
            }
            renderer.prepare_depth(&mut fwd, &target).unwrap();
            deferred::depth_map(&engine, &fwd, (matrices, frame), pass).unwrap()
        };
        // Frames after the engine's (each record takes its frame's slot).
        let next = engine.frames_submitted();
        let depth = (
            depth_map(None, next),
            depth_map(Some(&depth_pass), next + 1),
        );
        drop(fwd);
        (accuracy, hooked_uv, forward, gbuffer, (through_pass, depth))
    };
    drop(engine);
    assert_no_validation_messages();
    let report = &accuracy.report;
    let truth = &accuracy.truth;
    landed_uv_check(&hooked_uv, accuracy.render.landed.as_ref().unwrap());

    // The G-buffer's landed point (position, view space) and normal (the
    // hook's unencoded, and the engine's octahedral one decoded) against
    // the truth, as the accuracy report measures the forward path: the
    // distance error and the angle to the truth's normal.
    let mut distance = Vec::new();
    let (mut exact_normals, mut octahedral) = (Vec::new(), Vec::new());
    for (i, truth_px) in truth.pixels.iter().enumerate() {
        let position = texel(&gbuffer, 3, i, 16);
        let covered = f32_at(position, 3) == 1.0;
        let n = texel(&gbuffer, 4, i, 16);
        exact_normals
            .push(covered.then(|| (0, DVec3::new(f32_at(n, 0), f32_at(n, 1), f32_at(n, 2)))));
        octahedral.push(covered.then(|| (0, DVec3::from(oct_decode(texel(&gbuffer, 1, i, 4))))));
        if let (Some(t), true) = (truth_px, covered) {
            let d = (0..3)
                .map(|c| f32_at(position, c).powi(2))
                .sum::<f64>()
                .sqrt();
            distance.push((d - t.sample.distance).abs());
        }
    }
    let truth_normals: Vec<_> = truth
        .pixels
        .iter()
        .map(|p| p.map(|p| (p.sample.object, p.normal)))
        .collect();
    let world_from_view = camera.view_matrix().inverse();
    let normal = normal_error_deg(world_from_view, &truth_normals, &exact_normals);
    let decoded = normal_error_deg(world_from_view, &truth_normals, &octahedral);
    let distance = Percentiles::of(distance);
    eprintln!(
        "pom bricks-plane 64x64 against the exact truth (exact normals):\n  forward: distance error {}, normal error deg {}\n  G-buffer: distance error {}, normal error deg {} (float attachment), {} (octahedral R16G16_SNORM decoded)",
        show(&report.distance_error),
        show(&report.normal_error_deg),
        show(&distance),
        show(&normal),
        show(&decoded)
    );
    assert!(
        report.normal_error_deg.count > 1500,
        "{:?}",
        report.normal_error_deg
    );
    // The octahedral encoding's 16-bit steps: a few thousandths of a
    // degree (0.0017 at the median, where the normals agree exactly).
    for (what, g, f, within) in [
        ("distance", distance, report.distance_error, 1e-4),
        ("normal", normal, report.normal_error_deg, 1e-4),
        ("octahedral normal", decoded, report.normal_error_deg, 0.005),
    ] {
        assert_eq!(g.count, f.count, "{what}: the same pixels");
        for (p, a, b) in [
            ("p50", g.p50, f.p50),
            ("p95", g.p95, f.p95),
            ("p99", g.p99, f.p99),
            ("max", g.max, f.max),
        ] {
            let (a, b) = (a.unwrap(), b.unwrap());
            assert!(
                (a - b).abs() <= within,
                "{what} error {p}: G-buffer {a}, forward {b} (within {within})"
            );
        }
    }

    // The engine's lighting pass on the G-buffer against the forward frame.
    let [w, h] = scene.desc.image.size;
    let lit = image::RgbaImage::from_raw(w, h, gbuffer.lit.clone()).unwrap();
    let flip = asperity::metrics::image::compare(&lit, &forward, None)
        .unwrap()
        .metrics
        .flip
        .mean;
    eprintln!("deferred vs forward FLIP mean {flip:.6}");
    assert!(flip <= deferred::FLIP_LIMIT, "FLIP mean {flip}");

    // A render pass writes what dynamic rendering writes.
    let (through_pass, (depth_dynamic, depth_pass)) = passes;
    for (k, (a, b)) in gbuffer
        .gbuffer
        .iter()
        .zip(&through_pass.gbuffer)
        .enumerate()
    {
        assert_eq!(
            differing(a, b),
            0,
            "G-buffer attachment {k}: bytes that differ"
        );
    }
    assert_eq!(differing(&gbuffer.lit, &through_pass.lit), 0, "lit image");
    let covered = |map: &[f32]| map.iter().filter(|d| **d < 1.0).count();
    eprintln!(
        "depth prepass: {} of {} texels covered (dynamic rendering), {} (render pass)",
        covered(&depth_dynamic),
        depth_dynamic.len(),
        covered(&depth_pass)
    );
    assert!(
        covered(&depth_dynamic) > 1500,
        "{}",
        covered(&depth_dynamic)
    );
    assert_eq!(
        depth_dynamic
            .iter()
            .zip(&depth_pass)
            .filter(|(a, b)| a.to_bits() != b.to_bits())
            .count(),
        0,
        "depth texels that differ"
    );
    let _ = std::fs::remove_dir_all(cache);
}

/// The landed-uv hook's frame (fract(uv) in red and green, 8-bit sRGB;
/// blue: a side wall) against the forward path's landed target.
fn landed_uv_check(hooked: &image::RgbaImage, forward: &[[f32; 4]]) {
    let (mut covered, mut uv_ok, mut wall_ok, mut walls) = (0, 0, 0, 0);
    for (px, landed) in hooked.pixels().zip(forward) {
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
