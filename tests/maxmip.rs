//! `maxmip` (maximum-mipmap traversal) judged against the exact CPU ground
//! truth: on planes it must land where the truth does to float precision
//! (uv p99 within 1e-3 texel), at every view and in every address mode; at
//! height scale 0 it is normal mapping; its pyramid is planned only for the
//! scenes that draw it. Validation is on; renders are 128x128 with a scratch
//! truth cache.

mod support;

use asperity::accuracy::{Accuracy, measure};
use asperity::metrics::compare;
use asperity::render::renderer::Renderer;
use asperity::scene::desc::LoadedScene;
use support::{assert_clean, context, scratch, shaders, shipped_as, truth_options};

const SIZE: u32 = 128;
/// The bound of the checks: "equals the truth to float precision".
const MAX_P99_TEXELS: f64 = 1e-3;

fn accuracy(r: &Renderer, scene: &LoadedScene, cache: &std::path::Path) -> Accuracy {
    measure(r, scene, &truth_options(cache))
        .unwrap_or_else(|e| panic!("{}: {e}", scene.file.display()))
}

/// maxmip on `scene` with `sets`, checked against the truth; relief on the
/// same view gives the hit/miss bound.
fn check(r: &Renderer, label: &str, scene: &str, sets: &[&str], cache: &std::path::Path) -> f64 {
    let a = accuracy(r, &shipped_as(scene, "maxmip", SIZE, sets), cache);
    let relief_hm = accuracy(r, &shipped_as(scene, "relief", SIZE, sets), cache)
        .report
        .hit_miss_disagreement;
    let u = &a.report.uv_error_texels;
    let hm = a.report.hit_miss_disagreement;
    let mean_steps = a.render.mean_steps().unwrap_or(0.0);
    let base = a.render.base_uv.as_ref().unwrap();
    let max_steps = base
        .iter()
        .filter(|b| b[2] > 0.0)
        .map(|b| b[3])
        .fold(0.0f32, f32::max);
    println!(
        "maxmip {label}: uv p50 {:.2e} p99 {:.2e} max {:.2e} texels, hit/miss {hm:.4} (relief {relief_hm:.4}), steps mean {mean_steps:.1} max {max_steps}",
        u.p50.unwrap(),
        u.p99.unwrap(),
        u.max.unwrap(),
    );
    assert!(
        u.p99.unwrap() <= MAX_P99_TEXELS,
        "maxmip {label}: uv p99 {} texels",
        u.p99.unwrap()
    );
    // Hit/miss disagreement lives at the plane's edges, where the truth
    // clips its ray to the plane's uv bounds and every shell-riding march
    // lands past them (silhouette = false): the same pixels for any
    // technique that lands right. Bound: relief's on the same view (which
    // lands within 0.01 texel p99) plus 0.1 % of the compared pixels.
    // Measured: equal to relief's in every case (bricks-plane 30 degrees
    // 0.0445 for both).
    assert!(
        hm <= relief_hm + 1e-3,
        "maxmip {label}: hit/miss disagreement {hm} (relief {relief_hm})"
    );
    assert!(mean_steps > 0.0, "maxmip {label}: no steps recorded");
    u.p99.unwrap()
}

#[test]
fn on_planes_maxmip_lands_on_the_truth_within_1e_3_texel_at_every_view_and_address_mode() {
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    let cache = scratch("maxmip-planes");
    for scene in ["bricks-plane", "spikes-grazing"] {
        for elevation in [60, 30, 10] {
            let view = format!("camera.elevation_deg={elevation}");
            check(
                &renderer,
                &format!("{scene} {elevation} deg"),
                scene,
                &[&view],
                &cache,
            );
        }
    }
    // Tiled (uv to 3.5: periods crossed), mirrored uv with mirror-repeat
    // (the mirrored period, a negative handedness), clamped (uv beyond the
    // map: the edge cells reach to infinity).
    let cases: [(&str, &str, &[&str]); 3] = [
        (
            "tiled 3.5x3.5",
            "bricks-plane",
            &[
                "objects.0.surface.tile=[3.5, 3.5]",
                "camera.elevation_deg=30",
            ],
        ),
        (
            "mirrored, mirror-repeat",
            "mirrored-uv",
            &[
                "materials.bricks.address=\"mirror-repeat\"",
                "camera.elevation_deg=30",
            ],
        ),
        (
            "clamped, tile 1.5",
            "bricks-plane",
            &[
                "materials.bricks.address=\"clamp\"",
                "objects.0.surface.tile=[1.5, 1.5]",
                "camera.elevation_deg=30",
            ],
        ),
    ];
    for (label, scene, sets) in cases {
        check(&renderer, label, scene, sets, &cache);
    }
    assert_clean(&ctx);
}

/// Both exact searches (maxmip here, cone-step of tests/cone_step.rs) at
/// height scale 0 draw what `normal` draws, within 1 LSB.
#[test]
fn height_scale_zero_equals_normal_within_one_lsb() {
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    let cache = scratch("exact-search-scale-zero");
    for scene in ["bricks-plane", "cobble-sphere"] {
        let normal = accuracy(
            &renderer,
            &shipped_as(scene, "normal", SIZE, &["height_scale=0"]),
            &cache,
        );
        for technique in ["maxmip", "cone-step"] {
            let m = accuracy(
                &renderer,
                &shipped_as(scene, technique, SIZE, &["height_scale=0"]),
                &cache,
            );
            let c = compare(&normal.render.color, &m.render.color, None).unwrap();
            println!(
                "{scene} s = 0: {technique} vs normal max {} LSB",
                c.metrics.max_abs_lsb
            );
            assert!(
                c.metrics.max_abs_lsb <= 1,
                "{scene}: {technique} differs from normal by {} LSB at s = 0",
                c.metrics.max_abs_lsb
            );
        }
    }
    assert_clean(&ctx);
}

