//! The lighting and normal-perturbation techniques (vertex-lit, pixel-lit,
//! bump, normal): each claim the survey makes about them, or that the shared
//! relief definition implies, checked as a number on a rendered image:
//! Gouraud against per-pixel lighting, bump and normal equal to pixel-lit at
//! height scale 0 and close to each other from one map, mirrored uv and a
//! tiled plane equal to the plain plane, vertex-lit's albedo map; and the
//! shader stages and derived maps a scene of them compiles and builds, no
//! more. Every render runs under the validation layer at 256x256 or smaller.

mod support;

use asperity::lighting::{self, Light, LightSet};
use asperity::metrics::compare;
use asperity::render::renderer::{RenderOptions, RenderOutput, Renderer};
use asperity::scene::desc::LoadedScene;
use asperity::surface::{BitDepth, GeneratorDesc, HeightMap};
use glam::DVec3;
use std::path::Path;
use support::{assert_clean, context, inline, scratch, shaders, shipped};

fn with_technique(scene: &LoadedScene, technique: &str) -> LoadedScene {
    let mut s = scene.clone();
    for m in s.desc.materials.values_mut() {
        m.technique = technique.to_string();
    }
    s
}

fn render(r: &Renderer, scene: &LoadedScene, analysis: bool) -> RenderOutput {
    r.render(
        scene,
        &RenderOptions {
            analysis,
            timed_frames: 0,
            ..Default::default()
        },
    )
    .unwrap_or_else(|e| panic!("{}: {e}", scene.file.display()))
}

fn max_channel(p: &image::Rgba<u8>) -> u8 {
    p.0[0].max(p.0[1]).max(p.0[2])
}

/// A point light 0.25 above a 2x2 two-triangle plane, shininess 256: the
/// highlight and the irradiance peak both sit inside one triangle.
const GOURAUD_SCENE: &str = r#"
[image]
size = [192, 192]

[camera]
kind = "orbit"
elevation_deg = 60
azimuth_deg = 0
distance = 3.2

[[lights]]
kind = "point"
position = [0.1, 0.25, -0.1]
intensity = 1.0

[materials.m]
technique = "vertex-lit"
albedo = [0.7, 0.7, 0.7]
specular = 0.5
shininess = 256
ambient = 0.05

[[objects]]
surface = { kind = "plane", size = [2.0, 2.0] }
material = "m"
density = [1, 1]
"#;

#[test]
fn gouraud_never_exceeds_its_vertices_while_per_pixel_lighting_is_over_20_percent_brighter() {
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    let scene = inline("gouraud", GOURAUD_SCENE, &[], Path::new("."));

    // The vertex colours, from the f64 BRDF twin at the four corners
    // (shading is rigid-motion invariant, so world space will do).
    let m = &scene.desc.materials["m"];
    let albedo = DVec3::from(m.albedo.map(lighting::decode_srgb));
    let brdf = lighting::Material::new(albedo, m.specular, m.shininess, m.ambient).unwrap();
    let lights =
        LightSet::new(&[Light::point(DVec3::new(0.1, 0.25, -0.1), DVec3::ONE, 1.0)]).unwrap();
    let eye = asperity::scene::camera(&scene.desc).eye;
    let mut vertex_max = 0u8;
    for (x, z) in [(-1.0, -1.0), (1.0, -1.0), (-1.0, 1.0), (1.0, 1.0)] {
        let p = DVec3::new(x, 0.0, z);
        let c = lighting::shade(&brdf, &lights, p, DVec3::Y, eye - p);
        for ch in [c.x, c.y, c.z] {
            vertex_max = vertex_max.max(lighting::quantize_unorm8(lighting::encode_srgb(ch)));
        }
    }

    let interior_max = |technique: &str| {
        let out = render(&renderer, &with_technique(&scene, technique), true);
        let landed = out.landed.as_ref().expect("analysis target");
        let mut max = 0u8;
        let mut covered = 0usize;
        for (p, a) in out.color.pixels().zip(landed) {
            if a[3] != 0.0 {
                covered += 1;
                max = max.max(max_channel(p));
            }
        }
        assert!(covered > 5000, "{technique}: plane covers {covered} pixels");
        max
    };
    let gouraud = interior_max("vertex-lit");
    let per_pixel = interior_max("pixel-lit");
    println!(
        "largest vertex value {vertex_max}, vertex-lit interior max {gouraud}, pixel-lit max {per_pixel} ({:.0} % above the vertices)",
        100.0 * (per_pixel as f64 / vertex_max as f64 - 1.0)
    );
    assert!(
        gouraud <= vertex_max + 1,
        "vertex-lit interior {gouraud} > largest vertex {vertex_max} + 1 LSB"
    );
    assert!(
        per_pixel as f64 >= 1.2 * vertex_max as f64,
        "pixel-lit max {per_pixel} is not 20 % above the vertices' {vertex_max}"
    );
    assert_clean(&ctx);
}

