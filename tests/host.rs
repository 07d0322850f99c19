//! Recording into a host engine's frame (src/render/host.rs), with the
//! host-engine example's own engine (examples/host-engine/src/engine.rs,
//! included here as a module): its own device, allocator, B8G8R8A8_SRGB and
//! D32_SFLOAT targets and cube, asperity's draws in the same pass: host
//! frames against the stored reference and the offscreen path, the cube
//! against the relief's depth offset, a device without tessellation or
//! without dynamic rendering, the engine's `VkRenderPass` against its
//! dynamic rendering, a UNORM target against the SRGB one, a record in the
//! wrong pass or one view too many refused, no allocation after the first
//! frame with two in flight (objects and lights moving), objects and lights
//! placed per frame against the scene prepared at their place (the
//! example's `--animate`, examples/host-engine/src/animate.rs, included here
//! too), and a scene replaced mid-run kept until its last frame completes.
//!
//! Validation (synchronization validation included) is on in the engine's
//! instance; any message fails the test.

#[path = "../examples/host-engine/src/animate.rs"]
mod animate;
#[path = "../examples/host-engine/src/engine.rs"]
#[allow(dead_code)]
mod engine;
mod support;

use std::path::Path;
use std::sync::atomic::Ordering;

use asperity::glam::{DMat4, DVec3};
use asperity::prelude::*;
use asperity::render::renderer::RenderOptions;
use engine::{
    COLOR_FORMAT, DEPTH_FORMAT, Engine, EngineDesc, VALIDATION_ERRORS, VALIDATION_WARNINGS,
};
use support::{assert_clean, context, curve_errors, inline, pierced_plane, png_bytes, shaders};

/// No validation error so far in this test process (the engine's
/// messenger counts them; synchronization validation included).
fn assert_no_validation_errors() {
    assert_no_validation_errors_since(0);
}

/// No validation error since the count was `before`.
fn assert_no_validation_errors_since(before: u32) {
    assert_eq!(
        VALIDATION_ERRORS.load(Ordering::SeqCst),
        before,
        "validation messages"
    );
}

fn example_scene() -> LoadedScene {
    example_scene_with(&[])
}

fn example_scene_with(overrides: &[&str]) -> LoadedScene {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/host-engine/scene.toml");
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    SceneDesc::load(&path, &overrides, &Catalog).expect("the example's scene loads")
}

fn engine_for(scene: &LoadedScene, tessellation: bool) -> Engine {
    engine_with(
        scene,
        EngineDesc {
            tessellation,
            ..EngineDesc::default()
        },
    )
}

/// An engine of `desc` at the scene's image size.
fn engine_with(scene: &LoadedScene, desc: EngineDesc) -> Engine {
    let [width, height] = scene.desc.image.size;
    Engine::new(EngineDesc {
        width,
        height,
        ..desc
    })
    .expect("the engine starts")
}

fn target() -> HostTarget {
    HostTarget::new(COLOR_FORMAT, DEPTH_FORMAT)
}

/// `frames` frames swinging towards the scene's camera (the last one is
/// exactly it), then the engine's image.
fn run_frames(
    engine: &mut Engine,
    prepared: &HostScene,
    scene: &LoadedScene,
    frames: u32,
) -> image::RgbaImage {
    let camera = asperity::scene::camera(&scene.desc);
    let view = camera.view_matrix().as_mat4();
    let projection = camera.projection().as_mat4();
    for f in 0..frames {
        let turn = Mat4::from_axis_angle(Vec3::Y, (frames - 1 - f) as f32 * 4f32.to_radians());
        engine
            .frame(prepared, view * turn, projection)
            .expect("a frame records");
    }
    let rgba = engine.read_back().expect("read back");
    let [w, h] = scene.desc.image.size;
    image::RgbaImage::from_raw(w, h, rgba).expect("size")
}

/// Renders `scene` through the engine; `cube` adds the engine's cube.
fn host_image(scene: &LoadedScene, cube: bool, frames: u32) -> image::RgbaImage {
    host_image_with(scene, EngineDesc::default(), cube, frames)
}

/// [`host_image`] with an engine of `desc` (its pass, its colour format),
/// prepared for the engine's own target.
fn host_image_with(
    scene: &LoadedScene,
    desc: EngineDesc,
    cube: bool,
    frames: u32,
) -> image::RgbaImage {
    let mut engine = engine_with(scene, desc);
    let image = {
        let renderer = Renderer::new(engine.asperity_context().unwrap(), shaders());
        if cube {
            engine.build_cube(renderer.shaders()).unwrap();
        }
        let (prepared, _) = renderer
            .prepare_for_host(scene, &engine.host_target())
            .unwrap();
        let image = run_frames(&mut engine, &prepared, scene, frames);
        drop(prepared);
        image
    };
    drop(engine);
    image
}

