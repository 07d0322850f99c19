//! The per-pixel relief family (parallax, parallax-offset-limited,
//! steep-parallax, pom, relief) judged against the exact CPU ground truth:
//! height scale 0, convergence with the step budget, the known failures as
//! numbers, a grazing sweep, mirrored uv and hardware sampling. Validation is
//! on in every test; renders are 128x128 (the truth of a plane traces in
//! milliseconds, and a scratch cache keeps the default cache clean).

mod support;

use asperity::accuracy::{Accuracy, measure};
use asperity::metrics::compare;
use asperity::metrics::geometry::status;
use asperity::render::renderer::Renderer;
use asperity::scene::desc::LoadedScene;
use glam::DVec2;
use std::path::Path;
use support::{
    assert_clean, context, render_analysis, scratch, shaders, shipped_as, truth_options,
};

fn shipped(name: &str, technique: &str, overrides: &[&str]) -> LoadedScene {
    shipped_as(name, technique, SIZE, overrides)
}

use render_analysis as render;

const FAMILY: [&str; 5] = [
    "parallax",
    "parallax-offset-limited",
    "steep-parallax",
    "pom",
    "relief",
];
const SIZE: u32 = 128;
/// The grazing clamp of the marching techniques (glsl/common/relief.glsl).
const MARCH_MIN_COS: f64 = 1.0 / 64.0;

fn accuracy(r: &Renderer, scene: &LoadedScene, cache: &Path) -> Accuracy {
    measure(r, scene, &truth_options(cache))
        .unwrap_or_else(|e| panic!("{}: {e}", scene.file.display()))
}

fn p99(a: &Accuracy) -> f64 {
    a.report.uv_error_texels.p99.unwrap()
}

#[test]
fn height_scale_zero_each_equals_normal_within_one_lsb_and_lands_within_0_01_texel() {
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    let cache = scratch("parallax-scale-zero");
    for scene_name in ["bricks-plane", "cobble-sphere"] {
        let normal = accuracy(
            &renderer,
            &shipped(scene_name, "normal", &["height_scale=0"]),
            &cache,
        );
        let normal_landed = normal.render.landed.as_ref().unwrap();
        for t in FAMILY {
            let a = accuracy(
                &renderer,
                &shipped(scene_name, t, &["height_scale=0"]),
                &cache,
            );
            let c = compare(&normal.render.color, &a.render.color, None).unwrap();
            // With s = 0 every offset is 0 * finite: the landed uv is the
            // rasterised uv, the same float as normal mapping's.
            let landed = a.render.landed.as_ref().unwrap();
            let max_uv_diff = landed
                .iter()
                .zip(normal_landed)
                .map(|(x, y)| (x[0] - y[0]).abs().max((x[1] - y[1]).abs()))
                .fold(0.0f32, f32::max);
            println!(
                "{scene_name} s=0 {t}: vs normal max {} LSB, landed uv max diff {max_uv_diff:e}, uv error p99 {:.2e} max {:.2e} texels (normal: max {:.2e})",
                c.metrics.max_abs_lsb,
                a.report.uv_error_texels.p99.unwrap(),
                a.report.uv_error_texels.max.unwrap(),
                normal.report.uv_error_texels.max.unwrap()
            );
            assert!(
                c.metrics.max_abs_lsb <= 1,
                "{scene_name}: {t} differs from normal by {} LSB",
                c.metrics.max_abs_lsb
            );
            assert_eq!(max_uv_diff, 0.0, "{scene_name}: {t} moved the uv at s = 0");
            if scene_name == "bricks-plane" {
                // Measured: max 1.6e-3 texel on lavapipe (interpolation).
                assert!(
                    a.report.uv_error_texels.max.unwrap() < 0.01,
                    "{t}: uv error {} texels at s = 0",
                    a.report.uv_error_texels.max.unwrap()
                );
            }
        }
    }
    assert_clean(&ctx);
}

/// The step budget doubles from 4 to 128: p99 must not rise by more than
/// EPS texels per doubling. Measured on bricks-plane at 45 degrees, 128x128
/// (steep layers, pom min = max layers, relief linear steps with 5 bisections):
/// steep 6.50 1.73 0.81 0.40 0.20 0.099; pom 6.50 0.34 0.080 0.026 0.0066
/// 0.0008; relief 10.9 0.064 0.031 0.015 0.0075 0.0037.
const MONOTONE_EPS_TEXELS: f64 = 0.01;

