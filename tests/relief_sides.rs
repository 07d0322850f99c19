//! The relief's sides: a plane's relief is a closed height-field
//! block by default (`relief_sides = "walls"`), an open sheet with `"open"`.
//!
//! - On the shipped terrain at 10° and 5°, and on a generated non-square
//!   16-bit terrain at 12°, with walls: pom's and relief's hit/miss
//!   disagreement against the truth is at most 0.05, the truth's wall
//!   pixels are drawn as walls (landed uv the boundary uv), and
//!   tess-displacement's uv p99 stays within 2x its value at 28°.
//! - With `open`, the truth's side entries are their own group in the
//!   report, matching the truth's class, and nothing draws walls.
//! - A value other than `walls` or `open` is refused in one line naming the
//!   file, the key and the allowed values.
//!
//! Every render runs under the validation layer at 160x160; each truth uses a
//! scratch cache folder.

mod support;

use asperity::accuracy::{Accuracy, AccuracyOptions, measure};
use asperity::metrics::geometry::{HitClass, status};
use asperity::reference::truth::TruthOptions;
use asperity::render::plan::DrawMode;
use asperity::render::renderer::Renderer;
use asperity::scene::desc::LoadedScene;
use asperity::surface::{BitDepth, HeightMap};
use std::path::Path;
use support::{assert_clean, context, scratch, shaders, shipped_as};

const SIZE: u32 = 160;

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

fn terrain(technique: &str, elevation: u32, sides: &str) -> LoadedScene {
    let el = format!("camera.elevation_deg={elevation}");
    let sides = format!("objects.0.relief_sides=\"{sides}\"");
    shipped_as("terrain", technique, SIZE, &[&el, &sides])
}

fn class_count(a: &Accuracy, class: HitClass) -> u64 {
    a.truth
        .pixels
        .iter()
        .flatten()
        .filter(|p| p.sample.class == class)
        .count() as u64
}

/// With walls: the marchers agree with the truth on hit and miss, draw its
/// wall pixels as walls, and tess-displacement's uv p99 stays near its 28°
/// value (the figures go to stderr).
fn check_walls(renderer: &Renderer, scene_at: &dyn Fn(&str, u32) -> LoadedScene, views: &[u32]) {
    let cache = scratch(&format!("relief_sides_{}", views[0]));
    let tess_28 = accuracy(renderer, &scene_at("tess-displacement", 28), &cache);
    let p99_28 = tess_28.report.uv_error_texels.p99.expect("compared at 28°");
    for &el in views {
        for technique in ["pom", "relief"] {
            let a = accuracy(renderer, &scene_at(technique, el), &cache);
            let r = &a.report;
            let walls = class_count(&a, HitClass::Wall);
            eprintln!(
                "{technique} at {el}°: hit/miss {:.4}, {} wall pixels of {} compared, edge-entry hit/miss {:?}, uv p99 {:?}",
                r.hit_miss_disagreement,
                walls,
                r.compared_pixels,
                r.edge_entry.hit_miss_disagreement,
                r.edge_entry.uv_error_texels.p99
            );
            assert!(
                r.hit_miss_disagreement <= 0.05,
                "{technique} at {el}°: hit/miss disagreement {} > 0.05",
                r.hit_miss_disagreement
            );
            assert!(walls > 0, "{technique} at {el}°: the near wall is in view");
            assert_eq!(
                (r.edge_entry.pixels, r.edge_entry.wall_pixels),
                (walls, walls)
            );
            assert!(r.edge_entry.hit_miss_disagreement.unwrap() <= 0.05);
            assert!(r.edge_entry.uv_error_texels.p99.unwrap() <= 0.01);
            // The technique's own wall status where the truth hits the wall.
            let landed = a.render.landed.as_ref().expect("analysis");
            let on_wall = a
                .truth
                .pixels
                .iter()
                .zip(landed)
                .filter(|(p, _)| p.is_some_and(|p| p.sample.class == HitClass::Wall))
                .filter(|(_, l)| l[3].round() as u32 == status::WALL)
                .count() as u64;
            assert!(on_wall * 100 >= walls * 95, "{on_wall} of {walls}");
        }
        let a = accuracy(renderer, &scene_at("tess-displacement", el), &cache);
        let p99 = a.report.uv_error_texels.p99.expect("compared");
        eprintln!(
            "tess-displacement at {el}°: uv p99 {p99:.4} texels (28°: {p99_28:.4}), hit/miss {:.4}, edge-entry hit/miss {:?}",
            a.report.hit_miss_disagreement, a.report.edge_entry.hit_miss_disagreement
        );
        assert!(
            p99 <= 2.0 * p99_28,
            "tess-displacement at {el}°: uv p99 {p99} texels > 2x its 28° value {p99_28}"
        );
        assert!(a.report.edge_entry.hit_miss_disagreement.unwrap() <= 0.05);
        assert!(
            a.render
                .plan
                .objects
                .iter()
                .all(|o| o.draws.contains(&DrawMode::OutsideWall)),
            "the skirt is drawn"
        );
    }
}

#[test]
fn walls_on_the_shipped_terrain_at_10_and_5_degrees() {
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    check_walls(&renderer, &|t, el| terrain(t, el, "walls"), &[10, 5]);
    assert_clean(&ctx);
}

