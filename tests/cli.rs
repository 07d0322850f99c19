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
