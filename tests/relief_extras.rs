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
use asperity::reference::truth::{GroundTruth, TruthOptions};
use asperity::render::renderer::{RenderOutput, Renderer};
use asperity::scene::desc::{LoadedScene, SceneDesc};
use asperity::technique::Catalog;
use glam::DVec3;
use std::path::{Path, PathBuf};
use support::{
    assert_clean, context, curve_errors, pierced_plane, render_analysis, scratch, shaders,
    shipped_as, truth,
};

fn shipped(name: &str, technique: &str, overrides: &[&str]) -> LoadedScene {
    shipped_as(name, technique, SIZE, overrides)
}

use render_analysis as render;

const MARCHERS: [&str; 5] = ["steep-parallax", "pom", "relief", "maxmip", "cone-step"];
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
    SceneDesc::load_str(
        text.to_string(),
        &file,
        Path::new("."),
        &overrides,
        &Catalog,
    )
    .unwrap_or_else(|e| panic!("{name}: {e}"))
}

fn bricks(
    technique: &str,
    elevation: f64,
    lights: &str,
    extra: &str,
    overrides: &[&str],
) -> LoadedScene {
    let text = BRICKS
        .replace("{elevation}", &format!("{elevation:?}"))
        .replace("{lights}", lights)
        .replace("{technique}", technique)
        .replace("{extra}", extra);
    inline("bricks-extras", &text, overrides)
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

fn mask_agreement(
    gt: &GroundTruth,
    out: &RenderOutput,
    gpu: &[bool],
    to_light: DVec3,
) -> MaskAgreement {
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
    let mut hard = std::collections::HashMap::new();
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
        println!(
            "{technique} shadows off: disagreement {:.4}",
            none.disagreement
        );
        // Measured (128x128, 10000 compared pixels, the truth shadows 8.4 %):
        // off 0.0835; hard 0.0056 steep-parallax, 0.0046 pom and relief;
        // soft (any darkening) 0.0062 / 0.0051 / 0.0051.
        assert!(
            none.disagreement > 0.05,
            "{technique}: {}",
            none.disagreement
        );
        hard.insert(technique, rates[0]);
        for (mode, rate) in [1, 2].into_iter().zip(rates) {
            assert!(rate < 0.01, "{technique} shadows={mode}: {rate}");
            assert!(
                rate < none.disagreement / 8.0,
                "{technique} shadows={mode}: {rate}"
            );
        }
    }

    // cone-step's hard shadows (its own walk down the light ray) agree with
    // the truth's mask at least as well as pom's (measured: cone-step
    // 0.0038, pom 0.0046; 128x128, 10000 compared pixels).
    assert!(
        hard["cone-step"] <= hard["pom"],
        "cone-step hard shadows {} vs pom {}",
        hard["cone-step"],
        hard["pom"]
    );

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
            println!(
                "{technique} shadows={mode} two lights: blue max diff {max_blue} LSB, red darker in {red_darker} pixels"
            );
            // Measured: 0 LSB in blue; red darker in 894 to 915 pixels.
            assert!(max_blue <= 1, "{technique} shadows={mode}: {max_blue} LSB");
            assert!(red_darker > 500, "{technique} shadows={mode}: {red_darker}");
        }
    }
    assert_clean(&ctx);
}

// ---------------------------------------------------------------------------
// Pixel depth offset
// ---------------------------------------------------------------------------

/// [`support::pierced_plane`] pierced by a smooth sphere of radius 0.5 at
/// the origin.
fn pierced(technique: &str) -> String {
    pierced_plane(technique)
        + r#"
[materials.ball]
technique = "pixel-lit"
albedo = [0.3, 0.5, 0.8]
height = { kind = "constant", size = 4, value = 0.0 }
height_scale = 0.0

[[objects]]
name = "ball"
surface = { kind = "sphere", radius = 0.5 }
material = "ball"
density = [128, 64]
"#
}

