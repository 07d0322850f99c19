//! glTF import (issue 22): the imported tessellated sphere
//! (`assets/gltf/sphere.gltf`, written by `scripts/make_gltf.py` from the
//! analytic sphere) measured against the analytic sphere on the same
//! triangles, the budget's count of an imported mesh, the error-bound
//! mode's refusal on a mesh, and the CLI's refusals of bad glTF files:
//! exit code 2, one line naming the file and the mesh, nothing written.

mod support;

use asperity::accuracy::{AccuracyOptions, measure};
use asperity::reference::truth::TruthOptions;
use asperity::render::renderer::Renderer;
use asperity::scene::desc::LoadedScene;
use std::path::Path;
use std::process::Command;
use support::{assert_clean, context, scratch, shaders};

const BIN: &str = env!("CARGO_BIN_EXE_asperity");

/// `assets/scenes/cobble-sphere.toml`'s view and material at 64x64 on
/// `surface`.
fn sphere_scene(surface: &str, technique: &str) -> String {
    format!(
        r#"
[image]
size = [64, 64]

[camera]
kind = "orbit"
elevation_deg = 10
azimuth_deg = 30
distance = 3.2
fov_deg = 40

[[lights]]
kind = "directional"
direction = [-0.4, 0.6, 0.7]
intensity = 2.5

[materials.cobble]
technique = "{technique}"
albedo = [0.55, 0.52, 0.48]
height = {{ kind = "cobblestones", size = 256, seed = 7, cells = 12 }}
height_scale = 0.03
z0 = 1.0

[[objects]]
name = "ball"
surface = {surface}
material = "cobble"
density = [64, 32]
"#
    )
}

fn load(name: &str, text: &str) -> LoadedScene {
    support::inline(name, text, &[], Path::new(env!("CARGO_MANIFEST_DIR")))
}

const ANALYTIC: &str = r#"{ kind = "sphere", radius = 1.0 }"#;
const IMPORTED: &str = r#"{ kind = "gltf", path = "assets/gltf/sphere.gltf", mesh = "sphere" }"#;

/// One technique of each family on the imported sphere against the
/// analytic sphere on the same 64 x 32 triangles, each against its own
/// truth: FLIP mean within 10 % for normal mapping, both displacement
/// techniques and vdm. The relief family (pom here) rides the mesh's
/// interpolated frame while the mesh truth's relief stands on flat facets,
/// whose own uv Jacobian turns by up to half a cell (2.8 degrees) across
/// each triangle: pom is 15 % worse on the mesh (README's table), so its
/// bound here is 25 %; its median uv error is lower on the mesh (no chord
/// error), which the second check holds.
#[test]
fn the_imported_sphere_measures_like_the_analytic_sphere() {
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    let cache = scratch("gltf/sphere-truth");
    let options = AccuracyOptions {
        truth: TruthOptions {
            cache_dir: Some(cache),
            ..TruthOptions::default()
        },
        timed_frames: 0,
    };
    for (technique, bound) in [
        ("normal", 0.10),
        ("tess-displacement", 0.10),
        ("mesh-displacement", 0.10),
        ("vdm", 0.10),
        ("pom", 0.25),
    ] {
        let a = measure(
            &renderer,
            &load("analytic", &sphere_scene(ANALYTIC, technique)),
            &options,
        )
        .unwrap_or_else(|e| panic!("{technique} analytic: {e}"));
        let m = measure(
            &renderer,
            &load("imported", &sphere_scene(IMPORTED, technique)),
            &options,
        )
        .unwrap_or_else(|e| panic!("{technique} imported: {e}"));
        let (fa, fm) = (a.report.flip.mean, m.report.flip.mean);
        assert!(
            (fm / fa - 1.0).abs() <= bound,
            "{technique}: FLIP mean {fm:.5} on the mesh, {fa:.5} on the analytic sphere"
        );
        if technique == "pom" {
            let (ua, um) = (
                a.report.uv_error_pixels.p50.unwrap(),
                m.report.uv_error_pixels.p50.unwrap(),
            );
            assert!(
                um < ua,
                "pom median uv error {um} on the mesh, {ua} analytic"
            );
        }
        let (ha, hm) = (
            a.report.hit_miss_disagreement,
            m.report.hit_miss_disagreement,
        );
        assert!((hm - ha).abs() < 0.01, "{technique}: hit/miss {hm} vs {ha}");
    }
    assert_clean(&ctx);
}

/// The budget counts the imported mesh: its own bytes and the mesh the
/// renderer builds from its triangles (cut level² for mesh-displacement).
#[test]
fn the_budget_counts_the_imported_mesh() {
    use asperity::budget::{Estimate, Work};
    let scene = load("imported", &sphere_scene(IMPORTED, "mesh-displacement"));
    let e = Estimate::for_scene(&scene, Work::RENDER).unwrap();
    let triangles = 64 * 30 * 2 + 2 * 64;
    let imported = e
        .items
        .iter()
        .find(|i| i.what.contains("imported glTF mesh"))
        .expect("an item for the imported mesh");
    assert!(
        imported.what.contains(&format!("{triangles} triangles")),
        "{}",
        imported.what
    );
    assert_eq!(
        imported.bytes,
        65 * 33 * asperity::budget::IMPORTED_BYTES_PER_VERTEX
            + triangles as u64 * asperity::budget::IMPORTED_BYTES_PER_TRIANGLE
    );
    // mesh-displacement's default level cuts every triangle level² times.
    let level = 8;
    let mesh = e
        .items
        .iter()
        .find(|i| i.what.contains(": mesh of"))
        .unwrap();
    assert!(
        mesh.what
            .contains(&format!("mesh of {} triangles", triangles * level * level)),
        "{}",
        mesh.what
    );
}

