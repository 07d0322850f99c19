//! Shadows cast through a host's depth-only pass (src/render/host_depth.rs),
//! received without a shading hook: bricks-plane seen at 30 degrees with a
//! directional light at 35 degrees of elevation. `HostScene::record_depth`
//! renders the light's shadow map (`directional_shadow_camera`: orthographic,
//! SHADOW_MAP x SHADOW_MAP D32_SFLOAT, no polygon bias) and it is read back; every pixel the exact
//! truth covers projects the truth's own landed point (world space) into
//! the map, is shadowed where its light depth lies more than RECEIVER_BIAS
//! behind the map's nearest texel, and is compared with the truth's shadow
//! mask (`TruthOptions::shadows`: the exact light ray against the exact
//! relief). This is what a hook sampling the host's shadow map at the
//! landed position sees. pom with depth offset and tess-displacement cast
//! the relief and agree on all but a few per cent of the pixels; normal
//! mapping casts the base plane, which shadows everything below the brick
//! tops, and disagrees on many more. `shadow_gap_figure` (ignored: it
//! writes docs/results/shadow-gap.png) draws the same verdicts as a figure.
//!
//! Validation is on; any message fails.

mod support;

use asperity::glam::{DVec3, Mat4, Vec3};
use asperity::gpu::{
    ClearValue, Format, Image, ImageDesc, ImageLayout, ImageUsage, RenderTarget, RenderingDesc,
};
use asperity::prelude::{FrameInputs, HostDepthTarget, HostPass, HostTarget, vk};
use asperity::reference::truth::GroundTruth;
use asperity::render::host_depth::directional_shadow_camera;
use asperity::render::renderer::Renderer;
use asperity::scene::desc::LoadedScene;
use support::{context, scratch, shaders, shipped_as, truth};

/// The shadow map's side, texels.
const SHADOW_MAP: u32 = 1024;
/// The radius of the light's orthographic frustum around the plane's
/// centre, world units (the 2 x 2 plane's corners lie within sqrt 2).
const LIGHT_RADIUS: f32 = 1.5;
/// The receiver's bias along the light, world units: 1.5 shadow-map
/// texels of ground at 35 degrees (a texel's depth step on the flat base is
/// texel / tan 35 = 0.0042).
const RECEIVER_BIAS: f64 = 0.006;
/// The light's elevation and azimuth (the scene's own light's azimuth).
const ELEVATION_DEG: f64 = 35.0;

fn light_direction() -> DVec3 {
    let az = 0.3f64.atan2(0.5);
    let el = ELEVATION_DEG.to_radians();
    DVec3::new(el.cos() * az.cos(), el.sin(), el.cos() * az.sin())
}

/// bricks-plane at 30 degrees, 128 x 128, drawn with `technique` and
/// `extra`, its one light moved to 35 degrees of elevation.
fn scene(technique: &str, extra: &[&str]) -> LoadedScene {
    let d = light_direction();
    let light = format!("lights.0.direction=[{},{},{}]", d.x, d.y, d.z);
    let mut overrides = vec!["camera.elevation_deg=30", light.as_str()];
    overrides.extend_from_slice(extra);
    shipped_as("bricks-plane", technique, 128, &overrides)
}

/// The light's view and orthographic projection.
fn light_camera() -> (Mat4, Mat4) {
    directional_shadow_camera(light_direction().as_vec3(), Vec3::ZERO, LIGHT_RADIUS)
}

/// Frame 0 of the light's view into a `side` x `side` map, dynamic rendering.
fn light_inputs(side: f32) -> FrameInputs {
    FrameInputs::full(light_camera(), (side, side), 0, HostPass::Dynamic)
}

