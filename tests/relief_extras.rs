//! The marching relief techniques' extras (`steep-parallax`, `pom`,
//! `relief`; src/technique/relief_extras.rs, glsl/common/relief.glsl) judged
//! against closed forms and the exact ground truth: self-shadowing per light,
//! pixel depth offset, silhouette clipping and distance fade, and a stored
//! reference for each feature on (`tests/references/extras/`, blessed with
//! `ASPERITY_BLESS=1`, see scripts/bless.sh). Validation is on in every test;
//! renders are 128x128 and the truth is cached in a scratch folder.

mod support;

use asperity::accuracy::{AccuracyOptions, measure};
use asperity::metrics::compare;
use asperity::metrics::geometry::status;
use asperity::reference::truth::{GroundTruth, TruthOptions, ground_truth};
use asperity::render::renderer::{RenderOptions, RenderOutput, Renderer};
use asperity::scene::desc::{LoadedScene, SceneDesc};
use asperity::technique::Catalog;
use glam::DVec3;
use std::path::{Path, PathBuf};
use support::{assert_clean, context, scratch, shaders};

const MARCHERS: [&str; 3] = ["steep-parallax", "pom", "relief"];
const SIZE: u32 = 128;

/// The bricks plane of `assets/scenes/bricks-plane.toml` without its light,
/// at 128x128 (`{lights}` and `{extra}` filled in by [`bricks`]).
const BRICKS: &str = r#"
[image]
size = [128, 128]
background = [0.02, 0.02, 0.025]

[camera]
kind = "orbit"
elevation_deg = {elevation}
azimuth_deg = 20
distance = 2.6
fov_deg = 45

{lights}

[materials.bricks]
technique = "{technique}"
albedo = [0.72, 0.36, 0.24]
height = { kind = "bricks", size = 256, columns = 4, rows = 8, mortar = 0.12, bevel = 0.15 }
height_scale = 0.04
z0 = 1.0
specular = 0.2
shininess = 24
ambient = 0.06

[[objects]]
name = "wall"
surface = { kind = "plane", size = [2.0, 2.0], tile = [2.0, 2.0] }
material = "bricks"
{extra}
"#;

/// A low light from +x, 20 degrees above the plane.
const LOW_LIGHT: &str = r#"
[[lights]]
kind = "directional"
direction = [0.9397, 0.3420, 0.0]
intensity = 3.0
"#;

fn inline(name: &str, text: &str, overrides: &[&str]) -> LoadedScene {
    let file = PathBuf::from(format!("{name}.toml"));
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    SceneDesc::load_str(text.to_string(), &file, Path::new("."), &overrides, &Catalog)
        .unwrap_or_else(|e| panic!("{name}: {e}"))
}

fn bricks(technique: &str, elevation: f64, lights: &str, extra: &str, overrides: &[&str]) -> LoadedScene {
    let text = BRICKS
        .replace("{elevation}", &format!("{elevation:?}"))
        .replace("{lights}", lights)
        .replace("{technique}", technique)
        .replace("{extra}", extra);
    inline("bricks-extras", &text, overrides)
}

fn shipped(name: &str, technique: &str, overrides: &[&str]) -> LoadedScene {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("assets/scenes")
        .join(format!("{name}.toml"));
    let mut all = vec![
        format!("technique=\"{technique}\""),
        format!("image.size=[{SIZE},{SIZE}]"),
    ];
    all.extend(overrides.iter().map(|s| s.to_string()));
    SceneDesc::load(&path, &all, &Catalog).unwrap_or_else(|e| panic!("{name}: {e}"))
}

fn render(r: &Renderer, scene: &LoadedScene) -> RenderOutput {
    r.render(
        scene,
        &RenderOptions {
            analysis: true,
            timed_frames: 0,
        },
    )
    .unwrap_or_else(|e| panic!("{}: {e}", scene.file.display()))
}

fn truth(scene: &LoadedScene, cache: &Path, shadows: bool) -> GroundTruth {
    ground_truth(
        scene,
        &TruthOptions {
            shadows,
            cache_dir: Some(cache.to_path_buf()),
            ..Default::default()
        },
    )
    .unwrap_or_else(|e| panic!("{}: {e}", scene.file.display()))
}

fn landed(out: &RenderOutput) -> &[[f32; 4]] {
    out.landed.as_deref().expect("analysis target")
}

fn base(out: &RenderOutput) -> &[[f32; 4]] {
    out.base_uv.as_deref().expect("analysis target")
}

fn status_of(px: &[f32; 4]) -> u32 {
    px[3].round().max(0.0) as u32
}

/// Object id per pixel from the base target (-1: nothing drawn).
fn object_ids(out: &RenderOutput) -> Vec<i64> {
    base(out).iter().map(|b| b[2].round() as i64 - 1).collect()
}

// ---------------------------------------------------------------------------
// Self-shadowing
// ---------------------------------------------------------------------------

