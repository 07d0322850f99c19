//! The engine room: device choice, tessellation, queries, readback, embedding
//! and teardown, all under the validation layer.

mod support;

use ash::vk;
use asperity::gpu::{
    Context, ExternalDevice, GraphicsPipeline, GraphicsPipelineDesc, PushConstantRange,
    RequiredFeatures, ShaderStage,
};
use asperity::selftest::{self, CLEAR};
use std::sync::atomic::{AtomicU32, Ordering};
use support::{assert_clean, context, scratch, shaders};

#[test]
fn info_reports_lavapipe_with_tessellation_and_limits() {
    let ctx = context();
    let info = ctx.info();
    assert!(info.features.missing().is_empty(), "{:?}", info.features);
    assert!(info.max_tessellation_generation_level >= 64);
    assert!(info.max_push_constants_size >= 128);
    assert!(info.timestamp_valid_bits > 0);
    assert!(info.timestamp_period_ns > 0.0);
    // CI runs on lavapipe; a machine with a real GPU would pick that instead.
    if std::env::var_os("CI").is_some() {
        assert!(info.is_lavapipe, "CI expects lavapipe, got {}", info.name);
    }
    assert_clean(&ctx);
}

#[test]
fn adapter_filter_that_matches_nothing_is_a_clear_error() {
    let err = Context::new(&asperity::gpu::ContextDesc {
        validation: false,
        adapter: Some("no-such-gpu-xyz".into()),
        ..Default::default()
    })
    .err()
    .expect("no device matches");
    let msg = err.to_string();
    assert!(msg.contains("no-such-gpu-xyz"), "{msg}");
}

fn pixel(img: &image::RgbaImage, x: u32, y: u32) -> [u8; 4] {
    img.get_pixel(x, y).0
}

#[test]
fn tessellated_triangle_renders_known_pixels_and_counts() {
    let ctx = context();
    let sc = shaders();
    let level = 4.0;
    let r = selftest::render_triangle(&ctx, &sc, 64, 64, level, false).unwrap();
    // Outside the triangle: the clear colour exactly.
    assert_eq!(pixel(&r.image, 1, 1), [0, 0, 0, 255]);
    assert_eq!(pixel(&r.image, 62, 1), [0, 0, 0, 255]);
    // Vulkan's y points down: the apex (blue vertex) is at clip y = -0.8 (top).
    let apex = pixel(&r.image, 32, 8);
    assert!(
        apex[2] > 200 && apex[0] < 40 && apex[1] < 40,
        "apex {apex:?}"
    );
    // The centroid interpolates all three weights equally: 1/3 each.
    let c = pixel(&r.image, 32, 38);
    for ch in 0..3 {
        assert!((c[ch] as i32 - 85).abs() <= 12, "centroid {c:?}");
    }
    let stats: std::collections::HashMap<_, _> = r.statistics.iter().copied().collect();
    assert_eq!(stats["tessellation_control_shader_patches"], 1);
    // Equal spacing at an even level n builds n/2 concentric rings: 3n^2/2 triangles.
    assert_eq!(stats["clipping_primitives"], (1.5 * level * level) as u64);
    assert!(stats["tessellation_evaluation_shader_invocations"] >= 15);
    assert!(stats["fragment_shader_invocations"] > 500);
    assert!(r.gpu_time.as_nanos() > 0);
    assert_clean(&ctx);
}

#[test]
fn png_round_trip_is_exact() {
    let ctx = context();
    let sc = shaders();
    let r = selftest::render_triangle(&ctx, &sc, 32, 32, 2.0, false).unwrap();
    let path = scratch("png_round_trip").join("tri.png");
    asperity::io::write_png_atomic(&path, &r.image).unwrap();
    let back = image::open(&path).unwrap().to_rgba8();
    assert_eq!(back, r.image);
    assert_eq!(pixel(&back, 0, 0), [0, 0, 0, 255]);
    assert_eq!(CLEAR, [0.0, 0.0, 0.0, 1.0]);
    assert_clean(&ctx);
}

#[test]
fn wireframe_draws_fewer_pixels_than_fill() {
    let ctx = context();
    let sc = shaders();
    let lit = |img: &image::RgbaImage| img.pixels().filter(|p| p.0[..3] != [0, 0, 0]).count();
    let fill = selftest::render_triangle(&ctx, &sc, 64, 64, 8.0, false).unwrap();
    let wire = selftest::render_triangle(&ctx, &sc, 64, 64, 8.0, true).unwrap();
    assert!(lit(&wire.image) < lit(&fill.image));
    assert!(lit(&wire.image) > 50);
    assert_clean(&ctx);
}

#[test]
fn push_range_beyond_device_limit_is_refused() {
    let ctx = context();
    let max = ctx.info().max_push_constants_size;
    let sc = shaders();
    let vert = sc.compile("t", "selftest/triangle.vert", &[]).unwrap();
    let desc = GraphicsPipelineDesc {
        name: "too-big".into(),
        stages: vec![asperity::gpu::ShaderStageDesc {
            stage: vert.stage,
            spirv: vert.spirv,
            specialization: vec![],
        }],
        vertex: Default::default(),
        topology: asperity::gpu::Topology::TriangleList,
        polygon_mode: asperity::gpu::PolygonMode::Fill,
        cull: asperity::gpu::CullMode::None,
        front_face: asperity::gpu::FrontFace::CounterClockwise,
        depth: None,
        depth_bias: None,
        color_formats: vec![],
        depth_format: None,
        samples: 1,
        render_pass: None,
        set_layouts: vec![],
        host_set_layout: None,
        push_constants: Some(PushConstantRange {
            stages: vec![ShaderStage::Vertex],
            size: max + 4,
        }),
    };
    let err = GraphicsPipeline::new(&ctx, &desc).err().expect("refused");
    assert!(err.to_string().contains(&max.to_string()), "{err}");
    assert_clean(&ctx);
}

