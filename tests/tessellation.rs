//! True displacement (tess-displacement, mesh-displacement): watertightness,
//! culling safety, accuracy against the ground truth as the factor grows,
//! 16-bit vs 8-bit maps, the clamp count, and the stored terrain map; then
//! the error-bound mode (tess-displacement's `mode = "error"`, in both patch
//! domains, and mesh-displacement's adaptive dense mesh): watertight with
//! mixed levels on a closed surface and on terrain, the bound holds against
//! the truth (p99 screen-space landing error within `max_error_px`), flat
//! and linear relief tessellates at level 1, and the CPU twin's triangle
//! count is the GPU's; the bound the screen mode's levels imply on a
//! minified terrain holds against the truth. Every render runs under the validation layer at
//! 192x192 or smaller (128x128 or smaller outside the error mode).

mod support;

use asperity::accuracy::{AccuracyOptions, measure};
use asperity::metrics::geometry::{decode_analysis, geometry_metrics};
use asperity::reference::truth::{TruthGeometry, TruthOptions, ground_truth, truth_objects};
use asperity::render::renderer::{RenderOptions, RenderOutput, Renderer};
use asperity::scene::desc::LoadedScene;
use asperity::surface::{BitDepth, GeneratorDesc, HeightMap};
use std::path::Path;
use support::{DISPLACED_TORUS, assert_clean, context, holes, inline, scratch, shaders, shipped};

fn render(r: &Renderer, scene: &LoadedScene, options: RenderOptions) -> RenderOutput {
    r.render(scene, &options)
        .unwrap_or_else(|e| panic!("{}: {e}", scene.file.display()))
}

/// A tessellated scene drawn with back faces flagged, and its 1-pixel-eroded
/// mask counted: more than 2000 pixels inside, none of them a flagged back
/// face or background (a crack). Returns the render and both counts.
fn watertight_render(r: &Renderer, name: &str, scene: &LoadedScene) -> (RenderOutput, u64, u64) {
    let out = render(
        r,
        scene,
        RenderOptions {
            flag_back_faces: true,
            ..Default::default()
        },
    );
    let (inside, bad) = holes(&out, scene, 1);
    assert!(
        inside > 2000,
        "{name}: only {inside} pixels inside the mask"
    );
    assert_eq!(bad, 0, "{name}: {bad} holes inside the surface");
    (out, inside, bad)
}

fn stat(out: &RenderOutput, name: &str) -> u64 {
    out.statistics
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, v)| *v)
        .unwrap_or_else(|| panic!("no statistic {name}"))
}

fn no_cache() -> TruthOptions {
    TruthOptions {
        cache_dir: None,
        ..Default::default()
    }
}

#[test]
fn closed_and_terrain_surfaces_are_watertight_with_mixed_edge_factors() {
    let ctx = context();
    let r = Renderer::new(ctx.clone(), shaders());
    let terrain = |o: &[&str]| {
        let mut all = vec!["image.size=[112,112]", "background=[0,0,0]"];
        all.retain(|s| !s.starts_with("background"));
        all.extend_from_slice(o);
        shipped("terrain", &all)
    };
    let cases: Vec<(&str, LoadedScene)> = vec![
        (
            "torus screen",
            inline(
                "torus",
                DISPLACED_TORUS,
                &[
                    "tess-displacement.mode=\"screen\"",
                    "tess-displacement.edge_px=3.0",
                    "tess-displacement.cull=false",
                ],
                Path::new("."),
            ),
        ),
        (
            "torus distance",
            inline(
                "torus",
                DISPLACED_TORUS,
                &[
                    "tess-displacement.mode=\"distance\"",
                    "tess-displacement.level=12.0",
                    "tess-displacement.near=2.6",
                    "tess-displacement.far=4.2",
                    "tess-displacement.cull=false",
                    "tess-displacement.spacing=\"fractional_odd\"",
                ],
                Path::new("."),
            ),
        ),
        (
            "terrain screen",
            terrain(&[
                "tess-displacement.mode=\"screen\"",
                "tess-displacement.edge_px=3.0",
                "tess-displacement.cull=false",
            ]),
        ),
        (
            "terrain distance",
            terrain(&[
                "tess-displacement.mode=\"distance\"",
                "tess-displacement.level=24.0",
                "tess-displacement.near=3.0",
                "tess-displacement.far=9.0",
                "tess-displacement.cull=false",
                "tess-displacement.spacing=\"fractional_even\"",
            ]),
        ),
    ];
    // Factors stay high enough that the coarsest patch still follows the
    // truth's silhouette within the 1-pixel erosion (at level ~2 on a
    // 45-texel terrain patch the ridge sinks below the truth's and shows
    // sky: not a crack, but this count cannot tell the two apart). A crack
    // (an edge factor differing between the two patches sharing the edge,
    // +3 on every other patch's first edge) shows 7 pixels on the torus.
    for (name, scene) in &cases {
        let (out, inside, bad) = watertight_render(&r, name, scene);
        let t = &out.plan.tessellation[0];
        println!(
            "{name}: factors {:.2}..{:.2} over {} patches, {inside} eroded-mask pixels, {bad} flag/background",
            t.min_factor, t.max_factor, t.patches
        );
        // Neighbouring patches really differ: the factors span more than 2x.
        assert!(t.max_factor > 2.0 * t.min_factor, "{name}: {t:?}");
    }
    assert_clean(&ctx);
}