/// The scene's shadow map through `HostScene::record_depth`, row-major
/// depths in 0..1.
fn shadow_map(renderer: &Renderer, scene: &LoadedScene) -> Vec<f32> {
    let ctx = renderer.context();
    let host = HostTarget::new(vk::Format::B8G8R8A8_SRGB, vk::Format::D32_SFLOAT);
    let (mut prepared, _) = renderer.prepare_for_host(scene, &host).unwrap();
    renderer
        .prepare_depth(&mut prepared, &HostDepthTarget::new(vk::Format::D32_SFLOAT))
        .unwrap();
    let depth = Image::new(
        ctx,
        &ImageDesc::new_2d(Format::D32Float, SHADOW_MAP, SHADOW_MAP)
            .usage(ImageUsage::DEPTH_ATTACHMENT | ImageUsage::TRANSFER_SRC)
            .name("shadow map"),
    )
    .unwrap();
    let mut cmds = ctx.commands().unwrap();
    cmds.transition(&depth, ImageLayout::Undefined, ImageLayout::DepthAttachment);
    cmds.begin_rendering(&RenderingDesc {
        color: vec![],
        depth: Some(RenderTarget {
            image: &depth,
            clear: ClearValue::Depth(1.0),
        }),
        width: SHADOW_MAP,
        height: SHADOW_MAP,
    });
    let inputs = light_inputs(SHADOW_MAP as f32);
    // SAFETY: asperity's own command buffer, recording, inside dynamic
    // rendering with a D32_SFLOAT depth attachment alone; nothing in flight.
    unsafe { prepared.record_depth(cmds.raw(), &inputs) }.unwrap();
    cmds.end_rendering();
    ctx.submit_and_wait(cmds).unwrap();
    let bytes = ctx
        .read_image(&depth, ImageLayout::DepthAttachment)
        .unwrap();
    bytes
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect()
}

/// Whether the world point `p` is in the map's shadow: its light depth
/// more than RECEIVER_BIAS behind the nearest texel's.
fn in_shadow(map: &[f32], p: DVec3) -> bool {
    let (view, projection) = light_camera();
    let c = (projection * view).as_dmat4() * p.extend(1.0);
    let ndc = c.truncate() / c.w;
    let n = SHADOW_MAP as f64;
    let (x, y) = ((ndc.x * 0.5 + 0.5) * n, (ndc.y * 0.5 + 0.5) * n);
    if !(0.0..n).contains(&x) || !(0.0..n).contains(&y) {
        return false;
    }
    let stored = map[y as usize * SHADOW_MAP as usize + x as usize] as f64;
    let bias = RECEIVER_BIAS / (2.0 * LIGHT_RADIUS as f64);
    ndc.z > stored + bias
}

/// Per pixel of the truth (row-major; `None` where it covers nothing): the
/// truth's shadow bit of light 0 and the map's verdict at the truth's own
/// landed point.
fn verdicts(gt: &GroundTruth, map: &[f32]) -> Vec<Option<(bool, bool)>> {
    gt.pixels
        .iter()
        .map(|px| {
            px.as_ref()
                .map(|p| (p.shadow_mask & 1 == 1, in_shadow(map, p.sample.position)))
        })
        .collect()
}

/// Covered pixels of the truth, and those whose map shadow disagrees with
/// the truth's shadow bit of light 0.
fn disagreement(gt: &GroundTruth, map: &[f32]) -> (usize, usize) {
    let v: Vec<(bool, bool)> = verdicts(gt, map).into_iter().flatten().collect();
    let wrong = v.iter().filter(|(truth, map)| truth != map).count();
    (wrong, v.len())
}

/// One renderer (one shader compiler and pipeline cache) draws every map
/// and the refusals.
#[test]
fn a_shadow_map_from_record_depth_holds_the_relief_the_truth_shadows_with() {
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    let cache = scratch("shadows-truth");
    // One truth: the geometry and the shadows do not depend on the technique.
    let gt = truth(&scene("normal", &[]), &cache, true);
    let shadowed = gt
        .pixels
        .iter()
        .flatten()
        .filter(|p| p.shadow_mask & 1 == 1)
        .count();
    let mut fractions = Vec::new();
    for (technique, extra) in [
        ("pom", &["pom.depth_offset=true"][..]),
        ("tess-displacement", &[][..]),
        ("normal", &[][..]),
    ] {
        let map = shadow_map(&renderer, &scene(technique, extra));
        let (wrong, covered) = disagreement(&gt, &map);
        let f = wrong as f64 / covered as f64;
        eprintln!(
            "{technique}: {wrong} of {covered} covered pixels disagree with the truth's shadow ({:.2} %; the truth shadows {shadowed})",
            100.0 * f
        );
        fractions.push(f);
    }
    // The truth has shadows to agree with: the bricks shade the mortar.
    assert!(
        shadowed > gt.pixels.iter().flatten().count() / 20,
        "{shadowed}"
    );
    assert!(fractions[0] <= 0.02, "pom: {:.4}", fractions[0]);
    assert!(
        fractions[1] <= 0.02,
        "tess-displacement: {:.4}",
        fractions[1]
    );
    // The base plane casts everything below the brick tops into shadow.
    assert!(
        fractions[2] > 3.0 * fractions[0].max(fractions[1]).max(0.01),
        "normal mapping {:.4} against {:.4} / {:.4}",
        fractions[2],
        fractions[0],
        fractions[1]
    );
    record_depth_before_prepare_depth_or_in_another_pass_is_refused_in_one_line(&renderer);
    let report = ctx.validation_report();
    assert_eq!(
        (report.errors, report.warnings),
        (0, 0),
        "validation messages:\n{}",
        report.messages.join("\n")
    );
}

