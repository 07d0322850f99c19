//! Heights as measured (issue 37): `height_range` maps a map's stored
//! values to heights on every path (the GPU's, the truth's, the derived
//! maps', the cache keys), `--explain` prints the rule, a relief under a
//! tenth of a texel warns, and bad values are refused in one line.
//!
//! The maps are generated here, small (64² to 128²), never stored.

mod support;

use asperity::metrics::compare;
use asperity::reference::truth::{TruthOptions, ground_truth};
use asperity::render::plan::{DeviceLimits, Plan};
use asperity::render::renderer::{RenderOptions, Renderer};
use asperity::scene::desc::{LoadedScene, SceneDesc};
use asperity::surface::{BitDepth, HeightMap};
use asperity::technique::Catalog;
use std::path::{Path, PathBuf};
use support::{assert_clean, context, render_analysis, scratch, shaders};

/// Smooth bumps in [0, 1]: a product of sines, two periods a side.
fn bumps(i: u32, j: u32, n: u32) -> f64 {
    let x = std::f64::consts::TAU * 2.0 * (f64::from(i) + 0.5) / f64::from(n);
    let y = std::f64::consts::TAU * 2.0 * (f64::from(j) + 0.5) / f64::from(n);
    0.5 + 0.5 * x.sin() * y.sin()
}

/// Writes a 16-bit grey PNG of `n`² stored values `t(i, j)`.
fn write_texels(dir: &Path, name: &str, n: u32, t: impl Fn(u32, u32) -> u16) -> PathBuf {
    let texels: Vec<u16> = (0..n * n).map(|k| t(k % n, k / n)).collect();
    let map = HeightMap::from_texels(n, n, BitDepth::Sixteen, texels).expect("map");
    let path = dir.join(name);
    std::fs::write(&path, map.to_png_bytes().expect("png")).expect("write");
    path
}

/// A 2x2 plane at 45 degrees, 64x64, drawn with `technique`, its height
/// map `map`, `range` (a TOML line, or empty) and height scale 0.15.
fn plane_scene(
    dir: &Path,
    technique: &str,
    map: &Path,
    range: &str,
) -> Result<LoadedScene, String> {
    plane_scene_with(dir, technique, map, range, &[])
}

/// [`plane_scene`] with `--set` overrides.
fn plane_scene_with(
    dir: &Path,
    technique: &str,
    map: &Path,
    range: &str,
    overrides: &[String],
) -> Result<LoadedScene, String> {
    let text = format!(
        r#"
[image]
size = [64, 64]

[camera]
kind = "orbit"
elevation_deg = 45
azimuth_deg = 20
distance = 2.8
fov_deg = 45

[[lights]]
kind = "directional"
direction = [0.5, 0.8, 0.3]

[materials.m]
technique = "{technique}"
albedo = [0.72, 0.36, 0.24]
height_map = {map:?}
height_scale = 0.15
z0 = 1.0
{range}

[[objects]]
surface = {{ kind = "plane", size = [2.0, 2.0] }}
material = "m"
"#,
        map = map.display().to_string()
    );
    SceneDesc::load_str(text, Path::new("heights.toml"), dir, overrides, &Catalog)
        .map_err(|e| e.to_string())
}

fn plan(scene: &LoadedScene) -> Plan {
    Plan::new(
        scene,
        &DeviceLimits::assumed_lavapipe(),
        &RenderOptions::default(),
    )
    .expect("plan")
}

fn flip(a: &image::RgbaImage, b: &image::RgbaImage) -> f64 {
    compare(a, b, None).expect("same size").metrics.flip.mean
}