/// A sphere with soft fBm relief, close enough that its rim is cut off.
const SPHERE: &str = r#"
[image]
size = [96, 96]

[camera]
kind = "orbit"
elevation_deg = 10
azimuth_deg = 30
distance = 2.1
fov_deg = 45

[[lights]]
kind = "directional"
direction = [0.3, 0.8, 0.5]
intensity = 2.5

[materials.m]
technique = "tess-displacement"
height = { kind = "fbm", size = 64, seed = 5, frequency = 4, octaves = 3 }
height_scale = 0.02
z0 = 0.5

[materials.m.params.tess-displacement]
mode = "fixed"
level = 4.0

[[objects]]
surface = { kind = "sphere", radius = 1.0 }
material = "m"
"#;

/// `scene` drawn in the analysis variant with tess-displacement's `cull`
/// set on every material.
fn analysed(r: &Renderer, scene: &LoadedScene, cull: bool) -> RenderOutput {
    let mut s = scene.clone();
    for m in s.desc.materials.values_mut() {
        m.params
            .entry("tess-displacement".into())
            .or_default()
            .insert("cull".into(), toml::Value::Boolean(cull));
    }
    render(
        r,
        &s,
        RenderOptions {
            analysis: true,
            ..Default::default()
        },
    )
}

/// Pixels whose colour differs between two analysis renders, and pixels
/// whose landed uv does.
fn differing(a: &RenderOutput, b: &RenderOutput) -> (usize, usize) {
    let colour = a
        .color
        .pixels()
        .zip(b.color.pixels())
        .filter(|(x, y)| x != y)
        .count();
    let landed = a
        .landed
        .as_ref()
        .unwrap()
        .iter()
        .zip(b.landed.as_ref().unwrap())
        .filter(|(x, y)| x != y)
        .count();
    (colour, landed)
}

#[test]
fn culling_never_changes_a_pixel_and_drops_hidden_patches() {
    let ctx = context();
    let r = Renderer::new(ctx.clone(), shaders());
    // A gently displaced sphere from close by (its far half faces away,
    // its rim leaves the frame) and the bricks plane seen from near one
    // corner (most of it off-screen).
    let cases = [
        inline("sphere-near", SPHERE, &[], Path::new(".")),
        shipped(
            "bricks-plane",
            &[
                "image.size=[96,96]",
                "technique=\"tess-displacement\"",
                "camera.distance=1.1",
                "camera.target=[0.6,0.0,0.4]",
                "tess-displacement.mode=\"fixed\"",
                "tess-displacement.level=4.0",
            ],
        ),
        // The same view in the error mode: its levels vary per edge, and
        // culling (the same bounds) must stay as safe.
        shipped(
            "bricks-plane",
            &[
                "image.size=[96,96]",
                "technique=\"tess-displacement\"",
                "camera.distance=1.1",
                "camera.target=[0.6,0.0,0.4]",
                "tess-displacement.mode=\"error\"",
                "tess-displacement.max_error_px=1.0",
                "tess-displacement.patch_texels=16.0",
            ],
        ),
    ];
    for scene in &cases {
        let (on, off) = (analysed(&r, scene, true), analysed(&r, scene, false));
        let (differ, landed_differ) = differing(&on, &off);
        let tes = |o: &RenderOutput| stat(o, "tessellation_evaluation_shader_invocations");
        println!(
            "{}: TES invocations {} culled vs {} not, {differ} colour / {landed_differ} analysis pixels differ",
            scene.file.display(),
            tes(&on),
            tes(&off)
        );
        assert_eq!(differ, 0, "culling changed {differ} pixels");
        assert_eq!(
            landed_differ, 0,
            "culling changed {landed_differ} landed uvs"
        );
        // Measured (TES invocations culled of not): sphere 3458 of 4864
        // (0.71), plane 3705 of 5472 (0.68), plane in error mode 25620 of
        // 45611 (0.56).
        assert!(
            (tes(&on) as f64) < 0.8 * tes(&off) as f64,
            "culling dropped too little: {} vs {}",
            tes(&on),
            tes(&off)
        );
    }
    assert_clean(&ctx);
}

