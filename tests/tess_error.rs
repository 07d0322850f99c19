//! tess-displacement's `mode = "error"`: watertight with mixed levels on a
//! closed surface and on terrain, the bound holds against the truth (p99
//! screen-space landing error within `max_error_px`), flat and linear
//! relief tessellates at level 1, and the CPU twin's triangle count is the
//! GPU's. Every render runs under the validation layer at 192x192 or
//! smaller.

mod support;

use asperity::accuracy::{AccuracyOptions, measure};
use asperity::reference::truth::TruthOptions;
use asperity::render::renderer::{RenderOptions, RenderOutput, Renderer};
use asperity::scene::desc::LoadedScene;
use std::path::Path;
use support::{DISPLACED_TORUS, assert_clean, context, holes, inline, scratch, shaders, shipped};

fn render(r: &Renderer, scene: &LoadedScene, options: RenderOptions) -> RenderOutput {
    r.render(scene, &options)
        .unwrap_or_else(|e| panic!("{}: {e}", scene.file.display()))
}

/// Both patch shapes: triangles, and quads on the texel-centre grid.
const DOMAINS: [&str; 2] = ["triangles", "quads"];

fn stat(out: &RenderOutput, name: &str) -> u64 {
    out.statistics
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, v)| *v)
        .unwrap_or_else(|| panic!("no statistic {name}"))
}

#[test]
fn error_mode_is_watertight_with_mixed_levels_on_the_torus_and_terrain() {
    let ctx = context();
    let r = Renderer::new(ctx.clone(), shaders());
    let mut cases: Vec<(String, LoadedScene)> = Vec::new();
    for domain in DOMAINS {
        let d = format!("tess-displacement.domain=\"{domain}\"");
        cases.push((
            format!("torus error 0.5 px, {domain}"),
            inline(
                "torus",
                DISPLACED_TORUS,
                &[
                    "tess-displacement.mode=\"error\"",
                    "tess-displacement.patch_texels=16.0",
                    "tess-displacement.max_error_px=0.5",
                    "tess-displacement.cull=false",
                    &d,
                ],
                Path::new("."),
            ),
        ));
        cases.push((
            format!("terrain error 0.5 px, {domain}"),
            shipped(
                "terrain",
                &[
                    "image.size=[112,112]",
                    "tess-displacement.mode=\"error\"",
                    "tess-displacement.max_error_px=0.5",
                    "tess-displacement.patch_texels=16.0",
                    "tess-displacement.cull=false",
                    &d,
                ],
            ),
        ));
    }
    for (name, scene) in &cases {
        let out = render(
            &r,
            scene,
            RenderOptions {
                flag_back_faces: true,
                ..Default::default()
            },
        );
        let t = &out.plan.tessellation[0];
        let (inside, bad) = holes(&out, scene, 1);
        println!(
            "{name}: levels {:?} over {} patches, {inside} eroded-mask pixels, {bad} flag/background",
            t.edge_levels, t.patches
        );
        // Neighbouring patches really differ: at least three levels, the
        // largest over four times the smallest.
        assert!(t.edge_levels.len() >= 3, "{name}: {t:?}");
        assert!(t.max_factor >= 4.0 * t.min_factor, "{name}: {t:?}");
        assert!(
            inside > 2000,
            "{name}: only {inside} pixels inside the mask"
        );
        assert_eq!(bad, 0, "{name}: {bad} holes inside the surface");
    }
    assert_clean(&ctx);
}

#[test]
fn error_mode_keeps_the_p99_screen_error_within_max_error_px() {
    let ctx = context();
    let r = Renderer::new(ctx.clone(), shaders());
    let options = AccuracyOptions {
        truth: TruthOptions {
            exact_normals: true,
            cache_dir: Some(scratch("tess-error-truth")),
            ..Default::default()
        },
        timed_frames: 0,
    };
    // Quads on 8-texel patches already stay within 1 px at level 1 here,
    // so their targets go finer.
    for (domain, patch_texels, targets) in [
        ("triangles", 64.0, [4.0, 2.0, 0.5]),
        ("quads", 8.0, [2.0, 0.5, 0.25]),
    ] {
        let mut last: Option<u64> = None;
        for px in targets {
            let scene = shipped(
                "bricks-plane",
                &[
                    "image.size=[192,192]",
                    "camera.elevation_deg=30",
                    "technique=\"tess-displacement\"",
                    "tess-displacement.mode=\"error\"",
                    &format!("tess-displacement.max_error_px={px}"),
                    &format!("tess-displacement.domain=\"{domain}\""),
                    &format!("tess-displacement.patch_texels={patch_texels}"),
                ],
            );
            let a = measure(&r, &scene, &options).unwrap_or_else(|e| panic!("{e}"));
            let p99 = a.report.uv_error_pixels.p99.unwrap();
            let tris = stat(&a.render, "clipping_invocations");
            println!(
                "{domain}, max_error_px {px}: p99 {p99:.3} px over {} pixels, {tris} triangles, levels {:?}",
                a.report.uv_error_pixels.count, a.render.plan.tessellation[0].edge_levels
            );
            assert!(a.report.uv_error_pixels.count > 10_000);
            assert!(p99 <= px, "{domain}: p99 {p99} px > {px}");
            // A tighter target costs more triangles.
            if let Some(l) = last {
                assert!(
                    tris > l,
                    "{domain}: {tris} triangles at {px} px, {l} at the looser target"
                );
            }
            last = Some(tris);
        }
    }
    assert_clean(&ctx);
}