/// 100 stored values (1000..=1099) of 65536 with `height_range = "map"`
/// render and trace as their stretched 0..=65535 copy; without the key the
/// same map is 0.0015 of the slab tall, renders flat and says so.
#[test]
fn a_narrow_16_bit_map_with_the_map_s_range_renders_as_its_stretched_copy() {
    let dir = scratch("heights-narrow");
    let n = 128;
    let narrow = |i, j| 1000 + (99.0 * bumps(i, j, n)).round() as u16;
    let narrow_path = write_texels(&dir, "narrow.png", n, narrow);
    let stretched_path = write_texels(&dir, "stretched.png", n, |i, j| {
        BitDepth::Sixteen.quantize(f64::from(narrow(i, j) - 1000) / 99.0)
    });
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    for technique in ["pom", "cone-step"] {
        let ranged = plane_scene(&dir, technique, &narrow_path, "height_range = \"map\"").unwrap();
        let stretched = plane_scene(&dir, technique, &stretched_path, "").unwrap();
        let bare = plane_scene(&dir, technique, &narrow_path, "").unwrap();
        let a = render_analysis(&renderer, &ranged);
        let b = render_analysis(&renderer, &stretched);
        let c = render_analysis(&renderer, &bare);
        let same = flip(&b.color, &a.color);
        let flat = flip(&b.color, &c.color);
        println!("{technique}: FLIP ranged {same:.2e}, without the range {flat:.2e}");
        assert!(
            same <= 1e-3,
            "{technique}: FLIP {same} against the stretched copy"
        );
        assert!(
            flat > 1e-2,
            "{technique}: the flat map differs by FLIP {flat} only"
        );
        let rule = "h = (t \u{2212} 1000) / (1099 \u{2212} 1000), 16-bit, from the map's range";
        let explain = a.plan.explain();
        assert!(explain.contains(rule), "{explain}");
        assert!(
            a.plan.warnings.iter().all(|w| !w.contains("renders flat")),
            "{:?}",
            a.plan.warnings
        );
        let flat_warnings: Vec<&String> = c
            .plan
            .warnings
            .iter()
            .filter(|w| w.contains("renders flat") && w.contains("height_range = \"map\""))
            .collect();
        assert_eq!(flat_warnings.len(), 1, "{:?}", c.plan.warnings);
    }
    // The truth reads the same heights.
    let ranged = plane_scene(&dir, "pom", &narrow_path, "height_range = \"map\"").unwrap();
    let stretched = plane_scene(&dir, "pom", &stretched_path, "").unwrap();
    let options = TruthOptions {
        cache_dir: Some(dir.clone()),
        ..Default::default()
    };
    let ta = ground_truth(&ranged, &options).expect("truth");
    let tb = ground_truth(&stretched, &options).expect("truth");
    assert_eq!(flip(&tb.color, &ta.color), 0.0);
    assert_clean(&ctx);
}

/// `--explain` and `--dry-run` print the rule for every form of the key,
/// and a different range is a different map (so a different cone, VDM and
/// tessellation cache key, all keyed by the texels).
#[test]
fn the_plan_prints_each_rule_and_each_range_is_its_own_map() {
    let dir = scratch("heights-rules");
    let n = 64;
    let path = write_texels(&dir, "m.png", n, |i, j| {
        94 + (101.0 * bumps(i, j, n)).round() as u16
    });
    let rule_of = |range: &str| {
        let scene = plane_scene(&dir, "pom", &path, range).unwrap();
        let text = plan(&scene).explain();
        text.lines()
            .find_map(|l| l.trim().strip_prefix("height rule: ").map(str::to_string))
            .unwrap_or_else(|| panic!("no height rule in:\n{text}"))
    };
    assert_eq!(
        rule_of(""),
        "h = t / 65535, 16-bit, the depth's full range (stored 94..195)"
    );
    assert_eq!(
        rule_of("height_range = \"map\""),
        "h = (t \u{2212} 94) / (195 \u{2212} 94), 16-bit, from the map's range (stored 94..195)"
    );
    let given = rule_of("height_range = [100, 150]");
    assert!(
        given.starts_with(
            "h = (t \u{2212} 100) / (150 \u{2212} 100), 16-bit, from height_range (stored 94..195; "
        ) && given.ends_with(" texels outside clamp to 0 or 1)"),
        "{given}"
    );
    let map_of = |range: &str| {
        let scene = plane_scene(&dir, "pom", &path, range).unwrap();
        let (_, m) = scene.desc.materials.iter().next().unwrap();
        asperity::scene::maps::material_height(&scene, "m", m)
            .unwrap()
            .unwrap()
    };
    let key = |range: &str| {
        asperity::surface::cone_map::cache_key(
            &map_of(range),
            asperity::surface::AddressMode::Repeat,
        )
    };
    let keys = [
        key(""),
        key("height_range = \"map\""),
        key("height_range = [100, 150]"),
        key("height_range = [0, 400]"),
    ];
    for a in 0..keys.len() {
        for b in a + 1..keys.len() {
            assert_ne!(keys[a], keys[b], "ranges {a} and {b} share a cache key");
        }
    }
    let stretched = map_of("height_range = \"map\"");
    assert_eq!(stretched.bits(), BitDepth::Sixteen);
    assert_eq!(stretched.value_range(), (0, 65535));
}

