//! The ground truth and the error metrics, checked against closed
//! forms and against the GPU where the two must agree:
//!
//! - a constant and a linear-ramp height map on a plane land where the
//!   analytic ray/plane intersection says, to 1e-9 in uv;
//! - at s = 0 the truth and `pixel-lit` agree to 1 LSB (camera, pixel
//!   centres, BRDF, sRGB encode, albedo decode and bilinear sampling);
//! - `bump` and `normal` land exactly at s = 0, and at s > 0 their uv error
//!   (the parallax they ignore) grows as the camera's elevation falls;
//! - a sphere's traced silhouette matches the analytic limb;
//! - the disk cache hits on the same resolved scene only, whatever the
//!   technique;
//! - `asperity accuracy --json` prints the stable keys.
//!
//! Every render runs under the validation layer, at 128x128 or smaller; each
//! truth uses a scratch cache folder.

mod support;

use asperity::accuracy::{Accuracy, AccuracyOptions, measure};
use asperity::metrics::geometry::status;
use asperity::reference::truth::{GroundTruth, TruthOptions};
use asperity::render::renderer::Renderer;
use asperity::scene::camera::{Camera, Ray};
use asperity::scene::desc::LoadedScene;
use asperity::scene::maps::material_height;
use asperity::surface::TexelSource;
use glam::{DVec2, DVec3};
use std::path::Path;
use support::{assert_clean, context, scene_path, scratch, shaders, shipped, truth};

fn inline(name: &str, text: &str) -> LoadedScene {
    support::inline(name, text, &[], Path::new("."))
}

fn with_technique(scene: &LoadedScene, technique: &str) -> LoadedScene {
    let mut s = scene.clone();
    for m in s.desc.materials.values_mut() {
        m.technique = technique.to_string();
    }
    s
}

fn accuracy(renderer: &Renderer, scene: &LoadedScene, cache: &Path) -> Accuracy {
    measure(
        renderer,
        scene,
        &AccuracyOptions {
            truth: TruthOptions {
                cache_dir: Some(cache.to_path_buf()),
                ..TruthOptions::default()
            },
            timed_frames: 0,
        },
    )
    .unwrap_or_else(|e| panic!("{}: {e}", scene.file.display()))
}

/// World point to unwrapped uv on the default plane (`eval`'s inverse:
/// `x = (u / tile - 0.5) size`, `z = -(v / tile - 0.5) size`).
fn plane_uv(p: DVec3, size: DVec2, tile: DVec2) -> DVec2 {
    DVec2::new((p.x / size.x + 0.5) * tile.x, (0.5 - p.z / size.y) * tile.y)
}

// ---------------------------------------------------------------------------
// Closed forms
// ---------------------------------------------------------------------------

/// A flat plane shifted by `s (h - z0)`, `h` constant: every landed uv is the
/// analytic ray/plane hit.
#[test]
fn constant_height_lands_on_the_shifted_plane_to_1e_9_in_uv() {
    let scene = inline(
        "constant",
        r#"
[image]
size = [96, 96]

[camera]
kind = "orbit"
elevation_deg = 35
azimuth_deg = 25
distance = 2.8

[[lights]]
kind = "directional"
direction = [0.3, 0.8, 0.2]

[materials.m]
technique = "pixel-lit"
height = { kind = "constant", size = 32, value = 0.3 }
height_scale = 0.25
z0 = 0.6

[[objects]]
surface = { kind = "plane", size = [2.0, 2.0], tile = [2.0, 3.0] }
material = "m"
"#,
    );
    let m = &scene.desc.materials["m"];
    let map = material_height(&scene, "m", m).unwrap().unwrap();
    let h = map.fetch(0, 0);
    let level = m.height_scale * (h - m.z0);
    let (size, tile) = (DVec2::new(2.0, 2.0), DVec2::new(2.0, 3.0));
    let camera = asperity::scene::camera(&scene.desc);
    let gt = truth(&scene, &scratch("acc-constant"), false);
    let analytic = |ray: &Ray| -> Option<(f64, DVec2)> {
        let t = (level - ray.origin.y) / ray.dir.y;
        let uv = plane_uv(ray.at(t), size, tile);
        let inside = uv.x >= 0.0 && uv.x <= tile.x && uv.y >= 0.0 && uv.y <= tile.y;
        (t > 0.0 && inside).then_some((t, uv))
    };
    let report = closed_form_errors(&camera, &gt, analytic, tile);
    println!("constant h = {h}, plane at y = {level}: {report:?}");
    // Measured: uv 1.8e-15, distance 1.3e-15 on 4506 hits, no disagreement.
    assert!(report.hits > 4000, "{report:?}");
    assert!(report.max_uv < 1e-9, "{report:?}");
    assert!(report.max_distance < 1e-9, "{report:?}");
    assert_eq!(report.disagreements_inside, 0, "{report:?}");
}