fn flip_mean(a: &image::RgbaImage, b: &image::RgbaImage) -> f64 {
    asperity::metrics::image::compare(a, b, None)
        .expect("same size")
        .metrics
        .flip
        .mean
}

#[test]
fn host_frames_match_the_stored_reference_and_the_offscreen_path() {
    let scene = example_scene();
    let before = VALIDATION_ERRORS.load(Ordering::SeqCst);
    let warnings = VALIDATION_WARNINGS.load(Ordering::SeqCst);
    let with_cube = host_image(&scene, true, 6);
    let without = host_image(&scene, false, 3);
    assert_no_validation_errors_since(before);
    // Not even a warning: Mesa's SPIR-V front end said "Decoration not
    // allowed on struct members: SpvDecorationInvariant" twice here while
    // the shared vertex stage declared `invariant gl_Position`.
    assert_eq!(
        VALIDATION_WARNINGS.load(Ordering::SeqCst),
        warnings,
        "validation or driver warnings (printed above)"
    );

    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/references/host/host-engine.png");
    if std::env::var("ASPERITY_BLESS").is_ok_and(|v| v == "1") {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        asperity::io::write_atomic(&path, &png_bytes(&with_cube)).unwrap();
    }
    let reference = image::open(&path)
        .unwrap_or_else(|e| panic!("{}: {e}; run scripts/bless.sh", path.display()))
        .to_rgba8();
    let stored = flip_mean(&reference, &with_cube);

    // The same scene offscreen (RGBA32F target encoded on the CPU) against
    // the host's B8G8R8A8_SRGB target (encoded by the hardware): FLIP on
    // the sRGB8 images both end as.
    let ctx = context();
    let offscreen = Renderer::new(ctx.clone(), shaders())
        .render(&scene, &RenderOptions::default())
        .unwrap();
    let paths = flip_mean(&offscreen.color, &without);
    let cube_pixels = with_cube
        .pixels()
        .filter(|p| p.0[0] > 40 && p.0[1] < 8 && p.0[2] < 8)
        .count();
    println!(
        "host vs stored reference FLIP mean {stored:.5}; host vs offscreen {paths:.5}; cube pixels {cube_pixels}"
    );
    assert!(
        stored <= 0.01,
        "host image vs stored reference: FLIP mean {stored}"
    );
    assert!(paths <= 0.01, "host vs offscreen: FLIP mean {paths}");
    assert!(
        cube_pixels > 1000,
        "the engine's cube is drawn: {cube_pixels} pixels"
    );
    assert_clean(&ctx);
}

/// Per pixel: Some(true) the cube is nearer, Some(false) the plane
/// y = `level`; None where the ray misses either.
fn pierced_closed_form(scene: &LoadedScene, level: f64) -> Vec<Option<bool>> {
    let camera = asperity::scene::camera(&scene.desc);
    let to_cube = engine::cube_model().as_dmat4().inverse();
    let mut out = Vec::new();
    for y in 0..camera.height {
        for x in 0..camera.width {
            let ray = camera.pixel_ray(x, y);
            let (o, d) = (ray.origin, ray.dir.normalize());
            let tp = (level - o.y) / d.y;
            let p = o + d * tp;
            let plane = (tp > 0.0 && p.x.abs() <= 1.0 && p.z.abs() <= 1.0).then_some(tp);
            // The slab test in the cube's frame (unit cube, parameters shared
            // with the world ray since the map is affine).
            let (lo, ld) = (to_cube.transform_point3(o), to_cube.transform_vector3(d));
            let (mut t0, mut t1) = (f64::NEG_INFINITY, f64::INFINITY);
            for k in 0..3 {
                let (a, b) = ((-1.0 - lo[k]) / ld[k], (1.0 - lo[k]) / ld[k]);
                t0 = t0.max(a.min(b));
                t1 = t1.min(a.max(b));
            }
            let cube = (t0 <= t1 && t0 > 0.0).then_some(t0);
            out.push(match (plane, cube) {
                (Some(tp), Some(tc)) => Some(tc < tp),
                _ => None,
            });
        }
    }
    out
}

