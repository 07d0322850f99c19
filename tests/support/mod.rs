//! Shared test set-up: every GPU test runs with the validation layer on and
//! fails on any validation error it caused.
#![allow(dead_code)]

pub mod bench;
pub mod child;
pub mod gltf;
pub mod replay;

use asperity::gpu::{Context, ContextDesc};
use asperity::shader::ShaderCompiler;

/// A validated context; pair it with [`assert_clean`] at the end of the test.
pub fn context() -> Context {
    Context::new(&ContextDesc {
        validation: true,
        adapter: None,
        ..Default::default()
    })
    .expect("a Vulkan 1.3 device with validation (run scripts/setup.sh)")
}

pub fn shaders() -> ShaderCompiler {
    // The embedded sources (or ASPERITY_GLSL_DIR): what the CLI reads.
    ShaderCompiler::from_env().expect("shaderc starts")
}

/// Fails the test if the validation layer reported any error on `ctx`.
pub fn assert_clean(ctx: &Context) {
    let report = ctx.validation_report();
    assert_eq!(
        report.errors,
        0,
        "validation errors:\n{}",
        report.messages.join("\n")
    );
}

/// A 2x2 plane with a constant height map (h = 0, s = 0.3, z0 = 1: the
/// relief is the plane y = -0.3) drawn with `technique`, seen at 30°,
/// 128x128: the scene the depth-offset checks pierce with a closed-form
/// object (more `[[objects]]` and materials may follow).
pub fn pierced_plane(technique: &str) -> String {
    r#"
[image]
size = [128, 128]

[camera]
kind = "orbit"
elevation_deg = 30
azimuth_deg = 20
distance = 2.6
fov_deg = 45

[[lights]]
kind = "directional"
direction = [0.3, 0.8, 0.2]

[materials.flat]
technique = "TECHNIQUE"
height = { kind = "constant", size = 32, value = 0.0 }
height_scale = 0.3
z0 = 1.0

[[objects]]
name = "floor"
surface = { kind = "plane", size = [2.0, 2.0] }
material = "flat"
"#
    .replace("TECHNIQUE", technique)
}

/// Per-pixel labels against a closed-form expectation (`None`: not
/// compared): (pixels compared, mismatches, mismatches more than a pixel
/// from the curve: no 8-neighbour expects the label the pixel got).
pub fn curve_errors<T: PartialEq + Copy>(
    got: &[T],
    expected: &[Option<T>],
    w: usize,
) -> (usize, usize, usize) {
    let h = got.len() / w;
    let (mut compared, mut wrong, mut far) = (0, 0, 0);
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            let Some(e) = expected[i] else { continue };
            compared += 1;
            if got[i] == e {
                continue;
            }
            wrong += 1;
            let near = (-1i64..=1).any(|dy| {
                (-1i64..=1).any(|dx| {
                    let (xx, yy) = (x as i64 + dx, y as i64 + dy);
                    xx >= 0
                        && yy >= 0
                        && (xx as usize) < w
                        && (yy as usize) < h
                        && expected[yy as usize * w + xx as usize] == Some(got[i])
                })
            });
            far += !near as usize;
        }
    }
    (compared, wrong, far)
}

/// SplitMix64: seeded pseudo-random numbers, the same every run.
pub fn split_mix(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// A scratch folder under target/ for this test's outputs.
pub fn scratch(name: &str) -> std::path::PathBuf {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch dir");
    dir
}

/// A 16-bit grey height map encoded as PNG bytes.
pub fn png16_bytes(map: &image::ImageBuffer<image::Luma<u16>, Vec<u16>>) -> Vec<u8> {
    let mut bytes = Vec::new();
    map.write_to(
        &mut std::io::Cursor::new(&mut bytes),
        image::ImageFormat::Png,
    )
    .unwrap();
    bytes
}

/// The PNG a stored reference is kept as: best compression, opaque RGB (every
/// technique writes alpha 1), so the references stay small.
pub fn png_bytes(image: &image::RgbaImage) -> Vec<u8> {
    use image::ImageEncoder;
    use image::codecs::png::{CompressionType, FilterType, PngEncoder};
    let rgb = image::DynamicImage::ImageRgba8(image.clone()).to_rgb8();
    let mut bytes = Vec::new();
    PngEncoder::new_with_quality(&mut bytes, CompressionType::Best, FilterType::Adaptive)
        .write_image(
            rgb.as_raw(),
            rgb.width(),
            rgb.height(),
            image::ExtendedColorType::Rgb8,
        )
        .expect("PNG encodes");
    bytes
}

#[cfg(all(feature = "metrics", feature = "reference"))]
use asperity::accuracy::AccuracyOptions;
#[cfg(feature = "reference")]
use asperity::reference::truth::{GroundTruth, TruthOptions, ground_truth};
use asperity::render::renderer::{RenderOptions, RenderOutput, Renderer};
use asperity::scene::desc::{LoadedScene, SceneDesc};
use asperity::technique::Catalog;
use std::path::{Path, PathBuf};

/// `assets/scenes/NAME.toml`.
pub fn scene_path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("assets/scenes")
        .join(format!("{name}.toml"))
}

