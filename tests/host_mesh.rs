//! A host's own meshes and textures (src/render/host_mesh.rs), with the
//! host-engine example's engine and its `--host-mesh` cube
//! (examples/host-engine/src/engine.rs and host_mesh.rs, included here as
//! modules): the engine's cube vertex and index buffers and its height
//! image against the same cube and map uploaded by asperity, the layouts,
//! techniques and formats refused in one line, nothing allocated and
//! nothing waited for per frame after the first, and the per-mesh
//! precompute's cost.
//!
//! Validation (synchronization validation included) is on in the engine's
//! instance; any message fails the test.

#[path = "../examples/host-engine/src/engine.rs"]
#[allow(dead_code)]
mod engine;
#[path = "../examples/host-engine/src/host_mesh.rs"]
#[allow(dead_code)]
mod host_mesh;
mod support;

use std::sync::atomic::Ordering;

use asperity::prelude::*;
use engine::{Engine, EngineDesc, VALIDATION_ERRORS, VALIDATION_WARNINGS};
use host_mesh::HostAssets;
use support::shaders;

fn assert_no_validation_messages() {
    assert_eq!(
        VALIDATION_ERRORS.load(Ordering::SeqCst) + VALIDATION_WARNINGS.load(Ordering::SeqCst),
        0,
        "validation messages"
    );
}

fn engine_for(scene: &LoadedScene) -> Engine {
    let [width, height] = scene.desc.image.size;
    Engine::new(EngineDesc {
        width,
        height,
        ..EngineDesc::default()
    })
    .expect("the engine starts")
}

/// [`host_mesh::draw_frames`] as an image.
fn frames_of(
    engine: &mut Engine,
    prepared: &HostScene,
    scene: &LoadedScene,
    frames: u32,
) -> image::RgbaImage {
    let [w, h] = scene.desc.image.size;
    let rgba = host_mesh::draw_frames(engine, prepared, scene, frames).unwrap();
    image::RgbaImage::from_raw(w, h, rgba).unwrap()
}

/// `scene` prepared for the engine's target with `resources`.
fn prepare_host(
    renderer: &Renderer,
    engine: &Engine,
    scene: &LoadedScene,
    resources: &HostResources,
) -> Result<(HostScene, asperity::render::report::RenderReport), RenderError> {
    renderer.prepare_for_host_resources(
        scene,
        &engine.host_target(),
        HostDiagnostics::default(),
        resources,
    )
}

/// One frame of `scene` drawn from the host's `resources`, one drawn from
/// asperity's own uploads, and the host preparation's report.
fn host_and_own(
    renderer: &Renderer,
    engine: &mut Engine,
    scene: &LoadedScene,
    resources: &HostResources,
) -> (
    image::RgbaImage,
    image::RgbaImage,
    asperity::render::report::RenderReport,
) {
    let (host, report) = prepare_host(renderer, engine, scene, resources).unwrap();
    let host_image = frames_of(engine, &host, scene, 1);
    engine.wait_idle().unwrap();
    drop(host);
    let (own, _) = renderer
        .prepare_for_host(scene, &engine.host_target())
        .unwrap();
    let own_image = frames_of(engine, &own, scene, 1);
    engine.wait_idle().unwrap();
    drop(own);
    (host_image, own_image, report)
}

/// The engine's cube and its `R8_UNORM` height image.
fn r8_assets(engine: &Engine) -> HostAssets {
    HostAssets::new(
        engine,
        &host_mesh::cube_arrays(),
        vk::Format::R8_UNORM,
        &host_mesh::height_texels(),
    )
    .unwrap()
}

/// The height texels as `R32_SFLOAT` stores them (`t / 255`).
fn float_texels() -> Vec<u8> {
    host_mesh::height_texels()
        .iter()
        .flat_map(|&t| (f32::from(t) / 255.0).to_le_bytes())
        .collect()
}

