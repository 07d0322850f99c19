//! The CLI's machine-readable outputs.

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
    let old = std::time::SystemTime::now() - std::time::Duration::from_secs(3600);
    let stale = [
        cache.join(".00ff.truth.tmp4242"),
        cache.join("vdm/.00ff.vdm.tmp4242"),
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
