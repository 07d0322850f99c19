//! The pure plan: made without a device, it is the plan a render follows;
//! the renderer names no technique; device workarounds are gated; and its
//! warnings (a stretched or terraced map, a plane's sides unseen at a
//! grazing view, a tile beyond f32 uv precision, the eye in the slab, an
//! object that draws nothing), none on a shipped scene.

mod support;

use asperity::render::plan::{
    DeviceLimits, DrawMode, LAVAPIPE_PATCH_SPLIT, PATCHES_PER_DRAW, Plan,
};
use asperity::render::renderer::{RenderOptions, Renderer};
use std::path::Path;
use std::process::Command;
use support::{assert_clean, context, shaders, shipped};

const SCENES: &[&str] = &[
    "bricks-plane",
    "cobble-sphere",
    "spikes-grazing",
    "terrain",
    "brick-photo",
    "mirrored-uv",
];

/// The explain text without its device line (the only line a device fills).
fn without_device(explain: &str) -> String {
    explain
        .lines()
        .filter(|l| !l.starts_with("  device: "))
        .collect::<Vec<_>>()
        .join("\n")
}

#[test]
fn a_plan_made_without_a_device_is_the_plan_a_render_follows() {
    let ctx = context();
    let renderer = Renderer::new(ctx.clone(), shaders());
    let options = RenderOptions {
        analysis: true,
        ..Default::default()
    };
    let mut cases: Vec<(String, Vec<String>)> = SCENES
        .iter()
        .map(|s| (s.to_string(), vec!["image.size=[48,48]".to_string()]))
        .collect();
    for t in asperity::technique::REGISTRY {
        cases.push((
            "bricks-plane".into(),
            vec![
                "image.size=[32,32]".into(),
                format!("technique=\"{}\"", t.name),
            ],
        ));
    }
    let assumed = DeviceLimits::assumed_lavapipe();
    assert!(renderer.limits().lavapipe || std::env::var_os("CI").is_none());
    for (name, overrides) in &cases {
        let o: Vec<&str> = overrides.iter().map(String::as_str).collect();
        let scene = shipped(name, &o);
        let dry = Plan::new(&scene, &assumed, &options).unwrap();
        // No shipped scene deserves a warning.
        assert!(dry.warnings.is_empty(), "{name}: {:?}", dry.warnings);
        let out = renderer.render(&scene, &options).unwrap();
        if renderer.limits().lavapipe {
            assert_eq!(
                without_device(&dry.explain()),
                without_device(&out.plan.explain()),
                "{name} {overrides:?}"
            );
        }
        // The render made exactly the uploads the plan predicted.
        assert_eq!(out.report.uploads, out.plan.uploads, "{name} {overrides:?}");
        assert!(!out.plan.uploads.is_empty());
    }
    assert_clean(&ctx);
}

#[test]
fn dry_run_prints_the_plan_without_creating_a_vulkan_instance() {
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/scenes/terrain.toml");
    let run = |args: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_asperity"))
            .args(args)
            // No driver can be found, and no adapter has this name: any
            // attempt to create an instance or a device fails.
            .env("VK_ICD_FILENAMES", "/nonexistent/icd.json")
            .env("VK_DRIVER_FILES", "/nonexistent/icd.json")
            .output()
            .expect("the binary runs")
    };
    let s = scene.to_str().unwrap();
    let dry = run(&[
        "--adapter",
        "no-such-adapter",
        "render",
        s,
        "--explain",
        "--dry-run",
    ]);
    let text = String::from_utf8_lossy(&dry.stdout);
    assert_eq!(
        dry.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&dry.stderr)
    );
    for part in [
        "plan (sampling",
        "device: none created",
        "variants:",
        "uploads:",
    ] {
        assert!(text.contains(part), "{part} missing from:\n{text}");
    }
    // The same command rendering for real needs the device and fails.
    let dir = support::scratch("dry-run");
    let png = dir.join("x.png");
    let real = run(&[
        "--adapter",
        "no-such-adapter",
        "render",
        s,
        "-o",
        png.to_str().unwrap(),
    ]);
    assert_ne!(real.status.code(), Some(0));
    assert!(!png.exists());
}