#[test]
fn walls_on_a_generated_non_square_16_bit_terrain_at_12_degrees() {
    // 203 x 172 texels (not square, not a power of two), 16-bit: a few
    // smooth hills and a ridge, written as a PNG as a real map would be.
    let dir = scratch("relief_sides_generated");
    let (w, h) = (203u32, 172u32);
    let map = HeightMap::from_fn(w, h, BitDepth::Sixteen, |i, j| {
        let (x, y) = (f64::from(i) / f64::from(w), f64::from(j) / f64::from(h));
        let hill = |cx: f64, cy: f64, r: f64| (-((x - cx).powi(2) + (y - cy).powi(2)) / r).exp();
        let ridge = 0.5 + 0.5 * (9.0 * x + 4.0 * y).sin() * (5.0 * y).cos();
        (0.55 * hill(0.3, 0.6, 0.03) + 0.45 * hill(0.75, 0.3, 0.05) + 0.25 * ridge).min(1.0)
    })
    .unwrap();
    let png = dir.join("hills-16.png");
    map.save(&png).unwrap();
    let text = format!(
        r#"
[image]
size = [{SIZE}, {SIZE}]

[camera]
kind = "orbit"
elevation_deg = 28
azimuth_deg = 35
distance = 4.4
target = [0.0, 0.2, 0.0]
fov_deg = 45

[[lights]]
kind = "directional"
direction = [-0.4, 0.7, 0.5]
intensity = 2.8

[materials.ground]
technique = "pom"
albedo = [0.42, 0.5, 0.3]
height_map = "{}"
height_scale = 0.6
z0 = 0.0
address = "clamp"

[[objects]]
surface = {{ kind = "plane", size = [{:.6}, 4.0] }}
material = "ground"
"#,
        png.display(),
        4.0 * f64::from(w) / f64::from(h)
    );
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    let scene_at = |t: &str, el: u32| {
        support::inline(
            "hills",
            &text,
            &[
                &format!("technique=\"{t}\""),
                &format!("camera.elevation_deg={el}"),
            ],
            &dir,
        )
    };
    check_walls(&renderer, &scene_at, &[12]);
    assert_clean(&ctx);
}

#[test]
fn open_sides_report_the_side_entries_as_their_own_group() {
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    let cache = scratch("relief_sides_open");
    for el in [10, 5] {
        for technique in ["pom", "tess-displacement"] {
            let a = accuracy(&renderer, &terrain(technique, el, "open"), &cache);
            let e = &a.report.edge_entry;
            let entries = class_count(&a, HitClass::EdgeEntry);
            eprintln!(
                "open, {technique} at {el}°: {} edge-entry pixels, hit/miss {:?}, uv p99 {:?}",
                e.pixels, e.hit_miss_disagreement, e.uv_error_texels.p99
            );
            assert!(entries > 0, "at {el}° rays pass under the sheet's edge");
            assert_eq!(
                (e.pixels, e.open_entry_pixels, e.wall_pixels),
                (entries, entries, 0)
            );
            assert_eq!(class_count(&a, HitClass::Wall), 0);
            assert!(e.hit_miss_disagreement.is_some());
            assert!(
                a.render
                    .plan
                    .objects
                    .iter()
                    .all(|o| !o.walls && !o.draws.contains(&DrawMode::OutsideWall)),
                "open sides draw no walls"
            );
            let json = serde_json::to_value(&a.report).unwrap();
            assert_eq!(json["edge_entry"]["pixels"], entries);
        }
    }
    // Close over the middle, no side in view: the group is empty, its
    // figures null.
    let top = shipped_as(
        "terrain",
        "pom",
        SIZE,
        &[
            "camera.elevation_deg=60",
            "camera.distance=1.5",
            "objects.0.relief_sides=\"open\"",
        ],
    );
    let a = accuracy(&renderer, &top, &cache);
    let e = &a.report.edge_entry;
    assert_eq!(e.pixels, 0);
    let json = serde_json::to_value(&a.report).unwrap();
    assert!(json["edge_entry"]["uv_error_texels"]["p99"].is_null());
    assert!(json["edge_entry"]["hit_miss_disagreement"].is_null());
    assert!(a.report.text().contains("edge entry (0 px"));
    assert!(a.report.text().contains("hit/miss disagreement n/a"));
    assert_clean(&ctx);
}

#[test]
fn a_bad_relief_sides_value_is_refused_in_one_line() {
    let text = r#"
[materials.m]
technique = "pom"

[[objects]]
surface = { kind = "plane", size = [2.0, 2.0] }
material = "m"
relief_sides = "closed"
"#;
    let err = asperity::scene::desc::SceneDesc::load_str(
        text.to_string(),
        Path::new("sides.toml"),
        Path::new("."),
        &[],
        &asperity::technique::Catalog,
    )
    .map(|_| ())
    .expect_err("refused")
    .to_string();
    assert!(!err.contains('\n'), "{err}");
    for part in ["sides.toml", "objects[0].relief_sides", "`walls`", "`open`"] {
        assert!(err.contains(part), "{part} in {err}");
    }
}