#[test]
fn march_error_falls_as_the_step_budget_doubles_and_pom_and_relief_reach_a_texel() {
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    let cache = scratch("parallax-convergence");
    let budgets = [4, 8, 16, 32, 64, 128];
    for t in ["steep-parallax", "pom", "relief"] {
        let mut errors = Vec::new();
        for n in budgets {
            let sets: Vec<String> = match t {
                "steep-parallax" => vec![format!("{t}.layers={n}")],
                "pom" => vec![format!("{t}.min_layers={n}"), format!("{t}.max_layers={n}")],
                _ => vec![
                    format!("{t}.linear_steps={n}"),
                    format!("{t}.binary_steps=5"),
                ],
            };
            let sets: Vec<&str> = sets.iter().map(String::as_str).collect();
            errors.push(p99(&accuracy(
                &renderer,
                &shipped("bricks-plane", t, &sets),
                &cache,
            )));
        }
        println!("{t}: p99 uv error (texels) for budgets {budgets:?}: {errors:.4?}");
        for (i, w) in errors.windows(2).enumerate() {
            assert!(
                w[1] <= w[0] + MONOTONE_EPS_TEXELS,
                "{t}: p99 rose from {} to {} texels as the budget went {} -> {}",
                w[0],
                w[1],
                budgets[i],
                budgets[i + 1]
            );
        }
        assert!(
            errors[errors.len() - 1] < 0.5 * errors[0],
            "{t}: 32x the steps did not halve the error: {errors:?}"
        );
    }

    // Linear steps >= 2x the texels the ray crosses over the slab. pom does
    // it per pixel (layer_mode 1, steps_per_texel 2); relief gets one count
    // for the frame from the steepest incidence the truth sees.
    let base = shipped("bricks-plane", "relief", &[]);
    let truth = accuracy(&renderer, &base, &cache);
    let max_incidence = truth
        .truth
        .samples()
        .iter()
        .flatten()
        .map(|s| s.incidence_deg)
        .fold(0.0, f64::max);
    let m = &base.desc.materials["bricks"];
    // |P_u| = size / tile = 1 world unit per uv; 256 texels per uv.
    let texel_world = 1.0 / 256.0;
    let crossed = m.height_scale * max_incidence.to_radians().tan() / texel_world;
    let linear = (2.0 * crossed).ceil() as u32;
    let pom = accuracy(
        &renderer,
        &shipped(
            "bricks-plane",
            "pom",
            &[
                "pom.layer_mode=1",
                "pom.steps_per_texel=2",
                "pom.min_layers=1",
                "pom.max_layers=256",
            ],
        ),
        &cache,
    );
    let relief = accuracy(
        &renderer,
        &shipped(
            "bricks-plane",
            "relief",
            &[
                &format!("relief.linear_steps={linear}"),
                "relief.binary_steps=5",
            ],
        ),
        &cache,
    );
    println!(
        "bricks-plane 45 deg: steepest incidence {max_incidence:.1} deg, {crossed:.1} texels crossed; pom (2 per texel) p99 {:.4}, relief ({linear} linear) p99 {:.4} texels",
        p99(&pom),
        p99(&relief)
    );
    // Measured: pom 0.012, relief 0.011 texels.
    assert!(p99(&pom) < 1.0, "pom p99 {} texels", p99(&pom));
    assert!(p99(&relief) < 1.0, "relief p99 {} texels", p99(&relief));
    assert_clean(&ctx);
}

/// bricks-plane (z0 = 1) puts the brick tops, h = 1, exactly on the shell
/// the marches start from. A search that first samples lambda = 1 / n skips a
/// brick top wherever the brick's edge lies closer than one step along the
/// ray and lands on the mortar behind it. relief samples lambda = 0 as pom and
/// steep do. At 15 degrees with 24 linear + 6 binary steps (128x128),
/// measured p99: 11.91 texels starting at 1 / n (the shader before the fix,
/// through ASPERITY_GLSL_DIR), 0.028 from lambda = 0.
#[test]
fn relief_finds_relief_on_the_shell_closer_than_one_step() {
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    let cache = scratch("parallax-shell-top");
    let scene = shipped(
        "bricks-plane",
        "relief",
        &[
            "camera.elevation_deg=15",
            "relief.linear_steps=24",
            "relief.binary_steps=6",
        ],
    );
    let max = scene.desc.materials["bricks"].z0;
    assert_eq!(max, 1.0, "the shell is the base: brick tops (h = 1) on it");
    let a = accuracy(&renderer, &scene, &cache);
    println!("relief 24 + 6 at 15 deg: p99 {:.4} texels", p99(&a));
    assert!(
        p99(&a) < 0.1,
        "relief 24 + 6 at 15 deg: p99 {} texels",
        p99(&a)
    );
    assert_clean(&ctx);
}

