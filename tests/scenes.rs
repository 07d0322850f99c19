//! Scene-level behaviour: camera-relative precision far from the origin, and
//! the plan's chord errors.

mod support;

use asperity::render::renderer::{RenderOptions, Renderer};
use asperity::scene::desc::SceneDesc;
use asperity::technique::Catalog;
use std::path::Path;
use support::{assert_clean, context, shaders};

fn scene(overrides: &[&str]) -> asperity::scene::desc::LoadedScene {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/scenes/bricks-plane.toml");
    let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    SceneDesc::load(&path, &o, &Catalog).unwrap()
}

/// Model-view is composed in f64 relative to the eye, so moving object and
/// camera 1e4 units away changes nothing visible (f32 world coordinates
/// would quantise positions to ~1e-3 units there).
#[test]
fn object_1e4_units_away_renders_like_one_at_the_origin() {
    let ctx = context();
    let r = Renderer::new(ctx.clone(), shaders());
    let near = r
        .render(&scene(&["image.size=[128,128]"]), &RenderOptions::default())
        .unwrap();
    let far = r
        .render(
            &scene(&[
                "image.size=[128,128]",
                "objects.0.transform.translation=[10000.0, 0.0, -10000.0]",
                "camera.target=[10000.0, 0.0, -10000.0]",
            ]),
            &RenderOptions::default(),
        )
        .unwrap();
    let m = asperity::metrics::compare(&near.color, &far.color, None).unwrap();
    // Measured here: identical images (FLIP mean 0, 0 LSB). f32 world
    // coordinates at 1e4 are spaced ~1e-3 units apart, so a world-space
    // path could not promise this; the thresholds leave room for drivers.
    assert!(
        m.metrics.flip.mean < 1e-3,
        "FLIP mean {}",
        m.metrics.flip.mean
    );
    assert!(
        m.metrics.max_abs_lsb <= 2,
        "max {} LSB",
        m.metrics.max_abs_lsb
    );
    assert_clean(&ctx);
}

#[test]
fn plan_reports_chord_error_per_object_shrinking_with_density() {
    let ctx = context();
    let r = Renderer::new(ctx.clone(), shaders());
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/scenes/cobble-sphere.toml");
    let chord = |density: &str| {
        let s = SceneDesc::load(
            &path,
            &[
                "image.size=[32,32]".into(),
                format!("objects.0.density={density}"),
            ],
            &Catalog,
        )
        .unwrap();
        let out = r.render(&s, &RenderOptions::default()).unwrap();
        assert!(out.plan.explain().contains("chord error max"));
        out.plan.chord_errors[0].1
    };
    let coarse = chord("[32,16]");
    let fine = chord("[64,32]");
    // Sagitta of a sphere scales with the square of the angular step.
    assert!(
        coarse / fine > 3.5 && coarse / fine < 4.5,
        "{coarse} / {fine}"
    );
    assert_clean(&ctx);
}
