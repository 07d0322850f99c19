//! True displacement (tess-displacement, mesh-displacement): watertightness,
//! culling safety, accuracy against the ground truth as the factor grows,
//! 16-bit vs 8-bit maps, the clamp count, and the stored terrain map. Every
//! render runs under the validation layer at 128x128 or smaller.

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
            "{name}: factors {:.2}..{:.2} over {} patches, {inside} eroded-mask pixels, {bad} flag/background",
            t.min_factor, t.max_factor, t.patches
        );
        // Neighbouring patches really differ: the factors span more than 2x.
        assert!(t.max_factor > 2.0 * t.min_factor, "{name}: {t:?}");
        assert!(
            inside > 2000,
            "{name}: only {inside} pixels inside the mask"
        );
        assert_eq!(bad, 0, "{name}: {bad} holes inside the surface");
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
        let with = |cull: bool| {
            let mut s = scene.clone();
            for m in s.desc.materials.values_mut() {
                m.params
                    .entry("tess-displacement".into())
                    .or_default()
                    .insert("cull".into(), toml::Value::Boolean(cull));
            }
            render(
                &r,
                &s,
                RenderOptions {
                    analysis: true,
                    ..Default::default()
                },
            )
        };
        let (on, off) = (with(true), with(false));
        let differ = on
            .color
            .pixels()
            .zip(off.color.pixels())
            .filter(|(a, b)| a != b)
            .count();
        let landed_differ = on
            .landed
            .as_ref()
            .unwrap()
            .iter()
            .zip(off.landed.as_ref().unwrap())
            .filter(|(a, b)| a != b)
            .count();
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