/// The error mode on 2-texel patches (issue 39's terrain configuration):
/// `domain`, `max_error_px` and `max_error_world`.
fn two_texel(domain: &str, px: f64, world: f64) -> [String; 6] {
    [
        "technique=\"tess-displacement\"".into(),
        "tess-displacement.mode=\"error\"".into(),
        "tess-displacement.patch_texels=2.0".into(),
        format!("tess-displacement.domain=\"{domain}\""),
        format!("tess-displacement.max_error_px={px}"),
        format!("tess-displacement.max_error_world={world}"),
    ]
}

/// A shipped scene at 128 x 128 with `tess` and then `extra` overrides.
fn small(name: &str, tess: &[String], extra: &[&str]) -> LoadedScene {
    let mut all: Vec<&str> = vec!["image.size=[128,128]"];
    all.extend(tess.iter().map(String::as_str));
    all.extend_from_slice(extra);
    shipped(name, &all)
}

/// Culling from the patch's own texels (main.tesc's asp_own_culled: the
/// prism of its own height range against the frustum, and on quads at
/// levels of at most 2 every triangle they can emit behind the eye) on
/// the plane cases the shipped scenes draw with tess-displacement: the
/// terrain at 10 and 28 degrees in both domains, tiled with mirror-repeat
/// addressing, a mirrored v and a scaled object, double-sided; the tiled
/// bricks plane, the mirrored-u plane and the clamped photo. Culling
/// changes no pixel and no landed uv, and drops clipping primitives; on
/// the terrain at 10 degrees past what the object's bound alone culls.
#[test]
fn culling_from_the_patchs_own_texels_changes_no_pixel() {
    let ctx = context();
    let r = Renderer::new(ctx.clone(), shaders());
    let quads10 = two_texel("quads", 0.5, 0.0033);
    let quads28 = two_texel("quads", 64.0, 0.002);
    // 8-texel patches (a cheaper bound table): the frustum test and, where
    // all levels stay at most 2, the back faces.
    let mut triangles = two_texel("triangles", 1.0, 0.0);
    triangles[2] = "tess-displacement.patch_texels=8.0".into();
    let mut quads8 = two_texel("quads", 1.0, 0.0);
    quads8[2] = "tess-displacement.patch_texels=8.0".into();
    let low = "camera.elevation_deg=10";
    let cases = [
        ("terrain, 10 deg, quads", small("terrain", &quads10, &[low])),
        ("terrain, 28 deg, quads", small("terrain", &quads28, &[])),
        (
            "terrain, 10 deg, double-sided",
            small(
                "terrain",
                &quads10,
                &[low, "materials.ground.double_sided=true"],
            ),
        ),
        (
            "terrain, 10 deg, mirrored v, scaled",
            small(
                "terrain",
                &quads10,
                &[
                    low,
                    "objects.0.surface.mirror_v=true",
                    "objects.0.transform.scale=1.25",
                ],
            ),
        ),
        (
            "terrain, 28 deg, triangles",
            small("terrain", &triangles, &[]),
        ),
        (
            "terrain, 10 deg, tiled, mirror-repeat",
            small(
                "terrain",
                &quads8,
                &[
                    low,
                    "materials.ground.address=\"mirror-repeat\"",
                    "objects.0.surface.tile=[1.5,1.5]",
                ],
            ),
        ),
        (
            "bricks-plane, mirrored u, clamp",
            small(
                "bricks-plane",
                &quads8,
                &[
                    "camera.elevation_deg=15",
                    "materials.bricks.address=\"clamp\"",
                    "objects.0.surface.mirror_u=true",
                    "objects.0.surface.tile=[1.0,1.0]",
                ],
            ),
        ),
    ];
    let mut ratios = Vec::new();
    for (name, scene) in &cases {
        let (on, off) = (analysed(&r, scene, true), analysed(&r, scene, false));
        let (differ, landed_differ) = differing(&on, &off);
        let prims = |o: &RenderOutput| stat(o, "clipping_primitives");
        let tes = |o: &RenderOutput| stat(o, "tessellation_evaluation_shader_invocations");
        ratios.push((prims(&on) as f64 / prims(&off) as f64, tes(&on), tes(&off)));
        println!(
            "{name}: clipping primitives {} culled vs {} not ({:.3}), TES {} vs {}, {differ} colour / {landed_differ} landed pixels differ",
            prims(&on),
            prims(&off),
            prims(&on) as f64 / prims(&off) as f64,
            tes(&on),
            tes(&off)
        );
        assert_eq!(differ, 0, "{name}: culling changed {differ} pixels");
        assert_eq!(
            landed_differ, 0,
            "{name}: culling changed {landed_differ} landed uvs"
        );
    }
    for ((name, _), (_, on, off)) in cases.iter().zip(&ratios) {
        assert!(
            on < off,
            "{name}: culling dropped nothing ({on} TES invocations of {off})"
        );
    }
    // The back faces of the patches' own triangles: clipping primitives
    // culled over not, measured 1.001 at 10 degrees and 1.000 at 28 with
    // the object's bound alone (the shaders before asp_own_culled), 0.836
    // and 0.959 with it. (Patches outside the frustum add no clipping
    // primitives either way: the frustum test shows in the TES count.)
    assert!(
        ratios[0].0 < 0.9,
        "terrain at 10 degrees: {:.3} of the primitives left",
        ratios[0].0
    );
    assert!(
        ratios[1].0 < 0.98,
        "terrain at 28 degrees: {:.3} of the primitives left",
        ratios[1].0
    );
    assert_clean(&ctx);
}