#[test]
fn the_lavapipe_patch_split_applies_on_lavapipe_only() {
    let scene = shipped(
        "bricks-plane",
        &["technique=\"tess-displacement\"", "image.size=[32,32]"],
    );
    let options = RenderOptions::default();
    let lavapipe = DeviceLimits::assumed_lavapipe();
    let other = DeviceLimits {
        device: "a GPU".into(),
        assumed: true,
        lavapipe: false,
        ..lavapipe.clone()
    };
    let on = Plan::new(&scene, &lavapipe, &options).unwrap();
    let off = Plan::new(&scene, &other, &options).unwrap();
    assert_eq!(on.objects[0].patches_per_draw, PATCHES_PER_DRAW);
    assert_eq!(on.workarounds, vec![LAVAPIPE_PATCH_SPLIT]);
    assert!(on.explain().contains(LAVAPIPE_PATCH_SPLIT.name));
    assert_eq!(off.objects[0].patches_per_draw, 0);
    assert!(off.workarounds.is_empty());
    assert!(!off.explain().contains("workaround"));
    // Techniques without tessellation never split.
    let pom = shipped("bricks-plane", &["technique=\"pom\"", "image.size=[32,32]"]);
    let p = Plan::new(&pom, &lavapipe, &options).unwrap();
    assert!(p.workarounds.is_empty());
    assert_eq!(p.objects[0].patches_per_draw, 0);
}

/// Every `"name"` literal and `::INFO` of a registered technique found in
/// src/render/ (the renderer handles techniques through their registry
/// entries and derived maps through `render::derived`, never by name).
fn technique_names_in_render() -> Vec<String> {
    let mut files = Vec::new();
    let mut dirs = vec![Path::new(env!("CARGO_MANIFEST_DIR")).join("src/render")];
    while let Some(dir) = dirs.pop() {
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                dirs.push(path);
            } else {
                files.push(path);
            }
        }
    }
    let mut found = Vec::new();
    for path in files {
        let text = std::fs::read_to_string(&path).unwrap();
        for t in asperity::technique::REGISTRY {
            let module = t.name.replace('-', "_");
            for needle in [format!("\"{}\"", t.name), format!("{module}::INFO")] {
                for (n, line) in text.lines().enumerate() {
                    // A kind's cache folder may share a technique's name
                    // (derived::cache_subdir's `vdm`): named, not compared.
                    let folder = line.trim_end().ends_with("// cache folder");
                    if line.contains(&needle) && !line.trim_start().starts_with("//") && !folder {
                        found.push(format!("{}:{}: {}", path.display(), n + 1, line.trim()));
                    }
                }
            }
        }
    }
    found
}

#[test]
fn the_renderer_compares_no_technique_name() {
    let found = technique_names_in_render();
    assert!(
        found.is_empty(),
        "technique names in src/render/:\n{}",
        found.join("\n")
    );
}

#[test]
fn maps_say_what_they_are_and_warn_when_stretched_or_terraced() {
    let options = RenderOptions::default();
    let limits = DeviceLimits::assumed_lavapipe();
    // brick-photo: a 512x512 8-bit grey photo as height and albedo.
    let photo = shipped("brick-photo", &["image.size=[64,64]"]);
    let plan = Plan::new(&photo, &limits, &options).unwrap();
    let text = plan.explain();
    assert!(
        text.contains("height map: 512x512 texels, 8-bit, 1 channel(s), grey"),
        "{text}"
    );
    assert!(text.contains("albedo map: 512x512 texels"), "{text}");
    let [u, v] = plan.texel_sizes[0].1;
    assert!((u - 2.0 / 512.0).abs() < 1e-12 && (v - 2.0 / 512.0).abs() < 1e-12);
    assert!(plan.warnings.is_empty(), "{:?}", plan.warnings);
    // The same photo on a 4x2 plane: stretched by 100 %.
    let wide = shipped(
        "brick-photo",
        &["image.size=[64,64]", "objects.0.surface.size=[4.0, 2.0]"],
    );
    let w = Plan::new(&wide, &limits, &options).unwrap().warnings;
    assert_eq!(w.len(), 1, "{w:?}");
    assert!(w[0].contains("stretched 100.0 %"), "{w:?}");
    // Tall relief from an 8-bit map, seen close: each step is pixels high.
    let tall = shipped(
        "brick-photo",
        &["image.size=[512,512]", "materials.photo.height_scale=2.0"],
    );
    let w = Plan::new(&tall, &limits, &options).unwrap().warnings;
    assert!(
        w.iter().any(|l| l.contains("8-bit height map steps")),
        "{w:?}"
    );
}