/// Closed form per pixel: 0 the plane y = level (inside its 2x2 bounds),
/// 1 the sphere, whichever is nearer; None where the ray meets only one.
fn pierced_closed_form(scene: &LoadedScene, level: f64) -> Vec<Option<i64>> {
    let camera = asperity::scene::camera(&scene.desc);
    let mut out = Vec::new();
    for y in 0..camera.height {
        for x in 0..camera.width {
            let ray = camera.pixel_ray(x, y);
            let (o, d) = (ray.origin, ray.dir.normalize());
            let tp = (level - o.y) / d.y;
            let p = o + d * tp;
            let plane = (tp > 0.0 && p.x.abs() <= 1.0 && p.z.abs() <= 1.0).then_some(tp);
            let b = o.dot(d);
            let disc = b * b - (o.dot(o) - 0.25);
            let sphere = (disc >= 0.0).then(|| -b - disc.sqrt()).filter(|t| *t > 0.0);
            out.push(match (plane, sphere) {
                (Some(tp), Some(ts)) => Some(if tp < ts { 0 } else { 1 }),
                _ => None,
            });
        }
    }
    out
}

#[test]
fn depth_offset_puts_the_intersection_where_the_relief_is() {
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    let w = SIZE as usize;
    for technique in MARCHERS {
        let text = pierced(technique);
        let set = format!("{technique}.depth_offset=true");
        let on = render(&renderer, &inline("pierced", &text, &[&set]));
        let off = render(&renderer, &inline("pierced", &text, &[]));
        let scene = inline("pierced", &text, &[]);
        let shifted = pierced_closed_form(&scene, -0.3);
        let base_plane = pierced_closed_form(&scene, 0.0);
        let on_shifted = curve_errors(&object_ids(&on), &shifted, w);
        let off_shifted = curve_errors(&object_ids(&off), &shifted, w);
        let off_base = curve_errors(&object_ids(&off), &base_plane, w);
        println!(
            "{technique}: (compared, wrong, >1 px) depth offset vs relief {on_shifted:?}; \
             without vs relief {off_shifted:?}, without vs base plane {off_base:?}"
        );
        // Measured, each technique: with the offset 0 of 2102 pixels wrong;
        // without, 543 wrong (505 more than a pixel off) against the relief
        // and 1 (within a pixel) against the base plane.
        assert_eq!(on_shifted.2, 0, "{technique}: {on_shifted:?}");
        assert_eq!(off_base.2, 0, "{technique}: {off_base:?}");
        assert!(off_shifted.2 > 100, "{technique}: {off_shifted:?}");
    }

    // The bricks plane with the sphere: object agreement with the truth.
    let cache = scratch("extras-depth");
    let ball = r#"
[materials.ball]
technique = "pixel-lit"
albedo = [0.3, 0.5, 0.8]
height = { kind = "constant", size = 4, value = 0.0 }
height_scale = 0.0

[[objects]]
name = "ball"
surface = { kind = "sphere", radius = 0.5 }
material = "ball"
density = [128, 64]
"#;
    let gt = truth(&bricks("relief", 30.0, LOW_LIGHT, ball, &[]), &cache, false);
    for technique in MARCHERS {
        let mut counts = Vec::new();
        for on in [false, true] {
            let set = format!("{technique}.depth_offset={on}");
            let out = render(
                &renderer,
                &bricks(technique, 30.0, LOW_LIGHT, ball, &[&set]),
            );
            let ids = object_ids(&out);
            let wrong = gt
                .pixels
                .iter()
                .zip(&ids)
                .filter(|(p, id)| p.is_some_and(|p| **id >= 0 && p.sample.object as i64 != **id))
                .count();
            counts.push(wrong);
        }
        println!(
            "{technique} bricks + sphere: object disagreements with the truth {} without, {} with depth offset",
            counts[0], counts[1]
        );
        // Measured: 50 without, 1 (pom, relief) and 2 (steep-parallax) with.
        assert!(
            counts[0] >= 30 && counts[1] * 10 <= counts[0],
            "{technique}: {counts:?}"
        );
    }
    assert_clean(&ctx);
}

// ---------------------------------------------------------------------------
// Silhouettes
// ---------------------------------------------------------------------------