#[test]
fn the_engines_cube_buffers_and_height_image_render_as_the_same_cube_and_map_uploaded_by_asperity()
{
    let scene = host_mesh::scene().unwrap();
    let mut engine = engine_for(&scene);
    let cube = host_mesh::cube_arrays();
    let r8 = r8_assets(&engine);
    let r32 = HostAssets::new(&engine, &cube, vk::Format::R32_SFLOAT, &float_texels()).unwrap();
    let renderer = Renderer::new(engine.asperity_context().unwrap(), shaders());
    let target = engine.host_target();
    let (own, _) = renderer.prepare_for_host(&scene, &target).unwrap();
    let asperity_built = frames_of(&mut engine, &own, &scene, 3);
    let mut host_images = Vec::new();
    for assets in [&r8, &r32] {
        let (prepared, report) =
            prepare_host(&renderer, &engine, &scene, &assets.resources()).unwrap();
        // asperity uploaded the cube's frame, not its vertices, indices or map.
        let items: Vec<&str> = report.uploads.iter().map(|u| u.item.as_str()).collect();
        assert!(items.contains(&"cube-frame"), "{items:?}");
        for gone in ["cube-vertices", "cube-indices", "tiles-height"] {
            assert!(!items.contains(&gone), "{gone} uploaded: {items:?}");
        }
        host_images.push(frames_of(&mut engine, &prepared, &scene, 3));
        engine.wait_idle().unwrap();
        drop(prepared);
    }
    drop(own);
    let background = asperity_built.get_pixel(0, 0);
    let drawn = asperity_built.pixels().filter(|p| *p != background).count();
    let differ = |a: &image::RgbaImage| {
        a.pixels()
            .zip(asperity_built.pixels())
            .filter(|(x, y)| x != y)
            .count()
    };
    let flip = asperity::metrics::image::compare(&host_images[1], &asperity_built, None)
        .unwrap()
        .metrics
        .flip
        .mean;
    println!(
        "host cube + R8_UNORM height image vs asperity's upload: {} of {drawn} drawn pixels differ; R32_SFLOAT image: {} differ, FLIP mean {flip:.6}",
        differ(&host_images[0]),
        differ(&host_images[1])
    );
    assert!(drawn > 256 * 192 / 8, "the cube covers {drawn} pixels");
    assert_eq!(differ(&host_images[0]), 0, "the R8 host cube differs");
    assert!(flip <= 1e-3, "R32F host map: FLIP mean {flip}");
    drop(renderer);
    r8.destroy(&engine).unwrap();
    r32.destroy(&engine).unwrap();
    drop(engine);
    assert_no_validation_messages();
}

#[test]
fn the_derived_maps_of_a_host_height_image_come_from_the_cpu_copy_and_render_as_asperitys_own() {
    let mut engine = engine_for(&host_mesh::scene().unwrap());
    let assets = r8_assets(&engine);
    let renderer = Renderer::new(engine.asperity_context().unwrap(), shaders());
    for technique in ["maxmip", "cone-step"] {
        let scene = host_mesh::scene_for(technique).unwrap();
        let (host_image, own_image, report) =
            host_and_own(&renderer, &mut engine, &scene, &assets.resources());
        let differ = host_image
            .pixels()
            .zip(own_image.pixels())
            .filter(|(a, b)| a != b)
            .count();
        let derived: Vec<String> = report
            .uploads
            .iter()
            .filter(|u| u.item.starts_with("tiles-") && u.item != "tiles-material")
            .map(|u| format!("{} {} bytes", u.item, u.bytes))
            .collect();
        let costs: Vec<String> = report
            .costs
            .iter()
            .filter(|c| c.item.contains("tiles") || c.item.contains("cube"))
            .map(|c| format!("{} {:.2} ms", c.item, c.millis))
            .collect();
        println!(
            "{technique}: host height image vs asperity's upload: {differ} pixels differ; derived from the CPU copy and uploaded: {derived:?}; costs {costs:?}"
        );
        assert_eq!(differ, 0, "{technique}");
        assert!(!derived.is_empty(), "{technique}: no derived map uploaded");
    }
    drop(renderer);
    assets.destroy(&engine).unwrap();
    drop(engine);
    assert_no_validation_messages();
}