/// Per pixel where the truth lands at least half a texel from the base uv:
/// (mean signed error along the view's tangent direction in texels, the
/// fraction of the true offset reached: sum of offsets along that direction
/// over the sum of true offsets). Negative error / fraction < 1: the
/// surface lands too shallow. Valid on planes with |P_u| = |P_v| and a
/// square map (uv space is then a scaled isometry of the plane).
fn along_view(a: &Accuracy, texels_per_uv: f64) -> (f64, f64, usize) {
    let truth = a.truth.samples();
    let landed = a.render.landed.as_ref().unwrap();
    let base = a.render.base_uv.as_ref().unwrap();
    let (mut err, mut frac, mut reach, mut n) = (0.0, 0.0, 0.0, 0usize);
    for ((g, l), b) in truth.iter().zip(landed).zip(base) {
        let Some(g) = g else { continue };
        if !status::is_hit(l[3].round() as u32) || b[2] == 0.0 {
            continue;
        }
        let base_uv = DVec2::new(b[0] as f64, b[1] as f64);
        let uv = DVec2::new(l[0] as f64, l[1] as f64);
        let truth_offset = (g.uv - base_uv) * texels_per_uv;
        if truth_offset.length() < 0.5 {
            continue;
        }
        let dir = truth_offset.normalize();
        err += ((uv - g.uv) * texels_per_uv).dot(dir);
        frac += ((uv - base_uv) * texels_per_uv).dot(dir);
        reach += truth_offset.length();
        n += 1;
    }
    (err / n as f64, frac / reach, n)
}

#[test]
fn parallax_fails_at_grazing_and_offset_limiting_flattens_as_numbers() {
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    let cache = scratch("parallax-failures");
    let at = |t: &str, elevation: u32| {
        accuracy(
            &renderer,
            &shipped(
                "bricks-plane",
                t,
                &[&format!("camera.elevation_deg={elevation}")],
            ),
            &cache,
        )
    };
    let parallax_60 = p99(&at("parallax", 60));
    let parallax_15 = p99(&at("parallax", 15));
    let relief_15 = p99(&at("relief", 15));
    println!(
        "p99 uv error: parallax 60 deg {parallax_60:.3}, 15 deg {parallax_15:.3} ({:.1}x); relief 15 deg {relief_15:.4} ({:.0}x below parallax)",
        parallax_15 / parallax_60,
        parallax_15 / relief_15
    );
    // Measured: 6.44, 40.1 (6.2x), relief 0.027 (1500x).
    assert!(
        parallax_15 >= 3.0 * parallax_60,
        "parallax p99 at 15 deg {parallax_15} is not 3x its 60 deg {parallax_60}"
    );
    assert!(
        parallax_15 >= 3.0 * relief_15,
        "parallax p99 at 15 deg {parallax_15} is not 3x relief's {relief_15}"
    );

    let mut rows = Vec::new();
    for elevation in [45, 15] {
        let mut line =
            format!("{elevation} deg, along the view (mean signed texels, fraction reached):");
        let mut by = std::collections::HashMap::new();
        for t in ["parallax-offset-limited", "parallax", "relief"] {
            let (e, f, n) = along_view(&at(t, elevation), 256.0);
            line.push_str(&format!(" {t} {e:+.2} {f:.3} ({n} px);"));
            by.insert(t, (e, f));
        }
        println!("{line}");
        rows.push((elevation, by));
    }
    for (elevation, by) in &rows {
        let (lim_err, lim_frac) = by["parallax-offset-limited"];
        let (relief_err, relief_frac) = by["relief"];
        // Measured (128x128): offset limiting -0.90 texels, 0.835 of the true
        // offset at 45 deg and -3.43, 0.645 at 15 deg; parallax overshoots
        // (+0.94, 1.17 and +11.6, 2.20); relief +0.01, 1.002 and +0.06, 1.007.
        assert!(
            lim_err < -0.5 && lim_frac < 0.9,
            "{elevation} deg: offset limiting lands {lim_err} texels / {lim_frac} of the way: no flattening"
        );
        assert!(
            relief_err.abs() < 0.1 && (relief_frac - 1.0).abs() < 0.05,
            "{elevation} deg: relief lands {relief_err} texels, {relief_frac} of the true offset"
        );
    }
    let flat = |i: usize| rows[i].1["parallax-offset-limited"].0;
    assert!(
        flat(1) < 2.0 * flat(0),
        "the flattening must grow towards grazing: {} at 45 deg, {} at 15 deg",
        flat(0),
        flat(1)
    );
    assert_clean(&ctx);
}

