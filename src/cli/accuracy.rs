//! `asperity accuracy`: every error metric of a technique against the
//! ground truth, as text or JSON, and optionally the images compared.

use super::args::{AccuracyArgs, Cli};
use super::common::{
    check_budget, check_output_dir, check_validation, cli_renderer, context, load_scene,
    truth_options, user,
};

/// Runs `asperity accuracy`.
pub fn run(cli: &Cli, args: &AccuracyArgs) -> anyhow::Result<()> {
    let AccuracyArgs {
        scene,
        technique,
        size,
        set,
        json,
        shadows,
        exact_normals,
        no_cache,
        images,
        timed,
    } = args;
    let loaded = load_scene(scene, technique, size, set)?;
    if let Some(dir) = images {
        check_output_dir(
            dir,
            &["technique.png", "truth.png", "flip.png"],
            &loaded.input_files(),
        )?;
    }
    check_budget(&loaded, asperity::budget::Work::MEASURE)?;
    let ctx = context(cli)?;
    let renderer = cli_renderer(cli, &ctx)?;
    let truth = truth_options(*shadows, *exact_normals, *no_cache);
    // technique = "auto": resolved first, measuring its candidates where its
    // prediction is uncertain (a material's `auto.measure = false` opts out).
    let loaded = if asperity::render::auto::has_auto(&loaded) {
        let r = asperity::accuracy::resolve_auto(&renderer, &loaded, &truth).map_err(user)?;
        for w in r.decisions.iter().filter_map(|d| d.warning()) {
            eprintln!("warning: {w}");
        }
        r.scene
    } else {
        loaded
    };
    let mut acc = asperity::accuracy::measure(
        &renderer,
        &loaded,
        &asperity::accuracy::AccuracyOptions {
            truth: truth.clone(),
            timed_frames: *timed,
        },
    )
    .map_err(user)?;
    acc.add_both_truths(&loaded, &truth).map_err(user)?;
    for w in acc
        .render
        .plan
        .warnings
        .iter()
        .chain(&acc.render.coverage_warnings())
    {
        eprintln!("warning: {w}");
    }
    if let Some(dir) = images {
        asperity::io::write_png_atomic(&dir.join("technique.png"), &acc.render.color)
            .map_err(user)?;
        asperity::io::write_png_atomic(&dir.join("truth.png"), &acc.truth.color).map_err(user)?;
        let flip = asperity::metrics::compare(&acc.truth.color, &acc.render.color, None)?;
        asperity::io::write_png_atomic(&dir.join("flip.png"), &flip.flip_map).map_err(user)?;
    }
    if *json {
        println!("{}", serde_json::to_string_pretty(&acc.report)?);
    } else {
        print!("{}", acc.report.text());
    }
    check_validation(&ctx)
}