/// A shipped scene with `--set` style overrides.
pub fn shipped(name: &str, overrides: &[&str]) -> LoadedScene {
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    SceneDesc::load(&scene_path(name), &overrides, &Catalog)
        .unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// A shipped scene drawn with `technique` at `size` x `size`, then `overrides`.
pub fn shipped_as(name: &str, technique: &str, size: u32, overrides: &[&str]) -> LoadedScene {
    let technique = format!("technique=\"{technique}\"");
    let size = format!("image.size=[{size},{size}]");
    let mut all = vec![technique.as_str(), size.as_str()];
    all.extend_from_slice(overrides);
    shipped(name, &all)
}

/// A scene from TOML text; relative paths resolve against `base_dir`.
pub fn inline(name: &str, text: &str, overrides: &[&str], base_dir: &Path) -> LoadedScene {
    let file = PathBuf::from(format!("{name}.toml"));
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    SceneDesc::load_str(text.to_string(), &file, base_dir, &overrides, &Catalog)
        .unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// One untimed render with the analysis targets.
pub fn render_analysis(r: &Renderer, scene: &LoadedScene) -> RenderOutput {
    r.render(
        scene,
        &RenderOptions {
            analysis: true,
            timed_frames: 0,
            ..Default::default()
        },
    )
    .unwrap_or_else(|e| panic!("{}: {e}", scene.file.display()))
}

/// Accuracy options with the ground truth cached under `cache`, untimed.
#[cfg(all(feature = "metrics", feature = "reference"))]
pub fn truth_options(cache: &Path) -> AccuracyOptions {
    AccuracyOptions {
        truth: TruthOptions {
            cache_dir: Some(cache.to_path_buf()),
            ..Default::default()
        },
        timed_frames: 0,
    }
}

/// The ground truth of `scene`, cached under `cache`.
#[cfg(feature = "reference")]
pub fn truth(scene: &LoadedScene, cache: &Path, shadows: bool) -> GroundTruth {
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

/// Bytes the output file holds before each run; they must survive it.
pub const PREVIOUS_OUTPUT: &[u8] = b"\x89PNG\r\n\x1a\nprevious output, must be left untouched";

/// A small valid scene (bricks under normal mapping on a plane); tests
/// edit one line of it.
pub const SMALL_SCENE: &str = r#"[image]
size = [32, 32]

[camera]
kind = "orbit"
elevation_deg = 45
distance = 2.6

[[lights]]
kind = "directional"
direction = [0.5, 0.8, 0.3]

[materials.m]
technique = "normal"
height = { kind = "bricks", size = 64, columns = 4, rows = 8 }
height_scale = 0.04

[[objects]]
surface = { kind = "plane", size = [2.0, 2.0] }
material = "m"
"#;

/// Pixels inside the truth's coverage mask eroded by `margin` (inside) and
/// those of them that show the back-face flag (magenta) or the background
/// (bad): the watertightness count of the tessellation tests.
#[cfg(feature = "reference")]
pub fn holes(out: &RenderOutput, scene: &LoadedScene, margin: i64) -> (u64, u64) {
    let truth = ground_truth(
        scene,
        &TruthOptions {
            cache_dir: None,
            ..Default::default()
        },
    )
    .unwrap();
    let (w, h) = (truth.width as i64, truth.height as i64);
    let covered = |x: i64, y: i64| {
        x >= 0 && y >= 0 && x < w && y < h && truth.pixels[(y * w + x) as usize].is_some()
    };
    let bg = scene.desc.image.background;
    let bg8 = [0, 1, 2]
        .map(|c| asperity::lighting::quantize_unorm8(asperity::lighting::encode_srgb(bg[c])));
    let (mut inside, mut bad) = (0u64, 0u64);
    for y in 0..h {
        for x in 0..w {
            let eroded =
                (-margin..=margin).all(|dy| (-margin..=margin).all(|dx| covered(x + dx, y + dy)));
            if !eroded {
                continue;
            }
            inside += 1;
            let p = out.color.get_pixel(x as u32, y as u32).0;
            let flag = p[0] == 255 && p[1] == 0 && p[2] == 255;
            let background = p[0] == bg8[0] && p[1] == bg8[1] && p[2] == bg8[2];
            if flag || background {
                bad += 1;
            }
        }
    }
    (inside, bad)
}

/// A displaced torus drawn with tess-displacement: closed in u and v, both
/// seams in view (the tessellation tests' watertightness case).
pub const DISPLACED_TORUS: &str = r#"
[image]
size = [112, 112]
background = [0.0, 0.0, 0.0]

[camera]
kind = "orbit"
elevation_deg = 40
azimuth_deg = 15
distance = 3.4
fov_deg = 40

[[lights]]
kind = "directional"
direction = [0.3, 0.8, 0.5]
intensity = 2.5

[materials.m]
technique = "tess-displacement"
albedo = [0.6, 0.6, 0.6]
height = { kind = "cobblestones", size = 64, seed = 3, cells = 6 }
height_scale = 0.04
z0 = 0.5

[[objects]]
surface = { kind = "torus", major_radius = 0.9, minor_radius = 0.35 }
material = "m"
"#;
