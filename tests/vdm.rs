//! View-dependent displacement mapping, part 2 (issue 11): the `vdm`
//! technique against the exact ground truth. Validation on in every test;
//! renders are 128x128, the truth is cached in a scratch folder per test and
//! VDM tables in the process's memory (src/render/vdm.rs).
//!
//! - Direction sampling: on `bricks-plane` (45 degrees) the p99 uv error
//!   falls as the table's sampling grows 4x16 -> 8x32 -> 16x64 (theta x
//!   phi), and at the default 8x32 it is within a stated factor of relief's.
//! - Silhouettes: on `cobble-sphere`, in a band around the limb, the
//!   hit/miss disagreement with the truth is at most half of pom's (pom has
//!   no silhouettes: every pixel of its shell hits), and forcing the
//!   curvature to 0 raises it (the curvature term does the work).
//! - Shadows: on `bricks-plane` with a low light, the shadow-mask
//!   disagreement with the truth's traced light rays is below a stated rate.

mod support;

use asperity::accuracy::{AccuracyOptions, measure};
use asperity::metrics::geometry::status;
use asperity::reference::truth::{GroundTruth, TruthOptions};
use asperity::render::renderer::{RenderOutput, Renderer};
use asperity::scene::desc::{LoadedScene, SceneDesc};
use asperity::technique::Catalog;
use glam::{DVec2, DVec3};
use std::path::Path;
use support::{assert_clean, context, render_analysis, scratch, shaders, shipped_as, truth};

fn shipped(name: &str, technique: &str, overrides: &[&str]) -> LoadedScene {
    shipped_as(name, technique, SIZE, overrides)
}

use render_analysis as render;

const SIZE: u32 = 128;

fn p99(r: &Renderer, scene: &LoadedScene, cache: &Path) -> f64 {
    measure(
        r,
        scene,
        &AccuracyOptions {
            truth: TruthOptions {
                cache_dir: Some(cache.to_path_buf()),
                ..Default::default()
            },
            timed_frames: 0,
        },
    )
    .unwrap_or_else(|e| panic!("{}: {e}", scene.file.display()))
    .report
    .uv_error_texels
    .p99
    .unwrap()
}

fn hit(px: &[f32; 4]) -> bool {
    status::is_hit(px[3].round().max(0.0) as u32)
}

#[test]
fn uv_error_falls_as_direction_sampling_grows_and_stays_near_relief_s() {
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    let cache = scratch("vdm-sampling");
    let mut errors = Vec::new();
    // Direction sampling: the bricks plane's geometry and camera with a
    // smooth 64x64 egg crate (the table's own grid, no downsampling, so the
    // x, y interpolation across brick edges does not swamp it) at 20
    // degrees, k = 16 (the rank of the 4x16 table is 64).
    let egg = "materials.bricks.height={kind=\"sine\",size=64,waves=[{u=2},{v=2}]}";
    for (theta, phi) in [(4, 16), (8, 32), (16, 64)] {
        let t = format!("vdm.theta_samples={theta}");
        let p = format!("vdm.phi_samples={phi}");
        let sets = [egg, "camera.elevation_deg=20", "vdm.k=16", &t, &p];
        let e = p99(&renderer, &shipped("bricks-plane", "vdm", &sets), &cache);
        println!("vdm {theta}x{phi} on the egg crate at 20 degrees: p99 uv error {e:.3} texels");
        errors.push(e);
    }
    // Measured (128x128): 4x16 2.838, 8x32 1.287, 16x64 0.700 texels.
    for w in errors.windows(2) {
        assert!(w[1] < 0.9 * w[0], "p99 did not fall: {errors:?}");
    }
    // bricks-plane at 45 degrees, every tunable at its default (8x32, a
    // 64x64 table box-filtered from the 256x256 map, k = 8).
    let vdm = p99(&renderer, &shipped("bricks-plane", "vdm", &[]), &cache);
    let relief = p99(&renderer, &shipped("bricks-plane", "relief", &[]), &cache);
    println!(
        "bricks-plane at 45 degrees: p99 vdm {vdm:.3}, relief {relief:.4} texels (ratio {:.0})",
        vdm / relief
    );
    // Measured: vdm 5.967, relief 0.008 texels (ratio about 750): the
    // bilinear blend of the table across each brick edge (a jump of the
    // depth) of the 4x downsampled grid; relief's 32 + 6 steps find the edge
    // to 1/2000 of the slab. The stated factor is 1000.
    assert!(
        vdm <= VDM_OVER_RELIEF * relief,
        "vdm p99 {vdm} vs relief {relief}: more than {VDM_OVER_RELIEF}x"
    );
    assert_clean(&ctx);
}

/// The stated factor between vdm's and relief's p99 on bricks-plane.
const VDM_OVER_RELIEF: f64 = 1000.0;

/// Pixels of a band around the limb: the rasterised shell (taken from pom's
/// render, which never discards) where the base's V.n is below 0.3.
fn limb_band(scene: &LoadedScene, pom: &RenderOutput) -> Vec<usize> {
    let base = pom.base_uv.as_ref().expect("analysis");
    let eye = pom.camera.eye;
    let o = &scene.desc.objects[0];
    let scale = o.transform.scale.unwrap_or(1.0);
    let origin = DVec3::from(o.transform.translation);
    base.iter()
        .enumerate()
        .filter_map(|(i, b)| {
            if b[2].round() < 1.0 {
                return None;
            }
            let p = o.surface.eval(DVec2::new(f64::from(b[0]), f64::from(b[1])));
            let q = origin + p.p * scale;
            let cos = (eye - q).normalize().dot(p.n);
            (cos < 0.3).then_some(i)
        })
        .collect()
}