#[test]
fn silhouette_clipping_cuts_hit_miss_disagreement_at_the_patch_edge() {
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    let cache = scratch("extras-silhouette");
    for technique in MARCHERS {
        let mut rates = Vec::new();
        for on in [false, true] {
            let set = format!("{technique}.silhouette={on}");
            // Open sides: with walls (the default) the block is closed and
            // every march clips at its edges, silhouette or not.
            let open = "objects.0.relief_sides=\"open\"";
            let scene = shipped("spikes-grazing", technique, &[&set, open]);
            let a = measure(
                &renderer,
                &scene,
                &AccuracyOptions {
                    truth: TruthOptions {
                        cache_dir: Some(cache.clone()),
                        ..Default::default()
                    },
                    timed_frames: 0,
                },
            )
            .unwrap();
            // False hits: the technique draws where the truth sees background
            // (the far and side edges: the sunken relief ends inside the
            // rasterised patch). False misses: the truth sees the relief below
            // the near edge, where no polygon is rasterised; clipping cannot
            // add those (it would take the shell's side walls).
            let truth = a.truth.samples();
            let tq =
                asperity::metrics::geometry::decode_analysis(landed(&a.render), base(&a.render));
            let false_hits = truth
                .iter()
                .zip(&tq)
                .filter(|(g, t)| g.is_none() && t.is_some())
                .count();
            let false_misses = truth
                .iter()
                .zip(&tq)
                .filter(|(g, t)| g.is_some() && t.is_none())
                .count();
            rates.push((a.report.hit_miss_disagreement, false_hits, false_misses));
            println!(
                "{technique} silhouette={on}: hit/miss disagreement {:.4}, false hits {false_hits}, false misses {false_misses}",
                a.report.hit_miss_disagreement
            );
        }
        let ((d_off, fh_off, fm_off), (d_on, fh_on, fm_on)) = (rates[0], rates[1]);
        let factor = fh_off as f64 / fh_on.max(1) as f64;
        println!(
            "{technique}: false hits fall by {factor:.1}x, disagreement {d_off:.4} -> {d_on:.4}"
        );
        // Measured (128x128): false hits 514 -> 0 for each technique, false
        // misses 1152 -> 1154..1155, disagreement 0.3292 -> 0.2541 (the rest
        // is the near edge's false misses).
        assert!(
            fh_off > 300 && fh_on * 50 <= fh_off,
            "{technique}: {fh_off} -> {fh_on}"
        );
        assert!(fm_on <= fm_off + 10, "{technique}: {fm_off} -> {fm_on}");
        assert!(d_on < 0.85 * d_off, "{technique}: {d_off} -> {d_on}");
    }
    assert_clean(&ctx);
}

// ---------------------------------------------------------------------------
// Distance fade
// ---------------------------------------------------------------------------

/// Height texels per pixel from the base uv target: the larger of the
/// forward differences in x and y (the shader takes dFdx, dFdy of the same uv).
fn footprints(out: &RenderOutput, texels: f64, w: usize) -> Vec<Option<f64>> {
    let b = base(out);
    let h = b.len() / w;
    (0..b.len())
        .map(|i| {
            let (x, y) = (i % w, i / w);
            let (x0, y0) = (x & !1, y & !1);
            if x0 + 1 >= w || y0 + 1 >= h {
                return None;
            }
            let at = |xx: usize, yy: usize| {
                let p = b[yy * w + xx];
                (p[2] >= 1.0).then_some(glam::DVec2::new(p[0] as f64, p[1] as f64))
            };
            let (a, dx, dy) = (at(x0, y0)?, at(x0 + 1, y0)?, at(x0, y0 + 1)?);
            Some(((dx - a).length() * texels).max((dy - a).length() * texels))
        })
        .collect()
}

