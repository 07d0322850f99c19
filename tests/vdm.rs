//! View-dependent displacement mapping: the `vdm` technique against the
//! exact ground truth, and `asperity vdm build`, the table it renders with,
//! built on its own. Validation on in every render; renders are 128x128, the
//! truth is cached in a scratch folder per test and VDM tables in the
//! process's memory (src/render/vdm.rs).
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
//! - `asperity vdm build`, end to end through the binary: the printed
//!   report, the table file (with no sampling flags, the technique's
//!   defaults; from a scene, the table a render builds), the cache flag, the
//!   progress bar on a terminal only, docs/techniques.md's commands as written, and
//!   one-line errors for bad input.

mod support;

use asperity::accuracy::{AccuracyOptions, measure};
use asperity::metrics::geometry::status;
use asperity::reference::truth::{GroundTruth, TruthOptions};
use asperity::render::renderer::{RenderOutput, Renderer};
use asperity::scene::desc::{LoadedScene, SceneDesc};
use asperity::surface::generators::Bricks;
use asperity::surface::vdm::VdmTable;
use asperity::surface::{GeneratorDesc, MapSize};
use asperity::technique::Catalog;
use glam::{DVec2, DVec3};
use std::path::Path;
use std::process::Command;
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

// `asperity vdm build`: the binary, end to end.

const BIN: &str = env!("CARGO_BIN_EXE_asperity");

/// `asperity vdm build ARGS` with its caches under `dir/cache`.
fn run(dir: &Path, args: &[&str]) -> (i32, String, String) {
    asperity(dir, &[&["vdm", "build"], args].concat())
}

#[test]
fn builds_reports_caches_and_refuses_bad_input() {
    let dir = scratch("vdm-build");
    let png = dir.join("bricks.png");
    GeneratorDesc::Bricks(Bricks {
        size: MapSize::square(64),
        ..Bricks::default()
    })
    .generate()
    .unwrap()
    .save(&png)
    .unwrap();
    let out = dir.join("t.vdm");
    let args = [
        png.to_str().unwrap(),
        "--size",
        "32",
        "--theta",
        "4",
        "--phi",
        "16",
        "--curvatures",
        "4",
        "-o",
        out.to_str().unwrap(),
    ];
    let (code, stdout, stderr) = run(&dir, &args);
    assert_eq!(code, 0, "{stdout}{stderr}");
    for needle in [
        "downsampled 64x64 to 32x32 (box filter, factor 2)",
        "time: ",
        "raw: 262144 entries = 262144 bytes",
        "compressed: ",
        "|dd| RMSE ",
        "hit/miss disagreement ",
    ] {
        assert!(stdout.contains(needle), "missing {needle:?} in\n{stdout}");
    }
    assert!(!stdout.contains("loaded from the cache"), "{stdout}");
    let table = VdmTable::load(&out).unwrap();
    assert_eq!((table.width, table.params.theta_samples), (32, 4));
    // texel size 1/64 doubled by the downsampling: S = 0.04 * 32.
    assert!((table.params.scale_texels() - 1.28).abs() < 1e-12);
    let (code, stdout, _) = run(&dir, &args);
    assert_eq!(code, 0);
    assert!(stdout.contains("loaded from the cache"), "{stdout}");

    let bad: [(&[&str], &str); 7] = [
        (&["--k", "17"], "`k` = 17"),
        // A slab of 1e306 texels wrote a table of 100 % misses with exit 0,
        // and 1e-308 world units a texel ran for over 400 s, before.
        (
            &["--height-scale", "1e300"],
            "`S (height_scale / world_per_texel)` = 6.4e301 texels: allowed at most 1024 texels",
        ),
        (
            &["--texel-size", "1e-308"],
            "`S (height_scale / world_per_texel)` = 4.000000000000001e306 texels",
        ),
        // Not silently one layer.
        (&["--curvatures", "0"], "--curvatures 0: allowed 1..=64"),
        (&["--size", "0"], "--size 0"),
        (&["--curvature-range", "1:x"], "--curvature-range 1:x"),
        (&["--address", "wrap"], "--address wrap"),
    ];
    for (extra, message) in bad {
        // Refused before any entry is computed.
        let mut a = vec![png.to_str().unwrap(), "-o", out.to_str().unwrap()];
        a.extend_from_slice(extra);
        let (code, _, stderr) = run(&dir, &a);
        assert_eq!(code, 2, "{extra:?}: {stderr}");
        assert!(stderr.contains(message), "{extra:?}: {stderr}");
        assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
    }
    let missing = dir.join("none.png");
    let (code, _, stderr) = run(&dir, &[missing.to_str().unwrap(), "-o", "x.vdm"]);
    assert_eq!(code, 2, "{stderr}");
}

