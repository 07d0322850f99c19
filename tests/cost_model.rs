//! The cost model (issue 39): counted in the analysis variant only, and
//! exact.
//!
//! - The timed variants of pom, relief and maxmip carry no counter: the
//!   renderer compiles them without `ASP_COST_COUNTERS`, and their SPIR-V is
//!   the one compiled from the same tree with every counter hook blanked
//!   out (its source text aside: the module embeds it as debug info). The
//!   analysis variants' SPIR-V does change with the hooks, so the
//!   comparison can fail.
//! - The counts are exact: on a 16x16 view of bricks-plane, every pixel's
//!   texel fetches, gathers and search steps equal a CPU replay of the same
//!   search (tests/support/replay.rs) for pom and maxmip (its descent and
//!   its skip walk, `walk = 1`), except where a decision of the replay lies
//!   within float rounding of the other branch.

mod support;

use asperity::render::pipelines::stage_defines;
use asperity::render::plan::{
    COST_COUNTERS_DEFINE, DeviceLimits, HEIGHT_GATHER_DEFINE, Plan, Variant,
};
use asperity::render::renderer::{RenderOptions, Renderer};
use asperity::scene::desc::LoadedScene;
use asperity::scene::maps::material_height;
use asperity::shader::{ShaderCompiler, embedded_sources};
use asperity::surface::maxmip::MaxMip;
use glam::{DVec2, DVec3, Vec2};
use support::replay::{self, Counts, PlaneRay, Reads, Replayed};
use support::{assert_clean, context, scratch, shaders, shipped_as};

/// The counter hooks of glsl/common/cost.glsl, as the shaders write them.
const HOOKS: [&str; 3] = ["ASP_COUNT_FETCH(", "ASP_COUNT_GATHER(", "ASP_COUNT_SAMPLE("];

/// `text` with every hook statement (`ASP_COUNT_X(n);`) replaced by as many
/// spaces, so every other token keeps its line and column; and how many.
fn blank_hooks(text: &str) -> (String, usize) {
    let mut out = text.to_string();
    let mut count = 0;
    for hook in HOOKS {
        while let Some(at) = out.find(hook) {
            let end = at + out[at..].find(");").expect("a hook ends in );") + 2;
            out.replace_range(at..end, &" ".repeat(end - at));
            count += 1;
        }
    }
    (out, count)
}

/// The embedded glsl tree with the hooks blanked, under a scratch folder
/// (cost.glsl, which defines them, as it is); and the hooks blanked.
fn blanked_tree() -> (std::path::PathBuf, usize) {
    let dir = scratch("cost-model-glsl");
    let mut hooks = 0;
    for (rel, text) in embedded_sources() {
        let (text, n) = if *rel == "common/cost.glsl" {
            (text.to_string(), 0)
        } else {
            blank_hooks(text)
        };
        hooks += n;
        let path = dir.join(rel);
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(path, text).unwrap();
    }
    (dir, hooks)
}

/// The module less the instructions that carry source text (`OpSource`,
/// `OpSourceContinued`): neither defines an id, so the rest compares word
/// for word.
fn without_source_text(words: &[u32]) -> Vec<u32> {
    const OP_SOURCE_CONTINUED: u32 = 2;
    const OP_SOURCE: u32 = 3;
    let mut out = words[..5].to_vec();
    let mut i = 5;
    while i < words.len() {
        let len = (words[i] >> 16) as usize;
        assert!(len > 0 && i + len <= words.len(), "malformed SPIR-V");
        let op = words[i] & 0xffff;
        if op != OP_SOURCE && op != OP_SOURCE_CONTINUED {
            out.extend_from_slice(&words[i..i + len]);
        }
        i += len;
    }
    out
}

/// The fill pipeline of `technique` in `scene`'s plan (outside, main pass).
fn fill_variant(scene: &LoadedScene, technique: &str, analysis: bool) -> Variant {
    let plan = Plan::new(
        scene,
        &DeviceLimits::assumed_lavapipe(),
        &RenderOptions {
            analysis,
            ..Default::default()
        },
    )
    .unwrap();
    plan.variants
        .into_iter()
        .find(|v| {
            v.technique == technique && v.pass.is_none() && !v.inside && !v.skirt && !v.wireframe
        })
        .unwrap_or_else(|| panic!("{technique}: no fill pipeline"))
}

fn compile(c: &ShaderCompiler, file: &str, defines: &[(String, String)]) -> Vec<u32> {
    let d: Vec<(&str, &str)> = defines
        .iter()
        .map(|(n, v)| (n.as_str(), v.as_str()))
        .collect();
    without_source_text(&c.compile("cost-model", file, &d).unwrap().spirv)
}

#[test]
fn timed_pom_relief_and_maxmip_compile_to_the_spirv_of_the_tree_without_counter_hooks() {
    let (dir, hooks) = blanked_tree();
    assert!(hooks >= 10, "only {hooks} counter hooks found in glsl/");
    let embedded = ShaderCompiler::embedded().unwrap();
    let blanked = ShaderCompiler::new(&dir).unwrap();
    for technique in ["pom", "relief", "maxmip"] {
        let scene = shipped_as("bricks-plane", technique, 32, &[]);
        let file = format!("{technique}/main.frag");
        let timed = stage_defines(&fill_variant(&scene, technique, false), &file);
        let analysis = stage_defines(&fill_variant(&scene, technique, true), &file);
        assert!(
            !timed.iter().any(|(n, _)| n == COST_COUNTERS_DEFINE),
            "{technique}: the timed variant defines {COST_COUNTERS_DEFINE}: {timed:?}"
        );
        assert!(
            analysis.iter().any(|(n, _)| n == COST_COUNTERS_DEFINE),
            "{technique}: the analysis variant lacks {COST_COUNTERS_DEFINE}: {analysis:?}"
        );
        assert!(
            compile(&embedded, &file, &timed) == compile(&blanked, &file, &timed),
            "{technique}: the timed variant's SPIR-V changes with the counter hooks"
        );
        assert!(
            compile(&embedded, &file, &analysis) != compile(&blanked, &file, &analysis),
            "{technique}: the analysis variant's SPIR-V ignores the counter hooks"
        );
    }
}

