//! Emboss bump mapping (the survey's multi-pass hardware method) and its
//! single-pass twin, in both modes (`float`, the default, and the survey's
//! `survey-8bit`): each claim the survey makes about it, and how close the
//! default comes to bump, as a number. Every render runs under the
//! validation layer at 256x256 or smaller.

mod support;

use asperity::accuracy::{AccuracyOptions, measure};
use asperity::metrics::compare;
use asperity::reference::truth::TruthOptions;
use asperity::render::renderer::{RenderOptions, RenderOutput, Renderer};
use asperity::scene::desc::LoadedScene;
use support::{assert_clean, context, scratch, shaders, shipped};

fn with_technique(scene: &LoadedScene, technique: &str) -> LoadedScene {
    let mut s = scene.clone();
    for m in s.desc.materials.values_mut() {
        m.technique = technique.to_string();
    }
    s
}

/// `overrides` plus `mode` for both emboss techniques (each has its own
/// `params.TECHNIQUE` table).
fn in_mode(overrides: &[&str], mode: &str) -> Vec<String> {
    let mut all: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    for t in ["emboss", "emboss-single-pass"] {
        all.push(format!("{t}.mode=\"{mode}\""));
    }
    all
}

fn shipped_in_mode(name: &str, overrides: &[&str], mode: &str) -> LoadedScene {
    let all = in_mode(overrides, mode);
    let refs: Vec<&str> = all.iter().map(String::as_str).collect();
    shipped(name, &refs)
}

fn render(r: &Renderer, scene: &LoadedScene, technique: &str, analysis: bool) -> RenderOutput {
    r.render(
        &with_technique(scene, technique),
        &RenderOptions {
            analysis,
            timed_frames: 0,
            ..Default::default()
        },
    )
    .unwrap_or_else(|e| panic!("{} {technique}: {e}", scene.file.display()))
}

/// RMSE over every RGB channel of every pixel, in 8-bit steps.
fn rmse(a: &image::RgbaImage, b: &image::RgbaImage) -> f64 {
    let mut sum = 0.0;
    let mut n = 0usize;
    for (p, q) in a.pixels().zip(b.pixels()) {
        for c in 0..3 {
            let d = p.0[c] as f64 - q.0[c] as f64;
            sum += d * d;
            n += 1;
        }
    }
    (sum / n as f64).sqrt()
}

/// Landed uv equals base uv and the status is "hit" wherever the base is
/// covered; returns the covered pixel count.
fn check_analysis(label: &str, out: &RenderOutput) -> usize {
    let landed = out.landed.as_ref().expect("landed target");
    let base = out.base_uv.as_ref().expect("base uv target");
    let mut covered = 0;
    for (l, b) in landed.iter().zip(base) {
        if b[2] == 0.0 {
            assert_eq!(l[3], 0.0, "{label}: status without a base");
            continue;
        }
        covered += 1;
        assert_eq!(l[3], 1.0, "{label}: status {} (expected hit)", l[3]);
        assert_eq!([l[0], l[1]], [b[0], b[1]], "{label}: landed uv != base uv");
    }
    covered
}