/// A clamped ramp: `h` linear in u between the first and last texel centres
/// (the 16-bit texels are chosen to be exactly linear), flat beyond. The hit
/// is the nearest of the three plane pieces, each solved in closed form.
#[test]
fn clamped_ramp_lands_on_the_analytic_incline_to_1e_9_in_uv() {
    const W: u32 = 64;
    // Texel i = 16640 + 512 i exactly (of 65535): from + (to - from) u at the
    // centres u = (i + 0.5) / 64 with from = 16384 / 65535 and to = 49152 / 65535.
    let (from, to) = (16384.0 / 65535.0, 49152.0 / 65535.0);
    let text = format!(
        r#"
[image]
size = [96, 96]

[camera]
kind = "orbit"
elevation_deg = 30
azimuth_deg = 60
distance = 2.8

[[lights]]
kind = "directional"
direction = [0.3, 0.8, 0.2]

[materials.m]
technique = "pixel-lit"
height = {{ kind = "ramp", size = [{W}, 8], from = {from:?}, to = {to:?} }}
height_scale = 0.3
address = "clamp"

[[objects]]
surface = {{ kind = "plane", size = [2.0, 2.0] }}
material = "m"
"#
    );
    let scene = inline("ramp", &text);
    let m = &scene.desc.materials["m"];
    let map = material_height(&scene, "m", m).unwrap().unwrap();
    for j in 0..map.height() {
        for i in 0..W {
            assert_eq!(map.texels()[(j * W + i) as usize], 16640 + 512 * i as u16);
        }
    }
    let (h0, h1) = (map.fetch(0, 0), map.fetch(W - 1, 0));
    let (c0, c1) = (0.5 / W as f64, (W as f64 - 0.5) / W as f64);
    let slope = (h1 - h0) / (c1 - c0);
    let (s, z0) = (m.height_scale, m.z0);
    let (size, tile) = (DVec2::new(2.0, 2.0), DVec2::ONE);
    // Pieces: (u range, h at the range start, dh/du).
    let pieces = [
        (f64::NEG_INFINITY, c0, h0, 0.0),
        (c0, c1, h0, slope),
        (c1, f64::INFINITY, h1, 0.0),
    ];
    let analytic = |ray: &Ray| -> Option<(f64, DVec2)> {
        let u_origin = plane_uv(ray.origin, size, tile).x;
        // u along the ray: u_origin + t du_dt; y = s (h_a + k (u - u_a) - z0).
        let du_dt = ray.dir.x / size.x * tile.x;
        let mut best: Option<(f64, DVec2)> = None;
        for (lo, hi, h_a, k) in pieces {
            let u_a = if lo.is_finite() { lo } else { 0.0 };
            let rhs = s * (h_a + k * (u_origin - u_a) - z0) - ray.origin.y;
            let denom = ray.dir.y - s * k * du_dt;
            let t = rhs / denom;
            let uv = plane_uv(ray.at(t), size, tile);
            let on_piece = uv.x >= lo && uv.x <= hi;
            let inside = uv.x >= 0.0 && uv.x <= 1.0 && uv.y >= 0.0 && uv.y <= 1.0;
            if t > 0.0 && on_piece && inside && best.is_none_or(|b| t < b.0) {
                best = Some((t, uv));
            }
        }
        best
    };
    let camera = asperity::scene::camera(&scene.desc);
    let gt = truth(&scene, &scratch("acc-ramp"), false);
    let report = closed_form_errors(&camera, &gt, analytic, tile);
    let on_slope = gt
        .pixels
        .iter()
        .flatten()
        .filter(|p| p.sample.uv.x > c0 && p.sample.uv.x < c1)
        .count();
    println!("ramp h {h0}..{h1}, slope {slope}/uv: {report:?}, {on_slope} hits on the incline");
    // Measured: uv 4.4e-16, distance 2.2e-15 on 3771 hits (3703 on the
    // incline), no disagreement.
    assert!(report.hits > 3000 && on_slope > 3000, "{report:?}");
    assert!(report.max_uv < 1e-9, "{report:?}");
    assert!(report.max_distance < 1e-9, "{report:?}");
    assert_eq!(report.disagreements_inside, 0, "{report:?}");
}