#[test]
fn bump_and_normal_at_height_scale_zero_equal_pixel_lit_within_one_lsb() {
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    for name in ["bricks-plane", "cobble-sphere"] {
        let scene = shipped(name, &["height_scale=0"]);
        let flat = render(&renderer, &with_technique(&scene, "pixel-lit"), false);
        for technique in ["bump", "normal"] {
            let out = render(&renderer, &with_technique(&scene, technique), false);
            let c = compare(&flat.color, &out.color, None).unwrap();
            println!(
                "{name} height_scale=0: {technique} vs pixel-lit max {} LSB, {} pixels over 1 LSB",
                c.metrics.max_abs_lsb, c.metrics.pixels_over_1lsb
            );
            assert!(
                c.metrics.max_abs_lsb <= 1,
                "{name}: {technique} differs from pixel-lit by {} LSB",
                c.metrics.max_abs_lsb
            );
        }
    }
    assert_clean(&ctx);
}

/// Bump mapping (the analytic gradient of the bilinear height patch, constant
/// across each texel cell) against normal mapping with the normal map derived
/// from the same heights (central differences, SNORM16, normals interpolated
/// bilinearly): the same surface, two derivative filters. They part where the
/// slope kinks within a texel or two: brick bevels (4.8 texels wide, 65
/// degrees) and the cobbles' shoulders.
/// Measured on lavapipe (Mesa llvmpipe, x86-64, 256x256): FLIP mean 0.0487 on
/// bricks-plane (p99 0.25, max 137 LSB on bevel edges) and 0.0467 on
/// cobble-sphere (p99 0.44); the threshold is 0.07, about 1.45x the larger.
const BUMP_VS_NORMAL_FLIP_MEAN: f64 = 0.07;
/// The control: the bricks plane with a smooth 4x4 egg-crate sine map instead
/// (64 texels per period, no kinks). Measured FLIP mean 0.0060 (max 5 LSB):
/// the gap above is the filter at kinks, not a frame or scale mismatch.
const BUMP_VS_NORMAL_SMOOTH_FLIP_MEAN: f64 = 0.01;

#[test]
fn bump_and_normal_from_the_same_map_agree_within_flip_mean_0_07() {
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    let sine = r#"materials.bricks.height={kind="sine", size=256}"#;
    for (label, name, overrides, threshold) in [
        (
            "bricks-plane",
            "bricks-plane",
            &[][..],
            BUMP_VS_NORMAL_FLIP_MEAN,
        ),
        (
            "cobble-sphere",
            "cobble-sphere",
            &[][..],
            BUMP_VS_NORMAL_FLIP_MEAN,
        ),
        (
            "bricks-plane with a sine map",
            "bricks-plane",
            &[sine][..],
            BUMP_VS_NORMAL_SMOOTH_FLIP_MEAN,
        ),
    ] {
        let scene = shipped(name, overrides);
        let bump = render(&renderer, &with_technique(&scene, "bump"), false);
        let normal = render(&renderer, &with_technique(&scene, "normal"), false);
        let c = compare(&bump.color, &normal.color, None).unwrap();
        println!(
            "{label}: bump vs normal FLIP mean {:.4} p95 {:.4} p99 {:.4}, max {} LSB",
            c.metrics.flip.mean, c.metrics.flip.p95, c.metrics.flip.p99, c.metrics.max_abs_lsb
        );
        assert!(
            c.metrics.flip.mean <= threshold,
            "{label}: bump vs normal FLIP mean {} > {threshold}",
            c.metrics.flip.mean
        );
    }
    assert_clean(&ctx);
}

const MIRROR_SCENE: &str = r#"
[image]
size = [256, 256]

[camera]
kind = "orbit"
elevation_deg = 45
azimuth_deg = 20
distance = 2.6

[[lights]]
kind = "directional"
direction = [0.5, 0.8, 0.3]
intensity = 2.5

[materials.bricks]
technique = "normal"
albedo = [0.72, 0.36, 0.24]
height_map = "MAP"
height_scale = 0.04