/// The two forms agree within 2 LSB; the frame recorder counts the
/// survey's 3 passes with a grey first light and 4 with a coloured one (or
/// when forced) in `survey-8bit`, and 5 and 6 in `float` (its clamp and
/// ambient passes besides). Measured on lavapipe (Mesa 22.3.6, 256x256):
/// survey-8bit max difference 0 LSB in every case (the single-pass shader
/// reproduces the blender's 8-bit arithmetic exactly); float at most 1 LSB
/// (RGBA16F's rounding of the terms against f32).
#[test]
fn multi_and_single_pass_agree_within_2_lsb_with_3_passes_for_grey_and_4_for_coloured_light() {
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    for (mode, extra) in [("survey-8bit", 0), ("float", 2)] {
        for (name, overrides, passes) in [
            // bricks-plane's light is [1.0, 0.97, 0.92]: coloured.
            ("bricks-plane", &[][..], 4),
            ("bricks-plane", &["lights.0.color=[0.9, 0.9, 0.9]"][..], 3),
            // cobble-sphere's first light is white (its second, blue, is
            // ignored: one light, as the hardware had it).
            ("cobble-sphere", &[][..], 3),
            ("cobble-sphere", &["emboss.colored_light=true"][..], 4),
        ] {
            let passes = passes + extra;
            let scene = shipped_in_mode(name, overrides, mode);
            let multi = render(&renderer, &scene, "emboss", true);
            let single = render(&renderer, &scene, "emboss-single-pass", true);
            let label = format!("{mode} {name} {overrides:?}");
            let c = compare(&multi.color, &single.color, None).unwrap();
            let names: Vec<&str> = multi.passes.iter().map(|p| p.name.as_str()).collect();
            println!(
                "{label}: emboss passes {} {names:?}; vs single-pass max {} LSB, {} pixels over 1 LSB",
                multi.passes_of("emboss"),
                c.metrics.max_abs_lsb,
                c.metrics.pixels_over_1lsb
            );
            assert_eq!(multi.passes_of("emboss"), passes, "{label}: {names:?}");
            assert_eq!(single.passes_of("emboss-single-pass"), 1, "{label}");
            assert_eq!(
                single.passes.len(),
                1,
                "{label}: no encode pass for single-pass"
            );
            assert!(
                c.metrics.max_abs_lsb <= 2,
                "{label}: emboss and emboss-single-pass differ by {} LSB",
                c.metrics.max_abs_lsb
            );
            let covered = check_analysis(&format!("{label} emboss"), &multi);
            assert!(covered > 10_000, "{label}: {covered} covered pixels");
            assert_eq!(
                check_analysis(&format!("{label} single"), &single),
                covered,
                "{label}"
            );
        }
    }
    assert_clean(&ctx);
}

/// A sine egg crate with 16 texels per period and s at 0.9 texel world sizes
/// (gain 0.9, inside the 8-bit range), no specular term, the light 63 degrees
/// from the normal: the survey's 8-bit emboss against bump over
/// shift_texels on a 2^(1/4) grid.
const SINE: &[&str] = &[
    r#"emboss.mode="survey-8bit""#,
    r#"materials.bricks.height={kind="sine", size=64}"#,
    "height_scale=0.0140625",
    "lights.0.direction=[0.8, 0.45, 0.3]",
    "specular=0",
    "image.size=[192,192]",
];

/// Measured on lavapipe (192x192): the best shift is 1.68 texels (RMSE 2.03
/// LSB), not 1: pass 3 multiplies the emboss term by N.L (0.46 here) where
/// bump adds it, and a longer shift makes up for it. RMSE 2.95 and 2.62 at
/// 1/4 and 1/2 of it, 3.61 and 8.93 at 2x and 4x.
#[test]
fn calibrated_shift_minimises_rmse_to_bump_and_error_grows_monotonically_away_from_it() {
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    let scene = shipped("bricks-plane", SINE);
    let bump = render(&renderer, &scene, "bump", false);
    // shift = 2^(k/4), k = -12..=16: 0.125 .. 16 texels.
    let error_at = |k: i32| {
        let shift = 2f64.powf(k as f64 / 4.0);
        let mut s = scene.clone();
        for m in s.desc.materials.values_mut() {
            m.params
                .entry("emboss".into())
                .or_default()
                .insert("shift_texels".into(), toml::Value::Float(shift));
        }
        (
            shift,
            rmse(&bump.color, &render(&renderer, &s, "emboss", false).color),
        )
    };
    let grid: Vec<(i32, f64, f64)> = (-12..=16)
        .map(|k| {
            let (shift, e) = error_at(k);
            (k, shift, e)
        })
        .collect();
    for (_, shift, e) in &grid {
        println!("shift {shift:7.3} texels: RMSE {e:.3} LSB");
    }
    let &(k_best, best_shift, best) = grid.iter().min_by(|a, b| a.2.total_cmp(&b.2)).unwrap();
    let at = |k: i32| grid.iter().find(|g| g.0 == k).map(|g| g.2);
    let quarter = at(k_best - 8).expect("1/4 of the best shift on the grid");
    let half = at(k_best - 4).expect("1/2 on the grid");
    let double = at(k_best + 4).expect("2x on the grid");
    let quadruple = at(k_best + 8).expect("4x on the grid");
    println!(
        "best shift {best_shift:.3} texels, RMSE {best:.3}; 1/4: {quarter:.3}, 1/2: {half:.3}, 2x: {double:.3}, 4x: {quadruple:.3}"
    );
    assert!(
        quarter > half && half > best && best < double && double < quadruple,
        "not monotone away from the best shift {best_shift}: {quarter} {half} {best} {double} {quadruple}"
    );
    // Every grid step from 1/4 to 4x: falling up to the best, rising after
    // (further out a shift near half the sine's period aliases back).
    for w in grid.windows(2) {
        let (k, e0, e1) = (w[1].0, w[0].2, w[1].2);
        if k <= k_best - 8 || k > k_best + 8 {
            continue;
        }
        if k <= k_best {
            assert!(
                e1 <= e0 + 0.05,
                "RMSE rises toward the best at k={k}: {e0} -> {e1}"
            );
        } else {
            assert!(
                e1 + 0.05 >= e0,
                "RMSE falls away from the best at k={k}: {e0} -> {e1}"
            );
        }
    }
    assert_clean(&ctx);
}

