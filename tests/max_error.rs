//! The per-pixel error budget `max_error_px`: a search that
//! refines a bracket stops once the bracket, projected to the screen by the
//! pixel's own footprint, spans at most that many pixels. Judged against
//! the exact ground truth: the budget holds (p99 of the landing error
//! reprojected to screen pixels), and the per-pixel budget takes fewer
//! steps than the cheapest fixed budget that is as accurate. Validation is
//! on; renders are 160x160 on bricks-plane (sides open) with a scratch truth
//! cache.

mod support;

use asperity::accuracy::measure;
use asperity::render::renderer::Renderer;
use support::{assert_clean, context, scratch, shaders, shipped_as, truth_options};

const SIZE: u32 = 160;

/// (p99 screen-pixel error, mean steps per drawn pixel) of `technique` on
/// bricks-plane at `elevation` with `sets`.
fn run(
    r: &Renderer,
    cache: &std::path::Path,
    technique: &str,
    elevation: u32,
    sets: &[String],
) -> (f64, f64) {
    let view = format!("camera.elevation_deg={elevation}");
    // The relief's top alone: the side walls' fragments (drawn from the
    // wall point, most of them wall hits with no search) would dilute the
    // mean steps of the search this test compares.
    let mut all: Vec<&str> = vec![view.as_str(), "objects.0.relief_sides=\"open\""];
    all.extend(sets.iter().map(String::as_str));
    let scene = shipped_as("bricks-plane", technique, SIZE, &all);
    let a = measure(r, &scene, &truth_options(cache)).unwrap_or_else(|e| panic!("{e}"));
    let mean = a.render.mean_steps().expect("drawn pixels");
    (a.report.uv_error_pixels.p99.unwrap(), mean)
}

fn set(technique: &str, key: &str, value: impl std::fmt::Display) -> String {
    format!("materials.bricks.params.{technique}.{key}={value}")
}

/// The budget against fixed bisection counts, for a technique whose
/// bisections `max_error_px` replaces: at 0.5 px the p99 pixel error stays
/// within the budget, and the per-pixel budget takes fewer steps (mean per
/// drawn pixel) than the cheapest fixed `binary_steps` that is at least as
/// accurate (p99 no larger than the budget's own).
fn budget_beats_fixed(r: &Renderer, cache: &std::path::Path, technique: &str, elevation: u32) {
    const BUDGET: f64 = 0.5;
    let (p99, steps) = run(
        r,
        cache,
        technique,
        elevation,
        &[set(technique, "max_error_px", BUDGET)],
    );
    let fixed: Vec<(u32, f64, f64)> = (0..=8)
        .map(|nb| {
            let (p, m) = run(
                r,
                cache,
                technique,
                elevation,
                &[set(technique, "binary_steps", nb)],
            );
            (nb, p, m)
        })
        .collect();
    println!(
        "{technique} {elevation} deg: max_error_px {BUDGET}: p99 {p99:.3} px, {steps:.2} steps; fixed binary_steps (p99 px, steps): {}",
        fixed
            .iter()
            .map(|(nb, p, m)| format!("{nb}: {p:.3}, {m:.2}"))
            .collect::<Vec<_>>()
            .join("; ")
    );
    assert!(
        p99 <= BUDGET,
        "{technique} {elevation} deg: p99 {p99} px over the {BUDGET} px budget"
    );
    let (nb, p, m) = *fixed
        .iter()
        .find(|(_, p, _)| *p <= p99)
        .unwrap_or_else(|| panic!("{technique}: no fixed count reaches p99 {p99}"));
    assert!(
        steps < m,
        "{technique} {elevation} deg: the budget takes {steps:.2} steps, fixed binary_steps = {nb} (p99 {p:.3} <= {p99:.3}) takes {m:.2}"
    );
}

// Measured (lavapipe, 160x160, bricks-plane): relief at 15 deg: budget p99
// 0.28 px in 7.33 steps, fixed binary_steps 2 (p99 0.19; 1 gives 0.38) in
// 8.86; at 30 deg 0.26 px in 9.81 against 1 (0.17) in 10.74. cone-step at
// 15 deg: 0.053 px in 4.35 against 4 (0.023; 3 gives 0.072) in 4.68; at 30
// deg 0.010 px in 3.71 against 3 (0.004) in 3.81.
#[test]
fn max_error_px_holds_its_budget_in_fewer_steps_than_a_fixed_count_as_accurate() {
    let ctx = context();
    let r = Renderer::new(ctx.clone(), shaders());
    let cache = scratch("max-error-bisections");
    for elevation in [30, 15] {
        budget_beats_fixed(&r, &cache, "relief", elevation);
        budget_beats_fixed(&r, &cache, "cone-step", elevation);
    }
    assert_clean(&ctx);
}

/// pom's `layer_mode = 2` (layers of at most `max_error_px` screen pixels)
/// holds its budget at 1 and 0.5 px. (Its secant lands far inside a
/// layer's bracket, so a fixed layer count as accurate costs about the
/// same: measured 30 deg 0.5 px p99 0.066 in 6.1 steps, 32 fixed layers
/// 0.028 in 9.7 and 24 layers 0.044 in 7.6; 15 deg 0.5 px 0.114 in 6.7,
/// 32 layers 0.104 in 6.9.)
#[test]
fn pom_layers_by_screen_pixels_hold_the_budget() {
    let ctx = context();
    let r = Renderer::new(ctx.clone(), shaders());
    let cache = scratch("max-error-pom");
    for elevation in [30, 15] {
        for budget in [1.0, 0.5] {
            let sets = [
                set("pom", "layer_mode", 2),
                set("pom", "max_error_px", budget),
                set("pom", "min_layers", 1),
                set("pom", "max_layers", 256),
            ];
            let (p99, steps) = run(&r, &cache, "pom", elevation, &sets);
            println!(
                "pom {elevation} deg, max_error_px {budget}: p99 {p99:.3} px, {steps:.2} steps"
            );
            assert!(
                p99 <= budget,
                "pom {elevation} deg: p99 {p99} px over {budget}"
            );
        }
    }
    assert_clean(&ctx);
}
