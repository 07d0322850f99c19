//! The resource budget (`asperity::budget`), through the binary: small
//! inputs that would take gigabytes or minutes are refused before anything
//! large is read or built, in one line (exit 2) naming the largest items,
//! the estimate and the limit, with the child's peak RSS (`wait4`) and time
//! measured; and the cost model is checked against what a run really takes.

mod support;

use asperity::budget::{Estimate, Work};
use std::ffi::OsStr;
use std::path::PathBuf;
use support::child::run;

const PREVIOUS: &[u8] = support::PREVIOUS_OUTPUT;
const GOOD: &str = support::SMALL_SCENE;

fn scratch(test: &str) -> PathBuf {
    support::scratch(&format!("budget/{test}"))
}

/// Writes `scene` (and `files`) to a scratch folder, runs `command` on it
/// with `-o out.png` and `args` under `env`, and checks the refusal: exit
/// 2, one stderr line naming the scene file, no panic, the previous output
/// unchanged, peak RSS under `max_rss_mib` and under 10 s. Returns the line.
fn refused(
    test: &str,
    command: &str,
    scene: &str,
    files: &[(&str, &[u8])],
    args: &[&str],
    env: &[(&str, &str)],
    max_rss_mib: i64,
) -> String {
    let dir = scratch(test);
    let scene_path = dir.join(format!("{test}.toml"));
    std::fs::write(&scene_path, scene).unwrap();
    for (name, bytes) in files {
        std::fs::write(dir.join(name), bytes).unwrap();
    }
    let out = dir.join("out.png");
    std::fs::write(&out, PREVIOUS).unwrap();
    let mut all: Vec<&OsStr> = vec![
        OsStr::new("--validation"),
        OsStr::new(command),
        scene_path.as_os_str(),
    ];
    if command != "accuracy" {
        all.extend([OsStr::new("-o"), out.as_os_str()]);
    }
    all.extend(args.iter().map(OsStr::new));
    let r = run(&all, env);
    assert!(!r.stderr.contains("panicked"), "{}", r.stderr);
    assert_eq!(
        r.code,
        Some(2),
        "stderr: {}\nstdout: {}",
        r.stderr,
        r.stdout
    );
    let line = r.stderr.trim();
    assert_eq!(line.lines().count(), 1, "not one line: {:?}", r.stderr);
    assert!(line.contains(&format!("{test}.toml")), "{line}");
    assert_eq!(std::fs::read(&out).unwrap(), PREVIOUS, "output changed");
    assert!(
        r.max_rss_kib < max_rss_mib * 1024,
        "peak RSS {} KiB over {max_rss_mib} MiB",
        r.max_rss_kib
    );
    assert!(r.seconds < 10.0, "{} s", r.seconds);
    line.to_string()
}

fn says(line: &str, words: &[&str]) {
    for w in words {
        assert!(line.contains(w), "{w:?} missing from: {line}");
    }
}

const LIMIT_8G: &[(&str, &str)] = &[("ASPERITY_MEMORY_LIMIT", "8G")];

#[test]
fn a_16384_squared_truth_is_refused_from_the_estimate() {
    // It aborted with SIGABRT after 81 s at about 205 B a pixel before.
    let line = refused(
        "truth_16k",
        "reference",
        GOOD,
        &[],
        &["--size", "16384x16384", "--no-cache"],
        LIMIT_8G,
        64,
    );
    says(
        &line,
        &[
            // 16384^2 pixels of 232 bytes.
            "ground truth 16384x16384: 58 GiB",
            "over the budget of 8 GiB (ASPERITY_MEMORY_LIMIT=8G)",
        ],
    );
}

#[test]
fn a_frame_over_the_devices_largest_allocation_is_refused_by_the_plan() {
    // Within a generous memory budget the device's own limit still holds:
    // the RGBA32F colour target of 16384^2 is 4 GiB, lavapipe allocates at
    // most 2 GiB at once (it exceeded the validation layer's limit and ran
    // out of memory before).
    let line = refused(
        "frame_16k",
        "render",
        GOOD,
        &[],
        &["--size", "16384x16384"],
        &[("ASPERITY_MEMORY_LIMIT", "64G")],
        512,
    );
    says(
        &line,
        &[
            "image.size: 16384x16384: the colour target (RGBA32F) needs 4 GiB",
            "over this device's largest allocation of 2 GiB (maxMemoryAllocationSize)",
            "at most about 11585x11585 pixels fit",
        ],
    );
}