[[objects]]
name = "wall"
surface = { kind = "plane", size = [2.0, 2.0], mirror_u = MIRROR_U, mirror_v = MIRROR_V }
material = "bricks"
"#;

#[test]
fn mirrored_uv_with_mirrored_map_renders_like_the_unmirrored_plane_flip_below_1e_3() {
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    let dir = scratch("techniques-mirror");
    // The bricks of the shipped mirrored-uv scene, and the same map with
    // texel i moved to W - 1 - i: h'(u) = h(1 - u) at every texel centre.
    let desc: GeneratorDesc = toml::from_str(
        r#"kind = "bricks"
size = 256
columns = 4
rows = 8
mortar = 0.12
bevel = 0.15"#,
    )
    .unwrap();
    let map = desc.generate().unwrap();
    let (w, h) = (map.width(), map.height());
    let plain_png = dir.join("bricks.png");
    map.save(&plain_png).unwrap();
    let scene = |png: &Path, mirror: [bool; 2]| {
        let text = MIRROR_SCENE
            .replace("MAP", &png.display().to_string())
            .replace("MIRROR_U", if mirror[0] { "true" } else { "false" })
            .replace("MIRROR_V", if mirror[1] { "true" } else { "false" });
        inline("mirror", &text, &[], &dir)
    };
    let plain = scene(&plain_png, [false, false]);
    // u mirrored (texel i moved to W - 1 - i), v mirrored (row j to
    // H - 1 - j), and both: each with its map mirrored the same way.
    for mirror in [[true, false], [false, true], [true, true]] {
        let mirrored = HeightMap::from_fn(w, h, BitDepth::Sixteen, |i, j| {
            let i = if mirror[0] { w - 1 - i } else { i };
            let j = if mirror[1] { h - 1 - j } else { j };
            map.value(i, j)
        })
        .unwrap();
        let png = dir.join(format!("bricks-mirrored-{}{}.png", mirror[0], mirror[1]));
        mirrored.save(&png).unwrap();
        let other = scene(&png, mirror);
        for technique in ["normal", "bump", "pom"] {
            let a = render(&renderer, &with_technique(&plain, technique), false);
            let b = render(&renderer, &with_technique(&other, technique), false);
            let c = compare(&a.color, &b.color, None).unwrap();
            println!(
                "{technique} mirror {mirror:?}: vs unmirrored FLIP mean {:.2e}, max {} LSB",
                c.metrics.flip.mean, c.metrics.max_abs_lsb
            );
            assert!(
                c.metrics.flip.mean < 1e-3,
                "{technique} {mirror:?}: mirrored plane differs, FLIP mean {}",
                c.metrics.flip.mean
            );
        }
    }
    assert_clean(&ctx);
}

/// A camera that sees only the middle of the plane (|x|, |z| < 1), so a 2x2
/// plane fills the frame.
const TILE_SCENE: &str = r#"
[image]
size = [192, 192]

[camera]
kind = "look-at"
eye = [0.0, 1.6, 0.5]
target = [0.0, 0.0, 0.05]
up = [0.0, 1.0, 0.0]
fov_deg = 30

[[lights]]
kind = "directional"
direction = [0.5, 0.8, 0.3]
intensity = 2.5

[[lights]]
kind = "point"
position = [-0.3, 0.4, 0.2]
intensity = 0.3

[materials.m]
technique = "normal"
albedo = [0.6, 0.6, 0.6]
height = { kind = "cobblestones", size = 128, seed = 5, cells = 6 }
height_scale = 0.05

[[objects]]
surface = { kind = "plane", size = [SIZE, SIZE], tile = [TILE, TILE] }
material = "m"
"#;