/// Bad values are refused in one line naming the key and what is allowed;
/// so are ranges the map cannot have (over an 8-bit map's 255, "map" on a
/// constant map).
#[test]
fn bad_height_ranges_are_refused_in_one_line_naming_the_key() {
    let dir = scratch("heights-bad");
    let path = write_texels(&dir, "m.png", 16, |i, _| 10 * i as u16);
    let allowed = "allowed \"map\" (the map's own min..max) or [lo, hi]";
    for bad in [
        "height_range = \"mapp\"",
        "height_range = [200, 100]",
        "height_range = [5, 5]",
        "height_range = [0, 70000]",
        "height_range = [-1, 10]",
        "height_range = [1, 2, 3]",
        "height_range = [1]",
        "height_range = 3",
    ] {
        let e = plane_scene(&dir, "pom", &path, bad).expect_err(bad);
        assert!(!e.contains('\n'), "{bad}: {e}");
        assert!(e.contains("materials.m.height_range"), "{bad}: {e}");
        assert!(e.contains(allowed), "{bad}: {e}");
    }
    let eight = dir.join("eight.png");
    let map = HeightMap::from_fn(16, 16, BitDepth::Eight, |i, _| f64::from(i) / 15.0).unwrap();
    std::fs::write(&eight, map.to_png_bytes().unwrap()).unwrap();
    let constant = write_texels(&dir, "constant.png", 16, |_, _| 500);
    for (path, range, why) in [
        (&eight, "height_range = [0, 300]", "the map is 8-bit"),
        (
            &constant,
            "height_range = \"map\"",
            "every texel of the map holds 500",
        ),
    ] {
        let scene = plane_scene(&dir, "pom", path, range).unwrap();
        let Err(e) = Plan::new(
            &scene,
            &DeviceLimits::assumed_lavapipe(),
            &RenderOptions::default(),
        ) else {
            panic!("{range}: planned");
        };
        let e = e.to_string();
        assert!(!e.contains('\n'), "{range}: {e}");
        assert!(
            e.contains("materials.m.height_range") && e.contains(why) && e.contains(allowed),
            "{range}: {e}"
        );
    }
}

/// A tall 16-bit relief: ridges and bumps reaching the whole range, 128²,
/// 0.8 world units tall on a 2x2 plane (S = 51 map texels: the table is
/// filtered to keep its slab within 16 table texels).
fn tall_scene(dir: &Path, elevation: f64) -> LoadedScene {
    let n = 128;
    let path = write_texels(dir, "tall.png", n, |i, j| {
        let x = f64::from(i) / f64::from(n);
        let y = f64::from(j) / f64::from(n);
        let ridge = (std::f64::consts::TAU * 3.0 * (x + 0.3 * y)).sin().abs();
        let h = 0.6 * ridge + 0.4 * bumps(i, j, n);
        BitDepth::Sixteen.quantize(h)
    });
    let overrides = [
        "materials.m.height_scale=0.8".to_string(),
        format!("camera.elevation_deg={elevation}"),
        "image.size=[96,96]".to_string(),
    ];
    plane_scene_with(dir, "vdm", &path, "", &overrides).expect("tall scene")
}

