//! Emboss bump mapping (the survey's multi-pass hardware method) and its
//! single-pass twin: each claim the survey makes about it, as a number.
//! Every render runs under the validation layer at 256x256 or smaller.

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

/// The two forms agree within 2 LSB; the frame recorder counts 3 passes
/// with a grey first light and 4 with a coloured one (or when forced).
/// Measured on lavapipe (Mesa 22.3.6, 256x256): max difference 0 LSB in
/// every case (the single-pass shader reproduces the blender's 8-bit
/// arithmetic exactly).
#[test]
fn multi_and_single_pass_agree_within_2_lsb_with_3_passes_for_grey_and_4_for_coloured_light() {
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    for (name, overrides, passes) in [
        // bricks-plane's light is [1.0, 0.97, 0.92]: coloured.
        ("bricks-plane", &[][..], 4),
        ("bricks-plane", &["lights.0.color=[0.9, 0.9, 0.9]"][..], 3),
        // cobble-sphere's first light is white (its second, blue, is
        // ignored: one light, as the hardware had it).
        ("cobble-sphere", &[][..], 3),
        ("cobble-sphere", &["emboss.colored_light=true"][..], 4),
    ] {
        let scene = shipped(name, overrides);
        let multi = render(&renderer, &scene, "emboss", true);
        let single = render(&renderer, &scene, "emboss-single-pass", true);
        let label = format!("{name} {overrides:?}");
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
    assert_clean(&ctx);
}

/// A sine egg crate with 16 texels per period and s at 0.9 texel world sizes
/// (gain 0.9, inside the 8-bit range), no specular term, the light 63 degrees
/// from the normal: emboss against bump over shift_texels on a 2^(1/4) grid.
const SINE: &[&str] = &[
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
/// emboss term with it: the image equals emboss's flat (height_scale = 0)
/// diffuse result up to the 8-bit rounding of the passes, while bump still
/// shows the relief. The bound is 2 LSB, not 1: passes 1 and 2 round their
/// terms separately into the UNORM8 accumulation target, so with relief the
/// unshifted sum can miss 128/255 by one step, which pass 3's DST·SRC×2
/// doubles. Measured on lavapipe (256x256), with the colour encoded exactly
/// on the CPU: emboss at most 2 LSB from flat (26 % of pixels at 2); bump
/// differs from its flat image by up to 134 LSB, 29.8 % of pixels over 1.
#[test]
fn with_the_light_overhead_emboss_shows_no_relief_while_bump_does() {
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    let overhead = ["lights.0.direction=[0.0, 1.0, 0.0]"];
    let relief = shipped("bricks-plane", &overhead);
    let flat = shipped("bricks-plane", &[overhead[0], "height_scale=0"]);
    let emboss = compare(
        &render(&renderer, &flat, "emboss", false).color,
        &render(&renderer, &relief, "emboss", false).color,
        None,
    )
    .unwrap();
    let bump = compare(
        &render(&renderer, &flat, "bump", false).color,
        &render(&renderer, &relief, "bump", false).color,
        None,
    )
    .unwrap();
    let pixels = 256.0 * 256.0;
    println!(
        "light overhead: emboss vs flat max {} LSB ({} pixels over 1); bump vs flat max {} LSB ({:.1} % of pixels over 1)",
        emboss.metrics.max_abs_lsb,
        emboss.metrics.pixels_over_1lsb,
        bump.metrics.max_abs_lsb,
        100.0 * bump.metrics.pixels_over_1lsb as f64 / pixels
    );
    assert!(
        emboss.metrics.max_abs_lsb <= 2,
        "emboss with the light overhead differs from flat by {} LSB",
        emboss.metrics.max_abs_lsb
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
/// specular term, applies one light, and its gain clamps at 1 where the
/// bricks need 10. The truth shows the carved relief's parallax, which none
/// of these three has, so it dominates every figure: measured on lavapipe
/// (256x256) FLIP mean emboss 0.1534 (PSNR 23.37 dB), bump 0.1472 (20.39
/// dB), flat pixel-lit 0.1331 (23.40 dB).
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
    // A guard, not a claim of quality: measured ratio 1.04.
    assert!(
        emboss.flip.mean <= 1.25 * bump.flip.mean,
        "emboss FLIP mean {} is over 1.25x bump's {}",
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
