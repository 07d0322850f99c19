//! Shared test set-up: every GPU test runs with the validation layer on and
//! fails on any validation error it caused.
#![allow(dead_code)]

use asperity::gpu::{Context, ContextDesc};
use asperity::shader::{ShaderCompiler, default_glsl_root};

/// A validated context; pair it with [`assert_clean`] at the end of the test.
pub fn context() -> Context {
    Context::new(&ContextDesc {
        validation: true,
        adapter: None,
    })
    .expect("a Vulkan 1.3 device with validation (run scripts/setup.sh)")
}

pub fn shaders() -> ShaderCompiler {
    ShaderCompiler::new(default_glsl_root()).expect("shaderc starts")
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

/// A scratch folder under target/ for this test's outputs.
pub fn scratch(name: &str) -> std::path::PathBuf {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch dir");
    dir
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