#[derive(Debug, Default)]
struct ClosedForm {
    hits: usize,
    max_uv: f64,
    max_distance: f64,
    /// Pixels where exactly one of truth and closed form hits, the analytic
    /// hit (if any) farther than 1e-7 in uv from the plane's edge.
    disagreements_inside: usize,
    /// The same within 1e-7 of the edge (a tie on the boundary).
    disagreements_on_edge: usize,
}

fn closed_form_errors(
    camera: &Camera,
    gt: &GroundTruth,
    analytic: impl Fn(&Ray) -> Option<(f64, DVec2)>,
    tile: DVec2,
) -> ClosedForm {
    let mut r = ClosedForm::default();
    for y in 0..camera.height {
        for x in 0..camera.width {
            let ray = camera.pixel_ray(x, y);
            let got = gt.pixels[(y * camera.width + x) as usize];
            match (got, analytic(&ray)) {
                (Some(p), Some((t, uv))) => {
                    r.hits += 1;
                    r.max_uv = r.max_uv.max((p.sample.uv - uv).abs().max_element());
                    r.max_distance = r.max_distance.max((p.sample.distance - t).abs());
                }
                (None, None) => {}
                (_, hit) => {
                    let edge = hit.is_some_and(|(_, uv)| {
                        uv.min_element() < 1e-7 || (tile - uv).min_element() < 1e-7
                    });
                    if edge
                        || hit.is_none()
                            && got.is_some_and(|p| {
                                let uv = p.sample.uv;
                                uv.min_element() < 1e-7 || (tile - uv).min_element() < 1e-7
                            })
                    {
                        r.disagreements_on_edge += 1;
                    } else {
                        r.disagreements_inside += 1;
                    }
                }
            }
        }
    }
    r
}

// ---------------------------------------------------------------------------
// Parity with pixel-lit at s = 0
// ---------------------------------------------------------------------------

/// Whether the flat 2x2 plane at y = 0 covers the point at pixel coordinates
/// (`px`, `py`).
fn covers_flat_plane(camera: &Camera, px: f64, py: f64) -> bool {
    let ray = camera.ray_at(px, py);
    let t = -ray.origin.y / ray.dir.y;
    let p = ray.at(t);
    t > 0.0 && p.x.abs() <= 1.0 && p.z.abs() <= 1.0
}

/// Pixels whose centre is within `delta` pixels of the flat plane's
/// silhouette: the four corners of a `2 delta` square about the centre do not
/// agree on coverage.
fn on_silhouette(camera: &Camera, x: u32, y: u32, delta: f64) -> bool {
    let (cx, cy) = (x as f64 + 0.5, y as f64 + 0.5);
    let corners = [(-1.0, -1.0), (1.0, -1.0), (-1.0, 1.0), (1.0, 1.0)]
        .map(|(dx, dy)| covers_flat_plane(camera, cx + dx * delta, cy + dy * delta));
    corners.iter().any(|c| *c != corners[0])
}