#[test]
fn many_large_generators_are_counted_together() {
    // 24 materials, each an 8192^2 generator within its own limit: it ran
    // out of memory after 154 s before.
    let mut scene = GOOD.replace(
        "[[objects]]\nsurface = { kind = \"plane\", size = [2.0, 2.0] }\nmaterial = \"m\"\n",
        "",
    );
    for i in 0..24 {
        scene.push_str(&format!(
            "[materials.m{i}]\ntechnique = \"normal\"\nheight = {{ kind = \"bricks\", size = 8192, columns = 4, rows = 8 }}\n\n\
             [[objects]]\nsurface = {{ kind = \"plane\", size = [2.0, 2.0] }}\nmaterial = \"m{i}\"\n\n"
        ));
    }
    let line = refused("generators", "render", &scene, &[], &[], LIMIT_8G, 64);
    // 8192^2 texels of 2 (the generator) + 24 bytes resident: 1.625 GiB each.
    says(
        &line,
        &[
            "needs about 39 GiB of memory",
            "materials.m0.height: 8192x8192 generated: 1.625 GiB",
            "over the budget of 8 GiB",
        ],
    );
}

#[test]
fn dense_objects_are_counted_together() {
    let object = "[[objects]]\nsurface = { kind = \"plane\", size = [2.0, 2.0] }\nmaterial = \"m\"\ndensity = [2048, 4096]\n";
    let scene = GOOD
        .replace(
            "[[objects]]\nsurface = { kind = \"plane\", size = [2.0, 2.0] }\nmaterial = \"m\"\n",
            &object.repeat(12),
        )
        .replace("technique = \"normal\"", "technique = \"vertex-lit\"");
    let line = refused("meshes", "render", &scene, &[], &[], LIMIT_8G, 64);
    // 16777216 triangles of 160 bytes: 2.5 GiB an object, 30 GiB in all.
    says(
        &line,
        &[
            "needs about 30 GiB of memory",
            "objects[0]: mesh of 16777216 triangles: 2.500 GiB",
        ],
    );
}