/// Plane A: size 2, tile 1. Plane B: size 6, tile 3. One map repeat spans 2
/// world units on both (|P_u| = |P_v| = 2) and, with an odd tile, both put
/// uv = 0.5 (mod 1) at the origin, so every pixel sees the same relief.
#[test]
fn tiled_plane_has_the_same_relief_per_world_unit_flip_below_1e_3() {
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    let scene = |size: f64, tile: f64| {
        let text = TILE_SCENE
            .replace("SIZE", &format!("{size:.1}"))
            .replace("TILE", &format!("{tile:.1}"));
        inline("tiled", &text, &[], Path::new("."))
    };
    let a = scene(2.0, 1.0);
    let b = scene(6.0, 3.0);
    // B again, behind a first, out-of-view object of the same material with
    // |P_u| = |P_v| = 0.25 (size 1, tile 4): the derived normal map is baked
    // for that Jacobian and the shader must rescale it to B's own.
    let mut c = b.clone();
    let mut first = c.desc.objects[0].clone();
    first.surface = asperity::scene::surface::BaseSurface::Plane {
        size: [1.0, 1.0],
        tile: [4.0, 4.0],
        mirror_u: false,
        mirror_v: false,
    };
    first.transform.translation = [0.0, 6.0, 0.0];
    c.desc.objects.insert(0, first);
    for technique in ["bump", "normal"] {
        let ra = render(&renderer, &with_technique(&a, technique), true);
        let rb = render(&renderer, &with_technique(&b, technique), true);
        let rc = render(&renderer, &with_technique(&c, technique), true);
        if technique == "normal" {
            assert_eq!(rc.plan.materials[0].derived_for, [[0.25, 0.25], [2.0, 2.0]]);
        }
        let background = ra
            .landed
            .as_ref()
            .unwrap()
            .iter()
            .filter(|p| p[3] == 0.0)
            .count();
        assert_eq!(background, 0, "plane A must fill the frame");
        for (label, other) in [
            ("size 6 tile 3", &rb),
            ("size 6 tile 3 after a size 1 tile 4 object", &rc),
        ] {
            let c = compare(&ra.color, &other.color, None).unwrap();
            println!(
                "{technique}: {label} vs size 2 tile 1 FLIP mean {:.2e}, max {} LSB",
                c.metrics.flip.mean, c.metrics.max_abs_lsb
            );
            assert!(
                c.metrics.flip.mean < 1e-3,
                "{technique}: {label}: tiling changes the relief, FLIP mean {}",
                c.metrics.flip.mean
            );
        }
    }
    assert_clean(&ctx);
}

const NORMAL_ONLY_SCENE: &str = r#"
[camera]
kind = "orbit"
elevation_deg = 45
distance = 2.6

[[lights]]
kind = "directional"
direction = [0.5, 0.8, 0.3]

[materials.bricks]
technique = "normal"
height = { kind = "bricks", size = 64, columns = 4, rows = 8, mortar = 0.12, bevel = 0.15 }
height_scale = 0.04

[[objects]]
surface = { kind = "plane", size = [2.0, 2.0] }
material = "bricks"
"#;

#[test]
fn normal_only_scene_compiles_two_stage_files_and_derives_only_its_normal_map() {
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    let scene = inline("normal-only", NORMAL_ONLY_SCENE, &[], Path::new("."));
    let out = render(&renderer, &scene, false);
    let plan = &out.plan;
    println!("{}", plan.explain());
    // The 64x64 derived normal map is a power of two a side: mask
    // addressing (glsl/common/height.glsl).
    assert_eq!(
        out.report.compiled,
        [
            "normal/main.vert ASP_POW2_MAPS=1",
            "normal/main.frag ASP_POW2_MAPS=1"
        ]
    );
    assert_eq!(plan.materials.len(), 1);
    let m = &plan.materials[0];
    assert_eq!(m.technique, "normal");
    assert_eq!(
        m.normal,
        Some(asperity::render::plan::NormalSource::Derived)
    );
    assert!(m.height, "the height map is the normal map's source");
    assert!(!m.height_sampled, "normal mapping never samples heights");
    assert!(!m.albedo_map);
    let items: Vec<&str> = out.report.costs.iter().map(|c| c.item.as_str()).collect();
    let count = |prefix: &str| items.iter().filter(|i| i.starts_with(prefix)).count();
    assert_eq!(count("compile "), 2, "{items:?}");
    assert_eq!(count("pipeline "), 1, "{items:?}");
    assert_eq!(count("height map "), 1, "{items:?}");
    assert_eq!(m.derived_for, [[2.0, 2.0]]);
    assert_eq!(
        count("normal map bricks (derived for 2.0000x2.0000)"),
        1,
        "{items:?}"
    );
    assert_eq!(count("upload height map"), 0, "{items:?}");
    assert_eq!(count("albedo map"), 0, "{items:?}");
    // Nothing else: compiles, one pipeline, the two maps and the mesh.
    assert_eq!(items.len(), 2 + 1 + 2 + 1, "{items:?}");
    let stats = renderer.shaders().stats();
    assert_eq!(stats.compiles, 2, "{:?}", stats.compiled);
    assert_clean(&ctx);
}

const MIXED_SCENE: &str = r#"
[camera]
kind = "orbit"
elevation_deg = 30
distance = 5.0

[[lights]]
kind = "directional"
direction = [0.5, 0.8, 0.3]

