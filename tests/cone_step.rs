//! `cone-step` (relaxed cone stepping with the robust corrections) judged
//! against the exact CPU ground truth: within a texel p99 at its defaults at
//! 30 degrees on bricks-plane and spikes-grazing, converging as its budget
//! doubles; at height scale 0 it is normal mapping; its cone map is planned
//! only for the scenes that draw it, and `--explain` shows the build, the
//! bytes and the cache hit. Its shadows against the truth's mask (at least
//! as good as pom's) are checked with the family's in tests/relief_extras.rs.
//! Validation is on; renders are 128x128 with a scratch truth cache.

mod support;

use asperity::accuracy::{Accuracy, measure};
use asperity::render::renderer::Renderer;
use asperity::scene::desc::LoadedScene;
use support::{assert_clean, context, scratch, shaders, shipped_as, truth_options};

const SIZE: u32 = 128;

fn accuracy(r: &Renderer, scene: &LoadedScene, cache: &std::path::Path) -> Accuracy {
    measure(r, scene, &truth_options(cache))
        .unwrap_or_else(|e| panic!("{}: {e}", scene.file.display()))
}

/// uv p99 (texels) and mean steps of cone-step on `scene` with `sets`.
fn p99(r: &Renderer, scene: &str, sets: &[&str], cache: &std::path::Path) -> (f64, f64) {
    let a = accuracy(r, &shipped_as(scene, "cone-step", SIZE, sets), cache);
    let mean = a.render.mean_steps().expect("drawn pixels");
    (a.report.uv_error_texels.p99.unwrap(), mean)
}

#[test]
fn defaults_land_within_a_texel_at_30_degrees_and_converge_as_the_budget_doubles() {
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    let cache = scratch("cone-step-planes");
    for scene in ["bricks-plane", "spikes-grazing"] {
        let view = "camera.elevation_deg=30";
        let (d, steps) = p99(&renderer, scene, &[view], &cache);
        println!("cone-step {scene} 30 deg defaults: uv p99 {d:.4} texels, {steps:.1} steps");
        assert!(d <= 1.0, "{scene}: uv p99 {d} texels at the defaults");
        // The budget doubling, cone steps and bisections together.
        let mut errors = Vec::new();
        for (cone, binary) in [(4, 1), (8, 2), (16, 4), (32, 8), (64, 16)] {
            let c = format!("cone-step.cone_steps={cone}");
            let b = format!("cone-step.binary_steps={binary}");
            let (e, s) = p99(&renderer, scene, &[view, &c, &b], &cache);
            println!(
                "cone-step {scene} 30 deg {cone} + {binary}: uv p99 {e:.4} texels, {s:.1} steps"
            );
            errors.push(e);
        }
        // Non-increasing (within 1e-3 texel: at a large budget the search is
        // exact and only rounding moves it), and the largest budget at least
        // 10x closer than the smallest. Measured (cone + binary steps 4+1,
        // 8+2, 16+4, 32+8, 64+16): bricks-plane 1.70, 0.183, 0.0004, 0.0003,
        // 0.0003 texels; spikes-grazing 0.0032, then below 1e-4. Defaults
        // (64 + 6): 0.0003 and below 1e-4, 4.5 and 4.1 steps on average.
        for w in errors.windows(2) {
            assert!(w[1] <= w[0] + 1e-3, "{scene}: {errors:?} does not converge");
        }
        assert!(
            errors[4] * 10.0 <= errors[0],
            "{scene}: {errors:?} does not converge"
        );
    }
    assert_clean(&ctx);
}

// Height scale 0 equals `normal` within 1 LSB: tests/maxmip.rs checks
// both exact searches (maxmip and cone-step) in one test.