/// A brick plane with a 64x64 map seen at 30 degrees: every factor is cheap.
const PLANE: &str = r#"
[image]
size = [112, 112]

[camera]
kind = "orbit"
elevation_deg = 30
azimuth_deg = 20
distance = 2.4
fov_deg = 40

[[lights]]
kind = "directional"
direction = [0.5, 0.8, 0.3]
intensity = 2.5

[materials.m]
technique = "tess-displacement"
albedo = [0.72, 0.36, 0.24]
height = { kind = "bricks", size = 64, columns = 2, rows = 4, mortar = 0.14, bevel = 0.2 }
height_scale = 0.05
z0 = 1.0
specular = 0.2
shininess = 24

[materials.m.params.tess-displacement]
patch_texels = 16.0

[materials.m.params.mesh-displacement]
patch_texels = 16.0

[[objects]]
surface = { kind = "plane", size = [2.0, 2.0], tile = [1.0, 1.0] }
material = "m"
"#;

#[test]
fn accuracy_grows_with_the_factor_and_one_segment_per_texel_lands_within_a_texel() {
    let ctx = context();
    let r = Renderer::new(ctx.clone(), shaders());
    let cache = scratch("tess-accuracy-truth");
    let options = AccuracyOptions {
        truth: TruthOptions {
            exact_normals: true,
            cache_dir: Some(cache),
            ..Default::default()
        },
        timed_frames: 0,
    };
    let run = |technique: &str, sets: &[&str]| {
        let mut all = vec![format!("technique=\"{technique}\"")];
        all.extend(sets.iter().map(|s| s.to_string()));
        let refs: Vec<&str> = all.iter().map(String::as_str).collect();
        let scene = inline("plane", PLANE, &refs, Path::new("."));
        let a = measure(&r, &scene, &options).unwrap_or_else(|e| panic!("{e}"));
        let tris = stat(&a.render, "clipping_primitives");
        (a.report, tris)
    };
    let mut last: Option<(f64, f64)> = None;
    for level in [1, 2, 4, 8, 16] {
        let (rep, tris) = run(
            "tess-displacement",
            &[
                "tess-displacement.mode=\"fixed\"",
                &format!("tess-displacement.level={level}.0"),
            ],
        );
        let (uv, flip) = (rep.uv_error_texels.p99.unwrap(), rep.flip.mean);
        println!(
            "fixed {level:>2}: {tris:>6} triangles, uv p99 {uv:.3} texels, FLIP mean {flip:.4}"
        );
        if let Some((luv, lflip)) = last {
            assert!(uv <= luv, "uv p99 rose from {luv} to {uv} at level {level}");
            assert!(
                flip <= lflip,
                "FLIP mean rose from {lflip} to {flip} at level {level}"
            );
        }
        last = Some((uv, flip));
    }
    let (texel, tris) = run(
        "tess-displacement",
        &[
            "tess-displacement.mode=\"texel\"",
            "tess-displacement.texels_per_segment=1.0",
        ],
    );
    println!(
        "texel 1/texel: {tris} triangles, uv p99 {:.3} texels, FLIP mean {:.4}",
        texel.uv_error_texels.p99.unwrap(),
        texel.flip.mean
    );
    assert!(
        texel.uv_error_texels.p99.unwrap() < 1.0,
        "{:?}",
        texel.uv_error_texels
    );
    // Matched density: patch sides span 64 / 6 = 10.7 texels, so 11 quads
    // per patch side is one segment per texel along u and v.
    let (mesh, tris) = run("mesh-displacement", &["mesh-displacement.level=11"]);
    println!(
        "mesh level 11: {tris} triangles, uv p99 {:.3} texels, FLIP mean {:.4}",
        mesh.uv_error_texels.p99.unwrap(),
        mesh.flip.mean
    );
    assert!(
        mesh.uv_error_texels.p99.unwrap() < 1.0,
        "{:?}",
        mesh.uv_error_texels
    );
    assert_clean(&ctx);
}