/// tess-displacement's culling in the depth-only pass (main.tesc: under
/// the light's orthographic projection the frustum tests alone, the
/// patches' own height range included) leaves the shadow map bit for bit
/// as it is without culling: 8-texel error-mode quads on the plane made
/// 4 x 4 (one tile), so its outer half lies outside the light's frustum.
#[test]
fn tessellation_culling_leaves_the_shadow_map_unchanged() {
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    let map = |cull: bool| {
        let cull = format!("tess-displacement.cull={cull}");
        let extra = [
            "objects.0.surface.size=[4.0,4.0]",
            "objects.0.surface.tile=[1.0,1.0]",
            "tess-displacement.mode=\"error\"",
            "tess-displacement.domain=\"quads\"",
            "tess-displacement.patch_texels=8.0",
            "tess-displacement.max_error_px=1.0",
            cull.as_str(),
        ];
        shadow_map(&renderer, &scene("tess-displacement", &extra))
    };
    let (on, off) = (map(true), map(false));
    let covered = off.iter().filter(|d| **d < 1.0).count();
    let differ = on
        .iter()
        .zip(&off)
        .filter(|(a, b)| a.to_bits() != b.to_bits())
        .count();
    eprintln!(
        "{covered} of {} map texels covered, {differ} differ",
        off.len()
    );
    // The plane fills the light's frustum.
    assert!(covered > off.len() / 2, "{covered}");
    assert_eq!(differ, 0, "culling changed {differ} shadow-map texels");
    let report = ctx.validation_report();
    assert_eq!(
        report.errors,
        0,
        "validation errors:\n{}",
        report.messages.join("\n")
    );
}

/// The figure's colours: agree lit, agree shadowed, the map shadows what
/// the truth lights, the map lights what the truth shadows, no relief.
const AGREE_LIT: [u8; 4] = [214, 214, 206, 255];
const AGREE_SHADOW: [u8; 4] = [70, 70, 78, 255];
const MAP_ONLY: [u8; 4] = [222, 60, 40, 255];
const TRUTH_ONLY: [u8; 4] = [40, 110, 230, 255];
const NONE: [u8; 4] = [255, 255, 255, 255];
/// Each panel pixel drawn SCALE x SCALE, GAP white pixels between panels.
const SCALE: u32 = 2;
const GAP: u32 = 8;