#[test]
fn a_host_albedo_image_renders_as_asperitys_upload_of_its_cpu_copy() {
    // Two colours in 8-texel squares, rows in v order (what the GPU reads).
    let side = 32u32;
    let texel = |i: u32, j: u32| {
        if (i / 8 + j / 8) % 2 == 0 {
            [200u8, 60, 40, 255]
        } else {
            [40, 120, 210, 255]
        }
    };
    let v_order: Vec<u8> = (0..side * side)
        .flat_map(|k| texel(k % side, k / side))
        .collect();
    // The CPU copy in image order: top row (v near 1) first.
    let copy =
        image::RgbaImage::from_fn(side, side, |i, row| image::Rgba(texel(i, side - 1 - row)));
    let scene = host_mesh::scene_with("pom", Some(copy)).unwrap();
    let mut engine = engine_for(&scene);
    let assets = r8_assets(&engine);
    let albedo =
        host_mesh::HostImage::new(&engine, vk::Format::R8G8B8A8_SRGB, side, &v_order).unwrap();
    let renderer = Renderer::new(engine.asperity_context().unwrap(), shaders());
    let mut resources = assets.resources();
    resources.maps[0].1.albedo = Some(albedo.texture(vk::Format::R8G8B8A8_SRGB));
    let (host_image, own_image, report) = host_and_own(&renderer, &mut engine, &scene, &resources);
    assert!(
        !report.uploads.iter().any(|u| u.item == "tiles-albedo"),
        "asperity uploaded the albedo map"
    );
    let (mut differ, mut largest) = (0, 0);
    for (a, b) in host_image.pixels().zip(own_image.pixels()) {
        let d = (0..3).map(|c| a[c].abs_diff(b[c])).max().unwrap_or(0);
        differ += usize::from(d > 0);
        largest = largest.max(d);
    }
    let flip = asperity::metrics::image::compare(&host_image, &own_image, None)
        .unwrap()
        .metrics
        .flip
        .mean;
    println!(
        "host R8G8B8A8_SRGB albedo (sampler decode) vs asperity's RGBA32F upload of the copy (exact decode): {differ} pixels differ, largest step {largest}, FLIP mean {flip:.6}"
    );
    // The sampler's sRGB decode and asperity's exact one differ in their
    // last bits: one 8-bit step at most in the encoded image (an
    // orientation or channel error would be far more).
    assert!(largest <= 1, "largest step {largest}");
    assert!(differ > 0 || flip == 0.0);
    drop(renderer);
    albedo.destroy(&engine).unwrap();
    assets.destroy(&engine).unwrap();
    drop(engine);
    assert_no_validation_messages();
}

/// The message `resources` get for `scene`, which must be one line.
fn refusal(
    renderer: &Renderer,
    engine: &Engine,
    scene: &LoadedScene,
    resources: &HostResources,
) -> String {
    let e = prepare_host(renderer, engine, scene, resources)
        .err()
        .expect("refused");
    let message = e.to_string();
    assert!(!message.contains('\n'), "{message}");
    println!("{message}");
    message
}

#[test]
fn a_missing_uv_a_short_stride_a_tessellated_technique_and_a_wrong_texture_format_are_refused_in_one_line()
 {
    let scene = host_mesh::scene().unwrap();
    let engine = engine_for(&scene);
    let assets = r8_assets(&engine);
    let renderer = Renderer::new(engine.asperity_context().unwrap(), shaders());
    let with_mesh = |mesh: HostMesh| HostResources::new().mesh("cube", mesh);
    let mut no_uv = assets.mesh();
    no_uv.layout.uv = None;
    let m = refusal(&renderer, &engine, &scene, &with_mesh(no_uv));
    assert!(
        m.contains("host mesh 'cube': no uv") && m.contains("HostVertexLayout::uv"),
        "{m}"
    );
    let mut short = assets.mesh();
    short.vertex_buffers[0].stride = 28;
    let m = refusal(&renderer, &engine, &scene, &with_mesh(short));
    assert!(
        m.contains("vertex attribute uv") && m.contains("ends at byte 32, past the stride 28"),
        "{m}"
    );
    let mut wrong_count = assets.mesh();
    wrong_count.index_count = 30;
    let m = refusal(&renderer, &engine, &scene, &with_mesh(wrong_count));
    assert!(m.contains("CPU copy of it has 24 and 36"), "{m}");
    let tess = host_mesh::scene_for("tess-displacement").unwrap();
    let m = refusal(&renderer, &engine, &tess, &with_mesh(assets.mesh()));
    assert!(
        m.contains("technique 'tess-displacement' draws asperity's own tessellated patches"),
        "{m}"
    );
    let maps = |texture: HostTexture| {
        HostResources::new().maps(
            "tiles",
            HostMaps {
                height: Some(texture),
                albedo: None,
            },
        )
    };
    let m = refusal(
        &renderer,
        &engine,
        &scene,
        &maps(assets.height(vk::Format::R8G8B8A8_UNORM)),
    );
    assert!(
        m.contains("materials.tiles: the host's height map has format R8G8B8A8_UNORM; expected one of R8_UNORM, R16_UNORM, R16_SFLOAT, R32_SFLOAT"),
        "{m}"
    );
    let mut small = assets.height(vk::Format::R8_UNORM);
    small.width = 32;
    let m = refusal(&renderer, &engine, &scene, &maps(small));
    assert!(m.contains("is 32x64, but the material's CPU copy"), "{m}");
    drop(renderer);
    assets.destroy(&engine).unwrap();
    drop(engine);
    assert_no_validation_messages();
}