#[test]
fn explain_dry_run_shows_the_pyramid_only_for_scenes_that_draw_maxmip() {
    let scene = support::scene_path("bricks-plane");
    let explain = |technique: &str| {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_asperity"))
            .arg("render")
            .arg(&scene)
            .args(["--explain", "--dry-run", "--technique", technique])
            .output()
            .expect("asperity runs");
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8(out.stdout).unwrap()
    };
    let with = explain("maxmip");
    let line = with
        .lines()
        .find(|l| l.contains("max-mip pyramid"))
        .unwrap_or_else(|| panic!("no pyramid in:\n{with}"));
    println!("{}", line.trim());
    // bricks-plane: a 256x256 16-bit generated map, repeat: 256x256 cells,
    // 9 levels, a 384x256 R16 atlas.
    assert!(line.contains("256x256 cells"), "{line}");
    assert!(line.contains("(repeat)"), "{line}");
    assert!(line.contains("9 levels"), "{line}");
    assert!(line.contains("196608 bytes"), "{line}");
    assert!(
        with.contains("bricks-maxmip"),
        "the upload is listed:\n{with}"
    );
    for other in ["pom", "relief", "normal"] {
        let text = explain(other);
        assert!(
            !text.contains("max-mip") && !text.contains("-maxmip"),
            "{other} plans a pyramid:\n{text}"
        );
    }
}

#[test]
fn hardware_sampling_lands_exactly_where_measurement_mode_does() {
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    // brick-photo: a photo as height and albedo map, so hardware mode
    // filters the albedo.
    let measured =
        support::render_analysis(&renderer, &shipped_as("brick-photo", "maxmip", SIZE, &[]));
    let hardware = support::render_analysis(
        &renderer,
        &shipped_as(
            "brick-photo",
            "maxmip",
            SIZE,
            &["image.sampling=\"hardware\""],
        ),
    );
    let (a, b) = (measured.landed.unwrap(), hardware.landed.unwrap());
    let mut drawn = 0usize;
    let mut max_diff = 0.0f32;
    for (x, y) in a.iter().zip(&b) {
        assert!(y.iter().all(|v| v.is_finite()), "hardware {y:?}");
        if x[3] != 0.0 {
            drawn += 1;
            max_diff = max_diff.max((x[0] - y[0]).abs()).max((x[1] - y[1]).abs());
        }
    }
    let c = compare(&measured.color, &hardware.color, None).unwrap();
    println!(
        "maxmip hardware vs measurement: {drawn} px, landed uv max diff {max_diff:e}, colour FLIP mean {:.4}",
        c.metrics.flip.mean
    );
    // The traversal reads texelFetch in both modes: the same landing; only
    // the albedo map is filtered (mips by the rasterised uv; the shading
    // normal is the texel-normal filter, texelFetch too).
    assert!(drawn > 5000, "{drawn} px drawn");
    assert_eq!(max_diff, 0.0, "hardware sampling moved the landing");
    assert!(
        c.metrics.flip.mean > 0.0,
        "hardware shading changed nothing"
    );
    assert_clean(&ctx);
}

/// The exact searches' bound on every shipped plane view (each scene at its
/// own camera) and on the thin-feature cases (spikes-grazing at 5 and 15
/// degrees): uv p99 within 0.01 texel of the truth and hit/miss as the
/// truth's (at most 1e-4 of the covered pixels disagree), for each search
/// configuration the exact end ships: maxmip and cone-step at their
/// defaults, whose loops only find the cell or bracket and solve after the
/// loop (docs/techniques.md, "The exact searches' cost"), and maxmip's
/// fixed-level skip walk (`walk = 1`) at its default `skip_level` 2 and at
/// 0 (a node is its cell: every step one cell). Measured: uv p99 1.2e-5 to
/// 2.7e-4 texels, hit/miss 0.0000 everywhere (relief's up to 0.0041, spikes
/// at 5 degrees), the skip walk's p99 equal to the descent's to three
/// digits on every view.
#[test]
fn exact_searches_land_within_0_01_texel_on_every_plane_view_and_on_thin_spikes() {
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    let cache = scratch("exact-search-views");
    let views: [(&str, &[&str]); 7] = [
        ("bricks-plane", &[]),
        ("brick-photo", &[]),
        ("mirrored-uv", &[]),
        ("spikes-grazing", &[]),
        ("terrain", &[]),
        ("spikes-grazing", &["camera.elevation_deg=5"]),
        ("spikes-grazing", &["camera.elevation_deg=15"]),
    ];
    let configurations: [(&str, &[&str]); 4] = [
        ("maxmip", &[]),
        ("cone-step", &[]),
        ("maxmip", &["maxmip.walk=1"]),
        ("maxmip", &["maxmip.walk=1", "maxmip.skip_level=0"]),
    ];
    for (scene, sets) in views {
        for (technique, tunables) in configurations {
            let all: Vec<&str> = sets.iter().chain(tunables).copied().collect();
            let a = accuracy(&renderer, &shipped_as(scene, technique, SIZE, &all), &cache);
            let p99 = a.report.uv_error_texels.p99.unwrap();
            let hm = a.report.hit_miss_disagreement;
            println!(
                "{technique} {scene} {all:?}: uv p99 {p99:.2e} texels, hit/miss {hm:.2e}, steps mean {:.1}",
                a.render.mean_steps().unwrap_or(0.0)
            );
            assert!(
                p99 <= 0.01,
                "{technique} {scene} {all:?}: uv p99 {p99} texels"
            );
            assert!(hm <= 1e-4, "{technique} {scene} {all:?}: hit/miss {hm}");
        }
    }
    assert_clean(&ctx);
}