#[test]
fn plain_vdm_build_makes_the_renderers_table() {
    // No sampling flags: the table's grid, angles, curvatures and factors
    // are the `vdm` technique's defaults, as a render would build it.
    let dir = scratch("vdm-build-defaults");
    let png = dir.join("bricks.png");
    GeneratorDesc::Bricks(Bricks {
        size: MapSize::square(16),
        ..Bricks::default()
    })
    .generate()
    .unwrap()
    .save(&png)
    .unwrap();
    let out = dir.join("t.vdm");
    let (code, stdout, stderr) = run(&dir, &[png.to_str().unwrap(), "-o", out.to_str().unwrap()]);
    assert_eq!(code, 0, "{stdout}{stderr}");
    let t = asperity::technique::find("vdm").unwrap();
    let default = |name: &str| t.param(name).unwrap().default as u32;
    let table = VdmTable::load(&out).unwrap();
    let p = &table.params;
    assert_eq!(
        (
            p.theta_samples,
            p.phi_samples,
            p.curvatures.count,
            p.k,
            p.k_mvm
        ),
        (
            default("theta_samples"),
            default("phi_samples"),
            default("curvatures"),
            default("k"),
            default("k_mvm")
        ),
        "{stdout}"
    );
    assert!(table.width <= default("table_size"));
}

/// A shipped scene's path.
fn scene(name: &str) -> String {
    format!("{}/assets/scenes/{name}.toml", env!("CARGO_MANIFEST_DIR"))
}

