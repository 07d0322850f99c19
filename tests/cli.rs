//! The CLI's machine-readable outputs.

use std::process::Command;

fn asperity(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_asperity"))
        .args(args)
        .output()
        .expect("binary runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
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