/// A smooth ramp: 0 to 0.25 over 512 texels, so each 8-bit level spans
/// about 8 texels (a stair step of 1/255 s) while 16 bits stay smooth.
const RAMP: &str = r#"
[image]
size = [112, 112]

[camera]
kind = "orbit"
elevation_deg = 35
azimuth_deg = 0
distance = 2.0
fov_deg = 40

[[lights]]
kind = "directional"
direction = [0.2, 0.9, 0.3]
intensity = 2.5

[materials.m]
technique = "tess-displacement"
height_map = "ramp.png"
height_scale = 1.0
z0 = 0.0
address = "clamp"

[materials.m.params.tess-displacement]
mode = "texel"
texels_per_segment = 1.0

[[objects]]
surface = { kind = "plane", size = [1.0, 1.0], tile = [1.0, 1.0] }
material = "m"
"#;

#[test]
fn sixteen_bit_maps_remove_the_eight_bit_stair_steps() {
    let ctx = context();
    let r = Renderer::new(ctx.clone(), shaders());
    let dir = scratch("tess-bits");
    let ramp: GeneratorDesc =
        toml::from_str("kind = \"ramp\"\nsize = [512, 16]\nfrom = 0.0\nto = 0.25").unwrap();
    let map16 = ramp.generate().unwrap();
    assert_eq!(map16.bits(), BitDepth::Sixteen);
    let map8 = HeightMap::from_fn(map16.width(), map16.height(), BitDepth::Eight, |i, j| {
        map16.value(i, j)
    })
    .unwrap();
    let d16 = dir.join("16");
    let d8 = dir.join("8");
    for (d, m) in [(&d16, &map16), (&d8, &map8)] {
        std::fs::create_dir_all(d).unwrap();
        m.save(d.join("ramp.png")).unwrap();
    }
    let scene16 = inline("ramp", RAMP, &[], &d16);
    let scene8 = inline("ramp", RAMP, &[], &d8);
    // The truth is always the 16-bit ramp.
    let truth = ground_truth(&scene16, &no_cache()).unwrap();
    let (objects, _) = truth_objects(&scene16).unwrap();
    let samples = truth.samples();
    let error = |scene: &LoadedScene| {
        let out = render(
            &r,
            scene,
            RenderOptions {
                analysis: true,
                ..Default::default()
            },
        );
        let t = decode_analysis(out.landed.as_ref().unwrap(), out.base_uv.as_ref().unwrap());
        geometry_metrics(&out.camera, &samples, &t, &TruthGeometry(&objects), None)
    };
    let (e16, e8) = (error(&scene16), error(&scene8));
    println!(
        "uv error p99 (texels): 16-bit {:.4}, 8-bit {:.4}; distance error p99: 16-bit {:.2e}, 8-bit {:.2e}",
        e16.uv_error_texels.p99.unwrap(),
        e8.uv_error_texels.p99.unwrap(),
        e16.distance_error.p99.unwrap(),
        e8.distance_error.p99.unwrap()
    );
    println!("{} pixels compared", e16.uv_error_texels.count);
    assert!(e16.uv_error_texels.count > 3000);
    // Measured: uv p99 0.350 texels (8-bit) vs 0.0001 (16-bit), about 3500x;
    // distance p99 3.4e-3 vs 3.8e-7 world units. Asserted: more than 100x.
    assert!(
        e8.uv_error_texels.p99.unwrap() > 100.0 * e16.uv_error_texels.p99.unwrap(),
        "8-bit {:?} vs 16-bit {:?}",
        e8.uv_error_texels,
        e16.uv_error_texels
    );
    assert_clean(&ctx);
}

