//! glTF import: the imported tessellated sphere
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
use support::{assert_clean, context, scratch, shaders, truth_options};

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
/// techniques and vdm. The relief family (pom here) is 15 % worse on the
/// mesh against the truth shaded with the derived normal map (docs/results/gltf.md's
/// table), so its bound there is 25 %; against the truth shaded with the
/// relief's exact normals, which judges where the march lands and not the
/// normal map's reference Jacobian, it is within 10 % (measured 4 % at
/// 128x128), which the second check holds; its median uv error is lower
/// on the mesh (no chord error), the third.
#[test]
fn the_imported_sphere_measures_like_the_analytic_sphere() {
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    let options = truth_options(&scratch("gltf/sphere-truth"));
    for (technique, bound) in [
        ("normal", 0.10),
        ("tess-displacement", 0.10),
        ("mesh-displacement", 0.10),
        ("vdm", 0.10),
        ("pom", 0.25),
    ] {
        let (scene_a, scene_m) = (
            load("analytic", &sphere_scene(ANALYTIC, technique)),
            load("imported", &sphere_scene(IMPORTED, technique)),
        );
        let mut a = measure(&renderer, &scene_a, &options)
            .unwrap_or_else(|e| panic!("{technique} analytic: {e}"));
        let mut m = measure(&renderer, &scene_m, &options)
            .unwrap_or_else(|e| panic!("{technique} imported: {e}"));
        let (fa, fm) = (a.report.flip.mean, m.report.flip.mean);
        assert!(
            (fm / fa - 1.0).abs() <= bound,
            "{technique}: FLIP mean {fm:.5} on the mesh, {fa:.5} on the analytic sphere"
        );
        if technique == "pom" {
            a.add_both_truths(&scene_a, &options.truth).unwrap();
            m.add_both_truths(&scene_m, &options.truth).unwrap();
            let (ea, em) = (
                a.report.flip_exact_normals.unwrap().mean,
                m.report.flip_exact_normals.unwrap().mean,
            );
            assert!(
                (em / ea - 1.0).abs() <= 0.10,
                "pom against the exact-normal truth: FLIP mean {em:.5} on the mesh, {ea:.5} analytic"
            );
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

/// The import's accuracy, against the truth of the real surface: no registered
/// technique on the imported sphere is more than 10 % worse than its FLIP
/// mean on the analytic sphere, both judged by the truth shaded with the
/// displaced surface's exact normals (at 64x64: 15 of 16 within
/// 0.97-1.07x; mesh-displacement is better on the mesh, 0.42x, at about
/// the same triangle count: not investigated). (Against the derived-normal-map
/// truth the marchers are 1.12-1.15x: that truth rescales a map baked at
/// one reference Jacobian, which differs between the two bases; docs/results/gltf.md.)
#[test]
fn every_technique_on_the_imported_sphere_is_within_10_percent_against_the_exact_normal_truth() {
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    let options = truth_options(&scratch("gltf/sphere-truth-exact"));
    let mut worst = (String::new(), 0.0f64);
    for t in asperity::technique::REGISTRY {
        let (scene_a, scene_m) = (
            load("analytic", &sphere_scene(ANALYTIC, t.name)),
            load("imported", &sphere_scene(IMPORTED, t.name)),
        );
        let mut a = measure(&renderer, &scene_a, &options)
            .unwrap_or_else(|e| panic!("{} analytic: {e}", t.name));
        let mut m = measure(&renderer, &scene_m, &options)
            .unwrap_or_else(|e| panic!("{} imported: {e}", t.name));
        a.add_both_truths(&scene_a, &options.truth).unwrap();
        m.add_both_truths(&scene_m, &options.truth).unwrap();
        let (ea, em) = (
            a.report.flip_exact_normals.unwrap().mean,
            m.report.flip_exact_normals.unwrap().mean,
        );
        let r = em / ea;
        eprintln!(
            "{:<28} exact-normal FLIP mean {em:.5} mesh / {ea:.5} analytic = {r:.3}",
            t.name
        );
        if r > worst.1 {
            worst = (t.name.to_string(), r);
        }
        assert!(
            r <= 1.10,
            "{}: exact-normal FLIP mean {em:.5} on the mesh, {ea:.5} analytic ({r:.3}x)",
            t.name
        );
    }
    eprintln!("worst: {} at {:.3}x", worst.0, worst.1);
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
/// analytic base, and its quad domain that base's cells: each refused on a
/// mesh in one line naming the object.
#[test]
fn the_error_bound_mode_and_quad_patches_are_refused_on_a_mesh() {
    for (what, set, words) in [
        (
            "error-mode",
            "materials.cobble.params.tess-displacement.mode=\"error\"",
            "error bound",
        ),
        (
            "quads",
            "materials.cobble.params.tess-displacement.domain=\"quads\"",
            "quad patches",
        ),
    ] {
        refuse_on_mesh(what, set, words);
    }
}

fn refuse_on_mesh(what: &str, set: &str, words: &str) {
    let dir = scratch(&format!("gltf/{what}"));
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
        .args(["--set", set])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(2), "{what}: {stderr}");
    assert_eq!(stderr.trim().lines().count(), 1, "{what}: {stderr}");
    assert!(
        stderr.contains("ball") && stderr.contains("imported glTF mesh") && stderr.contains(words),
        "{what}: {stderr}"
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

/// `assets/gltf/nodes.gltf` (scripts/make_gltf.py): mesh "pair" (a 16 x 8
/// sphere in two primitives) under node "root", instanced by its children
/// "arm" and "mirror"; mesh "quad" instanced by no node.
fn nodes_gltf() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/gltf/nodes.gltf")
}

/// The world matrices of "arm" and "mirror", composed here from the
/// script's constants (its ROOT, ARM, MIRROR), not from the file.
fn nodes_world() -> (glam::DMat4, glam::DMat4) {
    use glam::{DMat4, DQuat, DVec3};
    let root = DMat4::from_translation(DVec3::new(0.25, -0.1, 0.0))
        * DMat4::from_quat(DQuat::from_rotation_z(20f64.to_radians()))
        * DMat4::from_scale(DVec3::splat(1.5));
    let arm = DMat4::from_translation(DVec3::new(0.2, 0.0, 0.1))
        * DMat4::from_quat(DQuat::from_rotation_y(35f64.to_radians()))
        * DMat4::from_scale(DVec3::new(1.0, 0.6, 0.8));
    let mirror = DMat4::from_translation(DVec3::new(-0.3, 0.05, 0.0))
        * DMat4::from_scale(DVec3::new(-0.9, 0.9, 0.9))
        * DMat4::from_quat(DQuat::from_rotation_x(15f64.to_radians()));
    (root * arm, root * mirror)
}

/// Mesh `name`'s primitives as the file stores them: positions, normals
/// and triangles (indices offset by the primitives before), read with the
/// gltf crate here, apart from the import.
fn source_mesh(name: &str) -> (Vec<glam::DVec3>, Vec<glam::DVec3>, Vec<[u32; 3]>) {
    let file = nodes_gltf();
    let g = gltf::Gltf::from_slice(&std::fs::read(&file).unwrap()).unwrap();
    let bin = std::fs::read(file.with_extension("bin")).unwrap();
    let mesh = g.meshes().find(|m| m.name() == Some(name)).unwrap();
    let (mut p, mut n, mut t) = (Vec::new(), Vec::new(), Vec::new());
    for prim in mesh.primitives() {
        let r = prim.reader(|_| Some(&bin[..]));
        let first = p.len() as u32;
        let d3 = |v: [f32; 3]| glam::DVec3::from(v.map(f64::from));
        p.extend(r.read_positions().unwrap().map(d3));
        n.extend(r.read_normals().unwrap().map(d3));
        let idx: Vec<u32> = r.read_indices().unwrap().into_u32().collect();
        t.extend(
            idx.chunks_exact(3)
                .map(|c| [first + c[0], first + c[1], first + c[2]]),
        );
    }
    (p, n, t)
}

/// Both primitives of "pair" are imported, placed by the named node's
/// world matrix (parent times child, TRS and matrix forms), normals by
/// its inverse transpose, the winding kept for "arm" (determinant > 0) and
/// reversed for "mirror" (< 0). The file's transforms are f32, so the
/// positions agree within 1e-6, and the triangles exactly.
#[test]
fn node_transforms_place_both_primitives_as_the_composed_source() {
    use asperity::scene::gltf::MeshBase;
    let (src_p, src_n, src_t) = source_mesh("pair");
    // 16 x 8 grid: rows 0..4 and 4..8, 17 vertices a row.
    assert_eq!(src_p.len(), 2 * 5 * 17);
    assert_eq!(src_t.len(), 2 * (16 * 4 * 2 - 16));
    let (arm, mirror) = nodes_world();
    for (node, world) in [("arm", arm), ("mirror", mirror)] {
        let b = MeshBase::import_at(&nodes_gltf(), "pair", Some(node)).unwrap();
        let (label, placed) = b.node.clone().unwrap();
        assert_eq!(label, node);
        let normal = glam::DMat3::from_mat4(world).inverse().transpose();
        assert_eq!(b.positions.len(), src_p.len());
        let (mut dp, mut dn) = (0.0_f64, 0.0_f64);
        for i in 0..src_p.len() {
            dp = dp.max((b.positions[i] - world.transform_point3(src_p[i])).length());
            dn = dn.max((b.normals[i] - (normal * src_n[i]).normalize()).length());
        }
        assert!(dp < 1e-6, "{node}: positions off by {dp:e}");
        assert!(dn < 1e-6, "{node}: normals off by {dn:e}");
        assert!(
            (placed - world).abs_diff_eq(glam::DMat4::ZERO, 1e-6),
            "{node}"
        );
        let flipped: Vec<[u32; 3]> = src_t.iter().map(|&[a, b, c]| [a, c, b]).collect();
        let want = if world.determinant() < 0.0 {
            &flipped
        } else {
            &src_t
        };
        assert_eq!(&b.triangles, want, "{node}");
    }
    // `#N` names node N (here "mirror", node 2).
    let by_index = MeshBase::import_at(&nodes_gltf(), "pair", Some("#2")).unwrap();
    let by_name = MeshBase::import_at(&nodes_gltf(), "pair", Some("mirror")).unwrap();
    assert_eq!(by_index.positions, by_name.positions);
    assert_eq!(by_index.node.unwrap().0, "mirror");
    // A mesh no node instances keeps its own space, bit for bit.
    let (q_p, _, _) = source_mesh("quad");
    let q = MeshBase::import(&nodes_gltf(), "quad").unwrap();
    assert!(q.node.is_none());
    assert_eq!(q.positions, q_p);
}

/// The mirrored node: every face's geometric normal and every vertex
/// normal point outward from the ellipsoid's centre, and the handedness
/// flips with the mirror (`w = -1` where "arm" has `+1`), with
/// `B = w (n x T)` along `+v` (`P_v`) on both.
#[test]
fn a_mirrored_node_keeps_outward_normals_and_flips_the_handedness() {
    use asperity::scene::gltf::MeshBase;
    let (arm, mirror) = nodes_world();
    for (node, world, hand) in [("arm", arm, 1.0), ("mirror", mirror, -1.0)] {
        let b = MeshBase::import_at(&nodes_gltf(), "pair", Some(node)).unwrap();
        let centre = world.transform_point3(glam::DVec3::ZERO);
        for (i, (&p, &n)) in b.positions.iter().zip(&b.normals).enumerate() {
            assert!(n.dot(p - centre) > 0.0, "{node}: vertex {i} normal inward");
        }
        for (k, t) in b.triangles.iter().enumerate() {
            let [a, bb, c] = t.map(|i| b.positions[i as usize]);
            let face = (bb - a).cross(c - a);
            assert!(
                face.dot((a + bb + c) / 3.0 - centre) > 0.0,
                "{node}: triangle {k} winds inward"
            );
        }
        // Off the poles (their frame is degenerate on a uv sphere).
        let mut checked = 0;
        for i in 0..b.positions.len() {
            let lat = (b.uvs[i].y - 0.5).abs();
            if lat > 0.4 {
                continue;
            }
            checked += 1;
            assert_eq!(b.w[i], hand, "{node}: vertex {i}");
            let t = b.pu[i].normalize();
            let bitangent = b.w[i] * b.normals[i].cross(t);
            assert!(bitangent.dot(b.pv[i]) > 0.0, "{node}: vertex {i}");
        }
        assert!(checked > 100, "{checked}");
    }
}

/// The nodes test file under the cobble-sphere view: `surface` names
/// `nodes.gltf` by its absolute path.
fn nodes_scene(node: Option<&str>, technique: &str) -> String {
    let node = node.map_or(String::new(), |n| format!(r#", node = "{n}""#));
    let surface = format!(
        r#"{{ kind = "gltf", path = "{}", mesh = "pair"{node} }}"#,
        nodes_gltf().display()
    );
    sphere_scene(&surface, technique).replace("distance = 3.2", "distance = 4.5")
}

/// The truth (prism BVH over the same placed triangles) and the render of
/// the mirrored node agree, against the truth shaded with the relief's
/// exact normals: pom's FLIP mean within 0.08 (measured 0.053) and its uv
/// error p95 within 0.5 px (0.18), normal mapping's FLIP mean within 0.1
/// (0.066). The exact normals do not read the handedness, so a wrong `w`
/// (the normal map's bitangent turned over) fails here: forcing `w = +1`
/// on the mirror measured pom's FLIP mean 0.357.
#[test]
fn the_truth_and_the_render_agree_on_a_mirrored_node() {
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    let options = AccuracyOptions {
        truth: TruthOptions {
            cache_dir: Some(scratch("gltf/nodes-truth")),
            exact_normals: true,
            ..TruthOptions::default()
        },
        timed_frames: 0,
    };
    for (technique, flip_bound) in [("pom", 0.08), ("normal", 0.1)] {
        let scene = load("mirror", &nodes_scene(Some("mirror"), technique));
        let m = measure(&renderer, &scene, &options).unwrap_or_else(|e| panic!("{technique}: {e}"));
        let r = &m.report;
        eprintln!(
            "{technique}: FLIP mean {:.5}, uv p95 {:.3} px, p99 {:.3} px, hit/miss {:.4}, compared {}",
            r.flip.mean,
            r.uv_error_pixels.p95.unwrap(),
            r.uv_error_pixels.p99.unwrap(),
            r.hit_miss_disagreement,
            r.compared_pixels
        );
        assert!(r.compared_pixels > 1000, "{}", r.compared_pixels);
        assert!(
            r.flip.mean <= flip_bound,
            "{technique}: FLIP mean {}",
            r.flip.mean
        );
        assert!(
            r.hit_miss_disagreement < 0.03,
            "{technique}: {}",
            r.hit_miss_disagreement
        );
        if technique == "pom" {
            let p95 = r.uv_error_pixels.p95.unwrap();
            assert!(p95 <= 0.5, "pom uv p95 {p95} px");
        }
    }
    assert_clean(&ctx);
}

/// Runs `render --dry-run` on `scene` text and returns its one-line
/// refusal (exit code 2).
fn refused_scene(test: &str, text: &str) -> String {
    let dir = scratch(&format!("gltf/{test}"));
    let scene = dir.join(format!("{test}.toml"));
    std::fs::write(&scene, text).unwrap();
    let out = dir.join("out.png");
    let run = Command::new(BIN)
        .env("LP_NUM_THREADS", "2")
        .args(["render", "--dry-run"])
        .arg(&scene)
        .arg("-o")
        .arg(&out)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&run.stderr).trim().to_string();
    assert_eq!(run.status.code(), Some(2), "{stderr}");
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    assert!(
        stderr.contains("nodes.gltf") && stderr.contains("objects[0].surface"),
        "{stderr}"
    );
    assert!(!out.exists());
    stderr
}

#[test]
fn a_mesh_instanced_by_two_nodes_needs_the_node_key() {
    let line = refused_scene("two-instances", &nodes_scene(None, "normal"));
    assert!(
        line.contains("mesh 'pair' is instanced by 2 nodes ('arm', 'mirror')")
            && line.contains("node = \"arm\""),
        "{line}"
    );
    let line = refused_scene("no-such-node", &nodes_scene(Some("leg"), "normal"));
    assert!(
        line.contains("has no node 'leg'; the nodes instancing mesh 'pair': 'arm', 'mirror'"),
        "{line}"
    );
    let line = refused_scene("wrong-node", &nodes_scene(Some("root"), "normal"));
    assert!(
        line.contains("node 'root' does not instance mesh 'pair'"),
        "{line}"
    );
}

/// A flat mesh (a grid at `y = 0`: its bounding box has a zero side) is a
/// normal surface: it loads, and pom on it measures like pom on the
/// analytic plane of the same size and uv layout, each against its own
/// truth, seen from above with the borders out of view (at an open mesh's
/// border pom and its truth disagree more than on the plane's: 2.5 % of
/// the pixels hit/miss against 0.05 %, not judged here).
#[test]
fn a_flat_gltf_grid_measures_like_the_analytic_plane() {
    let dir = scratch("gltf/flat-grid");
    support::gltf::flat_grid(8, 6.0, 1).write_gltf(&dir, "grid");
    let text = support::gltf::mesh_scene("grid.gltf", "grid", "pom")
        .replace("elevation_deg = 40", "elevation_deg = 75");
    let plane = text.replace(
        r#"{ kind = "gltf", path = "grid.gltf", mesh = "grid" }"#,
        r#"{ kind = "plane", size = [6.0, 6.0] }"#,
    );
    assert_ne!(plane, text);
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    let options = truth_options(&scratch("gltf/flat-grid-truth"));
    let mesh = support::inline("flat-grid", &text, &[], &dir);
    let analytic = support::inline("flat-plane", &plane, &[], &dir);
    let m = measure(&renderer, &mesh, &options).expect("the flat grid measures");
    let a = measure(&renderer, &analytic, &options).expect("the plane measures");
    let (fm, fa) = (m.report.flip.p99, a.report.flip.p99);
    assert!(
        fm <= fa * 1.1 + 0.01,
        "FLIP p99 {fm:.4} on the flat grid, {fa:.4} on the plane"
    );
    let (um, ua) = (
        m.report.uv_error_pixels.p99.unwrap(),
        a.report.uv_error_pixels.p99.unwrap(),
    );
    assert!(
        um <= ua * 1.1 + 0.1,
        "uv error p99 {um} px on the flat grid, {ua} on the plane"
    );
    let (hm, ha) = (
        m.report.hit_miss_disagreement,
        a.report.hit_miss_disagreement,
    );
    assert!((hm - ha).abs() < 0.01, "hit/miss {hm} vs {ha}");
    assert_clean(&ctx);
}

/// A 64x64 view of the flat 2x2 grid `gltf` (mesh `grid`) from above at
/// `elevation_deg` (negative: from below), lit by one directional light
/// from the camera's side, drawn with `technique` and the textures the
/// glTF names.
fn textured_scene(gltf: &str, technique: &str, elevation_deg: f64) -> String {
    let light_y = if elevation_deg < 0.0 { -0.8 } else { 0.8 };
    format!(
        r#"[image]
size = [64, 64]

[camera]
kind = "orbit"
elevation_deg = {elevation_deg}
azimuth_deg = 20
distance = 3.0
fov_deg = 45

[[lights]]
kind = "directional"
direction = [-0.3, {light_y}, 0.5]

[materials.m]
technique = "{technique}"

[[objects]]
name = "quad"
surface = {{ kind = "gltf", path = "{gltf}", mesh = "grid" }}
material = "m"
"#
    )
}

/// Writes `img` as `dir/NAME.jpg` (quality 90) and its decoded pixels as
/// `dir/NAME.png`: the same texture in both formats.
fn jpeg_and_png(dir: &Path, name: &str, img: &image::RgbImage) {
    let mut bytes = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut bytes, 90)
        .encode_image(img)
        .expect("JPEG encodes");
    std::fs::write(dir.join(format!("{name}.jpg")), &bytes).unwrap();
    let decoded = image::load_from_memory(&bytes).expect("JPEG decodes");
    decoded
        .to_rgb8()
        .save(dir.join(format!("{name}.png")))
        .expect("PNG written");
}

/// Writes the 4x4 flat grid as `dir/NAME.gltf` for each `(NAME, EXT,
/// double_sided)`: textured with `albedo.EXT` and `normal.EXT` beside it,
/// or untextured where `EXT` is empty.
fn textured_grids(dir: &Path, grids: &[(&str, &str, bool)]) {
    for &(name, ext, double_sided) in grids {
        let grid = support::gltf::flat_grid(4, 2.0, 1);
        let grid = if ext.is_empty() {
            grid
        } else {
            grid.textured(
                &format!("albedo.{ext}"),
                &format!("normal.{ext}"),
                double_sided,
            )
        };
        grid.write_gltf(dir, name);
    }
}

fn render_color(renderer: &Renderer, scene: &LoadedScene) -> image::RgbaImage {
    support::render_analysis(renderer, scene).color
}

/// glTF 2.0's core allows JPEG textures: a glTF whose base colour and
/// normal textures are JPEG files renders under normal mapping, and the
/// same glTF with the textures converted to PNG renders the same (FLIP
/// mean at most 0.01); the textures are in the picture (FLIP mean against
/// the untextured mesh at least 0.05), and `albedo_map = false`,
/// `normal_map = false` turn them off (the untextured mesh exactly).
#[test]
fn a_gltf_with_jpeg_textures_renders_as_its_png_copy() {
    let dir = scratch("gltf/jpeg");
    jpeg_and_png(&dir, "albedo", &support::gltf::base_color_texture(64));
    jpeg_and_png(&dir, "normal", &support::gltf::normal_texture(64));
    textured_grids(
        &dir,
        &[
            ("jpeg", "jpg", false),
            ("png", "png", false),
            ("plain", "", false),
        ],
    );
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    let [jpeg, png, plain] = ["jpeg", "png", "plain"].map(|name| {
        let text = textured_scene(&format!("{name}.gltf"), "normal", 60.0);
        render_color(&renderer, &support::inline(name, &text, &[], &dir))
    });
    let flip = |a: &image::RgbaImage, b: &image::RgbaImage| {
        asperity::metrics::image::compare(a, b, None)
            .expect("same size")
            .metrics
            .flip
            .mean
    };
    let (same, textured) = (flip(&png, &jpeg), flip(&plain, &jpeg));
    assert!(same <= 0.01, "FLIP mean {same} JPEG against PNG");
    assert!(
        textured >= 0.05,
        "FLIP mean {textured} against the untextured mesh"
    );
    // Both textures turned off in the scene's material: the untextured
    // mesh, pixel for pixel.
    let off = textured_scene("jpeg.gltf", "normal", 60.0).replace(
        "technique = \"normal\"",
        "technique = \"normal\"\nalbedo_map = false\nnormal_map = false",
    );
    let off = render_color(&renderer, &support::inline("off", &off, &[], &dir));
    assert!(
        off.as_raw() == plain.as_raw(),
        "textures off differ from the untextured mesh"
    );
    // The plan and the budget read the JPEGs' sizes from their headers.
    let scene = dir.join("jpeg.toml");
    std::fs::write(&scene, textured_scene("jpeg.gltf", "normal", 60.0)).unwrap();
    let run = Command::new(BIN)
        .env("LP_NUM_THREADS", "2")
        .args(["render", "--dry-run"])
        .arg(&scene)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert_eq!(run.status.code(), Some(0), "{stdout}");
    assert!(stdout.contains("albedo map: 64x64 texels"), "{stdout}");
    assert_clean(&ctx);
}

/// Pixels some object drew (analysis status not background).
fn coverage(out: &asperity::render::renderer::RenderOutput) -> usize {
    let landed = out.landed.as_ref().expect("analysis targets");
    landed.iter().filter(|p| p[3] != 0.0).count()
}

/// A double-sided glTF quad (`doubleSided: true`) seen from behind, its
/// view and light mirrored through the quad's plane, shows its front's
/// picture mirrored: the orbit camera below the quad keeps +y up, so the
/// back view is the front view flipped top to bottom. Normal mapping with
/// base colour and normal textures: the same pixel coverage as the front
/// view, FLIP mean at most 0.01 against the flipped front view, and the
/// truth agrees on both sides as closely (FLIP mean within 0.01 of the
/// front's). The same quad single-sided is culled from behind (no pixel).
#[test]
fn a_double_sided_gltf_quad_seen_from_behind_shows_its_front_mirrored_and_lit() {
    let dir = scratch("gltf/double-sided");
    for (name, texture) in [
        ("albedo.png", support::gltf::base_color_texture(64)),
        ("normal.png", support::gltf::normal_texture(64)),
    ] {
        let rgba = image::DynamicImage::from(texture).to_rgba8();
        std::fs::write(dir.join(name), support::png_bytes(&rgba)).unwrap();
    }
    textured_grids(&dir, &[("two", "png", true), ("one", "png", false)]);
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    let scene = |gltf: &str, elevation: f64| {
        let text = textured_scene(gltf, "normal", elevation);
        support::inline(gltf.trim_end_matches(".gltf"), &text, &[], &dir)
    };
    let (front_scene, back_scene) = (scene("two.gltf", 60.0), scene("two.gltf", -60.0));
    let front = support::render_analysis(&renderer, &front_scene);
    let back = support::render_analysis(&renderer, &back_scene);
    let culled = support::render_analysis(&renderer, &scene("one.gltf", -60.0));
    let (cf, cb) = (coverage(&front), coverage(&back));
    assert!(cf > 1000, "front coverage {cf} of 4096 pixels");
    assert_eq!(cb, cf, "back coverage {cb}, front {cf}");
    assert_eq!(coverage(&culled), 0, "a single-sided quad seen from behind");
    let flipped = image::imageops::flip_vertical(&front.color);
    let mirror = asperity::metrics::image::compare(&flipped, &back.color, None)
        .unwrap()
        .metrics
        .flip
        .mean;
    assert!(
        mirror <= 0.01,
        "FLIP mean {mirror}: back against the front flipped"
    );
    let options = truth_options(&scratch("gltf/double-sided-truth"));
    let f = measure(&renderer, &front_scene, &options)
        .unwrap()
        .report
        .flip
        .mean;
    let b = measure(&renderer, &back_scene, &options)
        .unwrap()
        .report
        .flip
        .mean;
    assert!(
        b <= f + 0.01,
        "FLIP mean against the truth {b} from behind, {f} in front"
    );
    assert_clean(&ctx);
}

/// Runs `render --dry-run` on scene `text` written to `dir`: the exit code
/// and stderr.
fn dry_run(dir: &Path, text: &str) -> (Option<i32>, String) {
    let scene = dir.join("scene.toml");
    std::fs::write(&scene, text).unwrap();
    let run = Command::new(BIN)
        .env("LP_NUM_THREADS", "2")
        .args(["render", "--dry-run"])
        .arg(&scene)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&run.stderr).trim().to_string();
    assert!(!stderr.contains("panicked"), "{stderr}");
    (run.status.code(), stderr)
}

/// The lines of `stderr` holding `word`.
fn lines_with<'a>(stderr: &'a str, word: &str) -> Vec<&'a str> {
    stderr.lines().filter(|l| l.contains(word)).collect()
}

/// A glTF listing an extension in `extensionsRequired` is refused in one
/// line naming it (asperity implements none), not with the JSON
/// validator's words.
#[test]
fn a_required_extension_is_refused_in_one_line_naming_it() {
    let text = edited(|d| {
        d["extensionsUsed"] = serde_json::json!(["KHR_draco_mesh_compression"]);
        d["extensionsRequired"] = serde_json::json!(["KHR_draco_mesh_compression"]);
    });
    let line = refuse("required-extension", &text, "sphere");
    assert!(
        line.contains(
            "requires extension \"KHR_draco_mesh_compression\" (extensionsRequired), which asperity does not implement"
        ),
        "{line}"
    );
}

/// The textured grid with `KHR_texture_transform` on its base colour, one
/// more extension used, and its normal texture embedded (a `data:` uri).
fn extended_grid(dir: &Path) {
    std::fs::write(
        dir.join("albedo.png"),
        support::png_bytes(
            &image::DynamicImage::from(support::gltf::base_color_texture(16)).to_rgba8(),
        ),
    )
    .unwrap();
    let mut g = support::gltf::flat_grid(2, 2.0, 1).textured("albedo.png", "normal.png", false);
    g.json["extensionsUsed"] =
        serde_json::json!(["KHR_texture_transform", "KHR_materials_emissive_strength"]);
    g.json["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"]["extensions"] =
        serde_json::json!({ "KHR_texture_transform": { "scale": [2.0, 2.0] } });
    g.json["images"][1]["uri"] = serde_json::json!("data:image/png;base64,AAAA");
    g.write_gltf(dir, "grid");
}

/// Extensions a file uses and asperity ignores are each said once, in one
/// line naming them (`KHR_texture_transform` with the texture it moves),
/// and the embedded normal texture once with its count and origin; with
/// `normal_map = false` the embedded texture is not wanted and not
/// mentioned, nor is it when the scene names its own normal map.
#[test]
fn ignored_extensions_and_embedded_textures_are_each_said_once() {
    let dir = scratch("gltf/extensions");
    extended_grid(&dir);
    let scene = textured_scene("grid.gltf", "normal", 60.0);
    let (code, stderr) = dry_run(&dir, &scene);
    assert_eq!(code, Some(0), "{stderr}");
    let transform = lines_with(&stderr, "KHR_texture_transform");
    assert_eq!(transform.len(), 1, "{stderr}");
    assert!(
        transform[0]
            .contains("baseColorTexture uses KHR_texture_transform, which asperity ignores"),
        "{stderr}"
    );
    let other = lines_with(&stderr, "KHR_materials_emissive_strength");
    assert_eq!(other.len(), 1, "{stderr}");
    assert!(
        other[0].contains("uses extension KHR_materials_emissive_strength, which asperity ignores")
    );
    let embedded = lines_with(&stderr, "embedded");
    assert_eq!(embedded.len(), 1, "{stderr}");
    assert!(
        embedded[0]
            .contains("1 texture is embedded in the file (the glTF's normalTexture, image 1)"),
        "{stderr}"
    );
    let off = scene.replace(
        "technique = \"normal\"",
        "technique = \"normal\"\nnormal_map = false",
    );
    let (code, stderr) = dry_run(&dir, &off);
    assert_eq!(code, Some(0), "{stderr}");
    assert!(lines_with(&stderr, "embedded").is_empty(), "{stderr}");
    std::fs::copy(dir.join("albedo.png"), dir.join("own-normal.png")).unwrap();
    let own = scene.replace(
        "technique = \"normal\"",
        "technique = \"normal\"\nnormal_map = \"own-normal.png\"",
    );
    let (code, stderr) = dry_run(&dir, &own);
    assert_eq!(code, Some(0), "{stderr}");
    assert!(lines_with(&stderr, "embedded").is_empty(), "{stderr}");
}

/// A bad texture the glTF names is refused naming where it came from (the
/// object's surface key and "the glTF's baseColorTexture, image 0"), not a
/// material key the scene never wrote; `albedo_map = true` is refused
/// naming what is allowed.
#[test]
fn a_bad_gltf_texture_is_named_by_its_place_in_the_gltf() {
    let dir = scratch("gltf/bad-texture");
    std::fs::write(dir.join("albedo.png"), "not an image").unwrap();
    std::fs::write(dir.join("normal.png"), "not an image").unwrap();
    support::gltf::flat_grid(2, 2.0, 1)
        .textured("albedo.png", "normal.png", false)
        .write_gltf(&dir, "grid");
    let scene = textured_scene("grid.gltf", "pixel-lit", 60.0);
    let (code, line) = dry_run(&dir, &scene);
    assert_eq!(code, Some(2), "{line}");
    assert_eq!(line.lines().count(), 1, "{line}");
    assert!(
        line.contains("objects[0].surface: the glTF's baseColorTexture, image 0: ")
            && line.contains("albedo.png: not a readable image"),
        "{line}"
    );
    assert!(!line.contains("albedo_map"), "{line}");
    let on = scene.replace(
        "technique = \"pixel-lit\"",
        "technique = \"pixel-lit\"\nalbedo_map = true",
    );
    let (code, line) = dry_run(&dir, &on);
    assert_eq!(code, Some(2), "{line}");
    assert!(
        line.contains("materials.m.albedo_map")
            && line.contains("expected a file name, or false for no map"),
        "{line}"
    );
}

/// The shipped glTF box under pom: a landed point past a face's edge has a
/// uv on another chart of the atlas (or in none), far from the truth's, so
/// the uv error in texels is taken over the pixels landed on the truth's
/// own chart only (p99 199 texels with every pixel; measured 2.72 on the
/// own chart: under 3) and the others are reported apart, as cross-chart
/// pixels (measured 501, 1.4 % of the compared ones) with their
/// ray-distance error (measured p99 0.164 world units, against 0.0174 over
/// every compared pixel): each compared pixel is in exactly one of the two.
#[test]
fn gltf_box_pom_reports_cross_chart_pixels_apart_from_the_texel_error() {
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    let scene = support::shipped("gltf-box", &[]);
    let options = truth_options(&scratch("gltf/box-truth"));
    let r = measure(&renderer, &scene, &options)
        .expect("gltf-box measures")
        .report;
    let texels = r.uv_error_texels.p99.expect("pixels compared");
    let c = &r.cross_chart;
    eprintln!(
        "uv p99 {texels} texels; cross-chart {} px ({:.4}), distance p99 {:?}",
        c.pixels, c.fraction, c.distance_error.p99
    );
    // The march follows the mesh's uv (the uv frames, built for the box:
    // its texel density changes 1.9-fold between neighbouring triangles);
    // extrapolating the fragment's Jacobian read 2.72 texels, with the same
    // hit/miss disagreement, 0.00697.
    assert!(texels < 2.0, "uv error p99 {texels} texels");
    assert!(
        r.hit_miss_disagreement <= 0.007,
        "hit/miss {}",
        r.hit_miss_disagreement
    );
    assert!(c.pixels > 0 && c.fraction < 0.05, "{c:?}");
    assert_eq!(r.uv_error_texels.count + c.pixels, r.compared_pixels);
    assert_eq!(c.distance_error.count, c.pixels);
    assert_eq!(r.uv_error_pixels.count, r.compared_pixels);
    assert_clean(&ctx);
}

/// The uv frames are built only for a mesh whose texel density varies
/// between neighbouring triangles: the shipped box (its vertices crowd
/// towards the rounded edges with a sine, its uv is linear in the grid
/// index) and not a uniformly laid-out grid or a plane; the box's frames
/// invert its triangles' Jacobians (`grad u . P_u = 1`, `grad u . P_v = 0`,
/// from two points of one triangle).
#[test]
fn uv_frames_are_built_only_where_the_texel_density_varies() {
    use asperity::render::uv_frames;
    let boxed = support::shipped("gltf-box", &[]);
    let surface = &boxed.desc.objects[0].surface;
    let (mesh, variation) = uv_frames::needed(surface).expect("the box needs its uv frames");
    assert!(variation > 1.5, "variation {variation}");
    let dir = scratch("gltf/uv-frames-grid");
    support::gltf::flat_grid(4, 2.0, 1).write_gltf(&dir, "grid");
    let text = support::gltf::mesh_scene("grid.gltf", "grid", "pom");
    let grid = support::inline("grid", &text, &[], &dir);
    let grid_mesh = grid.desc.objects[0].surface.mesh_base().expect("imported");
    assert_eq!(uv_frames::variation(grid_mesh), 1.0);
    assert!(uv_frames::needed(&grid.desc.objects[0].surface).is_none());
    let plane = support::shipped("bricks-plane", &[]);
    assert!(uv_frames::needed(&plane.desc.objects[0].surface).is_none());
    // A point of the box's face near a rounded edge and a step along u
    // and v inside its triangle: the frame maps the world step back.
    let uv = glam::DVec2::new(0.3, 0.25);
    let (gu, gv) = uv_frames::frame_at(mesh, uv).expect("a frame");
    let d = 1e-5;
    let at = |q: glam::DVec2| surface.eval(q).p;
    let (pu, pv) = (
        (at(uv + glam::DVec2::new(d, 0.0)) - at(uv)) / d,
        (at(uv + glam::DVec2::new(0.0, d)) - at(uv)) / d,
    );
    for (got, want) in [
        (gu.dot(pu), 1.0),
        (gu.dot(pv), 0.0),
        (gv.dot(pu), 0.0),
        (gv.dot(pv), 1.0),
    ] {
        assert!((got - want).abs() < 1e-6, "{got} against {want}");
    }
}

/// Every registered technique draws a double-sided quad from behind (its
/// stages compiled with the double-sided define, validation clean):
/// vertex-lit lit per vertex on both sides, the relief riders carving into
/// the back face, both displacement techniques (the TCS culls no patch as
/// facing away), each covering at least 0.9 of its front view's pixels (a
/// displaced sheet is not symmetric about the base, so the two views need
/// not match exactly).
#[test]
fn every_technique_draws_a_double_sided_quad_from_behind() {
    let dir = scratch("gltf/double-sided-families");
    support::gltf::flat_grid(4, 2.0, 1)
        .textured("albedo.png", "normal.png", true)
        .write_gltf(&dir, "two");
    for (img, name) in [
        (support::gltf::base_color_texture(32), "albedo.png"),
        (support::gltf::normal_texture(32), "normal.png"),
    ] {
        let rgba = image::DynamicImage::from(img).to_rgba8();
        std::fs::write(dir.join(name), support::png_bytes(&rgba)).unwrap();
    }
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    for technique in asperity::technique::names() {
        let view = |elevation: f64| {
            let text = textured_scene("two.gltf", technique, elevation).replace(
                "[[objects]]",
                "height = { kind = \"cobblestones\", size = 64, seed = 7, cells = 4 }\nheight_scale = 0.02\nnormal_map = false\n\n[[objects]]",
            );
            let scene = support::inline(technique, &text, &[], &dir);
            coverage(&support::render_analysis(&renderer, &scene))
        };
        let (front, back) = (view(60.0), view(-60.0));
        eprintln!("{technique}: coverage {front} in front, {back} behind");
        assert!(front > 1000, "{technique}: front coverage {front}");
        assert!(
            back as f64 >= 0.9 * front as f64,
            "{technique}: back coverage {back}, front {front}"
        );
    }
    assert_clean(&ctx);
}