/// Pixels where exactly one of the truth and the technique covers the flat
/// plane: (raster ties within 1/256 pixel of its silhouette, the others).
fn coverage_disagreements(acc: &Accuracy) -> (usize, usize) {
    let camera = &acc.render.camera;
    let landed = acc.render.landed.as_ref().expect("analysis target");
    let (mut ties, mut far) = (0, 0);
    for y in 0..camera.height {
        for x in 0..camera.width {
            let i = (y * camera.width + x) as usize;
            let gpu_hit = status::is_hit(landed[i][3].round() as u32);
            if gpu_hit != acc.truth.pixels[i].is_some() {
                // lavapipe snaps vertices to 1/256 pixel.
                if on_silhouette(camera, x, y, 1.0 / 256.0) {
                    ties += 1;
                } else {
                    far += 1;
                }
            }
        }
    }
    (ties, far)
}

#[test]
fn truth_at_zero_height_scale_matches_pixel_lit_to_one_lsb() {
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    let cache = scratch("acc-parity");
    // The bricks plane (constant albedo, repeat) and the brick photo (albedo
    // map, clamp), both a 2x2 plane at the origin.
    for name in ["bricks-plane", "brick-photo"] {
        let scene = with_technique(
            &shipped(name, &["height_scale=0", "image.size=[128,128]"]),
            "pixel-lit",
        );
        let acc = accuracy(&renderer, &scene, &cache);
        let camera = &acc.render.camera;
        let landed = acc.render.landed.as_ref().expect("analysis target");
        let (ties, far) = coverage_disagreements(&acc);
        let (mut covered, mut one_lsb, mut max_lsb) = (0usize, 0usize, 0i32);
        for y in 0..camera.height {
            for x in 0..camera.width {
                let i = (y * camera.width + x) as usize;
                let gpu_hit = status::is_hit(landed[i][3].round() as u32);
                if gpu_hit != acc.truth.pixels[i].is_some() {
                    continue;
                }
                covered += gpu_hit as usize;
                let (a, b) = (
                    acc.truth.color.get_pixel(x, y),
                    acc.render.color.get_pixel(x, y),
                );
                for c in 0..3 {
                    let d = (a.0[c] as i32 - b.0[c] as i32).abs();
                    max_lsb = max_lsb.max(d);
                    one_lsb += (d == 1) as usize;
                }
            }
        }
        let r = &acc.report;
        println!(
            "{name}: {covered} covered, max {max_lsb} LSB where coverage agrees, {one_lsb} \
             channels off by 1; {ties} silhouette ties, {far} other coverage disagreements; \
             FLIP mean {:.2e} p99 {:.2e}, PSNR {:?}",
            r.flip.mean, r.flip.p99, r.psnr
        );
        assert!(covered > 8000, "{name}: {covered} pixels covered");
        // Measured: bricks-plane 0 LSB everywhere (FLIP 0); brick-photo 1 LSB
        // on 3 channels of 36k (f32 rounding next to a quantisation step),
        // FLIP mean 3.0e-4 (mostly its two silhouette ties).
        assert!(max_lsb <= 1, "{name}: {max_lsb} LSB");
        assert!(
            one_lsb * 1000 <= covered * 3,
            "{name}: {one_lsb} channels off by 1"
        );
        assert_eq!(
            far, 0,
            "{name}: coverage disagrees away from the silhouette"
        );
        assert!(ties <= 4, "{name}: {ties} silhouette ties");
        assert!(r.flip.mean < 1e-3, "{name}: FLIP mean {}", r.flip.mean);
    }
    assert_clean(&ctx);
}

// ---------------------------------------------------------------------------
// bump and normal: exact at s = 0, parallax at s > 0
// ---------------------------------------------------------------------------