/// A plane at 30 degrees whose height map is given per test.
const FLAT: &str = r#"
[image]
size = [96, 96]

[camera]
kind = "orbit"
elevation_deg = 30
azimuth_deg = 20
distance = 2.0
fov_deg = 45

[[lights]]
kind = "directional"
direction = [0.5, 0.8, 0.3]
intensity = 2.5

[materials.m]
technique = "tess-displacement"
height_scale = 0.1
z0 = 0.5
address = "clamp"

[materials.m.params.tess-displacement]
mode = "error"
max_error_px = 0.25
patch_texels = 8.0
cull = false

# Open sides: the triangles counted are the patches' alone (with walls the
# skirt's pipeline adds its own to the frame's clipping invocations).
[[objects]]
surface = { kind = "plane", size = [1.5, 1.5], tile = [1.0, 1.0] }
material = "m"
relief_sides = "open"
"#;

#[test]
fn constant_and_linear_relief_tessellates_at_level_one() {
    let ctx = context();
    let r = Renderer::new(ctx.clone(), shaders());
    for (name, height) in [
        (
            "constant",
            "materials.m.height={ kind = \"ramp\", size = [64, 64], from = 0.4, to = 0.4 }",
        ),
        (
            "ramp",
            "materials.m.height={ kind = \"ramp\", size = [64, 64], from = 0.0, to = 1.0 }",
        ),
    ] {
        // A triangle patch at level 1 is one triangle (three corners), a
        // quad patch two (four corners).
        for (domain, corners, per_patch) in [("triangles", 3, 1), ("quads", 4, 2)] {
            let d = format!("materials.m.params.tess-displacement.domain=\"{domain}\"");
            let scene = inline("flat", FLAT, &[height, &d], Path::new("."));
            let out = render(&r, &scene, RenderOptions::default());
            let t = &out.plan.tessellation[0];
            let tes = stat(&out, "tessellation_evaluation_shader_invocations");
            let clip = stat(&out, "clipping_invocations");
            println!(
                "{name}, {domain}: {} patches, levels {:?}, {clip} triangles, {tes} TES invocations",
                t.patches, t.edge_levels
            );
            assert!(t.patches >= 64, "{t:?}");
            assert_eq!(t.edge_levels, vec![(1, corners * t.patches)], "{name}");
            assert_eq!(t.triangles, Some(per_patch * t.patches), "{name}");
            assert_eq!(clip, per_patch * t.patches, "{name}, {domain}");
            assert!(
                tes <= corners * t.patches,
                "{name}, {domain}: {tes} TES invocations"
            );
        }
    }
    // The same plane with bricks needs more than level 1 somewhere.
    let scene = inline(
        "flat",
        FLAT,
        &["materials.m.height={ kind = \"bricks\", size = 64, columns = 2, rows = 4 }"],
        Path::new("."),
    );
    let out = render(&r, &scene, RenderOptions::default());
    let t = &out.plan.tessellation[0];
    assert!(t.max_factor >= 8.0, "{t:?}");
    assert!(stat(&out, "clipping_invocations") > 4 * t.patches);
    assert_clean(&ctx);
}