#[test]
fn a_grazing_view_of_a_plane_says_the_slab_sides_are_not_drawn() {
    let options = RenderOptions::default();
    let limits = DeviceLimits::assumed_lavapipe();
    let plan_of = |technique: &str, elevation: f64, sides: &str| {
        let scene = shipped(
            "bricks-plane",
            &[
                &format!("technique=\"{technique}\""),
                &format!("camera.elevation_deg={elevation}"),
                &format!("objects.0.relief_sides=\"{sides}\""),
            ],
        );
        Plan::new(&scene, &limits, &options).unwrap()
    };
    let warnings = |technique: &str, elevation: f64| plan_of(technique, elevation, "open").warnings;
    // At 0.01 degrees the 2x2 plane rasterises to a sliver while the slab
    // (0.04 deep) spans thousands of pixels: the truth sees its near side,
    // every technique drawn on the base mesh misses it (hit/miss 1.0) where
    // the relief's sides are open.
    for t in ["normal", "pom", "relief", "maxmip"] {
        let w = warnings(t, 0.01);
        assert_eq!(w.len(), 1, "{t}: {w:?}");
        let line = &w[0];
        assert!(
            line.starts_with("wall: seen 0.010 degrees off its plane"),
            "{line}"
        );
        let covered: f64 = line
            .split("top covers ")
            .nth(1)
            .and_then(|r| r.split(' ').next())
            .and_then(|n| n.parse().ok())
            .unwrap();
        assert!(covered < 20.0, "{line}");
        assert!(
            line.contains(&format!("{t} draws only where the top rasterises")),
            "{line}"
        );
        // At the shipped 45 degrees the top is the slab.
        assert!(warnings(t, 45.0).is_empty(), "{t}");
    }
    // True displacement draws the displaced sheet itself.
    assert!(warnings("tess-displacement", 0.01).is_empty());
    // With walls (the default) the shell riders draw the slab's sides from
    // outside, and say so; a technique on the base mesh still misses them.
    assert_eq!(plan_of("normal", 0.01, "walls").warnings.len(), 1);
    for t in ["pom", "relief", "maxmip", "tess-displacement"] {
        let plan = plan_of(t, 0.01, "walls");
        assert!(plan.warnings.is_empty(), "{t}: {:?}", plan.warnings);
        assert_eq!(
            plan.objects[0].draws,
            vec![DrawMode::Outside, DrawMode::OutsideWall],
            "{t}"
        );
        assert!(plan.explain().contains("relief_sides walls: "), "{t}");
    }
    // Inside the shell (z0 = 0.5 raises it above the eye, 0.5 from the
    // centre is over the plane) the inside draws run instead.
    let inside = shipped(
        "bricks-plane",
        &[
            "technique=\"pom\"",
            "camera.elevation_deg=0.01",
            "camera.distance=0.5",
            "materials.bricks.z0=0.5",
        ],
    );
    let plan = Plan::new(&inside, &limits, &options).unwrap();
    assert_eq!(plan.inside_shell, vec!["wall".to_string()]);
    assert!(plan.warnings.is_empty(), "{:?}", plan.warnings);
}

#[test]
fn a_tile_beyond_f32_uv_precision_is_named_with_its_bound() {
    use asperity::render::plan::f32_uv_spacing;
    // f32 holds 1e6 to 2^(19-23) = 1/16 uv: 16 texels of a 256-texel map.
    assert_eq!(f32_uv_spacing(1e6, 256), Some((16.0, 4096.0)));
    // Below 2^12 the spacing is 2^-12 uv, 1/16 texel: fine.
    assert_eq!(f32_uv_spacing(4095.0, 256), None);
    assert_eq!(f32_uv_spacing(4096.0, 256), Some((0.125, 4096.0)));
    assert_eq!(f32_uv_spacing(2.0, 16384), None);
    let options = RenderOptions::default();
    let limits = DeviceLimits::assumed_lavapipe();
    let at = |tile: &str| {
        let s = shipped(
            "bricks-plane",
            &[
                "technique=\"relief\"",
                &format!("objects.0.surface.tile=[{tile},{tile}]"),
            ],
        );
        Plan::new(&s, &limits, &options).unwrap().warnings
    };
    let w = at("1e6");
    assert_eq!(w.len(), 1, "{w:?}");
    assert!(
        w[0].contains("its uv reaches 1e6, where f32 holds uv to 16.000 texels of its 256x256 map")
            && w[0].contains("keep the tile below 4096"),
        "{w:?}"
    );
    assert!(at("4095").is_empty());
}

#[test]
fn shipped_scenes_plan_without_warnings_for_every_technique() {
    let options = RenderOptions::default();
    let limits = DeviceLimits::assumed_lavapipe();
    for scene in SCENES {
        for t in asperity::technique::names() {
            let s = shipped(scene, &[&format!("technique=\"{t}\"")]);
            let plan = Plan::new(&s, &limits, &options).unwrap();
            assert!(plan.warnings.is_empty(), "{scene} {t}: {:?}", plan.warnings);
        }
    }
}