#[test]
fn the_host_cube_pierces_the_relief_where_the_depth_offset_puts_it() {
    let mut found = Vec::new();
    for on in [true, false] {
        let set = format!("pom.depth_offset={on}");
        let scene = inline("pierced", &pierced_plane("pom"), &[&set], Path::new("."));
        let image = host_image(&scene, true, 2);
        // The engine's cube is pure red; the floor is grey.
        let cube: Vec<bool> = image
            .pixels()
            .map(|p| p.0[0] > 10 && p.0[1] == 0 && p.0[2] == 0)
            .collect();
        let w = scene.desc.image.size[0] as usize;
        let shifted = curve_errors(&cube, &pierced_closed_form(&scene, -0.3), w);
        let base = curve_errors(&cube, &pierced_closed_form(&scene, 0.0), w);
        println!(
            "depth offset {on}: (compared, wrong, >1 px) vs the relief {shifted:?}, vs the base plane {base:?}"
        );
        found.push((shifted, base));
    }
    let (on_relief, _) = found[0];
    let (off_relief, off_base) = found[1];
    // With the offset the host's depth test sees the relief (y = -0.3);
    // without it, the base plane (y = 0).
    assert!(on_relief.0 > 1000, "{on_relief:?}");
    assert_eq!(
        on_relief.2, 0,
        "with depth offset vs the relief: {on_relief:?}"
    );
    assert_eq!(off_base.2, 0, "without vs the base plane: {off_base:?}");
    assert!(off_relief.2 > 100, "without vs the relief: {off_relief:?}");
}

const TESS_SCENE: &str = r#"
[image]
size = [64, 64]

[camera]
kind = "orbit"
elevation_deg = 40
azimuth_deg = 0
distance = 3.0
fov_deg = 45

[[lights]]
kind = "directional"
direction = [0.3, 0.8, 0.2]

[materials.ground]
technique = "tess-displacement"
height = { kind = "bricks", size = 64, columns = 2, rows = 4, mortar = 0.12, bevel = 0.15 }
height_scale = 0.05

[[objects]]
name = "ground"
surface = { kind = "plane", size = [2.0, 2.0] }
material = "ground"
"#;

#[test]
fn an_error_mode_tessellated_object_placed_per_frame_renders_as_prepared_there() {
    // tess-displacement's error mode projects its bound with the object
    // block and the frame's projection on the GPU: moved and turned per
    // frame, its levels (and culling) are those of the scene prepared there.
    let set = r#"tess-displacement.mode="error""#;
    let scene = inline("tess-error", TESS_SCENE, &[set], Path::new("."));
    let mut engine = engine_for(&scene, true);
    let renderer = Renderer::new(engine.asperity_context().unwrap(), shaders());
    let result = animate::animate(&mut engine, &renderer, &scene, &target(), 3).unwrap();
    let (unmoved, _) = renderer.prepare_for_host(&scene, &target()).unwrap();
    let camera = asperity::scene::camera(&scene.desc);
    let (view, projection) = (
        camera.view_matrix().as_mat4(),
        camera.projection().as_mat4(),
    );
    engine.frame(&unmoved, view, projection).unwrap();
    let still = engine.read_back().unwrap();
    drop(unmoved);
    let differ = |a: &[u8], b: &[u8]| a.chunks(4).zip(b.chunks(4)).filter(|(x, y)| x != y).count();
    println!(
        "error mode: last animated frame vs freshly prepared {} pixels differ; unmoved vs moved {}",
        differ(&result.last, &result.fresh),
        differ(&still, &result.fresh)
    );
    assert!(result.last == result.fresh);
    assert!(differ(&still, &result.fresh) > 500);
    drop(renderer);
    drop(engine);
    assert_no_validation_errors();
}

#[test]
fn a_device_without_tessellation_prepares_pom_and_refuses_tessellation_by_name() {
    let pom = inline("pierced", &pierced_plane("pom"), &[], Path::new("."));
    let engine = engine_for(&pom, false);
    let renderer = Renderer::new(engine.asperity_context().unwrap(), shaders());
    assert!(!renderer.context().info().features.tessellation_shader);
    let (prepared, _) = renderer
        .prepare_for_host(&pom, &target())
        .expect("a pom-only scene needs no tessellation, statistics or wireframe");
    let needs = prepared.required_features();
    assert!(
        !needs.tessellation_shader
            && !needs.pipeline_statistics_query
            && !needs.fill_mode_non_solid,
        "{needs:?}"
    );
    drop(prepared);
    // A depth-stencil target and 4x multisampling: pipelines for those.
    let msaa = HostTarget {
        depth_format: asperity::ash::vk::Format::D32_SFLOAT_S8_UINT,
        samples: 4,
        ..target()
    };
    let (prepared, _) = renderer
        .prepare_for_host(&pom, &msaa)
        .expect("D32S8, 4 samples");
    let v = &prepared.plan().variants[0];
    assert_eq!((v.target.samples, v.target.depth.has_stencil()), (4, true));
    drop(prepared);
    let bad = HostTarget {
        color_format: asperity::ash::vk::Format::R5G6B5_UNORM_PACK16,
        ..target()
    };
    let refused = renderer
        .prepare_for_host(&pom, &bad)
        .err()
        .expect("refused")
        .to_string();
    assert!(
        refused.contains("R5G6B5") && refused.contains("B8G8R8A8_SRGB"),
        "{refused}"
    );
    let tess = inline("tess", TESS_SCENE, &[], Path::new("."));
    let err = renderer
        .prepare_for_host(&tess, &target())
        .err()
        .expect("a tessellated scene is refused")
        .to_string();
    println!("{err}");
    assert!(!err.contains('\n'), "one line: {err}");
    assert!(
        err.contains("tessellationShader")
            && err.contains("tess-displacement")
            && err.contains("materials.ground"),
        "{err}"
    );
    // The offscreen path on the same device refuses it the same way.
    let offscreen = renderer
        .render(&tess, &RenderOptions::default())
        .err()
        .expect("refused offscreen too")
        .to_string();
    assert!(offscreen.contains("tessellationShader"), "{offscreen}");
    drop(renderer);
    drop(engine);
    assert_no_validation_errors();
}