#[test]
fn fade_stops_the_march_beyond_the_footprint_and_leaves_the_near_region() {
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    let w = SIZE as usize;
    // Open sides: a closed block discards the far marches that land past its
    // edge (their iterations would leave the fade-off count), and the fade
    // skips no march on a wall.
    let open = "objects.0.relief_sides=\"open\"";
    for technique in MARCHERS {
        let off = render(&renderer, &bricks(technique, 20.0, LOW_LIGHT, "", &[open]));
        let set = format!("{technique}.fade=true");
        let f = format!("{technique}.fade_footprint=8.0");
        let on = render(
            &renderer,
            &bricks(technique, 20.0, LOW_LIGHT, "", &[&set, &f, open]),
        );
        // 256 texels over a tile of 1 uv.
        let fp = footprints(&off, 256.0, w);
        let mut hist = [0usize; 6];
        for v in fp.iter().flatten() {
            hist[((*v).log2().max(0.0) as usize).min(5)] += 1;
        }
        let faded: Vec<bool> = landed(&on)
            .iter()
            .map(|l| status_of(l) == status::FADED)
            .collect();
        let iters = |o: &RenderOutput, sel: &dyn Fn(usize) -> bool| -> f64 {
            base(o)
                .iter()
                .enumerate()
                .filter(|(i, _)| sel(*i))
                .map(|(_, b)| b[3] as f64)
                .sum()
        };
        let it_off = iters(&off, &|i| faded[i]);
        let it_on = iters(&on, &|i| faded[i]);
        let total_off = iters(&off, &|_| true);
        let total_on = iters(&on, &|_| true);
        // The near region: hit pixels at least 4 pixels from any faded one
        // (FLIP filters a neighbourhood, so a pixel beside a faded one reads
        // its change), and every unfaded hit pixel byte for byte.
        let hit: Vec<bool> = landed(&on)
            .iter()
            .map(|l| status::is_hit(status_of(l)))
            .collect();
        let near: Vec<bool> = (0..faded.len())
            .map(|i| {
                let (x, y) = ((i % w) as i64, (i / w) as i64);
                hit[i]
                    && (-4i64..=4).all(|dy| {
                        (-4i64..=4).all(|dx| {
                            let (xx, yy) = (x + dx, y + dy);
                            xx < 0
                                || yy < 0
                                || xx >= w as i64
                                || yy >= w as i64
                                || !faded[(yy * w as i64 + xx) as usize]
                        })
                    })
            })
            .collect();
        let c = compare(&off.color, &on.color, Some(&near)).unwrap();
        let unfaded_changed = (0..faded.len())
            .filter(|&i| hit[i] && !faded[i])
            .filter(|&i| {
                on.color.as_raw()[4 * i..4 * i + 4] != off.color.as_raw()[4 * i..4 * i + 4]
            })
            .count();
        let mut wrong_far = 0;
        let mut wrong_near = 0;
        for (i, v) in fp.iter().enumerate() {
            let Some(v) = v else { continue };
            if *v > 17.6 && !(faded[i] && base(&on)[i][3] == 0.0) {
                wrong_far += 1;
            }
            if *v < 7.2 && faded[i] {
                wrong_near += 1;
            }
        }
        println!(
            "{technique} fade: footprint histogram (log2 bins) {hist:?}, faded {} pixels, \
             iterations there {it_off} -> {it_on}, frame {total_off} -> {total_on}, near FLIP mean {:.2e} over {} pixels, unfaded pixels changed {unfaded_changed}, wrong far {wrong_far} near {wrong_near}",
            faded.iter().filter(|f| **f).count(),
            c.metrics.flip.mean,
            near.iter().filter(|n| **n).count()
        );
        let full = (0..faded.len())
            .filter(|&i| faded[i] && base(&on)[i][3] == 0.0)
            .count();
        let full_off = iters(&off, &|i| faded[i] && base(&on)[i][3] == 0.0);
        println!(
            "{technique} fade: {full} pixels past 2F march 0 iterations (fade off: {full_off})"
        );
        // Measured (F = 8 texels per pixel, 3474 faded pixels, 780 past 2F):
        // iterations in the faded region 25878 -> 20230 (steep-parallax),
        // 27024 -> 20783 (pom), 44963 -> 34579 (relief); every unfaded pixel
        // byte-identical; near FLIP mean 1.7e-4 (its filter reaches past the
        // 4-pixel margin); no pixel past 2.2F marching, none below 0.9F faded.
        assert!(full > 500, "{technique}: {full}");
        assert!(full_off > 5.0 * full as f64, "{technique}: {full_off}");
        assert!(it_on < 0.85 * it_off, "{technique}: {it_on} vs {it_off}");
        assert!(total_on < total_off, "{technique}");
        assert_eq!(unfaded_changed, 0, "{technique}");
        assert!(
            c.metrics.flip.mean < 1e-3,
            "{technique}: {}",
            c.metrics.flip.mean
        );
        assert_eq!((wrong_far, wrong_near), (0, 0), "{technique}");
    }
    assert_clean(&ctx);
}