/// With the light straight overhead L_t.xy = 0, the shift vanishes and the
/// emboss term with it: in both modes the image equals emboss's flat
/// (height_scale = 0) diffuse result up to the rounding of the passes, while
/// bump still shows the relief. The bound is 2 LSB, not 1: in survey-8bit
/// passes 1 and 2 round their terms separately into the UNORM8
/// accumulation target, so with relief the unshifted sum can miss 128/255
/// by one step, which pass 3's DST·SRC×2 doubles (float rounds them to
/// RGBA16F's 11 bits). Measured on lavapipe (256x256), with the colour
/// encoded exactly on the CPU: survey-8bit at most 2 LSB from flat (26 % of
/// pixels at 2), float 0 LSB; bump differs from its flat
/// image by up to 134 LSB, 29.8 % of pixels over 1.
#[test]
fn with_the_light_overhead_emboss_shows_no_relief_while_bump_does() {
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    let overhead = ["lights.0.direction=[0.0, 1.0, 0.0]"];
    let relief = shipped("bricks-plane", &overhead);
    let flat = shipped("bricks-plane", &[overhead[0], "height_scale=0"]);
    for mode in ["float", "survey-8bit"] {
        let relief = shipped_in_mode("bricks-plane", &overhead, mode);
        let flat = shipped_in_mode("bricks-plane", &[overhead[0], "height_scale=0"], mode);
        let emboss = compare(
            &render(&renderer, &flat, "emboss", false).color,
            &render(&renderer, &relief, "emboss", false).color,
            None,
        )
        .unwrap();
        println!(
            "light overhead, {mode}: emboss vs flat max {} LSB ({} pixels over 1)",
            emboss.metrics.max_abs_lsb, emboss.metrics.pixels_over_1lsb
        );
        assert!(
            emboss.metrics.max_abs_lsb <= 2,
            "{mode}: emboss with the light overhead differs from flat by {} LSB",
            emboss.metrics.max_abs_lsb
        );
    }
    let bump = compare(
        &render(&renderer, &flat, "bump", false).color,
        &render(&renderer, &relief, "bump", false).color,
        None,
    )
    .unwrap();
    let pixels = 256.0 * 256.0;
    println!(
        "light overhead: bump vs flat max {} LSB ({:.1} % of pixels over 1)",
        bump.metrics.max_abs_lsb,
        100.0 * bump.metrics.pixels_over_1lsb as f64 / pixels
    );
    assert!(
        bump.metrics.max_abs_lsb >= 20 && bump.metrics.pixels_over_1lsb as f64 > 0.1 * pixels,
        "bump shows no relief with the light overhead: max {} LSB, {} pixels",
        bump.metrics.max_abs_lsb,
        bump.metrics.pixels_over_1lsb
    );
    assert_clean(&ctx);
}