fn band_disagreement(gt: &GroundTruth, out: &RenderOutput, band: &[usize]) -> f64 {
    let landed = out.landed.as_ref().expect("analysis");
    let differ = band
        .iter()
        .filter(|&&i| gt.pixels[i].is_some() != hit(&landed[i]))
        .count();
    differ as f64 / band.len().max(1) as f64
}

#[test]
fn limb_silhouettes_halve_pom_s_disagreement_and_need_the_curvature() {
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    let cache = scratch("vdm-limb");
    let pom_scene = shipped("cobble-sphere", "pom", &[]);
    let gt = truth(&pom_scene, &cache, false);
    let pom = render(&renderer, &pom_scene);
    let band = limb_band(&pom_scene, &pom);
    let truth_misses = band.iter().filter(|&&i| gt.pixels[i].is_none()).count();
    let pom_rate = band_disagreement(&gt, &pom, &band);
    let vdm = render(&renderer, &shipped("cobble-sphere", "vdm", &[]));
    let vdm_rate = band_disagreement(&gt, &vdm, &band);
    let flat = render(
        &renderer,
        &shipped("cobble-sphere", "vdm", &["vdm.curvature=false"]),
    );
    let flat_rate = band_disagreement(&gt, &flat, &band);
    println!(
        "cobble-sphere limb band (V.n < 0.3): {} px, the truth misses {truth_misses}; hit/miss disagreement pom {pom_rate:.4}, vdm {vdm_rate:.4}, vdm with c = 0 {flat_rate:.4}",
        band.len()
    );
    assert!(band.len() > 500, "band of {} px", band.len());
    assert!(truth_misses > 50, "the truth misses only {truth_misses} px");
    // Measured (128x128, 1012 band px, the truth misses 150): pom 0.1482
    // (every miss), vdm 0.0642, vdm with c = 0 0.1482 (every ray over a
    // plane hits: pom's).
    assert!(
        vdm_rate <= 0.5 * pom_rate,
        "vdm {vdm_rate} vs pom {pom_rate}"
    );
    assert!(
        flat_rate > 1.5 * vdm_rate && flat_rate > vdm_rate + 0.01,
        "c = 0 {flat_rate} vs vdm {vdm_rate}"
    );
    assert_clean(&ctx);
}

/// bricks-plane at 128x128 with its one light moved low: from +x, 20
/// degrees above the plane.
fn low_light(technique: &str, overrides: &[&str]) -> LoadedScene {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/scenes");
    let text = std::fs::read_to_string(dir.join("bricks-plane.toml")).expect("bricks-plane");
    let from = "direction = [0.5, 0.8, 0.3]";
    assert!(text.contains(from), "bricks-plane's light moved");
    let text = text.replace(from, "direction = [0.9397, 0.3420, 0.0]");
    let mut all = vec![
        format!("technique=\"{technique}\""),
        format!("image.size=[{SIZE},{SIZE}]"),
    ];
    all.extend(overrides.iter().map(|s| s.to_string()));
    SceneDesc::load_str(
        text,
        &dir.join("bricks-plane-low-light.toml"),
        &dir,
        &all,
        &Catalog,
    )
    .unwrap_or_else(|e| panic!("low light: {e}"))
}

#[test]
fn shadow_mask_matches_the_truth_with_a_low_light() {
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    let cache = scratch("vdm-shadows");
    let l = DVec3::new(0.9397, 0.3420, 0.0).normalize();
    let gt = truth(&low_light("vdm", &[]), &cache, true);
    let off = render(&renderer, &low_light("vdm", &[]));
    let on = render(&renderer, &low_light("vdm", &["vdm.shadows=true"]));
    let landed = on.landed.as_ref().expect("analysis");
    // The GPU's decision: the shadowed render is darker by more than 1 LSB.
    let darker: Vec<bool> = on
        .color
        .pixels()
        .zip(off.color.pixels())
        .map(|(a, b)| (0..3).any(|c| (a[c] as i32) < b[c] as i32 - 1))
        .collect();
    let (mut pixels, mut shadowed, mut differ, mut differ_off) = (0usize, 0usize, 0usize, 0usize);
    for (i, (px, st)) in gt.pixels.iter().zip(landed).enumerate() {
        let Some(p) = px else { continue };
        if !hit(st) || p.normal.dot(l) <= 0.05 {
            continue;
        }
        pixels += 1;
        let t = p.shadow_mask & 1 != 0;
        shadowed += t as usize;
        differ += (t != darker[i]) as usize;
        differ_off += t as usize;
    }
    let rate = differ as f64 / pixels.max(1) as f64;
    let none = differ_off as f64 / pixels.max(1) as f64;
    println!(
        "vdm shadows on bricks-plane, low light: {pixels} px compared, the truth shadows {:.4}; disagreement {rate:.4} (without shadows {none:.4})",
        shadowed as f64 / pixels.max(1) as f64
    );
    assert!(pixels > 5000, "{pixels} px compared");
    // Measured (128x128, shadow_bias 2): disagreement 0.0332 (75 false
    // shadows, 257 false lights of 10000 px); the truth shadows 0.0835, so
    // no shadows at all disagree on 0.0835. Bias 1: 0.0554 (471 false
    // shadows), 4: 0.0835 (no shadow left): the f16 table's depth error
    // across brick edges, which the marching family (0.005) does not have.
    assert!(rate < SHADOW_RATE, "{rate}");
    assert!(rate < 0.5 * none, "{rate} vs {none} without shadows");
    assert_clean(&ctx);
}

/// The stated shadow-mask disagreement bound (measured 0.0332).
const SHADOW_RATE: f64 = 0.05;