/// Every object's handle, in scene order.
fn object_ids(prepared: &HostScene, scene: &LoadedScene) -> Vec<ObjectId> {
    (0..scene.desc.objects.len())
        .map(|i| {
            let name = scene.desc.objects[i].name.clone().unwrap();
            prepared.object(&name).expect("a prepared object")
        })
        .collect()
}

/// `ids` placed as `state` places them (f64, or rounded to f32 as an
/// engine's `Mat4` would be).
fn placements(ids: &[ObjectId], state: &LoadedScene, f32_matrices: bool) -> Vec<(ObjectId, DMat4)> {
    ids.iter()
        .zip(&state.desc.objects)
        .map(|(id, o)| {
            let m = asperity::scene::object_to_world(&o.transform);
            (
                *id,
                if f32_matrices {
                    m.as_mat4().as_dmat4()
                } else {
                    m
                },
            )
        })
        .collect()
}

/// A frame's placements and lights.
type WorldCase<'a> = (Vec<(ObjectId, DMat4)>, Option<&'a [LightDesc]>);

/// Refusals of a frame's world, each one line and before anything is
/// recorded (a null command buffer is never touched).
fn refused_worlds(prepared: &HostScene, other: &HostScene, scene: &LoadedScene) -> Vec<String> {
    let ids = object_ids(prepared, scene);
    let camera = asperity::scene::camera(&scene.desc);
    let inputs = FrameInputs {
        view: camera.view_matrix().as_mat4(),
        projection: camera.projection().as_mat4(),
        viewport: HostViewport {
            x: 0.0,
            y: 0.0,
            width: camera.width as f32,
            height: camera.height as f32,
        },
        frame: 0,
        pass: prepared.target().pass,
    };
    let ball = ids[1];
    let at = DMat4::from_translation(DVec3::new(0.1, 0.4, 0.2));
    let stranger = other.object("floor").unwrap();
    let dir = |d: [f64; 3]| LightDesc::Directional {
        direction: d,
        color: [1.0; 3],
        intensity: 1.0,
    };
    let five: Vec<LightDesc> = (0..=MAX_FRAME_LIGHTS)
        .map(|_| dir([0.0, 1.0, 0.0]))
        .collect();
    let dark = [LightDesc::Point {
        position: [0.0, 1.0, 0.0],
        color: [1.0, -0.5, 1.0],
        intensity: 1.0,
    }];
    let zero = [dir([0.0; 3])];
    let cases: Vec<WorldCase> = vec![
        (
            vec![(ball, at * DMat4::from_scale(DVec3::splat(1.5)))],
            None,
        ),
        (
            vec![(ball, at * DMat4::from_scale(DVec3::new(1.0, 0.2, 1.0)))],
            None,
        ),
        (vec![(ball, at), (ball, at)], None),
        (vec![(stranger, at)], None),
        (vec![], Some(five.as_slice())),
        (vec![], Some(&dark[..])),
        (vec![], Some(&zero[..])),
    ];
    let mut out = Vec::new();
    for (objects, lights) in cases {
        let world = FrameWorld {
            objects: &objects,
            lights,
        };
        // SAFETY: refused before the command buffer is used.
        let e = unsafe { prepared.record_world(vk::CommandBuffer::null(), &inputs, &world) }
            .expect_err("refused")
            .to_string();
        assert!(!e.contains('\n'), "one line: {e}");
        out.push(e);
    }
    assert!(prepared.object("no-such-object").is_none());
    out
}