#[test]
fn mirrored_uv_moves_the_right_way_for_every_technique() {
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    let cache = scratch("parallax-mirror");
    for t in FAMILY {
        let a = accuracy(&renderer, &shipped("mirrored-uv", t, &[]), &cache);
        // mirrored-uv: size 2, tile 1, 256 texels: 128 texels per world unit
        // along both axes; uv space is a mirrored isometry, dot products hold.
        let (e, f, n) = along_view(&a, 256.0);
        println!(
            "mirrored-uv {t}: p99 {:.4} texels, along the view {e:+.2} texels, fraction {f:.3} ({n} px)",
            p99(&a)
        );
        // A flipped handedness sends the offset backwards (fraction < 0).
        // Measured: offset-limited 0.73, parallax 1.02, the marches 1.00-1.02.
        assert!(f > 0.5, "{t}: mirrored uv reaches {f} of the true offset");
        if matches!(t, "pom" | "relief") {
            // Measured: pom 0.010, relief 0.0037 texels.
            assert!(p99(&a) < 0.1, "{t}: mirrored p99 {}", p99(&a));
        }
    }
    assert_clean(&ctx);
}

/// The view's cos at a rasterised point of a y-up plane with no transform.
fn view_cos(scene: &LoadedScene, eye: glam::DVec3, uv: DVec2, lift: f64) -> f64 {
    let p = scene.desc.objects[0].surface.eval(uv);
    let q = p.p + p.n * lift;
    (eye - q).normalize().dot(p.n)
}