#[test]
fn bump_and_normal_land_exactly_at_s_0_and_their_parallax_grows_as_elevation_falls() {
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    let cache = scratch("acc-parallax");
    for technique in ["bump", "normal"] {
        let flat = with_technique(
            &shipped("bricks-plane", &["height_scale=0", "image.size=[96,96]"]),
            technique,
        );
        let acc = accuracy(&renderer, &flat, &cache);
        let r = &acc.report;
        println!(
            "{technique} s = 0: uv texels {:?}, pixels {:?}, hit/miss {}",
            r.uv_error_texels, r.uv_error_pixels, r.hit_miss_disagreement
        );
        // "uv error 0" in f32: uv reaches 2 (tile 2) over 256 texels per uv,
        // so one ulp of uv is 2.4e-7 x 256 = 6.1e-5 texels. Measured at 96x96:
        // p99 1.1e-4 texels (1.8 ulp); max 1.0e-3 texels where a pixel spans
        // ~10 texels, which reprojects to 8.7e-5 pixels (f32 barycentrics).
        let ulp = f32::EPSILON as f64 * 2.0 * 256.0;
        assert!(r.uv_error_texels.count > 5000);
        assert!(
            r.uv_error_texels.p99.unwrap() <= 4.0 * ulp,
            "{:?}",
            r.uv_error_texels
        );
        assert!(
            r.uv_error_pixels.max.unwrap() <= 1e-3,
            "{:?}",
            r.uv_error_pixels
        );
        // Hit/miss: measured 1 pixel of 5993 at 96x96 (0 at 128x128), a
        // raster tie within 1/256 pixel of the plane's edge; nothing else.
        let (ties, far) = coverage_disagreements(&acc);
        assert_eq!(
            far, 0,
            "{technique}: coverage disagrees away from the silhouette"
        );
        assert!(ties <= 2, "{technique}: {ties} silhouette ties");
        let mut p95 = Vec::new();
        for elevation in [60, 30, 15] {
            let el = format!("camera.elevation_deg={elevation}");
            let scene = with_technique(
                &shipped("bricks-plane", &[&el, "image.size=[96,96]"]),
                technique,
            );
            let r = accuracy(&renderer, &scene, &cache).report;
            println!(
                "{technique} s = 0.04 at {elevation} deg: uv texels p50 {:.3} p95 {:.3} p99 {:.3} \
                 max {:.3}",
                r.uv_error_texels.p50.unwrap(),
                r.uv_error_texels.p95.unwrap(),
                r.uv_error_texels.p99.unwrap(),
                r.uv_error_texels.max.unwrap()
            );
            p95.push(r.uv_error_texels.p95.unwrap());
        }
        // Measured (both): p95 7.20, 13.30, 21.33 texels at 60, 30, 15 deg.
        assert!(
            p95[0] > 2.0,
            "{technique}: parallax p95 {} at 60 deg",
            p95[0]
        );
        assert!(
            p95[0] < p95[1] && p95[1] < p95[2],
            "{technique}: uv p95 {p95:?} does not grow as elevation falls"
        );
    }
    assert_clean(&ctx);
}

// ---------------------------------------------------------------------------
// The sphere's silhouette
// ---------------------------------------------------------------------------