#[test]
fn teardown_reports_nothing_to_the_validation_layer() {
    let ctx = context();
    let handle = ctx.validation_handle();
    let sc = shaders();
    let r = selftest::render_triangle(&ctx, &sc, 16, 16, 1.0, false).unwrap();
    assert_eq!(r.image.width(), 16);
    drop(ctx);
    let report = handle.report();
    assert_eq!(report.errors, 0, "{:?}", report.messages);
    assert_eq!(report.warnings, 0, "{:?}", report.messages);
}

static HOST_ERRORS: AtomicU32 = AtomicU32::new(0);

unsafe extern "system" fn host_callback(
    severity: vk::DebugUtilsMessageSeverityFlagsEXT,
    _: vk::DebugUtilsMessageTypeFlagsEXT,
    data: *const vk::DebugUtilsMessengerCallbackDataEXT<'_>,
    _: *mut std::ffi::c_void,
) -> vk::Bool32 {
    if severity.contains(vk::DebugUtilsMessageSeverityFlagsEXT::ERROR) {
        HOST_ERRORS.fetch_add(1, Ordering::SeqCst);
        let msg = unsafe { std::ffi::CStr::from_ptr((*data).p_message) };
        eprintln!("host validation error: {}", msg.to_string_lossy());
    }
    vk::FALSE
}

/// A host engine creates its own instance and device, hands them in, renders
/// through asperity, drops asperity and destroys its device itself.
#[test]
fn external_device_is_used_and_never_destroyed() {
    unsafe {
        let entry = ash::Entry::load().unwrap();
        let layers = [c"VK_LAYER_KHRONOS_validation".as_ptr()];
        let exts = [ash::ext::debug_utils::NAME.as_ptr()];
        let app = vk::ApplicationInfo::default().api_version(vk::API_VERSION_1_3);
        let instance = entry
            .create_instance(
                &vk::InstanceCreateInfo::default()
                    .application_info(&app)
                    .enabled_layer_names(&layers)
                    .enabled_extension_names(&exts),
                None,
            )
            .unwrap();
        let debug = ash::ext::debug_utils::Instance::new(&entry, &instance);
        let messenger = debug
            .create_debug_utils_messenger(
                &vk::DebugUtilsMessengerCreateInfoEXT::default()
                    .message_severity(vk::DebugUtilsMessageSeverityFlagsEXT::ERROR)
                    .message_type(
                        vk::DebugUtilsMessageTypeFlagsEXT::VALIDATION
                            | vk::DebugUtilsMessageTypeFlagsEXT::GENERAL,
                    )
                    .pfn_user_callback(Some(host_callback)),
                None,
            )
            .unwrap();
        let physical = instance.enumerate_physical_devices().unwrap()[0];
        let priorities = [1.0];
        let queues = [vk::DeviceQueueCreateInfo::default()
            .queue_family_index(0)
            .queue_priorities(&priorities)];
        let core = vk::PhysicalDeviceFeatures::default()
            .tessellation_shader(true)
            .pipeline_statistics_query(true)
            .fill_mode_non_solid(true)
            .sampler_anisotropy(true);
        let mut f13 = vk::PhysicalDeviceVulkan13Features::default()
            .dynamic_rendering(true)
            .synchronization2(true)
            .maintenance4(true);
        let device = instance
            .create_device(
                physical,
                &vk::DeviceCreateInfo::default()
                    .queue_create_infos(&queues)
                    .enabled_features(&core)
                    .push_next(&mut f13),
                None,
            )
            .unwrap();
        let queue = device.get_device_queue(0, 0);
        // The host's device as asperity is handed it, at a Vulkan version
        // and with the features the host says it enabled.
        let external = |api_version, enabled_features| ExternalDevice {
            entry: entry.clone(),
            instance: instance.clone(),
            api_version,
            physical_device: physical,
            device: device.clone(),
            queue_family_index: 0,
            queue,
            enabled_features,
            allocator: None,
        };

        // Handing in a device without a base feature is refused by name; one
        // without tessellation or dynamic rendering is accepted (only scenes
        // that tessellate or targets that render dynamically need them,
        // refused at prepare: tests/host.rs).
        let mut lacking = RequiredFeatures::ALL;
        lacking.synchronization2 = false;
        let refused = Context::from_external(external(vk::API_VERSION_1_3, lacking))
            .err()
            .expect("missing feature refused");
        assert!(
            refused.to_string().contains("synchronization2"),
            "{refused}"
        );
        // An instance created for Vulkan 1.2 is refused in one line naming
        // the version, before any Vulkan object is made.
        let old = Context::from_external(external(vk::API_VERSION_1_2, RequiredFeatures::ALL))
            .err()
            .expect("Vulkan 1.2 refused")
            .to_string();
        assert!(
            old.contains("Vulkan 1.2.0") && old.contains("1.3") && !old.contains('\n'),
            "{old}"
        );

        let ctx =
            Context::from_external(external(vk::API_VERSION_1_3, RequiredFeatures::ALL)).unwrap();
        assert!(!ctx.info().owns_device);
        let sc = shaders();
        let r = selftest::render_triangle(&ctx, &sc, 32, 32, 3.0, false).unwrap();
        assert_eq!(r.image.get_pixel(0, 0).0, [0, 0, 0, 255]);
        drop(ctx);

        // Still ours and still alive: use it, then destroy it ourselves.
        device.device_wait_idle().unwrap();
        device.destroy_device(None);
        debug.destroy_debug_utils_messenger(messenger, None);
        instance.destroy_instance(None);
    }
    assert_eq!(HOST_ERRORS.load(Ordering::SeqCst), 0);
}