/// The GPU's shadow decision per pixel for a one-light scene: the shadowed
/// render is darker than the unshadowed one (by more than 1 LSB in some
/// channel: only the light's own term can change).
fn darker(on: &image::RgbaImage, off: &image::RgbaImage) -> Vec<bool> {
    on.pixels()
        .zip(off.pixels())
        .map(|(a, b)| (0..3).any(|c| (a[c] as i32) < b[c] as i32 - 1))
        .collect()
}

struct MaskAgreement {
    /// Pixels compared: both hit, and the truth's shading normal faces the
    /// light (N.L > 0.05), so a shadow changes the colour.
    pixels: usize,
    /// Fraction the truth shadows.
    truth_shadowed: f64,
    /// Fraction where the GPU's decision differs from the truth's mask.
    disagreement: f64,
}

fn mask_agreement(gt: &GroundTruth, out: &RenderOutput, gpu: &[bool], to_light: DVec3) -> MaskAgreement {
    let l = to_light.normalize();
    let (mut pixels, mut shadowed, mut differ) = (0usize, 0usize, 0usize);
    for (i, (px, st)) in gt.pixels.iter().zip(landed(out)).enumerate() {
        let Some(p) = px else { continue };
        if !status::is_hit(status_of(st)) || p.normal.dot(l) <= 0.05 {
            continue;
        }
        pixels += 1;
        let t = p.shadow_mask & 1 != 0;
        shadowed += t as usize;
        differ += (t != gpu[i]) as usize;
    }
    MaskAgreement {
        pixels,
        truth_shadowed: shadowed as f64 / pixels.max(1) as f64,
        disagreement: differ as f64 / pixels.max(1) as f64,
    }
}

#[test]
fn shadows_match_the_truths_mask_and_spare_an_unoccluded_light() {
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    let cache = scratch("extras-shadows");
    let low = DVec3::new(0.9397, 0.3420, 0.0);
    let gt = truth(&bricks("relief", 45.0, LOW_LIGHT, "", &[]), &cache, true);
    for technique in MARCHERS {
        let off = render(&renderer, &bricks(technique, 45.0, LOW_LIGHT, "", &[]));
        let mut rates = Vec::new();
        for mode in [1, 2] {
            let set = format!("{technique}.shadows={mode}");
            let on = render(&renderer, &bricks(technique, 45.0, LOW_LIGHT, "", &[&set]));
            let a = mask_agreement(&gt, &on, &darker(&on.color, &off.color), low);
            rates.push(a.disagreement);
            println!(
                "{technique} shadows={mode}: {} pixels, truth shadows {:.3}, disagreement {:.4}",
                a.pixels, a.truth_shadowed, a.disagreement
            );
        }
        let none = mask_agreement(&gt, &off, &vec![false; off.color.len() / 4], low);
        println!("{technique} shadows off: disagreement {:.4}", none.disagreement);
        // Measured (128x128, 10000 compared pixels, the truth shadows 8.4 %):
        // off 0.0835; hard 0.0056 steep-parallax, 0.0046 pom and relief;
        // soft (any darkening) 0.0062 / 0.0051 / 0.0051.
        assert!(none.disagreement > 0.05, "{technique}: {}", none.disagreement);
        for (mode, rate) in [1, 2].into_iter().zip(rates) {
            assert!(rate < 0.01, "{technique} shadows={mode}: {rate}");
            assert!(rate < none.disagreement / 8.0, "{technique} shadows={mode}: {rate}");
        }
    }

    // Two lights: red low (shadowed in the grooves), blue straight overhead
    // (a height field never blocks a vertical ray). The blue channel carries
    // only the overhead light and the ambient term.
    let two = r#"
[[lights]]
kind = "directional"
direction = [0.9397, 0.3420, 0.0]
color = [1.0, 0.0, 0.0]
intensity = 3.0

[[lights]]
kind = "directional"
direction = [0.0, 1.0, 0.0]
color = [0.0, 0.0, 1.0]
intensity = 2.0
"#;
    for technique in MARCHERS {
        let off = render(&renderer, &bricks(technique, 45.0, two, "", &[]));
        for mode in [1, 2] {
            let set = format!("{technique}.shadows={mode}");
            let on = render(&renderer, &bricks(technique, 45.0, two, "", &[&set]));
            let mut max_blue = 0i32;
            let mut red_darker = 0usize;
            for (a, b) in on.color.pixels().zip(off.color.pixels()) {
                max_blue = max_blue.max((a[2] as i32 - b[2] as i32).abs());
                red_darker += ((a[0] as i32) < b[0] as i32 - 1) as usize;
            }
            println!("{technique} shadows={mode} two lights: blue max diff {max_blue} LSB, red darker in {red_darker} pixels");
            // Measured: 0 LSB in blue; red darker in 894 to 915 pixels.
            assert!(max_blue <= 1, "{technique} shadows={mode}: {max_blue} LSB");
            assert!(red_darker > 500, "{technique} shadows={mode}: {red_darker}");
        }
    }
    assert_clean(&ctx);
}