/// vdm on a tall 16-bit relief: either its hit/miss disagreement with the
/// truth is at most 0.1, or it warns in one line with the figure; and the
/// frame's own check (`--explain`'s "vdm view check") reports the pixel
/// hit/miss disagreement, within 0.05 of `accuracy`'s figure against the
/// truth on the same frame, and the share of the pixels both hit landing
/// over 1 px off on screen within 0.05 of the truth's. Its warning is there
/// exactly where one of its figures is over 0.1, and names the hit/miss
/// figure. On the shipped bricks plane, where vdm is within a pixel, the
/// check says so and nothing warns.
#[test]
fn vdm_on_a_tall_relief_meets_the_truth_or_warns_and_its_check_agrees() {
    use asperity::metrics::geometry::{ObjectGeometry, decode_analysis};
    use asperity::reference::truth::{TruthGeometry, truth_objects};
    let dir = scratch("heights-vdm");
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    for elevation in [45.0, 20.0] {
        let scene = tall_scene(&dir, elevation);
        let out = render_analysis(&renderer, &scene);
        let truth = ground_truth(
            &scene,
            &TruthOptions {
                cache_dir: Some(dir.clone()),
                ..Default::default()
            },
        )
        .expect("truth");
        let tech = decode_analysis(out.landed.as_ref().unwrap(), out.base_uv.as_ref().unwrap());
        let (objects, _) = truth_objects(&scene).expect("objects");
        let geometry = TruthGeometry(&objects);
        let (mut either, mut one, mut both, mut off) = (0u64, 0u64, 0u64, 0u64);
        for (g, t) in truth.samples().iter().zip(&tech) {
            match (g, t) {
                (None, None) => {}
                (Some(_), None) | (None, Some(_)) => {
                    either += 1;
                    one += 1;
                }
                (Some(g), Some(t)) => {
                    either += 1;
                    if t.status == asperity::metrics::geometry::status::WALL {
                        continue;
                    }
                    both += 1;
                    let landed = geometry.relief_point(t.object, t.uv);
                    let px = match (out.camera.project(g.position), out.camera.project(landed)) {
                        (Some((a, _)), Some((b, _))) => (a - b).length(),
                        _ => f64::INFINITY,
                    };
                    if px > 1.0 {
                        off += 1;
                    }
                }
            }
        }
        let hit_miss = one as f64 / either.max(1) as f64;
        let measured_off = off as f64 / both.max(1) as f64;
        let [(check, warning)] = out.view_checks.as_slice() else {
            panic!(
                "{elevation}: one view check expected: {:?}",
                out.view_checks
            );
        };
        println!(
            "{elevation} deg: hit/miss {hit_miss:.3}, measured off {measured_off:.3} of {both}; {}; warning {warning:?}",
            check.line()
        );
        assert!(
            (check.hit_miss_disagreement - hit_miss).abs() <= 0.05,
            "{elevation}: the check says hit/miss {}, the truth {hit_miss}",
            check.hit_miss_disagreement
        );
        let over = check.hit_miss_disagreement > 0.1 || check.off_fraction > 0.1;
        assert_eq!(
            warning.is_some(),
            over,
            "{elevation}: {check:?} {warning:?}"
        );
        if let Some(w) = warning {
            let figure = format!("{:.3}", check.hit_miss_disagreement);
            assert!(w.contains(&figure) && !w.contains('\n'), "{w}");
        }
        let warned = out
            .coverage_warnings()
            .iter()
            .any(|w| w.contains("vdm's table disagrees") && !w.contains('\n'));
        assert!(
            hit_miss <= 0.1 || warned,
            "{elevation}: hit/miss {hit_miss} and no warning"
        );
        assert!(
            (check.off_fraction - measured_off).abs() <= 0.05,
            "{elevation}: the check says {} off, the truth {measured_off}",
            check.off_fraction
        );
    }
    let bricks = support::shipped_as("bricks-plane", "vdm", 128, &[]);
    let out = render_analysis(&renderer, &bricks);
    let [(check, warning)] = out.view_checks.as_slice() else {
        panic!("bricks: one view check expected: {:?}", out.view_checks);
    };
    println!("bricks-plane: {}", check.line());
    assert!(
        check.off_fraction <= 0.1 && check.hit_miss_disagreement <= 0.1 && warning.is_none(),
        "{check:?}"
    );
    // A curved base is not checked, and `--explain` says so.
    let sphere = support::shipped_as("cobble-sphere", "vdm", 64, &[]);
    let out = render_analysis(&renderer, &sphere);
    assert!(out.view_checks.is_empty(), "{:?}", out.view_checks);
    let [line] = out.unchecked_views.as_slice() else {
        panic!("one unchecked line expected: {:?}", out.unchecked_views);
    };
    assert!(
        line.contains("not checked") && line.contains("not a plane"),
        "{line}"
    );
    assert_clean(&ctx);
}

/// Held-out relief the shipped profile never saw: 128² of 16-bit blocks
/// (cliffs at every 16-texel block edge) with "no data" zeros, as a stereo
/// depth map has them: 3x3 specks in half the 8-texel cells, a band and a
/// disc.
fn write_discontinuous(dir: &Path) -> PathBuf {
    let n = 128u32;
    write_texels(dir, "depth.png", n, |i, j| {
        let (x, y) = (f64::from(i) / f64::from(n), f64::from(j) / f64::from(n));
        let mut cell = u64::from(i / 8) * 7919 + u64::from(j / 8) * 104_729 + 3;
        let speck = support::split_mix(&mut cell) % 2 == 0 && i % 8 < 3 && j % 8 < 3;
        let hole = speck || (x - 0.7).hypot(y - 0.3) < 0.12 || (0.45..0.52).contains(&y);
        if hole {
            return 0;
        }
        let mut block = u64::from(i / 16) * 7919 + u64::from(j / 16) * 104_729 + 17;
        let level = (support::split_mix(&mut block) % 1000) as f64 / 1000.0;
        BitDepth::Sixteen.quantize(0.7 + 0.25 * level + 0.05 * bumps(i, j, n))
    })
}