#[test]
fn objects_and_lights_placed_per_frame_render_as_the_scene_prepared_at_their_place() {
    // The example's --animate at 96x72, 4 frames: every object moves and
    // turns, the directional light circles and a point light circles.
    let scene = example_scene_with(&["image.size=[96, 72]"]);
    let mut engine = engine_for(&scene, true);
    let renderer = Renderer::new(engine.asperity_context().unwrap(), shaders());
    engine.build_cube(renderer.shaders()).unwrap();
    let result = animate::animate(&mut engine, &renderer, &scene, &target(), 4).unwrap();
    let [w, h] = scene.desc.image.size;
    let image = |rgba: Vec<u8>| image::RgbaImage::from_raw(w, h, rgba).unwrap();
    let (last, fresh) = (image(result.last), image(result.fresh));
    // The unmoved scene, and the last state placed with f32 matrices (an
    // engine's `Mat4`).
    let camera = asperity::scene::camera(&scene.desc);
    let (view, projection) = (
        camera.view_matrix().as_mat4(),
        camera.projection().as_mat4(),
    );
    let end = animate::scene_at(&scene, 1.0);
    let (prepared, _) = renderer.prepare_for_host(&scene, &target()).unwrap();
    engine.frame(&prepared, view, projection).unwrap();
    let unmoved = image(engine.read_back().unwrap());
    let objects = placements(&object_ids(&prepared, &scene), &end, true);
    let world = FrameWorld {
        objects: &objects,
        lights: Some(&end.desc.lights),
    };
    for _ in 0..2 {
        engine
            .frame_world(&prepared, view, projection, &world)
            .unwrap();
    }
    let rounded = image(engine.read_back().unwrap());
    let (other, _) = renderer.prepare_for_host(&scene, &target()).unwrap();
    let refusals = refused_worlds(&prepared, &other, &scene);
    drop((prepared, other));
    let differ = |a: &image::RgbaImage, b: &image::RgbaImage| {
        a.pixels().zip(b.pixels()).filter(|(x, y)| x != y).count()
    };
    println!(
        "last animated frame vs freshly prepared: {} pixels differ; f32 placements: {} differ, FLIP mean {:.6}; unmoved vs moved: {} differ",
        differ(&last, &fresh),
        differ(&rounded, &fresh),
        flip_mean(&fresh, &rounded),
        differ(&unmoved, &fresh),
    );
    for r in &refusals {
        println!("refused: {r}");
    }
    // f64 placements are the fresh scene's own matrices: the same bytes.
    assert!(last == fresh, "{} pixels differ", differ(&last, &fresh));
    // f32 model matrices round model-view differently in the last bits.
    assert!(flip_mean(&fresh, &rounded) <= 1e-3);
    // The motion is visible: most of the relief moved.
    assert!(differ(&unmoved, &fresh) > (w * h / 4) as usize);
    let expected = [
        "object 'ball': the model matrix is not a rotation and translation at the object's prepared scale 1 (its axes' lengths 1.500000",
        "object 'ball': the model matrix is not a rotation",
        "objects[1]: object 'ball' is placed twice",
        "objects[0]: an ObjectId of another HostScene",
        "frame lights: 5 lights: at most 4",
        "frame lights[0].color: components must be >= 0",
        "frame lights[0].direction",
    ];
    for (got, want) in refusals.iter().zip(expected) {
        assert!(got.contains(want), "{got:?} does not say {want:?}");
    }
    drop(renderer);
    drop(engine);
    assert_no_validation_errors();
}

#[test]
fn a_hundred_frames_with_two_in_flight_and_moving_objects_and_lights_allocate_nothing_after_the_first()
 {
    let scene = example_scene();
    let mut engine = engine_for(&scene, true);
    let ctx = engine.asperity_context().unwrap();
    let renderer = Renderer::new(ctx.clone(), shaders());
    engine.build_cube(renderer.shaders()).unwrap();
    let (prepared, _) = renderer.prepare_for_host(&scene, &target()).unwrap();
    let camera = asperity::scene::camera(&scene.desc);
    let (view, projection) = (
        camera.view_matrix().as_mat4(),
        camera.projection().as_mat4(),
    );
    // Every frame moves the objects and the lights (the animation's path).
    let ids = object_ids(&prepared, &scene);
    let world_at = |f: u32| {
        let state = animate::scene_at(&scene, f64::from(f) / 99.0);
        (placements(&ids, &state, true), state.desc.lights)
    };
    let (objects, lights) = world_at(0);
    let world = FrameWorld {
        objects: &objects,
        lights: Some(&lights),
    };
    engine
        .frame_world(&prepared, view, projection, &world)
        .unwrap();
    let (made, submitted, first) = (
        ctx.allocations_made(),
        ctx.submissions(),
        engine.live_allocations(),
    );
    for f in 1..100 {
        let turn = Mat4::from_axis_angle(Vec3::Y, f as f32 * 0.5f32.to_radians());
        let (objects, lights) = world_at(f);
        let world = FrameWorld {
            objects: &objects,
            lights: Some(&lights),
        };
        engine
            .frame_world(&prepared, view * turn, projection, &world)
            .unwrap();
    }
    engine.wait_idle().unwrap();
    println!(
        "after frame 1: {made} asperity allocations, {} live ({} bytes); after frame 100: {} made, {:?} live; asperity submissions {submitted} -> {}",
        first.0,
        first.1,
        ctx.allocations_made(),
        engine.live_allocations(),
        ctx.submissions()
    );
    assert_eq!(
        ctx.allocations_made(),
        made,
        "asperity allocated during frames 2..100"
    );
    assert_eq!(engine.live_allocations(), first, "live allocations changed");
    assert_eq!(
        ctx.submissions(),
        submitted,
        "asperity submitted (and waited) while recording"
    );
    drop(prepared);
    drop(renderer);
    drop(ctx);
    drop(engine);
    assert_no_validation_errors();
}