/// `asperity ARGS` with its caches under `cache`: exit code, stdout, stderr.
fn cli(cache: &Path, args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_asperity"))
        .args(args)
        .env("ASPERITY_CACHE_DIR", cache)
        .output()
        .expect("the binary runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// The `warning: ` lines of a command's stderr.
fn warnings(stderr: &str) -> Vec<&str> {
    stderr
        .lines()
        .filter(|l| l.starts_with("warning: "))
        .collect()
}

#[test]
fn the_eye_in_the_slab_and_an_object_that_draws_nothing_are_warned_about() {
    let dir = support::scratch("plan-warnings");
    let png = dir.join("out.png");
    let png = png.to_str().unwrap();
    let scene = |name: &str| format!("{}/assets/scenes/{name}.toml", env!("CARGO_MANIFEST_DIR"));
    let terrain = scene("terrain");
    // Terrain three world units tall: the orbit's eye, 2.17
    // above the base and off the plane's edges, is beside the slab; pom
    // draws the shell from outside only, and nothing at all.
    let tall = [
        "--technique",
        "pom",
        "--size",
        "48x48",
        "--set",
        "materials.ground.height_scale=3",
        // With walls the sides facing the eye are drawn.
        "--set",
        "objects.0.relief_sides=open",
    ];
    let mut args = vec!["render", terrain.as_str(), "--validation", "-o", png];
    args.extend_from_slice(&tall);
    let (code, stdout, stderr) = cli(&dir, &args);
    assert_eq!(code, 0, "{stdout}{stderr}");
    let w = warnings(&stderr);
    assert_eq!(w.len(), 2, "{stderr}");
    assert!(
        w[0].starts_with("warning: terrain: the relief is taller than the camera's distance allows: the eye is 2.1718 world units from the base, beside the plane"),
        "{stderr}"
    );
    assert!(w[0].contains("a height_scale below 2.1718"), "{stderr}");
    assert!(
        w[1].starts_with("warning: terrain: drew no pixels in this 48x48 frame"),
        "{stderr}"
    );
    // The plan's warning without a device, in --explain too.
    let mut args = vec!["render", terrain.as_str(), "--dry-run", "--explain"];
    args.extend_from_slice(&tall);
    let (code, stdout, stderr) = cli(&dir, &args);
    assert_eq!(code, 0, "{stderr}");
    assert_eq!(warnings(&stderr).len(), 1, "{stderr}");
    assert!(
        stdout.contains("  warning: terrain: the relief is taller than"),
        "{stdout}"
    );
    // A curved base with the eye inside its shell: never drawn from inside.
    let cobble = scene("cobble-sphere");
    let (code, _, stderr) = cli(
        &dir,
        &[
            "render",
            &cobble,
            "--dry-run",
            "--technique",
            "relief",
            "--set",
            "materials.cobble.height_scale=3",
            "--set",
            "materials.cobble.z0=0",
        ],
    );
    assert_eq!(code, 0, "{stderr}");
    let w = warnings(&stderr);
    assert!(
        w.iter().any(|l| l
            .contains("inside the slab of the sphere (a curved base is drawn from outside only)")),
        "{stderr}"
    );
    // The same view at the shipped height draws: neither warning.
    let (code, _, stderr) = cli(
        &dir,
        &[
            "render",
            &terrain,
            "--technique",
            "pom",
            "--size",
            "48x48",
            "-o",
            png,
        ],
    );
    assert_eq!(code, 0, "{stderr}");
    assert!(warnings(&stderr).is_empty(), "{stderr}");
    // An object moved out of the view: it alone drew no pixels, and the
    // plan has nothing to say about it.
    let bricks = scene("bricks-plane");
    let (code, stdout, stderr) = cli(
        &dir,
        &[
            "accuracy",
            &bricks,
            "--size",
            "48x48",
            "--set",
            "objects.0.transform.translation=[0.0, 40.0, 0.0]",
        ],
    );
    assert_eq!(code, 0, "{stdout}{stderr}");
    assert_eq!(
        warnings(&stderr),
        [
            "warning: wall: drew no pixels in this 48x48 frame (material bricks, technique normal): it is off screen, hidden, or every fragment was discarded"
        ],
        "{stderr}"
    );
    // Every shipped scene: silent, rendered at its own technique, and
    // planned under every shell-riding technique.
    for name in SCENES {
        let path = scene(name);
        let (code, _, stderr) = cli(&dir, &["render", &path, "--size", "48x48", "-o", png]);
        assert_eq!(code, 0, "{name}: {stderr}");
        assert!(warnings(&stderr).is_empty(), "{name}: {stderr}");
        for t in asperity::technique::REGISTRY
            .iter()
            .filter(|t| t.rides_shell)
        {
            let (code, _, stderr) =
                cli(&dir, &["render", &path, "--dry-run", "--technique", t.name]);
            assert_eq!(code, 0, "{name} {}: {stderr}", t.name);
            assert!(warnings(&stderr).is_empty(), "{name} {}: {stderr}", t.name);
        }
    }
}
