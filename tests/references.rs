//! Stored references: every registered technique on every shipped scene at
//! 256x256, compared with `tests/references/<scene>__<technique>.png`.
//!
//! Thresholds, per image: FLIP mean <= 0.01 and FLIP p99 <= 0.1. The images
//! are blessed on one machine's lavapipe; lavapipe on another CPU (another
//! LLVM, another vector width) or another Mesa may round pow, sqrt and
//! normalize differently, which moves pixels by an LSB or two nearly
//! everywhere (FLIP mean ~1e-4) and a few edge pixels further (a high
//! percentile, not the mean). A real regression (a flipped tangent, a lost
//! light, a wrong map scale) moves the mean past 0.02 and p99 past 0.2, as the
//! bump-vs-normal figures in tests/techniques.rs show for a mere change of
//! derivative filter.
//!
//! On failure the test writes `<name>.actual.png` and `<name>.difference.png`
//! (the FLIP map, magma) under `target/reference-failures/` and prints their
//! paths. `ASPERITY_BLESS=1` (see `scripts/bless.sh`) writes the references
//! instead and reports which changed (byte-different from before).

mod support;

use asperity::gallery::{render_technique, scene_name, scenes_in};
use asperity::render::renderer::Renderer;
use std::path::{Path, PathBuf};
use support::{assert_clean, context, png_bytes, shaders};

const MAX_FLIP_MEAN: f64 = 0.01;
const MAX_FLIP_P99: f64 = 0.1;
const SIZE: &str = "image.size=[256,256]";

fn reference_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/references")
}

fn failure_dir() -> PathBuf {
    // CARGO_TARGET_TMPDIR is <target>/tmp.
    Path::new(env!("CARGO_TARGET_TMPDIR"))
        .parent()
        .unwrap_or(Path::new(env!("CARGO_TARGET_TMPDIR")))
        .join("reference-failures")
}

#[test]
fn every_technique_on_every_shipped_scene_matches_its_stored_reference() {
    let bless = std::env::var("ASPERITY_BLESS").is_ok_and(|v| v == "1");
    let ctx = context();
    // One renderer: each technique compiles once for all scenes.
    let renderer = Renderer::new(ctx.clone(), shaders());
    let scenes = scenes_in(&Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/scenes")).unwrap();
    assert_eq!(scenes.len(), 7, "shipped scenes: {scenes:?}");
    let techniques = asperity::technique::names();
    let refs = reference_dir();
    let failures_at = failure_dir();
    let _ = std::fs::remove_dir_all(&failures_at);

    let mut failures = Vec::new();
    let mut changed = Vec::new();
    let mut expected = Vec::new();
    for scene in &scenes {
        for &technique in &techniques {
            let name = format!("{}__{technique}", scene_name(scene));
            expected.push(format!("{name}.png"));
            let actual = render_technique(&renderer, scene, technique, &[SIZE.into()])
                .unwrap_or_else(|e| panic!("{name}: {e}"));
            let path = refs.join(format!("{name}.png"));
            if bless {
                let bytes = png_bytes(&actual);
                match std::fs::read(&path) {
                    Ok(old) if old == bytes => {}
                    Ok(_) => changed.push(format!("changed {name}")),
                    Err(_) => changed.push(format!("new     {name}")),
                }
                asperity::io::write_atomic(&path, &bytes).unwrap();
                continue;
            }
            let reference = match image::open(&path) {
                Ok(img) => img.to_rgba8(),
                Err(e) => {
                    failures.push(format!(
                        "{name}: no readable reference {} ({e}); run scripts/bless.sh",
                        path.display()
                    ));
                    continue;
                }
            };
            let c = asperity::metrics::compare(&reference, &actual, None)
                .unwrap_or_else(|e| panic!("{name}: {e}"));
            let flip = c.metrics.flip;
            println!(
                "{name:<32} FLIP mean {:.2e} p99 {:.2e}, max {} LSB",
                flip.mean, flip.p99, c.metrics.max_abs_lsb
            );
            if flip.mean > MAX_FLIP_MEAN || flip.p99 > MAX_FLIP_P99 {
                let actual_png = failures_at.join(format!("{name}.actual.png"));
                let diff_png = failures_at.join(format!("{name}.difference.png"));
                asperity::io::write_png_atomic(&actual_png, &actual).unwrap();
                asperity::io::write_png_atomic(&diff_png, &c.flip_map).unwrap();
                failures.push(format!(
                    "{name}: FLIP mean {:.4} (max {MAX_FLIP_MEAN}), p99 {:.4} (max {MAX_FLIP_P99})\n    actual:     {}\n    difference: {}",
                    flip.mean,
                    flip.p99,
                    actual_png.display(),
                    diff_png.display()
                ));
            }
        }
    }
    if bless {
        println!(
            "blessed {} references in {}",
            expected.len(),
            refs.display()
        );
        if changed.is_empty() {
            println!("none changed");
        }
        for c in &changed {
            println!("  {c}");
        }
    }
    // A stored reference nothing renders any more is stale.
    let mut stale: Vec<String> = std::fs::read_dir(&refs)
        .map(|d| {
            d.flatten()
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| n.ends_with(".png") && !expected.contains(n))
                .collect()
        })
        .unwrap_or_default();
    stale.sort();
    assert!(
        stale.is_empty(),
        "references with no scene or technique: {stale:?}"
    );
    assert!(
        failures.is_empty(),
        "{} of {} references differ:\n{}",
        failures.len(),
        expected.len(),
        failures.join("\n")
    );
    assert_clean(&ctx);
}
