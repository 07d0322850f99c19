//! Every kind of bad input the CLI can meet, through the real binary with
//! `--validation`: exit code 2, exactly one line on stderr naming the file,
//! the key (with `:LINE` where the TOML has one) and what is allowed, no
//! panic, and the previous output file left byte-identical.

mod support;

use std::path::{Path, PathBuf};
use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_asperity");

const PREVIOUS: &[u8] = support::PREVIOUS_OUTPUT;
const GOOD: &str = support::SMALL_SCENE;

/// `GOOD` with `from` (which must occur exactly once) replaced by `to`.
fn with(from: &str, to: &str) -> String {
    assert_eq!(GOOD.matches(from).count(), 1, "{from:?} is not unique");
    GOOD.replace(from, to)
}

fn corpus(name: &str) -> Vec<u8> {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("fuzz/corpus/height_map")
        .join(name);
    std::fs::read(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// A fresh scratch folder for one test.
fn scratch(test: &str) -> PathBuf {
    support::scratch(&format!("bad_input/{test}"))
}

/// Writes `scene` as `<test>.toml` (and `files` beside it) into a scratch
/// folder, pre-creates the output, renders with `args`, and checks exit
/// code 2, one stderr line, no panic, the output untouched and no temp file
/// left. Returns the stderr line.
fn refuse_with(test: &str, scene: &[u8], files: &[(&str, &[u8])], args: &[&str]) -> String {
    refuse_as("render", test, scene, files, args)
}

/// [`refuse_with`] for `command` (`render` or `reference`).
fn refuse_as(
    command: &str,
    test: &str,
    scene: &[u8],
    files: &[(&str, &[u8])],
    args: &[&str],
) -> String {
    let dir = scratch(test);
    let scene_path = dir.join(format!("{test}.toml"));
    std::fs::write(&scene_path, scene).unwrap();
    for (name, bytes) in files {
        std::fs::write(dir.join(name), bytes).unwrap();
    }
    let out = dir.join("out.png");
    std::fs::write(&out, PREVIOUS).unwrap();
    let run = Command::new(BIN)
        .env("LP_NUM_THREADS", "2")
        .arg("--validation")
        .arg(command)
        .arg(&scene_path)
        .arg("-o")
        .arg(&out)
        .args(args)
        .output()
        .expect("the binary runs");
    let stderr = String::from_utf8_lossy(&run.stderr).into_owned();
    let stdout = String::from_utf8_lossy(&run.stdout).into_owned();
    assert!(
        !stderr.contains("panicked") && !stdout.contains("panicked"),
        "{stderr}"
    );
    assert_eq!(run.status.code(), Some(2), "stderr: {stderr}");
    let line = stderr.trim();
    assert_eq!(line.lines().count(), 1, "not one line: {stderr:?}");
    assert!(
        line.contains(&format!("{test}.toml")),
        "no file name: {line}"
    );
    assert_eq!(std::fs::read(&out).unwrap(), PREVIOUS, "output changed");
    let leftovers: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().contains(".tmp"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
    line.to_string()
}

fn refuse(test: &str, scene: &str, args: &[&str]) -> String {
    refuse_with(test, scene.as_bytes(), &[], args)
}

/// Asserts `line` holds every one of `words`.
fn says(line: &str, words: &[&str]) {
    for w in words {
        assert!(line.contains(w), "{w:?} missing from: {line}");
    }
}

#[test]
fn good_scene_renders_and_replaces_the_output() {
    // The control: the same harness with a good scene writes a real PNG.
    let dir = scratch("good_scene");
    let scene = dir.join("good.toml");
    std::fs::write(&scene, GOOD).unwrap();
    let out = dir.join("out.png");
    std::fs::write(&out, PREVIOUS).unwrap();
    let run = Command::new(BIN)
        .env("LP_NUM_THREADS", "2")
        .args(["--validation", "render"])
        .arg(&scene)
        .arg("-o")
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(run.status.code(), Some(0), "{run:?}");
    let img = image::open(&out).expect("a PNG").to_rgba8();
    assert_eq!(img.dimensions(), (32, 32));
}

#[test]
fn malformed_toml_names_the_line_and_the_expected_tokens() {
    let line = refuse("malformed", &with("[camera]", "[camera"), &[]);
    says(
        &line,
        &["malformed.toml:4:", "(syntax)", "expected `.`, `]`"],
    );
}

#[test]
fn unknown_top_level_key_lists_the_sections() {
    let line = refuse("unknown_top", &format!("bogus = 1\n{GOOD}"), &[]);
    says(
        &line,
        &[
            "unknown_top.toml:1:",
            "bogus",
            "unknown field",
            "`image`, `camera`, `lights`, `materials`, `objects`",
        ],
    );
}

#[test]
fn unknown_key_in_the_tagged_camera_table_names_the_key_and_its_line() {
    let line = refuse(
        "unknown_camera_key",
        &with("distance = 2.6\n", "distance = 2.6\nzoom = 3\n"),
        &[],
    );
    says(
        &line,
        &[
            "unknown_camera_key.toml:8: camera.zoom:",
            "`elevation_deg`, `azimuth_deg`, `distance`, `target`, `fov_deg`",
        ],
    );
}

#[test]
fn unknown_key_in_a_generator_names_the_key() {
    let line = refuse(
        "unknown_generator_key",
        &with("rows = 8 }", "rows = 8, foo = 1 }"),
        &[],
    );
    says(
        &line,
        &[
            "unknown_generator_key.toml:15: materials.m.height.foo:",
            "`size`, `columns`, `rows`, `mortar`, `bevel`",
        ],
    );
}

#[test]
fn unknown_key_in_a_surface_names_the_key() {
    let line = refuse(
        "unknown_surface_key",
        &with("size = [2.0, 2.0] }", "size = [2.0, 2.0], bar = 1 }"),
        &[],
    );
    says(
        &line,
        &[
            "unknown_surface_key.toml:19: objects[0].surface.bar:",
            "`size`, `tile`, `mirror_u`",
        ],
    );
}

#[test]
fn wrong_type_names_the_key_and_the_expected_type() {
    let line = refuse(
        "wrong_type",
        &with("height_scale = 0.04", "height_scale = \"big\""),
        &[],
    );
    says(
        &line,
        &[
            "wrong_type.toml:16: materials.m.height_scale:",
            "string \"big\"",
            "expected f64",
        ],
    );
}

#[test]
fn wrong_type_inside_a_tagged_enum_still_names_the_key() {
    let line = refuse(
        "wrong_type_tagged",
        &with("columns = 4", "columns = \"four\""),
        &[],
    );
    says(
        &line,
        &[
            "wrong_type_tagged.toml:15: materials.m.height.columns:",
            "expected u32",
        ],
    );
}

#[test]
fn nan_is_refused_as_not_finite() {
    let line = refuse(
        "nan_value",
        &with("height_scale = 0.04", "height_scale = nan"),
        &[],
    );
    says(
        &line,
        &[
            "nan_value.toml:16: materials.m.height_scale:",
            "NaN",
            "must be finite",
        ],
    );
}

#[test]
fn inf_is_refused_as_not_finite() {
    let line = refuse("inf_value", &with("distance = 2.6", "distance = inf"), &[]);
    says(
        &line,
        &[
            "inf_value.toml:7: camera.distance:",
            "inf",
            "must be finite and > 0",
        ],
    );
}

#[test]
fn negative_height_scale_is_refused() {
    let line = refuse(
        "negative_height_scale",
        &with("height_scale = 0.04", "height_scale = -0.5"),
        &[],
    );
    says(
        &line,
        &[
            "negative_height_scale.toml:16: materials.m.height_scale:",
            "-0.5",
            ">= 0",
        ],
    );
}

#[test]
fn z0_out_of_range_quotes_the_range() {
    let line = refuse(
        "z0_range",
        &with("height_scale = 0.04\n", "height_scale = 0.04\nz0 = 1.5\n"),
        &[],
    );
    says(
        &line,
        &["z0_range.toml:17: materials.m.z0:", "1.5", "0..=1"],
    );
}

#[test]
fn empty_objects_list_is_refused() {
    let scene = format!(
        "objects = []\n{}",
        &GOOD[..GOOD.find("[[objects]]").unwrap()]
    );
    let line = refuse("empty_objects", &scene, &[]);
    says(
        &line,
        &[
            "empty_objects.toml:1: objects:",
            "add at least one [[objects]]",
        ],
    );
}

#[test]
fn zero_size_flag_names_the_flag_and_the_range() {
    let line = refuse("zero_size_flag", GOOD, &["--size", "0x0"]);
    says(&line, &["zero_size_flag.toml: --size 0x0:", "1..=16384"]);
}

#[test]
fn zero_size_in_the_scene_names_the_key_and_line() {
    let line = refuse(
        "zero_size_scene",
        &with("size = [32, 32]", "size = [0, 0]"),
        &[],
    );
    says(
        &line,
        &["zero_size_scene.toml:2: image.size:", "0x0", "1..=16384"],
    );
}

#[test]
fn oversized_flag_is_refused_before_the_device() {
    let line = refuse("oversized_flag", GOOD, &["--size", "20000x20000"]);
    says(&line, &["--size 20000x20000", "1..=16384"]);
    // The scene limit answered, not the device check.
    assert!(!line.contains("device"), "{line}");
}

#[test]
fn size_above_the_device_limit_is_refused() {
    let info = Command::new(BIN)
        .env("LP_NUM_THREADS", "2")
        .args(["info", "--json"])
        .output()
        .unwrap();
    assert!(info.status.success(), "{info:?}");
    let json: serde_json::Value = serde_json::from_slice(&info.stdout).unwrap();
    let max = json["max_image_dimension_2d"].as_u64().unwrap() as u32;
    let scene_max = asperity::scene::desc::MAX_IMAGE_SIDE;
    if max < scene_max {
        let size = format!("{}x1", max + 1);
        let line = refuse("above_device", GOOD, &["--size", &size]);
        says(
            &line,
            &[
                "image.size",
                &format!("this device allows at most {max} on a side"),
            ],
        );
    } else {
        // lavapipe allows 16384, the scene limit: no size passes the scene
        // and fails the device, so the scene limit covers this case.
        let line = refuse(
            "above_device",
            &with("size = [32, 32]", &format!("size = [{}, 1]", scene_max + 1)),
            &[],
        );
        says(
            &line,
            &[
                "above_device.toml:2: image.size:",
                &format!("1..={scene_max}"),
            ],
        );
    }
}

/// The scene with its generator replaced by `height_map = "NAME"`.
fn with_height_map(name: &str) -> String {
    with(
        "height = { kind = \"bricks\", size = 64, columns = 4, rows = 8 }",
        &format!("height_map = \"{name}\""),
    )
}

#[test]
fn missing_height_map_names_the_key_and_the_file() {
    let line = refuse("missing_map", &with_height_map("nope.png"), &[]);
    says(
        &line,
        &[
            "missing_map.toml:15: materials.m.height_map:",
            "nope.png: file not found",
            "8- or 16-bit PNG",
        ],
    );
}

#[test]
fn truncated_png_is_not_readable() {
    let line = refuse_with(
        "truncated_png",
        with_height_map("cut.png").as_bytes(),
        &[("cut.png", &corpus("grey16-truncated.png"))],
        &[],
    );
    says(
        &line,
        &[
            "truncated_png.toml:15: materials.m.height_map:",
            "cut.png: not a readable PNG",
            "8- or 16-bit PNG",
        ],
    );
}

#[test]
fn text_named_png_is_not_an_image() {
    let line = refuse_with(
        "text_png",
        with_height_map("notes.png").as_bytes(),
        &[("notes.png", b"just some notes\n")],
        &[],
    );
    says(
        &line,
        &[
            "text_png.toml:15: materials.m.height_map:",
            "notes.png: not a readable PNG or JPEG (unrecognised file signature)",
            "8- or 16-bit PNG, grey, grey+alpha, RGB or RGBA",
        ],
    );
}

#[test]
fn unsupported_bit_depth_is_refused() {
    // IHDR bit depth 3: no PNG has it. (1-, 2- and 4-bit grey and palette
    // maps are accepted, expanded to 8 bits; see the corpus test.)
    let line = refuse_with(
        "bit_depth",
        with_height_map("depth3.png").as_bytes(),
        &[("depth3.png", &corpus("bitdepth3.png"))],
        &[],
    );
    says(
        &line,
        &[
            "bit_depth.toml:15: materials.m.height_map:",
            "Invalid bit depth 3",
            "8- or 16-bit PNG",
        ],
    );
}

#[test]
fn greyscale_normal_map_is_an_unsupported_format() {
    let line = refuse_with(
        "grey_normal_map",
        with(
            "height_scale = 0.04\n",
            "height_scale = 0.04\nnormal_map = \"n.png\"\n",
        )
        .as_bytes(),
        &[("n.png", &corpus("grey16-3x2.png"))],
        &[],
    );
    says(
        &line,
        &[
            "grey_normal_map.toml:17: materials.m.normal_map:",
            "unsupported pixel format",
            "allowed: 8- or 16-bit RGB or RGBA PNG",
        ],
    );
}

#[test]
fn unknown_technique_in_the_scene_lists_the_techniques() {
    let line = refuse(
        "unknown_technique",
        &with("technique = \"normal\"", "technique = \"warp-drive\""),
        &[],
    );
    says(
        &line,
        &[
            "unknown_technique.toml:14: materials.m.technique:",
            "'warp-drive'",
            "allowed: auto, vertex-lit, pixel-lit, bump, normal, parallax, parallax-offset-limited, steep-parallax, pom, relief",
        ],
    );
}

#[test]
fn unknown_technique_flag_lists_the_techniques() {
    let line = refuse("technique_flag", GOOD, &["--technique", "warp-drive"]);
    says(
        &line,
        &[
            "--technique warp-drive",
            "allowed: auto, vertex-lit, pixel-lit, bump, normal, parallax, parallax-offset-limited, steep-parallax, pom, relief",
        ],
    );
}

#[test]
fn unknown_key_in_set_lists_what_may_be_set() {
    let line = refuse("set_unknown", GOOD, &["--set", "lens.zoom=2"]);
    says(
        &line,
        &[
            "--set lens.zoom=2",
            "unknown key 'lens'",
            "vertex-lit, pixel-lit, bump, normal",
            "image, camera, lights, materials, objects",
        ],
    );
    let line = refuse("set_unknown_field", GOOD, &["--set", "camera.zoom=3"]);
    says(
        &line,
        &["--set camera.zoom=3 (camera.zoom)", "`elevation_deg`"],
    );
}

#[test]
fn unknown_tunable_in_set_says_what_is_allowed() {
    let line = refuse("set_tunable", GOOD, &["--set", "normal.foo=1"]);
    says(
        &line,
        &[
            "--set normal.foo=1 (materials.m.params.normal.foo)",
            "'normal' has no tunables; allowed: none",
        ],
    );
}

#[test]
fn set_without_equals_shows_the_form() {
    let line = refuse("set_no_equals", GOOD, &["--set", "height_scale"]);
    says(&line, &["--set height_scale:", "expected KEY=VALUE"]);
}

#[test]
fn bad_value_from_set_names_the_set_not_the_file_line() {
    let line = refuse("set_nan", GOOD, &["--set", "height_scale=nan"]);
    says(
        &line,
        &[
            "set_nan.toml: --set height_scale=nan (materials.m.height_scale):",
            "must be finite",
        ],
    );
}

#[test]
fn generator_of_a_million_texels_a_side_is_refused_with_the_estimate() {
    let line = refuse(
        "huge_generator",
        &with("size = 64, columns", "size = 1000000, columns"),
        &[],
    );
    says(
        &line,
        &[
            "huge_generator.toml:15: materials.m.height:",
            "size[0] (width)` = 1000000",
            "1..=8192",
            // 10^12 texels of 2 bytes.
            "about 2000000000000 bytes",
            "512 MiB",
        ],
    );
}

#[test]
fn million_objects_are_refused_before_reading_the_file() {
    // 12 bytes an object: 12 MB, refused from the file's size alone.
    let scene = format!("{GOOD}{}", "[[objects]]\n".repeat(1_000_000));
    let start = std::time::Instant::now();
    let line = refuse("million_objects", &scene, &[]);
    says(
        &line,
        &[
            "million_objects.toml: (file):",
            &format!("{} bytes", scene.len()),
            "limited to 4194304 bytes",
        ],
    );
    assert!(start.elapsed().as_secs() < 10, "{:?}", start.elapsed());
}

#[test]
fn too_many_objects_are_counted_before_parsing() {
    let object = "[[objects]]\nsurface = { kind = \"sphere\", radius = 1.0 }\nmaterial = \"m\"\n";
    let scene = format!("{GOOD}{}", object.repeat(4999));
    let line = refuse("many_objects", &scene, &[]);
    // GOOD's object is the first; the 1025th header is appended number
    // 1024, on line 21 + 1023 * 3.
    says(
        &line,
        &[
            &format!("many_objects.toml:{}: objects:", 21 + 1023 * 3),
            "5000 [[objects]] tables",
            "at most 1024",
        ],
    );
}

#[test]
fn absurd_mesh_density_is_refused_with_the_triangle_count() {
    let line = refuse(
        "dense_mesh",
        &with(
            "material = \"m\"\n",
            "material = \"m\"\ndensity = [1000000, 1000000]\n",
        ),
        &[],
    );
    says(
        &line,
        &[
            "dense_mesh.toml:21: objects[0].density:",
            "2000000000000 triangles",
            "at most 16777216 triangles",
        ],
    );
}

#[test]
fn missing_scene_file_is_bad_input() {
    let dir = scratch("missing_scene");
    let out = dir.join("out.png");
    std::fs::write(&out, PREVIOUS).unwrap();
    let run = Command::new(BIN)
        .args(["--validation", "render"])
        .arg(dir.join("absent.toml"))
        .arg("-o")
        .arg(&out)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(2), "{stderr}");
    assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
    says(
        stderr.trim(),
        &["absent.toml: (file): cannot read scene", "TOML scene file"],
    );
    assert_eq!(std::fs::read(&out).unwrap(), PREVIOUS);
}

/// A FIFO at `dir/name`, made with mkfifo(1).
fn fifo(dir: &Path, name: &str) -> PathBuf {
    let p = dir.join(name);
    let ok = Command::new("mkfifo").arg(&p).status().unwrap().success();
    assert!(ok, "mkfifo {}", p.display());
    p
}

#[test]
fn fifo_height_map_is_refused_without_blocking() {
    let aux = scratch("fifo_map_aux");
    let pipe = fifo(&aux, "pipe.png");
    let start = std::time::Instant::now();
    let line = refuse(
        "fifo_map",
        &with_height_map(&pipe.display().to_string()),
        &[],
    );
    says(
        &line,
        &[
            "fifo_map.toml:15: materials.m.height_map:",
            "pipe.png: is a FIFO, not a regular file",
        ],
    );
    assert!(start.elapsed().as_secs() < 10, "{:?}", start.elapsed());
}

#[test]
fn device_height_map_is_refused_before_reading() {
    let line = refuse("dev_zero_map", &with_height_map("/dev/zero"), &[]);
    says(
        &line,
        &[
            "dev_zero_map.toml:15: materials.m.height_map:",
            "/dev/zero: is a character device, not a regular file",
        ],
    );
}

#[test]
fn sparse_3gb_height_map_is_refused_from_its_size() {
    let aux = scratch("sparse_map_aux");
    let big = aux.join("big.png");
    std::fs::File::create(&big)
        .unwrap()
        .set_len(3 << 30)
        .unwrap();
    let start = std::time::Instant::now();
    let line = refuse(
        "sparse_map",
        &with_height_map(&big.display().to_string()),
        &[],
    );
    says(
        &line,
        &[
            "sparse_map.toml:15: materials.m.height_map:",
            "big.png: 3221225472 bytes; this input is limited to 536870912 bytes",
            "ASPERITY_MAX_INPUT_BYTES",
        ],
    );
    assert!(start.elapsed().as_secs() < 10, "{:?}", start.elapsed());
    assert_eq!(std::fs::metadata(&big).unwrap().len(), 3 << 30);
}

#[test]
fn directory_albedo_map_is_refused() {
    let aux = scratch("dir_albedo_aux");
    let scene = with(
        "height_scale = 0.04\n",
        &format!("height_scale = 0.04\nalbedo_map = \"{}\"\n", aux.display()),
    );
    let line = refuse("dir_albedo", &scene, &[]);
    says(
        &line,
        &[
            "dir_albedo.toml:17: materials.m.albedo_map:",
            "is a directory, not a regular file",
        ],
    );
}

#[test]
fn fifo_scene_and_fifo_sweep_are_refused_without_blocking() {
    let dir = scratch("fifo_inputs");
    let scene = fifo(&dir, "scene.toml");
    let sweep = fifo(&dir, "sweep.toml");
    let out = dir.join("out.png");
    std::fs::write(&out, PREVIOUS).unwrap();
    let runs = [
        (
            vec!["render".into(), scene.clone(), "-o".into(), out.clone()],
            "scene.toml: (file): cannot read scene (is a FIFO, not a regular file)",
        ),
        (
            vec![
                "bench".into(),
                sweep.clone(),
                "-o".into(),
                dir.join("b"),
                "--list".into(),
            ],
            "sweep.toml: (file): cannot read: is a FIFO, not a regular file",
        ),
    ];
    for (args, expect) in runs {
        let start = std::time::Instant::now();
        let run = Command::new(BIN).args(&args).output().unwrap();
        let stderr = String::from_utf8_lossy(&run.stderr);
        assert_eq!(run.status.code(), Some(2), "{stderr}");
        assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
        says(stderr.trim(), &[expect]);
        assert!(start.elapsed().as_secs() < 10, "{:?}", start.elapsed());
    }
    assert_eq!(std::fs::read(&out).unwrap(), PREVIOUS);
    assert!(!dir.join("b").exists());
}

/// Runs the binary with `args` and checks exit code 2 and one stderr line
/// with no panic and no OS error said twice; returns the line.
fn refuse_cli(args: &[&std::ffi::OsStr]) -> String {
    let run = Command::new(BIN)
        .env("LP_NUM_THREADS", "2")
        .args(args)
        .output()
        .expect("the binary runs");
    let stderr = String::from_utf8_lossy(&run.stderr).into_owned();
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert_eq!(run.status.code(), Some(2), "stderr: {stderr}");
    let line = stderr.trim();
    assert_eq!(line.lines().count(), 1, "not one line: {stderr:?}");
    assert!(line.matches("os error").count() <= 1, "{line}");
    line.to_string()
}

/// A 4x4 8-bit grey PNG height map.
fn tiny_png() -> Vec<u8> {
    let img = image::GrayImage::from_fn(4, 4, |x, y| image::Luma([(x * 40 + y * 20) as u8]));
    let mut bytes = Vec::new();
    img.write_to(
        &mut std::io::Cursor::new(&mut bytes),
        image::ImageFormat::Png,
    )
    .unwrap();
    bytes
}

#[test]
fn outputs_naming_the_scene_or_its_map_are_refused_and_inputs_unchanged() {
    let dir = scratch("output_is_input");
    let scene = dir.join("s.toml");
    let text = with_height_map("h.png");
    std::fs::write(&scene, &text).unwrap();
    let map = dir.join("h.png");
    let png = tiny_png();
    std::fs::write(&map, &png).unwrap();
    let link = dir.join("link.png");
    std::os::unix::fs::symlink(&map, &link).unwrap();
    let hard = dir.join("hard.toml");
    std::fs::hard_link(&scene, &hard).unwrap();
    let o = |p: &Path| p.as_os_str().to_owned();
    for (args, input) in [
        (
            vec![o("render".as_ref()), o(&scene), o("-o".as_ref()), o(&scene)],
            "s.toml",
        ),
        (
            vec![o("render".as_ref()), o(&scene), o("-o".as_ref()), o(&map)],
            "h.png",
        ),
        (
            vec![o("render".as_ref()), o(&scene), o("-o".as_ref()), o(&link)],
            "h.png",
        ),
        (
            vec![o("render".as_ref()), o(&scene), o("-o".as_ref()), o(&hard)],
            "s.toml",
        ),
        (
            vec![
                o("reference".as_ref()),
                o(&scene),
                o("-o".as_ref()),
                o(&map),
            ],
            "h.png",
        ),
        (
            vec![
                o("vdm".as_ref()),
                o("build".as_ref()),
                o(&map),
                o("-o".as_ref()),
                o(&map),
            ],
            "h.png",
        ),
    ] {
        let args: Vec<&std::ffi::OsStr> = args.iter().map(|a| a.as_os_str()).collect();
        let line = refuse_cli(&args);
        says(
            &line,
            &[
                "is an input of this command",
                input,
                "choose another output",
            ],
        );
    }
    assert_eq!(std::fs::read_to_string(&scene).unwrap(), text);
    assert_eq!(std::fs::read(&map).unwrap(), png);
}

#[test]
fn reference_with_a_bad_gbuffer_folder_leaves_the_previous_output() {
    let dir = scratch("gbuffer_file");
    let scene = dir.join("s.toml");
    std::fs::write(&scene, GOOD).unwrap();
    let out = dir.join("r.png");
    std::fs::write(&out, PREVIOUS).unwrap();
    let file = dir.join("not-a-dir");
    std::fs::write(&file, b"x").unwrap();
    let line = refuse_cli(&[
        "reference".as_ref(),
        scene.as_os_str(),
        "-o".as_ref(),
        out.as_os_str(),
        "--gbuffer".as_ref(),
        file.as_os_str(),
    ]);
    says(&line, &["not-a-dir: is a file; expected a folder"]);
    assert_eq!(std::fs::read(&out).unwrap(), PREVIOUS);
    assert_eq!(std::fs::read(&file).unwrap(), b"x");
}

#[test]
fn unwritable_outputs_name_the_path_and_the_reason_once() {
    let dir = scratch("unwritable");
    let scene = dir.join("s.toml");
    std::fs::write(&scene, GOOD).unwrap();
    let file = dir.join("plain");
    std::fs::write(&file, b"x").unwrap();
    let sub = dir.join("sub");
    std::fs::create_dir(&sub).unwrap();
    let long = dir.join(format!("{}.png", "n".repeat(250)));
    for (out, reason) in [
        (file.join("x.png"), "plain is not a folder"),
        (sub.clone(), "sub: is a folder; expected a file name"),
        (
            PathBuf::from("."),
            ".: names a folder; expected a file name",
        ),
        (
            PathBuf::from(format!("{}/", sub.display())),
            "names a folder",
        ),
        (
            long,
            "file name of 254 bytes is too long; at most 240 bytes",
        ),
    ] {
        let line = refuse_cli(&[
            "render".as_ref(),
            scene.as_os_str(),
            "-o".as_ref(),
            out.as_os_str(),
        ]);
        says(&line, &[reason]);
    }
    assert_eq!(std::fs::read(&file).unwrap(), b"x");
    assert_eq!(std::fs::read_dir(&sub).unwrap().count(), 0);
}

#[test]
fn bench_output_folder_must_not_be_the_sweep_file() {
    // The shipped sweep itself: refused before anything is written.
    let sweep = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/sweeps/tradeoff.toml");
    let text = std::fs::read(&sweep).unwrap();
    let line = refuse_cli(&[
        "bench".as_ref(),
        sweep.as_os_str(),
        "-o".as_ref(),
        sweep.as_os_str(),
        "--list".as_ref(),
    ]);
    says(&line, &["tradeoff.toml: is a file; expected a folder"]);
    assert_eq!(std::fs::read(&sweep).unwrap(), text);
}

#[test]
fn argument_errors_are_one_line_and_frames_are_capped() {
    let dir = scratch("clap_errors");
    let scene = dir.join("s.toml");
    std::fs::write(&scene, GOOD).unwrap();
    let out = dir.join("out.png");
    std::fs::write(&out, PREVIOUS).unwrap();
    let s = scene.as_os_str();
    let o = out.as_os_str();
    for (args, words) in [
        (
            vec![
                "render".as_ref(),
                s,
                "-o".as_ref(),
                o,
                "--size".as_ref(),
                "-1x5".as_ref(),
            ],
            "error: ",
        ),
        (
            vec![
                "render".as_ref(),
                s,
                "-o".as_ref(),
                o,
                "--frames".as_ref(),
                "-1".as_ref(),
            ],
            "'-1'",
        ),
        (
            vec![
                "render".as_ref(),
                s,
                "-o".as_ref(),
                o,
                "--frames".as_ref(),
                "1001".as_ref(),
            ],
            "1001 is not in 0..=1000",
        ),
        (
            vec![
                "render".as_ref(),
                s,
                "-o".as_ref(),
                o,
                "--frames".as_ref(),
                "4294967295".as_ref(),
            ],
            "--frames",
        ),
        (
            vec!["render".as_ref(), s, "-o".as_ref(), "".as_ref()],
            "--output",
        ),
        (
            vec!["render".as_ref(), s, "--no-such-flag".as_ref()],
            "--no-such-flag",
        ),
    ] {
        let line = refuse_cli(&args);
        says(&line, &["error: ", words]);
    }
    assert_eq!(std::fs::read(&out).unwrap(), PREVIOUS);
}

#[test]
fn extra_elements_of_fixed_length_arrays_are_refused_in_files_as_in_set() {
    for (test, from, to, key) in [
        (
            "long_size",
            "size = [32, 32]",
            "size = [32, 32, 32]",
            "long_size.toml:2: image.size",
        ),
        (
            "long_albedo",
            "height_scale = 0.04\n",
            "height_scale = 0.04\nalbedo = [0.5, 0.5, 0.5, 0.5, 0.5]\n",
            "long_albedo.toml:17: materials.m.albedo",
        ),
        (
            "long_plane",
            "size = [2.0, 2.0] }",
            "size = [2.0, 2.0, 2.0] }",
            "long_plane.toml:19: objects[0].surface.size",
        ),
    ] {
        let line = refuse(test, &with(from, to), &[]);
        says(&line, &[key, "invalid length"]);
    }
}

/// Runs `command` (`render` or `reference`) on `scene` and returns the PNG
/// it wrote, asserting exit code 0.
fn written(test: &str, command: &str, scene: &str) -> Vec<u8> {
    let dir = scratch(test);
    let path = dir.join(format!("{test}.toml"));
    std::fs::write(&path, scene).unwrap();
    let out = dir.join("out.png");
    let run = Command::new(BIN)
        .env("LP_NUM_THREADS", "2")
        .args(["--validation", command])
        .arg(&path)
        .arg("-o")
        .arg(&out)
        .args(if command == "reference" {
            &["--no-cache"][..]
        } else {
            &[]
        })
        .output()
        .unwrap();
    assert_eq!(run.status.code(), Some(0), "{test}: {run:?}");
    std::fs::read(&out).unwrap()
}

const DIRECTION: &str = "direction = [0.5, 0.8, 0.3]";

#[test]
fn light_direction_whose_square_overflows_lights_as_its_unit_vector() {
    // |d|^2 = 1e310 overflows f64: normalised naively it was 0, and 65 % of
    // the pixels came out black. Scaled first, it is the unit vector.
    for command in ["render", "reference"] {
        let huge = written(
            &format!("huge_direction_{command}"),
            command,
            &with(DIRECTION, "direction = [1e155, 1e154, 1e-300]"),
        );
        let unit = written(
            &format!("unit_direction_{command}"),
            command,
            &with(DIRECTION, "direction = [1.0, 0.1, 0.0]"),
        );
        assert!(huge == unit, "{command}: the images differ");
    }
}

#[test]
fn point_light_beyond_the_f32_range_is_refused() {
    let line = refuse(
        "far_point_light",
        &with(
            "kind = \"directional\"\ndirection = [0.5, 0.8, 0.3]",
            "kind = \"point\"\nposition = [1e308, 1, 0]",
        ),
        &[],
    );
    says(
        &line,
        &[
            "far_point_light.toml:11: lights[0].position: 1e308",
            "-1e18..=1e18 (f32 on the GPU)",
        ],
    );
}

#[test]
fn up_vector_whose_square_overflows_orients_the_camera_as_its_unit_vector() {
    // The GPU showed background and the truth one flat colour.
    let camera = "kind = \"orbit\"\nelevation_deg = 45\ndistance = 2.6";
    let look_at = |up: &str| {
        with(
            camera,
            &format!("kind = \"look-at\"\neye = [0, 1.8, 1.8]\ntarget = [0, 0, 0]\nup = {up}"),
        )
    };
    for command in ["render", "reference"] {
        let huge = written(
            &format!("huge_up_{command}"),
            command,
            &look_at("[0, 1e155, 0]"),
        );
        let tiny = written(
            &format!("tiny_up_{command}"),
            command,
            &look_at("[0, 1e-300, 0]"),
        );
        let unit = written(
            &format!("unit_up_{command}"),
            command,
            &look_at("[0, 1, 0]"),
        );
        assert!(huge == unit && tiny == unit, "{command}: the images differ");
    }
}

#[test]
fn height_scale_beyond_the_f32_range_is_refused() {
    let line = refuse(
        "huge_height_scale",
        &with("height_scale = 0.04", "height_scale = 1e39"),
        &[],
    );
    says(
        &line,
        &[
            "huge_height_scale.toml:16: materials.m.height_scale: 1e39",
            "1e-18..=1e18 (f32 on the GPU)",
        ],
    );
}

#[test]
fn plane_size_beyond_the_f32_range_is_refused() {
    let line = refuse(
        "huge_plane",
        &with("size = [2.0, 2.0] }", "size = [1e39, 1e39] }"),
        &[],
    );
    says(
        &line,
        &[
            "huge_plane.toml:19: objects[0].surface: plane.size[0] = 1e39",
            "1e-18..=1e18 (f32 on the GPU)",
        ],
    );
}

#[test]
fn vanishing_plane_is_refused_alike_by_render_and_reference() {
    // render drew a blank image with exit 0; reference exited 2 naming no file.
    let scene = with("size = [2.0, 2.0] }", "size = [2.0, 1e-300] }");
    let mut lines = Vec::new();
    for command in ["render", "reference"] {
        let line = refuse_as(command, "vanishing_plane", scene.as_bytes(), &[], &[]);
        says(
            &line,
            &[
                "vanishing_plane.toml:19: objects[0].surface: plane.size[1] = 1e-300",
                "1e-18..=1e18 (f32 on the GPU)",
            ],
        );
        lines.push(line);
    }
    assert_eq!(lines[0], lines[1]);
}

#[test]
fn object_scaled_out_of_the_f32_range_is_refused() {
    // Each length is in range; scaled, the plane would vanish in f32.
    let line = refuse(
        "scaled_away",
        &with(
            "material = \"m\"",
            "material = \"m\"\ntransform = { scale = 1e-17 }",
        ),
        &[],
    );
    says(
        &line,
        &[
            "scaled_away.toml:21: objects[0].transform.scale: scale 1e-17 makes material 'm' height_scale",
            "1e-18..=1e18",
        ],
    );
}

/// tess-displacement's error mode bounds evenly spaced segments: with
/// `spacing = "fractional_odd"` it is refused, naming the key and the
/// spacings that work.
#[test]
fn error_mode_with_fractional_odd_spacing_is_refused() {
    let line = refuse(
        "error_odd",
        GOOD,
        &[
            "--technique",
            "tess-displacement",
            "--set",
            "materials.m.params.tess-displacement.mode=\"error\"",
            "--set",
            "materials.m.params.tess-displacement.spacing=\"fractional_odd\"",
        ],
    );
    says(
        &line,
        &[
            "materials.m.params.tess-displacement.spacing",
            "'equal' or 'fractional_even'",
        ],
    );
}