#[test]
fn a_scene_replaced_mid_run_is_dropped_only_after_its_last_frame_completes() {
    // Scene A for frames 0..=3, then scene B; A goes to `Retired` with its
    // last frame and is dropped when the engine's fences say that frame
    // completed. Dropping it earlier would destroy buffers a pending
    // command buffer uses, which the validation layer reports.
    let scene = example_scene();
    let other = inline("pierced", &pierced_plane("pom"), &[], Path::new("."));
    let mut engine = engine_for(&scene, true);
    let renderer = Renderer::new(engine.asperity_context().unwrap(), shaders());
    let camera = asperity::scene::camera(&scene.desc);
    let (view, projection) = (
        camera.view_matrix().as_mat4(),
        camera.projection().as_mat4(),
    );
    let (a, _) = renderer.prepare_for_host(&scene, &target()).unwrap();
    for _ in 0..4 {
        engine.frame(&a, view, projection).unwrap();
    }
    let last_of_a = engine.frames_submitted() - 1;
    let mut retired = Retired::new();
    retired.retire(last_of_a, a);
    let (b, _) = renderer.prepare_for_host(&other, &target()).unwrap();
    let mut dropped_at = None;
    for _ in 0..4 {
        engine.frame(&b, view, projection).unwrap();
        let done = engine.completed_frame();
        if let Some(done) = done
            && retired.collect(done) > 0
        {
            dropped_at = Some(done);
        }
    }
    // Frames in flight: 2, so frame 3 is known done after frame 5.
    assert_eq!(
        dropped_at,
        Some(last_of_a),
        "A dropped once frame {last_of_a} completed"
    );
    assert!(retired.is_empty());
    engine.wait_idle().unwrap();
    drop(b);
    drop(renderer);
    drop(engine);
    assert_no_validation_errors();
}

#[test]
fn a_render_pass_host_draws_what_dynamic_rendering_draws_on_a_device_without_it() {
    let scene = example_scene();
    let before = VALIDATION_ERRORS.load(Ordering::SeqCst);
    // A device the host created without dynamicRendering: a
    // dynamic-rendering target, and the offscreen path, are refused in one
    // line naming the feature, before any Vulkan call fails.
    {
        let engine = engine_with(
            &scene,
            EngineDesc {
                dynamic_rendering: false,
                ..EngineDesc::default()
            },
        );
        let renderer = Renderer::new(engine.asperity_context().unwrap(), shaders());
        assert!(!renderer.context().info().features.dynamic_rendering);
        let err = renderer
            .prepare_for_host(&scene, &engine.host_target())
            .err()
            .expect("a dynamic-rendering target is refused")
            .to_string();
        println!("{err}");
        assert!(
            !err.contains('\n')
                && err.contains("dynamicRendering")
                && err.contains("HostTarget::render_pass"),
            "{err}"
        );
        let offscreen = renderer
            .render(&scene, &RenderOptions::default())
            .err()
            .expect("the offscreen path is refused too")
            .to_string();
        assert!(
            offscreen.contains("dynamicRendering") && offscreen.contains("offscreen"),
            "{offscreen}"
        );
        // Below the renderer, the gpu layer refuses a dynamic-rendering
        // pipeline on this device before calling Vulkan (the self-test's
        // triangle here), naming the feature and the pipeline.
        let triangle =
            asperity::selftest::render_triangle(renderer.context(), &shaders(), 32, 32, 3.0, false)
                .err()
                .expect("a dynamic-rendering pipeline is refused")
                .to_string();
        println!("{triangle}");
        assert!(
            !triangle.contains('\n')
                && triangle.contains("dynamicRendering")
                && triangle.contains("pipeline"),
            "{triangle}"
        );
    }
    // The same device kind, its main pass a VkRenderPass: asperity's
    // pipelines are built against its subpass and draw what they draw in
    // dynamic rendering, pixel for pixel (the engine's cube included).
    let in_pass = host_image_with(
        &scene,
        EngineDesc {
            render_pass: true,
            ..EngineDesc::default()
        },
        true,
        3,
    );
    let dynamic = host_image_with(&scene, EngineDesc::default(), true, 3);
    let differing = in_pass
        .pixels()
        .zip(dynamic.pixels())
        .filter(|(a, b)| a != b)
        .count();
    let drawn = dynamic
        .pixels()
        .filter(|p| p.0 != dynamic.get_pixel(0, 0).0)
        .count();
    println!(
        "render pass vs dynamic rendering: {differing} of {} pixels differ ({drawn} drawn)",
        dynamic.len() / 4
    );
    assert!(drawn > 5000, "the scene is drawn: {drawn} pixels");
    assert_eq!(differing, 0, "render pass vs dynamic rendering");
    assert_no_validation_errors_since(before);
}