/// Decisions closer than this (relative: tests/support/replay.rs) to the
/// other branch may go either way between the GPU's interpolated ray and
/// the replay's, whose direction differ by about 1e-6 relative; every
/// other pixel must count the same.
const TOLERANCE: f32 = 1e-4;

/// The replay of `technique` (maxmip with `skip`: its skip walk, `walk =
/// 1` at the default `skip_level` 2) at every pixel of `scene`'s 16x16
/// frame against the GPU's counts: the number of pixels compared and of
/// those within [`TOLERANCE`] of another branch (left out).
fn compare_with_replay(
    r: &Renderer,
    scene: &LoadedScene,
    technique: &str,
    skip: bool,
) -> (usize, usize) {
    let out = support::render_analysis(r, scene);
    let cost = out.cost.as_ref().expect("cost target");
    let base = out.base_uv.as_ref().expect("base-uv target");
    let landed = out.landed.as_ref().expect("landed target");
    let object = &scene.desc.objects[0];
    assert_eq!(object.transform.rotation_deg, [0.0; 3]);
    let material = &scene.desc.materials[&object.material];
    let map = material_height(scene, &object.material, material)
        .unwrap()
        .expect("a height map");
    let mip = MaxMip::build(&map, material.address);
    let fill = fill_variant(scene, technique, true);
    let reads = Reads {
        gather: stage_defines(&fill, &format!("{technique}/main.frag"))
            .iter()
            .any(|(n, _)| n == HEIGHT_GATHER_DEFINE),
        albedo_map: out.plan.materials[0].albedo_map,
    };
    let scale = object.transform.scale.unwrap_or(1.0);
    let origin = DVec3::from(object.transform.translation);
    let (mut compared, mut ambiguous) = (0, 0);
    for (k, ((c, b), l)) in cost.iter().zip(base).zip(landed).enumerate() {
        assert!(
            b[2] > 0.0,
            "{technique}: pixel {k} is not covered: the view must fill the frame"
        );
        assert_eq!(
            l[3], 1.0,
            "{technique}: pixel {k} has status {} (a plain hit expected)",
            l[3]
        );
        let uv0 = Vec2::new(b[0], b[1]);
        let sp = object
            .surface
            .eval(DVec2::new(f64::from(b[0]), f64::from(b[1])));
        let ray: PlaneRay = replay::plane_ray(
            uv0,
            origin + sp.p * scale,
            sp.n,
            sp.pu * scale,
            sp.pv * scale,
            out.camera.eye,
            material.height_scale,
        );
        let Replayed { counts, margin } = match technique {
            "pom" => replay::pom(&map, material.address, &ray, 8, 48, reads),
            _ if skip => replay::maxmip_skip(&map, &mip, material.address, &ray, 256, 2, reads),
            _ => replay::maxmip(&map, &mip, material.address, &ray, 256, reads),
        };
        if margin.value < TOLERANCE {
            ambiguous += 1;
            eprintln!("{technique}: pixel {k} left out: {margin:?}");
            continue;
        }
        let gpu = Counts {
            fetches: c[0] as u32,
            gathers: c[1] as u32,
            steps: c[3] as u32,
        };
        assert_eq!(
            c[2], 0.0,
            "{technique}: pixel {k}: filtered samples in measurement mode"
        );
        assert_eq!(
            gpu, counts,
            "{technique}: pixel {k} (uv {uv0}, margin {margin:?}): GPU counts against the replay's"
        );
        compared += 1;
    }
    (compared, ambiguous)
}

#[test]
fn pom_and_maxmip_counts_equal_a_cpu_replay_of_their_search_on_a_16x16_plane() {
    let ctx = context();
    let r = Renderer::new(ctx.clone(), shaders());
    for elevation in [30, 50] {
        let e = format!("camera.elevation_deg={elevation}");
        for (technique, skip) in [("pom", false), ("maxmip", false), ("maxmip", true)] {
            let walk = format!("maxmip.walk={}", skip as i32);
            let mut sets = vec![e.as_str(), "camera.fov_deg=20", "camera.distance=1.5"];
            if technique == "maxmip" {
                sets.push(&walk);
            }
            let scene = shipped_as("bricks-plane", technique, 16, &sets);
            let (compared, ambiguous) = compare_with_replay(&r, &scene, technique, skip);
            let label = if skip {
                "maxmip's skip walk"
            } else {
                technique
            };
            assert!(
                ambiguous * 50 <= compared + ambiguous,
                "{label} at {elevation}°: {ambiguous} of 256 pixels within rounding of another branch"
            );
            eprintln!("{label} at {elevation}°: {compared} pixels equal, {ambiguous} left out");
        }
    }
    assert_clean(&ctx);
}