#[test]
fn grazing_sweep_from_90_to_half_a_degree_stays_finite_bounded_and_consistent() {
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    let elevations = [90.0, 60.0, 30.0, 15.0, 5.0, 2.0, 1.0, 0.5];
    for t in FAMILY {
        let info = asperity::technique::find(t).unwrap();
        let mut summary = Vec::new();
        let mut drawn = 0usize;
        for z0 in [1.0, 0.5] {
            for el in elevations {
                // Open sides: the bounds below are those of a march from the
                // rasterised shell; a march from a wall point (relief_sides
                // walls) starts lower, at its own V . n
                // (tests/relief_sides.rs checks the walls).
                let scene = shipped(
                    "bricks-plane",
                    t,
                    &[
                        &format!("camera.elevation_deg={el}"),
                        &format!("materials.bricks.z0={z0}"),
                        "objects.0.relief_sides=\"open\"",
                    ],
                );
                let m = &scene.desc.materials["bricks"];
                let (s, z0) = (m.height_scale, m.z0);
                let out = render(&renderer, &scene);
                let eye = out.camera.eye;
                let landed = out.landed.as_ref().unwrap();
                let base = out.base_uv.as_ref().unwrap();
                let lift = if info.rides_shell {
                    s * (1.0 - z0)
                } else {
                    0.0
                };
                let (mut hit, mut clamped, mut worst) = (0usize, 0usize, 0.0f64);
                for (l, b) in landed.iter().zip(base) {
                    assert!(
                        l.iter().chain(b).all(|x| x.is_finite()),
                        "{t} at {el} deg, z0 {z0}: non-finite analysis {l:?} {b:?}"
                    );
                    let st = l[3].round() as u32;
                    if st == status::BACKGROUND {
                        continue;
                    }
                    let base_uv = DVec2::new(b[0] as f64, b[1] as f64);
                    let cos = view_cos(&scene, eye, base_uv, lift);
                    let sin = (1.0 - cos * cos).max(0.0).sqrt();
                    let (eps, reach) = match t {
                        "parallax" => {
                            (info.param("min_cos").unwrap().default, s * z0.max(1.0 - z0))
                        }
                        "parallax-offset-limited" => (0.0, s * z0.max(1.0 - z0)),
                        _ => (MARCH_MIN_COS, s),
                    };
                    let bound = if t == "parallax-offset-limited" {
                        reach * sin
                    } else {
                        reach * sin / cos.max(eps)
                    };
                    let p = scene.desc.objects[0].surface.eval(base_uv);
                    let d = DVec2::new(l[0] as f64, l[1] as f64) - base_uv;
                    let offset = (p.pu * d.x + p.pv * d.y).length();
                    worst = worst.max(offset / bound.max(1e-12));
                    assert!(
                        offset <= bound * 1.01 + 1e-5,
                        "{t} at {el} deg, z0 {z0}: offset {offset} beyond its bound {bound} (cos {cos})"
                    );
                    // Planes never have a degenerate frame and marches never
                    // leave the slab: hit, or clamped exactly where the
                    // clamp acts (a 2 % band around eps allows for the
                    // interpolated view vector).
                    match st {
                        status::HIT => {
                            hit += 1;
                            assert!(
                                eps == 0.0 || cos > 0.98 * eps,
                                "{t} at {el} deg: hit at cos {cos} below eps {eps}"
                            );
                        }
                        status::CLAMPED => {
                            clamped += 1;
                            assert!(
                                eps > 0.0 && cos < 1.02 * eps,
                                "{t} at {el} deg: clamped at cos {cos} (eps {eps})"
                            );
                        }
                        other => panic!("{t} at {el} deg: status {other} on a plane"),
                    }
                }
                // At 0.5 degrees the camera is 0.023 above the base, so a
                // shell lifted by s (1 - z0) = 0.02 shows as a sliver or not at all.
                drawn += hit + clamped;
                summary.push(format!(
                    "z0 {z0} {el}deg: {hit} hit {clamped} clamped, max offset/bound {worst:.3}"
                ));
            }
        }
        println!("{t}:\n  {}", summary.join("\n  "));
        assert!(drawn > 10_000, "{t}: the sweep drew only {drawn} pixels");
    }
    assert_clean(&ctx);
}

#[test]
fn hardware_sampling_renders_cleanly_and_lands_near_measurement_mode() {
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    for t in FAMILY {
        let measured = render(&renderer, &shipped("bricks-plane", t, &[]));
        let hardware = render(
            &renderer,
            &shipped("bricks-plane", t, &["image.sampling=\"hardware\""]),
        );
        let a = measured.landed.as_ref().unwrap();
        let b = hardware.landed.as_ref().unwrap();
        let mut d: Vec<f64> = a
            .iter()
            .zip(b)
            .filter(|(x, y)| x[3] != 0.0 && y[3] != 0.0)
            .map(|(x, y)| {
                assert!(y.iter().all(|v| v.is_finite()), "{t}: hardware {y:?}");
                256.0 * ((x[0] - y[0]) as f64).hypot((x[1] - y[1]) as f64)
            })
            .collect();
        d.sort_by(f64::total_cmp);
        let median = d[d.len() / 2];
        println!(
            "{t}: hardware vs measurement landed uv, median {median:.4} texels over {} px",
            d.len()
        );
        // Hardware filtering (mips chosen by the rasterised uv's derivatives,
        // about 5 texels per pixel here) moves the landing by less than a
        // texel for most pixels. Measured medians: parallax 0.51, offset
        // limited 0.39, steep 0.40, pom 0.36, relief 0.34 texels.
        assert!(median < 1.0, "{t}: hardware landing moved {median} texels");
    }
    assert_clean(&ctx);
}

#[test]
fn techniques_json_lists_all_five_per_pixel_view_dependent_with_height() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_asperity"))
        .args(["techniques", "--json"])
        .output()
        .expect("asperity runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let list: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    for t in FAMILY {
        let entry = list
            .as_array()
            .and_then(|a| a.iter().find(|e| e["name"] == t))
            .unwrap_or_else(|| panic!("{t} not listed"));
        assert_eq!(entry["processing"], "per-pixel", "{t}");
        assert_eq!(entry["view_dependent"], true, "{t}");
        let maps = entry["maps"].as_array().expect("maps");
        assert!(maps.iter().any(|m| m == "height"), "{t}: maps {maps:?}");
    }
}
