//! `asperity vdm build` end to end: the printed report, the table file,
//! the cache flag and one-line errors for bad input.

mod support;

use asperity::surface::generators::Bricks;
use asperity::surface::vdm::VdmTable;
use asperity::surface::{GeneratorDesc, MapSize};
use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_asperity");

fn run(dir: &std::path::Path, args: &[&str]) -> (i32, String, String) {
    let out = Command::new(BIN)
        .args(["vdm", "build"])
        .args(args)
        .env("ASPERITY_CACHE_DIR", dir.join("cache"))
        .env("RAYON_NUM_THREADS", "2")
        .output()
        .expect("the binary runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn builds_reports_caches_and_refuses_bad_input() {
    let dir = support::scratch("vdm_cli");
    let png = dir.join("bricks.png");
    GeneratorDesc::Bricks(Bricks {
        size: MapSize::square(64),
        ..Bricks::default()
    })
    .generate()
    .unwrap()
    .save(&png)
    .unwrap();
    let out = dir.join("t.vdm");
    let args = [
        png.to_str().unwrap(),
        "--size",
        "32",
        "--theta",
        "4",
        "--phi",
        "16",
        "--curvatures",
        "4",
        "-o",
        out.to_str().unwrap(),
    ];
    let (code, stdout, stderr) = run(&dir, &args);
    assert_eq!(code, 0, "{stdout}{stderr}");
    for needle in [
        "downsampled 64x64 to 32x32 (box filter, factor 2)",
        "time: ",
        "raw: 262144 entries = 262144 bytes",
        "compressed: ",
        "|dd| RMSE ",
        "hit/miss disagreement ",
    ] {
        assert!(stdout.contains(needle), "missing {needle:?} in\n{stdout}");
    }
    assert!(!stdout.contains("loaded from the cache"), "{stdout}");
    let table = VdmTable::load(&out).unwrap();
    assert_eq!((table.width, table.params.theta_samples), (32, 4));
    // texel size 1/64 doubled by the downsampling: S = 0.04 * 32.
    assert!((table.params.scale_texels() - 1.28).abs() < 1e-12);
    let (code, stdout, _) = run(&dir, &args);
    assert_eq!(code, 0);
    assert!(stdout.contains("loaded from the cache"), "{stdout}");

    let bad: [(&[&str], &str); 7] = [
        (&["--k", "17"], "`k` = 17"),
        // A slab of 1e306 texels wrote a table of 100 % misses with exit 0,
        // and 1e-308 world units a texel ran for over 400 s, before.
        (
            &["--height-scale", "1e300"],
            "`S (height_scale / world_per_texel)` = 6.4e301 texels: allowed at most 1024 texels",
        ),
        (
            &["--texel-size", "1e-308"],
            "`S (height_scale / world_per_texel)` = 4.000000000000001e306 texels",
        ),
        // Not silently one layer.
        (&["--curvatures", "0"], "--curvatures 0: allowed 1..=64"),
        (&["--size", "0"], "--size 0"),
        (&["--curvature-range", "1:x"], "--curvature-range 1:x"),
        (&["--address", "wrap"], "--address wrap"),
    ];
    for (extra, message) in bad {
        // Refused before any entry is computed.
        let mut a = vec![png.to_str().unwrap(), "-o", out.to_str().unwrap()];
        a.extend_from_slice(extra);
        let (code, _, stderr) = run(&dir, &a);
        assert_eq!(code, 2, "{extra:?}: {stderr}");
        assert!(stderr.contains(message), "{extra:?}: {stderr}");
        assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
    }
    let missing = dir.join("none.png");
    let (code, _, stderr) = run(&dir, &[missing.to_str().unwrap(), "-o", "x.vdm"]);
    assert_eq!(code, 2, "{stderr}");
}

#[test]
fn plain_vdm_build_makes_the_renderers_table() {
    // No sampling flags: the table's grid, angles, curvatures and factors
    // are the `vdm` technique's defaults, as a render would build it.
    let dir = support::scratch("vdm_cli_defaults");
    let png = dir.join("bricks.png");
    GeneratorDesc::Bricks(Bricks {
        size: MapSize::square(16),
        ..Bricks::default()
    })
    .generate()
    .unwrap()
    .save(&png)
    .unwrap();
    let out = dir.join("t.vdm");
    let (code, stdout, stderr) = run(&dir, &[png.to_str().unwrap(), "-o", out.to_str().unwrap()]);
    assert_eq!(code, 0, "{stdout}{stderr}");
    let t = asperity::technique::find("vdm").unwrap();
    let default = |name: &str| t.param(name).unwrap().default as u32;
    let table = VdmTable::load(&out).unwrap();
    let p = &table.params;
    assert_eq!(
        (
            p.theta_samples,
            p.phi_samples,
            p.curvatures.count,
            p.k,
            p.k_mvm
        ),
        (
            default("theta_samples"),
            default("phi_samples"),
            default("curvatures"),
            default("k"),
            default("k_mvm")
        ),
        "{stdout}"
    );
    assert!(table.width <= default("table_size"));
}

/// A shipped scene's path.
fn scene(name: &str) -> String {
    format!("{}/assets/scenes/{name}.toml", env!("CARGO_MANIFEST_DIR"))
}

/// `asperity ARGS` (any command) with its caches under `dir/cache`.
fn asperity(dir: &std::path::Path, args: &[&str]) -> (i32, String, String) {
    let out = Command::new(BIN)
        .args(args)
        .env("ASPERITY_CACHE_DIR", dir.join("cache"))
        .env("RAYON_NUM_THREADS", "2")
        .output()
        .expect("the binary runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// The 16 hex digits after `key ` in `text`.
fn key_in(text: &str) -> String {
    let at = text
        .find("key ")
        .unwrap_or_else(|| panic!("no key in\n{text}"));
    text[at + 4..at + 20].to_string()
}

#[test]
fn vdm_build_from_a_scene_is_the_table_render_builds() {
    let dir = support::scratch("vdm_cli_scene");
    let out = dir.join("terrain.vdm");
    let terrain = scene("terrain");
    let (code, stdout, stderr) = asperity(
        &dir,
        &[
            "vdm",
            "build",
            "--scene",
            &terrain,
            "-o",
            out.to_str().unwrap(),
        ],
    );
    assert_eq!(code, 0, "{stdout}{stderr}");
    // The estimate comes before the build's report, and stderr is not a
    // terminal here: no progress bar, nothing at all on stderr.
    let estimate = stdout.find("estimate: ").expect("an estimate line");
    assert!(estimate < stdout.find("time: ").unwrap(), "{stdout}");
    assert!(stderr.is_empty(), "{stderr:?}");
    // The scene's map (128x128), height scale (0.6) and plane (4 world
    // units a tile): S = 0.6 / (4 / 64) = 9.6 table texels on the default
    // 64-texel grid; one curvature layer on a plane.
    assert!(
        stdout.contains("vdm table ground: 128x128 map box-filtered by 2 to 64x64 (table_size 64)"),
        "{stdout}"
    );
    let table = VdmTable::load(&out).unwrap();
    assert_eq!((table.width, table.height), (64, 64));
    assert!((table.params.scale_texels() - 9.6).abs() < 1e-9, "{stdout}");
    assert_eq!(table.params.curvatures.count, 1);
    let key = key_in(&stdout[stdout.find("wrote ").unwrap()..]);
    assert_eq!(key, format!("{:016x}", table.key));
    // render --technique vdm finds that very table in the disk cache: the
    // same cache key.
    let png = dir.join("r.png");
    let (code, stdout, stderr) = asperity(
        &dir,
        &[
            "render",
            &terrain,
            "--technique",
            "vdm",
            "--size",
            "32x32",
            "--explain",
            "-o",
            png.to_str().unwrap(),
        ],
    );
    assert_eq!(code, 0, "{stdout}{stderr}");
    let line = stdout
        .lines()
        .find(|l| l.contains("vdm table ground: disk cache"))
        .unwrap_or_else(|| panic!("the render did not load the table built:\n{stdout}"));
    assert_eq!(key_in(line), key, "{line}");
    // A larger table_size the height scale overrides: said with the numbers.
    let (code, stdout, stderr) = asperity(
        &dir,
        &[
            "vdm",
            "build",
            "--scene",
            &terrain,
            "--set",
            "materials.ground.params.vdm.table_size=128",
            "-o",
            out.to_str().unwrap(),
        ],
    );
    assert_eq!(code, 0, "{stdout}{stderr}");
    assert!(
        stdout.contains("table_size 128 overridden: the 128x128 grid it allows would make S 19.20 table texels, over the limit of 16"),
        "{stdout}"
    );
    assert!(
        stdout.contains("estimate: in the cache, no build"),
        "{stdout}"
    );
}

#[test]
fn vdm_build_scene_refuses_bad_input_in_one_line() {
    let dir = support::scratch("vdm_cli_scene_bad");
    let two = dir.join("two.toml");
    std::fs::write(
        &two,
        r#"
[camera]
kind = "orbit"
elevation_deg = 45
distance = 3.0

[[lights]]
kind = "directional"
direction = [0.3, 1.0, 0.2]

[materials.a]
technique = "pom"
height = { kind = "bricks", size = 16 }
height_scale = 0.04

[materials.b]
technique = "normal"
height = { kind = "sine", size = 16 }
height_scale = 0.02

[materials.flat]
technique = "pixel-lit"

[[objects]]
surface = { kind = "plane", size = [1.0, 1.0] }
material = "a"

[[objects]]
surface = { kind = "plane", size = [1.0, 1.0] }
material = "b"
transform = { translation = [1.2, 0.0, 0.0] }

[[objects]]
surface = { kind = "plane", size = [1.0, 1.0] }
material = "flat"
transform = { translation = [-1.2, 0.0, 0.0] }
"#,
    )
    .unwrap();
    let out = dir.join("t.vdm");
    let (s, o) = (two.to_str().unwrap(), out.to_str().unwrap());
    let refused: [(&[&str], &str); 6] = [
        (
            &[],
            "--material: the scene draws several materials with a height map; choose one of: a, b",
        ),
        (
            &["--material", "flat"],
            "--material flat: not a material with a height map that an object draws; allowed: a, b",
        ),
        (&["--material", "nope"], "allowed: a, b"),
        (&["--theta", "4"], "--theta"),
        (
            &["--set", "materials.a.params.vdm.k=99"],
            "materials.a.params.vdm.k",
        ),
        (&["--set", "materials.a.params.vdm.nope=1"], "nope"),
    ];
    for (extra, message) in refused {
        let mut args = vec!["vdm", "build", "--scene", s, "-o", o];
        args.extend_from_slice(extra);
        let (code, stdout, stderr) = asperity(&dir, &args);
        assert_eq!(code, 2, "{extra:?}: {stdout}{stderr}");
        assert_eq!(stderr.trim().lines().count(), 1, "{extra:?}: {stderr}");
        assert!(stderr.contains(message), "{extra:?}: {stderr}");
        assert!(!stderr.contains("panicked"), "{stderr}");
        assert!(!out.exists());
    }
    // Either material by name; each under its own key.
    let mut keys = Vec::new();
    for m in ["a", "b"] {
        let (code, stdout, stderr) = asperity(
            &dir,
            &["vdm", "build", "--scene", s, "--material", m, "-o", o],
        );
        assert_eq!(code, 0, "{m}: {stdout}{stderr}");
        assert!(
            stdout.contains(&format!("vdm table {m}: 16x16")),
            "{stdout}"
        );
        keys.push(key_in(&stdout[stdout.find("wrote ").unwrap()..]));
    }
    assert_ne!(keys[0], keys[1]);
    // A scene with no material a table can be built for, and no scene.
    let (code, _, stderr) = asperity(
        &dir,
        &[
            "vdm",
            "build",
            "--scene",
            s,
            "--set",
            "objects.0.material=\"flat\"",
            "--set",
            "objects.1.material=\"flat\"",
            "-o",
            o,
        ],
    );
    assert_eq!(code, 2, "{stderr}");
    assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
    assert!(
        stderr.contains("two.toml: materials: no object draws a material with a height map"),
        "{stderr}"
    );
    let missing = dir.join("none.toml");
    let (code, _, stderr) = asperity(
        &dir,
        &[
            "vdm",
            "build",
            "--scene",
            missing.to_str().unwrap(),
            "-o",
            o,
        ],
    );
    assert_eq!(code, 2, "{stderr}");
    assert!(stderr.contains("none.toml"), "{stderr}");
}

/// The progress bar is drawn on a terminal (a pseudo-terminal from
/// util-linux's `script`) and nowhere else (the tests above: stderr empty).
#[test]
fn the_progress_bar_draws_on_a_terminal_only() {
    let dir = support::scratch("vdm_cli_tty");
    let out = dir.join("t.vdm");
    let command = format!(
        "{BIN} vdm build --scene {} --no-cache -o {}",
        scene("cobble-sphere"),
        out.display()
    );
    let tty = Command::new("script")
        .args(["-qec", &command, "/dev/null"])
        .env("ASPERITY_CACHE_DIR", dir.join("cache"))
        .output()
        .expect("script(1) runs (util-linux)");
    let text = String::from_utf8_lossy(&tty.stdout);
    assert!(tty.status.success(), "{text}");
    assert!(text.contains("vdm: tracing ["), "{text}");
    assert!(text.contains("/4096 texels, ETA "), "{text}");
    assert!(text.contains("wrote "), "{text}");
}

/// The README's `vdm build --scene` lines, run as written (from a folder
/// whose `assets` is the repository's, so `out/` lands in scratch).
#[test]
fn the_readmes_vdm_scene_commands_run_as_written() {
    let readme =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/README.md")).unwrap();
    let at = readme
        .find("### A table from a scene")
        .expect("the README's section");
    let block = &readme[at..];
    let block = &block[block.find("```sh\n").unwrap() + 6..];
    let block = &block[..block.find("```").unwrap()];
    let lines: Vec<&str> = block
        .lines()
        .filter(|l| l.starts_with("asperity "))
        .collect();
    assert_eq!(lines.len(), 3, "{block}");
    let dir = support::scratch("vdm_cli_readme");
    std::os::unix::fs::symlink(
        concat!(env!("CARGO_MANIFEST_DIR"), "/assets"),
        dir.join("assets"),
    )
    .unwrap();
    let mut outputs = Vec::new();
    for line in &lines {
        let args: Vec<&str> = line.split_whitespace().skip(1).collect();
        let out = Command::new(BIN)
            .args(&args)
            .current_dir(&dir)
            .env("ASPERITY_CACHE_DIR", dir.join("cache"))
            .output()
            .unwrap();
        let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
        assert!(
            out.status.success(),
            "{line}: {stdout}{}",
            String::from_utf8_lossy(&out.stderr)
        );
        outputs.push(stdout);
    }
    for f in [
        "out/terrain.vdm",
        "out/terrain-128.vdm",
        "out/terrain-vdm.png",
    ] {
        assert!(dir.join(f).is_file(), "{f}");
    }
    // What the README says of them: one table, found by the render.
    let key = key_in(&outputs[0][outputs[0].find("wrote ").unwrap()..]);
    assert!(
        outputs[1].contains("table_size 128 overridden"),
        "{}",
        outputs[1]
    );
    assert_eq!(
        key_in(&outputs[1][outputs[1].find("wrote ").unwrap()..]),
        key
    );
    let line = outputs[2]
        .lines()
        .find(|l| l.contains("vdm table ground: disk cache"))
        .unwrap_or_else(|| panic!("{}", outputs[2]));
    assert_eq!(key_in(line), key);
}