/// Shading accuracy against the exact ground truth on bricks-plane, beside
/// bump's (emboss has no parallax: both land on the base uv, so the uv error
/// is the same and only the shading figures differ). Emboss drops the
/// specular term and applies one light. The truth shows the carved relief's
/// parallax, which none of these three has, so it dominates every figure:
/// flat pixel-lit scores best. Measured on lavapipe (256x256) FLIP mean
/// emboss (float, the default) 0.1878 (PSNR 20.92 dB), bump 0.1470 (20.39
/// dB), flat pixel-lit 0.1332 (23.40 dB); survey-8bit emboss, whose gain
/// clamps at 1 where the bricks need 10, scored 0.1534 (23.37 dB) by being
/// nearly flat. The float mode draws the relief at full strength without
/// parallax and, being first order (no normalisation of N'), brighter than
/// bump on the bricks' steep bevels (s |grad H| up to 2), hence its figure.
#[test]
fn emboss_shading_accuracy_on_bricks_plane_is_reported_beside_bump() {
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    let scene = shipped("bricks-plane", &[]);
    let cache = scratch("emboss-accuracy");
    let options = AccuracyOptions {
        truth: TruthOptions {
            shadows: false,
            exact_normals: false,
            progress: None,
            cache_dir: Some(cache),
        },
        timed_frames: 0,
    };
    let mut reports = Vec::new();
    for technique in ["bump", "emboss", "emboss-single-pass", "pixel-lit"] {
        let a = measure(&renderer, &with_technique(&scene, technique), &options)
            .unwrap_or_else(|e| panic!("{technique}: {e}"));
        let r = a.report;
        println!(
            "bricks-plane {technique:<20} FLIP mean {:.4} p99 {:.4}, PSNR {:.2} dB, SSIM {:.4}, uv error p95 {:.3} texels",
            r.flip.mean,
            r.flip.p99,
            r.psnr.unwrap_or(f64::INFINITY),
            r.ssim,
            r.uv_error_texels.p95.unwrap()
        );
        assert!(r.flip.mean.is_finite() && r.psnr.is_some(), "{technique}");
        reports.push(r);
    }
    let (bump, emboss, single, flat) = (&reports[0], &reports[1], &reports[2], &reports[3]);
    println!(
        "emboss / bump FLIP mean ratio {:.3} (flat pixel-lit / bump {:.3})",
        emboss.flip.mean / bump.flip.mean,
        flat.flip.mean / bump.flip.mean
    );
    // A guard, not a claim of quality: measured ratio 1.278.
    assert!(
        emboss.flip.mean <= 1.4 * bump.flip.mean,
        "emboss FLIP mean {} is over 1.4x bump's {}",
        emboss.flip.mean,
        bump.flip.mean
    );
    assert!(
        (emboss.flip.mean - single.flip.mean).abs() < 1e-3,
        "the two emboss forms score differently: {} vs {}",
        emboss.flip.mean,
        single.flip.mean
    );
    // Same landing (base uv) for all three: the same uv error.
    assert_eq!(
        emboss.uv_error_texels.p95.unwrap(),
        bump.uv_error_texels.p95.unwrap()
    );
    assert_clean(&ctx);
}

/// The photo map of these tests: a 256x256 crop of scikit-image's grass
/// photograph (8-bit grey), as height and albedo on brick-photo's plane.
const GRASS: &[&str] = &[
    r#"materials.photo.height_map="../maps/grass-photo.png""#,
    r#"materials.photo.albedo_map="../maps/grass-photo.png""#,
];

/// The maps emboss is measured on against bump: (label, scene, overrides).
/// Emboss has no specular term, so every figure is taken with
/// `specular=0` (bump's highlight would otherwise add the same error to
/// both modes).
fn maps() -> Vec<(&'static str, &'static str, Vec<&'static str>)> {
    let mut grass = GRASS.to_vec();
    grass.push("specular=0");
    vec![
        ("bricks-plane", "bricks-plane", vec!["specular=0"]),
        ("terrain", "terrain", vec!["specular=0"]),
        ("brick-photo", "brick-photo", vec!["specular=0"]),
        ("grass-photo", "brick-photo", grass),
    ]
}