#[test]
fn sphere_silhouette_at_s_0_matches_the_analytic_limb() {
    let scene = inline(
        "sphere",
        r#"
[image]
size = [96, 96]

[camera]
kind = "orbit"
elevation_deg = 10
azimuth_deg = 30
distance = 3.2
fov_deg = 40

[[lights]]
kind = "directional"
direction = [-0.4, 0.6, 0.7]

[materials.m]
technique = "pixel-lit"
height = { kind = "cobblestones", size = 64, seed = 7, cells = 6 }
height_scale = 0.0

[[objects]]
surface = { kind = "sphere", radius = 1.0 }
material = "m"
"#,
    );
    let camera = asperity::scene::camera(&scene.desc);
    let gt = truth(&scene, &scratch("acc-sphere"), false);
    // Angle one pixel subtends at the image centre (smaller off-centre, so
    // this overestimates the footprint slightly).
    let pixel_angle = 2.0 * (camera.fov_y_deg.to_radians() / 2.0).tan() / camera.height as f64;
    let (mut hits, mut band, mut in_band, mut outside) = (0usize, 0usize, 0usize, 0usize);
    let (mut max_position, mut max_uv) = (0.0f64, 0.0f64);
    for y in 0..camera.height {
        for x in 0..camera.width {
            let ray = camera.pixel_ray(x, y);
            let tc = -ray.origin.dot(ray.dir);
            let closest = ray.at(tc).length();
            let half_footprint = 0.5 * tc * pixel_angle;
            let near_limb = (closest - 1.0).abs() < half_footprint;
            band += near_limb as usize;
            let analytic = tc > 0.0 && closest < 1.0;
            let got = gt.pixels[(y * camera.width + x) as usize];
            if got.is_some() != analytic {
                if near_limb {
                    in_band += 1;
                } else {
                    outside += 1;
                }
                continue;
            }
            let Some(p) = got else { continue };
            hits += 1;
            let t = tc - (1.0 - closest * closest).sqrt();
            let q = ray.at(t);
            max_position = max_position.max((p.sample.position - q).length());
            // uv of the analytic point, away from the poles (u is singular there).
            if q.y.abs() < 0.95 {
                let u = q.x.atan2(q.z) / std::f64::consts::TAU;
                let v = q.y.clamp(-1.0, 1.0).asin() / std::f64::consts::PI + 0.5;
                let du = p.sample.uv.x - u;
                max_uv = max_uv
                    .max((du - du.round()).abs())
                    .max((p.sample.uv.y - v).abs());
            }
        }
    }
    println!(
        "sphere: {hits} hits; {band} pixels within half a footprint of the limb, \
         {in_band} of them disagree, {outside} disagreements elsewhere; \
         max position error {max_position:.2e}, max uv error {max_uv:.2e}"
    );
    // Measured: 5916 hits, 284 limb pixels, 0 disagreements; position error
    // 4.9e-14, uv error 1.5e-14.
    assert!(hits > 2000 && band > 50, "{hits} hits, {band} limb pixels");
    assert_eq!(outside, 0, "silhouette off by more than half a pixel");
    assert_eq!(in_band, 0, "limb pixels traced on the wrong side");
    assert!(max_position < 1e-9, "{max_position}");
    assert!(max_uv < 1e-9, "{max_uv}");
}

// ---------------------------------------------------------------------------
// The cache
// ---------------------------------------------------------------------------

#[test]
fn truth_cache_hits_on_the_same_resolved_scene_whatever_the_technique() {
    let cache = scratch("acc-cache");
    let scene = shipped("bricks-plane", &["image.size=[64,64]"]);
    let first = truth(&scene, &cache, false);
    let second = truth(&scene, &cache, false);
    assert!(!first.cache_hit, "a fresh cache folder hit");
    assert!(second.cache_hit, "the same scene missed the cache");
    assert_eq!(first.key, second.key);
    assert_eq!(first.pixels, second.pixels, "the cache round trip is lossy");
    assert_eq!(first.color, second.color);

    let steeper = truth(
        &shipped("bricks-plane", &["image.size=[64,64]", "height_scale=0.05"]),
        &cache,
        false,
    );
    assert!(!steeper.cache_hit, "a changed height_scale hit the cache");
    assert_ne!(steeper.key, first.key);

    let other_technique = truth(&with_technique(&scene, "bump"), &cache, false);
    assert!(other_technique.cache_hit, "the technique changed the key");
    assert_eq!(other_technique.key, first.key);
    println!(
        "traced in {:.3} s, cache hit in {:.3} s",
        first.seconds, second.seconds
    );
}

