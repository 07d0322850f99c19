//! Sweep files and hand-made rows shared by the sweep and report tests.

use asperity::bench::record::Row;
use asperity::bench::sweep::Sweep;
use std::path::{Path, PathBuf};

/// A sweep file's text: its `name`, `timed_frames`, one `side x side`
/// image size, `techniques`, and shipped scenes (by name), each with its
/// elevations (empty: the scene's own view).
pub fn sweep_text(
    name: &str,
    timed_frames: u32,
    side: u32,
    techniques: &[&str],
    scenes: &[(&str, &[u32])],
) -> String {
    let mut text = format!(
        "name = \"{name}\"\ntimed_frames = {timed_frames}\nimage_sizes = [[{side}, {side}]]\ntechniques = {techniques:?}\n"
    );
    for (scene, elevations) in scenes {
        text.push_str(&format!(
            "\n[[scenes]]\npath = \"{}\"\n",
            super::scene_path(scene).display()
        ));
        if !elevations.is_empty() {
            text.push_str(&format!("elevations = {elevations:?}\n"));
        }
    }
    text
}

/// [`sweep_text`] written to `dir/NAME.toml`; returns its path.
pub fn sweep_file(
    dir: &Path,
    name: &str,
    timed_frames: u32,
    side: u32,
    techniques: &[&str],
    scenes: &[(&str, &[u32])],
) -> PathBuf {
    let p = dir.join(format!("{name}.toml"));
    let text = sweep_text(name, timed_frames, side, techniques, scenes);
    std::fs::write(&p, text).expect("write sweep");
    p
}

/// A one-scene sweep (bricks-plane, 64x64, normal) for hand-made rows:
/// the frontier, claims and report pages built from them.
pub fn hand_sweep() -> Sweep {
    Sweep::load_str(
        &format!(
            "image_sizes = [[64, 64]]\ntechniques = [\"normal\"]\n[[scenes]]\npath = \"{}\"\n",
            super::scene_path("bricks-plane").display()
        ),
        Path::new("hand.toml"),
        false,
    )
    .expect("loads")
}

/// A main-study row of `scene` at 30 degrees, 64x64, drawn with
/// `technique` at its defaults: `cost` ms, `error` as its FLIP mean and
/// error; keyed by scene and technique (the caller sets a key of its own
/// where these repeat).
pub fn hand_row(scene: &str, technique: &str, cost: f64, error: f64) -> Row {
    Row {
        key: format!("{scene}/e30/64x64/hs1/shadows-off/{technique}/default"),
        study: "main".into(),
        scene: scene.into(),
        elevation_deg: Some(30.0),
        width: 64,
        height: 64,
        height_scale_factor: 1.0,
        technique: technique.into(),
        params: "default".into(),
        gpu_ms: cost,
        flip_mean: error,
        error: Some(error),
        ..Default::default()
    }
}