fn linear(c: u8) -> f64 {
    let c = c as f64 / 255.0;
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// Relief contrast: the RMS over `covered` pixels of the linear difference
/// between an image and the same technique's flat (height_scale = 0) one.
fn relief_contrast(relief: &image::RgbaImage, flat: &image::RgbaImage, covered: &[bool]) -> f64 {
    let (mut sum, mut n) = (0.0, 0usize);
    for ((p, q), c) in relief.pixels().zip(flat.pixels()).zip(covered) {
        if *c {
            for k in 0..3 {
                let d = linear(p.0[k]) - linear(q.0[k]);
                sum += d * d;
                n += 1;
            }
        }
    }
    (sum / n.max(1) as f64).sqrt()
}

/// Pixels of `img` covered by the base and pure black (0, 0, 0).
fn black_pixels(img: &image::RgbaImage, covered: &[bool]) -> usize {
    img.pixels()
        .zip(covered)
        .filter(|(p, c)| **c && p.0[..3] == [0, 0, 0])
        .count()
}

fn covered_of(out: &RenderOutput) -> Vec<bool> {
    out.base_uv
        .as_ref()
        .expect("base uv target")
        .iter()
        .map(|b| b[2] != 0.0)
        .collect()
}

/// The default emboss against bump under the same light, per map: FLIP
/// mean, and the relief contrast ratio (emboss's over bump's). To first
/// order emboss's relief term is bump's times the base surface's n.l
/// (src/technique/emboss.rs), 0.74 to 0.81 under these lights; steep
/// bevels (bricks, s |grad H| up to 2) push it up, as emboss has no
/// normalisation of N'. Measured on lavapipe (Mesa 22.3.6, 256x256):
///
/// | map          | FLIP float | FLIP survey-8bit | FLIP flat | contrast float | 8-bit |
/// |--------------|-----------:|-----------------:|----------:|---------------:|------:|
/// | bricks-plane | 0.1733     | 0.1945           | 0.1811    | 1.105          | 0.140 |
/// | terrain      | 0.0690     | 0.1274           | 0.1278    | 0.763          | 0.026 |
/// | brick-photo  | 0.0360     | 0.0501           | 0.0474    | 0.829          | 0.197 |
/// | grass-photo  | 0.0560     | 0.0583           | 0.0639    | 0.705          | 0.323 |
///
/// (flat: pixel-lit, no relief at all). Asserted: float's FLIP mean under
/// the bound per map (the measured value plus about 10 %), below
/// survey-8bit's and pixel-lit's, and its contrast ratio within a factor 1.5
/// of bump's either way (survey-8bit falls below 1/3 on every map).
#[test]
fn default_emboss_matches_bump_within_measured_flip_bounds_on_four_maps() {
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    let bounds = [
        ("bricks-plane", 0.19),
        ("terrain", 0.076),
        ("brick-photo", 0.040),
        ("grass-photo", 0.062),
    ];
    for (label, name, overrides) in maps() {
        let bound = bounds.iter().find(|b| b.0 == label).unwrap().1;
        let mut flat_overrides = overrides.clone();
        flat_overrides.push("height_scale=0");
        let bump = render(&renderer, &shipped(name, &overrides), "bump", true);
        let covered = covered_of(&bump);
        let bump_flat = render(&renderer, &shipped(name, &flat_overrides), "bump", false);
        let bump_contrast = relief_contrast(&bump.color, &bump_flat.color, &covered);
        let flat = render(&renderer, &shipped(name, &overrides), "pixel-lit", false);
        let flat_flip = compare(&bump.color, &flat.color, None)
            .unwrap()
            .metrics
            .flip
            .mean;
        let mut flip = Vec::new();
        let mut ratio = Vec::new();
        for mode in ["float", "survey-8bit"] {
            let e = render(
                &renderer,
                &shipped_in_mode(name, &overrides, mode),
                "emboss",
                false,
            );
            let e_flat = render(
                &renderer,
                &shipped_in_mode(name, &flat_overrides, mode),
                "emboss",
                false,
            );
            flip.push(
                compare(&bump.color, &e.color, None)
                    .unwrap()
                    .metrics
                    .flip
                    .mean,
            );
            ratio.push(relief_contrast(&e.color, &e_flat.color, &covered) / bump_contrast);
        }
        println!(
            "{label}: emboss vs bump FLIP mean float {:.4}, survey-8bit {:.4} (pixel-lit {flat_flip:.4}); relief contrast / bump's float {:.3}, survey-8bit {:.3}",
            flip[0], flip[1], ratio[0], ratio[1]
        );
        assert!(
            flip[0] <= bound,
            "{label}: emboss FLIP mean {} over the bound {bound}",
            flip[0]
        );
        assert!(
            flip[0] < flip[1] && flip[0] < flat_flip,
            "{label}: float emboss ({}) not closer to bump than survey-8bit ({}) and pixel-lit ({flat_flip})",
            flip[0],
            flip[1]
        );
        assert!(
            (1.0 / 1.5..=1.5).contains(&ratio[0]),
            "{label}: float emboss's relief contrast is {}x bump's",
            ratio[0]
        );
        assert!(
            ratio[1] < 1.0 / 3.0,
            "{label}: survey-8bit's contrast {}x bump's (its gain cap should show)",
            ratio[1]
        );
    }
    assert_clean(&ctx);
}

/// survey-8bit keeps the survey's passes (3 with a grey light, 4 with a
/// coloured one) into an RGBA8 UNORM target and its documented limit: the
/// gain `g = s / t` is clamped to 1. On bricks-plane (t = 1/256 world
/// units) height scales of 2/256 (g = 2) and 4/256 (g = 4) give the same
/// image byte for byte in survey-8bit (both clamp to 1), while 1/512
/// (g = 1/2) differs; the float mode, uncapped, tells g = 2 from g = 4.
/// `--explain` names each mode's accumulation format. Measured on lavapipe:
/// survey-8bit g = 1/2 vs 2 differs by up to 8 LSB; float g = 2 vs 4 by up
/// to 21 LSB.
#[test]
fn survey_8bit_mode_runs_the_survey_passes_and_clamps_its_gain_at_1() {
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    let grey = ["lights.0.color=[0.9, 0.9, 0.9]", "specular=0"];
    for (overrides, passes) in [(&grey[..], 3), (&["specular=0"][..], 4)] {
        let scene = shipped_in_mode("bricks-plane", overrides, "survey-8bit");
        let out = render(&renderer, &scene, "emboss", false);
        let names: Vec<&str> = out.passes.iter().map(|p| p.name.as_str()).collect();
        assert_eq!(out.passes_of("emboss"), passes, "{overrides:?}: {names:?}");
        assert!(
            !names
                .iter()
                .any(|n| n.contains("clamp") || n.contains("ambient")),
            "{names:?}"
        );
    }
    let at = |mode: &str, scale: f64| {
        let s = format!("height_scale={scale}");
        let scene = shipped_in_mode("bricks-plane", &[grey[0], grey[1], &s], mode);
        render(&renderer, &scene, "emboss", false).color
    };
    let (half, two, four) = (
        at("survey-8bit", 0.5 / 256.0),
        at("survey-8bit", 2.0 / 256.0),
        at("survey-8bit", 4.0 / 256.0),
    );
    assert!(
        two == four,
        "survey-8bit: gains 2 and 4 are not both clamped to 1"
    );
    let c = compare(&half, &two, None).unwrap();
    println!(
        "survey-8bit: gain 1/2 vs 2 max {} LSB ({} pixels over 1)",
        c.metrics.max_abs_lsb, c.metrics.pixels_over_1lsb
    );
    assert!(
        c.metrics.max_abs_lsb >= 2,
        "survey-8bit: gain 1/2 and 2 look alike ({} LSB)",
        c.metrics.max_abs_lsb
    );
    let c = compare(&at("float", 2.0 / 256.0), &at("float", 4.0 / 256.0), None).unwrap();
    println!(
        "float: gain 2 vs 4 max {} LSB ({} pixels over 1)",
        c.metrics.max_abs_lsb, c.metrics.pixels_over_1lsb
    );
    assert!(
        c.metrics.max_abs_lsb >= 4,
        "float: gain 4 looks like gain 2 ({} LSB)",
        c.metrics.max_abs_lsb
    );
    for (mode, words) in [("float", "RGBA16F"), ("survey-8bit", "RGBA8 UNORM")] {
        let scene = with_technique(&shipped_in_mode("bricks-plane", &[], mode), "emboss");
        let plan = asperity::render::plan::Plan::new(
            &scene,
            &asperity::render::plan::DeviceLimits::assumed_lavapipe(),
            &RenderOptions::default(),
        )
        .unwrap();
        assert!(
            plan.explain()
                .contains(&format!("accumulation target: {words}")),
            "{mode}: {}",
            plan.explain()
        );
    }
    assert_clean(&ctx);
}

/// The photo map (grass) has steps of nearly the full height range
/// between neighbouring texels: survey-8bit's `(1 + g (H - H')) S`
/// multiplies the ambient term away there and leaves pure-black pixels
/// where bump has none (measured: 148 on lavapipe, 256x256). The default
/// keeps the ambient term outside the emboss factor and clamps the factor
/// at 0: no pure-black pixel, as bump. Checked on the other maps too.
#[test]
fn default_emboss_leaves_no_black_pixels_where_bump_has_none() {
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    for (label, name, overrides) in maps() {
        let bump = render(&renderer, &shipped(name, &overrides), "bump", true);
        let covered = covered_of(&bump);
        let bump_black = black_pixels(&bump.color, &covered);
        let black: Vec<usize> = ["float", "survey-8bit"]
            .iter()
            .map(|mode| {
                let e = render(
                    &renderer,
                    &shipped_in_mode(name, &overrides, mode),
                    "emboss",
                    false,
                );
                black_pixels(&e.color, &covered)
            })
            .collect();
        let single = render(
            &renderer,
            &shipped_in_mode(name, &overrides, "float"),
            "emboss-single-pass",
            false,
        );
        let single_black = black_pixels(&single.color, &covered);
        println!(
            "{label}: pure-black pixels: bump {bump_black}, emboss float {}, survey-8bit {}, single-pass float {single_black}",
            black[0], black[1]
        );
        assert_eq!(bump_black, 0, "{label}");
        assert_eq!(black[0], 0, "{label}: float emboss has black pixels");
        assert_eq!(
            single_black, 0,
            "{label}: float single-pass has black pixels"
        );
        if label == "grass-photo" {
            assert!(
                black[1] >= 50,
                "grass-photo: survey-8bit leaves {} black pixels, documented about 150",
                black[1]
            );
        }
    }
    assert_clean(&ctx);
}

/// Two multi-pass materials in one frame share one accumulation target:
/// two emboss modes (two formats) in one scene are refused with a message
/// naming both materials, never a panic.
#[test]
fn two_emboss_modes_in_one_frame_are_refused() {
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    let mut text = std::fs::read_to_string(support::scene_path("bricks-plane")).unwrap();
    text.push_str(
        r#"
[materials.other]
technique = "emboss"
albedo = [0.5, 0.5, 0.5]
height = { kind = "sine", size = 64 }
height_scale = 0.01

[materials.other.params.emboss]
mode = "survey-8bit"

[[objects]]
name = "second"
surface = { kind = "plane", size = [1.0, 1.0] }
material = "other"
"#,
    );
    let dir = scratch("emboss-two-modes");
    let scene = support::inline(
        "two-modes",
        &text,
        &[r#"materials.bricks.technique="emboss""#],
        &dir,
    );
    let e = renderer
        .render(&scene, &RenderOptions::default())
        .err()
        .expect("two accumulation formats in one frame");
    let msg = e.to_string();
    println!("{msg}");
    assert!(
        msg.contains("materials.other") && msg.contains("bricks"),
        "{msg}"
    );
    assert_clean(&ctx);
}