#[test]
fn explain_counts_the_patches_clamped_at_the_device_maximum() {
    let ctx = context();
    let r = Renderer::new(ctx.clone(), shaders());
    let max = ctx.info().max_tessellation_generation_level;
    let plan = |sets: &[&str]| {
        let mut all = vec!["image.size=[48,48]"];
        all.extend_from_slice(sets);
        let scene = inline("plane", PLANE, &all, Path::new("."));
        render(&r, &scene, RenderOptions::default()).plan
    };
    // One segment per texel never clamps: patches span at most patch_texels.
    let texel = plan(&["tess-displacement.mode=\"texel\""]);
    let t = &texel.tessellation[0];
    assert_eq!(t.clamped, 0, "{t:?}");
    assert!(t.max_factor <= 16.0 + 1e-9, "{t:?}");
    // Eight segments per texel asks for 90..128 on every edge; the plane is
    // moved behind the camera so the TCS culls every patch and the frame
    // stays cheap (the prediction is made before culling).
    let fine = plan(&[
        "tess-displacement.mode=\"texel\"",
        "tess-displacement.texels_per_segment=0.125",
        "objects.0.transform.translation=[0.0, 0.0, 50.0]",
    ]);
    let f = &fine.tessellation[0];
    println!("{f:?}");
    assert_eq!(f.clamped, f.patches, "{f:?}");
    assert_eq!(f.max_factor, max as f64);
    assert!(
        fine.explain()
            .contains("patches clamped at the device maximum")
    );
    assert_clean(&ctx);
}

#[test]
fn the_stored_terrain_map_is_the_generators_sixteen_bit_output() {
    // Kept in step with examples/terrain_map.rs.
    let desc: GeneratorDesc = toml::from_str(
        "kind = \"fbm\"\nsize = 128\nseed = 11\nfrequency = 3\noctaves = 5\ngain = 0.45",
    )
    .unwrap();
    let generated = desc.generate().unwrap();
    let stored =
        HeightMap::load(Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/maps/terrain-16.png"))
            .unwrap();
    assert_eq!(stored.bits(), BitDepth::Sixteen);
    assert_eq!(stored.width(), 128);
    assert_eq!(stored.texels(), generated.texels());
}

// The error-bound mode (`mode = "error"`): each edge's level from the
// bound table and `max_error_px`.

/// Both patch shapes: triangles, and quads on the texel-centre grid.
const DOMAINS: [&str; 2] = ["triangles", "quads"];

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
        let (out, inside, bad) = watertight_render(&r, name, scene);
        let t = &out.plan.tessellation[0];
        println!(
            "{name}: levels {:?} over {} patches, {inside} eroded-mask pixels, {bad} flag/background",
            t.edge_levels, t.patches
        );
        // Neighbouring patches really differ: at least three levels, the
        // largest over four times the smallest.
        assert!(t.edge_levels.len() >= 3, "{name}: {t:?}");
        assert!(t.max_factor >= 4.0 * t.min_factor, "{name}: {t:?}");
    }
    assert_clean(&ctx);
}