// ---------------------------------------------------------------------------
// The CLI
// ---------------------------------------------------------------------------

#[test]
fn accuracy_cli_prints_the_stable_json_keys() {
    let cache = scratch("acc-cli");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_asperity"))
        .args(["accuracy"])
        .arg(scene_path("bricks-plane"))
        .args([
            "--technique",
            "normal",
            "--json",
            "--size",
            "64x64",
            "--validation",
        ])
        .env("ASPERITY_CACHE_DIR", &cache)
        .output()
        .expect("asperity runs");
    assert!(
        out.status.success(),
        "asperity accuracy failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let json: serde_json::Value = serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&out.stdout)));
    let number = |path: &str| -> f64 {
        let v = path
            .split('.')
            .fold(&json, |v, k| &v[k])
            .as_f64()
            .unwrap_or_else(|| panic!("`{path}` is not a number in {json}"));
        assert!(v.is_finite(), "{path} = {v}");
        v
    };
    for group in ["uv_error_texels", "uv_error_pixels", "normal_error_deg"] {
        for p in ["p50", "p95", "p99", "max"] {
            number(&format!("{group}.{p}"));
        }
    }
    // normal mapping lights every pixel it draws with a normal, read at the
    // rasterised uv, not the truth's landed one: a visible normal error
    // (measured at 64x64: p50 3.16 degrees, p95 117.6 on the bevels).
    assert_eq!(
        number("normal_error_deg.count"),
        number("compared_pixels"),
        "every compared pixel lit with a normal"
    );
    assert!(number("normal_error_deg.p50") > 0.1);
    for group in ["flip", "flip_interior"] {
        for p in ["mean", "p95", "p99"] {
            number(&format!("{group}.{p}"));
        }
    }
    let (disagreement, psnr, ssim) = (
        number("hit_miss_disagreement"),
        number("psnr"),
        number("ssim"),
    );
    let bins = json["by_incidence"]
        .as_array()
        .expect("by_incidence is a list");
    assert!(!bins.is_empty());
    // normal ignores the relief's parallax: a visible uv error, an imperfect
    // image. Measured at 64x64: uv p95 7.3 texels, FLIP mean 0.12.
    assert!(number("uv_error_texels.p95") > 1.0);
    assert!((0.0..0.5).contains(&disagreement));
    assert!(number("flip.mean") > 0.01 && number("flip.mean") < 0.5);
    assert!(psnr > 10.0 && (0.0..1.0).contains(&ssim));
    // The cache folder came from the environment: the truth shaded with
    // the derived normal map and the one with exact normals (files; the
    // compiled shaders are in the folder `shaders/` below it).
    let cached = std::fs::read_dir(&cache)
        .unwrap()
        .flatten()
        .filter(|e| e.path().is_file())
        .count();
    assert_eq!(cached, 2, "two truths in ASPERITY_CACHE_DIR");
    assert!(
        cache.join("shaders").is_dir(),
        "the shader cache beside them"
    );
    // The headline FLIP is the derived-normal-map truth's by default.
    assert_eq!(number("flip.mean"), number("flip_derived_normal_map.mean"));
}

/// `accuracy --json` reports FLIP against both truths under keys that say
/// which: the exact surface's normals and the derived normal map. pom lands
/// where the relief is and shades with the derived normal map, so it is
/// nearer the derived-normal-map truth; tess-displacement shades with the
/// displaced surface's exact normals, so the order flips (measured on
/// bricks-plane at 64x64: pom 0.0386 vs 0.0736 exact; tess-displacement
/// `texel` 0.0497 derived vs 0.0126 exact). `--exact-normals` moves the
/// headline `flip` to the exact truth and leaves both keys as they were.
#[test]
fn accuracy_json_reports_flip_against_both_truths_and_names_each() {
    let cache = scratch("acc-both-truths");
    let run = |technique: &str, extra: &[&str]| -> serde_json::Value {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_asperity"))
            .args(["accuracy"])
            .arg(scene_path("bricks-plane"))
            .args([
                "--technique",
                technique,
                "--json",
                "--size",
                "64x64",
                "--validation",
            ])
            .args(extra)
            .env("ASPERITY_CACHE_DIR", &cache)
            .output()
            .expect("asperity runs");
        assert!(
            out.status.success(),
            "asperity accuracy failed: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        serde_json::from_slice(&out.stdout).expect("json")
    };
    let mean = |j: &serde_json::Value, k: &str| {
        j[k]["mean"]
            .as_f64()
            .unwrap_or_else(|| panic!("{k}.mean in {j}"))
    };
    let pom = run("pom", &[]);
    let (pom_exact, pom_derived) = (
        mean(&pom, "flip_exact_normals"),
        mean(&pom, "flip_derived_normal_map"),
    );
    let tess = run(
        "tess-displacement",
        &["--set", "tess-displacement.mode=\"texel\""],
    );
    let (tess_exact, tess_derived) = (
        mean(&tess, "flip_exact_normals"),
        mean(&tess, "flip_derived_normal_map"),
    );
    println!(
        "pom: exact {pom_exact:.4} derived {pom_derived:.4}; tess texel: exact {tess_exact:.4} derived {tess_derived:.4}"
    );
    assert_eq!(mean(&pom, "flip"), pom_derived);
    assert!(
        pom_derived < pom_exact,
        "pom is nearer the normal-map truth"
    );
    assert!(tess_exact < tess_derived, "tess is nearer the exact truth");
    let pom_exact_run = run("pom", &["--exact-normals"]);
    assert_eq!(mean(&pom_exact_run, "flip"), pom_exact);
    assert_eq!(mean(&pom_exact_run, "flip_derived_normal_map"), pom_derived);
}

/// With the relief taller than the view (terrain, `height_scale = 3`) and
/// open sides (with walls pom draws the walls that face the eye beside the
/// slab: 0.001 hit/miss), pom draws nothing where the truth sees the
/// terrain: nothing is compared, so
/// every uv and distance percentile is `null` in `--json` and "n/a" in the
/// text, never a perfect-looking 0 (measured at 64x64: 0 pixels compared,
/// hit/miss disagreement 1.0).
#[test]
fn accuracy_cli_reports_null_percentiles_and_na_when_nothing_is_compared() {
    let cache = scratch("acc-nothing");
    let run = |json: bool| {
        let mut cmd = std::process::Command::new(env!("CARGO_BIN_EXE_asperity"));
        cmd.args(["accuracy"])
            .arg(scene_path("terrain"))
            .args([
                "--technique",
                "pom",
                "--set",
                "materials.ground.height_scale=3",
                "--set",
                "objects.0.relief_sides=open",
                "--size",
                "64x64",
                "--validation",
            ])
            .env("ASPERITY_CACHE_DIR", &cache);
        if json {
            cmd.arg("--json");
        }
        let out = cmd.output().expect("asperity runs");
        assert!(
            out.status.success(),
            "asperity accuracy failed: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8(out.stdout).expect("utf-8")
    };
    let json: serde_json::Value = serde_json::from_str(&run(true)).expect("json");
    assert_eq!(json["compared_pixels"], 0, "{json}");
    for group in ["uv_error_texels", "uv_error_pixels", "distance_error"] {
        assert_eq!(json[group]["count"], 0, "{group}: {json}");
        for p in ["p50", "p95", "p99", "max"] {
            assert!(json[group][p].is_null(), "{group}.{p}: {json}");
        }
    }
    assert_eq!(json["hit_miss_disagreement"].as_f64(), Some(1.0), "{json}");
    let text = run(false);
    assert!(
        text.contains("uv error, texels:   p50 n/a  p95 n/a  p99 n/a  max n/a"),
        "{text}"
    );
    assert!(text.contains("(0 pixels compared)"), "{text}");
    assert!(text.contains("nothing compared"), "{text}");
}