// ---------------------------------------------------------------------------
// Stored references, one per feature on and technique
// ---------------------------------------------------------------------------

/// Same thresholds and reasoning as tests/references.rs.
const MAX_FLIP_MEAN: f64 = 0.01;
const MAX_FLIP_P99: f64 = 0.1;

#[test]
fn each_feature_on_matches_its_stored_reference() {
    let bless = std::env::var("ASPERITY_BLESS").is_ok_and(|v| v == "1");
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    let refs = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/references/extras");
    let failures_at = Path::new(env!("CARGO_TARGET_TMPDIR")).join("reference-failures-extras");
    let _ = std::fs::remove_dir_all(&failures_at);
    let ball = r#"
[materials.ball]
technique = "pixel-lit"
albedo = [0.3, 0.5, 0.8]
height = { kind = "constant", size = 4, value = 0.0 }
height_scale = 0.0

[[objects]]
name = "ball"
surface = { kind = "sphere", radius = 0.5 }
material = "ball"
density = [128, 64]
"#;
    let mut expected = Vec::new();
    let mut failures = Vec::new();
    for technique in MARCHERS {
        let t = |k: &str| format!("{technique}.{k}");
        let cases: Vec<(&str, LoadedScene)> = vec![
            (
                "shadows-hard",
                bricks(technique, 45.0, LOW_LIGHT, "", &[&t("shadows=1")]),
            ),
            (
                "shadows-soft",
                bricks(technique, 45.0, LOW_LIGHT, "", &[&t("shadows=2")]),
            ),
            (
                "depth-offset",
                bricks(technique, 30.0, LOW_LIGHT, ball, &[&t("depth_offset=true")]),
            ),
            (
                "silhouette",
                shipped("spikes-grazing", technique, &[&t("silhouette=true")]),
            ),
            (
                "fade",
                bricks(
                    technique,
                    20.0,
                    LOW_LIGHT,
                    "",
                    &[&t("fade=true"), &t("fade_footprint=8.0")],
                ),
            ),
        ];
        for (feature, scene) in cases {
            let name = format!("{technique}__{feature}");
            expected.push(format!("{name}.png"));
            let actual = render(&renderer, &scene).color;
            let path = refs.join(format!("{name}.png"));
            if bless {
                asperity::io::write_atomic(&path, &support::png_bytes(&actual)).unwrap();
                continue;
            }
            let reference = match image::open(&path) {
                Ok(img) => img.to_rgba8(),
                Err(e) => {
                    failures.push(format!(
                        "{name}: no readable reference {} ({e}); run scripts/bless.sh",
                        path.display()
                    ));
                    continue;
                }
            };
            let c = compare(&reference, &actual, None).unwrap();
            let flip = c.metrics.flip;
            println!(
                "{name:<32} FLIP mean {:.2e} p99 {:.2e}, max {} LSB",
                flip.mean, flip.p99, c.metrics.max_abs_lsb
            );
            if flip.mean > MAX_FLIP_MEAN || flip.p99 > MAX_FLIP_P99 {
                let actual_png = failures_at.join(format!("{name}.actual.png"));
                asperity::io::write_png_atomic(&actual_png, &actual).unwrap();
                failures.push(format!(
                    "{name}: FLIP mean {:.4}, p99 {:.4}; actual: {}",
                    flip.mean,
                    flip.p99,
                    actual_png.display()
                ));
            }
        }
    }
    let mut stale: Vec<String> = std::fs::read_dir(&refs)
        .map(|d| {
            d.flatten()
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| n.ends_with(".png") && !expected.contains(n))
                .collect()
        })
        .unwrap_or_default();
    stale.sort();
    assert!(stale.is_empty(), "stale extras references: {stale:?}");
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    assert_clean(&ctx);
}