#[test]
fn a_host_mesh_scene_allocates_and_waits_for_nothing_per_frame_after_the_first() {
    let scene = host_mesh::scene().unwrap();
    let mut engine = engine_for(&scene);
    let assets = r8_assets(&engine);
    let ctx = engine.asperity_context().unwrap();
    let renderer = Renderer::new(ctx.clone(), shaders());
    let (prepared, _) = prepare_host(&renderer, &engine, &scene, &assets.resources()).unwrap();
    let (view, projection) = host_mesh::camera_matrices(&scene);
    engine.frame(&prepared, view, projection).unwrap();
    let (made, submitted, first) = (
        ctx.allocations_made(),
        ctx.submissions(),
        engine.live_allocations(),
    );
    for f in 1..60 {
        let turn = Mat4::from_axis_angle(Vec3::Y, f as f32 * 1f32.to_radians());
        engine.frame(&prepared, view * turn, projection).unwrap();
    }
    engine.wait_idle().unwrap();
    println!(
        "host mesh: after frame 1: {made} asperity allocations, {} live ({} bytes); after frame 60: {} made, {:?} live; asperity submissions {submitted} -> {}",
        first.0,
        first.1,
        ctx.allocations_made(),
        engine.live_allocations(),
        ctx.submissions()
    );
    assert_eq!(ctx.allocations_made(), made, "asperity allocated per frame");
    assert_eq!(engine.live_allocations(), first, "live allocations changed");
    assert_eq!(ctx.submissions(), submitted, "asperity submitted per frame");
    drop(prepared);
    drop(renderer);
    drop(ctx);
    assets.destroy(&engine).unwrap();
    drop(engine);
    assert_no_validation_messages();
}

/// A UV sphere of radius `r` with `nu x nv` quads (`2 nu nv` triangles),
/// as a host keeps it: positions, normals, uvs, indices.
#[allow(clippy::type_complexity)]
fn sphere_arrays(
    r: f32,
    nu: u32,
    nv: u32,
) -> (Vec<[f32; 3]>, Vec<[f32; 3]>, Vec<[f32; 2]>, Vec<u32>) {
    let (mut p, mut n, mut uv, mut idx) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for j in 0..=nv {
        for i in 0..=nu {
            let (u, v) = (i as f32 / nu as f32, j as f32 / nv as f32);
            let (phi, theta) = (u * std::f32::consts::TAU, (v - 0.5) * std::f32::consts::PI);
            let d = [
                theta.cos() * phi.cos(),
                theta.sin(),
                -theta.cos() * phi.sin(),
            ];
            p.push(d.map(|c| c * r));
            n.push(d);
            uv.push([u, v]);
        }
    }
    for j in 0..nv {
        for i in 0..nu {
            let a = j * (nu + 1) + i;
            let (b, c, d) = (a + 1, a + nu + 2, a + nu + 1);
            idx.extend([a, b, c, a, c, d]);
        }
    }
    (p, n, uv, idx)
}

#[test]
fn the_per_mesh_precompute_fits_a_spheres_curvature_and_its_cost_is_printed_per_ten_thousand_triangles()
 {
    let (r, nu, nv) = (0.8f32, 100, 50);
    let (p, n, uv, idx) = sphere_arrays(r, nu, nv);
    let triangles = idx.len() / 3;
    let runs = 5;
    let start = std::time::Instant::now();
    let mut base = None;
    for _ in 0..runs {
        base = Some(MeshBase::from_arrays("sphere", &p, &n, &uv, None, &idx).unwrap());
    }
    let ms = start.elapsed().as_secs_f64() * 1e3 / f64::from(runs);
    let base = base.unwrap();
    let (lo, hi) = base.curvature_range();
    // Away from the poles (whose fans fit worse) the fit is 1/r.
    let mid: Vec<f64> = base
        .shape
        .iter()
        .zip(&base.positions)
        .filter(|(_, q)| q.y.abs() < 0.5 * f64::from(r))
        .map(|(s, _)| 0.5 * (s[0] + s[2]))
        .collect();
    let worst = mid
        .iter()
        .map(|k| (k * f64::from(r) - 1.0).abs())
        .fold(0.0f64, f64::max);
    println!(
        "precompute (MeshBase::from_arrays: MikkTSpace, uv Jacobians, curvature fit) on {} vertices, {triangles} triangles: {ms:.2} ms, {:.2} ms per 10k triangles; curvature range {lo:.4}..{hi:.4}, mid-latitude mean curvature within {:.2}% of 1/r",
        p.len(),
        ms * 1e4 / triangles as f64,
        worst * 100.0
    );
    assert_eq!(triangles, 10_000);
    assert_eq!(base.positions.len(), p.len());
    assert!(worst < 0.02, "mean curvature off 1/r by {worst}");
}