/// docs/results/shadow-gap.png: for pom with depth offset (left) and normal
/// mapping (right), each covered pixel of the truth coloured by whether the
/// shadow map's verdict at the truth's landed point agrees with the truth's
/// shadow mask (the masks the test above counts). Writes the figure into
/// the source tree, so it runs only when asked:
/// `cargo nextest run --release --test shadows -E 'test(shadow_gap_figure)' --run-ignored only --no-capture`.
#[test]
#[ignore = "writes docs/results/shadow-gap.png"]
fn shadow_gap_figure() {
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    let cache = scratch("shadows-figure");
    let gt = truth(&scene("normal", &[]), &cache, true);
    let panels: Vec<Vec<Option<(bool, bool)>>> =
        [("pom", &["pom.depth_offset=true"][..]), ("normal", &[][..])]
            .iter()
            .map(|(technique, extra)| {
                verdicts(&gt, &shadow_map(&renderer, &scene(technique, extra)))
            })
            .collect();
    let (w, h) = (gt.width, gt.height);
    let n = panels.len() as u32;
    let mut image = asperity::image::RgbaImage::from_pixel(
        n * w * SCALE + (n - 1) * GAP,
        h * SCALE,
        asperity::image::Rgba(NONE),
    );
    let mut map_only = Vec::new();
    for (i, panel) in panels.iter().enumerate() {
        let x0 = i as u32 * (w * SCALE + GAP);
        let mut counts = [0usize; 4];
        for (k, v) in panel.iter().enumerate() {
            let (colour, class) = match *v {
                None => continue,
                Some((false, false)) => (AGREE_LIT, 0),
                Some((true, true)) => (AGREE_SHADOW, 1),
                Some((false, true)) => (MAP_ONLY, 2),
                Some((true, false)) => (TRUTH_ONLY, 3),
            };
            counts[class] += 1;
            let (x, y) = (k as u32 % w, k as u32 / w);
            for (dx, dy) in (0..SCALE).flat_map(|dx| (0..SCALE).map(move |dy| (dx, dy))) {
                image.put_pixel(
                    x0 + x * SCALE + dx,
                    y * SCALE + dy,
                    asperity::image::Rgba(colour),
                );
            }
        }
        eprintln!(
            "panel {i}: agree lit {}, agree shadowed {}, the map shadows what the truth lights {}, the map lights what the truth shadows {}",
            counts[0], counts[1], counts[2], counts[3]
        );
        map_only.push(counts[2]);
    }
    // The figure shows the gap it is for: normal mapping's base plane
    // shadows far more of what the truth lights than pom does.
    assert!(
        map_only[1] > 3 * map_only[0].max(50),
        "normal {} against pom {}",
        map_only[1],
        map_only[0]
    );
    let out = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/results/shadow-gap.png");
    asperity::io::write_png_atomic(&out, &image).unwrap();
    support::assert_clean(&ctx);
}

/// The depth pass refuses in one line what it cannot record (run by the
/// test above, on its renderer).
fn record_depth_before_prepare_depth_or_in_another_pass_is_refused_in_one_line(
    renderer: &Renderer,
) {
    let ctx = renderer.context();
    let scene = scene("pom", &[]);
    let host = HostTarget::new(vk::Format::B8G8R8A8_SRGB, vk::Format::D32_SFLOAT);
    let (mut prepared, _) = renderer.prepare_for_host(&scene, &host).unwrap();
    let inputs = light_inputs(64.0);
    let cmds = ctx.commands().unwrap();
    // SAFETY: refused before anything is recorded.
    let early = unsafe { prepared.record_depth(cmds.raw(), &inputs) }.unwrap_err();
    assert!(
        early.to_string().contains("prepare_depth") && !early.to_string().contains('\n'),
        "{early}"
    );
    let bad = renderer
        .prepare_depth(
            &mut prepared,
            &HostDepthTarget::new(vk::Format::R8G8B8A8_UNORM),
        )
        .unwrap_err()
        .to_string();
    assert!(
        bad.contains("R8G8B8A8_UNORM") && bad.contains("D32_SFLOAT"),
        "{bad}"
    );
    let nan = renderer
        .prepare_depth(
            &mut prepared,
            &HostDepthTarget::new(vk::Format::D16_UNORM).depth_bias(f32::NAN, 1.0),
        )
        .unwrap_err()
        .to_string();
    assert!(nan.contains("depth_bias"), "{nan}");
    renderer
        .prepare_depth(&mut prepared, &HostDepthTarget::new(vk::Format::D16_UNORM))
        .unwrap();
    let other = FrameInputs {
        pass: HostPass::RenderPass {
            render_pass: vk::RenderPass::null(),
            subpass: 0,
        },
        ..inputs
    };
    // SAFETY: refused before anything is recorded.
    let wrong = unsafe { prepared.record_depth(cmds.raw(), &other) }.unwrap_err();
    assert!(
        wrong.to_string().contains("HostDepthTarget::pass"),
        "{wrong}"
    );
    drop(cmds);
}
