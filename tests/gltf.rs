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