#[test]
fn a_record_in_another_pass_or_one_view_too_many_is_refused_in_one_line() {
    let scene = inline("pierced", &pierced_plane("pom"), &[], Path::new("."));
    let mut engine = engine_with(
        &scene,
        EngineDesc {
            render_pass: true,
            ..EngineDesc::default()
        },
    );
    let renderer = Renderer::new(engine.asperity_context().unwrap(), shaders());
    let (prepared, _) = renderer
        .prepare_for_host(&scene, &engine.host_target())
        .unwrap();
    let camera = asperity::scene::camera(&scene.desc);
    let (view, projection) = (
        camera.view_matrix().as_mat4(),
        camera.projection().as_mat4(),
    );
    engine.frame(&prepared, view, projection).unwrap();
    let HostPass::RenderPass { render_pass, .. } = engine.host_pass() else {
        panic!("the engine's pass is a render pass");
    };
    let [w, h] = scene.desc.image.size;
    let inputs = |frame: u64, pass: HostPass| FrameInputs {
        view,
        projection,
        viewport: HostViewport {
            x: 0.0,
            y: 0.0,
            width: w as f32,
            height: h as f32,
        },
        frame,
        pass,
    };
    let refuse = |i: &FrameInputs| {
        // SAFETY: each of these is refused before the command buffer is
        // touched (the test checks that it is refused).
        unsafe { prepared.record(vk::CommandBuffer::null(), i) }
            .expect_err("refused")
            .to_string()
    };
    let in_dynamic = refuse(&inputs(1, HostPass::Dynamic));
    let other_subpass = refuse(&inputs(
        1,
        HostPass::RenderPass {
            render_pass,
            subpass: 1,
        },
    ));
    // Frame 0 was recorded once; one view per frame.
    let second_view = refuse(&inputs(0, engine.host_pass()));
    for e in [&in_dynamic, &other_subpass, &second_view] {
        println!("{e}");
        assert!(!e.contains('\n'), "one line: {e}");
    }
    assert!(
        in_dynamic.contains("inside dynamic rendering")
            && in_dynamic.contains("prepared for render pass"),
        "{in_dynamic}"
    );
    assert!(
        other_subpass.contains("subpass 1") && other_subpass.contains("subpass 0"),
        "{other_subpass}"
    );
    assert!(
        second_view.contains("frame 0: record 2")
            && second_view.contains("HostTarget::views_per_frame"),
        "{second_view}"
    );
    // Frame 0 is done before its scene goes. Two views per frame take
    // twice the slots; more than 8 slots are refused.
    engine.wait_idle().unwrap();
    drop(prepared);
    fn send_and_sync<T: Send + Sync>() {}
    send_and_sync::<HostScene>();
    let (probe, _) = renderer
        .prepare_for_host(&scene, &engine.host_target().views_per_frame(2))
        .unwrap();
    assert_eq!(probe.plan().frames_in_flight, 4, "2 frames x 2 views");
    let too_many = renderer
        .prepare_for_host(&scene, &engine.host_target().views_per_frame(5))
        .err()
        .expect("2 x 5 slots refused")
        .to_string();
    assert!(
        too_many.contains("2 frames in flight x 5 views") && !too_many.contains('\n'),
        "{too_many}"
    );
    drop(probe);
    drop(renderer);
    drop(engine);
    assert_no_validation_errors();
}