/// tess-displacement's error mode needs the regular patch grid of an
/// analytic base: refused on a mesh in one line naming the object.
#[test]
fn the_error_bound_mode_is_refused_on_a_mesh() {
    let dir = scratch("gltf/error-mode");
    let scene = dir.join("error-mode.toml");
    std::fs::write(
        &scene,
        sphere_scene(
            &IMPORTED.replace(
                "assets/gltf",
                &format!("{}/assets/gltf", env!("CARGO_MANIFEST_DIR")),
            ),
            "tess-displacement",
        ),
    )
    .unwrap();
    let out = dir.join("out.png");
    let run = Command::new(BIN)
        .env("LP_NUM_THREADS", "2")
        .args(["render", "--dry-run"])
        .arg(&scene)
        .arg("-o")
        .arg(&out)
        .args([
            "--set",
            "materials.cobble.params.tess-displacement.mode=\"error\"",
        ])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(2), "{stderr}");
    assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
    assert!(
        stderr.contains("ball") && stderr.contains("imported glTF mesh"),
        "{stderr}"
    );
    assert!(!out.exists());
}

/// Writes `gltf` (and the sphere's `.bin`) beside a scene naming `mesh`,
/// renders, and checks the refusal: exit code 2, one line naming the
/// glTF file, the output left as it was.
fn refuse(test: &str, gltf: &str, mesh: &str) -> String {
    let dir = scratch(&format!("gltf/{test}"));
    let repo = Path::new(env!("CARGO_MANIFEST_DIR"));
    std::fs::copy(repo.join("assets/gltf/sphere.bin"), dir.join("sphere.bin")).unwrap();
    std::fs::write(dir.join(format!("{test}.gltf")), gltf).unwrap();
    let surface = format!(r#"{{ kind = "gltf", path = "{test}.gltf", mesh = "{mesh}" }}"#);
    let scene = dir.join(format!("{test}.toml"));
    std::fs::write(&scene, sphere_scene(&surface, "normal")).unwrap();
    let out = dir.join("out.png");
    std::fs::write(&out, support::PREVIOUS_OUTPUT).unwrap();
    let run = Command::new(BIN)
        .env("LP_NUM_THREADS", "2")
        .arg("--validation")
        .arg("render")
        .arg(&scene)
        .arg("-o")
        .arg(&out)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&run.stderr).into_owned();
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert_eq!(run.status.code(), Some(2), "{stderr}");
    let line = stderr.trim().to_string();
    assert_eq!(line.lines().count(), 1, "not one line: {stderr:?}");
    assert!(
        line.contains(&format!("{test}.gltf")),
        "no glTF file: {line}"
    );
    assert!(
        line.contains(&format!("{test}.toml")),
        "no scene file: {line}"
    );
    assert_eq!(std::fs::read(&out).unwrap(), support::PREVIOUS_OUTPUT);
    line
}

fn sphere_gltf() -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/gltf/sphere.gltf"))
        .unwrap()
}

/// The sphere's glTF with `edit` applied to its JSON.
fn edited(edit: impl FnOnce(&mut serde_json::Value)) -> String {
    let mut doc: serde_json::Value = serde_json::from_str(&sphere_gltf()).unwrap();
    edit(&mut doc);
    doc.to_string()
}

#[test]
fn a_gltf_without_uvs_is_refused() {
    let text = edited(|d| {
        d["meshes"][0]["primitives"][0]["attributes"]
            .as_object_mut()
            .unwrap()
            .remove("TEXCOORD_0");
    });
    assert!(!text.contains("TEXCOORD_0"));
    let line = refuse("no-uvs", &text, "sphere");
    assert!(
        line.contains("mesh 'sphere'") && line.contains("TEXCOORD_0"),
        "{line}"
    );
}

#[test]
fn a_gltf_without_the_named_mesh_is_refused_with_its_meshes() {
    let line = refuse("no-mesh", &sphere_gltf(), "head");
    assert!(
        line.contains("has no mesh 'head'; its meshes: 'sphere'"),
        "{line}"
    );
}

#[test]
fn a_malformed_gltf_is_refused() {
    let line = refuse("malformed", "{ \"asset\": { \"version\": ", "sphere");
    assert!(line.contains("not a valid glTF 2.0 file"), "{line}");
    // Valid JSON, but an accessor past its buffer view.
    let text = edited(|d| d["accessors"][0]["count"] = 999_999.into());
    let line = refuse("bad-accessor", &text, "sphere");
    assert!(
        line.contains("accessor 0 (999999 elements) runs past the end of buffer view 0"),
        "{line}"
    );
}

#[test]
fn a_primitive_mode_other_than_triangles_is_refused() {
    let text = edited(|d| d["meshes"][0]["primitives"][0]["mode"] = 1.into());
    let line = refuse("lines", &text, "sphere");
    assert!(
        line.contains("mesh 'sphere' primitive 0") && line.contains("only triangle lists"),
        "{line}"
    );
}