/// The measured p99 screen error of `scene` against the truth (cached in
/// `dir`), pixels; infinite where over 1 % of the pixels disagree on
/// hit/miss.
fn screen_p99(renderer: &Renderer, scene: &LoadedScene, dir: &Path) -> f64 {
    use asperity::accuracy::{AccuracyOptions, measure};
    let options = AccuracyOptions {
        timed_frames: 0,
        ..support::truth_options(dir)
    };
    let acc = measure(renderer, scene, &options).expect("measured");
    acc.report.screen_error_pixels.p99.unwrap_or(f64::INFINITY)
}

/// auto on the held-out discontinuous map at 20 and 45 degrees with a
/// 1 px budget: the measured p99 screen error is within it; where the view
/// lies outside the profile's measured region auto says so in one line and
/// takes a technique whose error is bounded by construction. The model's
/// unguarded pick, measured too, misses the budget on this map.
#[test]
fn auto_on_held_out_discontinuous_relief_meets_its_budget_or_says_it_left_the_profile() {
    let dir = scratch("heights-auto");
    let map = write_discontinuous(&dir);
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    for elevation in [20.0, 45.0] {
        let overrides = [
            format!("camera.elevation_deg={elevation}"),
            "materials.m.height_scale=0.3".to_string(),
            // The profile's own frame size: its views' coverage.
            "image.size=[144,144]".to_string(),
            "materials.m.auto.max_error_px=1.0".to_string(),
        ];
        let scene = plane_scene_with(&dir, "auto", &map, "", &overrides).unwrap();
        let p = plan(&scene);
        let d = &p.auto[0];
        let guard: Vec<&String> = p
            .warnings
            .iter()
            .filter(|w| w.contains("outside the profile's measured region"))
            .collect();
        let p99 = screen_p99(&renderer, &scene, &dir);
        println!(
            "{elevation} deg: auto chose {} (met {}), measured screen p99 {p99:.3} px; guard {guard:?}",
            d.chosen, d.met
        );
        assert!(
            p99 <= 1.0,
            "{elevation}: {} measured p99 {p99} px",
            d.chosen
        );
        // What the unguarded model would have taken, measured.
        let profile = asperity::render::auto::Profile::shipped();
        let (_, m) = scene.desc.materials.iter().next().unwrap();
        let auto = m.auto.clone().unwrap_or_default();
        let (cands, _) = asperity::render::auto::candidates(&profile, &auto, m, true);
        let f = d.features.unwrap();
        let plain = asperity::render::auto::choose(&profile, &cands, &f, 1.0, None).unwrap();
        let s = &profile.settings[plain.setting];
        let mut sets = overrides.to_vec();
        sets.push(format!("materials.m.technique=\"{}\"", s.technique));
        for (k, v) in &s.params {
            sets.push(format!("materials.m.params.{}.{k}={v}", s.technique));
        }
        let unguarded = plane_scene_with(&dir, "auto", &map, "", &sets).unwrap();
        let plain_p99 = screen_p99(&renderer, &unguarded, &dir);
        println!(
            "{elevation} deg: unguarded, auto would take {} (predicted p99 {:.3} px), measured p99 {plain_p99:.3} px",
            s.label(),
            plain
                .ranked
                .iter()
                .find(|r| r.setting == plain.setting)
                .unwrap()
                .predicted
                .p99_px
        );
        // The held-out map is one the model gets wrong: its own pick
        // misses the budget (relief at 20 degrees, pom at 45, measured
        // 2.2 px where 0.82 and 0.41 were predicted).
        assert!(
            plain_p99 > 1.0,
            "{elevation}: the unguarded pick meets the budget here ({plain_p99} px)"
        );
        if let Some(g) = &d.guard {
            assert!(
                p99 <= plain_p99,
                "{elevation}: the bounded pick measured {p99} px, the extrapolated one {plain_p99} px"
            );
            assert_eq!(guard, [g], "{:?}", p.warnings);
            assert!(!g.contains('\n'));
            let t = asperity::technique::find(&d.technique).unwrap();
            let profile = asperity::render::auto::Profile::shipped();
            let s = &profile.settings[d.setting];
            assert!(
                t.bounds_error(&s.params, 1.0),
                "{} is not bounded",
                d.chosen
            );
            assert!(
                g.contains("bounded by construction") && g.contains(&d.chosen),
                "{g}"
            );
        }
    }
    assert_clean(&ctx);
}
