//! The shader cache through the library: a renderer writes nothing to disk
//! unless it was given a folder (`Renderer::with_shader_cache`), and with
//! one a second renderer (a second compiler, as in another process) takes
//! its SPIR-V from the folder and renders the same bytes, offscreen and
//! into a host engine's frame on the engine's own device.
//!
//! One test in this binary: it points `ASPERITY_CACHE_DIR` at an empty
//! folder, so a library default that wrote to the CLI's cache would show
//! there.

#[path = "../examples/host-engine/src/engine.rs"]
#[allow(dead_code)]
mod engine;
mod support;

use std::path::{Path, PathBuf};
use std::sync::atomic::Ordering;

use asperity::render::renderer::{RenderOptions, Renderer};
use asperity::render::report::RenderReport;
use engine::{Engine, EngineDesc, VALIDATION_ERRORS};
use support::{assert_clean, context, shaders, shipped_as};

/// Every file under `dir` (none when it does not exist).
fn files_under(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).into_iter().flatten().flatten() {
            if e.path().is_dir() {
                stack.push(e.path());
            } else {
                out.push(e.path());
            }
        }
    }
    out.sort();
    out
}

/// The host engine's image of `scene` after one frame at the scene's
/// camera, from a renderer on the engine's device with `cache`, and the
/// preparation's report.
fn host_frame(
    scene: &asperity::scene::desc::LoadedScene,
    cache: Option<PathBuf>,
) -> (Vec<u8>, RenderReport) {
    let [width, height] = scene.desc.image.size;
    let mut engine = Engine::new(EngineDesc {
        width,
        height,
        tessellation: false,
        ..EngineDesc::default()
    })
    .expect("the engine starts");
    let result = {
        let renderer =
            Renderer::new(engine.asperity_context().unwrap(), shaders()).with_shader_cache(cache);
        let (prepared, report) = renderer
            .prepare_for_host(scene, &engine.host_target())
            .unwrap();
        let camera = asperity::scene::camera(&scene.desc);
        engine
            .frame(
                &prepared,
                camera.view_matrix().as_mat4(),
                camera.projection().as_mat4(),
            )
            .expect("a frame records");
        let image = engine.read_back().expect("read back");
        drop(prepared);
        (image, report)
    };
    drop(engine);
    result
}

/// The stages a pom render of bricks-plane compiles (see below).
const STAGES: usize = 3;

#[test]
fn a_renderer_writes_no_cache_unless_given_a_folder_and_reads_its_own_with_one() {
    let root = Path::new(env!("CARGO_TARGET_TMPDIR")).join("shader-cache-lib");
    let _ = std::fs::remove_dir_all(&root);
    let cli_cache = root.join("cli-cache");
    // SAFETY: the only test of this binary, set before any thread starts.
    unsafe { std::env::set_var("ASPERITY_CACHE_DIR", &cli_cache) };
    assert_eq!(
        asperity::shader::default_cache_dir(),
        cli_cache.join("shaders")
    );
    let scene = shipped_as("bricks-plane", "pom", 64, &[]);
    let ctx = context();

    // No folder: memory only, nothing on disk anywhere it could go.
    let plain = Renderer::new(ctx.clone(), shaders());
    assert!(plain.shaders().disk_cache().is_none());
    let base = plain.render(&scene, &RenderOptions::default()).unwrap();
    // pom's vertex stage and two fragment stages: the outside pipeline's
    // and the side walls' (bricks-plane's relief_sides = "walls"), whose
    // fragment stage holds the draw modes (ASP_DRAW_MODES).
    assert_eq!(
        base.report.compiled.len(),
        STAGES,
        "{:?}",
        base.report.shaders
    );
    assert!(base.report.from_cache.is_empty());
    let summary = base.report.pipeline_cache.as_deref().unwrap_or("");
    assert!(summary.starts_with("in memory only"), "{summary}");
    let (host_base, host_report) = host_frame(&scene, None);
    assert_eq!(host_report.compiled.len(), STAGES);
    assert!(files_under(&root).is_empty(), "{:?}", files_under(&root));

    // A folder: written, then read by another renderer and compiler.
    let dir = root.join("mine");
    let first = Renderer::new(ctx.clone(), shaders()).with_shader_cache(Some(dir.clone()));
    let out = first.render(&scene, &RenderOptions::default()).unwrap();
    assert_eq!(out.color, base.color);
    assert_eq!(
        out.report.compiled.len(),
        STAGES,
        "{:?}",
        out.report.shaders
    );
    let written = files_under(&dir);
    let spv = written
        .iter()
        .filter(|f| f.extension().is_some_and(|e| e == "spv"));
    assert_eq!(spv.count(), STAGES, "{written:?}");
    assert!(
        written
            .iter()
            .any(|f| f.extension().is_some_and(|e| e == "pipelines")),
        "{written:?}"
    );
    let second = Renderer::new(ctx.clone(), shaders()).with_shader_cache(Some(dir.clone()));
    let again = second.render(&scene, &RenderOptions::default()).unwrap();
    assert!(
        again.report.compiled.is_empty(),
        "{:?}",
        again.report.shaders
    );
    assert_eq!(again.report.from_cache.len(), STAGES);
    assert_eq!(second.shaders().stats().disk_hits, STAGES as u32);
    assert_eq!(again.color, base.color, "byte-identical from the cache");
    let summary = again.report.pipeline_cache.as_deref().unwrap_or("");
    assert!(summary.starts_with("started from "), "{summary}");

    // A host engine's device: the same SPIR-V from the cache, the same
    // frame, and a pipeline cache file of its own device's (lavapipe
    // again here: the same file).
    let before = VALIDATION_ERRORS.load(Ordering::SeqCst);
    let (host, host_report) = host_frame(&scene, Some(dir.clone()));
    assert!(host_report.compiled.is_empty(), "{:?}", host_report.shaders);
    assert_eq!(host_report.from_cache.len(), STAGES);
    assert_eq!(host, host_base, "the host frame from cached SPIR-V");
    assert_eq!(VALIDATION_ERRORS.load(Ordering::SeqCst), before);
    assert_eq!(
        files_under(&dir),
        written,
        "nothing new: same keys, same device"
    );
    assert!(
        !cli_cache.exists(),
        "the CLI's cache folder was never touched"
    );
    assert_clean(&ctx);
}