/// CRC-32 (PNG's polynomial), for a hand-made header.
fn crc32(bytes: &[u8]) -> u32 {
    let mut c = !0u32;
    for b in bytes {
        c ^= u32::from(*b);
        for _ in 0..8 {
            c = if c & 1 != 0 {
                0xEDB8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
        }
    }
    !c
}

fn chunk(kind: &[u8; 4], data: &[u8]) -> Vec<u8> {
    let mut v = (data.len() as u32).to_be_bytes().to_vec();
    v.extend_from_slice(kind);
    v.extend_from_slice(data);
    let mut covered = kind.to_vec();
    covered.extend_from_slice(data);
    v.extend_from_slice(&crc32(&covered).to_be_bytes());
    v
}

/// A PNG whose header says `w x h`, 16-bit RGBA, followed by an IDAT that
/// cannot decode: anything that reads past the header fails otherwise.
fn header_only_png(w: u32, h: u32) -> Vec<u8> {
    let mut ihdr = w.to_be_bytes().to_vec();
    ihdr.extend_from_slice(&h.to_be_bytes());
    ihdr.extend_from_slice(&[16, 6, 0, 0, 0]);
    let mut png = b"\x89PNG\r\n\x1a\n".to_vec();
    png.extend(chunk(b"IHDR", &ihdr));
    png.extend(chunk(b"IDAT", b"not deflate data"));
    png.extend(chunk(b"IEND", b""));
    png
}

#[test]
fn a_16384_squared_rgba16_map_is_refused_from_its_header() {
    // A 2 MB file of this shape decoded to 4.2 GB before.
    let scene = GOOD.replace(
        "height = { kind = \"bricks\", size = 64, columns = 4, rows = 8 }",
        "height_map = \"bomb.png\"",
    );
    let png = header_only_png(16384, 16384);
    let line = refused(
        "png_bomb",
        "render",
        &scene,
        &[("bomb.png", &png)],
        &[],
        LIMIT_8G,
        64,
    );
    // The decoder's 8 bytes a texel, 16 for the samples and their copy, 24
    // resident: 48 bytes a texel.
    says(
        &line,
        &["materials.m.height_map: 16384x16384 16-bit x 4 channel(s): 12 GiB"],
    );
}

#[test]
fn a_shared_map_counts_once_per_material_that_loads_it() {
    // Twelve materials naming one 16-bit PNG each load it.
    let map = support::png16_bytes(&image::ImageBuffer::new(4096, 4096));
    let mut scene = GOOD.replace(
        "[[objects]]\nsurface = { kind = \"plane\", size = [2.0, 2.0] }\nmaterial = \"m\"\n",
        "",
    );
    for i in 0..12 {
        scene.push_str(&format!(
            "[materials.m{i}]\ntechnique = \"normal\"\nheight_map = \"shared.png\"\n\n\
             [[objects]]\nsurface = {{ kind = \"plane\", size = [2.0, 2.0] }}\nmaterial = \"m{i}\"\n\n"
        ));
    }
    let line = refused(
        "shared_map",
        "render",
        &scene,
        &[("shared.png", &map)],
        &[],
        &[("ASPERITY_MEMORY_LIMIT", "2G")],
        64,
    );
    // 4096^2 texels of 2 + 4 + 24 bytes: 480 MiB each, 5.6 GiB for twelve.
    says(
        &line,
        &[
            "needs about 5.6",
            "materials.m0.height_map: 4096x4096 16-bit x 1 channel(s): 480 MiB",
            "over the budget of 2 GiB (ASPERITY_MEMORY_LIMIT=2G)",
        ],
    );
}

#[test]
fn map_precompute_over_the_work_budget_is_refused_with_its_estimate() {
    // Three 8192^2 cobblestone generators: about 54 s each (800 ns a
    // texel), 161 s in all, within the memory budget.
    let mut scene = GOOD.replace(
        "[[objects]]\nsurface = { kind = \"plane\", size = [2.0, 2.0] }\nmaterial = \"m\"\n",
        "",
    );
    for i in 0..3 {
        scene.push_str(&format!(
            "[materials.c{i}]\ntechnique = \"normal\"\nheight = {{ kind = \"cobblestones\", size = 8192, seed = {i} }}\n\n\
             [[objects]]\nsurface = {{ kind = \"plane\", size = [2.0, 2.0] }}\nmaterial = \"c{i}\"\n\n"
        ));
    }
    let line = refused("cobbles", "render", &scene, &[], &[], LIMIT_8G, 64);
    says(
        &line,
        &[
            "precomputing its maps would take about 161 s",
            "materials.c0.height: 8192x8192 generated: 54 s",
            "over the work budget of 120 s (ASPERITY_WORK_LIMIT=SECONDS raises it)",
        ],
    );
}

#[test]
fn a_64_wave_sine_at_8192_is_estimated_in_seconds_not_minutes() {
    // It took 261 s for a 64x64 frame before the generator became separable
    // (12 s now, most of it the 8192^2 map's own cost).
    let waves: Vec<String> = (1..=64)
        .map(|i| format!("{{ u = {i}, v = {}, amplitude = 0.01 }}", i % 7))
        .collect();
    let dir = scratch("sine");
    let scene = GOOD.replace(
        "height = { kind = \"bricks\", size = 64, columns = 4, rows = 8 }",
        &format!(
            "height = {{ kind = \"sine\", size = 8192, waves = [{}] }}",
            waves.join(", ")
        ),
    );
    let path = dir.join("sine.toml");
    std::fs::write(&path, scene).unwrap();
    let loaded =
        asperity::scene::desc::SceneDesc::load(&path, &[], &asperity::technique::Catalog).unwrap();
    let e = Estimate::for_scene(&loaded, Work::RENDER).unwrap();
    // 8192^2 texels x (10 + 2 x 64) ns.
    assert!((e.seconds() - 9.26).abs() < 0.01, "{}", e.seconds());
}

#[test]
fn budget_variables_that_do_not_parse_are_one_line_errors() {
    let dir = scratch("variables");
    let path = dir.join("s.toml");
    std::fs::write(&path, GOOD).unwrap();
    let out = dir.join("out.png");
    for (var, value, expected) in [
        (
            "ASPERITY_MEMORY_LIMIT",
            "lots",
            "expected a positive size in bytes",
        ),
        (
            "ASPERITY_MEMORY_LIMIT",
            "0",
            "expected a positive size in bytes",
        ),
        (
            "ASPERITY_WORK_LIMIT",
            "-5",
            "expected a positive number of seconds",
        ),
    ] {
        let r = run(
            &[
                OsStr::new("reference"),
                path.as_os_str(),
                OsStr::new("-o"),
                out.as_os_str(),
                OsStr::new("--no-cache"),
            ],
            &[(var, value)],
        );
        assert_eq!(r.code, Some(2), "{}", r.stderr);
        assert_eq!(r.stderr.trim().lines().count(), 1, "{}", r.stderr);
        says(&r.stderr, &[&format!("{var}={value}: {expected}")]);
        assert!(!out.exists());
    }
}

#[test]
fn sweep_grids_are_counted_before_they_are_built() {
    // 5 grid parameters x 20 values: 3.2 million points, which aborted at
    // 6 GB even with --list --quick before.
    let dir = scratch("sweep_grid");
    std::fs::write(dir.join("s.toml"), GOOD).unwrap();
    let values: Vec<String> = (1..=20).map(|v| v.to_string()).collect();
    let list = values.join(", ");
    let sweep = format!(
        "image_sizes = [[32, 32]]\ntechniques = [\"pom\"]\n[[scenes]]\npath = \"s.toml\"\n[grid.pom]\n\
         a = [{list}]\nb = [{list}]\nc = [{list}]\nd = [{list}]\ne = [{list}]\n"
    );
    let path = dir.join("grid.toml");
    std::fs::write(&path, sweep).unwrap();
    let out = dir.join("out");
    let base = [
        OsStr::new("bench"),
        path.as_os_str(),
        OsStr::new("-o"),
        out.as_os_str(),
        OsStr::new("--list"),
    ];
    let full = run(&base, &[]);
    assert_eq!(full.code, Some(2), "{}", full.stderr);
    assert_eq!(full.stderr.trim().lines().count(), 1, "{}", full.stderr);
    says(
        &full.stderr,
        &[
            "grid.toml: grid.pom: a: 20 x b: 20 x c: 20 x d: 20 x e: 20 = 3200000 grid points",
            "over the sweep's limit of 20000 configurations",
        ],
    );
    let mut quick = base.to_vec();
    quick.push(OsStr::new("--quick"));
    let q = run(&quick, &[]);
    assert_eq!(q.code, Some(0), "{}", q.stderr);
    says(&q.stdout, &["1 configurations"]);
    for r in [&full, &q] {
        assert!(r.max_rss_kib < 64 * 1024, "{} KiB", r.max_rss_kib);
        assert!(r.seconds < 10.0, "{} s", r.seconds);
    }
}

#[test]
fn sweep_products_are_counted_before_they_are_built() {
    let dir = scratch("sweep_product");
    std::fs::write(dir.join("s.toml"), GOOD).unwrap();
    let sizes: Vec<String> = (1..=100).map(|i| format!("[{i}, 16]")).collect();
    let scales: Vec<String> = (1..=101)
        .map(|i| format!("{}", f64::from(i) / 100.0))
        .collect();
    let sweep = format!(
        "image_sizes = [{}]\nheight_scales = [{}]\ntechniques = [\"normal\", \"pom\"]\n[[scenes]]\npath = \"s.toml\"\n",
        sizes.join(", "),
        scales.join(", ")
    );
    let path = dir.join("product.toml");
    std::fs::write(&path, sweep).unwrap();
    let out = dir.join("out");
    let r = run(
        &[
            OsStr::new("bench"),
            path.as_os_str(),
            OsStr::new("-o"),
            out.as_os_str(),
            OsStr::new("--list"),
        ],
        &[],
    );
    assert_eq!(r.code, Some(2), "{}", r.stderr);
    says(
        &r.stderr,
        &[
            "product.toml: (sweep): 10100 views",
            "x 2 configurations each",
            "= 20200, over the limit of 20000",
        ],
    );
    assert!(r.max_rss_kib < 64 * 1024, "{} KiB", r.max_rss_kib);
}

/// The estimate's growth against the child's peak RSS between a small and
/// a large run of the same command: the cost model errs high, by less
/// than 3x.
fn check_model(command: &str, work: Work, small: [u32; 3], large: [u32; 3]) {
    let dir = scratch(&format!("model_{command}"));
    let mut measured = Vec::new();
    let mut estimated = Vec::new();
    for [size, map, _] in [small, large] {
        let scene = GOOD
            .replace("size = [32, 32]", &format!("size = [{size}, {size}]"))
            .replace("size = 64, columns", &format!("size = {map}, columns"))
            .replace("technique = \"normal\"", "technique = \"pom\"");
        let path = dir.join(format!("s{size}.toml"));
        std::fs::write(&path, &scene).unwrap();
        let loaded =
            asperity::scene::desc::SceneDesc::load(&path, &[], &asperity::technique::Catalog)
                .unwrap();
        estimated.push(Estimate::for_scene(&loaded, work).unwrap().bytes() as f64);
        let out = dir.join("out.png");
        let mut args = vec![OsStr::new(command), path.as_os_str()];
        if command == "accuracy" {
            args.push(OsStr::new("--no-cache"));
        } else {
            args.extend([OsStr::new("-o"), out.as_os_str()]);
            if command == "reference" {
                args.push(OsStr::new("--no-cache"));
            }
        }
        let r = run(&args, &[]);
        assert_eq!(r.code, Some(0), "{}", r.stderr);
        measured.push(r.max_rss_kib as f64 * 1024.0);
    }
    let ratio = (estimated[1] - estimated[0]) / (measured[1] - measured[0]);
    eprintln!(
        "{command}: estimate grew {:.1} MiB, peak RSS {:.1} MiB: ratio {ratio:.2}",
        (estimated[1] - estimated[0]) / 1048576.0,
        (measured[1] - measured[0]) / 1048576.0
    );
    assert!((1.0..3.0).contains(&ratio), "{command}: ratio {ratio}");
}

#[test]
fn the_cost_model_errs_high_by_less_than_three_times() {
    // Image 128 -> 1024 pixels a side, map 256 -> 2048 texels.
    // An untimed render writes the analysis targets too.
    let render = Work {
        analysis: true,
        ..Work::RENDER
    };
    check_model("render", render, [128, 256, 0], [1024, 2048, 0]);
    check_model("reference", Work::TRUTH, [128, 256, 0], [1024, 2048, 0]);
}

#[test]
fn a_tessellation_error_bound_over_the_work_budget_is_refused_before_it_is_built() {
    // A 2048^2 map under tess-displacement's error mode with 2-texel
    // patches: the grid stops at 512 x 512 patches, whose bound (5461
    // sub-cells a patch over its seven levels, 0.55 us each, plus 1.5 us
    // for each of the 2048^2 texels) would take about 794 s; refused in a
    // moment instead.
    let scene = GOOD
        .replace("technique = \"normal\"", "technique = \"tess-displacement\"")
        .replace("size = 64, columns", "size = 2048, columns")
        .replace(
            "height_scale = 0.04\n",
            "height_scale = 0.04\n\n[materials.m.params.tess-displacement]\nmode = \"error\"\npatch_texels = 2.0\n",
        );
    let line = refused("tess_bound", "render", &scene, &[], &[], LIMIT_8G, 64);
    says(
        &line,
        &[
            "objects[0]: tessellation error bound on 512x512 patches: 794 s",
            "over the work budget of 120 s",
        ],
    );
}

/// The mesh's uv frames (pom on an imported mesh whose texel density
/// varies) are counted per object, 32 bytes a cell over the mesh's uv
/// bounds at the height map's density: gltf-box's 379x251 cells; the same
/// technique on a plane counts none.
#[test]
fn the_uv_frames_are_counted_where_they_are_built() {
    let uv_frames = |e: &Estimate| -> Vec<(String, u64)> {
        e.items
            .iter()
            .filter(|i| i.what.contains("uv frames"))
            .map(|i| (i.what.clone(), i.bytes))
            .collect()
    };
    let boxed = support::shipped("gltf-box", &[]);
    let e = Estimate::for_scene(&boxed, Work::RENDER).unwrap();
    assert_eq!(
        uv_frames(&e),
        vec![(
            "box: uv frames on 379x251 cells".to_string(),
            379 * 251 * 32
        )]
    );
    let plane = support::shipped("bricks-plane", &["technique=\"pom\""]);
    let e = Estimate::for_scene(&plane, Work::RENDER).unwrap();
    assert_eq!(uv_frames(&e), Vec::new());
}