#[test]
fn the_cpu_twin_predicts_the_gpus_triangles() {
    let ctx = context();
    let r = Renderer::new(ctx.clone(), shaders());
    let cases = [
        vec![
            "image.size=[64,64]",
            "technique=\"tess-displacement\"",
            "tess-displacement.mode=\"error\"",
            "tess-displacement.max_error_px=1.0",
            "tess-displacement.patch_texels=16.0",
            "tess-displacement.cull=false",
        ],
        vec![
            "image.size=[64,64]",
            "technique=\"tess-displacement\"",
            "tess-displacement.mode=\"texel\"",
            "tess-displacement.texels_per_segment=4.0",
            "tess-displacement.cull=false",
        ],
    ];
    for sets in &cases {
        for domain in DOMAINS {
            // Open sides: the patches' triangles alone (a skirt is drawn by
            // its own pipeline and counted in the frame's clipping
            // invocations).
            let mut sets = sets.clone();
            sets.push("objects.0.relief_sides=\"open\"");
            let d = format!("tess-displacement.domain=\"{domain}\"");
            sets.push(&d);
            let scene = shipped("bricks-plane", &sets);
            let out = render(&r, &scene, RenderOptions::default());
            let t = &out.plan.tessellation[0];
            let gpu = stat(&out, "clipping_invocations");
            println!(
                "{} {domain}: twin {:?} triangles, GPU {gpu}; levels {:?}",
                sets[3], t.triangles, t.edge_levels
            );
            assert_eq!(t.triangles, Some(gpu), "{} {domain}", sets[3]);
        }
    }
    assert_clean(&ctx);
}

/// The adaptive dense mesh (`mesh-displacement.mode = "error"`): mixed
/// cell levels on the torus and terrain leave no hole inside the surface,
/// and on bricks the p99 screen error over every covered pixel stays within
/// `max_error_px`, with fewer triangles at the looser target.
#[test]
fn the_adaptive_dense_mesh_is_watertight_and_meets_its_bound() {
    let ctx = context();
    let r = Renderer::new(ctx.clone(), shaders());
    let adaptive = [
        "technique=\"mesh-displacement\"",
        "mesh-displacement.mode=\"error\"",
        "mesh-displacement.patch_texels=16.0",
    ];
    let cases: Vec<(&str, LoadedScene)> = vec![
        (
            "torus adaptive 0.5 px",
            inline(
                "torus",
                DISPLACED_TORUS,
                &[adaptive.as_slice(), &["mesh-displacement.max_error_px=0.5"]].concat(),
                Path::new("."),
            ),
        ),
        (
            "terrain adaptive 0.5 px",
            shipped(
                "terrain",
                &[
                    adaptive.as_slice(),
                    &["image.size=[112,112]", "mesh-displacement.max_error_px=0.5"],
                ]
                .concat(),
            ),
        ),
    ];
    for (name, scene) in &cases {
        let out = render(
            &r,
            scene,
            RenderOptions {
                flag_back_faces: true,
                ..Default::default()
            },
        );
        let cells = out.plan.objects[0]
            .cell_levels
            .as_ref()
            .expect("an adaptive mesh");
        let h = cells.histogram();
        let (inside, bad) = holes(&out, scene, 1);
        println!(
            "{name}: cells by level {h:?}, {} triangles, {inside} eroded-mask pixels, {bad} flag/background",
            out.plan.objects[0].triangles
        );
        // Neighbouring cells really differ.
        assert!(h.len() >= 3, "{name}: {h:?}");
        assert!(h[h.len() - 1].0 >= 4 * h[0].0, "{name}: {h:?}");
        assert!(inside > 2000, "{name}: {inside}");
        assert_eq!(bad, 0, "{name}: {bad} holes inside the surface");
    }
    let options = AccuracyOptions {
        truth: TruthOptions {
            exact_normals: true,
            cache_dir: Some(scratch("tess-error-truth")),
            ..Default::default()
        },
        timed_frames: 0,
    };
    let mut last: Option<u64> = None;
    for px in [0.5, 2.0] {
        let scene = shipped(
            "bricks-plane",
            &[
                adaptive.as_slice(),
                &[
                    "image.size=[192,192]",
                    "camera.elevation_deg=30",
                    &format!("mesh-displacement.max_error_px={px}"),
                ],
            ]
            .concat(),
        );
        let a = measure(&r, &scene, &options).unwrap_or_else(|e| panic!("{e}"));
        let p99 = a.report.screen_error_pixels.p99.unwrap();
        let tris = a.render.plan.objects[0].triangles;
        println!("adaptive mesh at {px} px: screen p99 {p99:.3} px, {tris} triangles");
        assert!(a.report.screen_error_pixels.count > 10_000);
        assert!(p99 <= px, "p99 {p99} px > {px}");
        // The GPU clipped the mesh's triangles (and the skirt's 8).
        assert_eq!(stat(&a.render, "clipping_invocations"), tris + 8);
        if let Some(l) = last {
            assert!(
                tris < l,
                "{tris} triangles at {px} px, {l} at the tighter one"
            );
        }
        last = Some(tris);
    }
    assert_clean(&ctx);
}