#[test]
fn a_unorm_target_is_encoded_in_the_shader_as_the_srgb_target_in_hardware() {
    let scene = example_scene();
    let before = VALIDATION_ERRORS.load(Ordering::SeqCst);
    let srgb = host_image_with(&scene, EngineDesc::default(), false, 1);
    let unorm_desc = EngineDesc {
        color_format: vk::Format::B8G8R8A8_UNORM,
        ..EngineDesc::default()
    };
    let unorm = host_image_with(&scene, unorm_desc, false, 1);
    // The engine's clear colour is its own (linear 0.02 stored as is in
    // UNORM, encoded in SRGB): compare the pixels asperity drew.
    let background = srgb.get_pixel(0, 0).0;
    let (mut compared, mut largest) = (0, 0);
    for (a, b) in srgb.pixels().zip(unorm.pixels()) {
        if a.0 == background {
            continue;
        }
        compared += 1;
        for c in 0..3 {
            largest = largest.max(a.0[c].abs_diff(b.0[c]));
        }
    }
    println!("UNORM (shader encode) vs SRGB (hardware): {compared} pixels, largest step {largest}");
    assert!(compared > 5000, "{compared} pixels drawn");
    assert!(largest <= 1, "largest difference {largest} steps of 8 bits");
    // The choice: linear output leaves a UNORM target linear (the host
    // encodes); float targets always get linear radiance.
    let engine = engine_with(&scene, unorm_desc);
    let renderer = Renderer::new(engine.asperity_context().unwrap(), shaders());
    let pom = inline("pierced", &pierced_plane("pom"), &[], Path::new("."));
    let encodes = |t: HostTarget| {
        let (p, _) = renderer.prepare_for_host(&pom, &t).unwrap();
        p.plan().variants.iter().all(|v| v.target.encode_srgb)
    };
    assert!(encodes(engine.host_target()));
    assert!(!encodes(
        engine.host_target().color_output(ColorOutput::Linear)
    ));
    assert!(!encodes(HostTarget::new(
        vk::Format::R16G16B16A16_SFLOAT,
        DEPTH_FORMAT
    )));
    assert!(!encodes(target()));
    drop(renderer);
    drop(engine);
    assert_no_validation_errors_since(before);
}

#[test]
fn two_views_in_one_frame_each_get_their_own_slot() {
    // A main view (left half, the scene's camera) and a probe (right half,
    // the camera turned 25 degrees) recorded into one frame with two views
    // per frame: each half is the image that view draws alone. With one
    // shared slot the probe's camera would overwrite the main view's
    // uniforms before the GPU read them, and both halves would show it.
    let scene = example_scene();
    let [w, h] = scene.desc.image.size;
    let camera = asperity::scene::camera(&scene.desc);
    let (view, projection) = (
        camera.view_matrix().as_mat4(),
        camera.projection().as_mat4(),
    );
    let probe = view * Mat4::from_axis_angle(Vec3::Y, 25f32.to_radians());
    let half = |x: f32| HostViewport {
        x,
        y: 0.0,
        width: w as f32 / 2.0,
        height: h as f32,
    };
    let (left, right) = (half(0.0), half(w as f32 / 2.0));
    let before = VALIDATION_ERRORS.load(Ordering::SeqCst);
    let render = |views: u32, list: &[(Mat4, Mat4, HostViewport)]| {
        let mut engine = engine_for(&scene, true);
        let image = {
            let renderer = Renderer::new(engine.asperity_context().unwrap(), shaders());
            let target = engine.host_target().views_per_frame(views);
            let (prepared, _) = renderer.prepare_for_host(&scene, &target).unwrap();
            engine
                .frame_views(&prepared, list, &FrameWorld::default())
                .unwrap();
            let rgba = engine.read_back().unwrap();
            drop(prepared);
            image::RgbaImage::from_raw(w, h, rgba).unwrap()
        };
        drop(engine);
        image
    };
    let both = render(2, &[(view, projection, left), (probe, projection, right)]);
    let main_alone = render(1, &[(view, projection, left)]);
    let probe_alone = render(1, &[(probe, projection, right)]);
    let (mut differ, mut lit) = ([0usize; 2], [0usize; 2]);
    let background = both.get_pixel(0, h - 1).0;
    for (x, y, p) in both.enumerate_pixels() {
        let side = usize::from(x >= w / 2);
        let alone = if side == 0 { &main_alone } else { &probe_alone };
        differ[side] += usize::from(p != alone.get_pixel(x, y));
        lit[side] += usize::from(p.0 != background);
    }
    // The two halves show different views of the scene.
    let (l, r) = (
        image::imageops::crop_imm(&both, 0, 0, w / 2, h).to_image(),
        image::imageops::crop_imm(&both, w / 2, 0, w / 2, h).to_image(),
    );
    let halves_differ = l.pixels().zip(r.pixels()).filter(|(a, b)| a != b).count();
    println!(
        "two views in one frame: {differ:?} pixels differ from each view alone; drawn {lit:?}; the halves differ in {halves_differ}"
    );
    assert!(lit[0] > 2000 && lit[1] > 2000, "both views draw: {lit:?}");
    assert!(halves_differ > 1000, "the views differ: {halves_differ}");
    assert_eq!(differ, [0, 0], "each half equals its view alone");
    assert_no_validation_errors_since(before);
}