/// `asperity ARGS` (any command) with its caches under `dir/cache`.
fn asperity(dir: &Path, args: &[&str]) -> (i32, String, String) {
    let out = Command::new(BIN)
        .args(args)
        .env("ASPERITY_CACHE_DIR", dir.join("cache"))
        .env("RAYON_NUM_THREADS", "2")
        .output()
        .expect("the binary runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// The 16 hex digits after `key ` in `text`.
fn key_in(text: &str) -> String {
    let at = text
        .find("key ")
        .unwrap_or_else(|| panic!("no key in\n{text}"));
    text[at + 4..at + 20].to_string()
}

#[test]
fn vdm_build_from_a_scene_is_the_table_render_builds() {
    let dir = scratch("vdm-build-scene");
    let out = dir.join("terrain.vdm");
    let terrain = scene("terrain");
    let (code, stdout, stderr) = asperity(
        &dir,
        &[
            "vdm",
            "build",
            "--scene",
            &terrain,
            "-o",
            out.to_str().unwrap(),
        ],
    );
    assert_eq!(code, 0, "{stdout}{stderr}");
    // The estimate comes before the build's report, and stderr is not a
    // terminal here: no progress bar, nothing at all on stderr.
    let estimate = stdout.find("estimate: ").expect("an estimate line");
    assert!(estimate < stdout.find("time: ").unwrap(), "{stdout}");
    assert!(stderr.is_empty(), "{stderr:?}");
    // The scene's map (128x128), height scale (0.6) and plane (4 world
    // units a tile): S = 0.6 / (4 / 64) = 9.6 table texels on the default
    // 64-texel grid; one curvature layer on a plane.
    assert!(
        stdout.contains("vdm table ground: 128x128 map box-filtered by 2 to 64x64 (table_size 64)"),
        "{stdout}"
    );
    let table = VdmTable::load(&out).unwrap();
    assert_eq!((table.width, table.height), (64, 64));
    assert!((table.params.scale_texels() - 9.6).abs() < 1e-9, "{stdout}");
    assert_eq!(table.params.curvatures.count, 1);
    let key = key_in(&stdout[stdout.find("wrote ").unwrap()..]);
    assert_eq!(key, format!("{:016x}", table.key));
    // render --technique vdm finds that very table in the disk cache: the
    // same cache key.
    let png = dir.join("r.png");
    let (code, stdout, stderr) = asperity(
        &dir,
        &[
            "render",
            &terrain,
            "--technique",
            "vdm",
            "--size",
            "32x32",
            "--explain",
            "-o",
            png.to_str().unwrap(),
        ],
    );
    assert_eq!(code, 0, "{stdout}{stderr}");
    let line = stdout
        .lines()
        .find(|l| l.contains("vdm table ground: disk cache"))
        .unwrap_or_else(|| panic!("the render did not load the table built:\n{stdout}"));
    assert_eq!(key_in(line), key, "{line}");
    // A larger table_size the height scale overrides: said with the numbers.
    let (code, stdout, stderr) = asperity(
        &dir,
        &[
            "vdm",
            "build",
            "--scene",
            &terrain,
            "--set",
            "materials.ground.params.vdm.table_size=128",
            "-o",
            out.to_str().unwrap(),
        ],
    );
    assert_eq!(code, 0, "{stdout}{stderr}");
    assert!(
        stdout.contains("table_size 128 overridden: the 128x128 grid it allows would make S 19.20 table texels, over the limit of 16"),
        "{stdout}"
    );
    assert!(
        stdout.contains("estimate: in the cache, no build"),
        "{stdout}"
    );
}

#[test]
fn vdm_build_scene_refuses_bad_input_in_one_line() {
    let dir = scratch("vdm-build-scene-bad");
    let two = dir.join("two.toml");
    std::fs::write(
        &two,
        r#"
[camera]
kind = "orbit"
elevation_deg = 45
distance = 3.0

[[lights]]
kind = "directional"
direction = [0.3, 1.0, 0.2]

[materials.a]
technique = "pom"
height = { kind = "bricks", size = 16 }
height_scale = 0.04

[materials.b]
technique = "normal"
height = { kind = "sine", size = 16 }
height_scale = 0.02

[materials.flat]
technique = "pixel-lit"

[[objects]]
surface = { kind = "plane", size = [1.0, 1.0] }
material = "a"

[[objects]]
surface = { kind = "plane", size = [1.0, 1.0] }
material = "b"
transform = { translation = [1.2, 0.0, 0.0] }

[[objects]]
surface = { kind = "plane", size = [1.0, 1.0] }
material = "flat"
transform = { translation = [-1.2, 0.0, 0.0] }
"#,
    )
    .unwrap();
    let out = dir.join("t.vdm");
    let (s, o) = (two.to_str().unwrap(), out.to_str().unwrap());
    let refused: [(&[&str], &str); 6] = [
        (
            &[],
            "--material: the scene draws several materials with a height map; choose one of: a, b",
        ),
        (
            &["--material", "flat"],
            "--material flat: not a material with a height map that an object draws; allowed: a, b",
        ),
        (&["--material", "nope"], "allowed: a, b"),
        (&["--theta", "4"], "--theta"),
        (
            &["--set", "materials.a.params.vdm.k=99"],
            "materials.a.params.vdm.k",
        ),
        (&["--set", "materials.a.params.vdm.nope=1"], "nope"),
    ];
    for (extra, message) in refused {
        let mut args = vec!["vdm", "build", "--scene", s, "-o", o];
        args.extend_from_slice(extra);
        let (code, stdout, stderr) = asperity(&dir, &args);
        assert_eq!(code, 2, "{extra:?}: {stdout}{stderr}");
        assert_eq!(stderr.trim().lines().count(), 1, "{extra:?}: {stderr}");
        assert!(stderr.contains(message), "{extra:?}: {stderr}");
        assert!(!stderr.contains("panicked"), "{stderr}");
        assert!(!out.exists());
    }
    // Either material by name; each under its own key.
    let mut keys = Vec::new();
    for m in ["a", "b"] {
        let (code, stdout, stderr) = asperity(
            &dir,
            &["vdm", "build", "--scene", s, "--material", m, "-o", o],
        );
        assert_eq!(code, 0, "{m}: {stdout}{stderr}");
        assert!(
            stdout.contains(&format!("vdm table {m}: 16x16")),
            "{stdout}"
        );
        keys.push(key_in(&stdout[stdout.find("wrote ").unwrap()..]));
    }
    assert_ne!(keys[0], keys[1]);
    // A scene with no material a table can be built for, and no scene.
    let (code, _, stderr) = asperity(
        &dir,
        &[
            "vdm",
            "build",
            "--scene",
            s,
            "--set",
            "objects.0.material=\"flat\"",
            "--set",
            "objects.1.material=\"flat\"",
            "-o",
            o,
        ],
    );
    assert_eq!(code, 2, "{stderr}");
    assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
    assert!(
        stderr.contains("two.toml: materials: no object draws a material with a height map"),
        "{stderr}"
    );
    let missing = dir.join("none.toml");
    let (code, _, stderr) = asperity(
        &dir,
        &[
            "vdm",
            "build",
            "--scene",
            missing.to_str().unwrap(),
            "-o",
            o,
        ],
    );
    assert_eq!(code, 2, "{stderr}");
    assert!(stderr.contains("none.toml"), "{stderr}");
}

/// The progress bar is drawn on a terminal (a pseudo-terminal from
/// util-linux's `script`) and nowhere else (the tests above: stderr empty).
#[test]
fn the_progress_bar_draws_on_a_terminal_only() {
    let dir = scratch("vdm-build-tty");
    let out = dir.join("t.vdm");
    let command = format!(
        "{BIN} vdm build --scene {} --no-cache -o {}",
        scene("cobble-sphere"),
        out.display()
    );
    let tty = Command::new("script")
        .args(["-qec", &command, "/dev/null"])
        .env("ASPERITY_CACHE_DIR", dir.join("cache"))
        .output()
        .expect("script(1) runs (util-linux)");
    let text = String::from_utf8_lossy(&tty.stdout);
    assert!(tty.status.success(), "{text}");
    assert!(text.contains("vdm: tracing ["), "{text}");
    assert!(text.contains("/4096 texels, ETA "), "{text}");
    assert!(text.contains("wrote "), "{text}");
}

/// docs/techniques.md's `vdm build --scene` lines, run as written (from a folder
/// whose `assets` is the repository's, so `out/` lands in scratch).
#[test]
fn the_docs_vdm_scene_commands_run_as_written() {
    let doc = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/docs/techniques.md"))
        .unwrap();
    let at = doc
        .find("### A table from a scene")
        .expect("docs/techniques.md's section");
    let block = &doc[at..];
    let block = &block[block.find("```sh\n").unwrap() + 6..];
    let block = &block[..block.find("```").unwrap()];
    let lines: Vec<&str> = block
        .lines()
        .filter(|l| l.starts_with("asperity "))
        .collect();
    assert_eq!(lines.len(), 3, "{block}");
    let dir = scratch("vdm-build-readme");
    std::os::unix::fs::symlink(
        concat!(env!("CARGO_MANIFEST_DIR"), "/assets"),
        dir.join("assets"),
    )
    .unwrap();
    let mut outputs = Vec::new();
    for line in &lines {
        let args: Vec<&str> = line.split_whitespace().skip(1).collect();
        let out = Command::new(BIN)
            .args(&args)
            .current_dir(&dir)
            .env("ASPERITY_CACHE_DIR", dir.join("cache"))
            .output()
            .unwrap();
        let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
        assert!(
            out.status.success(),
            "{line}: {stdout}{}",
            String::from_utf8_lossy(&out.stderr)
        );
        outputs.push(stdout);
    }
    for f in [
        "out/terrain.vdm",
        "out/terrain-128.vdm",
        "out/terrain-vdm.png",
    ] {
        assert!(dir.join(f).is_file(), "{f}");
    }
    // What docs/techniques.md says of them: one table, found by the render.
    let key = key_in(&outputs[0][outputs[0].find("wrote ").unwrap()..]);
    assert!(
        outputs[1].contains("table_size 128 overridden"),
        "{}",
        outputs[1]
    );
    assert_eq!(
        key_in(&outputs[1][outputs[1].find("wrote ").unwrap()..]),
        key
    );
    let line = outputs[2]
        .lines()
        .find(|l| l.contains("vdm table ground: disk cache"))
        .unwrap_or_else(|| panic!("{}", outputs[2]));
    assert_eq!(key_in(line), key);
}