fn asperity(args: &[&str], cache: &std::path::Path, threads: Option<&str>) -> String {
    let mut cmd = std::process::Command::new(env!("CARGO_BIN_EXE_asperity"));
    cmd.args(args).env("ASPERITY_CACHE_DIR", cache);
    if let Some(t) = threads {
        cmd.env("RAYON_NUM_THREADS", t);
    }
    let out = cmd.output().expect("asperity runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

#[test]
fn the_cone_map_is_planned_only_for_cone_step_and_explain_shows_build_bytes_and_cache() {
    let scene = support::scene_path("bricks-plane");
    let scene = scene.to_str().unwrap();
    let cache = scratch("cone-step-explain");
    let dry = |technique: &str| {
        asperity(
            &[
                "render",
                scene,
                "--explain",
                "--dry-run",
                "--technique",
                technique,
            ],
            &cache,
            None,
        )
    };
    let with = dry("cone-step");
    let line = with
        .lines()
        .find(|l| l.contains("cone map:"))
        .unwrap_or_else(|| panic!("no cone map in:\n{with}"));
    println!("{}", line.trim());
    // bricks-plane: a 256x256 16-bit generated map, repeat: 256x256 cells,
    // one R16 texel each.
    assert!(line.contains("256x256 cells"), "{line}");
    assert!(line.contains("(repeat)"), "{line}");
    assert!(line.contains("131072 bytes"), "{line}");
    assert!(
        with.contains("bricks-cone"),
        "the upload is listed:\n{with}"
    );
    for other in ["pom", "relief", "maxmip", "normal"] {
        let text = dry(other);
        assert!(
            !text.contains("cone map") && !text.contains("-cone"),
            "{other} plans a cone map:\n{text}"
        );
    }
    // A render builds it once (on one thread, then on the default pool in a
    // fresh cache), and a second process reads it from the disk cache.
    let out = cache.join("frame.png");
    let render = |threads: Option<&str>| {
        let text = asperity(
            &[
                "render",
                scene,
                "--explain",
                "--technique",
                "cone-step",
                "--size",
                "32x32",
                "--output",
                out.to_str().unwrap(),
            ],
            &cache,
            threads,
        );
        text.lines()
            .find(|l| l.contains("cone map bricks:"))
            .unwrap_or_else(|| panic!("no cone map build line in:\n{text}"))
            .trim()
            .to_string()
    };
    let single = render(Some("1"));
    println!("{single}");
    assert!(
        single.contains("built in") && single.contains("(1 threads"),
        "{single}"
    );
    let hit = render(None);
    println!("{hit}");
    assert!(hit.contains("disk cache in"), "{hit}");
    assert!(hit.contains("131072 bytes"), "{hit}");
    let _ = std::fs::remove_dir_all(cache.join("cone"));
    let pool = render(None);
    println!("{pool}");
    assert!(pool.contains("built in"), "{pool}");
}

/// A depth-map-like 128x128 16-bit relief: a smooth ground with a tilted
/// plateau, a tall block and a pillar standing on it behind vertical cliffs
/// (one texel from top to foot), and "no data" zeros (a disc, a band and
/// scattered dropouts) cut into it, as a stereo depth map has.
fn discontinuous_map() -> Vec<u8> {
    let n = 128u32;
    let img =
        asperity::image::ImageBuffer::<asperity::image::Luma<u16>, _>::from_fn(n, n, |i, j| {
            let (x, y) = (f64::from(i) / 127.0, f64::from(j) / 127.0);
            let mut h = 0.35 + 0.1 * (6.0 * x).sin() * (5.0 * y).cos();
            if (0.15..0.55).contains(&x) && (0.2..0.45).contains(&y) {
                h = 0.6 + 0.3 * (x - 0.15);
            }
            if (0.6..0.8).contains(&x) && (0.55..0.9).contains(&y) {
                h = 0.95;
            }
            if (x - 0.3).hypot(y - 0.75) < 0.06 {
                h = 1.0;
            }
            let mut state = u64::from(i * 7919 + j * 131 + 17);
            let dropout = support::split_mix(&mut state) % 61 == 0;
            let hole = (x - 0.7).hypot(y - 0.3) < 0.12;
            let band = (0.48..0.52).contains(&(x + 0.5 * y - 0.25));
            if dropout || hole || band {
                h = 0.0;
            }
            asperity::image::Luma([(h * 65535.0).round() as u16])
        });
    support::png16_bytes(&img)
}

/// bricks-plane's scene text with [`discontinuous_map`] (written to
/// `dir/depth.png`) as its height map, clamped, one tile, 1 unit tall.
fn depth_scene(dir: &std::path::Path) -> String {
    std::fs::write(dir.join("depth.png"), discontinuous_map()).unwrap();
    let text = std::fs::read_to_string(support::scene_path("bricks-plane"))
        .unwrap()
        .replace(
            "height = { kind = \"bricks\", size = 256, columns = 4, rows = 8, mortar = 0.12, bevel = 0.15 }",
            "height_map = \"depth.png\"",
        )
        .replace("address = \"repeat\"", "address = \"clamp\"")
        .replace("tile = [2.0, 2.0]", "tile = [1.0, 1.0]")
        .replace("height_scale = 0.04", "height_scale = 1.0");
    assert!(text.contains("depth.png") && text.contains("tile = [1.0, 1.0]"));
    text
}

/// [`depth_scene`]'s `text` (its files in `dir`) drawn with cone-step,
/// `side` x `side`, from `elevation` degrees, then `extra`.
fn depth_view(
    text: &str,
    dir: &std::path::Path,
    side: u32,
    elevation: u32,
    extra: Option<String>,
) -> asperity::scene::desc::LoadedScene {
    let mut sets = vec![
        "technique=\"cone-step\"".to_string(),
        format!("image.size=[{side},{side}]"),
        format!("camera.elevation_deg={elevation}"),
    ];
    sets.extend(extra);
    let sets: Vec<&str> = sets.iter().map(String::as_str).collect();
    support::inline("depth", text, &sets, dir)
}

/// cone-step on relief with cliffs and "no data" zeros, at 20 and 45
/// degrees: within a texel p99 of the truth at its defaults (it landed 52
/// texels off when the walk ran out of steps among the cliffs' narrow
/// cones).
#[test]
fn defaults_land_within_a_texel_on_a_discontinuous_depth_map() {
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    let cache = scratch("cone-step-depth");
    let text = depth_scene(&cache);
    // Left in target/tmp/cone-step-depth/ for the cost runs in
    // docs/techniques.md.
    std::fs::write(cache.join("depth.toml"), &text).unwrap();
    for elevation in [12, 20, 45] {
        let scene = depth_view(&text, &cache, SIZE, elevation, None);
        let a = accuracy(&renderer, &scene, &cache);
        let r = &a.report;
        let d = r.uv_error_texels.p99.unwrap();
        println!(
            "cone-step depth map {elevation} deg: uv p99 {d:.4} texels (max {:.3}, {} px), \
             screen p99 {:.4} px, hit/miss {:.4}, {:.1} steps",
            r.uv_error_texels.max.unwrap(),
            r.uv_error_texels.count,
            r.screen_error_pixels.p99.unwrap_or(f64::NAN),
            r.hit_miss_disagreement,
            a.render.mean_steps().unwrap_or(f64::NAN)
        );
        assert!(
            r.uv_error_texels.count > 5000,
            "{elevation} deg: too few pixels compared"
        );
        assert!(d <= 1.0, "{elevation} deg: uv p99 {d} texels");
    }
    assert_clean(&ctx);
}

/// A view ray out of `cone_steps` before its first crossing reports
/// status 8 (`OUT_OF_STEPS`, a hit) and the render warns in one line with
/// the share of the object's pixels: on the discontinuous depth map at 20
/// degrees, none at the defaults (no warning), and with 4 steps the share
/// the warning states is the count of those pixels over the drawn ones.
#[test]
fn rays_out_of_cone_steps_are_counted_and_warned_of() {
    use asperity::metrics::geometry::status;
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    let cache = scratch("cone-step-out");
    let text = depth_scene(&cache);
    for steps in [None, Some(4)] {
        let set = steps.map(|n| format!("materials.bricks.params.cone-step.cone_steps={n}"));
        let out = support::render_analysis(&renderer, &depth_view(&text, &cache, 96, 20, set));
        let landed = out.landed.as_ref().unwrap();
        let base = out.base_uv.as_ref().unwrap();
        let drawn = base.iter().filter(|b| b[2] == 1.0).count() as u64;
        let ran_out = landed
            .iter()
            .zip(base)
            .filter(|(l, b)| b[2] == 1.0 && l[3].round() as u32 == status::OUT_OF_STEPS)
            .count() as u64;
        assert_eq!(out.cone_steps_out(), Some(vec![(0, ran_out, drawn)]));
        let warnings: Vec<String> = out
            .coverage_warnings()
            .into_iter()
            .filter(|w| w.contains("ran out of its cone_steps"))
            .collect();
        let share = ran_out as f64 / drawn as f64;
        println!(
            "cone_steps {steps:?}: {ran_out} of {drawn} pixels out of steps ({share:.4}); {warnings:?}"
        );
        assert!(drawn > 2000, "{drawn} pixels drawn");
        match steps {
            None => assert!(ran_out == 0 && warnings.is_empty(), "{warnings:?}"),
            Some(_) => {
                assert!(share > 0.05, "{share}");
                let [w] = warnings.as_slice() else {
                    panic!("one warning expected: {warnings:?}");
                };
                assert!(
                    w.contains(&format!("{share:.4} of its {drawn} pixels ({ran_out})"))
                        && !w.contains('\n'),
                    "{w}"
                );
            }
        }
    }
    assert_clean(&ctx);
}