[materials.rough]
technique = "bump"
height = { kind = "cobblestones", size = 64, seed = 1, cells = 4 }
height_scale = 0.03

[materials.smooth]
technique = "vertex-lit"

[[objects]]
surface = { kind = "plane", size = [2.0, 2.0] }
material = "rough"
transform = { translation = [-1.2, 0.0, 0.0] }

[[objects]]
surface = { kind = "sphere", radius = 0.8 }
material = "smooth"
transform = { translation = [1.2, 0.8, 0.0] }
"#;

#[test]
fn scene_mixing_bump_and_vertex_lit_compiles_exactly_their_four_stage_files() {
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    let scene = inline("mixed", MIXED_SCENE, &[], Path::new("."));
    let out = render(&renderer, &scene, false);
    let plan = &out.plan;
    let mut compiled = out.report.compiled.clone();
    compiled.sort();
    assert_eq!(
        compiled,
        // bump's height map is a power of two a side (mask addressing);
        // vertex-lit addresses no map.
        [
            "bump/main.frag ASP_POW2_MAPS=1",
            "bump/main.vert ASP_POW2_MAPS=1",
            "vertex-lit/main.frag",
            "vertex-lit/main.vert"
        ]
    );
    let rough = plan.materials.iter().find(|m| m.name == "rough").unwrap();
    let smooth = plan.materials.iter().find(|m| m.name == "smooth").unwrap();
    assert!(rough.height && rough.height_sampled && rough.normal.is_none());
    assert!(!smooth.height && smooth.normal.is_none());
    let items: Vec<&str> = out.report.costs.iter().map(|c| c.item.as_str()).collect();
    assert!(
        !items.iter().any(|i| i.starts_with("normal map")),
        "{items:?}"
    );
    assert_eq!(
        items.iter().filter(|i| i.starts_with("height map")).count(),
        1,
        "{items:?}"
    );
    // A second render of the same scene compiles nothing.
    let again = render(&renderer, &scene, false);
    assert!(
        again.report.compiled.is_empty(),
        "{:?}",
        again.report.compiled
    );
    assert_clean(&ctx);
}

/// vertex-lit with an albedo map lights per vertex and textures per pixel
/// (fixed-function modulate with a separate specular), so it shows the
/// photograph pixel-lit shows (it drew a grey gradient before). On
/// brick-photo (a plane, a directional light) with the specular off, the
/// lighting is the same at every point, so the two agree at every pixel:
/// measured 0 LSB at 128x128 (bound 1). With the specular on, at the
/// default two triangles the highlight is per vertex (FLIP mean 0.099); on a
/// mesh of 64x64 quads (about 2 pixels a quad, so every pixel is near a
/// vertex) they agree to max 1 LSB, FLIP mean 0.00009 (bound 0.001).
/// Without a map nothing changed: every other shipped scene's vertex-lit
/// render is byte-identical to before.
#[test]
fn vertex_lit_with_an_albedo_map_shows_pixel_lits_texture_at_the_vertices() {
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    let pair = |overrides: &[&str]| {
        let scene = shipped("brick-photo", overrides);
        let vertex = render(&renderer, &with_technique(&scene, "vertex-lit"), false);
        let pixel = render(&renderer, &with_technique(&scene, "pixel-lit"), false);
        compare(&pixel.color, &vertex.color, None).expect("same size")
    };
    let flat = pair(&["image.size=[128,128]", "materials.photo.specular=0"]);
    let dense = pair(&["image.size=[128,128]", "objects.0.density=[64,64]"]);
    let coarse = pair(&["image.size=[128,128]"]);
    println!(
        "specular off: max {} LSB, FLIP mean {:.5}; specular on, 64x64 quads: max {} LSB, FLIP mean {:.5}; two triangles: FLIP mean {:.5}",
        flat.metrics.max_abs_lsb,
        flat.metrics.flip.mean,
        dense.metrics.max_abs_lsb,
        dense.metrics.flip.mean,
        coarse.metrics.flip.mean
    );
    assert!(
        flat.metrics.max_abs_lsb <= 1,
        "specular off: {} LSB",
        flat.metrics.max_abs_lsb
    );
    assert!(
        dense.metrics.max_abs_lsb <= 1 && dense.metrics.flip.mean <= 0.001,
        "64x64 quads: {} LSB, FLIP mean {}",
        dense.metrics.max_abs_lsb,
        dense.metrics.flip.mean
    );
    assert_clean(&ctx);
}