/// A quad patch at level 1 is two triangles along the diagonal the device
/// picks; error mode draws such a patch along its better diagonal (turning
/// the domain where the device would draw the other). On the terrain's
/// 2-texel quads at 10 degrees: the probe reads the device's diagonal
/// (lavapipe's is the domain's (1, 0)-(0, 1)), patches stay at level 1
/// only by it, the twin still counts the GPU's triangles, the surface stays
/// watertight and the p99 screen error within `max_error_px`. Told the
/// other diagonal, the GPU draws the same triangles along the worse
/// diagonals, and the error grows.
#[test]
fn level_one_quads_are_drawn_along_their_better_diagonal() {
    use asperity::render::quad_diagonal::{self, QuadDiagonal};
    let ctx = context();
    let r = Renderer::new(ctx.clone(), shaders());
    let pixels = quad_diagonal::probe_pixels(&ctx, &shaders()).unwrap();
    let d = r.quad_diagonal().unwrap();
    println!("probe pixels {pixels:?}: {d:?}");
    assert_eq!(quad_diagonal::classify(pixels), Some(d));
    if ctx.info().is_lavapipe {
        assert_eq!(d, QuadDiagonal::Anti);
    }
    let sets = [
        "image.size=[160,160]",
        "camera.elevation_deg=10",
        "tess-displacement.mode=\"error\"",
        "tess-displacement.max_error_px=0.5",
        "tess-displacement.patch_texels=2.0",
        "tess-displacement.domain=\"quads\"",
        "tess-displacement.cull=false",
    ];
    // Steep, with the terrain's border out of frame: no facet of the
    // relief turns from the eye there, so a flagged pixel is a crack.
    let steep = shipped(
        "terrain",
        &[
            sets.as_slice(),
            &["camera.elevation_deg=60", "camera.distance=2.0"],
        ]
        .concat(),
    );
    let (out, _, _) = watertight_render(&r, "terrain, 2-texel quads, 60 deg", &steep);
    let turned = out.plan.tessellation[0].better_diagonal;
    assert!(
        turned >= 100,
        "60 deg: {turned} patches by their better diagonal"
    );
    // Open sides: the patches' triangles alone.
    let open = shipped(
        "terrain",
        &[sets.as_slice(), &["objects.0.relief_sides=\"open\""]].concat(),
    );
    let out = render(&r, &open, RenderOptions::default());
    let t = &out.plan.tessellation[0];
    let gpu = stat(&out, "clipping_invocations");
    println!(
        "{} patches, {} at level 1 by their better diagonal; twin {:?} triangles, GPU {gpu}",
        t.patches, t.better_diagonal, t.triangles
    );
    assert_eq!(out.plan.device.quad_diagonal, Some(d));
    assert!(t.better_diagonal >= 100, "{t:?}");
    let said = format!(
        "{} quad patches kept at level 1 by their better diagonal",
        t.better_diagonal
    );
    assert!(out.plan.explain().contains(&said), "--explain says: {said}");
    assert_eq!(t.triangles, Some(gpu));
    let options = AccuracyOptions {
        truth: TruthOptions {
            exact_normals: true,
            cache_dir: Some(scratch("tess-diagonal-truth")),
            ..Default::default()
        },
        timed_frames: 0,
    };
    // With its walls (open sides show the relief's underside at 10 deg).
    let scene = shipped("terrain", &sets);
    let right = measure(&r, &scene, &options).unwrap_or_else(|e| panic!("{e}"));
    let other = Renderer::new(ctx.clone(), shaders()).with_quad_diagonal(d.other());
    let wrong = measure(&other, &scene, &options).unwrap_or_else(|e| panic!("{e}"));
    let p99 = |a: &asperity::accuracy::Accuracy| a.report.uv_error_pixels.p99.unwrap();
    let tris = |a: &asperity::accuracy::Accuracy| stat(&a.render, "clipping_invocations");
    println!(
        "uv p99: {:.4} px along the better diagonals, {:.4} px along the worse; {} and {} triangles",
        p99(&right),
        p99(&wrong),
        tris(&right),
        tris(&wrong)
    );
    assert!(right.report.uv_error_pixels.count > 5_000);
    assert!(p99(&right) <= 0.5, "p99 {} px", p99(&right));
    assert_eq!(tris(&right), tris(&wrong));
    assert!(
        p99(&wrong) > 1.1 * p99(&right),
        "the worse diagonals: p99 {} px against {}",
        p99(&wrong),
        p99(&right)
    );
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
    // The terrain on 4-texel quads and 16-texel triangles, the screen
    // target alone and with a world target (`max_error_world`) that binds
    // at this size: the twin follows the world target and the quad
    // domain's inner pair (the fewest triangles the tessellator emits),
    // and the world target adds triangles.
    for (domain, pt, tight) in [("quads", "4.0", "0.004"), ("triangles", "16.0", "0.01")] {
        let mut counts = Vec::new();
        for world in ["0.0", tight] {
            let sets = [
                "image.size=[64,64]".to_string(),
                "tess-displacement.mode=\"error\"".to_string(),
                "tess-displacement.max_error_px=0.5".to_string(),
                format!("tess-displacement.patch_texels={pt}"),
                format!("tess-displacement.max_error_world={world}"),
                format!("tess-displacement.domain=\"{domain}\""),
                "tess-displacement.cull=false".to_string(),
                "objects.0.relief_sides=\"open\"".to_string(),
            ];
            let sets: Vec<&str> = sets.iter().map(String::as_str).collect();
            let out = render(&r, &shipped("terrain", &sets), RenderOptions::default());
            let t = &out.plan.tessellation[0];
            let gpu = stat(&out, "clipping_invocations");
            println!(
                "terrain {domain}, patch_texels {pt}, max_error_world {world}: twin {:?} triangles, GPU {gpu}; levels {:?}",
                t.triangles, t.edge_levels
            );
            assert_eq!(t.triangles, Some(gpu), "terrain {domain} {pt} {world}");
            counts.push(gpu);
        }
        assert!(
            counts[1] > counts[0] * 3 / 2,
            "terrain {domain} {pt}: the world target adds triangles: {counts:?}"
        );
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

/// The shipped terrain scene drawn with `technique`, its map replaced by a
/// 512² fBm (1.9 texels a pixel at 192x192), height scale 0.3, no
/// tessellation tunables: the stand-in for the tall elevation model on
/// which auto's guard used to force a costly pick.
fn fbm_terrain(technique: &str, dir: &Path) -> LoadedScene {
    let shipped = std::fs::read_to_string(support::scene_path("terrain")).expect("terrain.toml");
    let mut text = shipped.clone();
    for (from, to) in [
        (
            r#"height_map = "../maps/terrain-16.png""#,
            r#"height = { kind = "fbm", size = 512, seed = 5, frequency = 4, octaves = 7, gain = 0.5 }"#,
        ),
        ("height_scale = 0.6", "height_scale = 0.3"),
        (
            "[materials.ground.params.tess-displacement]\nmode = \"screen\"\nedge_px = 6.0\n",
            "",
        ),
        (
            r#"technique = "tess-displacement""#,
            &format!(r#"technique = "{technique}""#),
        ),
    ] {
        assert!(text.contains(from), "terrain.toml has no {from:?}");
        text = text.replace(from, to);
    }
    inline("fbm-terrain", &text, &["image.size=[192,192]"], dir)
}

/// The default screen mode on the minified fBm terrain: the error mode's
/// own bound at the levels the screen mode emits
/// (`render::auto::implied_bound`) is within 1 px on every patch in view,
/// and the measured p99 screen error keeps within it; level 1 everywhere
/// implies a far larger bound, and the error mode has none of its own to
/// imply. auto there, outside the shipped profile's measured views, counts
/// the screen mode as bounded and lists its figure, then keeps of the two
/// bounded tessellations the error mode, whose levels emit fewer triangles
/// on the view (`render::auto::emitted_triangles`).
#[test]
fn screen_mode_levels_imply_a_bound_the_measured_error_keeps() {
    use asperity::render::auto::{Setting, emitted_triangles, implied_bound, resolve};
    let dir = scratch("tess-implied");
    let scene = fbm_terrain("tess-displacement", &dir);
    let setting = |params: &[(&str, serde_json::Value)]| Setting {
        technique: "tess-displacement".into(),
        params: params
            .iter()
            .map(|(k, v)| (k.to_string(), v.clone()))
            .collect(),
        preset: None,
        points: vec![],
    };
    let screen = implied_bound(&scene, 0, &setting(&[]), 1.0).expect("screen mode has one");
    let level1 = implied_bound(
        &scene,
        0,
        &setting(&[("mode", "fixed".into()), ("level", 1.0.into())]),
        1.0,
    )
    .expect("fixed mode has one");
    println!("implied: screen {screen:?}, level 1 {level1:?}");
    assert!(screen.patches > 100, "{screen:?}");
    assert!(screen.max_px <= 1.0 && screen.over == 0, "{screen:?}");
    assert!(level1.max_px > 4.0 * screen.max_px, "{level1:?}");
    assert_eq!(
        implied_bound(&scene, 0, &setting(&[("mode", "error".into())]), 1.0),
        None
    );
    let ctx = context();
    let r = Renderer::new(ctx.clone(), shaders());
    let options = AccuracyOptions {
        timed_frames: 0,
        ..support::truth_options(&dir)
    };
    let a = measure(&r, &scene, &options).unwrap_or_else(|e| panic!("{e}"));
    let p99 = a.report.screen_error_pixels.p99.unwrap();
    println!(
        "screen mode: measured p99 {p99:.3} px over {} pixels",
        a.report.screen_error_pixels.count
    );
    assert!(a.report.screen_error_pixels.count > 10_000);
    assert!(
        p99 <= screen.max_px,
        "p99 {p99} px over the bound {screen:?}"
    );
    assert_clean(&ctx);
    let auto =
        resolve(&fbm_terrain("auto", &dir), &Default::default()).unwrap_or_else(|e| panic!("{e}"));
    let d = &auto.decisions[0];
    let guard = d.guard.as_deref().expect("outside the measured views");
    println!("{guard}");
    assert!(
        d.implied
            .iter()
            .any(|(l, b)| l == "tess-displacement" && *b == screen),
        "{:?}",
        d.implied
    );
    // Of the two bounded tessellations, the one whose levels emit fewer
    // triangles on the view stays: here the error mode's mostly level-1
    // patches, not the screen mode's 4-pixel segments.
    let error = setting(&[
        ("mode", "error".into()),
        ("max_error_px", 1.0.into()),
        ("patch_texels", 16.0.into()),
    ]);
    let screen_tris = emitted_triangles(&scene, 0, &setting(&[])).expect("equal spacing");
    let error_tris = emitted_triangles(&scene, 0, &error).expect("equal spacing");
    println!("triangles in view: screen {screen_tris}, error {error_tris}");
    assert!(error_tris > 0 && screen_tris > 2 * error_tris);
    // The pick among the bounded settings left is the profile's cheapest
    // (with the shipped 38c628a refit, maxmip on this view); where it is the
    // error mode, the line gives both counts.
    if guard.contains("took tess-displacement") {
        assert!(
            guard.contains(&format!(
                "it emits the fewest triangles on this view ({error_tris}; tess-displacement: {screen_tris})"
            )),
            "{guard}"
        );
    }
    let labels: Vec<&str> = d.ranked.iter().map(|r| r.label.as_str()).collect();
    assert!(
        labels.contains(&error.label().as_str()) && !labels.contains(&"tess-displacement"),
        "{labels:?}"
    );
}
