//! The binary as a whole: its machine-readable outputs (`info --json`,
//! `techniques --json`), the cache folder (stale temporaries swept on start
//! up, `cache clean`), a copied binary rendering from a folder outside the
//! source tree, the shader and pipeline caches across processes (the same
//! bytes; a damaged or another device's file redone and replaced), and a
//! closed stdout pipe ending quietly.

use std::process::Command;

/// Runs `cmd` to its end: exit code, stdout, stderr.
fn run(cmd: &mut Command) -> (i32, String, String) {
    let out = cmd.output().expect("binary runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn asperity(args: &[&str]) -> (i32, String, String) {
    run(Command::new(env!("CARGO_BIN_EXE_asperity")).args(args))
}

#[test]
fn info_json_reports_a_device_with_tessellation() {
    let (code, out, err) = asperity(&["--validation", "info", "--json"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["features"]["tessellation_shader"], true);
    assert!(v["max_tessellation_generation_level"].as_u64().unwrap() >= 64);
    assert!(v["chosen_because"].as_str().is_some_and(|s| !s.is_empty()));
    if std::env::var_os("CI").is_some() {
        assert_eq!(v["is_lavapipe"], true);
    }
}

#[test]
fn techniques_json_classifies_every_registered_technique() {
    let (code, out, err) = asperity(&["techniques", "--json"]);
    assert_eq!(code, 0, "{err}");
    let v: Vec<serde_json::Value> = serde_json::from_str(&out).unwrap();
    assert_eq!(v.len(), asperity::technique::REGISTRY.len());
    for t in &v {
        for key in ["name", "processing", "view_dependent", "maps", "params"] {
            assert!(t.get(key).is_some(), "{t} lacks {key}");
        }
        assert!(matches!(
            t["processing"].as_str(),
            Some("per-vertex" | "per-pixel")
        ));
    }
    let by_name = |n: &str| v.iter().find(|t| t["name"] == n).unwrap();
    assert_eq!(by_name("vertex-lit")["processing"], "per-vertex");
    assert_eq!(by_name("bump")["maps"], serde_json::json!(["height"]));
    assert_eq!(by_name("normal")["maps"], serde_json::json!(["normal"]));
    let (code, table, _) = asperity(&["techniques"]);
    assert_eq!(code, 0);
    for t in asperity::technique::REGISTRY {
        assert!(table.contains(t.name), "table lacks {}", t.name);
    }
}

/// `asperity ARGS` with its caches under `cache`.
fn with_cache(cache: &std::path::Path, args: &[&std::ffi::OsStr]) -> (i32, String, String) {
    run(Command::new(env!("CARGO_BIN_EXE_asperity"))
        .env("ASPERITY_CACHE_DIR", cache)
        .env("LP_NUM_THREADS", "2")
        .args(args))
}

#[test]
fn stale_cache_temps_are_swept_on_start_up_and_cache_clean_empties_the_caches() {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("cli-cache");
    let _ = std::fs::remove_dir_all(&dir);
    let cache = dir.join("cache");
    std::fs::create_dir_all(cache.join("vdm")).unwrap();
    std::fs::create_dir_all(cache.join("shaders")).unwrap();
    let old = std::time::SystemTime::now() - std::time::Duration::from_secs(3600);
    let stale = [
        cache.join(".00ff.truth.tmp4242"),
        cache.join("vdm/.00ff.vdm.tmp4242"),
        cache.join("shaders/.00ff.spv.tmp4242"),
    ];
    for p in &stale {
        let f = std::fs::File::create(p).unwrap();
        f.set_len(1000).unwrap();
        f.set_modified(old).unwrap();
    }
    // A temp file being written now, and a cache entry: both kept.
    let fresh = cache.join(".00aa.truth.tmp4243");
    std::fs::write(&fresh, b"in progress").unwrap();
    let entry = cache.join("00aa.truth");
    std::fs::write(&entry, b"entry").unwrap();
    std::fs::write(cache.join("shaders/00aa.spv"), b"spirv").unwrap();
    let entry_mtime = {
        let f = std::fs::File::options().write(true).open(&entry).unwrap();
        f.set_modified(old).unwrap();
        std::fs::metadata(&entry).unwrap().modified().unwrap()
    };
    let scene =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/scenes/bricks-plane.toml");
    let (code, _, err) = with_cache(
        &cache,
        &["render".as_ref(), scene.as_os_str(), "--dry-run".as_ref()],
    );
    assert_eq!(code, 0, "{err}");
    for p in &stale {
        assert!(!p.exists(), "{} survived", p.display());
    }
    assert!(fresh.exists() && entry.exists());
    assert_eq!(
        std::fs::metadata(&entry).unwrap().modified().unwrap(),
        entry_mtime
    );

    let (code, out, err) = with_cache(&cache, &["cache".as_ref(), "info".as_ref()]);
    assert_eq!(code, 0, "{err}");
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(
        lines,
        [
            format!("{}: 2 files, 16 bytes", cache.display()),
            format!("{}: 0 files, 0 bytes", cache.join("vdm").display()),
            format!("{}: 1 files, 5 bytes", cache.join("shaders").display()),
            format!("{}: 0 files, 0 bytes", cache.join("cone").display()),
        ],
        "{out}"
    );
    let (code, out, err) = with_cache(&cache, &["cache".as_ref(), "clean".as_ref()]);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.starts_with(&format!("{}: removed 2 files, 16 bytes\n", cache.display())),
        "{out}"
    );
    assert!(
        out.contains(&format!(
            "\n{}: removed 1 files, 5 bytes\n",
            cache.join("shaders").display()
        )),
        "{out}"
    );
    let (_, out, _) = with_cache(&cache, &["cache".as_ref(), "info".as_ref()]);
    assert!(
        out.starts_with(&format!("{}: 0 files, 0 bytes\n", cache.display())),
        "{out}"
    );
    assert!(
        cache.join("vdm").is_dir(),
        "clean removes files, not folders"
    );
}

/// A copy of the binary in a folder outside the source tree, with a copy of
/// `assets/scenes/brick-photo.toml` and the map it names beside it
/// (`scenes/`, `maps/`): the shaders come from the binary itself.
#[test]
fn a_copied_binary_renders_from_a_folder_outside_the_source_tree() {
    let dir = std::env::temp_dir().join(format!("asperity-moved-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("scenes")).unwrap();
    std::fs::create_dir_all(dir.join("maps")).unwrap();
    let repo = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    assert!(
        !dir.starts_with(repo),
        "{} is inside the tree",
        dir.display()
    );
    let bin = dir.join("asperity");
    std::fs::copy(env!("CARGO_BIN_EXE_asperity"), &bin).unwrap();
    std::fs::copy(
        repo.join("assets/scenes/brick-photo.toml"),
        dir.join("scenes/brick-photo.toml"),
    )
    .unwrap();
    std::fs::copy(
        repo.join("assets/maps/brick-photo.png"),
        dir.join("maps/brick-photo.png"),
    )
    .unwrap();
    let moved = |args: &[&str], envs: &[(&str, &str)]| {
        let mut cmd = Command::new(&bin);
        cmd.current_dir(&dir)
            .env_remove("ASPERITY_GLSL_DIR")
            .env_remove("ASPERITY_LOG")
            .env("ASPERITY_CACHE_DIR", dir.join("cache"))
            .args(args);
        for (k, v) in envs {
            cmd.env(k, v);
        }
        run(&mut cmd)
    };
    // pom: a stage with includes (common/relief.glsl and what it includes).
    let render = [
        "--validation",
        "render",
        "scenes/brick-photo.toml",
        "-o",
        "out.png",
        "--technique",
        "pom",
        "--size",
        "32x32",
        "--explain",
    ];
    let (code, out, err) = moved(&render, &[]);
    assert_eq!(code, 0, "{out}\n{err}");
    assert!(out.contains("pom/main.frag"), "{out}");
    let image = image::open(dir.join("out.png")).unwrap();
    assert_eq!((image.width(), image.height()), (32, 32));

    // ASPERITY_GLSL_DIR still reads a folder: an empty one has no shaders,
    // and the error names the folder's file.
    std::fs::create_dir_all(dir.join("empty-glsl")).unwrap();
    let empty = dir.join("empty-glsl");
    let (code, _, err) = moved(&render, &[("ASPERITY_GLSL_DIR", empty.to_str().unwrap())]);
    assert_ne!(code, 0);
    assert!(err.contains("empty-glsl/pom/main."), "{err}");

    // ASPERITY_LOG: a word that is no level is said once, then warn applies.
    let (code, _, err) = moved(&["techniques"], &[("ASPERITY_LOG", "loud")]);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("ASPERITY_LOG=loud: not a level"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `--validation render` of bricks-plane with pom at 64x64 and `--explain`,
/// caches under `cache` (Mesa's in its own folder beside it): stdout and
/// the PNG's bytes; fails the test on a non-zero exit.
fn render_pom(cache: &std::path::Path, extra: &[&str]) -> (String, Vec<u8>) {
    let scene =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/scenes/bricks-plane.toml");
    let png = cache.with_extension("png");
    let _ = std::fs::remove_file(&png);
    let mut args: Vec<&std::ffi::OsStr> = vec!["--validation".as_ref(), "render".as_ref()];
    args.push(scene.as_os_str());
    for a in ["--technique", "pom", "--size", "64x64", "--explain", "-o"] {
        args.push(a.as_ref());
    }
    args.push(png.as_os_str());
    args.extend(extra.iter().map(|a| std::ffi::OsStr::new(*a)));
    let mesa = cache.with_extension("mesa");
    let (code, out, err) = run(Command::new(env!("CARGO_BIN_EXE_asperity"))
        .env("ASPERITY_CACHE_DIR", cache)
        .env("MESA_SHADER_CACHE_DIR", mesa)
        .env("LP_NUM_THREADS", "2")
        .env_remove("ASPERITY_GLSL_DIR")
        .env_remove("ASPERITY_NO_SHADER_CACHE")
        .args(args));
    assert_eq!(code, 0, "{out}\n{err}");
    (out, std::fs::read(&png).unwrap())
}

/// pom's two stages as the renderer compiles them for bricks-plane's
/// 256-texel map (mask addressing).
const POM_STAGES: [&str; 2] = ["pom/main.vert", "pom/main.frag"];
// An untimed render writes the analysis targets (it warns of objects that
// drew nothing), so its variant is the analysis one; the fragment stage
// gathers its heights (a power-of-two map addressed repeat) and, with the
// analysis targets, counts the cost model (glsl/common/cost.glsl).
const POM_DEFINES: [&[(&str, &str)]; 2] = [
    &[("ASP_POW2_MAPS", "1"), ("ASP_ANALYSIS", "1")],
    &[
        ("ASP_POW2_MAPS", "1"),
        ("ASP_HEIGHT_GATHER", "1"),
        ("ASP_ANALYSIS", "1"),
        ("ASP_COST_COUNTERS", "1"),
    ],
];
const POM_LABELS: [&str; 2] = [
    "ASP_POW2_MAPS=1 +analysis",
    "ASP_POW2_MAPS=1 ASP_HEIGHT_GATHER=1 +analysis",
];

/// The `shaders:` lines of an `--explain` for pom's stages.
fn shader_lines(out: &str) -> Vec<String> {
    POM_STAGES
        .iter()
        .zip(POM_LABELS)
        .map(|(s, label)| {
            let prefix = format!("    {s} {label}: ");
            out.lines()
                .find_map(|l| l.strip_prefix(&prefix))
                .unwrap_or_else(|| panic!("no line for {s} in\n{out}"))
                .to_string()
        })
        .collect()
}

fn shader_cache_scratch(name: &str) -> std::path::PathBuf {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir.join("cache")
}

/// The cache's entry for each of pom's stages (the compiler finds the
/// file name from the same key the binary used).
fn pom_entries(cache: &std::path::Path) -> Vec<std::path::PathBuf> {
    let sc = asperity::shader::ShaderCompiler::embedded()
        .unwrap()
        .with_disk_cache(Some(cache.join("shaders")));
    POM_STAGES
        .iter()
        .zip(POM_DEFINES)
        .map(|(s, defines)| sc.disk_entry(s, defines).unwrap())
        .collect()
}

#[test]
fn a_second_process_takes_its_shaders_from_the_cache_and_renders_the_same_bytes() {
    let cache = shader_cache_scratch("shader-cache-second");
    let (first, image) = render_pom(&cache, &[]);
    assert_eq!(shader_lines(&first), ["compiled", "compiled"], "{first}");
    assert!(first.contains("pipeline cache: started empty"), "{first}");
    let entries = pom_entries(&cache);
    // The cached words are shaderc's, byte for byte.
    let fresh = asperity::shader::ShaderCompiler::embedded().unwrap();
    for ((stage, file), defines) in POM_STAGES.iter().zip(&entries).zip(POM_DEFINES) {
        let words = fresh.compile("pom", stage, defines).unwrap().spirv;
        let bytes: Vec<u8> = words.iter().flat_map(|w| w.to_le_bytes()).collect();
        let stored = std::fs::read(file).unwrap();
        assert!(stored.ends_with(&bytes), "{}", file.display());
        // The header's SPIR-V length (bytes 76..80) is the module's.
        assert_eq!(stored[76..80], (bytes.len() as u32).to_le_bytes());
    }
    let pipelines: Vec<_> = std::fs::read_dir(cache.join("shaders"))
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().ends_with(".pipelines"))
        .collect();
    assert_eq!(pipelines.len(), 1, "one pipeline cache file per device");

    let (second, again) = render_pom(&cache, &[]);
    assert_eq!(
        shader_lines(&second),
        ["from the shader cache", "from the shader cache"],
        "{second}"
    );
    assert!(!second.contains("    compile "), "{second}");
    assert!(second.contains("pipeline cache: started from"), "{second}");
    assert_eq!(again, image, "the cached SPIR-V renders the same bytes");

    // Off: compiled again, the same bytes, the cache untouched.
    let listing = |dir: &std::path::Path| {
        let mut v: Vec<_> = std::fs::read_dir(dir)
            .unwrap()
            .flatten()
            .map(|e| (e.file_name(), std::fs::read(e.path()).unwrap()))
            .collect();
        v.sort();
        v
    };
    let before = listing(&cache.join("shaders"));
    let (off, uncached) = render_pom(&cache, &["--no-shader-cache"]);
    assert_eq!(shader_lines(&off), ["compiled", "compiled"], "{off}");
    assert!(!off.contains("pipeline cache: started"), "{off}");
    assert_eq!(uncached, image);
    assert_eq!(listing(&cache.join("shaders")), before);
}

#[test]
fn a_damaged_shader_file_is_compiled_again_and_replaced_with_the_same_image() {
    let cache = shader_cache_scratch("shader-cache-damaged");
    let (_, image) = render_pom(&cache, &[]);
    let entries = pom_entries(&cache);
    let good: Vec<Vec<u8>> = entries.iter().map(|f| std::fs::read(f).unwrap()).collect();
    // The vertex stage's file cut short, the fragment stage's with a
    // foreign magic number.
    std::fs::write(&entries[0], &good[0][..good[0].len() / 2]).unwrap();
    let mut wrong = good[1].clone();
    wrong[..4].copy_from_slice(&0x0302_2307u32.to_le_bytes());
    std::fs::write(&entries[1], &wrong).unwrap();
    let (out, again) = render_pom(&cache, &[]);
    let lines = shader_lines(&out);
    assert!(
        lines[0].starts_with("compiled (the shader cache's file was refused: ")
            && lines[0].contains("truncated")
            && lines[0].ends_with("; replaced)"),
        "{out}"
    );
    assert!(
        lines[1].contains("bad magic") && lines[1].ends_with("; replaced)"),
        "{out}"
    );
    assert_eq!(again, image);
    for (file, good) in entries.iter().zip(&good) {
        assert_eq!(
            &std::fs::read(file).unwrap(),
            good,
            "{} replaced",
            file.display()
        );
    }
    let (out, third) = render_pom(&cache, &[]);
    assert_eq!(
        shader_lines(&out),
        ["from the shader cache", "from the shader cache"],
        "{out}"
    );
    assert_eq!(third, image);
}

#[test]
fn a_pipeline_cache_file_of_another_device_or_damaged_is_ignored_and_replaced() {
    let cache = shader_cache_scratch("pipeline-cache-foreign");
    let (_, image) = render_pom(&cache, &[]);
    let file = std::fs::read_dir(cache.join("shaders"))
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .find(|p| p.extension().is_some_and(|e| e == "pipelines"))
        .expect("a pipeline cache file");
    let good = std::fs::read(&file).unwrap();
    let data = asperity::gpu::decode_pipeline_cache_file(&good)
        .unwrap()
        .to_vec();
    // VkPipelineCacheHeaderVersionOne: size, version, vendorID (bytes 8..12),
    // deviceID (12..16), pipelineCacheUUID (16..32).
    for (at, what) in [(8, "vendor"), (12, "device"), (20, "uuid")] {
        let mut foreign = data.clone();
        foreign[at] ^= 0x5a;
        std::fs::write(&file, asperity::gpu::encode_pipeline_cache_file(&foreign)).unwrap();
        let (out, again) = render_pom(&cache, &[]);
        assert!(
            out.contains("ignored (made on another device or driver"),
            "{what}: {out}"
        );
        assert!(out.contains("; saved "), "{what}: {out}");
        assert_eq!(again, image, "{what}");
        assert_eq!(std::fs::read(&file).unwrap(), good, "{what}: replaced");
    }
    // A damaged file (its checksum fails) never reaches the driver.
    let mut damaged = good.clone();
    *damaged.last_mut().unwrap() ^= 1;
    std::fs::write(&file, &damaged).unwrap();
    let (out, again) = render_pom(&cache, &[]);
    assert!(out.contains("checksum does not match"), "{out}");
    assert_eq!(again, image);
    assert_eq!(std::fs::read(&file).unwrap(), good);
}

/// A reader that closes the pipe early (`asperity techniques | head -1`)
/// ends the command quietly, as it ends the shell's own tools: no
/// "Broken pipe" panic and no message on stderr.
#[test]
fn a_closed_stdout_pipe_ends_quietly() {
    use std::os::unix::process::ExitStatusExt;
    use std::process::Stdio;
    // `techniques --json` prints one object per registered technique, far
    // more than a pipe's first read; closing the read end before the
    // child writes makes every write fail.
    let mut child = Command::new(env!("CARGO_BIN_EXE_asperity"))
        .args(["techniques", "--json"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("binary runs");
    drop(child.stdout.take());
    let out = child.wait_with_output().expect("child ends");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "stderr: {err}");
    assert!(err.trim().is_empty(), "stderr: {err}");
    assert!(
        out.status.success() || out.status.signal() == Some(libc::SIGPIPE),
        "status {:?}, stderr: {err}",
        out.status
    );
}
